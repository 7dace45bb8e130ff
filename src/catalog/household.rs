//! Household goods, the paper's hardest category: bottles, cans, mugs, tubes, boxes, sponges.
//! Wide size range, smooth low-friction surfaces (sponges excepted), and non-convex shapes
//! (bottle necks, hollow mugs with handles) given as exact convex decompositions.

use super::shapes::{cuboid_at, hull, lathe, shell, Pieces};
use super::{hsv, rigid, uniform, Appearance, Category, ObjectModel, Texture};
use crate::error::Result;
use crate::rng::Rng;
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::shape::SharedShape;
use rand::Rng as _;

const SEGMENTS: usize = 16;

pub(super) fn generate(rng: &mut Rng, index: u64) -> Result<ObjectModel> {
    let (family, shape, mass, friction) = match rng.random_range(0..6) {
        0 => {
            let r = uniform(rng, 0.025, 0.035);
            let h = uniform(rng, 0.14, 0.22);
            let neck_r = uniform(rng, 0.010, 0.014);
            let z_shoulder = h * uniform(rng, 0.6, 0.72);
            let z_neck = h - uniform(rng, 0.025, 0.04);
            let profile = [
                (0.9 * r, 0.0),
                (r, 0.008),
                (r, z_shoulder),
                (0.7 * r + 0.3 * neck_r, z_shoulder + 0.45 * (z_neck - z_shoulder)),
                (neck_r, z_neck),
                (neck_r, h),
            ];
            (
                "bottle",
                centred(lathe(&profile, SEGMENTS)?, h),
                uniform(rng, 0.08, 0.5),
                uniform(rng, 0.2, 0.3),
            )
        }
        1 => {
            let r = uniform(rng, 0.026, 0.034);
            let h = uniform(rng, 0.07, 0.12);
            (
                "can",
                centred(lathe(&[(r, 0.0), (r, h)], SEGMENTS)?, h),
                uniform(rng, 0.05, 0.4),
                uniform(rng, 0.25, 0.35),
            )
        }
        2 => {
            let r = uniform(rng, 0.030, 0.036);
            let wall = uniform(rng, 0.004, 0.006);
            let h = uniform(rng, 0.07, 0.10);
            let bottom = uniform(rng, 0.006, 0.01);
            let reach = uniform(rng, 0.015, 0.022);
            let bar = 0.005;
            let mut pieces = lathe(&[(r, 0.0), (r, bottom)], SEGMENTS)?;
            pieces.extend(shell(r - wall, r, bottom, h, 12)?);
            // A C-shaped handle on +x: two arms out from the wall and an upright.
            let v = Vector3::new;
            let at = Isometry3::translation;
            let z_lo = 0.25 * h;
            let z_hi = 0.8 * h;
            pieces.push(cuboid_at(
                at(r + reach / 2.0 - 0.002, 0.0, z_hi),
                v(reach / 2.0, bar, bar),
            ));
            pieces.push(cuboid_at(
                at(r + reach / 2.0 - 0.002, 0.0, z_lo),
                v(reach / 2.0, bar, bar),
            ));
            pieces.push(cuboid_at(
                at(r + reach - bar, 0.0, (z_lo + z_hi) / 2.0),
                v(bar, bar, (z_hi - z_lo) / 2.0),
            ));
            (
                "mug",
                centred(pieces, h),
                uniform(rng, 0.15, 0.35),
                uniform(rng, 0.25, 0.4),
            )
        }
        3 => {
            let len = uniform(rng, 0.10, 0.17);
            let r = uniform(rng, 0.012, 0.018);
            let mut pts: Vec<Point3<f32>> = (0..SEGMENTS)
                .map(|k| {
                    let a = std::f32::consts::TAU * k as f32 / SEGMENTS as f32;
                    Point3::new(-len / 2.0, r * a.cos(), r * a.sin())
                })
                .collect();
            for (y, z) in [
                (1.6 * r, 0.001),
                (1.6 * r, -0.001),
                (-1.6 * r, 0.001),
                (-1.6 * r, -0.001),
            ] {
                pts.push(Point3::new(len / 2.0, y, z));
            }
            ("tube", hull(&pts)?, uniform(rng, 0.04, 0.15), uniform(rng, 0.3, 0.45))
        }
        4 => (
            "box",
            SharedShape::cuboid(
                uniform(rng, 0.035, 0.08),
                uniform(rng, 0.02, 0.037),
                uniform(rng, 0.015, 0.035),
            ),
            uniform(rng, 0.05, 0.3),
            uniform(rng, 0.35, 0.5),
        ),
        _ => (
            "sponge",
            SharedShape::cuboid(
                uniform(rng, 0.04, 0.055),
                uniform(rng, 0.025, 0.035),
                uniform(rng, 0.01, 0.02),
            ),
            uniform(rng, 0.008, 0.025),
            uniform(rng, 0.9, 1.2),
        ),
    };
    let color = hsv(rng.random(), uniform(rng, 0.4, 0.9), uniform(rng, 0.5, 0.95));
    Ok(rigid(
        Category::Household,
        format!("household/{family}-{index}"),
        shape,
        mass,
        friction,
        Appearance {
            color,
            texture: Texture::Plain,
        },
    ))
}

/// A compound whose pieces span z in [0, h], moved so that the object origin is at mid-height.
fn centred(pieces: Pieces, h: f32) -> SharedShape {
    let shift = Isometry3::translation(0.0, 0.0, -h / 2.0);
    SharedShape::compound(pieces.into_iter().map(|(p, s)| (shift * p, s)).collect())
}
