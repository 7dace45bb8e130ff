//! `graspnet-planar-style`: the planar-rectangle baseline. Dense candidates from the detector's
//! maps (every pixel on a stride above the quality threshold, at its angle and at the angle
//! bins either side of it), non-maximum suppression of rectangles that are the same grasp
//! (centres closer than a quarter of the opening and angles within 30 degrees, GraspNet's
//! translation and rotation thresholds in the image plane), a collision check of both finger
//! footprints against the depth image, and the best-quality survivor.

use super::{best_of, detect_all, fingers_clear, CropSpec, HomeCrop};
use crate::detect::{GraspDetector, GraspMaps};
use crate::error::Result;
use crate::grasp::ImageGrasp;
use crate::policy::{Observation, Policy};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PlanarSpec {
    /// Candidate pixels every `stride` px with quality at least `threshold`.
    pub stride: u32,
    pub threshold: f32,
    /// Extra angles either side of each map angle, degrees.
    pub angle_bin_deg: f32,
    /// NMS: same grasp when centres are closer than `nms_distance` x opening and angles within
    /// `nms_angle_deg`.
    pub nms_distance: f32,
    pub nms_angle_deg: f32,
    /// Free space under each finger below the centre's surface, metres.
    pub clearance: f32,
    /// Candidates kept after NMS for the collision check, best first.
    pub max_candidates: usize,
}

impl Default for PlanarSpec {
    fn default() -> Self {
        PlanarSpec {
            stride: 2,
            threshold: 0.3,
            angle_bin_deg: 15.0,
            nms_distance: 0.25,
            nms_angle_deg: 30.0,
            clearance: 0.01,
            max_candidates: 300,
        }
    }
}

pub struct GraspnetPlanar {
    pub crop: CropSpec,
    pub spec: PlanarSpec,
    detector: Box<dyn GraspDetector>,
}

impl GraspnetPlanar {
    pub fn new(detector: Box<dyn GraspDetector>) -> Self {
        GraspnetPlanar {
            crop: CropSpec::default(),
            spec: PlanarSpec::default(),
            detector,
        }
    }
}

/// Dense candidates from the maps, best first.
pub fn dense(maps: &GraspMaps, spec: &PlanarSpec) -> Vec<ImageGrasp> {
    let n = maps.size as usize;
    let bin = spec.angle_bin_deg.to_radians();
    let mut out = Vec::new();
    for y in (0..n).step_by(spec.stride.max(1) as usize) {
        for x in (0..n).step_by(spec.stride.max(1) as usize) {
            let k = y * n + x;
            let q = maps.quality[k];
            if q < spec.threshold {
                continue;
            }
            for da in [0.0, -bin, bin] {
                out.push(ImageGrasp {
                    x: x as f32 + 0.5,
                    y: y as f32 + 0.5,
                    w: maps.width[k],
                    h: maps.width[k] / 2.0,
                    theta: crate::grasp::wrap_half_turn(maps.angle[k] + da),
                    // The map's own angle ranks first among equals.
                    quality: if da == 0.0 { q } else { q * 0.999 },
                });
            }
        }
    }
    out.sort_by(|a, b| {
        b.quality
            .total_cmp(&a.quality)
            .then(a.y.total_cmp(&b.y))
            .then(a.x.total_cmp(&b.x))
    });
    out
}

fn angle_between(a: f32, b: f32) -> f32 {
    let d = (a - b).rem_euclid(std::f32::consts::PI);
    d.min(std::f32::consts::PI - d)
}

/// Greedy NMS over candidates sorted best first.
pub fn nms(sorted: &[ImageGrasp], spec: &PlanarSpec) -> Vec<ImageGrasp> {
    let mut kept: Vec<ImageGrasp> = Vec::new();
    for g in sorted {
        let same = kept.iter().any(|k| {
            (g.x - k.x).hypot(g.y - k.y) < spec.nms_distance * k.w.max(g.w)
                && angle_between(g.theta, k.theta) < spec.nms_angle_deg.to_radians()
        });
        if !same {
            kept.push(*g);
            if kept.len() >= spec.max_candidates {
                break;
            }
        }
    }
    kept
}

impl Policy for GraspnetPlanar {
    fn name(&self) -> &'static str {
        "graspnet-planar-style"
    }

    fn parameters(&self) -> serde_json::Value {
        crate::policy::parameters_with(
            None,
            self.detector.as_ref(),
            serde_json::json!({ "crop": self.crop, "planar": self.spec }),
        )
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let gripper = obs.gripper();
        let crops = HomeCrop::cover(obs, &self.crop)?;
        let maps = detect_all(self.detector.as_mut(), &crops, gripper)?;
        let found = crops.iter().zip(&maps).map(|(crop, maps)| {
            let own: Vec<ImageGrasp> = dense(maps, &self.spec)
                .into_iter()
                .filter(|g| crop.owns(g.x, g.y))
                .collect();
            nms(&own, &self.spec)
                .into_iter()
                .find(|g| fingers_clear(crop, g, gripper, self.spec.clearance))
                .map(|g| (g, g.quality))
        });
        Ok(best_of(&crops, found))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn g(x: f32, theta: f32, q: f32) -> ImageGrasp {
        ImageGrasp {
            x,
            y: 50.0,
            w: 40.0,
            h: 20.0,
            theta,
            quality: q,
        }
    }

    #[test]
    fn nms_keeps_one_of_two_overlapping_rectangles_and_both_of_two_apart() {
        let spec = PlanarSpec::default();
        let kept = nms(&[g(50.0, 0.0, 0.9), g(53.0, 0.1, 0.8)], &spec);
        assert_eq!(kept, vec![g(50.0, 0.0, 0.9)]);
        // Same place, crossing directions: two grasps.
        assert_eq!(nms(&[g(50.0, 0.0, 0.9), g(50.0, 1.5, 0.8)], &spec).len(), 2);
        // Apart: two grasps.
        assert_eq!(nms(&[g(50.0, 0.0, 0.9), g(80.0, 0.0, 0.8)], &spec).len(), 2);
        // Angles wrap at pi: 3.1 and 0.0 are the same direction.
        assert_eq!(nms(&[g(50.0, 3.1, 0.9), g(51.0, 0.0, 0.8)], &spec).len(), 1);
    }

    #[test]
    fn dense_candidates_cover_the_map_angle_and_its_neighbouring_bins_best_first() {
        let n = 8u32;
        let mut maps = GraspMaps {
            size: n,
            quality: vec![0.0; 64],
            angle: vec![0.0; 64],
            width: vec![10.0; 64],
        };
        maps.quality[2 * 8 + 2] = 0.5;
        maps.quality[4 * 8 + 4] = 0.9;
        maps.angle[4 * 8 + 4] = 0.2;
        let c = dense(&maps, &PlanarSpec::default());
        assert_eq!(c.len(), 6);
        assert_eq!((c[0].x, c[0].y, c[0].theta), (4.5, 4.5, 0.2));
        assert!(c[..3].iter().all(|g| g.x == 4.5));
        assert!(c.iter().any(|g| (g.theta - (0.2 + 15f32.to_radians())).abs() < 1e-5));
    }
}
