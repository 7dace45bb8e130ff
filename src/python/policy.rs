//! Policies across the boundary: a Python callable as a [`crate::policy::Policy`], the live
//! observation it is handed, image grasps, and the built-in policies callable from Python.
//!
//! The observation a callable gets is the library's own, lent for the length of the call: the
//! Python object holds a pointer that is set before the call and cleared after it (also when
//! the callable raises), so a callable that keeps its observation and uses it later gets an
//! error, never a dangling reference. Only the thread that is planning with it may use it (the
//! renderer it reaches is that thread's); any other gets an error too.

use super::errors::{guarded, to_py, traceback, PmsgpError};
use super::world::{SameThread, View};
use crate::error::Error;
use crate::policy::{CustomPolicy, PolicyConfig};
use pyo3::prelude::*;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicPtr, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::ThreadId;

/// A top-down grasp as an image rectangle: the centre (pixels of the full image), the opening
/// along the closing direction and the pads' extent across it (pixels), the closing direction
/// (radians from the image x axis towards y, down) and the planner's quality.
#[pyclass(frozen, module = "pmsgp")]
#[derive(Clone, Copy)]
pub struct ImageGrasp {
    #[pyo3(get)]
    x: f32,
    #[pyo3(get)]
    y: f32,
    #[pyo3(get)]
    width: f32,
    #[pyo3(get)]
    angle: f32,
    #[pyo3(get)]
    height: f32,
    #[pyo3(get)]
    quality: f32,
}

impl ImageGrasp {
    pub(crate) fn to_rust(self) -> crate::grasp::ImageGrasp {
        crate::grasp::ImageGrasp {
            x: self.x,
            y: self.y,
            w: self.width,
            h: self.height,
            theta: self.angle,
            quality: self.quality,
        }
    }

    pub(crate) fn of(g: &crate::grasp::ImageGrasp) -> ImageGrasp {
        ImageGrasp {
            x: g.x,
            y: g.y,
            width: g.w,
            angle: g.theta,
            height: g.h,
            quality: g.quality,
        }
    }
}

#[pymethods]
impl ImageGrasp {
    /// `height` (the pads' extent, drawn only) defaults to half the opening.
    #[new]
    #[pyo3(signature = (x, y, width, angle, *, height = None, quality = 1.0))]
    fn new(x: f32, y: f32, width: f32, angle: f32, height: Option<f32>, quality: f32) -> PyResult<Self> {
        let height = height.unwrap_or(width / 2.0);
        if ![x, y, width, angle, height, quality].iter().all(|v| v.is_finite()) || width <= 0.0 {
            return Err(super::errors::InputError::new_err(format!(
                "ImageGrasp({x}, {y}, width {width}, angle {angle}): give finite values and a positive width"
            )));
        }
        Ok(ImageGrasp {
            x,
            y,
            width,
            angle,
            height,
            quality,
        })
    }

    fn __repr__(&self) -> String {
        format!(
            "ImageGrasp(x={:.1}, y={:.1}, width={:.1}, angle={:.4}, quality={:.3})",
            self.x, self.y, self.width, self.angle, self.quality
        )
    }
}

/// Where the library's observation is while a callable plans (null outside the call), and the
/// thread planning with it.
struct Slot {
    ptr: AtomicPtr<()>,
    thread: ThreadId,
}

/// Clears the slot when the call ends, however it ends.
struct Lend(Arc<Slot>);

impl Drop for Lend {
    fn drop(&mut self) {
        self.0.ptr.store(std::ptr::null_mut(), Ordering::SeqCst);
    }
}

/// What a policy sees during one attempt: it may move the eye-in-hand camera in x/y and render
/// views through the sensor model, and returns an ImageGrasp in the last view it rendered (or
/// None). Valid only during the call it was handed to.
#[pyclass(frozen, module = "pmsgp")]
pub struct Observation {
    slot: Arc<Slot>,
}

