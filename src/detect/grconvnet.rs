//! `grconvnet-onnx`: any GR-ConvNet-format grasp network through ONNX Runtime.
//!
//! The format (GR-ConvNet, and GG-CNN, GG-CNN2, SE-ResUNet and FCGnet as their authors trained
//! them on Cornell/Jacquard): one input `1 x 4 x 224 x 224`, channels depth then RGB; depth
//! `clip(d - mean(d), -1, 1)` in metres, RGB `/255` minus the mean of all three channels; four
//! outputs `1 x 1 x 224 x 224`: quality, cos 2theta, sin 2theta, width, found by name (`pos` or
//! `quality`, `cos`, `sin`, `width`, with or without `_output`) or else by order. theta =
//! atan2(sin, cos) / 2 and width = output x 150 px, as GR-ConvNet's post-processing does.
//!
//! GR-ConvNet measures theta counter-clockwise as the image is seen (its rectangle's closing
//! axis runs along (cos theta, -sin theta) in x-right, y-down pixels); [`ImageGrasp::theta`]
//! turns from x towards y (down), so the map holds -theta.
//!
//! [`ImageGrasp::theta`]: crate::grasp::ImageGrasp::theta

use super::{DetectorInput, GraspDetector, GraspMaps};
use crate::error::{Error, Result};
use crate::onnx::{Lent, Model};
use std::path::Path;

/// Input side the format fixes.
pub const SIZE: u32 = 224;
/// Width output scale, pixels (GR-ConvNet's `post_process_output`).
pub const WIDTH_SCALE: f32 = 150.0;

const NAMES: [[&str; 3]; 4] = [
    ["pos", "quality", "pos_output"],
    ["cos", "cos_output", "cos2theta"],
    ["sin", "sin_output", "sin2theta"],
    ["width", "width_output", "w"],
];

pub struct GrConvNetOnnx {
    model: Lent,
    input: String,
    /// Whether the model's batch dimension is dynamic, so several crops run as one batch.
    batched: bool,
    /// Output index of quality, cos, sin, width.
    order: [usize; 4],
    /// The last `memo_size` inputs the network ran on and their maps: a crop whose pixels did
    /// not change since (nothing moved in it, and the depth is exact or its noise the same) is
    /// given the maps again instead of another forward.
    memo: std::collections::VecDeque<(Vec<f32>, GraspMaps)>,
    memo_size: usize,
    /// Network runs so far, one per crop (a batch of k counts k).
    forwards: u64,
    /// Whether the sessions run on an accelerator (`--ort-provider cuda`), where a batch
    /// costs about one crop.
    accelerated: bool,
}

/// Inputs remembered per detector by default: a plan's block, MGA's turned views, and the home
/// crop of a plan without TVA.
pub const MEMO: usize = 6;

impl std::fmt::Debug for GrConvNetOnnx {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GrConvNetOnnx")
            .field("model", &self.model.file)
            .finish()
    }
}

impl GrConvNetOnnx {
    /// Loads and checks a model: exactly one input of shape 1 x 4 x 224 x 224 (dynamic
    /// dimensions accepted), four outputs identifiable by name or order.
    pub fn load(file: &Path) -> Result<Self> {
        let model = Model::lend(file, "`detector_model=`")?;
        let input = model.only_input(&[1, 4, SIZE as i64, SIZE as i64], "a GR-ConvNet-format model")?;
        let names: Vec<String> = model.outputs.iter().map(|p| p.name.to_ascii_lowercase()).collect();
        let by_name: Vec<Option<usize>> = NAMES
            .iter()
            .map(|aliases| names.iter().position(|n| aliases.contains(&n.as_str())))
            .collect();
        let order = if let [Some(q), Some(c), Some(s), Some(w)] = by_name[..] {
            [q, c, s, w]
        } else if names.len() == 4 {
            [0, 1, 2, 3]
        } else {
            return Err(Error::model(
                file,
                format!(
                    "expected four outputs (quality, cos 2theta, sin 2theta, width), found {}: {}",
                    names.len(),
                    names.join(", ")
                ),
            ));
        };
        let batched = model
            .inputs
            .iter()
            .find(|p| p.name == input)
            .is_some_and(|p| p.dims.first().is_some_and(|&d| d < 0));
        Ok(GrConvNetOnnx {
            model,
            input,
            batched,
            order,
            memo: std::collections::VecDeque::new(),
            memo_size: MEMO,
            forwards: 0,
            accelerated: crate::onnx::provider_in_use() == Some(crate::onnx::Provider::Cuda),
        })
    }
}

