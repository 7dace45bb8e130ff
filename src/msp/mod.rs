//! The Monozone Sampling Policy (paper section IV-C, DESIGN.md "MSP"): from the detector's
//! candidates on the crop and the refined mask M_r, one grasp g*.
//!
//! 1. **GAC** ([`gac`]): each candidate is turned about its centre in 2-degree steps through
//!    360 degrees; where its two long sides cross the mask's edge (p_tl, p_tr on one, p_bl, p_br
//!    on the other) the angles theta' between p_tl - p_bl and the side, and theta'' between
//!    p_tr - p_br and the side, measure how squarely the fingers meet the object's edges; the
//!    turn minimising |theta' - 90| + |theta'' - 90| is kept; of turns whose cost is within
//!    one sweep step of the least, the smallest (modulo a half turn).
//! 2. **MGA** ([`mask_test`], [`depth_test`]): a candidate survives when its centre is inside
//!    M_r and no pixel of its two short sides (where the fingers land) is; then the depth test
//!    of the reference implementation: every finger-landing pixel must lie more than T_d = 9 mm
//!    deeper than the centre, i.e. the fingers need free space beside the object. (The paper's
//!    eq. 9 prints the opposite inequality; the reference and the text's intent agree on this
//!    one.) g* is the survivor with the smallest centre depth.
//! 3. **OGR** ([`ogr`]): the bounding rectangle, in the grasp's own frame, of the grasp box
//!    intersected with M_r gives the new centre and width, plus the calibration margin e_c.
//!
//! The rotated-view fallback of MGA (detect again on the crop turned by 30, 97.5, 165, 232.5
//! and 300 degrees, mapping back with eq. 8) needs the detector and lives with the policy.

use crate::grasp::ImageGrasp;
use crate::segment::Mask;
use serde::Serialize;

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MspSpec {
    /// GAC's turn step, degrees. Default 2.
    pub gac_step_deg: f32,
    /// MGA's depth threshold T_d, metres. Default 0.009 (the reference's).
    pub depth_threshold: f32,
    /// OGR's calibration margin e_c, metres, added to the width. Default 0.008: twice the
    /// standard deviation of the calibration error on each side.
    pub calibration_margin: f32,
    /// The rotated views of the MGA fallback, degrees, and their peak threshold.
    pub fallback_rotations_deg: Vec<f32>,
    pub fallback_threshold: f32,
}

impl Default for MspSpec {
    fn default() -> Self {
        MspSpec {
            gac_step_deg: 2.0,
            depth_threshold: 0.009,
            calibration_margin: 0.008,
            fallback_rotations_deg: vec![30.0, 97.5, 165.0, 232.5, 300.0],
            fallback_threshold: 0.1,
        }
    }
}

/// A grasp's rectangle frame: centre, closing axis u and the axis v across it.
struct Frame {
    cx: f32,
    cy: f32,
    u: (f32, f32),
    v: (f32, f32),
}

impl Frame {
    fn of(g: &ImageGrasp, theta: f32) -> Frame {
        Frame {
            cx: g.x,
            cy: g.y,
            u: (theta.cos(), theta.sin()),
            v: (-theta.sin(), theta.cos()),
        }
    }

    /// The image point at (a along u, b along v).
    fn point(&self, a: f32, b: f32) -> (f32, f32) {
        (
            self.cx + a * self.u.0 + b * self.v.0,
            self.cy + a * self.u.1 + b * self.v.1,
        )
    }
}

fn inside(mask: &Mask, p: (f32, f32)) -> bool {
    mask.get(floor_i64(p.0), floor_i64(p.1))
}

/// `v.floor() as i64`, bit for bit (NaN gives 0, infinities saturate), without the call to
/// libm's `floorf` that `f32::floor` compiles to on x86-64 without SSE4.1: GAC's crossings
/// march samples the mask hundreds of thousands of times a plan, and that call was a sixth of
/// the march (`perf`, 2026-12-17).
#[inline]
pub(crate) fn floor_i64(v: f32) -> i64 {
    let t = v as i64;
    // Truncation rounds towards zero; below zero a fraction was cut upwards. Exact: below 2^24
    // both conversions are exact, and above it every f32 is an integer.
    if (t as f32) > v {
        t.saturating_sub(1)
    } else {
        t
    }
}

/// For every pixel, its Chebyshev distance in pixels to the nearest pixel not in the mask
/// (pixels beyond the image count as not in it): 0 outside, at least 1 inside. Around a point
/// in a pixel of clearance k, every point nearer than k - 1 along both axes is in the mask, so
/// the crossings march can step over those samples without looking at them.
struct Clearance {
    width: usize,
    height: usize,
    k: Vec<u16>,
}

