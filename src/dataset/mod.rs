//! `pmsgp dataset`: a grasp-detection dataset made of the harness's own scenes and labelled by
//! its own physics, as Jacquard was made, for training the Table I networks (scripts/train).
//!
//! Every image is one unit of work whose every random choice comes from (dataset seed, image
//! index), so a dataset is the same on any number of threads and a resumed one equals one made
//! in a single go. An image goes through four phases:
//!
//! 1. **Scene** ([`ImagePlan`]): one of the requested scenes with its own seed, either a lone
//!    object (Cornell-like) or the scene's pile at its density (OCID-like); with `--mesh-dir`,
//!    further images drawn from imported meshes make the `objects` split.
//! 2. **View** ([`views`]): the baselines' home crop or PMSGP's aligned block, camera height and
//!    turn varied, rendered exactly and through the sensor model.
//! 3. **Labels** ([`label`]): candidates sampled from the true masks, each executed in a copy
//!    of the world by the trial gripper; the ones that lift their object are kept.
//! 4. **Files** ([`write`]): Jacquard's layout, plus a row of `manifest.csv`.
//!
//! The split is fixed by the scene seed: an image is in `test` when its scene seed is 0
//! modulo 10 (10 %), so the same pile never feeds both sides.

pub mod label;
pub mod metric;
pub mod read;
pub mod views;
pub mod write;

use crate::catalog::ObjectSource;
use crate::error::Result;
use crate::execution::Workspace;
use crate::pile::{build_with, Pile};
use crate::render::{Renderer, SceneGeometry};
use crate::rng::{derive_seed, rng_for, Rng, Stream};
use crate::scene::Scene;
use nalgebra::Point3;
use rand::Rng as _;
pub use read::{ManifestRow, MANIFEST_HEADER};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use views::{Pose, Shot, ViewKind};

/// The dataset's knobs, with defaults a user of Jacquard would expect.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetSpec {
    /// Side of the written images, pixels. Default 224, what every Table I network takes and
    /// PMSGP's block at the camera's own resolution; Jacquard's public loaders assume 1024
    /// (they scale grasps by output_size / 1024), so give 1024 for them.
    pub image_size: u32,
    /// Candidate grasps executed per labelled object. Default 8.
    pub candidates: u32,
    /// Share of images of a lone object (Cornell-like); the rest are piles. Default 0.5.
    pub lone_fraction: f64,
    /// Share of images seen as PMSGP's aligned block; the rest are home crops. Default 0.5.
    pub aligned_fraction: f64,
    /// The camera's height is the home height plus U(-j, j), metres. Default 0.05.
    pub height_jitter: f32,
    /// Standard deviation of the aligned camera's offset from its object, metres (TVA centres
    /// on a point of the object, not its middle). Default 0.01.
    pub align_error: f32,
    /// Share of a home view's visible object pixels whose objects are labelled: objects are
    /// taken most visible first until they cover it. Default 0.9. The pixels of the visible
    /// objects left untried are written to `_ignore.png`, for a trainer to leave out of the
    /// loss rather than teach them as ungraspable.
    pub coverage: f64,
    /// Fewest visible pixels (of the written image) for an object to be labelled. Default 40.
    pub min_pixels: u32,
}

impl Default for DatasetSpec {
    fn default() -> Self {
        DatasetSpec {
            image_size: 224,
            candidates: 8,
            lone_fraction: 0.5,
            aligned_fraction: 0.5,
            height_jitter: 0.05,
            align_error: 0.01,
            coverage: 0.9,
            min_pixels: 40,
        }
    }
}

/// Lone object or pile.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Setting {
    Lone,
    Pile,
}

impl Setting {
    pub fn name(self) -> &'static str {
        match self {
            Setting::Lone => "lone",
            Setting::Pile => "pile",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Split {
    Train,
    Test,
    /// Imported objects, never trained on: generalisation.
    Objects,
}

impl Split {
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Test => "test",
            Split::Objects => "objects",
        }
    }
}

/// Where the images of imported objects (`--mesh-dir`) go.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MeshSplit {
    /// All to `objects`: meshes a detector is scored on and never trained on (the default).
    #[default]
    Objects,
    /// To `train` and `test` by scene seed, as procedural images: a mesh folder to train on
    /// (a detector that has seen imported meshes, so that `objects` measures new shapes).
    Train,
}

impl MeshSplit {
    pub fn is_objects(&self) -> bool {
        *self == MeshSplit::Objects
    }
}

/// What image `index` is, decided before anything is simulated.
#[derive(Debug, Clone, PartialEq)]
pub struct ImagePlan {
    pub index: u32,
    /// Index into the request's scenes.
    pub scene: usize,
    pub setting: Setting,
    pub view: ViewKind,
    pub seed: u64,
    pub split: Split,
    /// Objects from `--mesh-dir`.
    pub imported: bool,
}

