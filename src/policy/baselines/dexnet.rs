//! `dexnet4-style`: Dex-Net 4.0's parallel-jaw policy on the home crop. The antipodal
//! depth-image sampler (gqcnn's `AntipodalDepthImageGraspSampler`: depth-gradient edges, their
//! normals, pairs of edge pixels inside both friction cones and the gripper's opening) draws
//! the seeds; the cross-entropy method with a Gaussian mixture ([`super::cem`]) refines them
//! with gqcnn's published parameters. Without a learned GQ-CNN the quality is a robust analytic
//! score: the antipodal test (both edges inside the friction cone within the stroke, finger
//! clearance, centring) averaged over sampled pose noise, the way Dex-Net's labels are robust
//! epsilon quality under pose uncertainty.
//!
//! Not applicable here: gqcnn's three depths per grasp, since the executor's guarded descent
//! sets the depth (the parameter is recorded as such).

use super::cem::{cem, CemSpec};
use super::{best_of, CropSpec, HomeCrop};
use crate::detect::antipodal::{Antipodal, Scorer};
use crate::error::Result;
use crate::grasp::ImageGrasp;
use crate::policy::{Observation, Policy};
use crate::rng::Rng;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, Normal};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SamplerSpec {
    /// Friction coefficient of the cones (gqcnn's 1.0).
    pub friction: f32,
    /// Depth gradient that makes an edge pixel, metres per pixel (gqcnn's 0.0025).
    pub depth_grad_thresh: f32,
    /// Edge pixels considered for pairs, at most (drawn at random).
    pub max_edges: usize,
    /// Narrowest pair, metres.
    pub min_width: f32,
    /// gqcnn's depths per grasp; not applicable with a guarded descent (see the module docs).
    pub depths_per_grasp: u32,
}

