//! `mask-guided`: the segment-everything approach the paper argues against (its refs. 11-12).
//! Every instance of the home crop is segmented with the chosen segmenter from a grid of
//! prompts (a prompt already inside an instance, or on the table, is skipped); instances are
//! ordered by occlusion from depth along their shared borders (across a border, the side
//! nearer the camera by more than `occlusion_step` lies on top); the detector's candidates are
//! kept only inside instances nothing lies on, and the best quality is executed.

use super::{best_of, CropSpec, HomeCrop};
use crate::detect::{candidates, GraspDetector};
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;
use crate::policy::{Observation, Policy};
use crate::segment::{SegmentInput, Segmenter};
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MaskGuidedSpec {
    /// Prompt grid spacing, crop pixels.
    pub grid: u32,
    /// Pixels within this of the table's depth are table, metres.
    pub table_margin: f32,
    /// Instances smaller than this are dropped, pixels.
    pub min_pixels: usize,
    /// A border step larger than this says which side lies on top, metres.
    pub occlusion_step: f32,
    /// Border pixel pairs needed before one instance counts as lying on another.
    pub min_votes: u32,
}

impl Default for MaskGuidedSpec {
    fn default() -> Self {
        MaskGuidedSpec {
            grid: 12,
            table_margin: 0.008,
            min_pixels: 20,
            occlusion_step: 0.005,
            min_votes: 3,
        }
    }
}

pub struct MaskGuided {
    pub crop: CropSpec,
    pub spec: MaskGuidedSpec,
    segmenter: Box<dyn Segmenter>,
    detector: Box<dyn GraspDetector>,
}

impl MaskGuided {
    pub fn new(segmenter: Box<dyn Segmenter>, detector: Box<dyn GraspDetector>) -> Self {
        MaskGuided {
            crop: CropSpec::default(),
            spec: MaskGuidedSpec::default(),
            segmenter,
            detector,
        }
    }
}

/// Instance labels (0 = none) of every pixel, from a grid of single-point prompts.
pub fn segment_all(
    segmenter: &mut dyn Segmenter,
    input: &SegmentInput,
    table_depth: f32,
    spec: &MaskGuidedSpec,
) -> Result<(Vec<u32>, u32)> {
    let (w, h) = (input.width, input.height);
    let foreground = |k: usize| input.depth[k] > 0.0 && input.depth[k] < table_depth - spec.table_margin;
    let mut labels = vec![0u32; (w * h) as usize];
    let mut count = 0;
    let g = spec.grid.max(1);
    for y in (g / 2..h).step_by(g as usize) {
        for x in (g / 2..w).step_by(g as usize) {
            let k = (y * w + x) as usize;
            if labels[k] != 0 || !foreground(k) {
                continue;
            }
            let mask = segmenter.segment(input, &[(x, y)])?;
            let new: Vec<usize> = (0..labels.len())
                .filter(|&i| mask.data[i] && labels[i] == 0 && foreground(i))
                .collect();
            if new.len() >= spec.min_pixels {
                count += 1;
                for i in new {
                    labels[i] = count;
                }
            }
        }
    }
    Ok((labels, count))
}

/// For each instance 1..=count, whether another lies on it: across their shared border the
/// other's pixels are nearer by more than the step, more often than the reverse and at least
/// `min_votes` times.
pub fn occluded(labels: &[u32], count: u32, depth: &[f32], width: u32, spec: &MaskGuidedSpec) -> Vec<bool> {
    let n = count as usize + 1;
    let mut votes = vec![0u32; n * n]; // votes[a * n + b]: a above b
    let h = labels.len() / width.max(1) as usize;
    let w = width as usize;
    for y in 0..h {
        for x in 0..w {
            let k = y * w + x;
            for j in [(x + 1 < w).then_some(k + 1), (y + 1 < h).then_some(k + w)]
                .into_iter()
                .flatten()
            {
                let (a, b) = (labels[k] as usize, labels[j] as usize);
                if a == 0 || b == 0 || a == b {
                    continue;
                }
                if depth[k] < depth[j] - spec.occlusion_step {
                    votes[a * n + b] += 1;
                } else if depth[j] < depth[k] - spec.occlusion_step {
                    votes[b * n + a] += 1;
                }
            }
        }
    }
    (0..n)
        .map(|b| b > 0 && (1..n).any(|a| votes[a * n + b] >= spec.min_votes && votes[a * n + b] > votes[b * n + a]))
        .collect()
}

