//! `random-antipodal`: a grasp drawn uniformly from the antipodal grasps of the home view, the
//! lower bound of any policy that at least closes on two opposing faces. The antipodal
//! detector's maps say where such a grasp exists (quality > 0) and at which angle and width;
//! the pixel is drawn with the attempt's own generator, so runs repeat exactly.

use super::{detect_all, CropSpec, HomeCrop};
use crate::detect::antipodal::Antipodal;
use crate::error::Result;
use crate::grasp::ImageGrasp;
use crate::policy::{Observation, Policy};
use rand::Rng;

#[derive(Debug, Default)]
pub struct RandomAntipodal {
    pub crop: CropSpec,
    pub detector: Antipodal,
}

impl Policy for RandomAntipodal {
    fn name(&self) -> &'static str {
        "random-antipodal"
    }

    fn parameters(&self) -> serde_json::Value {
        serde_json::json!({ "detector": self.detector, "crop": self.crop })
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        let mut rng = obs.policy_rng();
        let gripper = obs.gripper();
        let crops = HomeCrop::cover(obs, &self.crop)?;
        let maps = detect_all(&mut self.detector, &crops, gripper)?;
        let at = |maps: &crate::detect::GraspMaps, k: usize| {
            let n = maps.size as usize;
            ImageGrasp {
                x: (k % n) as f32 + 0.5,
                y: (k / n) as f32 + 0.5,
                w: maps.width[k],
                h: maps.width[k] / 2.0,
                theta: maps.angle[k],
                quality: maps.quality[k],
            }
        };
        // Uniform over every pixel with a grasp, each counted once (in the crop that owns it).
        let valid: Vec<(usize, usize)> = maps
            .iter()
            .enumerate()
            .flat_map(|(i, m)| {
                (0..m.quality.len())
                    .filter(move |&k| m.quality[k] > 0.0)
                    .map(move |k| (i, k))
            })
            .filter(|&(i, k)| crops[i].owns_index(k))
            .collect();
        if valid.is_empty() {
            return Ok(None);
        }
        let (i, k) = valid[rng.random_range(0..valid.len())];
        Ok(Some(crops[i].to_image(&at(&maps[i], k))))
    }
}
