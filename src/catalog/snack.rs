//! Snacks: flat boxes, bars and pillow bags in busy multi-colour prints. The print is what
//! breaks single-point segmentation and what CPS exists to fix.

use super::{hsv, rigid, uniform, Appearance, Category, ObjectModel, Pattern, Texture};
use crate::error::Result;
use crate::rng::Rng;
use nalgebra::Point3;
use parry3d::shape::SharedShape;
use rand::Rng as _;

pub(super) fn generate(rng: &mut Rng, index: u64) -> Result<ObjectModel> {
    let (family, shape) = match rng.random_range(0..3) {
        0 => (
            "box",
            SharedShape::cuboid(
                uniform(rng, 0.04, 0.08),
                uniform(rng, 0.02, 0.035),
                uniform(rng, 0.008, 0.018),
            ),
        ),
        1 => (
            "bar",
            SharedShape::cuboid(
                uniform(rng, 0.05, 0.08),
                uniform(rng, 0.015, 0.025),
                uniform(rng, 0.008, 0.012),
            ),
        ),
        _ => (
            "bag",
            pillow(
                uniform(rng, 0.05, 0.08),
                uniform(rng, 0.025, 0.037),
                uniform(rng, 0.01, 0.02),
            )?,
        ),
    };
    let mass = uniform(rng, 0.02, 0.20);
    let friction = uniform(rng, 0.45, 0.65);
    let texture = busy_print(rng);
    let color = match &texture {
        Texture::Busy { palette, .. } => palette[0],
        Texture::Plain => [200, 200, 200],
    };
    Ok(rigid(
        Category::Snacks,
        format!("snacks/{family}-{index}"),
        shape,
        mass,
        friction,
        Appearance { color, texture },
    ))
}

/// A pillow bag: puffed in the middle, crimped flat at the seams.
fn pillow(a: f32, b: f32, t: f32) -> Result<SharedShape> {
    let mut pts = Vec::new();
    let n = 9;
    for i in 0..=n {
        for j in 0..=n {
            let u = -1.0 + 2.0 * i as f32 / n as f32;
            let v = -1.0 + 2.0 * j as f32 / n as f32;
            let puff = t * ((1.0 - u.powi(4)) * (1.0 - v.powi(4))).max(0.0).sqrt();
            let z = puff.max(0.0015);
            pts.push(Point3::new(a * u, b * v, z));
            pts.push(Point3::new(a * u, b * v, -z));
        }
    }
    super::shapes::hull(&pts)
}

/// 4-6 distinct saturated hues, evenly spread with jitter, in one of the print families.
pub(super) fn busy_print(rng: &mut Rng) -> Texture {
    let n = rng.random_range(4..=6);
    let h0: f32 = rng.random();
    let palette = (0..n)
        .map(|k| {
            let h = h0 + k as f32 / n as f32 + uniform(rng, -0.03, 0.03);
            hsv(h, uniform(rng, 0.7, 1.0), uniform(rng, 0.7, 1.0))
        })
        .collect();
    let pattern = [Pattern::Stripes, Pattern::Checker, Pattern::Blobs, Pattern::Patches][rng.random_range(0..4)];
    Texture::Busy {
        pattern,
        palette,
        feature_size: uniform(rng, 0.004, 0.015),
        seed: rng.random(),
    }
}
