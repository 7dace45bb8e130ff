//! `oracle`: the upper bound of what the simulated gripper allows. It is allowed ground truth:
//! it takes objects topmost first (by the nearest depth pixel of each true visible mask) and on
//! the first that offers one, the narrowest grasp across its mask whose fingers land clear.
//!
//! A candidate is an angle through the mask's centroid: the mask's extent along the closing
//! direction within a pad-wide band gives the width, and the grasp centre is the middle of that
//! extent (not the centroid, or one finger would land on the object). Its two finger footprints,
//! at the opening the gripper will use, are looked up in the depth image: the surface under
//! each must lie `min_grip_depth` below the surface at the centre, and the surface under the
//! palm no higher than a finger length above the finger tips, or the descent would stop on
//! whatever is there and pinch the object by its top edge (measured: most slips in clutter came
//! from descents stopped 15-30 mm short). Objects are tried topmost first, each from a camera
//! moved straight above it.

use super::{Observation, Policy, View};
use crate::camera::Region;
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;

#[derive(Debug, Clone)]
pub struct OraclePolicy {
    pub angle_step_deg: f32,
    /// The gripper it plans for: stroke, pads, fingers and opening margin.
    pub gripper: GripperSpec,
    /// Smallest mask, in pixels, worth a grasp; smaller slivers are skipped.
    pub min_pixels: usize,
    /// How far the fingers must reach below the surface at the grasp centre, metres: the
    /// executor's insertion (3.5 cm) less 5 mm.
    pub min_grip_depth: f32,
    /// Objects tried, topmost first, before settling for the best grasp found.
    pub max_objects: usize,
    /// Side of the centre block rendered once the camera is above an object, pixels.
    pub aligned_view_px: u32,
}

impl Default for OraclePolicy {
    fn default() -> Self {
        OraclePolicy {
            angle_step_deg: 5.0,
            gripper: GripperSpec::default(),
            min_pixels: 30,
            min_grip_depth: 0.03,
            max_objects: 4,
            aligned_view_px: 448,
        }
    }
}

/// A candidate grasp and how far its fingers reach below the centre surface (capped at the
/// insertion depth: deeper is no better).
struct Candidate {
    grasp: ImageGrasp,
    reach: f32,
}

impl OraclePolicy {
    /// The best candidate on the object whose visible pixels (in `view`'s region) are `pixels`.
    fn best_on(&self, view: &View, ids: &[u32], id: u32, pixels: &[(f32, f32)]) -> Option<Candidate> {
        let w = view.width();
        let h = view.region.height as usize;
        let n = pixels.len() as f32;
        let (cx, cy) = pixels.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
        let at = |x: f32, y: f32| -> Option<usize> {
            (x >= 0.0 && y >= 0.0 && (x as usize) < w && (y as usize) < h).then(|| y as usize * w + x as usize)
        };
        let k = at(cx, cy)?;
        if ids[k] != id {
            // The centroid is off the object (a ring, an L): no grasp through it.
            return None;
        }
        let fx = view.camera.intrinsics.fx;
        let px = |metres: f32, depth: f32| metres * fx / depth;
        let g = &self.gripper;
        let depth0 = view.depth[k];
        let max_px = px(g.stroke - g.opening_margin, depth0);
        let pad = px(g.pad_width / 2.0, depth0);
        let mut best: Option<(Candidate, f32)> = None;
        let steps = (180.0 / self.angle_step_deg) as u32;
        for s in 0..steps {
            let theta = (s as f32 * self.angle_step_deg).to_radians();
            let (c, sn) = (theta.cos(), theta.sin());
            let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
            for &(x, y) in pixels {
                let (dx, dy) = (x - cx, y - cy);
                if (-dx * sn + dy * c).abs() <= pad {
                    let along = dx * c + dy * sn;
                    lo = lo.min(along);
                    hi = hi.max(along);
                }
            }
            let width = hi - lo;
            if !width.is_finite() || width > max_px {
                continue;
            }
            let mid = (lo + hi) / 2.0;
            let (gx, gy) = (cx + mid * c, cy + mid * sn);
            let Some(centre) = at(gx, gy).filter(|&k| ids[k] == id) else {
                continue;
            };
            let depth = view.depth[centre];
            // Inner finger faces at half the opening; footprints a finger thick beyond that.
            let half_open = (width + px(g.opening_margin, depth)) / 2.0;
            let thick = px(g.finger_thickness, depth);
            let half_pad = px(g.pad_width / 2.0, depth);
            // The nearest surface in a rectangle of the grasp frame (along, across), sampled
            // every `step` pixels; outside the view counts as far (the table beyond it).
            let nearest_in = |a0: f32, a1: f32, b: f32, step: f32| {
                let mut nearest = f32::INFINITY;
                let mut a = a0;
                while a <= a1 {
                    let mut bb = -b;
                    while bb <= b {
                        if let Some(k) = at(gx + a * c - bb * sn, gy + a * sn + bb * c) {
                            if view.depth[k] > 0.0 {
                                nearest = nearest.min(view.depth[k]);
                            }
                        }
                        bb += step;
                    }
                    a += step;
                }
                nearest
            };
            let fingers = nearest_in(half_open, half_open + thick, half_pad, 1.0).min(nearest_in(
                -half_open - thick,
                -half_open,
                half_pad,
                1.0,
            ));
            // The palm, a finger length above the tips, must clear everything under it too.
            let [palm_a, palm_b] = g.palm_half_extents();
            let palm = nearest_in(-px(palm_a, depth), px(palm_a, depth), px(palm_b, depth), 2.0);
            let reach = (fingers - depth).min(palm + g.finger_length - depth).min(g.insertion);
            let candidate = Candidate {
                // Image grasps are in full-image pixels.
                grasp: ImageGrasp {
                    x: gx + view.region.x as f32,
                    y: gy + view.region.y as f32,
                    w: width,
                    h: 2.0 * half_pad,
                    theta,
                    quality: 1.0,
                },
                reach,
            };
            // Deepest reach first (up to the insertion depth), then the narrowest.
            let better = match &best {
                None => true,
                Some((b, bw)) => reach > b.reach + 1e-4 || ((reach - b.reach).abs() <= 1e-4 && width < *bw),
            };
            if better {
                best = Some((candidate, width));
            }
        }
        best.map(|(c, _)| c)
    }
}