impl ImagePlan {
    /// The images of a request: `images` procedural ones, then `mesh_images` imported ones, all
    /// in the `objects` split.
    pub fn all(seed: u64, scenes: usize, images: u32, mesh_images: u32, spec: &DatasetSpec) -> Vec<ImagePlan> {
        ImagePlan::all_in(seed, scenes, images, mesh_images, MeshSplit::Objects, spec)
    }

    /// As [`ImagePlan::all`], the imported images split as `mesh_split` says. Nothing but the
    /// split depends on it: an image's scene seed, setting and view are the same either way.
    pub fn all_in(
        seed: u64,
        scenes: usize,
        images: u32,
        mesh_images: u32,
        mesh_split: MeshSplit,
        spec: &DatasetSpec,
    ) -> Vec<ImagePlan> {
        (0..images + mesh_images)
            .map(|index| {
                let mut rng = rng_for(seed, Stream::DatasetView, index as u64);
                let setting = if rng.random_bool(spec.lone_fraction.clamp(0.0, 1.0)) {
                    Setting::Lone
                } else {
                    Setting::Pile
                };
                let view = if rng.random_bool(spec.aligned_fraction.clamp(0.0, 1.0)) {
                    ViewKind::Aligned
                } else {
                    ViewKind::Home
                };
                let scene_seed = derive_seed(seed, Stream::DatasetScene, index as u64);
                let imported = index >= images;
                let split = if imported && mesh_split == MeshSplit::Objects {
                    Split::Objects
                } else if scene_seed % 10 == 0 {
                    Split::Test
                } else {
                    Split::Train
                };
                ImagePlan {
                    index,
                    scene: index as usize % scenes.max(1),
                    setting,
                    view,
                    seed: scene_seed,
                    split,
                    imported,
                }
            })
            .collect()
    }

    /// File prefix: the index, zero-padded so names sort in order.
    pub fn id(&self) -> String {
        format!("{:06}", self.index)
    }

    /// The folder under the dataset: scene and setting (`objects-...` for imported objects).
    pub fn group(&self, scene: &Scene) -> String {
        let kind = if self.imported { "objects-" } else { "" };
        format!("{kind}{}-{}", scene.name, self.setting.name())
    }
}

/// One labelled image.
#[derive(Debug, Clone)]
pub struct Image {
    pub plan: ImagePlan,
    pub shot: Shot,
    /// Objects in the pile.
    pub objects: u32,
    /// The objects candidates were tried on.
    pub labelled: Vec<u32>,
    pub labels: label::Labels,
}

impl Image {
    /// Pixels showing an object, and those showing one that was labelled: the image's
    /// completeness is their ratio.
    pub fn pixels(&self) -> (u32, u32) {
        self.shot
            .visible()
            .into_iter()
            .fold((0, 0), |(all, labelled), (id, n)| {
                (all + n, labelled + if self.labelled.contains(&id) { n } else { 0 })
            })
    }
}

/// The objects of a home view to label: those with at least `min_pixels`, most visible first,
/// until they hold `coverage` of the pixels showing any object.
fn covering(visible: &[(u32, u32)], min_pixels: u32, coverage: f64) -> Vec<u32> {
    let total: u64 = visible.iter().map(|&(_, n)| n as u64).sum();
    let mut taken = 0u64;
    let mut out = vec![];
    for &(id, n) in visible.iter().filter(|&&(_, n)| n >= min_pixels) {
        if taken as f64 >= coverage * total as f64 {
            break;
        }
        out.push(id);
        taken += n as u64;
    }
    out
}

/// The scene image `plan` is made from: the requested one with the image's seed, a single
/// object for a lone image, imported meshes for the `objects` split.
pub fn scene_for(base: &Scene, plan: &ImagePlan, mesh_dir: Option<&PathBuf>) -> Result<Scene> {
    let mut scene = base.clone().with_seed(plan.seed);
    if let (true, Some(dir)) = (plan.imported, mesh_dir) {
        scene = scene.with_mesh_dir(dir.clone());
    }
    if plan.setting == Setting::Lone {
        scene = scene.with_object_count(1)?;
    }
    Ok(scene)
}

/// An image's first two phases done: its pile built and seen, and the objects to label chosen.
pub struct Seen {
    pub pile: Pile,
    pub shot: Shot,
    /// The objects candidates are tried on.
    pub labelled: Vec<u32>,
    /// The image's draws so far: the labels' draws continue them.
    rng: Rng,
}

