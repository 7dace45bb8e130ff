//! Segmentation: binary masks of the object under a prompt, and the paper's Contour Prompt
//! Sampling (CPS) that refines a first mask.
//!
//! A [`Segmenter`] takes a view (colour, depth, and for oracles the instance ids) and prompt
//! points and returns a mask. Segmenters are chosen by name through [`segmenter_by_name`]; the
//! name is what configs, the CLI and result files use: `rgbd-grow` (classical, the default) and
//! `oracle` (the true visible mask of the prompted instance; a policy using it is an oracle) and
//! `sam-onnx` (Segment Anything through ONNX Runtime, from the user's encoder and decoder files).

pub mod cps;
pub mod grow;
pub mod mask;
pub mod sam;

pub use mask::Mask;

use crate::error::{Error, Result};

/// A pixel (x, y) of the segmented image.
pub type Pixel = (u32, u32);

/// What a segmenter sees: one view, row-major.
#[derive(Debug, Clone, Copy)]
pub struct SegmentInput<'a> {
    pub width: u32,
    pub height: u32,
    pub rgb: &'a [[u8; 3]],
    /// Metres; 0 where the sensor has no depth.
    pub depth: &'a [f32],
    /// Instance ids: only for oracle segmenters, only from oracle policies.
    pub ids: Option<&'a [u32]>,
}

/// A point-prompted segmenter.
pub trait Segmenter {
    /// The registry name.
    fn name(&self) -> &'static str;
    /// True for segmenters that read ground truth; a policy using one is an oracle.
    fn is_oracle(&self) -> bool {
        false
    }
    /// The model files it runs, recorded beside its name in summary.json.
    fn model_files(&self) -> Vec<std::path::PathBuf> {
        Vec::new()
    }
    /// The mask of the object under `prompts` (positive points).
    fn segment(&mut self, image: &SegmentInput, prompts: &[Pixel]) -> Result<Mask>;
}

/// `oracle`: the true visible mask of every instance under a prompt.
#[derive(Debug, Clone, Copy, Default)]
pub struct OracleSegmenter;

impl Segmenter for OracleSegmenter {
    fn name(&self) -> &'static str {
        "oracle"
    }

    fn is_oracle(&self) -> bool {
        true
    }

    fn segment(&mut self, image: &SegmentInput, prompts: &[Pixel]) -> Result<Mask> {
        let ids = image
            .ids
            .ok_or_else(|| Error::Internal("the oracle segmenter was given no instance ids".into()))?;
        let w = image.width;
        let wanted: Vec<u32> = prompts
            .iter()
            .filter(|p| p.0 < w && p.1 < image.height)
            .map(|p| ids[(p.1 * w + p.0) as usize])
            .filter(|&id| id != 0)
            .collect();
        Ok(Mask {
            width: w,
            height: image.height,
            data: ids.iter().map(|id| wanted.contains(id)).collect(),
        })
    }
}

/// Names of the registered segmenters.
pub const SEGMENTERS: [&str; 3] = ["rgbd-grow", "oracle", "sam-onnx"];

/// A segmenter by its registry name; `models` holds the files of the learned ones.
pub fn segmenter_by_name(name: &str, models: &crate::onnx::ModelFiles) -> Result<Box<dyn Segmenter>> {
    match name {
        "rgbd-grow" => Ok(Box::new(grow::RgbdGrow::default())),
        "oracle" => Ok(Box::new(OracleSegmenter)),
        "sam-onnx" => match (&models.sam_encoder, &models.sam_decoder) {
            (Some(e), Some(d)) => Ok(Box::new(sam::SamOnnx::load(e, d)?)),
            (e, _) => Err(Error::Argument {
                name: "segmenter".into(),
                message: format!(
                    "sam-onnx needs the model files `sam_encoder=` and `sam_decoder=`; missing: `{}=`",
                    if e.is_none() { "sam_encoder" } else { "sam_decoder" }
                ),
            }),
        },
        _ => Err(Error::Argument {
            name: "segmenter".into(),
            message: format!("unknown segmenter `{name}`; known: {}", SEGMENTERS.join(", ")),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_oracle_returns_the_prompted_instance_whole() {
        let ids: Vec<u32> = (0..16).map(|k| if k % 4 < 2 { 1 } else { 2 }).collect();
        let (rgb, depth) = (vec![[0; 3]; 16], vec![0.3; 16]);
        let img = SegmentInput {
            width: 4,
            height: 4,
            rgb: &rgb,
            depth: &depth,
            ids: Some(&ids),
        };
        let m = OracleSegmenter.segment(&img, &[(3, 0)]).unwrap();
        assert_eq!(m.count(), 8);
        assert!(m.get(2, 3) && !m.get(0, 0));
        let none = SegmentInput { ids: None, ..img };
        assert!(OracleSegmenter.segment(&none, &[(3, 0)]).is_err());
    }

    #[test]
    fn unknown_segmenters_are_named_with_the_known_ones() {
        let e = segmenter_by_name("sam2", &Default::default())
            .err()
            .unwrap()
            .to_string();
        assert!(
            e.starts_with("segmenter: ") && e.contains("rgbd-grow") && e.contains("oracle"),
            "{e}"
        );
    }
}
