//! Smoothing a detector's square maps, and the reference evaluation's filters (scipy's, as
//! `pmsgp accuracy` reimplements them).

use image::{ImageBuffer, Luma};

/// `values` (a `size x size` map, row-major) through `imageproc`'s Gaussian blur of `sigma`
/// pixels; the map unsmoothed where `sigma <= 0` or where it is not `size x size` (a
/// detector's bug is passed on, not a panic).
pub fn gaussian_blur(values: &[f32], size: u32, sigma: f32) -> Vec<f32> {
    if sigma <= 0.0 {
        return values.to_vec();
    }
    match ImageBuffer::<Luma<f32>, Vec<f32>>::from_raw(size, size, values.to_vec()) {
        Some(img) => imageproc::filter::gaussian_blur_f32(&img, sigma).into_raw(),
        None => values.to_vec(),
    }
}

/// scipy.ndimage.gaussian_filter with mode `nearest` and truncate 4, on a `n x n` map.
pub fn gaussian(values: &[f32], n: usize, sigma: f32) -> Vec<f32> {
    let radius = (4.0 * sigma + 0.5) as i64;
    let kernel: Vec<f64> = (-radius..=radius)
        .map(|x| (-0.5 * (x as f64 / sigma as f64).powi(2)).exp())
        .collect();
    let total: f64 = kernel.iter().sum();
    let pass = |src: &[f64], along_rows: bool| -> Vec<f64> {
        let mut out = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let mut acc = 0.0;
                for (i, w) in kernel.iter().enumerate() {
                    let c = (b as i64 + i as i64 - radius).clamp(0, n as i64 - 1) as usize;
                    let k = if along_rows { a * n + c } else { c * n + a };
                    acc += w * src[k];
                }
                let k = if along_rows { a * n + b } else { b * n + a };
                out[k] = acc / total;
            }
        }
        out
    };
    let src: Vec<f64> = values.iter().map(|&v| v as f64).collect();
    pass(&pass(&src, true), false).into_iter().map(|v| v as f32).collect()
}

/// The square maximum filter of half-side `r` with `nearest` edges.
pub fn max_filter(values: &[f32], n: usize, r: usize) -> Vec<f32> {
    let pass = |src: &[f32], along_rows: bool| -> Vec<f32> {
        let mut out = vec![f32::MIN; n * n];
        for a in 0..n {
            for b in 0..n {
                let (lo, hi) = (b.saturating_sub(r), (b + r).min(n - 1));
                let m = (lo..=hi)
                    .map(|c| if along_rows { src[a * n + c] } else { src[c * n + a] })
                    .fold(f32::MIN, f32::max);
                out[if along_rows { a * n + b } else { b * n + a }] = m;
            }
        }
        out
    };
    pass(&pass(values, true), false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_spike_spreads_symmetrically_and_keeps_its_mass() {
        let n = 31;
        let mut m = vec![0.0f32; n * n];
        m[15 * n + 15] = 1.0;
        let b = gaussian_blur(&m, n as u32, 2.0);
        let sum: f32 = b.iter().sum();
        assert!((sum - 1.0).abs() < 1e-3, "{sum}");
        assert_eq!(b[15 * n + 13].to_bits(), b[15 * n + 17].to_bits());
        assert_eq!(b[13 * n + 15].to_bits(), b[17 * n + 15].to_bits());
        assert!(b[15 * n + 15] < 0.1 && b[15 * n + 15] > b[15 * n + 16]);
    }

    #[test]
    fn no_sigma_or_a_wrong_size_leaves_the_map_as_it_is() {
        let m: Vec<f32> = (0..16).map(|k| k as f32).collect();
        assert_eq!(gaussian_blur(&m, 4, 0.0), m);
        assert_eq!(gaussian_blur(&m, 5, 1.0), m);
    }
}
