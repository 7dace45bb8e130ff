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
use crate::scene::GripperSpec;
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
    /// Friction coefficient of the cone an edge normal must lie in. Default 0.5.
    pub friction: f32,
    /// Opening beyond the object's width, metres, half each side. Default
    /// [`crate::grasp::FINGER_CLEARANCE`], the width convention the dataset's labels follow.
    pub opening_margin: f32,
}

impl Default for Antipodal {
    fn default() -> Self {
        Antipodal {
            angle_bins: 12,
            edge_drop: 0.01,
            clearance: 0.02,
            friction: 0.5,
            opening_margin: crate::grasp::FINGER_CLEARANCE,
        }
    }
}

/// The crop's depth and gradient with a border of NaN depth around it, wide enough for the
/// longest march: a step off the crop reads NaN instead of needing four bounds checks.
///
/// `windows` holds, for square windows of radius 1, 2, 4, 8 and 16 px around every pixel, the
/// least and the greatest depth in it (holes left out; a window reaching off the crop fails
/// every test). A march whose next pixel's window lies entirely within the edge drop of the
/// centre's depth can skip the window's radius in one go: no pixel within it stops the march,
/// and a ray moves at most one pixel per step along each axis. The result is exactly that of
/// stepping pixel by pixel, in a fraction of the steps on flat tops.
struct Padded {
    width: usize,
    pad: usize,
    depth: Vec<f32>,
    gradient: Vec<(f32, f32)>,
    windows: Vec<Window>,
}

struct Window {
    radius: usize,
    lo: Vec<f32>,
    hi: Vec<f32>,
}

impl Window {
    fn base(depth: &[f32]) -> Window {
        let lo = depth
            .iter()
            .map(|&d| {
                if d.is_nan() {
                    f32::NEG_INFINITY
                } else if d <= 0.0 {
                    f32::INFINITY
                } else {
                    d
                }
            })
            .collect();
        let hi = depth
            .iter()
            .map(|&d| {
                if d.is_nan() {
                    f32::INFINITY
                } else if d <= 0.0 {
                    f32::NEG_INFINITY
                } else {
                    d
                }
            })
            .collect();
        Window { radius: 0, lo, hi }
    }

    /// The window of radius `radius` from this one's, as the union of shifted copies along x,
    /// then along y. Only the crop's own pixels (`n` from `pad`) are computed; every window
    /// around a border pixel reaches off the crop and keeps the failing values.
    fn grown(&self, width: usize, pad: usize, n: usize, radius: usize) -> Window {
        let shifts: &[isize] = if self.radius == 0 {
            &[-1, 0, 1]
        } else {
            &[-(self.radius as isize), self.radius as isize]
        };
        // `fail` fills what is not computed; `identity` starts each fold.
        let pass = |src: &[f32], stride: isize, fail: f32, identity: f32, pick: fn(f32, f32) -> f32| -> Vec<f32> {
            let mut out = vec![fail; src.len()];
            for y in pad..pad + n {
                for x in pad..pad + n {
                    let k = (y * width + x) as isize;
                    out[k as usize] = shifts
                        .iter()
                        .fold(identity, |acc, &s| pick(acc, src[(k + s * stride) as usize]));
                }
            }
            out
        };
        let w = width as isize;
        let (inf, ninf) = (f32::INFINITY, f32::NEG_INFINITY);
        // A failing window has least depth -inf and greatest +inf.
        let lo = pass(&pass(&self.lo, 1, ninf, inf, f32::min), w, ninf, inf, f32::min);
        let hi = pass(&pass(&self.hi, 1, inf, ninf, f32::max), w, inf, ninf, f32::max);
        Window { radius, lo, hi }
    }
}

impl Padded {
    fn new(depth: &[f32], n: usize, pad: usize) -> Self {
        let width = n + 2 * pad;
        let g = gradient(depth, n);
        let mut out = Padded {
            width,
            pad,
            depth: vec![f32::NAN; width * width],
            gradient: vec![(0.0, 0.0); width * width],
            windows: Vec::new(),
        };
        for y in 0..n {
            let row = (y + pad) * width + pad;
            out.depth[row..row + n].copy_from_slice(&depth[y * n..(y + 1) * n]);
            out.gradient[row..row + n].copy_from_slice(&g[y * n..(y + 1) * n]);
        }
        let base = Window::base(&out.depth);
        for radius in [1, 2, 4, 8, 16] {
            let next = out.windows.last().unwrap_or(&base).grown(width, pad, n, radius);
            out.windows.push(next);
        }
        out
    }

