//! `pmsgp accuracy`: a grasp detector's detection accuracy (the paper's Acc) on a split of a
//! `pmsgp dataset` folder, by the public code's rule ([`crate::dataset::metric`]), with a 95 %
//! Wilson interval. The detector is any registered one: a GR-ConvNet-format ONNX model
//! (`grconvnet-onnx`), run exactly as in a trial (the same input tensor, the same decoding), or
//! the model-free `antipodal` one, whose Acc on the same images tells what a network's figure
//! is worth here. It sees the depth a policy sees unless told otherwise.

use crate::dataset::metric::{correct, top_grasp};
use crate::dataset::read::{load, manifest, DepthSource, Sample};
use crate::detect::grconvnet::SIZE;
use crate::detect::{detector_by_name, DetectorInput, GraspDetector};
use crate::error::{Error, Result};
use crate::experiment::{AccuracySource, Experiment, SPLITS};
use crate::grasp::ImageGrasp;
use crate::output::write_atomic;
use crate::provenance::{sha256_file, Build};
use crate::trial::metrics::Rate;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct AccuracyRequest {
    /// The detector by registry name (`grconvnet-onnx`, `antipodal`).
    pub detector: String,
    /// Its model file, for a learned detector.
    pub model: Option<PathBuf>,
    pub dataset: PathBuf,
    /// `train`, `test` or `objects`.
    pub split: String,
    pub depth: DepthSource,
    /// Count images without a positive rectangle (always misses) instead of leaving them out.
    pub include_empty: bool,
    /// A row per image: id, correct, the top grasp in Jacquard's convention.
    pub per_image: Option<PathBuf>,
    /// The result as JSON.
    pub json: Option<PathBuf>,
}

/// The result, as `--json` writes it.
#[derive(Debug, Clone, Serialize)]
pub struct AccuracyOutcome {
    pub detector: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model_sha256: Option<String>,
    pub dataset: PathBuf,
    pub manifest_sha256: String,
    pub split: String,
    pub depth: DepthSource,
    /// Images scored, and those of the split left out for having no positive rectangle.
    pub images: u64,
    pub excluded_empty: u64,
    pub acc: Rate,
    /// The same Acc by the image's setting and view (manifest.csv's `setting` and `view`, as
    /// `lone/aligned`, `pile/home`): where a split is harder shows here (the objects split's gap
    /// is in its piles, scripts/train/README.md).
    pub by_setting: BTreeMap<String, Rate>,
    pub build: Build,
}

/// One image's verdict and top grasp.
#[derive(Debug, Clone, Serialize)]
struct PerImage {
    id: String,
    correct: bool,
    /// Jacquard's convention: pixel-index coordinates, degrees clockwise as seen.
    x: Option<f32>,
    y: Option<f32>,
    theta_deg: Option<f32>,
    length: Option<f32>,
    jaw: Option<f32>,
}

/// Scores the registered detector `req.detector` (with `req.model`, for a learned one).
pub fn run(req: &AccuracyRequest) -> Result<AccuracyOutcome> {
    if req.model.is_some() && req.detector != "grconvnet-onnx" {
        return Err(Error::Argument {
            name: "model".into(),
            message: format!("the `{}` detector runs no model file", req.detector),
        });
    }
    let models = crate::onnx::ModelFiles {
        detector_model: req.model.clone(),
        ..Default::default()
    };
    let mut detector = detector_by_name(&req.detector, &models)?;
    score(req, detector.as_mut())
}

