//! The paper's detection accuracy (Acc), as the public GR-ConvNet code computes it
//! (`post_process_output`, `detect_grasps`, `calculate_iou_match`): the maps are smoothed
//! (Gaussian, sigma 2 on quality, 2 on the angle map, 1 on width; scipy's `nearest` edges and
//! 4-sigma truncation, as skimage's `gaussian` uses), the top grasp is the highest quality
//! local maximum over 0.2 at least 20 pixels from the border (`peak_local_max(q,
//! min_distance=20, threshold_abs=0.2, num_peaks=1)`), its rectangle `width x 150` pixels long
//! and half that across; the image counts as correct when some ground-truth rectangle is within
//! 30 degrees of it (modulo 180) and overlaps it by IoU > 25 %, both rectangles rasterised as
//! skimage's `polygon` draws them (pixels whose centres lie inside, clipped at 0).
//!
//! Coordinates here are continuous pixels (pixel k spans [k, k + 1)), angles our convention
//! (from x towards y, down); the public code's pixel-index coordinates are these minus 0.5.

use crate::detect::GraspMaps;
use crate::grasp::ImageGrasp;

/// The reference's post-processing and peak settings.
pub const SIGMA_QUALITY: f32 = 2.0;
pub const SIGMA_ANGLE: f32 = 2.0;
pub const SIGMA_WIDTH: f32 = 1.0;
pub const MIN_DISTANCE: usize = 20;
pub const THRESHOLD: f32 = 0.2;
pub const IOU: f32 = 0.25;
pub const ANGLE: f32 = std::f32::consts::PI / 6.0;

// The reference's filters, on the optimised kernels crate (hot in `pmsgp accuracy`).
use pmsgp_kernels::filter::{gaussian, max_filter};

/// The reference's top grasp of `maps` (angle in our convention), or none without a peak.
pub fn top_grasp(maps: &GraspMaps) -> Option<ImageGrasp> {
    let n = maps.size as usize;
    let q = gaussian(&maps.quality, n, SIGMA_QUALITY);
    let peaks = max_filter(&q, n, MIN_DISTANCE);
    let border = MIN_DISTANCE;
    let mut best: Option<usize> = None;
    for y in border..n.saturating_sub(border) {
        for x in border..n.saturating_sub(border) {
            let k = y * n + x;
            // Row-major, strictly greater: numpy's stable sort keeps the first of equal peaks.
            if q[k] == peaks[k] && q[k] > THRESHOLD && best.is_none_or(|b| q[k] > q[b]) {
                best = Some(k);
            }
        }
    }
    let k = best?;
    let angle = gaussian(&maps.angle, n, SIGMA_ANGLE)[k];
    let length = gaussian(&maps.width, n, SIGMA_WIDTH)[k];
    Some(ImageGrasp {
        x: (k % n) as f32 + 0.5,
        y: (k / n) as f32 + 0.5,
        w: length,
        h: length / 2.0,
        theta: angle,
        quality: q[k],
    })
}

/// The pixels (row, column) skimage's `polygon` fills for a rectangle: pixel-index coordinates
/// whose point lies inside, from 0 up.
fn raster(g: &ImageGrasp) -> Vec<(i64, i64)> {
    let (c, s) = (g.theta.cos(), g.theta.sin());
    let (cx, cy) = (g.x - 0.5, g.y - 0.5);
    let corners: Vec<(f32, f32)> = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(a, b)| {
            let (u, v) = (a * g.w / 2.0, b * g.h / 2.0);
            (cx + u * c - v * s, cy + u * s + v * c)
        })
        .collect();
    let (min_x, max_x) = corners
        .iter()
        .fold((f32::MAX, f32::MIN), |m, p| (m.0.min(p.0), m.1.max(p.0)));
    let (min_y, max_y) = corners
        .iter()
        .fold((f32::MAX, f32::MIN), |m, p| (m.0.min(p.1), m.1.max(p.1)));
    let inside = |px: f32, py: f32| {
        // Even-odd crossing test, as skimage's point_in_polygon.
        let mut odd = false;
        for i in 0..4 {
            let (xi, yi) = corners[i];
            let (xj, yj) = corners[(i + 3) % 4];
            if (yi > py) != (yj > py) && px < (xj - xi) * (py - yi) / (yj - yi) + xi {
                odd = !odd;
            }
        }
        odd
    };
    let mut out = Vec::new();
    for r in (min_y.max(0.0) as i64)..=(max_y.ceil() as i64) {
        for col in (min_x.max(0.0) as i64)..=(max_x.ceil() as i64) {
            if inside(col as f32, r as f32) {
                out.push((r, col));
            }
        }
    }
    out
}

