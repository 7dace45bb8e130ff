//! ONNX Runtime for the learned back-ends (`sam-onnx`, `grconvnet-onnx`).
//!
//! The runtime is a shared library loaded when the first model is (ort's `load-dynamic`): the
//! harness builds and runs without it, and nothing is linked or downloaded at build time.
//! `scripts/setup.sh` takes the library out of the `onnxruntime` wheel on PyPI into
//! `.cache/onnxruntime/`; `ORT_DYLIB_PATH` points elsewhere. Every failure here (no library, a
//! file that is not a model, a model with the wrong inputs) is the user's input: one line naming
//! the file and the fix, exit 2.
//!
//! Sessions run on one intra-op thread ([`INTRA_THREADS`]): the harness parallelises across
//! trials, and one thread makes a model's outputs independent of the machine's core count. Graph
//! optimisation is ONNX Runtime's highest level ([`OPTIMIZATION`], its default, set explicitly
//! so that it is what the benchmarks record).
//!
//! Where the models run is the process's [`Provider`] (`--ort-provider`), chosen once before
//! the first model loads ([`use_provider`]): `cpu` is the CPU build above; `cuda` is the GPU
//! build of the same version (PyPI's `onnxruntime-gpu` wheel, with the CUDA and cuDNN
//! libraries of NVIDIA's wheels, all put in `.cache/onnxruntime-gpu/` by `scripts/setup.sh`
//! when it finds an NVIDIA driver), every session on ONNX Runtime's CUDA execution provider;
//! `auto` (the default) is `cuda` where that runtime is installed and a GPU answers, else `cpu`.
//! The provider is the runtime's, not the policy's: results may differ in the last bits of a
//! network's outputs between the two, as between two CPUs, so summary.json records it.

use crate::error::{Error, Result};
use ort::session::builder::GraphOptimizationLevel;
use ort::session::Session;
use ort::value::{Tensor, ValueType};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// Intra-op threads of every session.
pub const INTRA_THREADS: usize = 1;
/// Graph optimisation level of every session, as ONNX Runtime names it.
pub const OPTIMIZATION: &str = "ORT_ENABLE_ALL";

/// The library version `scripts/setup.sh` fetches; ort's `api-31` needs 1.31 or newer.
pub const RUNTIME_VERSION: &str = "1.32.0";

fn library_name() -> String {
    format!("libonnxruntime.so.{RUNTIME_VERSION}")
}

/// Where the models of this process run (`--ort-provider`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Provider {
    /// `cuda` where the GPU runtime is installed and a GPU answers, else `cpu` (with a note).
    #[default]
    Auto,
    Cpu,
    Cuda,
}

impl Provider {
    pub const NAMES: [&'static str; 3] = ["auto", "cpu", "cuda"];

    pub fn name(self) -> &'static str {
        match self {
            Provider::Auto => "auto",
            Provider::Cpu => "cpu",
            Provider::Cuda => "cuda",
        }
    }
}

impl std::str::FromStr for Provider {
    type Err = Error;
    fn from_str(s: &str) -> Result<Provider> {
        match s {
            "auto" => Ok(Provider::Auto),
            "cpu" => Ok(Provider::Cpu),
            "cuda" => Ok(Provider::Cuda),
            other => Err(Error::Argument {
                name: "ort-provider".into(),
                message: format!("`{other}`: one of auto, cpu, cuda"),
            }),
        }
    }
}

static PROVIDER: OnceLock<Provider> = OnceLock::new();

/// Chooses where this process's models run; call it before the first model loads. Choosing
/// again is allowed only with the same choice, or the provider `auto` became (the runtime is
/// loaded once per process).
pub fn use_provider(p: Provider) -> Result<()> {
    let chosen = *PROVIDER.get_or_init(|| p);
    if chosen == p || provider_in_use() == Some(p) {
        Ok(())
    } else {
        Err(Error::Argument {
            name: "ort-provider".into(),
            message: format!(
                "this process already runs its models with `{}`; the ONNX Runtime provider is chosen once per process",
                chosen.name()
            ),
        })
    }
}

/// The folder of the GPU runtime (`scripts/setup.sh` with an NVIDIA driver), found as
/// [`library_path`] finds the CPU one.
fn gpu_runtime_dir() -> Option<PathBuf> {
    let relative = Path::new(".cache").join("onnxruntime-gpu");
    checkout_roots()
        .into_iter()
        .map(|r| r.join(&relative))
        .find(|d| d.join(library_name()).is_file())
}