    fn index(&self, x: usize, y: usize) -> usize {
        (y + self.pad) * self.width + x + self.pad
    }
}

/// One closing direction's pixel offsets, step `t` (1, 2, ...) at index `t - 1`:
/// `floor(0.5 + t (c, s))` each way, the pixel the continuous ray from a pixel centre crosses,
/// as offsets into the padded crop. They do not depend on the pixel, so they are computed once
/// per direction.
struct Ray {
    angle: f32,
    c: f32,
    s: f32,
    steps: [Vec<isize>; 2],
}

impl Ray {
    fn new(angle: f32, max_steps: usize, width: usize) -> Self {
        let (c, s) = (angle.cos(), angle.sin());
        let along = |side: f32| -> Vec<isize> {
            (1..=max_steps)
                .map(|t| {
                    let t = t as f32;
                    let (dx, dy) = (
                        (0.5 + side * t * c).floor() as isize,
                        (0.5 + side * t * s).floor() as isize,
                    );
                    dy * width as isize + dx
                })
                .collect()
        };
        Ray {
            angle,
            c,
            s,
            steps: [along(1.0), along(-1.0)],
        }
    }
}

impl Antipodal {
    /// Quality and width (pixels) of the grasp at padded index `at0` (focal length `fx`)
    /// closing along `ray`, for `jaws`' stroke and fingers.
    fn grasp_at(&self, jaws: &GripperSpec, crop: &Padded, fx: f32, at0: usize, ray: &Ray) -> (f32, f32) {
        let cone = 1.0 / (1.0 + self.friction * self.friction).sqrt();
        // Pixel at step t (1-based; 0 is the centre) on `side`; None past the ray's length.
        let index = |t: usize, side: usize| -> Option<usize> {
            if t == 0 {
                return Some(at0);
            }
            let dk = *ray.steps[side].get(t - 1)?;
            Some((at0 as isize + dk) as usize)
        };
        // None off the crop.
        let depth = |t: usize, side: usize| index(t, side).map(|k| crop.depth[k]).filter(|d| !d.is_nan());
        let d0 = crop.depth[at0];
        if d0.is_nan() || d0 <= 0.0 {
            return (0.0, 0.0);
        }
        let px_per_m = fx / d0;
        let max_half = jaws.stroke / 2.0 * px_per_m;
        let finger = (jaws.finger_thickness * px_per_m).max(1.0);
        let mut edges = [0.0f32; 2];
        let mut clear = 0.0;
        for (i, sign) in [1.0f32, -1.0].into_iter().enumerate() {
            let mut t = 1usize;
            // The window level to try first: up after a skip, down after a miss.
            let mut level = 0usize;
            let (low, high) = (d0 - self.edge_drop, d0 + self.edge_drop);
            let edge = loop {
                if t as f32 > max_half {
                    break None;
                }
                if let Some(k) = index(t, i).filter(|_| !crop.windows.is_empty()) {
                    let mut skipped = false;
                    let mut l = level as isize;
                    while l >= 0 {
                        let w = &crop.windows[l as usize];
                        if w.lo[k] >= low && w.hi[k] <= high {
                            t += w.radius + 1;
                            level = (l as usize + 1).min(crop.windows.len() - 1);
                            skipped = true;
                            break;
                        }
                        l -= 1;
                    }
                    if skipped {
                        continue;
                    }
                    level = 0;
                }
                match depth(t, i) {
                    None => break None,
                    Some(d) if d <= 0.0 => {}
                    Some(d) if d > d0 + self.edge_drop => break Some(t),
                    Some(d) if d < d0 - self.edge_drop => break None,
                    Some(_) => {}
                }
                t += 1;
            };
            let Some(e) = edge else { return (0.0, 0.0) };
            // The edge normal, pointing away from the object, inside the friction cone.
            let (gx, gy) = index(e - 1, i)
                .zip(index(e, i))
                .map(|(a, b)| {
                    let (ga, gb) = (crop.gradient[a], crop.gradient[b]);
                    (ga.0 + gb.0, ga.1 + gb.1)
                })
                .unwrap_or((0.0, 0.0));
            let g = gx.hypot(gy);
            if g == 0.0 || (gx * ray.c + gy * ray.s) * sign / g < cone {
                return (0.0, 0.0);
            }
            edges[i] = e as f32;
            // The finger footprint beyond the edge, sampled along the line.
            let (mut free, mut total) = (0, 0);
            let mut u = e;
            while u as f32 <= e as f32 + finger {
                if let Some(d) = depth(u, i) {
                    total += 1;
                    if d <= 0.0 || d >= d0 + self.clearance {
                        free += 1;
                    }
                }
                u += 1;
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
        self.maps(input, true)
    }
}

impl Antipodal {
    /// The farthest depth, the longest march (half the stroke plus a finger, in pixels at the
    /// nearest depth) and the padded crop; None without any depth. `input.depth` must be
    /// `size x size`.
    fn prepare(&self, input: &DetectorInput) -> Option<(f32, usize, Padded)> {
        let valid = || input.depth.iter().copied().filter(|d| *d > 0.0);
        let (nearest, farthest) = valid().fold((f32::INFINITY, 0.0f32), |(a, b), d| (a.min(d), b.max(d)));
        if farthest == 0.0 {
            return None;
        }
        let jaws = input.gripper;
        // A ray leaves the crop within size * sqrt(2) steps and every later step lies in the
        // padding, so a longer march changes nothing; the bound keeps a near-zero depth (the
        // edge of a hole after resampling: 5e-6 m in some of the dataset's perfect-depth
        // crops) from asking for a padded crop of gigabytes.
        let reach = (input.size as f32 * std::f32::consts::SQRT_2).ceil() + 2.0;
        let max_steps =
            (((jaws.stroke / 2.0 + jaws.finger_thickness) * input.fx / nearest).ceil() + 2.0).min(reach) as usize;
        // The border is at least as wide as the largest window.
        let crop = Padded::new(input.depth, input.size as usize, (max_steps + 1).max(17));
        Some((farthest, max_steps, crop))
    }

    /// The maps; `skip` lets marches jump over flat windows (false only to test that the jumps
    /// change nothing).
    fn maps(&self, input: &DetectorInput, skip: bool) -> Result<GraspMaps> {
        let n = input.size as usize;
        let mut maps = GraspMaps {
            size: input.size,
            quality: vec![0.0; n * n],
            angle: vec![0.0; n * n],
            width: vec![0.0; n * n],
        };
        if input.depth.len() != n * n {
            return Err(crate::error::Error::Internal(format!(
                "antipodal: a {n} x {n} crop with {} depth values",
                input.depth.len()
            )));
        }
        let Some((farthest, max_steps, mut crop)) = self.prepare(input) else {
            return Ok(maps);
        };
        if !skip {
            crop.windows.clear();
        }
        let rays: Vec<Ray> = (0..self.angle_bins)
            .map(|b| {
                Ray::new(
                    std::f32::consts::PI * b as f32 / self.angle_bins as f32,
                    max_steps,
                    crop.width,
                )
            })
            .collect();
        // Rows in parallel: every pixel is independent, so the maps are the same on any number
        // of threads.
        let this = *self;
        let jaws = input.gripper;
        let rows: Vec<Vec<(f32, f32, f32)>> = (0..n)
            .into_par_iter()
            .map(|y| {
                (0..n)
                    .map(|x| {
                        let mut best = (0.0f32, 0.0f32, 0.0f32);
                        // No edge can be found from a pixel that nothing in the crop lies
                        // below by the edge drop: the table, mostly.
                        if input.depth[y * n + x] + this.edge_drop >= farthest
                            || input.focus.is_some_and(|f| f.get(y * n + x) != Some(&true))
                        {
                            return best;
                        }
                        for ray in &rays {
                            let (q, w) = this.grasp_at(jaws, &crop, input.fx, crop.index(x, y), ray);
                            let a = ray.angle;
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

/// One grasp's antipodal quality and opening (pixels) at any pixel and closing angle, for
/// samplers that propose their own grasps (`dexnet4-style`): the same test as the maps'.
pub struct Scorer {
    spec: Antipodal,
    jaws: GripperSpec,
    crop: Padded,
    size: usize,
    max_steps: usize,
    fx: f32,
}

impl Scorer {
    /// None when the crop has no depth or is not `size x size`.
    pub fn new(spec: Antipodal, input: &DetectorInput) -> Option<Scorer> {
        let n = input.size as usize;
        if input.depth.len() != n * n {
            return None;
        }
        let (_, max_steps, crop) = spec.prepare(input)?;
        Some(Scorer {
            spec,
            jaws: input.gripper.clone(),
            crop,
            size: n,
            max_steps,
            fx: input.fx,
        })
    }

    pub fn score(&self, x: f32, y: f32, theta: f32) -> (f32, f32) {
        let (ix, iy) = (x.floor(), y.floor());
        if ix < 0.0 || iy < 0.0 || ix >= self.size as f32 || iy >= self.size as f32 {
            return (0.0, 0.0);
        }
        let ray = Ray::new(theta, self.max_steps, self.crop.width);
        self.spec.grasp_at(
            &self.jaws,
            &self.crop,
            self.fx,
            self.crop.index(ix as usize, iy as usize),
            &ray,
        )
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

    #[test]
    fn a_near_zero_depth_bounds_the_march_by_the_crop() {
        // One pixel 5 micrometres from the camera (a resampled hole's edge) once asked for a
        // 104 GB padded crop; the march is bounded by the crop's diagonal instead.
        let n = 32;
        let mut depth = boxed(n, 10..20, 10..20);
        depth[5 * n + 5] = 5e-6;
        let gripper = GripperSpec::default();
        let rgb = vec![[255u8; 3]; n * n];
        let input = DetectorInput {
            size: n as u32,
            rgb: &rgb,
            depth: &depth,
            fx: 600.0,
            gripper: &gripper,
            focus: None,
        };
        let (_, max_steps, crop) = Antipodal::default().prepare(&input).unwrap();
        assert_eq!(max_steps, (n as f32 * std::f32::consts::SQRT_2).ceil() as usize + 2);
        assert!(crop.width <= n + 2 * (max_steps + 1), "padded width {}", crop.width);
        assert!(Antipodal::default().detect(&input).is_ok());
    }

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

    /// The default gripper, for inputs that outlive a statement.
    static GRIPPER: std::sync::LazyLock<GripperSpec> = std::sync::LazyLock::new(GripperSpec::default);

    fn input(depth: &[f32], n: u32) -> DetectorInput<'_> {
        DetectorInput {
            size: n,
            rgb: &[],
            depth,
            fx: 645.0,
            gripper: &GRIPPER,
            focus: None,
        }
    }

    #[test]
    fn skipping_flat_windows_gives_exactly_the_maps_of_stepping_pixel_by_pixel() {
        // Boxes of several heights, a tilted plank, a sphere-like dome, holes, and a crop edge
        // cutting through an object: every way a march can end.
        let n = 160usize;
        let depth: Vec<f32> = (0..n * n)
            .map(|k| {
                let (x, y) = ((k % n) as f32, (k / n) as f32);
                let dome = 0.30 + ((x - 110.0).powi(2) + (y - 40.0).powi(2)) / 20000.0;
                if (k * 7919) % 97 == 0 {
                    0.0
                } else if (x + 2.0 * y) as usize % 37 == 0 && x < 100.0 {
                    // One-pixel grooves: an edge just past a flat window.
                    0.35
                } else if (20.0..60.0).contains(&x) && (20.0..140.0).contains(&y) {
                    0.31
                } else if (70.0..150.0).contains(&x) && (90.0..110.0).contains(&y) {
                    0.30 + 0.0004 * (x - 70.0)
                } else if dome < 0.33 {
                    dome
                } else if x > 150.0 {
                    0.32
                } else {
                    0.35
                }
            })
            .collect();
        let input = input(&depth, n as u32);
        let a = Antipodal::default();
        let skipped = a.maps(&input, true).unwrap();
        let stepped = a.maps(&input, false).unwrap();
        assert!(skipped.quality.iter().filter(|&&q| q > 0.0).count() > 500);
        assert_eq!(skipped, stepped);
    }

    #[test]
    fn a_bar_longer_than_the_stroke_is_grasped_across_at_its_centre() {
        // 200 x 30 px at 0.32 m: 9.9 x 1.5 cm, only the short side fits the 8.4 cm stroke.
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
    fn the_grasps_offered_are_those_the_inputs_gripper_opens_to() {
        // A 6 x 6 cm box at 0.32 m (121 px a side): within the default 84 mm stroke, not within
        // a 50 mm one, which would jam on it however it closed.
        let n = 224;
        let depth = boxed(n, 52..173, 52..173);
        let small = GripperSpec {
            stroke: 0.050,
            ..GripperSpec::default()
        };
        let on = |gripper: &GripperSpec| {
            let input = DetectorInput {
                gripper,
                ..input(&depth, n as u32)
            };
            Antipodal::default().detect(&input).unwrap()
        };
        assert!(on(&GripperSpec::default()).quality.iter().any(|&q| q > 0.0));
        assert!(on(&small).quality.iter().all(|&q| q == 0.0));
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
