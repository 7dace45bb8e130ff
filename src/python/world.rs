//! Scenes, settled piles, what the camera sees of them and single grasps executed in them.

use super::errors::{guarded, to_py};
use super::policy::ImageGrasp;
use crate::camera::sensor::CalibrationError;
use crate::camera::{Camera, Region};
use crate::catalog::store::MeshStore;
use crate::execution::Outcome as RustOutcome;
use crate::render::{Renderer, RendererChoice, SceneGeometry};
use crate::trial::attempt::{execute_command, execute_in_view, object_at, AttemptRecord, Planned};
use crate::trial::protocol::{ready, tidy};
use crate::trial::ProtocolSpec;
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A value moved into [`Python::detach`]'s closure although it is not `Send`: the closure runs
/// on this same thread (detach only releases the interpreter), so nothing crosses threads.
pub(crate) struct SameThread<T>(pub(crate) T);
// SAFETY: `Python::detach` runs its closure on the calling thread; the wrapper only satisfies
// its bound, which guards against holding interpreter references, not against other threads.
unsafe impl<T> Send for SameThread<T> {}

/// The renderer a keyword names.
pub(crate) fn renderer_choice(name: &str) -> PyResult<RendererChoice> {
    match name {
        "auto" => Ok(RendererChoice::Auto),
        "gpu" => Ok(RendererChoice::Gpu),
        "cpu" => Ok(RendererChoice::Cpu),
        other => Err(super::errors::InputError::new_err(format!(
            "renderer: `{other}` is not one of auto, gpu, cpu"
        ))),
    }
}

/// Where imported meshes' decompositions are kept: `cache_dir`, else as the CLI resolves it.
pub(crate) fn mesh_store(cache_dir: Option<PathBuf>) -> MeshStore {
    MeshStore::resolve(cache_dir, false, |k| std::env::var(k).ok())
}

/// A scene file with the seed, object count and mesh folder it is run with.
#[pyclass(frozen, module = "pmsgp")]
pub struct Scene {
    pub(crate) path: PathBuf,
    pub(crate) seed: Option<u64>,
    pub(crate) objects: Option<u32>,
    pub(crate) mesh_dir: Option<PathBuf>,
    pub(crate) scene: crate::scene::Scene,
}

#[pymethods]
impl Scene {
    /// Loads `path` (a scene TOML), overriding its seed, object count or object mix (a folder of
    /// meshes or URDFs) where given.
    #[new]
    #[pyo3(signature = (path, *, seed = None, objects = None, mesh_dir = None))]
    fn new(path: PathBuf, seed: Option<u64>, objects: Option<u32>, mesh_dir: Option<PathBuf>) -> PyResult<Self> {
        let scene = guarded(|| crate::scene::Scene::load(&path)?.with_overrides(seed, objects, mesh_dir.clone()))?;
        Ok(Scene {
            path,
            seed,
            objects,
            mesh_dir,
            scene,
        })
    }

    /// The scene's name (its `name` key or the file's stem).
    #[getter]
    fn name(&self) -> &str {
        &self.scene.name
    }

    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    /// The experiment seed (each trial's pile is seeded from it and the trial's index).
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.spec.seed
    }

    /// How many objects are dropped.
    #[getter]
    fn objects(&self) -> u32 {
        self.scene.spec.objects.count
    }

    /// The resolved scene as TOML, as runs write it beside their results.
    fn resolved_toml(&self) -> PyResult<String> {
        self.scene.resolved_toml().map_err(to_py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Scene({:?}, seed={}, objects={})",
            self.path.display().to_string(),
            self.scene.spec.seed,
            self.scene.spec.objects.count
        )
    }
}

/// One rendered view: colour, depth, and the camera that saw it.
#[pyclass(frozen, module = "pmsgp")]
pub struct View {
    /// Height x width x 3, uint8.
    #[pyo3(get)]
    rgb: Py<PyArray3<u8>>,
    /// Height x width, float32 metres along the optical axis (the sensor model's, holes filled,
    /// unless the view is exact).
    #[pyo3(get)]
    depth: Py<PyArray2<f32>>,
    /// (x, y, width, height) of the image this view covers, pixels.
    #[pyo3(get)]
    region: (u32, u32, u32, u32),
    /// True when the depth is the renderer's exact depth, without the sensor model.
    #[pyo3(get)]
    exact: bool,
    pub(crate) camera: Camera,
    pub(crate) rust_region: Region,
}