impl Clearance {
    fn of(mask: &Mask) -> Clearance {
        let (w, h) = (mask.width as usize, mask.height as usize);
        // Two chamfer passes with unit weights to all eight neighbours give the exact
        // Chebyshev distance; a one-pixel frame of zeros stands for the outside of the image.
        let (pw, ph) = (w + 2, h + 2);
        let mut k = vec![0u16; pw * ph];
        for y in 0..h {
            for x in 0..w {
                if mask.data[y * w + x] {
                    k[(y + 1) * pw + x + 1] = u16::MAX;
                }
            }
        }
        for y in 1..ph - 1 {
            for x in 1..pw - 1 {
                let i = y * pw + x;
                let m = k[i - 1].min(k[i - pw - 1]).min(k[i - pw]).min(k[i - pw + 1]);
                k[i] = k[i].min(m.saturating_add(1));
            }
        }
        for y in (1..ph - 1).rev() {
            for x in (1..pw - 1).rev() {
                let i = y * pw + x;
                let m = k[i + 1].min(k[i + pw + 1]).min(k[i + pw]).min(k[i + pw - 1]);
                k[i] = k[i].min(m.saturating_add(1));
            }
        }
        Clearance { width: w, height: h, k }
    }

    fn at(&self, p: (f32, f32)) -> u16 {
        let (x, y) = (floor_i64(p.0), floor_i64(p.1));
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return 0;
        }
        self.k[(y as usize + 1) * (self.width + 2) + x as usize + 1]
    }
}

/// Where the line at offset `b` across the grasp leaves the mask going each way along u, as
/// the last points inside (`None` when the line's start is not inside): a march in 0.5 px steps
/// from the centre, stopping before the first sample outside. `clearance` (the mask's) only
/// lets it step over samples that are inside; the result is that of looking at every sample
/// (`tests::the_crossings_march_skips_only_samples_inside`).
fn crossings(mask: &Mask, clearance: &Clearance, f: &Frame, b: f32, reach: f32) -> Option<((f32, f32), (f32, f32))> {
    if !inside(mask, f.point(0.0, b)) {
        return None;
    }
    // A step moves a sample at most this far along either image axis.
    let step = 0.5 * f.u.0.abs().max(f.u.1.abs());
    let walk = |dir: f32| {
        let mut a = 0.0f32;
        loop {
            // The sample at `a` is inside. The next `skip` samples lie within k - 1 of it
            // along both axes (1e-3 px of slack for rounding), so they are inside too. `a` stays
            // a multiple of 0.5 below 2^22: every sum here is exact.
            let k = clearance.at(f.point(dir * a, b));
            if k > 1 && step > 0.0 {
                // Both counts are >= 0, where `as u32` is floor (and saturates at 0).
                let skip = ((f32::from(k - 1) - 1e-3) / step) as u32;
                let room = ((reach - a) * 2.0) as u32;
                a += 0.5 * skip.min(room) as f32;
            }
            if a + 0.5 <= reach && inside(mask, f.point(dir * (a + 0.5), b)) {
                a += 0.5;
            } else {
                break;
            }
        }
        f.point(dir * a, b)
    };
    Some((walk(-1.0), walk(1.0)))
}

fn angle_deg(a: (f32, f32), b: (f32, f32)) -> f32 {
    let dot = a.0 * b.0 + a.1 * b.1;
    let n = a.0.hypot(a.1) * b.0.hypot(b.1);
    if n == 0.0 {
        return 0.0;
    }
    (dot / n).clamp(-1.0, 1.0).acos().to_degrees()
}

/// GAC: `g` turned to meet the mask's edges most squarely (see the module documentation).
/// Unchanged when no turn has all four crossings.
pub fn gac(g: &ImageGrasp, mask: &Mask, spec: &MspSpec) -> ImageGrasp {
    gac_on(g, mask, &Clearance::of(mask), spec)
}

/// [`gac`] on every candidate, the mask's clearance map made once.
pub fn gac_all(candidates: &[ImageGrasp], mask: &Mask, spec: &MspSpec) -> Vec<ImageGrasp> {
    let clearance = Clearance::of(mask);
    candidates.iter().map(|g| gac_on(g, mask, &clearance, spec)).collect()
}