impl Observation {
    /// Runs `f` on the lent observation. The slot is emptied meanwhile, so nothing can reach the
    /// observation twice at once.
    fn with<T>(&self, f: impl FnOnce(&mut crate::policy::Observation<'_>) -> T) -> PyResult<T> {
        if self.slot.ptr.load(Ordering::SeqCst).is_null() {
            return Err(PmsgpError::new_err(
                "this observation belongs to an attempt that has ended (or is in use): plan with the one you are handed",
            ));
        }
        if std::thread::current().id() != self.slot.thread {
            return Err(PmsgpError::new_err(
                "this observation is being planned with on another thread: use it from the policy it was handed to",
            ));
        }
        let ptr = self.slot.ptr.swap(std::ptr::null_mut(), Ordering::SeqCst);
        if ptr.is_null() {
            return Err(PmsgpError::new_err(
                "this observation belongs to an attempt that has ended (or is in use): plan with the one you are handed",
            ));
        }
        struct Restore<'a>(&'a Slot, *mut ());
        impl Drop for Restore<'_> {
            fn drop(&mut self) {
                self.0.ptr.store(self.1, Ordering::SeqCst);
            }
        }
        let _restore = Restore(&self.slot, ptr);
        // SAFETY: the pointer was set by `PythonPolicy::plan` from its `&mut Observation`, which
        // outlives the call this object was handed to; it is cleared (`Lend`) before that
        // borrow ends, taken out of the slot while in use here (so this is the only reference
        // to it), and used only on the thread that lent it. The 'static is never relied on: `f`
        // cannot keep what it borrows.
        let obs = unsafe { &mut *(ptr as *mut crate::policy::Observation<'static>) };
        Ok(f(obs))
    }

    /// The library's observation, lent to `f` as a Python object for the length of `f`.
    fn lend<T>(
        py: Python<'_>,
        obs: &mut crate::policy::Observation<'_>,
        f: impl FnOnce(&Bound<'_, Observation>) -> T,
    ) -> PyResult<T> {
        let slot = Arc::new(Slot {
            ptr: AtomicPtr::new(obs as *mut crate::policy::Observation<'_> as *mut ()),
            thread: std::thread::current().id(),
        });
        let _lend = Lend(slot.clone());
        let object = Bound::new(py, Observation { slot })?;
        Ok(f(&object))
    }
}

#[pymethods]
impl Observation {
    /// Renders the full image at the current camera pose, or `region` = (x, y, width, height)
    /// of it, through the sensor model (holes filled as the paper does).
    #[pyo3(signature = (region = None))]
    fn render(&self, py: Python<'_>, region: Option<(u32, u32, u32, u32)>) -> PyResult<View> {
        let (camera, region, rgb, depth) = self
            .with(|obs| {
                let k = obs.camera().intrinsics;
                let region = match region {
                    None => crate::camera::Region::full(&k),
                    Some((x, y, width, height)) => crate::camera::Region { x, y, width, height },
                };
                if region.width == 0
                    || region.height == 0
                    || region.x + region.width > k.width
                    || region.y + region.height > k.height
                {
                    return Err(Error::Argument {
                        name: "render region".into(),
                        message: format!("{region:?} does not lie inside the {}x{} image", k.width, k.height),
                    });
                }
                let obs = SameThread(obs);
                // The GIL is let go while the renderer works, so other trials' Python runs.
                let view = py.detach(move || {
                    let o = obs;
                    guarded(|| o.0.render(region).cloned())
                });
                view.map_err(|e| Error::Internal(e.to_string()))
                    .map(|v| (v.camera, v.region, v.rgb, v.depth))
            })?
            .map_err(to_py)?;
        View::new(py, camera, region, rgb, depth, false)
    }

    /// Moves the camera to world (`x`, `y`) at its height and orientation (the arm moves).
    fn move_camera_to(&self, x: f32, y: f32) -> PyResult<()> {
        self.with(|obs| obs.move_camera_to(x, y))
    }

    /// Says which pixel (`x`, `y`) of the current camera's image the plan works on (its
    /// prompt, say): when it then returns no grasp, the protocol counts the failure against the
    /// object there, as an operator watching the robot would.
    fn aim_at(&self, x: u32, y: u32) -> PyResult<()> {
        self.with(|obs| obs.aim_at(x, y))
    }

    /// The camera's world position (x, y, z), metres.
    #[getter]
    fn camera_position(&self) -> PyResult<(f32, f32, f32)> {
        self.with(|obs| {
            let p = obs.camera().position();
            (p.x, p.y, p.z)
        })
    }

    /// The trial's seed (its pile's, sensor's and calibration's).
    #[getter]
    fn seed(&self) -> PyResult<u64> {
        self.with(|obs| obs.seed())
    }

    /// The attempt being planned, 0-based within the trial.
    #[getter]
    fn attempt(&self) -> PyResult<u64> {
        self.with(|obs| obs.attempt())
    }

    /// The gripper the plan is for: stroke (the widest opening), pad width, finger thickness,
    /// opening margin and finger length in metres, force in newtons.
    #[getter]
    fn gripper(&self) -> PyResult<HashMap<&'static str, f32>> {
        self.with(|obs| {
            let g = obs.gripper();
            HashMap::from([
                ("stroke", g.stroke),
                ("pad_width", g.pad_width),
                ("finger_thickness", g.finger_thickness),
                ("opening_margin", g.opening_margin),
                ("finger_length", g.finger_length),
                ("force", g.force),
            ])
        })
    }

    /// The instance id of every pixel of the last view (0: table or background), as a
    /// height x width uint32 array. Ground truth: only a policy declared an oracle may read it.
    fn ground_truth_ids<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<u32>>> {
        let (ids, h, w) = self
            .with(|obs| {
                let ids = obs.ground_truth_ids()?.to_vec();
                let view = obs
                    .last_view()
                    .ok_or_else(|| Error::Internal("no view rendered yet".into()))?;
                Ok::<_, Error>((ids, view.region.height as usize, view.region.width as usize))
            })?
            .map_err(to_py)?;
        use numpy::PyArrayMethods;
        numpy::PyArray1::from_vec(py, ids).reshape([h, w])
    }
}

/// A Python callable as a policy of the harness: called with an [`Observation`] for every
/// attempt, it returns an [`ImageGrasp`] in the last view it rendered, or None.
struct PythonPolicy {
    name: &'static str,
    oracle: bool,
    callable: Py<PyAny>,
}

impl crate::policy::Policy for PythonPolicy {
    fn name(&self) -> &'static str {
        self.name
    }

    fn is_oracle(&self) -> bool {
        self.oracle
    }

    fn plan(&mut self, obs: &mut crate::policy::Observation) -> crate::Result<Option<crate::grasp::ImageGrasp>> {
        let policy = self.name;
        Python::attach(|py| {
            let raised = |message: String| Error::PolicyRaised {
                policy: policy.to_string(),
                message,
            };
            let returned = Observation::lend(py, obs, |o| {
                let r = self.callable.bind(py).call1((o,));
                r.map(|v| {
                    if v.is_none() {
                        Ok(None)
                    } else {
                        v.extract::<PyRef<'_, ImageGrasp>>()
                            .map(|g| Some(g.to_rust()))
                            .map_err(|_| {
                                let t = v.get_type().name().map(|n| n.to_string()).unwrap_or_default();
                                format!("it returned a {t}, not a pmsgp.ImageGrasp or None")
                            })
                    }
                })
            })
            .map_err(|e| raised(traceback(py, &e)))?;
            match returned {
                Ok(Ok(grasp)) => Ok(grasp),
                Ok(Err(message)) => Err(raised(message)),
                Err(e) => Err(raised(traceback(py, &e))),
            }
        })
    }

    fn parameters(&self) -> serde_json::Value {
        let callable = Python::attach(|py| {
            let c = self.callable.bind(py);
            c.getattr("__qualname__")
                .or_else(|_| c.get_type().getattr("__qualname__"))
                .and_then(|n| n.extract::<String>())
                .unwrap_or_default()
        });
        serde_json::json!({ "python_callable": callable, "oracle": self.oracle })
    }
}

/// A Python callable as a named policy, for [`run`](super::run::run).
#[pyclass(frozen, module = "pmsgp")]
pub struct Policy {
    pub(crate) custom: CustomPolicy,
    callable: Py<PyAny>,
    #[pyo3(get)]
    oracle: bool,
}

impl Policy {
    pub(crate) fn wrap(py: Python<'_>, callable: Py<PyAny>, name: &str, oracle: bool) -> PyResult<Policy> {
        if !callable.bind(py).is_callable() {
            return Err(super::errors::InputError::new_err(format!(
                "policy `{name}`: not callable"
            )));
        }
        if oracle && !name.contains("oracle") {
            return Err(super::errors::InputError::new_err(format!(
                "policy `{name}` reads ground truth (oracle=True) but its name does not say `oracle`"
            )));
        }
        let shared = callable.clone_ref(py);
        let custom = CustomPolicy::try_new(name, move |name| {
            Python::attach(|py| {
                Ok(Box::new(PythonPolicy {
                    name,
                    oracle,
                    callable: shared.clone_ref(py),
                }) as Box<dyn crate::policy::Policy>)
            })
        })
        .map_err(to_py)?;
        Ok(Policy {
            custom,
            callable,
            oracle,
        })
    }
}

#[pymethods]
impl Policy {
    /// `callable(observation) -> ImageGrasp | None` under `name` (lower-case letters, digits,
    /// `-`, `_`; not a built-in's), as result files will show it. `oracle=True` lets it read
    /// ground truth, and then its name must say `oracle`.
    #[new]
    #[pyo3(signature = (callable, *, name = "python", oracle = false))]
    fn new(py: Python<'_>, callable: Py<PyAny>, name: &str, oracle: bool) -> PyResult<Self> {
        Policy::wrap(py, callable, name, oracle)
    }

