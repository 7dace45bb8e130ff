//! `quality-argmax`: quality-score sampling, the grasp selection of GG-CNN, GG-CNN2,
//! GR-ConvNet, SE-ResUNet and FCGnet (the paper's first group) and of PMSGP without MSP. The
//! camera stays at home; the detector runs once on the centre crop; the best-quality candidate
//! (after the detector's own peak picking) is executed. No segmentation, no alignment.

use super::{CropSpec, HomeCrop};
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

/// The best candidate of `detector` on `crop`, in crop pixels.
pub fn best_candidate(
    detector: &mut dyn GraspDetector,
    crop: &HomeCrop,
    gripper: &GripperSpec,
) -> Result<Option<ImageGrasp>> {
    let maps = detector.detect(&crop.input(gripper))?;
    Ok(candidates(&maps, &detector.peak_spec()).first().copied())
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
        let crop = HomeCrop::take(obs, &self.crop)?;
        Ok(best_candidate(self.detector.as_mut(), &crop, gripper)?.map(|g| crop.to_image(&g)))
    }
}
