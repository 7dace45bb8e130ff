//! Whole experiments from Python: a built-in policy or a Python callable through the paper's
//! protocol, writing what `pmsgp run` writes.

use super::errors::{guarded, InputError};
use super::policy::{BuiltinPolicy, Policy};
use super::world::{mesh_store, renderer_choice, Scene};
use crate::commands::run::{Progress, RunRequest};
use crate::onnx::ModelFiles;
use crate::pile::PileRequest;
use crate::policy::PolicyConfig;
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Runs `trials` trials of `policy` on `scene` by the paper's protocol and writes attempts.csv,
/// trials.csv, summary.json and trials/ into `out`, as `pmsgp run` does; returns summary.json's
/// metrics as a dict.
///
/// `scene` is a Scene or a scene file's path. `policy` is a built-in's name (`pmsgp.POLICIES`),
/// a BuiltinPolicy, a Policy, or any callable `f(observation) -> ImageGrasp | None` (run as a
/// Policy named `python`). Trials run in parallel on the harness's threads; the interpreter is
/// let go while the physics and the renderer work, so a callable's own Python runs beside
/// them. A callable that raises ends its trial: PolicyError carries the traceback, the trials
/// before it are written, and `resume=True` carries the run on (`resume_any_build=True` also
/// when another build of pmsgp made its trials, recorded in run.json). `debug_dir` gets a
/// picture of every plan of pmsgp and its ablations, as `pmsgp run --debug-dir`. A single run
/// is not cut into shards, as on the command line (`--shard` shards experiments, reproductions
/// and sweeps); its trials run in parallel instead.
#[pyfunction]
#[pyo3(signature = (scene, policy, *, out, trials = 1, resume = false, resume_any_build = false, renderer = "auto", segmenter = None, detector = None, detector_model = None, progress = false, cache_dir = None, debug_dir = None))]
#[allow(clippy::too_many_arguments)]
pub fn run(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    policy: &Bound<'_, PyAny>,
    out: PathBuf,
    trials: u32,
    resume: bool,
    resume_any_build: bool,
    renderer: &str,
    segmenter: Option<String>,
    detector: Option<String>,
    detector_model: Option<PathBuf>,
    progress: bool,
    cache_dir: Option<PathBuf>,
    debug_dir: Option<PathBuf>,
) -> PyResult<Py<PyAny>> {
    let pile = match scene.extract::<PyRef<'_, Scene>>() {
        Ok(s) => PileRequest {
            scene: s.path.clone(),
            seed: s.seed,
            objects: s.objects,
            mesh_dir: s.mesh_dir.clone(),
            out: out.clone(),
            cache: mesh_store(cache_dir),
        },
        Err(_) => PileRequest {
            scene: scene
                .extract::<PathBuf>()
                .map_err(|_| InputError::new_err("run: scene: give a pmsgp.Scene or a scene file's path"))?,
            seed: None,
            objects: None,
            mesh_dir: None,
            out: out.clone(),
            cache: mesh_store(cache_dir),
        },
    };
    let models = ModelFiles {
        detector_model,
        ..ModelFiles::default()
    };
    let mut config = PolicyConfig::resolve(segmenter, detector, models, None);
    let (name, custom) = if let Ok(name) = policy.extract::<String>() {
        (name, None)
    } else if let Ok(b) = policy.extract::<PyRef<'_, BuiltinPolicy>>() {
        config = b.config.clone();
        (b.name().to_string(), None)
    } else if let Ok(p) = policy.extract::<PyRef<'_, Policy>>() {
        (p.custom.name().to_string(), Some(p.custom.clone()))
    } else if policy.is_callable() {
        let p = Policy::wrap(py, policy.clone().unbind(), "python", false)?;
        (p.custom.name().to_string(), Some(p.custom))
    } else {
        return Err(InputError::new_err(
            "run: policy: give a built-in's name, a pmsgp.BuiltinPolicy, a pmsgp.Policy or a callable",
        ));
    };
    let req = RunRequest {
        pile,
        policy: name,
        policy_config: config,
        custom_policy: custom,
        trials,
        renderer: renderer_choice(renderer)?,
        debug_dir,
        resume,
        resume_any_build,
        rerun_changed: false,
    };
    // Ctrl-C: the interpreter notes the signal; each progress event (every attempt) asks for it,
    // and a run told to stop starts no new trial (KeyboardInterrupt once those running are
    // written; resume=True carries on).
    let stop = AtomicBool::new(false);
    let outcome = py.detach(|| {
        guarded(|| {
            let runs = crate::commands::run::check_runs(std::slice::from_ref(&req))?;
            let done = runs.run_until(
                &mut |p| {
                    if !stop.load(Ordering::Relaxed) && Python::attach(|py| py.check_signals()).is_err() {
                        stop.store(true, Ordering::Relaxed);
                    }
                    if let (true, Progress::TrialDone { trial }) = (progress, p) {
                        eprintln!(
                            "{} on {}: trial {} {} after {} attempts",
                            req.policy,
                            req.pile.scene.display(),
                            trial.trial,
                            trial.end.name(),
                            trial.rows.len()
                        );
                    }
                },
                &stop,
            )?;
            done.into_iter()
                .next()
                .ok_or_else(|| crate::Error::Internal("a run ended without an outcome".into()))
        })
    })?;
    if let Some(line) = &outcome.fallback {
        eprintln!("note: {line}");
    }
    let json = serde_json::to_string(&outcome.metrics)
        .map_err(|e| super::errors::InternalError::new_err(format!("internal error: metrics: {e}")))?;
    let metrics = py.import("json")?.call_method1("loads", (json,))?;
    metrics.set_item("out", outcome.out.display().to_string())?;
    metrics.set_item("policy", &outcome.policy)?;
    metrics.set_item("scene", &outcome.scene)?;
    metrics.set_item("renderer", outcome.renderer)?;
    metrics.set_item("resumed", outcome.resumed)?;
    Ok(metrics.unbind())
}
