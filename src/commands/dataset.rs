//! `pmsgp dataset`: writes a grasp-detection dataset (see [`crate::dataset`]) into a folder,
//! in parallel over images, resumable.
//!
//! The folder holds `dataset.json` (the resolved request and the build, written first),
//! `<group>/<id>_*` (Jacquard's five files per image) and `manifest.csv` (a row per finished
//! image). Rows are appended as images finish, so an interrupted run leaves every finished
//! image listed; `--resume` with the same request makes only the others, and the manifest is
//! rewritten in id order at the end, so the folder is the same on any number of threads and
//! whether or not it was resumed.

use crate::catalog::store::MeshStore;
use crate::catalog::{source_for, ObjectSource};
use crate::dataset::label::Labels;
use crate::dataset::{make, scene_for, see, write, DatasetSpec, Image, ImagePlan, ManifestRow, MeshSplit};
use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::provenance::Build;
use crate::render::{choose, RendererChoice};
use crate::scene::Scene;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// What the user asked for.
#[derive(Debug, Clone)]
pub struct DatasetRequest {
    pub scenes: Vec<PathBuf>,
    pub images: u32,
    pub seed: u64,
    pub mesh_dir: Option<PathBuf>,
    /// Images of imported objects, after the procedural ones.
    pub mesh_images: u32,
    /// Their split: `objects` (never trained on) or `train` and `test` as procedural images.
    pub mesh_split: MeshSplit,
    pub spec: DatasetSpec,
    pub renderer: RendererChoice,
    pub resume: bool,
    pub out: PathBuf,
    /// Where imported meshes' decompositions are kept (not part of the dataset's request).
    pub cache: MeshStore,
}

/// `dataset.json`: everything that decides the images. A resumed run must match it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct DatasetJson {
    scenes: Vec<PathBuf>,
    scene_names: Vec<String>,
    images: u32,
    mesh_dir: Option<PathBuf>,
    mesh_images: u32,
    /// Absent for the default (`objects`), so a request made before the key existed reads the
    /// same and resumes.
    #[serde(default, skip_serializing_if = "MeshSplit::is_objects")]
    mesh_split: MeshSplit,
    seed: u64,
    spec: DatasetSpec,
    renderer: String,
    build: Build,
    /// How completely the images are labelled, measured once they are all made (absent while
    /// the dataset is being made, and not part of the request a resume must match).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    completeness: Option<BTreeMap<String, Completeness>>,
}

/// Of the pixels showing an object, the share showing one that was labelled (candidates tried
/// on it); the rest are in the images' `_ignore.png`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Completeness {
    images: u32,
    object_pixels: u64,
    labelled_pixels: u64,
    labelled_share: f64,
}

impl Completeness {
    /// By setting (`lone`, `pile`) and by setting and view (`pile_home`, ...).
    fn of<'a>(rows: impl Iterator<Item = &'a ManifestRow>) -> BTreeMap<String, Completeness> {
        let mut out: BTreeMap<String, Completeness> = BTreeMap::new();
        for row in rows {
            for key in [row.setting.clone(), format!("{}_{}", row.setting, row.view)] {
                let c = out.entry(key).or_insert(Completeness {
                    images: 0,
                    object_pixels: 0,
                    labelled_pixels: 0,
                    labelled_share: 0.0,
                });
                c.images += 1;
                c.object_pixels += row.object_pixels as u64;
                c.labelled_pixels += row.labelled_pixels as u64;
                c.labelled_share = c.labelled_pixels as f64 / c.object_pixels.max(1) as f64;
            }
        }
        out
    }
}

/// What the command reports while it goes.
pub enum Progress<'a> {
    /// `resumed` images are done; `pictures` more are labelled and only need their pictures.
    Started {
        images: u32,
        resumed: u32,
        pictures: u32,
    },
    Image {
        row: &'a ManifestRow,
    },
}

