//! A picture of the gripper and its neighbours at the moment of closing: the exact cross-section
//! of the world in the vertical plane through the grasp centre along the closing direction.
//!
//! A rendered photograph hides the fingers behind the objects they are among; a section shows
//! what a failure analysis needs: where each finger tip is against the target and its
//! neighbours, how deep it reached and what it stands on. Each pixel is coloured by the collider
//! that contains its point: the gripper grey, the target green, the table brown, every other
//! object a colour of its own.

use crate::physics::{PhysicsWorld, STATIC_ID};
use image::{Rgb, RgbImage};
use nalgebra::{Point3, Vector3};
use parry3d::bounding_volume::Aabb;

/// Millimetres per pixel of the section.
const MM_PER_PX: f32 = 0.5;

/// The section, `half_span` metres either side of `centre` along the closing direction `yaw`,
/// from just under the table top to `top` metres; `target` is coloured green.
pub fn section(
    world: &PhysicsWorld,
    centre: Point3<f32>,
    yaw: f32,
    half_span: f32,
    top: f32,
    target: Option<u32>,
) -> RgbImage {
    let bottom = -0.01;
    let px = MM_PER_PX / 1000.0;
    let w = (2.0 * half_span / px) as u32;
    let h = ((top - bottom) / px).max(1.0) as u32;
    let axis = Vector3::new(yaw.cos(), yaw.sin(), 0.0);
    let lo = centre - axis * half_span;
    let hi = centre + axis * half_span;
    // Only colliders whose box meets the plane's rectangle can show in it.
    let plane = Aabb::new(
        Point3::new(lo.x.min(hi.x), lo.y.min(hi.y), bottom),
        Point3::new(lo.x.max(hi.x), lo.y.max(hi.y), top),
    );
    let near: Vec<_> = world
        .colliders()
        .filter(|(_, c)| {
            use parry3d::bounding_volume::BoundingVolume;
            c.compute_aabb().intersects(&plane)
        })
        .map(|(_, c)| c)
        .collect();
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for j in 0..h {
        let z = top - (j as f32 + 0.5) * px;
        for i in 0..w {
            let s = -half_span + (i as f32 + 0.5) * px;
            let p = Point3::new(centre.x, centre.y, z) + axis * s;
            let hit = near
                .iter()
                .filter(|c| c.shape().contains_point(c.position(), &p))
                .map(|c| c.user_data as u32)
                // The gripper is drawn over what it presses into.
                .max_by_key(|&id| (id == u32::MAX, id));
            if let Some(id) = hit {
                img.put_pixel(i, j, colour(id, target));
            }
        }
    }
    // The grasp centre's vertical, dotted.
    for j in (0..h).step_by(4) {
        img.put_pixel(w / 2, j, Rgb([0, 0, 0]));
    }
    img
}

fn colour(id: u32, target: Option<u32>) -> Rgb<u8> {
    match id {
        u32::MAX => Rgb([90, 90, 90]),
        STATIC_ID => Rgb([150, 110, 70]),
        id if Some(id) == target => Rgb([40, 170, 60]),
        id => {
            // A stable, saturated colour per id, never green or grey.
            let h = (id.wrapping_mul(2_654_435_761) >> 16) as f32 / 65536.0;
            let hue = [0.0, 0.08, 0.55, 0.62, 0.75, 0.85, 0.95][(h * 7.0) as usize % 7];
            Rgb(crate::catalog::hsv(hue, 0.75, 0.9))
        }
    }
}

/// Two sections side by side with a 4-pixel black bar between them.
pub fn side_by_side(a: &RgbImage, b: &RgbImage) -> RgbImage {
    let (w, h) = (a.width() + 4 + b.width(), a.height().max(b.height()));
    let mut img = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for x in a.width()..a.width() + 4 {
        for y in 0..h {
            img.put_pixel(x, y, Rgb([0, 0, 0]));
        }
    }
    image::imageops::replace(&mut img, a, 0, 0);
    image::imageops::replace(&mut img, b, (a.width() + 4) as i64, 0);
    img
}
