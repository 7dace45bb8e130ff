//! The object catalog: the four procedural categories of the paper and imported user objects.
//!
//! An [`ObjectModel`] is everything the world and the renderer need to instantiate an object:
//! rigid parts (collision shape, visual mesh, mass, friction), joints between parts (ragdolls),
//! and appearance (colour, texture parameters). Models are generated deterministically from
//! (seed, object index); see [`crate::rng`].
//!
//! Object sources are swappable behind [`ObjectSource`], chosen by name through [`source_for`].

mod household;
pub mod import;
mod ragdoll;
pub mod shapes;
mod snack;
pub mod store;
mod toy;

pub use crate::category::Category;
pub use shapes::VisualMesh;

use crate::error::Result;
use crate::rng::{rng_for, Rng, Stream};
use crate::scene::{ObjectSource as SourceSpec, Scene};
use nalgebra::{Isometry3, Point3};
use parry3d::shape::SharedShape;
use rand::seq::SliceRandom;
use rand::Rng as _;
use serde::Serialize;
use std::sync::Arc;

/// Surface texture parameters, stored with the object and drawn by the renderer.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Texture {
    /// One flat colour.
    Plain,
    /// A busy multi-colour print (snack packaging): `pattern` laid out with features of about
    /// `feature_size` metres in colours drawn from `palette`, placed by `seed`. This is what makes
    /// single-point segmentation fail, so it must be really busy: 4+ saturated, distinct colours.
    Busy {
        pattern: Pattern,
        palette: Vec<[u8; 3]>,
        feature_size: f32,
        seed: u64,
    },
}

/// Families of busy prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pattern {
    Stripes,
    Checker,
    Blobs,
    Patches,
}

/// How an object looks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Appearance {
    /// Base colour, sRGB.
    pub color: [u8; 3],
    pub texture: Texture,
}

/// One rigid body of an object.
#[derive(Debug, Clone)]
pub struct Part {
    /// Pose of the part in the object frame at rest.
    pub pose: Isometry3<f32>,
    /// Collision shape in the part frame: a convex shape or a compound of convex pieces.
    pub shape: SharedShape,
    /// What the renderer draws, in the part frame. Shared between instances of one mesh.
    pub visual: Arc<VisualMesh>,
    /// Mass in kg (> 0, finite).
    pub mass: f32,
    /// Coulomb friction coefficient.
    pub friction: f32,
    pub restitution: f32,
    /// Velocity damping; plush ragdolls absorb energy.
    pub linear_damping: f32,
    pub angular_damping: f32,
}

/// A compliant ball joint between two parts (a ragdoll's hip).
#[derive(Debug, Clone, PartialEq)]
pub struct Joint {
    pub parent: usize,
    pub child: usize,
    /// The joint's anchor in the object frame at rest.
    pub anchor: Point3<f32>,
    /// Angular stiffness pulling the child back to its rest pose and angular damping, both
    /// per unit inertia (rapier's acceleration-based motor model: 1/s^2 and 1/s).
    pub stiffness: f32,
    pub damping: f32,
}

/// Everything needed to instantiate one object.
#[derive(Debug, Clone)]
pub struct ObjectModel {
    pub category: Category,
    /// A readable name: family and index for procedural objects (`household/mug-7`), the file
    /// stem for imported ones.
    pub name: String,
    /// Parts; part 0 is the root, whose pose is the object's pose.
    pub parts: Vec<Part>,
    pub joints: Vec<Joint>,
    pub appearance: Appearance,
    /// How the collision shape was made when the usual way failed (imported meshes only), e.g.
    /// `convex hull (after VHACD at resolution 64: panicked: ...)`; None for every other object.
    pub collision_fallback: Option<String>,
}

impl ObjectModel {
    /// Total mass in kg.
    pub fn mass(&self) -> f32 {
        self.parts.iter().map(|p| p.mass).sum()
    }

    /// Total collision volume in m^3.
    pub fn volume(&self) -> f32 {
        self.parts.iter().map(|p| shapes::volume(p.shape.as_ref())).sum()
    }

    /// Radius of a sphere about the object origin that contains every part.
    pub fn bounding_radius(&self) -> f32 {
        self.parts
            .iter()
            .map(|p| {
                let aabb = p.shape.compute_aabb(&p.pose);
                aabb.vertices().iter().map(|v| v.coords.norm()).fold(0.0, f32::max)
            })
            .fold(0.0, f32::max)
    }

    /// The narrowest grasp this object offers a top-down parallel-jaw gripper, in metres: over
    /// its convex pieces, the smallest second-smallest extent (the object rests on its smallest
    /// extent, and the jaws close across the next one). Graspable by the default 84 mm gripper
    /// when this is under 0.084 less the finger clearance.
    pub fn min_grasp_width(&self) -> f32 {
        self.parts
            .iter()
            .flat_map(|p| {
                shapes::convex_pieces(&p.shape)
                    .into_iter()
                    .map(move |(q, s)| (p.pose * q, s))
            })
            .map(|(pose, s)| shapes::sorted_extents(&pose, s.as_ref())[1])
            .fold(f32::INFINITY, f32::min)
    }
}