impl View {
    /// A Python view of `rgb` and `depth` (owned: handed to numpy without a copy).
    pub(crate) fn new(
        py: Python<'_>,
        camera: Camera,
        region: Region,
        rgb: Vec<[u8; 3]>,
        depth: Vec<f32>,
        exact: bool,
    ) -> PyResult<View> {
        let (h, w) = (region.height as usize, region.width as usize);
        let rgb = PyArray1::from_vec(py, rgb.into_flattened()).reshape([h, w, 3])?;
        let depth = PyArray1::from_vec(py, depth).reshape([h, w])?;
        Ok(View {
            rgb: rgb.unbind(),
            depth: depth.unbind(),
            region: (region.x, region.y, region.width, region.height),
            exact,
            camera,
            rust_region: region,
        })
    }

    /// The library's view, for executing a grasp planned in it.
    pub(crate) fn to_rust(&self, py: Python<'_>) -> PyResult<crate::policy::View> {
        let depth: PyReadonlyArray2<f32> = self.depth.bind(py).readonly();
        let depth = depth.as_slice()?.to_vec();
        Ok(crate::policy::View::new(
            self.camera,
            self.rust_region,
            Vec::new(),
            depth,
        ))
    }
}

/// A 4 x 4 rigid transform as an isometry: a rotation (orthonormal, determinant 1, to 1e-4)
/// and a translation, with the last row 0 0 0 1.
fn isometry(m: &PyReadonlyArray2<'_, f64>) -> PyResult<nalgebra::Isometry3<f32>> {
    let bad = |why: &str| super::errors::InputError::new_err(format!("observe: pose: {why}"));
    if m.shape() != [4, 4] {
        return Err(bad(&format!("shape {:?}, not 4 x 4", m.shape())));
    }
    let a = m.as_array();
    let r = nalgebra::Matrix3::from_fn(|i, j| a[[i, j]]);
    let t = nalgebra::Vector3::new(a[[0, 3]], a[[1, 3]], a[[2, 3]]);
    let last_row_ok = (a[[3, 0]], a[[3, 1]], a[[3, 2]], a[[3, 3]]) == (0.0, 0.0, 0.0, 1.0);
    let orthonormal =
        (r.transpose() * r - nalgebra::Matrix3::identity()).abs().max() < 1e-4 && (r.determinant() - 1.0).abs() < 1e-4;
    if !last_row_ok || !orthonormal || !t.iter().all(|v| v.is_finite()) {
        return Err(bad(
            "not a rigid transform (a rotation, a finite translation, last row 0 0 0 1)",
        ));
    }
    let rotation = nalgebra::UnitQuaternion::from_matrix(&r.cast::<f32>());
    Ok(nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::from(t.cast::<f32>()),
        rotation,
    ))
}

/// The seed of trial `trial` of a run whose experiment seed is `seed`: its pile, sensor noise
/// and calibration.
#[pyfunction]
pub fn trial_seed(seed: u64, trial: u32) -> u64 {
    crate::trial::trial_seed(seed, trial)
}

/// Where this process's networks run: "auto" (the default: the CUDA provider where the GPU
/// runtime is installed and a GPU is there, else the CPU), "cpu" or "cuda". Call it before the
/// first network loads; the runtime starts once per process.
#[pyfunction]
pub fn use_ort_provider(name: &str) -> PyResult<()> {
    super::errors::guarded(|| crate::onnx::use_provider(name.parse()?))
}

/// The provider this process's networks run on, once one has loaded ("cpu" or "cuda"), else
/// None.
#[pyfunction]
pub fn ort_provider() -> Option<&'static str> {
    crate::onnx::provider_in_use().map(crate::onnx::Provider::name)
}