#[derive(Debug)]
pub struct DatasetOutcome {
    pub images: u32,
    /// Images found done (pictures included).
    pub resumed: u32,
    /// Of those, the labelled ones whose pictures were made again.
    pub pictures: u32,
    pub positives: u64,
    pub candidates: u64,
    pub renderer: &'static str,
    pub device: String,
    pub fallback: Option<String>,
    pub wall_s: f64,
    pub out: PathBuf,
}

/// Makes the dataset. Every input error (scene files, numbers, a resume that does not match) is
/// found before an image is made.
pub fn run(req: &DatasetRequest, progress: &(dyn Fn(Progress) + Sync)) -> Result<DatasetOutcome> {
    let start = Instant::now();
    let scenes = check(req)?;
    let (probe, fallback) = choose(req.renderer)?;
    let json = DatasetJson {
        scenes: req.scenes.clone(),
        scene_names: scenes.iter().map(|s| s.name.clone()).collect(),
        images: req.images,
        mesh_dir: req.mesh_dir.clone(),
        mesh_images: req.mesh_images,
        mesh_split: req.mesh_split,
        seed: req.seed,
        spec: req.spec.clone(),
        renderer: probe.name().to_string(),
        build: Build::current(),
        completeness: None,
    };
    let (renderer, device) = (probe.name(), probe.device());
    drop(probe);
    let plans = ImagePlan::all_in(
        req.seed,
        scenes.len(),
        req.images,
        req.mesh_images,
        req.mesh_split,
        &req.spec,
    );
    // Before anything is written: a mesh folder that cannot be read fails here.
    let sources = Sources::load(&scenes, &plans, req.mesh_dir.as_ref(), &req.cache)?;
    let manifest = req.out.join("manifest.csv");
    let done = if req.resume {
        resumed(&req.out, &json)?
    } else {
        fresh(&req.out)?
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::Internal(format!("dataset.json: {e}")))?;
    write_atomic(&req.out.join("dataset.json"), format!("{text}\n").as_bytes())?;
    // Labelled images whose pictures are missing (a label record carried to a new machine, or
    // pictures deleted to save space) are seen again, not labelled again.
    let work: Vec<(&ImagePlan, Option<&ManifestRow>)> = plans
        .iter()
        .filter_map(|p| match done.get(&p.id()) {
            None => Some((p, None)),
            Some(row) if !pictured(&req.out, row) => Some((p, Some(row))),
            Some(_) => None,
        })
        .collect();
    let pictures = work.iter().filter(|(_, row)| row.is_some()).count() as u32;
    progress(Progress::Started {
        images: plans.len() as u32,
        resumed: done.len() as u32 - pictures,
        pictures,
    });
    let log = Mutex::new(append_log(&manifest, done.values())?);
    let rows = Mutex::new(done.clone());
    work.par_iter()
        .map_init(
            || choose(req.renderer).map(|(r, _)| r),
            |renderer, &(plan, kept)| -> Result<()> {
                let renderer = renderer.as_mut().map_err(|e| Error::Runtime(e.to_string()))?;
                let scene = scene_for(&scenes[plan.scene], plan, req.mesh_dir.as_ref())?;
                if let Some(kept) = kept {
                    picture_again(req, &scene, sources.of(plan)?, plan, kept, renderer.as_mut(), &manifest)?;
                    progress(Progress::Image { row: kept });
                    return Ok(());
                }
                let image = make(&scene, sources.of(plan)?, plan, &req.spec, renderer.as_mut())?;
                let row = row_of(&image, &scene, plan);
                let folder = req.out.join(&row.group);
                ensure_dir(&folder)?;
                write::write_image(&folder, &row.id, &image.shot, &image.labelled, &image.labels.positives)?;
                let line = csv_line(&row, false)?;
                {
                    let mut log = log.lock().map_err(|_| Error::Internal("manifest lock".into()))?;
                    log.write_all(&line)
                        .and_then(|_| log.flush())
                        .map_err(|e| Error::io(&manifest, e))?;
                }
                progress(Progress::Image { row: &row });
                rows.lock()
                    .map_err(|_| Error::Internal("manifest lock".into()))?
                    .insert(row.id.clone(), row);
                Ok(())
            },
        )
        .collect::<Result<Vec<()>>>()?;
    drop(log);
    let rows = rows.into_inner().map_err(|_| Error::Internal("manifest lock".into()))?;
    let mut all = Vec::new();
    for (k, row) in rows.values().enumerate() {
        all.extend(csv_line(row, k == 0)?);
    }
    write_atomic(&manifest, &all)?;
    let json = DatasetJson {
        completeness: Some(Completeness::of(rows.values())),
        ..json
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::Internal(format!("dataset.json: {e}")))?;
    write_atomic(&req.out.join("dataset.json"), format!("{text}\n").as_bytes())?;
    Ok(DatasetOutcome {
        images: rows.len() as u32,
        resumed: done.len() as u32 - pictures,
        pictures,
        positives: rows.values().map(|r| r.positives as u64).sum(),
        candidates: rows.values().map(|r| r.candidates as u64).sum(),
        renderer,
        device,
        fallback,
        wall_s: start.elapsed().as_secs_f64(),
        out: req.out.clone(),
    })
}

