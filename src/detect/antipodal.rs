//! `antipodal`: a model-free detector giving the same maps as GR-ConvNet from depth alone.
//!
//! At every pixel and for `angle_bins` closing directions it marches outwards both ways until
//! the surface drops more than `edge_drop` below the pixel's depth: the two edges a pair of
//! fingers would close on. A grasp there is antipodal when both edges exist within the stroke
//! nothing on the way stands higher than the centre, and each edge's normal (the depth gradient
//! there) lies inside the friction cone of the closing direction. Its quality is the product of
//! - symmetry: 1 when the pixel is midway between the edges (the grasp centre), falling off
//!   linearly with the offset, squared so the peak is sharp;
//! - clearance: the share of the finger footprint beyond each edge where the surface lies at
//!   least `clearance` below the centre, so the fingers can go down there;
//! - a mild preference for narrow grasps, 1 - width / (2 x stroke): of two graspable sides the
//!   shorter holds with less torque.
//!
//! The width map is the gripper opening in pixels: the distance between the edges plus
//! `opening_margin`, as a labelled grasp rectangle is wider than the object, so that the
//! rectangle's short sides (where MGA looks for the fingers) lie beside the object; the angle
//! map is the closing direction.

use super::{DetectorInput, GraspDetector, GraspMaps, PeakSpec};
use crate::error::Result;
use rayon::prelude::*;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Antipodal {
    /// Closing directions tried over 180 degrees. Default 12 (15 degree bins).
    pub angle_bins: u32,
    /// A drop below the centre's depth larger than this is an edge, metres. Default 0.01.
    pub edge_drop: f32,
    /// How far below the centre the surface under a finger must lie, metres. Default 0.02.
    pub clearance: f32,
    /// The gripper's stroke and finger thickness, metres (the xArm gripper's).
    pub stroke: f32,
    pub finger_thickness: f32,
    /// Friction coefficient of the cone an edge normal must lie in. Default 0.5.
    pub friction: f32,
    /// Opening beyond the object's width, metres, half each side. Default 0.02.
    pub opening_margin: f32,
}

impl Default for Antipodal {
    fn default() -> Self {
        Antipodal {
            angle_bins: 12,
            edge_drop: 0.01,
            clearance: 0.02,
            stroke: 0.086,
            finger_thickness: 0.01,
            friction: 0.5,
            opening_margin: 0.02,
        }
    }
}

