//! Ragdolls: plush toys, the paper's easiest category. Articulated: an upper body (torso, head,
//! arms) and the legs, joined at the hip by a damped ball joint, so a doll bends and drapes
//! over the pile; high friction and strong damping make them forgiving to grasp.
//!
//! Why two bodies and not six: with a joint per limb, 50 dolls in a pile trembled without end
//! (rapier's impulse joints between a torso and 5 g limbs under load never converged; the
//! reduced-coordinate multibody joints were 10x slower and no better). One hip joint keeps
//! the articulation that matters for a grasp (a doll folds and hangs) and settles.

use super::{hsv, uniform, Appearance, Category, Joint, ObjectModel, Part, Texture, VisualMesh};
use crate::error::Result;
use crate::rng::Rng;
use nalgebra::{Isometry3, Point3};
use parry3d::shape::SharedShape;
use rand::Rng as _;
use std::sync::Arc;

pub(super) fn generate(rng: &mut Rng, index: u64) -> Result<ObjectModel> {
    let torso_half = uniform(rng, 0.02, 0.035);
    let torso_r = uniform(rng, 0.022, 0.032);
    let head_r = uniform(rng, 0.022, 0.032);
    let arm_r = uniform(rng, 0.010, 0.015);
    let arm_half = uniform(rng, 0.015, 0.03);
    let leg_r = uniform(rng, 0.012, 0.018);
    let leg_half = uniform(rng, 0.02, 0.035);
    let total_mass = uniform(rng, 0.06, 0.20);
    let friction = uniform(rng, 1.0, 1.3);
    let color = hsv(rng.random(), uniform(rng, 0.3, 0.5), uniform(rng, 0.8, 0.95));

    // Object frame: the doll lies along x (head at +x), arms along y.
    let head_x = torso_half + torso_r + 0.8 * head_r;
    let arm_y = torso_r + arm_half + 0.5 * arm_r;
    let leg_x = -(torso_half + 0.6 * torso_r + leg_half + 0.5 * leg_r);
    // Legs side by side without touching: they are not jointed to each other, so an overlap
    // at rest would push them apart explosively.
    let leg_y = leg_r + 0.001;
    let x = |v: f32| Point3::new(v, 0.0, 0.0);
    let y = |v: f32| Point3::new(0.0, v, 0.0);
    let capsule_x = |h: f32, r: f32| SharedShape::capsule(x(-h), x(h), r);
    let capsule_y = |h: f32, r: f32| SharedShape::capsule(y(-h), y(h), r);
    // Upper body: torso, head and arms are one stuffed piece; the legs hang from the hip.
    let upper = SharedShape::compound(vec![
        (Isometry3::identity(), capsule_x(torso_half, torso_r)),
        (Isometry3::translation(head_x, 0.0, 0.0), SharedShape::ball(head_r)),
        (
            Isometry3::translation(0.6 * torso_half, arm_y, 0.0),
            capsule_y(arm_half, arm_r),
        ),
        (
            Isometry3::translation(0.6 * torso_half, -arm_y, 0.0),
            capsule_y(arm_half, arm_r),
        ),
    ]);
    let hip = Point3::new(-torso_half - 0.6 * torso_r, 0.0, 0.0);
    let legs = SharedShape::compound(vec![
        (
            Isometry3::translation(leg_x - hip.x, leg_y, 0.0),
            capsule_x(leg_half, leg_r),
        ),
        (
            Isometry3::translation(leg_x - hip.x, -leg_y, 0.0),
            capsule_x(leg_half, leg_r),
        ),
    ]);
    let specs = [
        (Isometry3::identity(), upper),
        (Isometry3::translation(hip.x, 0.0, 0.0), legs),
    ];
    let volumes: Vec<f32> = specs.iter().map(|(_, s)| super::shapes::volume(s.as_ref())).collect();
    let total_volume: f32 = volumes.iter().sum();
    let parts = specs
        .into_iter()
        .zip(volumes)
        .map(|((pose, shape), v)| Part {
            pose,
            visual: Arc::new(VisualMesh::of_shape(shape.as_ref())),
            shape,
            mass: total_mass * v / total_volume,
            friction,
            restitution: 0.0,
            linear_damping: 0.5,
            angular_damping: 1.0,
        })
        .collect();

    // The hip is a free ball joint with joint friction (velocity damping, no spring): the legs
    // flop wherever they are pushed and stay there.
    let joints = vec![Joint {
        parent: 0,
        child: 1,
        anchor: hip,
        stiffness: 0.0,
        damping: 20.0,
    }];
    Ok(ObjectModel {
        category: Category::Ragdolls,
        name: format!("ragdolls/plush-{index}"),
        parts,
        joints,
        appearance: Appearance {
            color,
            texture: Texture::Plain,
        },
        collision_fallback: None,
    })
}