fn checkout_roots() -> Vec<PathBuf> {
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).map(Path::to_path_buf));
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    roots
}

/// Whether an NVIDIA GPU is there to run on: the kernel driver's device node.
fn gpu_present() -> bool {
    Path::new("/dev/nvidiactl").exists() || Path::new("/dev/nvidia0").exists()
}

/// Where the runtime library is: `ORT_DYLIB_PATH`, else `.cache/onnxruntime/` in the checkout
/// (found from the executable's folder upwards, as `target/release/pmsgp` sits in it, then the
/// folder the crate was built from).
pub fn library_path() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("ORT_DYLIB_PATH") {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(Error::Runtime(format!(
                "ORT_DYLIB_PATH={}: no such file; point it at a libonnxruntime.so {} or newer, or unset it and run scripts/setup.sh",
                p.display(),
                "1.31"
            )))
        };
    }
    let relative = Path::new(".cache").join("onnxruntime").join(library_name());
    checkout_roots()
        .iter()
        .map(|r| r.join(&relative))
        .find(|p| p.is_file())
        .ok_or_else(|| {
            Error::Runtime(format!(
                "ONNX Runtime library {} not found in .cache/onnxruntime/; run scripts/setup.sh, or set ORT_DYLIB_PATH",
                library_name()
            ))
        })
}

/// The started runtime: its environment and the provider its sessions use.
struct Runtime {
    env: ort::environment::Environment,
    provider: Provider,
}

/// The CUDA runtime's libraries, loaded from `dir` before ONNX Runtime's CUDA provider looks for
/// them (the wheels' libraries carry no search path to each other), in ort's dependency order.
fn preload_cuda(dir: &Path) -> std::result::Result<(), String> {
    ort::ep::cuda::preload_dylibs(Some(dir), Some(dir)).map_err(|e| {
        format!(
            "{}: {e}; run scripts/setup.sh on a machine with an NVIDIA driver, or use the cpu provider (`ort_provider=` cpu)",
            dir.display()
        )
    })
}

/// Starts ONNX Runtime once per process, with the library the provider needs. `auto` becomes
/// `cuda` only where the GPU runtime is installed, a GPU is there and its libraries load; else
/// `cpu`, which needs nothing more than the CPU build.
fn runtime() -> Result<&'static Runtime> {
    static RUNTIME: OnceLock<std::result::Result<Runtime, String>> = OnceLock::new();
    RUNTIME
        .get_or_init(|| {
            let asked = *PROVIDER.get_or_init(Provider::default);
            let (path, provider) = match asked {
                Provider::Cpu => (library_path().map_err(|e| e.to_string())?, Provider::Cpu),
                Provider::Cuda => {
                    let dir = match std::env::var_os("ORT_DYLIB_PATH") {
                        Some(p) => PathBuf::from(p).parent().map(Path::to_path_buf).unwrap_or_default(),
                        None => gpu_runtime_dir().ok_or_else(|| {
                            format!(
                                "`ort_provider=` cuda: the GPU build of ONNX Runtime ({}) is not in .cache/onnxruntime-gpu/; \
                                 run scripts/setup.sh on a machine with an NVIDIA driver, or set ORT_DYLIB_PATH",
                                library_name()
                            )
                        })?,
                    };
                    preload_cuda(&dir).map_err(|e| format!("`ort_provider=` cuda: {e}"))?;
                    let lib = std::env::var_os("ORT_DYLIB_PATH")
                        .map(PathBuf::from)
                        .unwrap_or_else(|| dir.join(library_name()));
                    (lib, Provider::Cuda)
                }
                Provider::Auto => match gpu_runtime_dir().filter(|_| gpu_present()) {
                    Some(dir) if std::env::var_os("ORT_DYLIB_PATH").is_none() && preload_cuda(&dir).is_ok() => {
                        (dir.join(library_name()), Provider::Cuda)
                    }
                    _ => (library_path().map_err(|e| e.to_string())?, Provider::Cpu),
                },
            };
            let env = ort::init_from(&path)
                .map_err(|e| {
                    format!(
                        "{}: cannot load ONNX Runtime: {e}; run scripts/setup.sh",
                        path.display()
                    )
                })?
                .with_name("pmsgp")
                .build()
                .map_err(|e| format!("{}: cannot start ONNX Runtime: {e}", path.display()))?;
            Ok(Runtime { env, provider })
        })
        .as_ref()
        .map_err(|e| Error::Runtime(e.clone()))
}