impl Antipodal {
    /// Quality and width (pixels) of the grasp at (x, y) closing along (c, s); `gradient` is
    /// the depth gradient of the crop.
    fn grasp_at(
        &self,
        input: &DetectorInput,
        gradient: &[(f32, f32)],
        x: usize,
        y: usize,
        c: f32,
        s: f32,
    ) -> (f32, f32) {
        let cone = 1.0 / (1.0 + self.friction * self.friction).sqrt();
        let n = input.size as i64;
        let index = |t: f32, side: f32| -> Option<usize> {
            let (px, py) = (x as f32 + 0.5 + side * t * c, y as f32 + 0.5 + side * t * s);
            let (ix, iy) = (px.floor() as i64, py.floor() as i64);
            (ix >= 0 && iy >= 0 && ix < n && iy < n).then_some((iy * n + ix) as usize)
        };
        let depth = |t: f32, side: f32| index(t, side).map(|k| input.depth[k]);
        let d0 = input.depth[y * input.size as usize + x];
        if d0 <= 0.0 {
            return (0.0, 0.0);
        }
        let px_per_m = input.fx / d0;
        let max_half = self.stroke / 2.0 * px_per_m;
        let finger = (self.finger_thickness * px_per_m).max(1.0);
        let mut edges = [0.0f32; 2];
        let mut clear = 0.0;
        for (i, side) in [1.0f32, -1.0].into_iter().enumerate() {
            let mut t = 1.0;
            let edge = loop {
                if t > max_half {
                    break None;
                }
                match depth(t, side) {
                    None => break None,
                    Some(d) if d <= 0.0 => {}
                    Some(d) if d > d0 + self.edge_drop => break Some(t),
                    Some(d) if d < d0 - self.edge_drop => break None,
                    Some(_) => {}
                }
                t += 1.0;
            };
            let Some(e) = edge else { return (0.0, 0.0) };
            // The edge normal, pointing away from the object, inside the friction cone.
            let (gx, gy) = index(e - 1.0, side)
                .zip(index(e, side))
                .map(|(a, b)| {
                    let (ga, gb) = (gradient[a], gradient[b]);
                    (ga.0 + gb.0, ga.1 + gb.1)
                })
                .unwrap_or((0.0, 0.0));
            let g = gx.hypot(gy);
            if g == 0.0 || (gx * c + gy * s) * side / g < cone {
                return (0.0, 0.0);
            }
            edges[i] = e;
            // The finger footprint beyond the edge, sampled along the line.
            let (mut free, mut total) = (0, 0);
            let mut u = e;
            while u <= e + finger {
                if let Some(d) = depth(u, side) {
                    total += 1;
                    if d <= 0.0 || d >= d0 + self.clearance {
                        free += 1;
                    }
                }
                u += 1.0;
            }
            clear += if total == 0 { 0.0 } else { free as f32 / total as f32 } / 2.0;
        }
        let width = edges[0] + edges[1];
        let symmetry = 1.0 - (edges[0] - edges[1]).abs() / width;
        let narrow = 1.0 - width / (4.0 * max_half);
        (
            symmetry * symmetry * clear * narrow,
            width + self.opening_margin * px_per_m,
        )
    }
}

impl GraspDetector for Antipodal {
    fn name(&self) -> &'static str {
        "antipodal"
    }

    /// The maps are exact per pixel: smooth the quality for peak picking, not angle or width.
    fn peak_spec(&self) -> PeakSpec {
        PeakSpec {
            sigma_angle: 0.0,
            sigma_width: 0.0,
            ..PeakSpec::default()
        }
    }

    fn detect(&mut self, input: &DetectorInput) -> Result<GraspMaps> {
        let n = input.size as usize;
        let mut maps = GraspMaps {
            size: input.size,
            quality: vec![0.0; n * n],
            angle: vec![0.0; n * n],
            width: vec![0.0; n * n],
        };
        let dirs: Vec<(f32, f32, f32)> = (0..self.angle_bins)
            .map(|b| {
                let a = std::f32::consts::PI * b as f32 / self.angle_bins as f32;
                (a, a.cos(), a.sin())
            })
            .collect();
        let gradient = gradient(input.depth, n);
        // Rows in parallel: every pixel is independent, so the maps are the same on any number
        // of threads.
        let this = *self;
        let rows: Vec<Vec<(f32, f32, f32)>> = (0..n)
            .into_par_iter()
            .map(|y| {
                (0..n)
                    .map(|x| {
                        let mut best = (0.0f32, 0.0f32, 0.0f32);
                        for &(a, c, s) in &dirs {
                            let (q, w) = this.grasp_at(input, &gradient, x, y, c, s);
                            // Ties keep the narrower grasp.
                            if q > best.0 + 1e-6 || (q > 0.0 && (q - best.0).abs() <= 1e-6 && w < best.2) {
                                best = (q, a, w);
                            }
                        }
                        best
                    })
                    .collect()
            })
            .collect();
        for (y, row) in rows.into_iter().enumerate() {
            for (x, (q, a, w)) in row.into_iter().enumerate() {
                let k = y * n + x;
                maps.quality[k] = q;
                maps.angle[k] = a;
                maps.width[k] = w;
            }
        }
        Ok(maps)
    }
}