/// A row-major `rows` x `cols` array of `values`.
fn matrix<'py>(py: Python<'py>, values: &[f32], rows: usize, cols: usize) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let v: Vec<f64> = values.iter().map(|&x| x as f64).collect();
    PyArray1::from_vec(py, v).reshape([rows, cols])
}

#[pymethods]
impl View {
    /// The 3 x 3 pinhole matrix K of the full image (pixels).
    #[getter]
    fn intrinsics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let k = self.camera.intrinsics.matrix();
        let rows: Vec<f32> = (0..3).flat_map(|r| (0..3).map(move |c| k[(r, c)])).collect();
        matrix(py, &rows, 3, 3)
    }

    /// The 4 x 4 world-from-camera transform (camera: x right, y down, z along the view).
    #[getter]
    fn world_from_camera<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let m = self.camera.world_from_camera_matrix();
        let rows: Vec<f32> = (0..4).flat_map(|r| (0..4).map(move |c| m[(r, c)])).collect();
        matrix(py, &rows, 4, 4)
    }

    fn __repr__(&self) -> String {
        let (x, y, w, h) = self.region;
        format!("View(region=({x}, {y}, {w}, {h}), exact={})", self.exact)
    }
}

/// What one grasp did.
#[pyclass(frozen, module = "pmsgp")]
pub struct Outcome {
    /// Whether the target came up alone.
    #[pyo3(get)]
    success: bool,
    /// Why it failed (`no_grasp`, `slipped`, `wrong_object`, ...), None on a success.
    #[pyo3(get)]
    cause: Option<String>,
    /// What the gripper's measurements say happened, on a failure where they tell.
    #[pyo3(get)]
    mechanism: Option<String>,
    /// The object under the grasp centre (ground truth, bookkeeping).
    #[pyo3(get)]
    target: Option<u32>,
    /// Every object that came up.
    #[pyo3(get)]
    lifted: Vec<u32>,
    /// What the fingers held once closed.
    #[pyo3(get)]
    held: Vec<u32>,
    /// The objects on the table after it.
    #[pyo3(get)]
    objects_left: Vec<u32>,
    /// The gripper command (x, y, z, opening, yaw), metres and radians; None without a grasp.
    #[pyo3(get)]
    command: Option<(f32, f32, f32, f32, f32)>,
    /// How far above the planned height the descent stopped, metres.
    #[pyo3(get)]
    stopped_short: f32,
}

impl Outcome {
    pub(crate) fn of(record: &AttemptRecord, objects_left: Vec<u32>) -> Outcome {
        let (success, cause) = match &record.outcome {
            RustOutcome::Success { .. } => (true, None),
            RustOutcome::Failure(c) => (false, Some(c.name().to_string())),
        };
        Outcome {
            success,
            cause,
            mechanism: record.mechanism.map(|m| m.name().to_string()),
            target: record.target,
            lifted: record.lifted.clone(),
            held: record.held.clone(),
            objects_left,
            command: record
                .command
                .map(|c| (c.position[0], c.position[1], c.position[2], c.width, c.yaw)),
            stopped_short: record.stopped_short,
        }
    }
}

#[pymethods]
impl Outcome {
    fn __repr__(&self) -> String {
        match &self.cause {
            None => format!("Outcome(success, lifted={:?})", self.lifted),
            Some(c) => format!("Outcome(failure: {c}, mechanism={:?})", self.mechanism),
        }
    }
}

/// A settled pile of a scene, ready for its first attempt (objects that fell off while it was
/// built are put back, as the protocol does), with the camera and gripper of the scene.
#[pyclass(unsendable, module = "pmsgp")]
pub struct Pile {
    scene: crate::scene::Scene,
    pile: crate::pile::Pile,
    renderer: Box<dyn Renderer>,
    calibration: CalibrationError,
    protocol: ProtocolSpec,
    /// Grasps executed so far: the attempt index of the next (it numbers views' sensor noise).
    attempts: u64,
    /// Views rendered since the last grasp, so each gets its own noise.
    views: u64,
}