/// Widest grasp a generated object may need: the default 84 mm stroke less 4 mm of clearance.
pub const MAX_GRASP_WIDTH: f32 = 0.080;

/// A single-part object: the common case.
pub(crate) fn rigid(
    category: Category,
    name: String,
    shape: SharedShape,
    mass: f32,
    friction: f32,
    appearance: Appearance,
) -> ObjectModel {
    let visual = Arc::new(VisualMesh::of_shape(shape.as_ref()));
    ObjectModel {
        category,
        name,
        parts: vec![Part {
            pose: Isometry3::identity(),
            shape,
            visual,
            mass,
            friction,
            restitution: 0.05,
            linear_damping: 0.05,
            angular_damping: 3.0,
        }],
        joints: vec![],
        appearance,
        collision_fallback: None,
    }
}

/// Generates object `index` of `category` from the experiment seed.
pub fn procedural(category: Category, seed: u64, index: u64) -> Result<ObjectModel> {
    let mut rng = rng_for(seed, Stream::Catalog, index);
    match category {
        Category::Ragdolls => ragdoll::generate(&mut rng, index),
        Category::Snacks => snack::generate(&mut rng, index),
        Category::Toys => toy::generate(&mut rng, index),
        Category::Household => household::generate(&mut rng, index),
        Category::Mesh => Err(crate::error::Error::Internal(
            "`mesh` is not a procedural category".into(),
        )),
    }
}

/// Splits `count` objects among weighted categories by largest remainder, so that counts are
/// exact (1:1 of 20 gives 10 + 10) rather than sampled. Ties go to the earlier category.
pub fn apportion(weights: &[(Category, f64)], count: u32) -> Vec<(Category, u32)> {
    let total: f64 = weights.iter().map(|(_, w)| w).sum();
    let quotas: Vec<f64> = weights.iter().map(|(_, w)| w / total * count as f64).collect();
    let mut counts: Vec<u32> = quotas.iter().map(|q| q.floor() as u32).collect();
    let mut left = count - counts.iter().sum::<u32>();
    let mut order: Vec<usize> = (0..weights.len()).collect();
    order.sort_by(|&a, &b| {
        (quotas[b] - quotas[b].floor())
            .total_cmp(&(quotas[a] - quotas[a].floor()))
            .then(a.cmp(&b))
    });
    for i in order {
        if left == 0 {
            break;
        }
        if weights[i].1 > 0.0 {
            counts[i] += 1;
            left -= 1;
        }
    }
    weights.iter().map(|(c, _)| *c).zip(counts).collect()
}

/// Where a scene's objects come from. Implementations are chosen by name ([`source_for`]); the
/// name is recorded in result files.
pub trait ObjectSource: Send + Sync {
    /// The registry name.
    fn name(&self) -> &'static str;
    /// `count` objects for the experiment seed, in drop order.
    fn objects(&self, count: u32, seed: u64) -> Result<Vec<ObjectModel>>;
    /// SHA-256 of every file the objects are read from, by path: part of what decides a run's
    /// results. Empty for generated objects.
    fn inputs(&self) -> std::collections::BTreeMap<String, String> {
        Default::default()
    }
    /// One line per object file whose collision shape needed a fallback (`FILE: what was used`),
    /// among the objects made so far (a source may make its objects when they are drawn).
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    /// Makes every object the source can give now, so [`ObjectSource::notes`] covers them all
    /// (`pmsgp check`).
    fn load_all(&self) -> Result<()> {
        Ok(())
    }
}

/// The procedural categories in fixed proportions.
pub struct ProceduralSource {
    pub weights: Vec<(Category, f64)>,
}

impl ObjectSource for ProceduralSource {
    fn name(&self) -> &'static str {
        "procedural"
    }

    fn objects(&self, count: u32, seed: u64) -> Result<Vec<ObjectModel>> {
        let mut slots: Vec<Category> = apportion(&self.weights, count)
            .into_iter()
            .flat_map(|(c, n)| std::iter::repeat_n(c, n as usize))
            .collect();
        // Interleave categories so a mixed pile is mixed throughout, not layered.
        slots.shuffle(&mut rng_for(seed, Stream::Mix, 0));
        slots
            .iter()
            .enumerate()
            .map(|(i, &c)| procedural(c, seed, i as u64))
            .collect()
    }
}

/// Names of the object sources, as they appear in result files.
pub const SOURCES: [&str; 2] = ["procedural", "mesh-dir"];

/// The object source a scene asks for. A mesh folder is scanned (and its meshes checked) here,
/// so bad files are reported before any simulation starts; `store` keeps its meshes'
/// decompositions between runs ([`store::MeshStore`]).
pub fn source_for(scene: &Scene, store: &store::MeshStore) -> Result<Box<dyn ObjectSource>> {
    Ok(match &scene.source {
        SourceSpec::Procedural(weights) => Box::new(ProceduralSource {
            weights: weights.clone(),
        }),
        SourceSpec::MeshDir(dir) => Box::new(import::MeshDirSource::load(dir, &scene.spec.objects, store)?),
    })
}