    #[getter]
    fn name(&self) -> &'static str {
        self.custom.name()
    }

    /// Calls the callable (for trying it on an observation by hand).
    fn __call__(&self, py: Python<'_>, observation: &Bound<'_, Observation>) -> PyResult<Py<PyAny>> {
        Ok(self.callable.bind(py).call1((observation,))?.unbind())
    }

    fn __repr__(&self) -> String {
        format!("Policy({:?}, oracle={})", self.custom.name(), self.oracle)
    }
}

static NEXT_BUILTIN: AtomicU64 = AtomicU64::new(0);

/// A built-in's instance, with the trial seed it was made for.
type Instance = (u64, Box<dyn crate::policy::Policy>);

thread_local! {
    /// Each built-in's instance on this thread, with the trial seed it was made for: a trial
    /// gets a fresh instance, as `pmsgp run` builds one per trial, so a Python policy that
    /// calls a built-in plans exactly as the built-in does on its own.
    static INSTANCES: RefCell<HashMap<u64, Instance>> = RefCell::new(HashMap::new());
}

/// A built-in policy by its registry name (`pmsgp.POLICIES`), with the segmenter, detector and
/// model files of those that use them: run by name through [`run`](super::run::run), or called
/// on an observation inside a Python policy.
#[pyclass(frozen, module = "pmsgp")]
pub struct BuiltinPolicy {
    #[pyo3(get)]
    name: String,
    pub(crate) config: PolicyConfig,
    id: u64,
}