/// Builds, views and labels one image, its objects drawn from `source` (the scene's, loaded
/// once for all images: a mesh folder's decompositions are the costly part of an imported
/// image). `renderer` is prepared here with the image's pile.
pub fn make(
    scene: &Scene,
    source: &dyn ObjectSource,
    plan: &ImagePlan,
    spec: &DatasetSpec,
    renderer: &mut dyn Renderer,
) -> Result<Image> {
    let mut seen = see(scene, source, plan, spec, renderer)?;
    let labels = label::label(
        &seen.pile,
        &seen.shot,
        &seen.labelled,
        spec.candidates,
        &scene.spec.gripper,
        &Workspace::of(&scene.spec),
        &mut seen.rng,
    );
    Ok(seen.with(plan, labels))
}

impl Seen {
    /// The image, with the labels found for it (by [`make`], or read back from its
    /// `_grasps.txt` when its pictures are made again).
    pub fn with(self, plan: &ImagePlan, labels: label::Labels) -> Image {
        Image {
            plan: plan.clone(),
            shot: self.shot,
            objects: self.pile.objects.len() as u32,
            labelled: self.labelled,
            labels,
        }
    }
}

/// Phases 1 and 2 of [`make`]: everything but the physics of the labels, so an image whose
/// labels are kept can have its pictures made again exactly (the same draws in the same order).
pub fn see(
    scene: &Scene,
    source: &dyn ObjectSource,
    plan: &ImagePlan,
    spec: &DatasetSpec,
    renderer: &mut dyn Renderer,
) -> Result<Seen> {
    let pile = build_with(scene, source)?;
    renderer.prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))?;
    let poses = SceneGeometry::poses(&pile);
    let mut rng = rng_for(plan.seed, Stream::DatasetLabel, plan.index as u64);
    let [hx, hy, hz] = scene.spec.camera.home;
    let height = hz + rng.random_range(-1.0..=1.0) * spec.height_jitter;
    let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
    let ids: Vec<u32> = pile.objects.iter().map(|o| o.id).collect();
    let top = |id: u32| pile.world.object_aabb(id);
    let take = |renderer: &mut dyn Renderer, pose: Pose| Shot::take(renderer, &poses, scene, pose, spec.image_size);
    let visible_enough = |shot: &Shot| -> Vec<u32> {
        shot.visible()
            .into_iter()
            .filter(|&(_, n)| n >= spec.min_pixels)
            .map(|(id, _)| id)
            .collect()
    };
    let (shot, labelled) = match plan.view {
        ViewKind::Home => {
            // A lone object is centred (as Cornell's are), give or take 5 cm; a pile is seen
            // from the home pose.
            let (x, y) = match (plan.setting, ids.first().and_then(|&id| top(id))) {
                (Setting::Lone, Some(b)) => {
                    let c = b.center();
                    (
                        c.x + rng.random_range(-0.05..=0.05),
                        c.y + rng.random_range(-0.05..=0.05),
                    )
                }
                _ => (hx, hy),
            };
            let shot = take(renderer, Pose::home(scene, Point3::new(x, y, height), yaw))?;
            let labelled = covering(&shot.visible(), spec.min_pixels, spec.coverage);
            (shot, labelled)
        }
        ViewKind::Aligned => {
            // TVA's target half the time (the object reaching highest), else any object; one
            // hidden from the block is replaced by the next draw, three times at most.
            let highest = ids.iter().copied().max_by(|&a, &b| {
                let za = top(a).map_or(f32::MIN, |b| b.maxs.z);
                let zb = top(b).map_or(f32::MIN, |b| b.maxs.z);
                za.total_cmp(&zb).then(b.cmp(&a))
            });
            let mut chosen = None;
            for attempt in 0..3 {
                let target = if attempt == 0 && rng.random_bool(0.5) {
                    highest
                } else if ids.is_empty() {
                    None
                } else {
                    Some(ids[rng.random_range(0..ids.len())])
                };
                let Some((target, b)) = target.and_then(|t| top(t).map(|b| (t, b))) else {
                    continue;
                };
                let c = b.center();
                let mut n = || -> f32 { rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng) };
                let (x, y) = (c.x + n() * spec.align_error, c.y + n() * spec.align_error);
                let shot = take(renderer, Pose::aligned(scene, Point3::new(x, y, height), yaw, target))?;
                let seen = visible_enough(&shot).contains(&target);
                chosen = Some((shot, target, seen));
                if seen {
                    break;
                }
            }
            match chosen {
                Some((shot, target, true)) => (shot, vec![target]),
                // Nothing to keep in the block: the image becomes a home view instead (the
                // manifest says which view an image is).
                _ => {
                    let shot = take(renderer, Pose::home(scene, Point3::new(hx, hy, height), yaw))?;
                    let labelled = covering(&shot.visible(), spec.min_pixels, spec.coverage);
                    (shot, labelled)
                }
            }
        }
    };
    Ok(Seen {
        pile,
        shot,
        labelled,
        rng,
    })
}

#[cfg(test)]
mod tests;
