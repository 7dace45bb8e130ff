//! `pmsgp.accuracy`: the paper's detection accuracy (Acc) of a detector on a split of a
//! `pmsgp dataset` folder, by the scorer `pmsgp accuracy` and Table I use
//! ([`crate::commands::accuracy`]). The detector is a built-in [`Detector`] or the user's own: a
//! callable given each image's crop as `Detector.maps` is (rgb, depth, fx) and returning the
//! maps it returns, so a detector written in Python is scored by the tables' rule, on the same
//! images and depth, without exporting it to ONNX first.

use super::detect::Detector;
use super::errors::{guarded, to_py};
use crate::commands::accuracy::{score, AccuracyRequest};
use crate::dataset::read::DepthSource;
use crate::detect::{DetectorInput, GraspDetector, GraspMaps};
use crate::error::{Error, Result};
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A Python callable as a detector. An exception it raises is kept and raised again, as it is,
/// once the scoring has stopped.
struct CallableDetector {
    f: Py<PyAny>,
    raised: Option<PyErr>,
}

fn bad_maps(message: String) -> Error {
    Error::Argument {
        name: "detector".into(),
        message,
    }
}

impl CallableDetector {
    fn maps(&self, py: Python<'_>, input: &DetectorInput) -> PyResult<std::result::Result<GraspMaps, Error>> {
        let n = input.size as usize;
        let rgb: Vec<u8> = input.rgb.iter().flatten().copied().collect();
        let rgb = PyArray1::from_vec(py, rgb).reshape([n, n, 3])?;
        let depth = PyArray1::from_slice(py, input.depth).reshape([n, n])?;
        let got = self.f.call1(py, (rgb, depth, input.fx))?;
        let Ok(dict) = got.bind(py).extract::<Bound<'_, PyDict>>() else {
            return Ok(Err(bad_maps(
                "the callable returned no dict: return {\"quality\", \"angle\", \"width\"} as Detector.maps does"
                    .into(),
            )));
        };
        let np = py.import("numpy")?;
        let mut maps = Vec::new();
        for key in ["quality", "angle", "width"] {
            let Some(value) = dict.get_item(key)? else {
                return Ok(Err(bad_maps(format!("the callable's maps have no `{key}`"))));
            };
            let array = np.call_method1("ascontiguousarray", (value, np.getattr("float32")?))?;
            let array: PyReadonlyArray2<'_, f32> = match array.extract() {
                Ok(a) => a,
                Err(_) => return Ok(Err(bad_maps(format!("`{key}` is not a 2-D array")))),
            };
            if array.shape() != [n, n] {
                return Ok(Err(bad_maps(format!(
                    "`{key}` has shape {:?}; the crop is {n} x {n}",
                    array.shape()
                ))));
            }
            maps.push(array.as_array().iter().copied().collect::<Vec<f32>>());
        }
        let Ok([quality, angle, width]) = <[Vec<f32>; 3]>::try_from(maps) else {
            return Ok(Err(Error::Internal("three maps read".into())));
        };
        Ok(Ok(GraspMaps {
            size: input.size,
            quality,
            angle,
            width,
        }))
    }
}

impl GraspDetector for CallableDetector {
    fn name(&self) -> &'static str {
        "python"
    }

    fn detect(&mut self, input: &DetectorInput) -> Result<GraspMaps> {
        Python::attach(|py| match self.maps(py, input) {
            Ok(maps) => maps,
            Err(e) => {
                self.raised = Some(e);
                Err(Error::Internal("the detector raised".into()))
            }
        })
    }
}

/// The detection accuracy of `detector` (a `Detector`, or a callable `(rgb, depth, fx)` ->
/// `{"quality", "angle", "width"}` of size x size arrays, as `Detector.maps` returns) on the
/// `split` of the `pmsgp dataset` folder `dataset`: a dict as `pmsgp accuracy --json` writes it
/// (`acc` holds k, n, value and the 95 % Wilson interval `ci95`). `depth` is `stereo` (what a
/// policy sees) or `perfect`; `include_empty` counts images without a positive rectangle as
/// misses. `name` names a callable in the result (default: its `__name__`).
#[pyfunction]
#[pyo3(signature = (dataset, detector, *, split = String::from("test"), depth = String::from("stereo"), include_empty = false, name = None))]
pub fn accuracy<'py>(
    py: Python<'py>,
    dataset: PathBuf,
    detector: Bound<'py, PyAny>,
    split: String,
    depth: String,
    include_empty: bool,
    name: Option<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let depth = match depth.as_str() {
        "stereo" => DepthSource::Stereo,
        "perfect" => DepthSource::Perfect,
        other => {
            return Err(to_py(Error::Argument {
                name: "depth".into(),
                message: format!("`{other}` is not a depth source (stereo, perfect)"),
            }))
        }
    };
    let mut req = AccuracyRequest {
        detector: String::new(),
        model: None,
        dataset,
        split,
        depth,
        include_empty,
        per_image: None,
        json: None,
    };
    let outcome = if let Ok(builtin) = detector.extract::<PyRef<'_, Detector>>() {
        req.detector = builtin.name.clone();
        req.model = builtin.models.detector_model.clone();
        guarded(|| builtin.with(|d| score(&req, d)))?
    } else if detector.is_callable() {
        req.detector = match name {
            Some(n) => n,
            None => detector
                .getattr("__name__")
                .and_then(|n| n.extract::<String>())
                .unwrap_or_else(|_| "python".into()),
        };
        let mut own = CallableDetector {
            f: detector.unbind(),
            raised: None,
        };
        let scored = guarded(|| score(&req, &mut own));
        if let Some(raised) = own.raised.take() {
            return Err(raised);
        }
        scored?
    } else {
        return Err(to_py(Error::Argument {
            name: "detector".into(),
            message: "give a pmsgp.Detector or a callable (rgb, depth, fx) -> maps".into(),
        }));
    };
    let json = serde_json::to_string(&outcome).map_err(|e| to_py(Error::Internal(format!("accuracy: {e}"))))?;
    py.import("json")?.call_method1("loads", (json,))
}