/// The network's input tensor, `4 x size x size`, from a crop (GR-ConvNet's normalisation).
/// Pixels without depth take the farthest valid depth (the table), as the reference inpaints
/// them before normalising.
pub fn input_tensor(input: &DetectorInput) -> Vec<f32> {
    let n = (input.size * input.size) as usize;
    // A hole is 0, negative or not finite (a depth file from elsewhere may hold inf or NaN).
    let valid = |d: f32| d.is_finite() && d > 0.0;
    let far = input.depth.iter().copied().filter(|&d| valid(d)).fold(0.0f32, f32::max);
    let depth: Vec<f32> = input.depth.iter().map(|&d| if valid(d) { d } else { far }).collect();
    let mean_d = depth.iter().map(|&d| d as f64).sum::<f64>() / n.max(1) as f64;
    let mean_c = input
        .rgb
        .iter()
        .flat_map(|p| p.iter().map(|&c| c as f64 / 255.0))
        .sum::<f64>()
        / (3 * n).max(1) as f64;
    let mut out = Vec::with_capacity(4 * n);
    out.extend(depth.iter().map(|&d| (d as f64 - mean_d).clamp(-1.0, 1.0) as f32));
    for c in 0..3 {
        out.extend(input.rgb.iter().map(|p| (p[c] as f64 / 255.0 - mean_c) as f32));
    }
    out
}

/// The four output maps turned into [`GraspMaps`] (quality, angle in our convention, pixels).
pub fn decode(size: u32, quality: &[f32], cos2: &[f32], sin2: &[f32], width: &[f32]) -> GraspMaps {
    GraspMaps {
        size,
        quality: quality.to_vec(),
        angle: cos2.iter().zip(sin2).map(|(c, s)| -(s.atan2(*c) / 2.0)).collect(),
        width: width.iter().map(|w| w * WIDTH_SCALE).collect(),
    }
}

impl GraspDetector for GrConvNetOnnx {
    fn name(&self) -> &'static str {
        "grconvnet-onnx"
    }

    fn model_files(&self) -> Vec<std::path::PathBuf> {
        vec![self.model.file.clone()]
    }

    fn detect(&mut self, input: &DetectorInput) -> Result<GraspMaps> {
        let mut maps = self.run(std::slice::from_ref(input))?;
        maps.pop()
            .ok_or_else(|| Error::Internal("grconvnet-onnx: no maps for one crop".into()))
    }

    /// On an accelerator yes; on the CPU no: with one intra-op thread a batch costs what its
    /// crops cost one by one (benches/detectors.rs: GR-ConvNet five views 1.30 s batched, 1.27 s
    /// one at a time), and MGA's fallback one at a time stops at the first view with a grasp.
    fn batches(&self) -> bool {
        self.batched && self.accelerated
    }

    fn detect_batch(&mut self, inputs: &[DetectorInput]) -> Result<Vec<GraspMaps>> {
        if self.batched {
            self.run(inputs)
        } else {
            inputs
                .iter()
                .map(|input| self.run(std::slice::from_ref(input)).map(|mut m| m.remove(0)))
                .collect()
        }
    }
}

impl GrConvNetOnnx {
    /// Remembers the last `n` inputs instead of [`MEMO`] (0: none, every crop runs the network,
    /// as the inference benchmarks need).
    pub fn with_memo(mut self, n: usize) -> Self {
        self.memo_size = n;
        self.memo.truncate(n);
        self
    }

    /// How many crops the network has run on: a crop served from the memo is not counted.
    pub fn forwards(&self) -> u64 {
        self.forwards
    }

