//! `quality-argmax`: quality-score sampling, the grasp selection of GG-CNN, GG-CNN2,
//! GR-ConvNet, SE-ResUNet and FCGnet (the paper's first group) and of PMSGP without MSP. The
//! camera stays at home; the detector runs once on each crop of the home view (one batch); the
//! best-quality candidate (after the detector's own peak picking) is executed. No segmentation,
//! no alignment.

use super::{best_of, detect_all, CropSpec, HomeCrop};
use crate::detect::{candidates, GraspDetector};
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;
use crate::policy::{Observation, Policy};

pub struct QualityArgmax {
    pub crop: CropSpec,
    detector: Box<dyn GraspDetector>,
}

impl QualityArgmax {
    pub fn new(detector: Box<dyn GraspDetector>) -> Self {
        QualityArgmax {
            crop: CropSpec::default(),
            detector,
        }
    }
}

/// The best candidate of `detector` over `crops` (each crop's own part), in image pixels.
pub fn best_candidate(
    detector: &mut dyn GraspDetector,
    crops: &[HomeCrop],
    gripper: &GripperSpec,
) -> Result<Option<ImageGrasp>> {
    let maps = detect_all(detector, crops, gripper)?;
    let peaks = detector.peak_spec();
    let found = crops.iter().zip(&maps).map(|(crop, maps)| {
        candidates(maps, &peaks)
            .into_iter()
            .find(|g| crop.owns(g.x, g.y))
            .map(|g| (g, g.quality))
    });
    Ok(best_of(crops, found))
}

impl Policy for QualityArgmax {
    fn name(&self) -> &'static str {
        "quality-argmax"
    }

    fn parameters(&self) -> serde_json::Value {
        crate::policy::parameters_with(
            None,
            self.detector.as_ref(),
            serde_json::json!({ "peaks": self.detector.peak_spec(), "crop": self.crop }),
        )
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let gripper = obs.gripper();
        let crops = HomeCrop::cover(obs, &self.crop)?;
        best_candidate(self.detector.as_mut(), &crops, gripper)
    }
}