/// Scores `detector`, whatever made it (a registered one, a Python callable), as `req` says;
/// `req.detector` and `req.model` only name it in the outcome.
pub fn score(req: &AccuracyRequest, detector: &mut dyn GraspDetector) -> Result<AccuracyOutcome> {
    if !SPLITS.contains(&req.split.as_str()) {
        return Err(Error::Argument {
            name: "split".into(),
            message: format!("`{}` is not a split ({})", req.split, SPLITS.join(", ")),
        });
    }
    let rows = manifest(&req.dataset)?;
    let mut verdicts = Vec::new();
    let mut settings: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    let mut excluded = 0u64;
    for row in rows.iter().filter(|r| r.split == req.split) {
        let sample = load(&req.dataset, row, req.depth)?;
        if sample.grasps.is_empty() && !req.include_empty {
            excluded += 1;
            continue;
        }
        let (predicted, truth) = predict(detector, &sample)?;
        let ok = correct(predicted.as_ref(), &truth);
        let tally = settings.entry(format!("{}/{}", row.setting, row.view)).or_default();
        tally.0 += ok as u64;
        tally.1 += 1;
        verdicts.push(PerImage {
            id: row.id.clone(),
            correct: ok,
            x: predicted.map(|g| g.x - 0.5),
            y: predicted.map(|g| g.y - 0.5),
            theta_deg: predicted.map(|g| g.theta.to_degrees()),
            length: predicted.map(|g| g.w),
            jaw: predicted.map(|g| g.h),
        });
    }
    if verdicts.is_empty() {
        return Err(Error::Dataset {
            file: req.dataset.join("manifest.csv"),
            message: format!(
                "no `{}` image with a positive rectangle to score ({excluded} without)",
                req.split
            ),
        });
    }
    let k = verdicts.iter().filter(|v| v.correct).count() as u64;
    let outcome = AccuracyOutcome {
        detector: req.detector.clone(),
        model: req.model.clone(),
        model_sha256: req.model.as_deref().map(sha256_file).transpose()?,
        dataset: req.dataset.clone(),
        manifest_sha256: sha256_file(&req.dataset.join("manifest.csv"))?,
        split: req.split.clone(),
        depth: req.depth,
        images: verdicts.len() as u64,
        excluded_empty: excluded,
        acc: Rate::new(k, verdicts.len() as u64),
        by_setting: settings.into_iter().map(|(s, (k, n))| (s, Rate::new(k, n))).collect(),
        build: Build::current(),
    };
    if let Some(file) = &req.per_image {
        let mut w = csv::Writer::from_writer(Vec::new());
        for v in &verdicts {
            w.serialize(v)
                .map_err(|e| Error::Internal(format!("per-image row: {e}")))?;
        }
        let bytes = w
            .into_inner()
            .map_err(|e| Error::Internal(format!("per-image rows: {e}")))?;
        write_atomic(file, &bytes)?;
    }
    if let Some(file) = &req.json {
        let text =
            serde_json::to_string_pretty(&outcome).map_err(|e| Error::Internal(format!("accuracy json: {e}")))?;
        write_atomic(file, format!("{text}\n").as_bytes())?;
    }
    Ok(outcome)
}

/// The Acc of each row of an experiment whose policy plans with a detector, on `source`, in
/// the rows' order: None for a row without one, or whose model file is missing (that row is not
/// run either). Rows with the same detector and model share one scoring; the distinct ones are
/// scored in parallel, each with its own detector.
pub fn experiment_accuracy(exp: &Experiment, source: &AccuracySource) -> Result<Vec<Option<AccuracyOutcome>>> {
    use rayon::prelude::*;
    type Key = (String, Option<PathBuf>);
    let key = |e: &crate::experiment::Entry| -> Option<Key> {
        let c = &e.config;
        let model = c.models.detector_model.clone();
        let usable = crate::policy::uses_detector(&e.policy) && model.as_ref().is_none_or(|m| m.is_file());
        usable.then(|| (c.detector.clone(), model))
    };
    let keys: Vec<Option<Key>> = exp.entries.iter().map(key).collect();
    let distinct: Vec<&Key> = keys
        .iter()
        .flatten()
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let scored: BTreeMap<&Key, AccuracyOutcome> = distinct
        .par_iter()
        .map(|&k| {
            run(&AccuracyRequest {
                detector: k.0.clone(),
                model: k.1.clone(),
                dataset: source.dataset.clone(),
                split: source.split.clone(),
                depth: DepthSource::Stereo,
                include_empty: false,
                per_image: None,
                json: None,
            })
            .map(|o| (k, o))
        })
        .collect::<Result<_>>()?;
    Ok(keys
        .iter()
        .map(|k| k.as_ref().and_then(|k| scored.get(k).cloned()))
        .collect())
}

/// The detector's top grasp on a sample, and the ground truth, both at the network's 224 pixels.
fn predict(detector: &mut dyn GraspDetector, s: &Sample) -> Result<(Option<ImageGrasp>, Vec<ImageGrasp>)> {
    let (rgb, depth, k) = if s.size == SIZE {
        (s.rgb.clone(), s.depth.clone(), 1.0)
    } else {
        // Resampled as the policies resample a crop (bilinear).
        let (rgb, depth) = pmsgp_kernels::resample::resize_square(&s.rgb, &s.depth, s.size, s.size, SIZE);
        (rgb, depth, SIZE as f32 / s.size as f32)
    };
    // A network's maps do not depend on the gripper; the model-free detector sizes its grasps
    // to it: the default one, which the committed scenes and so the dataset's labels use.
    let gripper = crate::scene::GripperSpec::default();
    let input = DetectorInput {
        size: SIZE,
        rgb: &rgb,
        depth: &depth,
        fx: s.row.fx * k,
        gripper: &gripper,
        focus: None,
    };
    let maps = detector.detect(&input)?;
    let truth = s
        .grasps
        .iter()
        .map(|g| ImageGrasp {
            x: g.x * k,
            y: g.y * k,
            w: g.w * k,
            h: g.h * k,
            ..*g
        })
        .collect();
    Ok((top_grasp(&maps), truth))
}