    /// The maps of `inputs`, in order: those whose network input equals one of the last
    /// `memo_size` (compared value for value, so a served map is exactly the one a forward would
    /// give: the session is deterministic on its thread) from the memo, the others in one run.
    fn run(&mut self, inputs: &[DetectorInput]) -> Result<Vec<GraspMaps>> {
        if let Some(bad) = inputs.iter().find(|i| i.size != SIZE) {
            return Err(Error::Internal(format!(
                "grconvnet-onnx takes {SIZE}x{SIZE} crops, was given {}",
                bad.size
            )));
        }
        let tensors: Vec<Vec<f32>> = inputs.iter().map(input_tensor).collect();
        let same =
            |a: &[f32], b: &[f32]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        let mut maps: Vec<Option<GraspMaps>> = tensors
            .iter()
            .map(|t| self.memo.iter().find(|(m, _)| same(m, t)).map(|(_, g)| g.clone()))
            .collect();
        let missing: Vec<usize> = (0..inputs.len()).filter(|&j| maps[j].is_none()).collect();
        if !missing.is_empty() {
            let fresh = self.forward(missing.iter().map(|&j| tensors[j].as_slice()))?;
            for (&j, m) in missing.iter().zip(fresh) {
                if self.memo_size > 0 {
                    if self.memo.len() == self.memo_size {
                        self.memo.pop_front();
                    }
                    self.memo.push_back((tensors[j].clone(), m.clone()));
                }
                maps[j] = Some(m);
            }
        }
        maps.into_iter()
            .map(|m| m.ok_or_else(|| Error::Internal("grconvnet-onnx: a crop without maps".into())))
            .collect()
    }

    /// One run of the network on prepared input tensors as a batch.
    fn forward<'t>(&mut self, tensors: impl ExactSizeIterator<Item = &'t [f32]>) -> Result<Vec<GraspMaps>> {
        let b = tensors.len();
        if b == 0 {
            return Ok(Vec::new());
        }
        let s = SIZE as i64;
        let mut tensor = Vec::with_capacity(b * 4 * (SIZE * SIZE) as usize);
        for t in tensors {
            tensor.extend_from_slice(t);
        }
        self.forwards += b as u64;
        let outputs = self
            .model
            .run(vec![(self.input.clone(), vec![b as i64, 4, s, s], tensor)])?;
        let cells = (SIZE * SIZE) as usize;
        for &k in &self.order {
            let (name, _, data) = &outputs[k];
            if data.len() != b * cells {
                return Err(Error::model(
                    &self.model.file,
                    format!(
                        "output `{name}` has {} values, expected {} ({b}x1x{SIZE}x{SIZE})",
                        data.len(),
                        b * cells
                    ),
                ));
            }
        }
        let map = |k: usize, j: usize| &outputs[self.order[k]].2[j * cells..(j + 1) * cells];
        Ok((0..b)
            .map(|j| decode(SIZE, map(0, j), map(1, j), map(2, j), map(3, j)))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_is_depth_minus_mean_then_rgb_over_255_minus_mean() {
        let rgb = vec![[255, 0, 0], [0, 0, 0], [0, 0, 0], [0, 255, 0]];
        let depth = vec![0.5, 0.3, 0.0, f32::INFINITY];
        let input = DetectorInput {
            size: 2,
            rgb: &rgb,
            depth: &depth,
            fx: 600.0,
            gripper: &crate::scene::GripperSpec::default(),
            focus: None,
        };
        let t = input_tensor(&input);
        // The holes (0 and inf) take the farthest depth, 0.5; mean (0.5 + 0.3 + 0.5 + 0.5) / 4 = 0.45.
        let d = &t[..4];
        assert!((d[0] - 0.05).abs() < 1e-6 && (d[1] + 0.15).abs() < 1e-6 && (d[2] - 0.05).abs() < 1e-6);
        // Two channels at 1 out of 12 values: mean 1/6.
        assert!((t[4] - (1.0 - 1.0 / 6.0)).abs() < 1e-6, "red of pixel 0: {}", t[4]);
        assert!((t[5] + 1.0 / 6.0).abs() < 1e-6);
        assert!((t[8 + 3] - (1.0 - 1.0 / 6.0)).abs() < 1e-6, "green of pixel 3");
    }

    #[test]
    fn decoding_halves_the_double_angle_flips_its_sense_and_scales_the_width() {
        let a = 30f32.to_radians();
        let maps = decode(1, &[0.9], &[(2.0 * a).cos()], &[(2.0 * a).sin()], &[0.3]);
        assert!((maps.angle[0] + a).abs() < 1e-6, "{}", maps.angle[0]);
        assert!((maps.width[0] - 45.0).abs() < 1e-4);
        assert_eq!(maps.quality, vec![0.9]);
    }
}