impl Policy for OraclePolicy {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn is_oracle(&self) -> bool {
        true
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let home = *obs.camera();
        obs.render_full()?;
        let order = topmost_first(obs)?;
        // Topmost first; the first object with a grasp that reaches deep enough wins; failing
        // that, the deepest-reaching grasp of those tried.
        let mut fallback: Option<(u32, [f32; 2], f32)> = None;
        for &(id, above) in order.iter().take(self.max_objects) {
            let Some(c) = self.aligned(obs, id, above)? else {
                continue;
            };
            if c.reach >= self.min_grip_depth {
                return Ok(Some(c.grasp));
            }
            if fallback.is_none_or(|f| c.reach > f.2) {
                fallback = Some((id, above, c.reach));
            }
        }
        let Some((id, above, _)) = fallback else {
            obs.move_camera_to(home.position().x, home.position().y);
            return Ok(None);
        };
        Ok(self.aligned(obs, id, above)?.map(|c| c.grasp))
    }
}

impl OraclePolicy {
    /// Moves the camera above object `id` (at world x/y `above`), renders the centre block, and
    /// plans on the object there. Looking straight down removes the perspective offset between
    /// a round object's silhouette and its axis (about 1 cm at 12 cm off the optical axis,
    /// measured), which put fingers on lying bottles.
    fn aligned(&self, obs: &mut Observation, id: u32, above: [f32; 2]) -> Result<Option<Candidate>> {
        obs.move_camera_to(above[0], above[1]);
        let region = Region::centred(&obs.camera().intrinsics, self.aligned_view_px);
        obs.render(region)?;
        let ids = obs.ground_truth_ids()?.to_vec();
        let Some(view) = obs.last_view() else { return Ok(None) };
        let w = view.width();
        let pixels: Vec<(f32, f32)> = ids
            .iter()
            .enumerate()
            .filter(|(k, &i)| i == id && view.depth[*k] > 0.0)
            .map(|(k, _)| ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5))
            .collect();
        if pixels.len() < self.min_pixels {
            return Ok(None);
        }
        Ok(self.best_on(view, &ids, id, &pixels))
    }
}

/// The objects of the current (full) view, nearest depth first, each with the world x/y of its
/// visible centroid.
fn topmost_first(obs: &Observation) -> Result<Vec<(u32, [f32; 2])>> {
    let ids = obs.ground_truth_ids()?;
    let Some(view) = obs.last_view() else { return Ok(vec![]) };
    let w = view.width();
    // id -> (nearest depth, sum x, sum y, sum depth, count)
    let mut stats: std::collections::BTreeMap<u32, (f32, f64, f64, f64, usize)> = Default::default();
    for (k, &id) in ids.iter().enumerate() {
        let d = view.depth[k];
        if id != 0 && d > 0.0 {
            let e = stats.entry(id).or_insert((f32::INFINITY, 0.0, 0.0, 0.0, 0));
            e.0 = e.0.min(d);
            e.1 += (k % w) as f64 + 0.5;
            e.2 += (k / w) as f64 + 0.5;
            e.3 += d as f64;
            e.4 += 1;
        }
    }
    let mut order: Vec<(u32, f32, [f32; 2])> = stats
        .into_iter()
        .map(|(id, (near, sx, sy, sd, n))| {
            let n = n as f64;
            let uv = nalgebra::Point2::new(
                (sx / n) as f32 + view.region.x as f32,
                (sy / n) as f32 + view.region.y as f32,
            );
            let p = view.camera.deproject_world(&uv, (sd / n) as f32);
            (id, near, [p.x, p.y])
        })
        .collect();
    order.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
    Ok(order.into_iter().map(|(id, _, xy)| (id, xy)).collect())
}