fn gac_on(g: &ImageGrasp, mask: &Mask, clearance: &Clearance, spec: &MspSpec) -> ImageGrasp {
    let reach = (mask.width + mask.height) as f32;
    let steps = (360.0 / spec.gac_step_deg).round() as u32;
    let half_h = g.h / 2.0;
    // (turn in degrees, cost) of every turn with all four crossings.
    let mut turns: Vec<(f32, f32)> = Vec::new();
    for s in 0..steps {
        let turn = s as f32 * spec.gac_step_deg;
        let f = Frame::of(g, g.theta + turn.to_radians());
        let (Some((tl, tr)), Some((bl, br))) = (
            crossings(mask, clearance, &f, -half_h, reach),
            crossings(mask, clearance, &f, half_h, reach),
        ) else {
            continue;
        };
        let side = f.u;
        let t1 = angle_deg((tl.0 - bl.0, tl.1 - bl.1), side);
        let t2 = angle_deg((tr.0 - br.0, tr.1 - br.1), side);
        turns.push((turn, (t1 - 90.0).abs() + (t2 - 90.0).abs()));
    }
    let Some(least) = turns.iter().map(|t| t.1).min_by(f32::total_cmp) else {
        return *g;
    };
    // Costs within one sweep step of the least are the same to the sweep's resolution; of
    // those, the smallest turn (modulo a half turn) wins. A box is square to its edges both
    // across and along, and pixel noise must not swing a grasp the detector found across the
    // short side round to the long one.
    let size = |turn: f32| {
        let t = turn.rem_euclid(180.0);
        t.min(180.0 - t)
    };
    let best = turns
        .iter()
        .filter(|t| t.1 <= least + spec.gac_step_deg)
        .min_by(|a, b| size(a.0).total_cmp(&size(b.0)).then(a.1.total_cmp(&b.1)))
        .map_or(0.0, |t| t.0);
    ImageGrasp {
        theta: crate::grasp::wrap_half_turn(g.theta + best.to_radians()),
        ..*g
    }
}

/// Pixels of the grasp's two short sides (where the fingers land), one sample per pixel.
fn finger_pixels(g: &ImageGrasp) -> Vec<(f32, f32)> {
    let f = Frame::of(g, g.theta);
    let n = g.h.ceil().max(1.0) as u32;
    let mut out = Vec::new();
    for side in [-1.0f32, 1.0] {
        for k in 0..=n {
            let b = -g.h / 2.0 + g.h * k as f32 / n as f32;
            out.push(f.point(side * g.w / 2.0, b));
        }
    }
    out
}

/// MGA's mask test: the centre inside M_r, no finger-landing pixel inside it.
pub fn mask_test(g: &ImageGrasp, mask: &Mask) -> bool {
    inside(mask, (g.x, g.y)) && !finger_pixels(g).into_iter().any(|p| inside(mask, p))
}

/// Depth at an image point of a `width`-wide depth image; 0 outside.
pub(crate) fn depth_at(depth: &[f32], width: u32, p: (f32, f32)) -> f32 {
    let (x, y) = (floor_i64(p.0), floor_i64(p.1));
    let h = depth.len() as i64 / width.max(1) as i64;
    if x < 0 || y < 0 || x >= width as i64 || y >= h {
        return 0.0;
    }
    depth[(y * width as i64 + x) as usize]
}

/// MGA's depth test (the reference's rule): every finger-landing pixel with depth lies more
/// than `depth_threshold` deeper than the centre.
pub fn depth_test(g: &ImageGrasp, depth: &[f32], width: u32, spec: &MspSpec) -> bool {
    let d0 = depth_at(depth, width, (g.x, g.y));
    d0 > 0.0
        && finger_pixels(g)
            .into_iter()
            .map(|p| depth_at(depth, width, p))
            .filter(|&d| d > 0.0)
            .all(|d| d > d0 + spec.depth_threshold)
}

/// MGA: the survivors of both tests, and g*, the one whose centre is nearest the camera.
pub fn select(candidates: &[ImageGrasp], mask: &Mask, depth: &[f32], spec: &MspSpec) -> Option<ImageGrasp> {
    candidates
        .iter()
        .filter(|g| mask_test(g, mask) && depth_test(g, depth, mask.width, spec))
        .min_by(|a, b| depth_at(depth, mask.width, (a.x, a.y)).total_cmp(&depth_at(depth, mask.width, (b.x, b.y))))
        .copied()
}

/// OGR: centre and width from the bounding rectangle, in the grasp's frame, of the grasp box
/// intersected with M_r; the width gains `margin_px` (e_c at the grasp's depth). Unchanged when
/// the box holds no mask pixel.
pub fn ogr(g: &ImageGrasp, mask: &Mask, margin_px: f32) -> ImageGrasp {
    let f = Frame::of(g, g.theta);
    let (mut a0, mut a1, mut b0, mut b1) = (f32::INFINITY, f32::NEG_INFINITY, f32::INFINITY, f32::NEG_INFINITY);
    for (x, y) in mask.pixels() {
        let (dx, dy) = (x as f32 + 0.5 - g.x, y as f32 + 0.5 - g.y);
        let a = dx * f.u.0 + dy * f.u.1;
        let b = dx * f.v.0 + dy * f.v.1;
        if a.abs() <= g.w / 2.0 && b.abs() <= g.h / 2.0 {
            a0 = a0.min(a - 0.5);
            a1 = a1.max(a + 0.5);
            b0 = b0.min(b - 0.5);
            b1 = b1.max(b + 0.5);
        }
    }
    if !a0.is_finite() {
        return *g;
    }
    let (x, y) = f.point((a0 + a1) / 2.0, (b0 + b1) / 2.0);
    ImageGrasp {
        x,
        y,
        w: a1 - a0 + margin_px,
        ..*g
    }
}

#[cfg(test)]
mod tests;