/// The provider this process's models run on, once one has loaded (`None` before: a run
/// without a network never starts the runtime).
pub fn provider_in_use() -> Option<Provider> {
    if STARTED.load(std::sync::atomic::Ordering::Relaxed) {
        runtime().ok().map(|r| r.provider)
    } else {
        None
    }
}

static STARTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// One input or output as the model declares it; -1 for a dynamic dimension.
#[derive(Debug, Clone, PartialEq)]
pub struct Port {
    pub name: String,
    pub dims: Vec<i64>,
}

/// A loaded model and the file it came from (named in every error about it).
pub struct Model {
    session: Session,
    pub file: PathBuf,
    pub inputs: Vec<Port>,
    pub outputs: Vec<Port>,
}

fn ports(outlets: &[ort::value::Outlet]) -> Vec<Port> {
    outlets
        .iter()
        .map(|o| Port {
            name: o.name().to_string(),
            dims: match o.dtype() {
                ValueType::Tensor { shape, .. } => shape.iter().copied().collect(),
                _ => Vec::new(),
            },
        })
        .collect()
}

/// Output values by output name: shape and data.
pub type Outputs = Vec<(String, Vec<i64>, Vec<f32>)>;

impl Model {
    /// Loads `file`; `what` names its role in errors, as a value name in backticks
    /// (`` `detector_model=` ``: the CLI shows it as `--detector-model`).
    pub fn load(file: &Path, what: &str) -> Result<Model> {
        if !file.is_file() {
            return Err(Error::model(file, format!("no such file (given as {what})")));
        }
        let rt = runtime()?;
        STARTED.store(true, std::sync::atomic::Ordering::Relaxed);
        let builder = Session::builder(&rt.env)
            .and_then(|b| b.with_intra_threads(INTRA_THREADS).map_err(Into::into))
            .and_then(|b| {
                b.with_optimization_level(GraphOptimizationLevel::All)
                    .map_err(Into::into)
            })
            .map_err(|e| {
                Error::Runtime(format!(
                    "cannot configure an ONNX Runtime session: {}",
                    one_line(&e.to_string())
                ))
            })?;
        let builder = match rt.provider {
            Provider::Cuda => builder
                .with_execution_providers([ort::ep::CUDA::default().build().error_on_failure()])
                .map_err(|e| {
                    Error::Runtime(format!(
                        "`ort_provider=` cuda: ONNX Runtime's CUDA provider did not start ({}); use the cpu provider (`ort_provider=` cpu)",
                        one_line(&e.to_string())
                    ))
                })?,
            _ => builder,
        };
        let session = { builder }.commit_from_file(file).map_err(|e| {
            Error::model(
                file,
                format!("not a usable ONNX model ({what}): {}", one_line(&e.to_string())),
            )
        })?;
        let inputs = ports(session.inputs());
        let outputs = ports(session.outputs());
        Ok(Model {
            session,
            file: file.to_path_buf(),
            inputs,
            outputs,
        })
    }

    /// Fails naming the file when input `name` is missing or its dimensions do not fit `want`
    /// (-1 in `want` accepts anything; a dynamic dimension in the model fits any wanted value).
    pub fn check_input(&self, name: &str, want: &[i64]) -> Result<()> {
        let port = self.inputs.iter().find(|p| p.name == name).ok_or_else(|| {
            Error::model(
                &self.file,
                format!("has no input `{name}` (inputs: {})", self.input_list()),
            )
        })?;
        check_dims(&self.file, port, want)
    }

    /// The name of the model's only input, checked against `want`; `kind` names what the model
    /// should be ("a GR-ConvNet-format model").
    pub fn only_input(&self, want: &[i64], kind: &str) -> Result<String> {
        let [port] = self.inputs.as_slice() else {
            return Err(Error::model(
                &self.file,
                format!(
                    "{kind} has one input ({}), this one has {}: {}",
                    want.iter().map(|d| d.to_string()).collect::<Vec<_>>().join("x"),
                    self.inputs.len(),
                    self.input_list()
                ),
            ));
        };
        check_dims(&self.file, port, want)?;
        Ok(port.name.clone())
    }