/// The request's scenes, loaded, and its numbers checked.
fn check(req: &DatasetRequest) -> Result<Vec<Scene>> {
    let bad = |name: &str, message: String| Error::Argument {
        name: name.into(),
        message,
    };
    if req.scenes.is_empty() {
        return Err(bad("scenes", "give at least one scene file".into()));
    }
    if req.images == 0 && req.mesh_images == 0 {
        return Err(bad("images", "must be at least 1".into()));
    }
    if req.mesh_images > 0 && req.mesh_dir.is_none() {
        return Err(bad("mesh_images", "needs --mesh-dir".into()));
    }
    let s = &req.spec;
    if !(32..=2048).contains(&s.image_size) {
        return Err(bad("image_size", format!("{} is outside 32-2048 pixels", s.image_size)));
    }
    if s.candidates == 0 {
        return Err(bad("candidates", "must be at least 1".into()));
    }
    for (name, v) in [
        ("lone_fraction", s.lone_fraction),
        ("aligned_fraction", s.aligned_fraction),
        ("coverage", s.coverage),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(bad(name, format!("{v} is not a fraction in [0, 1]")));
        }
    }
    let scenes = req.scenes.iter().map(Scene::load).collect::<Result<Vec<_>>>()?;
    // A --mesh-dir gets the checks `pmsgp pile --mesh-dir` makes when [`Sources::load`] reads
    // it, before anything is written.
    Ok(scenes)
}

/// The object sources the images draw from, each loaded once per distinct origin and mesh
/// settings. A mesh folder's source decomposes each mesh once, when an image first draws it;
/// when each image loaded its own folder, that was about 75 core-seconds of an imported image.
struct Sources {
    /// By (scene index, imported).
    by_image: BTreeMap<(usize, bool), Arc<dyn ObjectSource>>,
}

impl Sources {
    fn load(scenes: &[Scene], plans: &[ImagePlan], mesh_dir: Option<&PathBuf>, store: &MeshStore) -> Result<Sources> {
        let mut by_origin: BTreeMap<String, Arc<dyn ObjectSource>> = BTreeMap::new();
        let mut by_image = BTreeMap::new();
        for plan in plans {
            let slot = (plan.scene, plan.imported);
            if by_image.contains_key(&slot) {
                continue;
            }
            let scene = scene_for(&scenes[plan.scene], plan, mesh_dir)?;
            // A source depends on where the objects come from and the mesh settings, not on
            // how many are drawn (a lone image draws one from the same source).
            let mut settings = scene.spec.objects.clone();
            settings.count = 0;
            let origin = format!(
                "{:?} {}",
                scene.source,
                serde_json::to_string(&settings).map_err(|e| Error::Internal(format!("objects spec: {e}")))?
            );
            let source = match by_origin.get(&origin) {
                Some(s) => Arc::clone(s),
                None => {
                    let s: Arc<dyn ObjectSource> = Arc::from(source_for(&scene, store)?);
                    by_origin.insert(origin, Arc::clone(&s));
                    s
                }
            };
            by_image.insert(slot, source);
        }
        Ok(Sources { by_image })
    }

