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
    let mut roots: Vec<PathBuf> = Vec::new();
    if let Ok(exe) = std::env::current_exe() {
        roots.extend(exe.ancestors().skip(1).map(Path::to_path_buf));
    }
    roots.push(PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    roots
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

fn environment() -> Result<&'static ort::environment::Environment> {
    static ENV: OnceLock<std::result::Result<ort::environment::Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let path = library_path().map_err(|e| e.to_string())?;
        ort::init_from(&path)
            .map_err(|e| {
                format!(
                    "{}: cannot load ONNX Runtime: {e}; run scripts/setup.sh",
                    path.display()
                )
            })?
            .with_name("pmsgp")
            .build()
            .map_err(|e| format!("{}: cannot start ONNX Runtime: {e}", path.display()))
    })
    .as_ref()
    .map_err(|e| Error::Runtime(e.clone()))
}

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
    /// Loads `file`; `what` names its role in errors ("--detector-model").
    pub fn load(file: &Path, what: &str) -> Result<Model> {
        if !file.is_file() {
            return Err(Error::model(file, format!("no such file (given as {what})")));
        }
        let env = environment()?;
        let session = Session::builder(env)
            .and_then(|b| b.with_intra_threads(INTRA_THREADS).map_err(Into::into))
            .and_then(|b| {
                b.with_optimization_level(GraphOptimizationLevel::All)
                    .map_err(Into::into)
            })
            .and_then(|mut b| b.commit_from_file(file))
            .map_err(|e| {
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