impl Policy for MaskGuided {
    fn name(&self) -> &'static str {
        "mask-guided"
    }

    fn is_oracle(&self) -> bool {
        self.segmenter.is_oracle()
    }

    fn parameters(&self) -> serde_json::Value {
        crate::policy::parameters_with(
            Some(self.segmenter.as_ref()),
            self.detector.as_ref(),
            serde_json::json!({ "crop": self.crop, "mask_guided": self.spec }),
        )
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let gripper = obs.gripper();
        let crops = HomeCrop::cover(obs, &self.crop)?;
        let width = obs.camera().intrinsics.width;
        let mut found = Vec::with_capacity(crops.len());
        for crop in &crops {
            // Instance ids only for an oracle segmenter, resized to the crop (nearest).
            let ids: Option<Vec<u32>> = if self.is_oracle() {
                let full = obs.ground_truth_ids()?;
                Some(
                    (0..crop.size * crop.size)
                        .map(|k| {
                            let (x, y) = crop.image_pixel(k % crop.size, k / crop.size);
                            full[(y * width + x) as usize]
                        })
                        .collect(),
                )
            } else {
                None
            };
            found.push(self.plan_crop(crop, ids.as_deref(), gripper)?);
        }
        Ok(best_of(&crops, found))
    }
}

impl MaskGuided {
    /// Segment everything in one crop and take the best candidate on an unoccluded instance
    /// that the crop owns (crop pixels, with its quality).
    fn plan_crop(
        &mut self,
        crop: &HomeCrop,
        ids: Option<&[u32]>,
        gripper: &GripperSpec,
    ) -> Result<Option<(ImageGrasp, f32)>> {
        let input = SegmentInput {
            width: crop.size,
            height: crop.size,
            rgb: &crop.rgb,
            depth: &crop.depth,
            ids,
        };
        let table = crop.view.camera.world_from_camera.translation.z;
        let (labels, count) = segment_all(self.segmenter.as_mut(), &input, table, &self.spec)?;
        let below = occluded(&labels, count, &crop.depth, crop.size, &self.spec);
        let maps = self.detector.detect(&crop.input(gripper))?;
        let n = crop.size as usize;
        let best = candidates(&maps, &self.detector.peak_spec()).into_iter().find(|g| {
            let k = (g.y as usize).min(n - 1) * n + (g.x as usize).min(n - 1);
            crop.owns(g.x, g.y) && labels[k] != 0 && !below[labels[k] as usize]
        });
        Ok(best.map(|g| (g, g.quality)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::segment::grow::RgbdGrow;

    #[test]
    fn a_box_lying_on_another_is_unoccluded_and_the_one_below_is_not() {
        // Table 0.40; box B (0.37) at x 20..70; box A (0.34) on it at x 50..100; C alone.
        let n = 120u32;
        let depth: Vec<f32> = (0..n * n)
            .map(|k| {
                let (x, y) = (k % n, k / n);
                if (50..100).contains(&x) && (20..60).contains(&y) {
                    0.34
                } else if (20..70).contains(&x) && (20..60).contains(&y) {
                    0.37
                } else if (30..60).contains(&x) && (80..110).contains(&y) {
                    0.36
                } else {
                    0.40
                }
            })
            .collect();
        let rgb = vec![[128u8; 3]; (n * n) as usize];
        let input = SegmentInput {
            width: n,
            height: n,
            rgb: &rgb,
            depth: &depth,
            ids: None,
        };
        let spec = MaskGuidedSpec::default();
        let (labels, count) = segment_all(&mut RgbdGrow::default(), &input, 0.40, &spec).unwrap();
        assert_eq!(count, 3, "three instances");
        let at = |x: u32, y: u32| labels[(y * n + x) as usize] as usize;
        let (a, b, c) = (at(80, 40), at(30, 40), at(45, 95));
        assert!(a != b && b != c && a != c && a * b * c != 0);
        let below = occluded(&labels, count, &depth, n, &spec);
        assert!(!below[a], "A lies on top");
        assert!(below[b], "B is under A");
        assert!(!below[c], "C is alone");
        assert_eq!(at(5, 5), 0, "the table is no instance");
    }
}
