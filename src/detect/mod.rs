//! Grasp detection (paper section IV-B, DESIGN.md "GD"): quality, angle and width maps on the
//! 224 x 224 centre crop, and grasp candidates from their local peaks.
//!
//! A [`GraspDetector`] turns a crop into [`GraspMaps`]; [`candidates`] smooths the maps as
//! GR-ConvNet's post-processing does (Gaussian, sigma 2 for quality and angle, 1 for width) and
//! takes local quality peaks (minimum distance 1, threshold 0.3, at most 100). A detector whose
//! maps are exact per pixel (the model-free one) asks for no angle or width smoothing through
//! [`GraspDetector::peak_spec`]: where two grasp axes compete, as on a box's two sides, blurring
//! the angle map blends them into a direction that is neither. Detectors are
//! chosen by name through [`detector_by_name`]: `antipodal` (model-free, the default) and
//! `grconvnet-onnx` (any GR-ConvNet-format network, from the user's model file).

pub mod antipodal;
pub mod card;
pub mod grconvnet;

use crate::error::{Error, Result};
use crate::grasp::ImageGrasp;
use crate::scene::GripperSpec;
use pmsgp_kernels::filter::gaussian_blur as blur;
use serde::Serialize;

/// What a detector sees: a square crop, row-major.
#[derive(Debug, Clone, Copy)]
pub struct DetectorInput<'a> {
    pub size: u32,
    /// RGB; the caller paints pixels outside the object mask white (the reference's input).
    pub rgb: &'a [[u8; 3]],
    /// Metres; 0 where there is no depth.
    pub depth: &'a [f32],
    /// Focal length in pixels, so model-free detectors can size the gripper in pixels.
    pub fx: f32,
    /// The gripper the grasps are for (the robot's own hardware, as the policy knows it): a
    /// model-free detector offers only grasps its jaws open to; a network ignores it.
    pub gripper: &'a GripperSpec,
    /// Where the caller will look for grasp centres (row-major), if it knows: a detector may
    /// leave quality 0 elsewhere. The model-free detector, whose cost is per pixel, skips
    /// the rest; a network computes every pixel anyway and ignores it.
    pub focus: Option<&'a [bool]>,
}

/// Per-pixel grasp quality in [0, 1], closing angle (radians, image frame, modulo pi) and
/// opening width (pixels), each `size x size`.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspMaps {
    pub size: u32,
    pub quality: Vec<f32>,
    pub angle: Vec<f32>,
    pub width: Vec<f32>,
}

/// A grasp detector.
pub trait GraspDetector {
    fn name(&self) -> &'static str;
    fn detect(&mut self, input: &DetectorInput) -> Result<GraspMaps>;
    /// The maps of several crops, in order. A network runs them as one batch (MGA's rotated
    /// views); the default detects them one by one.
    ///
    /// Whether a caller that may stop after the first crop should ask for all of them at once
    /// is [`GraspDetector::batches`].
    fn detect_batch(&mut self, inputs: &[DetectorInput]) -> Result<Vec<GraspMaps>> {
        inputs.iter().map(|input| self.detect(input)).collect()
    }
    /// The model files it runs, recorded beside its name in summary.json.
    fn model_files(&self) -> Vec<std::path::PathBuf> {
        Vec::new()
    }
    /// Whether [`GraspDetector::detect_batch`] is cheaper than detecting crops one at a time
    /// until one is enough (MGA's fallback stops at the first view with a grasp).
    fn batches(&self) -> bool {
        false
    }
    /// How candidates are taken from this detector's maps: the reference's smoothing by default.
    fn peak_spec(&self) -> PeakSpec {
        PeakSpec::default()
    }
}

/// Peak picking (the reference's values by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PeakSpec {
    pub min_distance: u32,
    pub threshold: f32,
    pub max_peaks: usize,
    /// Gaussian sigmas for quality, angle and width, pixels (0: not smoothed).
    pub sigma_quality: f32,
    pub sigma_angle: f32,
    pub sigma_width: f32,
}

impl Default for PeakSpec {
    fn default() -> Self {
        PeakSpec {
            min_distance: 1,
            threshold: 0.3,
            max_peaks: 100,
            sigma_quality: 2.0,
            sigma_angle: 2.0,
            sigma_width: 1.0,
        }
    }
}

