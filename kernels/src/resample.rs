//! Resampling a crop to a detector's input size.

use image::{ImageBuffer, Luma, Rgb};

/// The top-left `side x side` of row-major colour and depth images `width` pixels wide,
/// resampled to `size x size` (bilinear): how every crop reaches a detector.
///
/// Depth is resampled as depth, which `image`'s filters alone do not do: they clamp a float
/// sample to [0, 1] (a crop of a table 1.2 m below the camera would read 1.0 m), and a hole
/// (0: no return) would be averaged into its neighbours as if it were a surface at the lens.
/// So depth goes through the filter scaled by a power of two into [0, 1] (exact: the result is
/// the unscaled filter's, bit for bit), and where the crop has holes each resampled pixel is
/// the filter-weighted mean of the valid pixels under it, or a hole where they carry under half
/// the filter's weight. A crop without holes and within 1 m takes the filter as it is.
pub fn resize_square(rgb: &[[u8; 3]], depth: &[f32], width: u32, side: u32, size: u32) -> (Vec<[u8; 3]>, Vec<f32>) {
    let w = width;
    let at = |x: u32, y: u32| depth[(y * w + x) as usize];
    let rgb: ImageBuffer<Rgb<u8>, Vec<u8>> = ImageBuffer::from_fn(side, side, |x, y| Rgb(rgb[(y * w + x) as usize]));
    let f = image::imageops::FilterType::Triangle;
    let rgb = image::imageops::resize(&rgb, size, size, f);
    let (mut far, mut holes) = (0.0f32, false);
    for y in 0..side {
        for x in 0..side {
            let d = at(x, y);
            far = far.max(d);
            holes |= d <= 0.0;
        }
    }
    // The least power of two at or above the farthest depth (1 within a metre).
    let scale = if far > 1.0 {
        2f32.powi(far.log2().ceil() as i32)
    } else {
        1.0
    };
    let filtered = |value: &dyn Fn(u32, u32) -> f32| {
        let img: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(side, side, |x, y| Luma([value(x, y)]));
        image::imageops::resize(&img, size, size, f).into_raw()
    };
    let mut out = filtered(&|x, y| at(x, y).max(0.0) / scale);
    if holes {
        let weight = filtered(&|x, y| if at(x, y) > 0.0 { 1.0 } else { 0.0 });
        for (d, w) in out.iter_mut().zip(&weight) {
            *d = if *w >= 0.5 { *d / *w } else { 0.0 };
        }
    }
    if scale != 1.0 {
        out.iter_mut().for_each(|d| *d *= scale);
    }
    (rgb.pixels().map(|p| p.0).collect(), out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 720 px crop resized to 224 (the baselines' 3.2x), depth only.
    fn resized(depth: impl Fn(u32, u32) -> f32) -> Vec<f32> {
        let n = 720;
        let d: Vec<f32> = (0..n * n).map(|k| depth(k % n, k / n)).collect();
        resize_square(&vec![[0; 3]; d.len()], &d, n, n, 224).1
    }

    #[test]
    fn depth_beyond_a_metre_keeps_its_value_through_the_resize() {
        // `image`'s float filter alone clamps to [0, 1]: this table would read 1.0 m.
        let far: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_pixel(720, 720, Luma([1.2]));
        let plain = image::imageops::resize(&far, 224, 224, image::imageops::FilterType::Triangle);
        assert_eq!(plain.get_pixel(0, 0).0[0], 1.0);
        let out = resized(|x, _| if x < 360 { 1.2 } else { 1.7 });
        assert!((out[0] - 1.2).abs() < 1e-5, "{}", out[0]);
        assert!((out[223] - 1.7).abs() < 1e-5, "{}", out[223]);
        assert!(out.iter().all(|&d| (1.2 - 1e-5..=1.7 + 1e-5).contains(&d)));
    }

    #[test]
    fn holes_stay_holes_and_never_pull_a_depth_towards_the_lens() {
        // A table at 0.6 m, a box top at 0.5 m, and a band of holes across both.
        let out = resized(|x, y| {
            if (300..420).contains(&y) {
                0.0
            } else if (200..500).contains(&x) {
                0.5
            } else {
                0.6
            }
        });
        let holes = out.iter().filter(|&&d| d == 0.0).count();
        assert!(holes > 30 * 224 && holes < 45 * 224, "{holes} holes");
        // Every other pixel is a depth of the scene: none blended with a hole's 0.
        assert!(out.iter().all(|&d| d == 0.0 || (0.5 - 1e-5..=0.6 + 1e-5).contains(&d)));
    }

    #[test]
    fn a_crop_without_holes_within_a_metre_is_the_plain_filter_bit_for_bit() {
        // What every committed scene's policies see (hole-filled depth under 1 m): the resize
        // must not change a single sample, or every baseline's outcomes would move.
        let depth = |x: u32, y: u32| 0.35 + ((x * 7 + y * 13) % 97) as f32 * 0.002;
        let n = 720;
        let img: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(n, n, |x, y| Luma([depth(x, y)]));
        let plain = image::imageops::resize(&img, 224, 224, image::imageops::FilterType::Triangle).into_raw();
        let ours = resized(depth);
        assert!(plain.iter().zip(&ours).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