    pub fn input_list(&self) -> String {
        self.inputs
            .iter()
            .map(|p| format!("{} {:?}", p.name, p.dims))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Runs the model on named float inputs.
    pub fn run(&mut self, inputs: Vec<(String, Vec<i64>, Vec<f32>)>) -> Result<Outputs> {
        let file = self.file.clone();
        let mut values = Vec::with_capacity(inputs.len());
        for (name, shape, data) in inputs {
            let t =
                Tensor::from_array((shape, data)).map_err(|e| Error::model(&file, format!("input `{name}`: {e}")))?;
            values.push((std::borrow::Cow::Owned(name), ort::session::SessionInputValue::from(t)));
        }
        let outputs = self
            .session
            .run(values)
            .map_err(|e| Error::model(&file, format!("inference failed: {}", one_line(&e.to_string()))))?;
        let mut out = Vec::new();
        for (name, value) in outputs.iter() {
            let (shape, data) = value
                .try_extract_tensor::<f32>()
                .map_err(|e| Error::model(&file, format!("output `{name}` is not a float tensor: {e}")))?;
            out.push((name.to_string(), shape.iter().copied().collect(), data.to_vec()));
        }
        Ok(out)
    }
}

/// A loaded model's identity in the [`Model::lend`] pool: the file, its length and its
/// modification time, so a file replaced while the process runs is loaded again.
type PoolKey = (PathBuf, u64, Option<std::time::SystemTime>);

fn pool_key(file: &Path) -> PoolKey {
    let meta = std::fs::metadata(file).ok();
    (
        std::fs::canonicalize(file).unwrap_or_else(|_| file.to_path_buf()),
        meta.as_ref().map_or(0, |m| m.len()),
        meta.and_then(|m| m.modified().ok()),
    )
}

fn pool() -> &'static Mutex<HashMap<PoolKey, Vec<Model>>> {
    static POOL: OnceLock<Mutex<HashMap<PoolKey, Vec<Model>>>> = OnceLock::new();
    POOL.get_or_init(Default::default)
}

/// A model lent from the process's pool ([`Model::lend`]); back in the pool when dropped.
pub struct Lent {
    model: Option<Model>,
    key: PoolKey,
}

impl std::ops::Deref for Lent {
    type Target = Model;
    fn deref(&self) -> &Model {
        self.model.as_ref().expect("a lent model is there until it is dropped")
    }
}

impl std::ops::DerefMut for Lent {
    fn deref_mut(&mut self) -> &mut Model {
        self.model.as_mut().expect("a lent model is there until it is dropped")
    }
}

impl Drop for Lent {
    fn drop(&mut self) {
        if let (Some(model), Ok(mut pool)) = (self.model.take(), pool().lock()) {
            pool.entry(self.key.clone()).or_default().push(model);
        }
    }
}

impl Model {
    /// [`Model::load`], once per process: a trial's policy borrows a session for each model it
    /// runs and gives it back when dropped, so later trials (on any worker) reuse it rather than
    /// read and optimise the file again. The pool holds at most as many sessions of a file as
    /// trials ran it at once. A session keeps no state between runs, so which one a trial gets
    /// changes nothing it computes.
    pub fn lend(file: &Path, what: &str) -> Result<Lent> {
        let key = pool_key(file);
        let pooled = pool().lock().ok().and_then(|mut p| p.get_mut(&key).and_then(Vec::pop));
        let model = match pooled {
            Some(m) => m,
            None => Model::load(file, what)?,
        };
        Ok(Lent {
            model: Some(model),
            key,
        })
    }
}

/// Sessions of `file` waiting in the pool, none of them lent: how many trials ran it at once.
pub fn idle_sessions(file: &Path) -> usize {
    let key = pool_key(file);
    pool().lock().map_or(0, |p| p.get(&key).map_or(0, Vec::len))
}

fn check_dims(file: &Path, port: &Port, want: &[i64]) -> Result<()> {
    let fits = port.dims.len() == want.len()
        && port
            .dims
            .iter()
            .zip(want)
            .all(|(&have, &w)| have < 0 || w < 0 || have == w);
    if fits {
        Ok(())
    } else {
        Err(Error::model(
            file,
            format!("input `{}` has shape {:?}, expected {:?}", port.name, port.dims, want),
        ))
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// The output called `name` (case-insensitively), for models that name theirs.
pub fn output<'a>(outputs: &'a Outputs, name: &str) -> Option<&'a (String, Vec<i64>, Vec<f32>)> {
    outputs.iter().find(|(n, _, _)| n.eq_ignore_ascii_case(name))
}

/// The model files a policy's learned parts are built from, from flags or an experiment file.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFiles {
    /// SAM's image encoder (`sam-onnx`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sam_encoder: Option<PathBuf>,
    /// SAM's prompt decoder (`sam-onnx`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sam_decoder: Option<PathBuf>,
    /// A GR-ConvNet-format grasp network (`grconvnet-onnx`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector_model: Option<PathBuf>,
}