    fn of(&self, plan: &ImagePlan) -> Result<&dyn ObjectSource> {
        self.by_image
            .get(&(plan.scene, plan.imported))
            .map(|s| s.as_ref())
            .ok_or_else(|| Error::Internal(format!("image {}: no object source", plan.id())))
    }
}

/// A new dataset folder: refuses one that already holds a dataset (it would be mixed).
fn fresh(out: &Path) -> Result<BTreeMap<String, ManifestRow>> {
    let json = out.join("dataset.json");
    if json.exists() {
        return Err(Error::Dataset {
            file: json,
            message: "a dataset is already here: pass --resume to carry it on, or another --out".into(),
        });
    }
    ensure_dir(out)?;
    Ok(BTreeMap::new())
}

/// The finished images of an interrupted dataset made by the same request and build.
fn resumed(out: &Path, json: &DatasetJson) -> Result<BTreeMap<String, ManifestRow>> {
    let file = out.join("dataset.json");
    if !file.exists() {
        ensure_dir(out)?;
        return Ok(BTreeMap::new());
    }
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    let old: DatasetJson = serde_json::from_str(&text).map_err(|e| Error::Dataset {
        file: file.clone(),
        message: format!("not a dataset request: {e}"),
    })?;
    let old = DatasetJson {
        completeness: None,
        ..old
    };
    if &old != json {
        let (key, asked, here) = first_difference(json, &old, "request");
        return Err(Error::Dataset {
            file,
            message: format!(
                "made with a different `{key}` ({here} here, {asked} asked): --resume carries on only the same request with the same build"
            ),
        });
    }
    let manifest = out.join("manifest.csv");
    let mut rows = BTreeMap::new();
    if manifest.exists() {
        let mut reader = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(&manifest)
            .map_err(|e| Error::Dataset {
                file: manifest.clone(),
                message: e.to_string(),
            })?;
        // A row cut short by the interruption does not parse; its image is made again.
        for row in reader.deserialize::<ManifestRow>().flatten() {
            let complete = out.join(&row.group).join(format!("{}_grasps.txt", row.id)).exists();
            if complete {
                rows.insert(row.id.clone(), row);
            }
        }
    }
    Ok(rows)
}

/// Whether every picture of a labelled image is on disk (each is written whole, so one that is
/// there is complete).
fn pictured(out: &Path, row: &ManifestRow) -> bool {
    let folder = out.join(&row.group);
    write::PICTURES
        .iter()
        .all(|p| folder.join(format!("{}_{p}", row.id)).exists())
}

/// Makes the pictures of a labelled image again: its pile and view, with the same draws, and its
/// labels read back from its `_grasps.txt`. The view must come out as the one labelled (the
/// manifest's row, pixel counts and camera included, the same to the last digit), or the labels
/// would describe another picture: a build that builds piles or views differently is refused.
fn picture_again(
    req: &DatasetRequest,
    scene: &Scene,
    source: &dyn ObjectSource,
    plan: &ImagePlan,
    kept: &ManifestRow,
    renderer: &mut dyn crate::render::Renderer,
    manifest: &Path,
) -> Result<()> {
    let folder = req.out.join(&kept.group);
    let grasps_file = folder.join(format!("{}_grasps.txt", kept.id));
    let text = std::fs::read_to_string(&grasps_file).map_err(|e| Error::io(&grasps_file, e))?;
    let labels = Labels {
        positives: write::parse_grasps(&grasps_file, &text)?,
        tried: kept.candidates,
        faults: kept.faults,
    };
    let image = see(scene, source, plan, &req.spec, renderer)?.with(plan, labels);
    let row = row_of(&image, scene, plan);
    if csv_line(&row, true)? != csv_line(kept, true)? {
        let (key, now, then) = first_difference(&row, kept, "row");
        return Err(Error::Dataset {
            file: manifest.to_path_buf(),
            message: format!(
                "image {}: seen again, its `{key}` is {now} where the labels were made on {then}: its pictures need the build that labelled it (dataset.json's `build`)",
                kept.id
            ),
        });
    }
    ensure_dir(&folder)?;
    write::write_pictures(&folder, &kept.id, &image.shot, &image.labelled)
}