#[pymethods]
impl Pile {
    /// Drops and settles the pile of `scene`: seeded by the scene's seed, or with `trial` the
    /// pile of that trial of a run of the scene (seeded by [`trial_seed`], the same pile, sensor
    /// noise and calibration as `pmsgp.run`'s trial). `renderer`: auto, gpu or cpu;
    /// `cache_dir`: where imported meshes' decompositions are kept.
    #[new]
    #[pyo3(signature = (scene, *, trial = None, renderer = "auto", cache_dir = None))]
    fn new(
        py: Python<'_>,
        scene: &Scene,
        trial: Option<u32>,
        renderer: &str,
        cache_dir: Option<PathBuf>,
    ) -> PyResult<Self> {
        let choice = renderer_choice(renderer)?;
        let mut scene = scene.scene.clone();
        if let Some(t) = trial {
            scene = scene.clone().with_seed(crate::trial::trial_seed(scene.spec.seed, t));
        }
        let store = mesh_store(cache_dir);
        let protocol = ProtocolSpec::default();
        let pile = py.detach(|| {
            guarded(|| {
                let source = crate::catalog::source_for(&scene, &store)?;
                let mut pile = crate::pile::build_with(&scene, source.as_ref())?;
                ready(&scene, &mut pile, &protocol);
                Ok(pile)
            })
        })?;
        let (mut renderer, _) = guarded(|| crate::render::choose(choice))?;
        guarded(|| renderer.prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table)))?;
        let calibration = CalibrationError::sample(&scene.spec.sensor, scene.spec.seed, 0);
        Ok(Pile {
            scene,
            pile,
            renderer,
            calibration,
            protocol,
            attempts: 0,
            views: 0,
        })
    }

    /// The protocol's attempt cap for this pile (4 x objects + 10): where `pmsgp.run` ends a
    /// trial that has not cleared the table.
    #[getter]
    fn attempt_cap(&self) -> usize {
        self.protocol.cap(self.pile.objects.len())
    }

    /// The pile's seed (a trial's seed when built with `trial`).
    #[getter]
    fn seed(&self) -> u64 {
        self.scene.spec.seed
    }

    /// The ids of the objects on the table.
    #[getter]
    fn ids(&self) -> Vec<u32> {
        self.pile.present_ids()
    }

    /// The renderer's name (gpu or cpu).
    #[getter]
    fn renderer(&self) -> &'static str {
        self.renderer.name()
    }

    /// True positions of the objects on the table, id -> (x, y, z) metres. Ground truth: for
    /// oracles, tests and bookkeeping, never for a policy under test.
    fn true_positions(&self) -> Vec<(u32, (f32, f32, f32))> {
        self.pile
            .present_ids()
            .into_iter()
            .filter_map(|id| self.pile.position(id).map(|p| (id, (p.x, p.y, p.z))))
            .collect()
    }

    /// What the eye-in-hand camera sees from its home pose, or moved to world (`x`, `y`) at the
    /// home height: the full image through the scene's sensor model (holes filled as the paper
    /// does), or the renderer's exact depth with `exact=True`.
    /// `pose`, a 4 x 4 world-from-camera transform (camera x right, y down, z along the view),
    /// puts the camera anywhere instead.
    #[pyo3(signature = (x = None, y = None, *, pose = None, exact = false))]
    fn observe(
        &mut self,
        py: Python<'_>,
        x: Option<f32>,
        y: Option<f32>,
        pose: Option<PyReadonlyArray2<'_, f64>>,
        exact: bool,
    ) -> PyResult<View> {
        let home = Camera::home(&self.scene.spec.camera);
        let camera = match (x, y, pose) {
            (None, None, None) => home,
            (Some(x), Some(y), None) => home.moved_to_xy(x, y),
            (None, None, Some(pose)) => Camera {
                intrinsics: home.intrinsics,
                world_from_camera: isometry(&pose)?,
            },
            _ => {
                return Err(super::errors::InputError::new_err(
                    "observe: give x and y, or pose, or neither",
                ))
            }
        };
        let region = Region::full(&camera.intrinsics);
        let poses = SceneGeometry::poses(&self.pile);
        let renderer = SameThread(&mut self.renderer);
        let frame = py.detach(move || {
            let r = renderer;
            guarded(|| r.0.render(&camera, &poses, region))
        })?;
        let mut depth = frame.depth;
        if !exact {
            let spec = &self.scene.spec.sensor;
            let view = self.attempts * 16 + self.views;
            crate::camera::sensor::read(spec, &mut depth, region.width as usize, self.scene.spec.seed, view);
            self.views += 1;
        }
        View::new(py, camera, region, frame.rgb, depth, exact)
    }

    /// Executes `grasp`, an image rectangle planned in `view` (the depth at its centre is read
    /// there), by eq. 1-3 and the scene's gripper; what came up is taken away and the pile
    /// settles (strays put back) as the protocol does.
    fn execute(&mut self, py: Python<'_>, grasp: &ImageGrasp, view: &View) -> PyResult<Outcome> {
        let view = view.to_rust(py)?;
        let g = grasp.to_rust();
        let Pile {
            scene,
            pile,
            renderer,
            calibration,
            ..
        } = self;
        let (scene, calibration) = (&*scene, &*calibration);
        let gripper = &scene.spec.gripper;
        let (pile, renderer) = (SameThread(pile), SameThread(renderer));
        let record = py.detach(move || {
            let (p, r) = (pile, renderer);
            guarded(|| {
                execute_in_view(
                    scene,
                    p.0,
                    r.0.as_mut(),
                    &g,
                    &view,
                    calibration,
                    gripper,
                    false,
                    Planned::default(),
                )
            })
        })?;
        Ok(self.settle(py, record))
    }

    /// Executes a top-down grasp given in the world: the finger-tip centre at (`x`, `y`, `z`)
    /// metres, closing along `yaw` radians about world z, opened to `opening` metres.
    fn execute_world(&mut self, py: Python<'_>, x: f32, y: f32, z: f32, yaw: f32, opening: f32) -> PyResult<Outcome> {
        if ![x, y, z, yaw, opening].iter().all(|v| v.is_finite()) || opening <= 0.0 {
            return Err(super::errors::InputError::new_err(format!(
                "execute_world: ({x}, {y}, {z}, yaw {yaw}, opening {opening}): give finite values and a positive opening"
            )));
        }
        let command = crate::grasp::GripperCommand {
            position: [x, y, z],
            width: opening,
            yaw,
        };
        // The object under the grasp centre, seen straight down from the home height.
        let above = Camera::home(&self.scene.spec.camera).moved_to_xy(x, y);
        let k = above.intrinsics;
        let target = guarded(|| object_at(self.renderer.as_mut(), &self.pile, &above, k.width / 2, k.height / 2))?;
        let Pile { scene, pile, .. } = self;
        let scene = &*scene;
        let gripper = &scene.spec.gripper;
        let pile = SameThread(pile);
        let record = py.detach(move || {
            let p = pile;
            guarded(|| {
                Ok(execute_command(
                    scene,
                    p.0,
                    &command,
                    target,
                    gripper,
                    false,
                    Planned::default(),
                ))
            })
        })?;
        Ok(self.settle(py, record))
    }

    fn __repr__(&self) -> String {
        format!(
            "Pile({} objects on the table, scene {:?}, seed {})",
            self.pile.present_ids().len(),
            self.scene.name,
            self.scene.spec.seed
        )
    }
}

impl Pile {
    /// After a grasp: what came up is taken away, the pile settles and strays are put back.
    fn settle(&mut self, py: Python<'_>, record: AttemptRecord) -> Outcome {
        let steps = (self.protocol.settle_s * self.scene.spec.physics.step_hz).ceil() as u32;
        let index = self.attempts as u32;
        let Pile { scene, pile, .. } = self;
        let scene = &*scene;
        let pile = SameThread(pile);
        let lifted = record.lifted.clone();
        py.detach(move || {
            let p = pile;
            p.0.remove(&lifted);
            tidy(p.0, scene, steps, index);
        });
        self.attempts += 1;
        self.views = 0;
        Outcome::of(&record, self.pile.present_ids())
    }
}