// Small sampling helpers shared by the category generators.
pub(crate) fn uniform(rng: &mut Rng, lo: f32, hi: f32) -> f32 {
    rng.random_range(lo..=hi)
}

/// A saturated colour from a hue in [0, 1).
pub(crate) fn hsv(h: f32, s: f32, v: f32) -> [u8; 3] {
    let h6 = (h.rem_euclid(1.0)) * 6.0;
    let c = v * s;
    let x = c * (1.0 - ((h6 % 2.0) - 1.0).abs());
    let (r, g, b) = match h6 as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [
        ((r + m) * 255.0).round() as u8,
        ((g + m) * 255.0).round() as u8,
        ((b + m) * 255.0).round() as u8,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apportion_is_exact_for_equal_weights() {
        let a = apportion(&[(Category::Snacks, 1.0), (Category::Household, 1.0)], 20);
        assert_eq!(a, vec![(Category::Snacks, 10), (Category::Household, 10)]);
        let b = apportion(&[(Category::Snacks, 1.0), (Category::Household, 1.0)], 7);
        assert_eq!(b.iter().map(|x| x.1).sum::<u32>(), 7);
    }

    #[test]
    fn apportion_never_gives_zero_weight_objects() {
        let a = apportion(&[(Category::Toys, 0.0), (Category::Snacks, 3.0)], 5);
        assert_eq!(a, vec![(Category::Toys, 0), (Category::Snacks, 5)]);
    }

    #[test]
    fn every_category_yields_valid_graspable_bodies() {
        for cat in Category::ALL {
            for i in 0..40 {
                let m = procedural(cat, 11, i).unwrap();
                assert_eq!(m.category, cat);
                assert!(!m.parts.is_empty());
                for p in &m.parts {
                    assert!(p.mass.is_finite() && p.mass > 0.0, "{}: mass {}", m.name, p.mass);
                    let v = shapes::volume(p.shape.as_ref());
                    assert!(v.is_finite() && v > 0.0, "{}: volume {v}", m.name);
                    assert!(p.friction.is_finite() && p.friction > 0.0);
                    assert!(!p.visual.indices.is_empty(), "{}: no visual triangles", m.name);
                    assert!(p.visual.vertices.iter().all(|v| v.coords.iter().all(|c| c.is_finite())));
                }
                for j in &m.joints {
                    assert!(j.parent < m.parts.len() && j.child < m.parts.len() && j.parent != j.child);
                }
                assert!(
                    m.min_grasp_width() <= MAX_GRASP_WIDTH,
                    "{}: narrowest grasp {} m",
                    m.name,
                    m.min_grasp_width()
                );
                assert!(m.bounding_radius() < 0.20, "{}: radius {}", m.name, m.bounding_radius());
            }
        }
    }

    #[test]
    fn generation_is_a_function_of_seed_and_index() {
        for cat in Category::ALL {
            let a = procedural(cat, 3, 5).unwrap();
            let b = procedural(cat, 3, 5).unwrap();
            assert_eq!(a.name, b.name);
            assert_eq!(a.appearance, b.appearance);
            assert_eq!(a.parts[0].visual, b.parts[0].visual);
            let c = procedural(cat, 4, 5).unwrap();
            assert_ne!(a.parts[0].visual, c.parts[0].visual, "{cat:?}: seed has no effect");
        }
    }

    #[test]
    fn categories_differ_in_their_physical_traits() {
        let mean_friction = |c: Category| {
            (0..30)
                .map(|i| procedural(c, 1, i).unwrap().parts[0].friction)
                .sum::<f32>()
                / 30.0
        };
        // Ragdolls are high-friction and forgiving, household goods smooth.
        assert!(mean_friction(Category::Ragdolls) > 0.9);
        assert!(mean_friction(Category::Household) < 0.5);
        // Ragdolls are articulated; rigid categories are one body.
        assert!((0..10).all(|i| {
            let m = procedural(Category::Ragdolls, 1, i).unwrap();
            m.parts.len() >= 2 && m.joints.len() == m.parts.len() - 1
        }));
        assert!((0..10).all(|i| procedural(Category::Toys, 1, i).unwrap().parts.len() == 1));
    }

    #[test]
    fn snacks_are_busy_and_household_goods_include_non_convex_shapes() {
        for i in 0..20 {
            match procedural(Category::Snacks, 2, i).unwrap().appearance.texture {
                Texture::Busy { palette, .. } => assert!(palette.len() >= 4),
                t => panic!("snack {i} has texture {t:?}"),
            }
        }
        let non_convex = (0..40)
            .filter(|&i| {
                let m = procedural(Category::Household, 2, i).unwrap();
                shapes::convex_pieces(&m.parts[0].shape).len() > 1
            })
            .count();
        assert!(
            non_convex >= 10,
            "only {non_convex} of 40 household goods are decomposed"
        );
    }
}