impl BuiltinPolicy {
    pub(crate) fn name(&self) -> &str {
        &self.name
    }
}

#[pymethods]
impl BuiltinPolicy {
    #[new]
    #[pyo3(signature = (name, *, segmenter = None, detector = None, detector_model = None, sam_encoder = None, sam_decoder = None, crop = None))]
    fn new(
        name: String,
        segmenter: Option<String>,
        detector: Option<String>,
        detector_model: Option<PathBuf>,
        sam_encoder: Option<PathBuf>,
        sam_decoder: Option<PathBuf>,
        crop: Option<u32>,
    ) -> PyResult<Self> {
        let models = crate::onnx::ModelFiles {
            sam_encoder,
            sam_decoder,
            detector_model,
        };
        let config = PolicyConfig::resolve(segmenter, detector, models, crop);
        // Built once here so a bad name or model file is an error now, not mid-run.
        guarded(|| crate::policy::build_policy(&name, &config).map(|_| ()))?;
        Ok(BuiltinPolicy {
            name,
            config,
            id: NEXT_BUILTIN.fetch_add(1, Ordering::Relaxed),
        })
    }

    /// Plans on `observation` as the built-in would (for a Python policy that compares with it
    /// or builds on it); the grasp is in the last view the built-in rendered.
    fn plan(&self, py: Python<'_>, observation: &Bound<'_, Observation>) -> PyResult<Option<ImageGrasp>> {
        let planned = observation.get().with(|obs| {
            // The interpreter is let go while the built-in plans (its renders and forwards).
            let obs = SameThread(obs);
            py.detach(move || {
                let obs = obs;
                self.plan_here(obs.0)
            })
        })?;
        Ok(planned.map_err(to_py)?.map(|g| ImageGrasp::of(&g)))
    }

    fn __repr__(&self) -> String {
        format!(
            "BuiltinPolicy({:?}, segmenter={:?}, detector={:?})",
            self.name, self.config.segmenter, self.config.detector
        )
    }
}

impl BuiltinPolicy {
    /// Plans with this thread's instance for the observation's trial.
    fn plan_here(&self, obs: &mut crate::policy::Observation<'_>) -> crate::Result<Option<crate::grasp::ImageGrasp>> {
        crate::guard::catch(|| {
            INSTANCES.with(|all| {
                let mut all = all.borrow_mut();
                let fresh = all.get(&self.id).is_none_or(|(seed, _)| *seed != obs.seed());
                if fresh {
                    let policy = crate::policy::build_policy(&self.name, &self.config)?;
                    all.insert(self.id, (obs.seed(), policy));
                }
                let (_, policy) = all
                    .get_mut(&self.id)
                    .ok_or_else(|| Error::Internal("built-in instance just made".into()))?;
                policy.plan(obs)
            })
        })
        .unwrap_or_else(|p| {
            Err(Error::Internal(format!(
                "built-in policy `{}` panicked: {p}",
                self.name
            )))
        })
    }
}