/// The first key (alphabetically, as serde_json orders them) where `a` and `b` differ, with
/// each one's value as JSON; `whole` names it when no single key does.
fn first_difference<T: Serialize>(a: &T, b: &T, whole: &str) -> (String, String, String) {
    let (a, b) = (
        serde_json::to_value(a).unwrap_or_default(),
        serde_json::to_value(b).unwrap_or_default(),
    );
    // Keys of either side: a key one side leaves out (a default not written) differs too.
    let keys = |v: &serde_json::Value| {
        v.as_object()
            .map(|o| o.keys().cloned().collect::<Vec<_>>())
            .unwrap_or_default()
    };
    let mut all = keys(&a);
    all.extend(keys(&b));
    all.sort();
    all.dedup();
    let key = all
        .into_iter()
        .find(|k| a.get(k.as_str()) != b.get(k.as_str()))
        .unwrap_or_else(|| whole.to_string());
    let value = |v: &serde_json::Value| v.get(&key).map(|v| v.to_string()).unwrap_or_default();
    (key.clone(), value(&a), value(&b))
}

/// Opens the manifest for appending, rewritten with `rows` (a header and the finished images).
fn append_log<'a>(path: &Path, rows: impl Iterator<Item = &'a ManifestRow>) -> Result<std::fs::File> {
    let mut bytes = Vec::new();
    for (k, row) in rows.enumerate() {
        bytes.extend(csv_line(row, k == 0)?);
    }
    if bytes.is_empty() {
        bytes.extend(format!("{}\n", crate::dataset::MANIFEST_HEADER).as_bytes());
    }
    write_atomic(path, &bytes)?;
    std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| Error::io(path, e))
}

fn csv_line(row: &ManifestRow, header: bool) -> Result<Vec<u8>> {
    let mut w = csv::WriterBuilder::new().has_headers(header).from_writer(Vec::new());
    w.serialize(row)
        .map_err(|e| Error::Internal(format!("manifest row: {e}")))?;
    w.into_inner()
        .map_err(|e| Error::Internal(format!("manifest row: {e}")))
}

fn row_of(image: &Image, scene: &Scene, plan: &ImagePlan) -> ManifestRow {
    let camera = &image.shot.pose.camera;
    let (object_pixels, labelled_pixels) = image.pixels();
    let axis = camera.world_from_camera.rotation * nalgebra::Vector3::x();
    ManifestRow {
        id: plan.id(),
        group: plan.group(scene),
        scene: scene.name.clone(),
        seed: plan.seed,
        objects: image.objects,
        view: image.shot.pose.kind.name().into(),
        split: plan.split.name().into(),
        candidates: image.labels.tried,
        positives: image.labels.positives.len() as u32,
        size: image.shot.size,
        setting: plan.setting.name().into(),
        labelled: image
            .labelled
            .iter()
            .map(|id| id.to_string())
            .collect::<Vec<_>>()
            .join(";"),
        faults: image.labels.faults,
        camera_height: camera.position().z,
        camera_yaw_deg: axis.y.atan2(axis.x).to_degrees(),
        fx: image.shot.fx(),
        object_pixels,
        labelled_pixels,
    }
}
