//! The built-in grasp detectors on a user's square crop: their maps and their candidates, as
//! PMSGP and the baselines take them (`detect::candidates` with the detector's peak spec).

use super::errors::{guarded, to_py, InputError};
use super::policy::ImageGrasp;
use crate::detect::{candidates, detector_by_name, DetectorInput, GraspDetector, GraspMaps};
use crate::scene::GripperSpec;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};

static NEXT: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Each detector's instance on this thread (an ONNX session is not shared across threads),
    /// so one Detector object serves a policy's calls on every trial thread.
    static INSTANCES: RefCell<HashMap<u64, Box<dyn GraspDetector>>> = RefCell::new(HashMap::new());
}

/// A built-in grasp detector by its registry name (`antipodal`, model-free; `grconvnet-onnx`,
/// any GR-ConvNet-format network given as `model`).
#[pyclass(frozen, module = "pmsgp")]
pub struct Detector {
    #[pyo3(get)]
    pub(super) name: String,
    pub(super) models: crate::onnx::ModelFiles,
    id: u64,
}

impl Detector {
    /// Runs `f` on this thread's instance of the detector.
    pub(super) fn with<T>(&self, f: impl FnOnce(&mut dyn GraspDetector) -> crate::Result<T>) -> crate::Result<T> {
        INSTANCES.with(|all| {
            let mut all = all.borrow_mut();
            let d = match all.entry(self.id) {
                std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
                std::collections::hash_map::Entry::Vacant(e) => e.insert(detector_by_name(&self.name, &self.models)?),
            };
            f(d.as_mut())
        })
    }
}

/// The crop's pixels, checked: `rgb` size x size x 3 uint8, `depth` size x size float32.
fn crop(rgb: &PyReadonlyArray3<'_, u8>, depth: &PyReadonlyArray2<'_, f32>) -> PyResult<(u32, Vec<[u8; 3]>, Vec<f32>)> {
    let (s, d) = (rgb.shape(), depth.shape());
    if s[0] != s[1] || s[2] != 3 || d != [s[0], s[1]] {
        return Err(InputError::new_err(format!(
            "detect: rgb {s:?} and depth {d:?}: give a square size x size x 3 uint8 crop and its size x size float32 depth"
        )));
    }
    let rgb: Vec<[u8; 3]> = rgb
        .as_array()
        .as_standard_layout()
        .as_slice()
        .unwrap_or(&[])
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let depth: Vec<f32> = depth.as_array().iter().copied().collect();
    Ok((s[0] as u32, rgb, depth))
}

fn square<'py>(py: Python<'py>, v: Vec<f32>, n: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
    PyArray1::from_vec(py, v).reshape([n, n])
}

#[pymethods]
impl Detector {
    #[new]
    #[pyo3(signature = (name = String::from("antipodal"), *, model = None))]
    fn new(name: String, model: Option<PathBuf>) -> PyResult<Self> {
        let models = crate::onnx::ModelFiles {
            detector_model: model,
            ..Default::default()
        };
        // Made once here so a bad name or model file is an error now.
        guarded(|| detector_by_name(&name, &models).map(|_| ()))?;
        Ok(Detector {
            name,
            models,
            id: NEXT.fetch_add(1, Ordering::Relaxed),
        })
    }

    /// The maps of a square crop: a dict of `quality` (0-1), `angle` (radians, image frame) and
    /// `width` (pixels), each size x size. `fx` is the crop's focal length in pixels (the
    /// model-free detector sizes the gripper with it).
    #[pyo3(signature = (rgb, depth, fx))]
    fn maps<'py>(
        &self,
        py: Python<'py>,
        rgb: PyReadonlyArray3<'py, u8>,
        depth: PyReadonlyArray2<'py, f32>,
        fx: f32,
    ) -> PyResult<HashMap<&'static str, Bound<'py, PyArray2<f32>>>> {
        let maps = self.run(&rgb, &depth, fx)?;
        let n = maps.size as usize;
        Ok(HashMap::from([
            ("quality", square(py, maps.quality, n)?),
            ("angle", square(py, maps.angle, n)?),
            ("width", square(py, maps.width, n)?),
        ]))
    }

    /// The grasp candidates of a square crop, best first, in the crop's pixels, as the
    /// harness's policies take them from the maps.
    #[pyo3(signature = (rgb, depth, fx))]
    fn candidates(
        &self,
        rgb: PyReadonlyArray3<'_, u8>,
        depth: PyReadonlyArray2<'_, f32>,
        fx: f32,
    ) -> PyResult<Vec<ImageGrasp>> {
        let maps = self.run(&rgb, &depth, fx)?;
        let spec = self.with(|d| Ok(d.peak_spec())).map_err(to_py)?;
        Ok(candidates(&maps, &spec).iter().map(ImageGrasp::of).collect())
    }

    fn __repr__(&self) -> String {
        format!("Detector({:?})", self.name)
    }
}

impl Detector {
    fn run(&self, rgb: &PyReadonlyArray3<'_, u8>, depth: &PyReadonlyArray2<'_, f32>, fx: f32) -> PyResult<GraspMaps> {
        let (size, rgb, depth) = crop(rgb, depth)?;
        if !(fx.is_finite() && fx > 0.0) {
            return Err(InputError::new_err(format!(
                "detect: fx {fx}: give the crop's focal length in pixels"
            )));
        }
        let gripper = GripperSpec::default();
        let input = DetectorInput {
            size,
            rgb: &rgb,
            depth: &depth,
            fx,
            gripper: &gripper,
            focus: None,
        };
        guarded(|| self.with(|d| d.detect(&input)))
    }
}