impl Default for SamplerSpec {
    fn default() -> Self {
        SamplerSpec {
            friction: 1.0,
            depth_grad_thresh: 0.0025,
            max_edges: 1200,
            min_width: 0.005,
            depths_per_grasp: 3,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RobustSpec {
    /// Pose noise samples per grasp, and their standard deviations.
    pub samples: usize,
    pub sigma_translation: f32,
    pub sigma_rotation_deg: f32,
}

impl Default for RobustSpec {
    fn default() -> Self {
        RobustSpec {
            samples: 8,
            // The calibration error's scale: 2 mm and a few degrees.
            sigma_translation: 0.002,
            sigma_rotation_deg: 3.0,
        }
    }
}

#[derive(Debug, Default)]
pub struct Dexnet4Style {
    pub crop: CropSpec,
    pub sampler: SamplerSpec,
    pub cem: CemSpec,
    pub robust: RobustSpec,
}

/// A seed grasp from an antipodal pair: centre and closing angle, crop pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairGrasp {
    pub x: f32,
    pub y: f32,
    pub theta: f32,
}

/// gqcnn's antipodal sampler on a depth crop: up to `count` pairs drawn at random from all
/// valid pairs of (a random subset of) the edge pixels.
pub fn antipodal_pairs(
    depth: &[f32],
    n: usize,
    fx: f32,
    stroke: f32,
    spec: &SamplerSpec,
    count: usize,
    rng: &mut Rng,
) -> Vec<PairGrasp> {
    let mut edges: Vec<(f32, f32, f32, f32)> = Vec::new(); // x, y, normal x, normal y
    for y in 1..n.saturating_sub(1) {
        for x in 1..n - 1 {
            let at = |x: usize, y: usize| depth[y * n + x];
            let (l, r, u, d) = (at(x - 1, y), at(x + 1, y), at(x, y - 1), at(x, y + 1));
            if l <= 0.0 || r <= 0.0 || u <= 0.0 || d <= 0.0 {
                continue;
            }
            let (gx, gy) = ((r - l) / 2.0, (d - u) / 2.0);
            let g = gx.hypot(gy);
            if g > spec.depth_grad_thresh {
                // The gradient points to greater depth: away from the surface on top, outwards.
                edges.push((x as f32 + 0.5, y as f32 + 0.5, gx / g, gy / g));
            }
        }
    }
    edges.shuffle(rng);
    edges.truncate(spec.max_edges);
    let cone = (1.0 / (1.0 + spec.friction * spec.friction)).sqrt();
    let mut pairs = Vec::new();
    for (i, a) in edges.iter().enumerate() {
        for b in &edges[i + 1..] {
            let (vx, vy) = (b.0 - a.0, b.1 - a.1);
            let dist = vx.hypot(vy);
            let mid = depth[((a.1 + b.1) / 2.0) as usize * n + ((a.0 + b.0) / 2.0) as usize];
            if mid <= 0.0 || dist < spec.min_width * fx / mid || dist > stroke * fx / mid {
                continue;
            }
            let (ux, uy) = (vx / dist, vy / dist);
            // a's outward normal points away from b, b's away from a.
            if -(a.2 * ux + a.3 * uy) >= cone && (b.2 * ux + b.3 * uy) >= cone {
                pairs.push(PairGrasp {
                    x: (a.0 + b.0) / 2.0,
                    y: (a.1 + b.1) / 2.0,
                    theta: uy.atan2(ux),
                });
            }
        }
    }
    pairs.shuffle(rng);
    pairs.truncate(count);
    pairs
}

/// The CEM vector of a grasp: centre and the double angle (scaled so a turn weighs like
/// `ANGLE_SCALE` pixels), which has no wrap at pi.
const ANGLE_SCALE: f64 = 10.0;

fn features(g: &PairGrasp) -> Vec<f64> {
    let a = 2.0 * g.theta as f64;
    vec![g.x as f64, g.y as f64, ANGLE_SCALE * a.cos(), ANGLE_SCALE * a.sin()]
}

fn grasp_of(f: &[f64]) -> PairGrasp {
    PairGrasp {
        x: f[0] as f32,
        y: f[1] as f32,
        theta: (f[3].atan2(f[2]) / 2.0) as f32,
    }
}

impl Policy for Dexnet4Style {
    fn name(&self) -> &'static str {
        "dexnet4-style"
    }

    fn parameters(&self) -> serde_json::Value {
        serde_json::json!({
            "crop": self.crop,
            "sampler": self.sampler,
            "cem": self.cem,
            "quality": "robust antipodal (analytic)",
            "robust": self.robust,
        })
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let mut rng = obs.policy_rng();
        let gripper = obs.gripper();
        let crops = HomeCrop::cover(obs, &self.crop)?;
        // Each crop's own CEM, in order from one generator, so runs repeat exactly.
        let found: Vec<_> = crops
            .iter()
            .map(|crop| self.plan_crop(crop, gripper, &mut rng))
            .collect();
        Ok(best_of(&crops, found))
    }
}

impl Dexnet4Style {
    /// The sampler and CEM on one crop (seeds in its own part): the best grasp in crop pixels
    /// and its robust score, or none.
    fn plan_crop(
        &self,
        crop: &HomeCrop,
        gripper: &crate::execution::GripperSpec,
        rng: &mut Rng,
    ) -> Option<(ImageGrasp, f64)> {
        let spec = Antipodal {
            friction: self.sampler.friction,
            ..Antipodal::default()
        };
        let scorer = Scorer::new(spec, &crop.input(gripper))?;
        let n = crop.size as usize;
        let mut seeds = antipodal_pairs(
            &crop.depth,
            n,
            crop.fx,
            gripper.stroke,
            &self.sampler,
            self.cem.seeds,
            rng,
        );
        seeds.retain(|g| crop.owns(g.x, g.y));
        if seeds.is_empty() {
            return None;
        }
        // Common random numbers: the same pose noise for every grasp of this plan, so that the
        // score is a fixed function CEM can climb.
        let d = crop.depth_at(seeds[0].x, seeds[0].y).max(0.1);
        let sigma_px = self.robust.sigma_translation * crop.fx / d;
        let (pos, rot) = (
            Normal::new(0.0, sigma_px.max(1e-6)).expect("finite sigma"),
            Normal::new(0.0, self.robust.sigma_rotation_deg.to_radians().max(1e-6)).expect("finite sigma"),
        );
        let noise: Vec<(f32, f32, f32)> = (0..self.robust.samples.max(1))
            .map(|_| (pos.sample(rng), pos.sample(rng), rot.sample(rng)))
            .collect();
        let robust = |g: &PairGrasp| -> f64 {
            noise
                .iter()
                .map(|(dx, dy, da)| scorer.score(g.x + dx, g.y + dy, g.theta + da).0 as f64)
                .sum::<f64>()
                / noise.len() as f64
        };
        let mut score = |f: &[f64]| robust(&grasp_of(f));
        let seeds: Vec<Vec<f64>> = seeds.iter().map(features).collect();
        let (best, q) = cem(seeds, &mut score, &self.cem, rng)?;
        if q <= 0.0 {
            return None;
        }
        let g = grasp_of(&best);
        let (_, width) = scorer.score(g.x, g.y, g.theta);
        if width <= 0.0 {
            return None;
        }
        Some((
            ImageGrasp {
                x: g.x.floor() + 0.5,
                y: g.y.floor() + 0.5,
                w: width,
                h: width / 2.0,
                theta: crate::grasp::wrap_half_turn(g.theta),
                quality: q as f32,
            },
            q,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn the_sampler_finds_the_two_faces_of_a_box_and_no_pair_on_a_flat_table() {
        let n = 120usize;
        let fx = 645.0 / 2.86;
        // A box 30 x 60 px (at 1.8 mm per px: 5.4 x 10.8 cm) 3 cm high on a 0.40 m table.
        let boxed: Vec<f32> = (0..n * n)
            .map(|k| {
                if (45..75).contains(&(k % n)) && (30..90).contains(&(k / n)) {
                    0.37
                } else {
                    0.40
                }
            })
            .collect();
        let mut rng = Rng::seed_from_u64(1);
        let pairs = antipodal_pairs(&boxed, n, fx, 0.086, &SamplerSpec::default(), 128, &mut rng);
        assert!(pairs.len() >= 50, "{} pairs", pairs.len());
        // Every centre on the box; nearly all across its short side (x) within the 45 degree
        // cone of mu = 1 (the long side is wider than the stroke). The rest pair the slanted
        // normals of a corner's pixels, which the quality then rejects, as in gqcnn.
        assert!(pairs
            .iter()
            .all(|p| (44.0..76.0).contains(&p.x) && (29.0..91.0).contains(&p.y)));
        let across = pairs
            .iter()
            .filter(|p| p.theta.cos().abs() >= 0.7 && (p.x - 60.0).abs() < 3.0)
            .count();
        assert!(across as f32 >= 0.9 * pairs.len() as f32, "{across} of {}", pairs.len());
        let flat = vec![0.40f32; n * n];
        assert!(antipodal_pairs(&flat, n, fx, 0.086, &SamplerSpec::default(), 128, &mut rng).is_empty());
    }

    #[test]
    fn features_round_trip_the_grasp_and_its_angle_modulo_a_half_turn() {
        let g = PairGrasp {
            x: 10.0,
            y: 20.0,
            theta: 2.9,
        };
        let back = grasp_of(&features(&g));
        assert!((back.x - 10.0).abs() < 1e-5 && (back.y - 20.0).abs() < 1e-5);
        assert!((crate::grasp::wrap_half_turn(back.theta) - crate::grasp::wrap_half_turn(2.9)).abs() < 1e-5);
    }
}