/// Candidates from the maps, best quality first, in crop pixels; `h` is half the width, the
/// usual rectangle aspect (the finger pads are drawn by MGA from the gripper, not from h).
pub fn candidates(maps: &GraspMaps, spec: &PeakSpec) -> Vec<ImageGrasp> {
    let n = maps.size;
    let cells = (n * n) as usize;
    if [&maps.quality, &maps.angle, &maps.width]
        .iter()
        .any(|m| m.len() != cells)
    {
        // Maps of the wrong size (a detector's bug) offer no candidates rather than a panic.
        return vec![];
    }
    let q = blur(&maps.quality, n, spec.sigma_quality);
    // The angle is smoothed through its double-angle components, which wrap correctly at pi,
    // and angle and width are weighted by quality: pixels without a grasp carry no angle, and
    // averaging their zeros in would bend every peak's angle towards 0.
    let weighted =
        |f: &dyn Fn(usize) -> f32| -> Vec<f32> { (0..maps.quality.len()).map(|k| f(k) * maps.quality[k]).collect() };
    let c2 = blur(&weighted(&|k| (2.0 * maps.angle[k]).cos()), n, spec.sigma_angle);
    let s2 = blur(&weighted(&|k| (2.0 * maps.angle[k]).sin()), n, spec.sigma_angle);
    let qw = blur(&maps.quality, n, spec.sigma_width);
    let w: Vec<f32> = blur(&weighted(&|k| maps.width[k]), n, spec.sigma_width)
        .iter()
        .zip(&qw)
        .map(|(a, b)| if *b > 1e-6 { a / b } else { 0.0 })
        .collect();
    let r = spec.min_distance as i64;
    let at = |x: i64, y: i64| (y * n as i64 + x) as usize;
    let mut peaks: Vec<(f32, u32, u32)> = Vec::new();
    for y in 0..n as i64 {
        for x in 0..n as i64 {
            let v = q[at(x, y)];
            if v < spec.threshold {
                continue;
            }
            let mut is_peak = true;
            'around: for dy in -r..=r {
                for dx in -r..=r {
                    let (xx, yy) = (x + dx, y + dy);
                    if (dx, dy) != (0, 0) && xx >= 0 && yy >= 0 && xx < n as i64 && yy < n as i64 {
                        let o = q[at(xx, yy)];
                        // Ties go to the first pixel in raster order, so a plateau gives one peak.
                        if o > v || (o == v && (dy < 0 || (dy == 0 && dx < 0))) {
                            is_peak = false;
                            break 'around;
                        }
                    }
                }
            }
            if is_peak {
                peaks.push((v, x as u32, y as u32));
            }
        }
    }
    peaks.sort_by(|a, b| b.0.total_cmp(&a.0).then((a.2, a.1).cmp(&(b.2, b.1))));
    peaks.truncate(spec.max_peaks);
    peaks
        .into_iter()
        .map(|(v, x, y)| {
            let k = at(x as i64, y as i64);
            let width = w[k].max(1.0);
            ImageGrasp {
                x: x as f32 + 0.5,
                y: y as f32 + 0.5,
                w: width,
                h: width / 2.0,
                theta: s2[k].atan2(c2[k]) / 2.0,
                quality: v,
            }
        })
        .collect()
}

/// Names of the registered detectors.
pub const DETECTORS: [&str; 2] = ["antipodal", "grconvnet-onnx"];

/// A detector by its registry name; `models` holds the file of the learned one.
pub fn detector_by_name(name: &str, models: &crate::onnx::ModelFiles) -> Result<Box<dyn GraspDetector>> {
    match name {
        "antipodal" => Ok(Box::new(antipodal::Antipodal::default())),
        "grconvnet-onnx" => match &models.detector_model {
            Some(file) => Ok(Box::new(grconvnet::GrConvNetOnnx::load(file)?)),
            None => Err(Error::Argument {
                name: "detector".into(),
                message: "grconvnet-onnx needs the model file: give `detector_model=`".into(),
            }),
        },
        _ => Err(Error::Argument {
            name: "detector".into(),
            message: format!("unknown detector `{name}`; known: {}", DETECTORS.join(", ")),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn maps_with(peaks: &[(u32, u32, f32, f32)]) -> GraspMaps {
        let n = 32;
        let mut m = GraspMaps {
            size: n,
            quality: vec![0.0; 1024],
            angle: vec![0.0; 1024],
            width: vec![20.0; 1024],
        };
        for &(x, y, q, a) in peaks {
            for dy in -2i32..=2 {
                for dx in -2i32..=2 {
                    let k = ((y as i32 + dy) * n as i32 + x as i32 + dx) as usize;
                    m.quality[k] = q * (1.0 - 0.1 * (dx.abs() + dy.abs()) as f32);
                    m.angle[k] = a;
                }
            }
        }
        m
    }

    #[test]
    fn candidates_are_the_local_peaks_best_first() {
        let m = maps_with(&[(8, 8, 0.9, 0.3), (22, 20, 1.0, -1.2)]);
        let c = candidates(&m, &PeakSpec::default());
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!((c[0].x, c[0].y), (22.5, 20.5));
        assert_eq!((c[1].x, c[1].y), (8.5, 8.5));
        assert!((c[0].theta + 1.2).abs() < 0.05 && (c[1].theta - 0.3).abs() < 0.05);
        assert!((c[0].w - 20.0).abs() < 1e-3);
    }

    #[test]
    fn angles_near_plus_and_minus_half_pi_average_across_the_wrap() {
        // Half the neighbourhood at +89 degrees, half at -89: the same grasp axis.
        let mut m = maps_with(&[(16, 16, 1.0, 0.0)]);
        for k in 0..m.angle.len() {
            m.angle[k] = if k % 2 == 0 { 1.553 } else { -1.553 };
        }
        let c = candidates(&m, &PeakSpec::default());
        assert!(
            (c[0].theta.abs() - std::f32::consts::FRAC_PI_2).abs() < 0.05,
            "{}",
            c[0].theta
        );
    }

    #[test]
    fn nothing_above_the_threshold_gives_no_candidates() {
        let m = maps_with(&[(8, 8, 0.2, 0.0)]);
        assert!(candidates(&m, &PeakSpec::default()).is_empty());
    }
}
