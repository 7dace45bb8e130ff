//! Surface colour: the catalog's appearance evaluated at a point on an object, in the object's
//! own frame, so a print moves with the object. The GPU shader implements the same functions
//! (`gpu.wgsl`); integer hashing keeps the two bit-compatible in the pattern choice.

use crate::catalog::{Appearance, Pattern, Texture};
use nalgebra::Point3;

/// Table colour (a light wood), sRGB.
pub const TABLE_COLOUR: [u8; 3] = [156, 132, 104];

/// A 32-bit integer hash (lowbias32 by Chris Wellons) for cell and stripe choices.
pub fn hash32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Hash of an integer lattice cell and a seed.
pub fn hash_cell(c: [i32; 3], seed: u32) -> u32 {
    let mut h = hash32(seed);
    for v in c {
        h = hash32(h ^ (v as u32));
    }
    h
}

/// The 32-bit seed the patterns use (the catalog stores 64 bits).
pub fn seed32(seed: u64) -> u32 {
    (seed ^ (seed >> 32)) as u32
}

/// Which palette entry a busy print shows at local point `p`.
pub fn palette_index(pattern: Pattern, p: &Point3<f32>, feature: f32, n: u32, seed: u32) -> u32 {
    let cell = |s: f32| {
        [
            (p.x / s).floor() as i32,
            (p.y / s).floor() as i32,
            (p.z / s).floor() as i32,
        ]
    };
    match pattern {
        Pattern::Stripes => {
            // Diagonal stripes at an angle fixed by the seed.
            let a = (hash32(seed) % 360) as f32 * std::f32::consts::PI / 180.0;
            let t = (p.x * a.cos() + p.y * a.sin() + 0.5 * p.z) / feature;
            (t.floor() as i32).rem_euclid(n as i32) as u32
        }
        Pattern::Checker => {
            let c = cell(feature);
            (c[0] + c[1] + c[2]).rem_euclid(n as i32) as u32
        }
        Pattern::Blobs => hash_cell(cell(feature), seed) % n,
        Pattern::Patches => {
            let coarse = hash_cell(cell(2.5 * feature), seed);
            let fine = (p.x / feature).floor() as i32;
            (coarse.wrapping_add(fine as u32)) % n
        }
    }
}

/// Unshaded colour of `appearance` at local point `p`, sRGB.
pub fn albedo(appearance: &Appearance, p: &Point3<f32>) -> [u8; 3] {
    match &appearance.texture {
        Texture::Plain => appearance.color,
        Texture::Busy {
            pattern,
            palette,
            feature_size,
            seed,
        } => {
            let k = palette_index(*pattern, p, *feature_size, palette.len() as u32, seed32(*seed));
            palette[k as usize]
        }
    }
}

/// Headlight shading: the light sits at the camera, so surfaces facing it are brightest and
/// the image has no cast shadows that would differ between renderers. `cos` is |n . v|.
pub fn shade(colour: [u8; 3], cos: f32) -> [u8; 3] {
    let f = 0.35 + 0.65 * cos.clamp(0.0, 1.0);
    colour.map(|c| (c as f32 * f).round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn busy_prints_show_every_colour_of_their_palette_within_a_few_centimetres() {
        for pattern in [Pattern::Stripes, Pattern::Checker, Pattern::Blobs, Pattern::Patches] {
            let mut seen = [false; 5];
            for i in 0..40 {
                for j in 0..40 {
                    let p = Point3::new(i as f32 * 0.001, j as f32 * 0.001, 0.0);
                    seen[palette_index(pattern, &p, 0.006, 5, 77) as usize] = true;
                }
            }
            assert!(seen.iter().all(|&s| s), "{pattern:?} shows only {seen:?} in 4 x 4 cm");
        }
    }

    #[test]
    fn shading_darkens_grazing_surfaces_only() {
        assert_eq!(shade([200, 100, 0], 1.0), [200, 100, 0]);
        let g = shade([200, 100, 0], 0.0);
        assert!(g[0] < 80 && g[0] > 60);
    }
}