/// Central-difference depth gradient (metres per pixel); 0 next to holes and at the border.
fn gradient(depth: &[f32], n: usize) -> Vec<(f32, f32)> {
    let mut g = vec![(0.0, 0.0); n * n];
    for y in 1..n.saturating_sub(1) {
        for x in 1..n - 1 {
            let (l, r, u, d) = (
                depth[y * n + x - 1],
                depth[y * n + x + 1],
                depth[(y - 1) * n + x],
                depth[(y + 1) * n + x],
            );
            if l > 0.0 && r > 0.0 && u > 0.0 && d > 0.0 {
                g[y * n + x] = ((r - l) / 2.0, (d - u) / 2.0);
            }
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::detect::candidates;

    /// An `n x n` crop: table at 0.35 m, a box top at 0.32 m over x in `x`, y in `y`.
    fn boxed(n: usize, x: std::ops::Range<usize>, y: std::ops::Range<usize>) -> Vec<f32> {
        (0..n * n)
            .map(|k| {
                if x.contains(&(k % n)) && y.contains(&(k / n)) {
                    0.32
                } else {
                    0.35
                }
            })
            .collect()
    }

    fn input(depth: &[f32], n: u32) -> DetectorInput<'_> {
        DetectorInput {
            size: n,
            rgb: &[],
            depth,
            fx: 645.0,
        }
    }

    #[test]
    fn a_bar_longer_than_the_stroke_is_grasped_across_at_its_centre() {
        // 200 x 30 px at 0.32 m: 9.9 x 1.5 cm, only the short side fits the 8.6 cm stroke.
        let depth = boxed(224, 12..212, 97..127);
        let maps = Antipodal::default().detect(&input(&depth, 224)).unwrap();
        let c = candidates(&maps, &Antipodal::default().peak_spec());
        let best = c.first().expect("a grasp on the bar");
        assert!((best.y - 112.0).abs() <= 1.5, "{best:?}");
        assert!((best.theta.abs() - std::f32::consts::FRAC_PI_2).abs() < 0.1, "{best:?}");
        // 30 px of bar and 2 cm of opening margin (40 px at 0.32 m).
        assert!((best.w - 70.0).abs() <= 2.0, "{best:?}");
        // Every candidate closes across the bar, nowhere across its ends' corners.
        assert!(
            c.iter()
                .all(|g| (g.theta.abs() - std::f32::consts::FRAC_PI_2).abs() < 0.3),
            "{c:?}"
        );
    }

    #[test]
    fn a_box_is_grasped_at_its_centre_and_across_its_short_side() {
        let depth = boxed(64, 12..52, 22..42);
        let maps = Antipodal::default().detect(&input(&depth, 64)).unwrap();
        let best = candidates(&maps, &Antipodal::default().peak_spec())[0];
        assert!((best.x - 32.0).abs() <= 1.5 && (best.y - 32.0).abs() <= 1.5, "{best:?}");
        // Within one 15-degree bin of closing along y (the 40 px side would be along x).
        assert!((best.theta.abs() - std::f32::consts::FRAC_PI_2).abs() < 0.3, "{best:?}");
    }

    #[test]
    fn the_maps_are_the_same_on_one_thread_and_two() {
        let depth = boxed(64, 12..52, 22..42);
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| Antipodal::default().detect(&input(&depth, 64)).unwrap())
        };
        assert_eq!(on(1), on(2));
    }

    #[test]
    fn a_flat_table_offers_no_grasp() {
        let depth = vec![0.35; 64 * 64];
        let maps = Antipodal::default().detect(&input(&depth, 64)).unwrap();
        assert!(maps.quality.iter().all(|&q| q == 0.0));
        assert!(candidates(&maps, &Antipodal::default().peak_spec()).is_empty());
    }

    #[test]
    fn an_object_wider_than_the_stroke_every_way_offers_none_not_even_across_corners() {
        // 10 x 10 cm at 0.32 m: 201 px a side in a 224 px crop.
        let n = 224;
        let depth = boxed(n, 11..212, 11..212);
        let maps = Antipodal {
            angle_bins: 8,
            ..Antipodal::default()
        }
        .detect(&input(&depth, n as u32))
        .unwrap();
        assert!(maps.quality.iter().all(|&q| q == 0.0));
    }
}