/// The reference's IoU of two rectangles, 0 when their angles differ by more than 30 degrees.
pub fn iou(a: &ImageGrasp, b: &ImageGrasp) -> f32 {
    let half = std::f32::consts::FRAC_PI_2;
    let d = ((a.theta - b.theta + half).rem_euclid(std::f32::consts::PI) - half).abs();
    if d > ANGLE {
        return 0.0;
    }
    let (ra, rb) = (raster(a), raster(b));
    let set: std::collections::HashSet<(i64, i64)> = ra.iter().copied().collect();
    let both = rb.iter().filter(|p| set.contains(p)).count();
    let either = ra.len() + rb.len() - both;
    if either == 0 {
        0.0
    } else {
        both as f32 / either as f32
    }
}

/// Whether `predicted` matches some rectangle of `truth` by the paper's rule.
pub fn correct(predicted: Option<&ImageGrasp>, truth: &[ImageGrasp]) -> bool {
    predicted.is_some_and(|p| truth.iter().any(|t| iou(p, t) > IOU))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(x: f32, y: f32, w: f32, h: f32, deg: f32) -> ImageGrasp {
        ImageGrasp {
            x,
            y,
            w,
            h,
            theta: deg.to_radians(),
            quality: 1.0,
        }
    }

    #[test]
    fn a_rectangle_matches_itself_and_fails_beyond_thirty_degrees() {
        let g = rect(100.0, 80.0, 40.0, 20.0, 10.0);
        assert!((iou(&g, &g) - 1.0).abs() < 1e-6);
        assert!(
            correct(Some(&g), &[rect(100.0, 80.0, 40.0, 20.0, 39.0)]),
            "29 degrees off"
        );
        assert!(
            !correct(Some(&g), &[rect(100.0, 80.0, 40.0, 20.0, 41.0)]),
            "31 degrees off"
        );
        // Modulo 180: 10 and 185 degrees are 5 apart.
        assert!(correct(Some(&g), &[rect(100.0, 80.0, 40.0, 20.0, 185.0)]));
        assert!(!correct(None, &[g]), "no peak is a miss");
    }

    #[test]
    fn iou_counts_pixel_centres_inside_both() {
        // Axis-aligned 10 x 10 squares shifted by 5: 50 of 150 pixels shared.
        let a = rect(20.0, 20.0, 10.0, 10.0, 0.0);
        let b = rect(25.0, 20.0, 10.0, 10.0, 0.0);
        let v = iou(&a, &b);
        assert!((v - 1.0 / 3.0).abs() < 0.03, "{v}");
        // Shifted by 7: IoU about 0.18, under the 25 % threshold.
        assert!(!correct(Some(&a), &[rect(27.0, 20.0, 10.0, 10.0, 0.0)]));
        assert!(correct(Some(&a), &[b]));
    }

    #[test]
    fn the_top_grasp_is_the_smoothed_peak_away_from_the_border() {
        let n = 224usize;
        let mut maps = GraspMaps {
            size: n as u32,
            quality: vec![0.0; n * n],
            angle: vec![0.3; n * n],
            width: vec![30.0; n * n],
        };
        // A strong peak in the border band is ignored; the interior one is found.
        for (x, y, q) in [(5usize, 5usize, 1.0f32), (120, 90, 0.9)] {
            for dy in 0..5 {
                for dx in 0..5 {
                    maps.quality[(y + dy - 2) * n + x + dx - 2] = q;
                }
            }
        }
        let g = top_grasp(&maps).unwrap();
        assert_eq!((g.x, g.y), (120.5, 90.5));
        assert!((g.theta - 0.3).abs() < 1e-5 && (g.w - 30.0).abs() < 1e-3 && (g.h - 15.0).abs() < 1e-3);
        // Nothing over the threshold: no grasp.
        maps.quality.iter_mut().for_each(|q| *q = 0.1);
        assert!(top_grasp(&maps).is_none());
    }

    #[test]
    fn the_gaussian_keeps_mass_and_is_symmetric() {
        let n = 31;
        let mut v = vec![0.0f32; n * n];
        v[15 * n + 15] = 1.0;
        let g = gaussian(&v, n, 2.0);
        assert!((g.iter().sum::<f32>() - 1.0).abs() < 1e-4);
        assert!((g[15 * n + 13] - g[15 * n + 17]).abs() < 1e-7 && (g[13 * n + 15] - g[15 * n + 13]).abs() < 1e-7);
        // scipy's value at the centre for sigma 2: 1 / (2 pi 4) to within the truncation.
        assert!((g[15 * n + 15] - 0.039_788).abs() < 2e-4, "{}", g[15 * n + 15]);
    }
}
