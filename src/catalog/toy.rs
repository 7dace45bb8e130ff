//! Toys: rigid compound shapes (L, T, cross, dumbbell, ring, star) in bright colours. Each is
//! one body made of several convex pieces, so grasps across a single bar are possible.

use super::shapes::{cuboid_at, hull, Pieces};
use super::{hsv, rigid, uniform, Appearance, Category, ObjectModel, Texture};
use crate::error::Result;
use crate::rng::Rng;
use nalgebra::{Isometry3, Point3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use rand::Rng as _;
use std::f32::consts::{FRAC_PI_2, TAU};

pub(super) fn generate(rng: &mut Rng, index: u64) -> Result<ObjectModel> {
    let hw = uniform(rng, 0.009, 0.016);
    let ht = uniform(rng, 0.008, 0.014);
    let arm = uniform(rng, 0.04, 0.08);
    let v = Vector3::new;
    let at = Isometry3::translation;
    let (family, pieces): (&str, Pieces) = match rng.random_range(0..6) {
        0 => (
            "l",
            vec![
                cuboid_at(at((arm - hw) / 2.0, 0.0, 0.0), v((arm + hw) / 2.0, hw, ht)),
                cuboid_at(at(0.0, (arm + hw) / 2.0, 0.0), v(hw, (arm - hw) / 2.0, ht)),
            ],
        ),
        1 => (
            "t",
            vec![
                cuboid_at(at(0.0, 0.0, 0.0), v(arm, hw, ht)),
                cuboid_at(at(0.0, (arm + hw) / 2.0, 0.0), v(hw, (arm - hw) / 2.0, ht)),
            ],
        ),
        2 => (
            "cross",
            vec![
                cuboid_at(at(0.0, 0.0, 0.0), v(arm * 0.8, hw, ht)),
                cuboid_at(at(0.0, 0.0, 0.0), v(hw, arm * 0.8, ht)),
            ],
        ),
        3 => {
            let ball = uniform(rng, 0.015, 0.025);
            let bar = uniform(rng, 0.007, 0.011);
            let half = uniform(rng, 0.025, 0.045);
            let along_x = Isometry3::from_parts(
                nalgebra::Translation3::identity(),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), FRAC_PI_2),
            );
            (
                "dumbbell",
                vec![
                    (along_x, SharedShape::cylinder(half, bar)),
                    (at(half + 0.6 * ball, 0.0, 0.0), SharedShape::ball(ball)),
                    (at(-half - 0.6 * ball, 0.0, 0.0), SharedShape::ball(ball)),
                ],
            )
        }
        4 => {
            let radius = uniform(rng, 0.022, 0.031);
            let tube = uniform(rng, 0.006, 0.010);
            let n = 12;
            let seg = radius * (TAU / n as f32 / 2.0).tan() * 1.05;
            let pieces = (0..n)
                .map(|k| {
                    let a = TAU * k as f32 / n as f32;
                    let pose = Isometry3::new(v(radius * a.cos(), radius * a.sin(), 0.0), v(0.0, 0.0, a));
                    cuboid_at(pose, v(tube, seg, tube))
                })
                .collect();
            ("ring", pieces)
        }
        _ => {
            let len = uniform(rng, 0.035, 0.05);
            let base = uniform(rng, 0.012, 0.018);
            let pieces = (0..5)
                .map(|k| {
                    let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), TAU * k as f32 / 5.0);
                    let pts: Vec<Point3<f32>> = [(0.0, base), (0.0, -base), (len, 0.0), (-0.3 * base, 0.0)]
                        .iter()
                        .flat_map(|&(x, y)| [Point3::new(x, y, ht), Point3::new(x, y, -ht)])
                        .map(|p| rot * p)
                        .collect();
                    Ok((Isometry3::identity(), hull(&pts)?))
                })
                .collect::<Result<Vec<_>>>()?;
            ("star", pieces)
        }
    };
    let shape = SharedShape::compound(pieces);
    let mass = uniform(rng, 0.02, 0.15);
    let friction = uniform(rng, 0.4, 0.6);
    let color = hsv(rng.random(), uniform(rng, 0.85, 1.0), uniform(rng, 0.85, 1.0));
    Ok(rigid(
        Category::Toys,
        format!("toys/{family}-{index}"),
        shape,
        mass,
        friction,
        Appearance {
            color,
            texture: Texture::Plain,
        },
    ))
}
