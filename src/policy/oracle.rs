//! `oracle`: the upper bound of what the simulated gripper allows. It is allowed ground truth:
//! it picks the topmost object (the instance with the nearest depth pixel in the home view) and
//! the narrowest antipodal grasp across that object's true visible mask.

use super::{Observation, Policy};
use crate::error::Result;
use crate::grasp::ImageGrasp;

/// Angles tried, and the pad half-width in pixels used to measure the mask's width.
#[derive(Debug, Clone)]
pub struct OraclePolicy {
    pub angle_step_deg: f32,
    /// Gripper stroke in metres: wider mask cross-sections are not grasps.
    pub stroke: f32,
    /// Smallest mask, in pixels, worth a grasp; smaller slivers are skipped.
    pub min_pixels: usize,
}

impl Default for OraclePolicy {
    fn default() -> Self {
        OraclePolicy {
            angle_step_deg: 5.0,
            stroke: 0.086,
            min_pixels: 30,
        }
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
        obs.render_full()?;
        let ids = obs.ground_truth_ids()?.to_vec();
        let Some(view) = obs.last_view() else { return Ok(None) };
        let w = view.width();
        // Per object: its nearest depth and its visible pixels.
        let mut nearest: std::collections::BTreeMap<u32, f32> = std::collections::BTreeMap::new();
        for (k, &id) in ids.iter().enumerate() {
            if id != 0 && view.depth[k] > 0.0 {
                let e = nearest.entry(id).or_insert(f32::INFINITY);
                *e = e.min(view.depth[k]);
            }
        }
        // Topmost first; fall back to the next when the topmost offers no grasp.
        let mut order: Vec<(u32, f32)> = nearest.into_iter().collect();
        order.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        for (id, _) in order {
            let pixels: Vec<(f32, f32)> = ids
                .iter()
                .enumerate()
                .filter(|(_, &i)| i == id)
                .map(|(k, _)| ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5))
                .collect();
            if pixels.len() < self.min_pixels {
                continue;
            }
            let n = pixels.len() as f32;
            let (cx, cy) = pixels.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
            let k = (cy as usize).min(view.region.height as usize - 1) * w + (cx as usize).min(w - 1);
            if ids[k] != id {
                // The centroid is off the object (a ring, an L): no centre grasp.
                continue;
            }
            let depth = view.depth[k];
            let fx = view.camera.intrinsics.fx;
            let max_px = self.stroke * fx / depth;
            let pad = 0.01 * fx / depth;
            let mut best: Option<(f32, f32)> = None;
            let steps = (180.0 / self.angle_step_deg) as u32;
            for s in 0..steps {
                let theta = (s as f32 * self.angle_step_deg).to_radians();
                let (c, sn) = (theta.cos(), theta.sin());
                // Extent of the mask along the closing direction, within a pad-wide band.
                let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
                for &(x, y) in &pixels {
                    let (dx, dy) = (x - cx, y - cy);
                    let across = -dx * sn + dy * c;
                    if across.abs() <= pad {
                        let along = dx * c + dy * sn;
                        lo = lo.min(along);
                        hi = hi.max(along);
                    }
                }
                let width = hi - lo;
                if width.is_finite() && width <= max_px && best.is_none_or(|b| width < b.1) {
                    best = Some((theta, width));
                }
            }
            if let Some((theta, width)) = best {
                return Ok(Some(ImageGrasp {
                    x: cx,
                    y: cy,
                    w: width,
                    h: 2.0 * pad,
                    theta,
                    quality: 1.0,
                }));
            }
        }
        Ok(None)
    }
}
