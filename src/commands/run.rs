//! `pmsgp run`: trials of one policy on one scene, written as attempts.csv (a row per attempt,
//! appended as attempts finish), trials.csv (a row per trial) and summary.json (the resolved
//! configuration and the pooled metrics).

use super::pile::{resolve, PileRequest};
use super::render::{choose, RendererChoice};
use crate::catalog::source_for;
use crate::error::{Error, Result};
use crate::execution::{GripperSpec, Outcome};
use crate::output::{ensure_dir, write_atomic};
use crate::policy::{build_policy, PolicyConfig};
use crate::scene::SceneSpec;
use crate::trial::metrics::CAUSES;
use crate::trial::{run_trial, AttemptRow, Clearing, Metrics, ProtocolSpec, TrialResult};
use serde::Serialize;
use std::fs::File;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Scene, seed, object count, mesh folder and output folder, as for `pmsgp pile`.
    pub pile: PileRequest,
    pub policy: String,
    /// The segmenter and detector of policies that use them.
    pub policy_config: PolicyConfig,
    pub trials: u32,
    pub renderer: RendererChoice,
    /// Where to write a picture of every plan (policies that draw one: pmsgp and its ablations).
    pub debug_dir: Option<PathBuf>,
    /// Carry on an interrupted run in the same output folder: finished trials are kept (from
    /// `trials/trial-NNN.json`), the rest run again.
    pub resume: bool,
}

/// What a run reports while it goes, for a progress display.
pub enum Progress<'a> {
    Started { trials: u32 },
    Attempt { row: &'a AttemptRow, trials: u32 },
    TrialDone { trial: &'a TrialResult },
}

#[derive(Debug)]
pub struct RunOutcome {
    pub policy: String,
    pub scene: String,
    pub renderer: &'static str,
    pub device: String,
    /// A line to print when the GPU was asked for implicitly and could not be had.
    pub fallback: Option<String>,
    pub metrics: Metrics,
    pub out: PathBuf,
}

/// Runs the trials. Everything that can be wrong with the input (trials, policy, scene, mesh
/// folder, renderer) is found before the output folder is touched.
pub fn run(req: &RunRequest, progress: &mut dyn FnMut(Progress)) -> Result<RunOutcome> {
    if req.trials == 0 {
        return Err(Error::Argument {
            flag: "--trials".into(),
            message: "0 trials: give at least 1".into(),
        });
    }
    let mut policy = build_policy(&req.policy, &req.policy_config)?;
    let scene = resolve(&req.pile)?;
    let source = source_for(&scene)?;
    let (renderer, fallback) = choose(req.renderer)?;
    let gripper = GripperSpec::default();
    let protocol = ProtocolSpec::default();
    let resolved = scene.resolved_toml()?;

    let out = &req.pile.out;
    let state = out.join("trials");
    // What a resumed run must match: the resolved scene and the policy as configured.
    let identity = serde_json::json!({
        "scene": resolved,
        "policy": req.policy,
        "config": req.policy_config,
    })
    .to_string();
    let done: Vec<TrialResult> = if req.resume {
        resumed(&state, &identity, req.trials)?
    } else {
        Vec::new()
    };
    ensure_dir(out)?;
    if !req.resume && state.exists() {
        std::fs::remove_dir_all(&state).map_err(|e| Error::io(&state, e))?;
    }
    ensure_dir(&state)?;
    write_atomic(&state.join("run.json"), identity.as_bytes())?;
    if let Some(dir) = &req.debug_dir {
        ensure_dir(dir)?;
        policy.set_debug(true);
    }
    write_atomic(&out.join("scene.toml"), resolved.as_bytes())?;
    let mut attempts_csv = CsvFile::create(&out.join("attempts.csv"))?;
    let mut trials_csv = CsvFile::create(&out.join("trials.csv"))?;
    progress(Progress::Started { trials: req.trials });
    let names = Names {
        policy: policy.name(),
        scene: &scene.name,
    };
    // Every finished trial: its rows appended and flushed, then its JSON written (atomically),
    // so a trial without JSON is one whose rows a resumed run rewrites from scratch.
    let mut write = |event: Written| -> Result<()> {
        let (rows, result) = match event {
            Written::Attempt(row) => {
                progress(Progress::Attempt {
                    row,
                    trials: req.trials,
                });
                return Ok(());
            }
            Written::Trial(rows, result) => (rows, result),
        };
        for row in rows {
            attempts_csv.row(&attempt_csv(&names, row))?;
        }
        attempts_csv.flush()?;
        trials_csv.row(&trial_csv(&names, result))?;
        trials_csv.flush()?;
        let json = serde_json::to_string(result).map_err(|e| Error::Internal(format!("trial JSON: {e}")))?;
        write_atomic(&state.join(format!("trial-{:03}.json", result.trial)), json.as_bytes())?;
        progress(Progress::TrialDone { trial: result });
        Ok(())
    };
    for t in &done {
        write(Written::Trial(&t.rows, t))?;
    }
    // Trials run in parallel, each with its own policy and renderer; the calling thread writes
    // their rows strictly in trial order, so the files are the same on any number of threads.
    let mut results = done.clone();
    results.extend(run_trials(
        req,
        done.len() as u32,
        &scene,
        source.as_ref(),
        &gripper,
        &protocol,
        &mut write,
    )?);

    let metrics = Metrics::of(&results);
    let summary = Summary {
        pmsgp_version: env!("CARGO_PKG_VERSION"),
        command: "run",
        policy: PolicyJson {
            name: policy.name(),
            oracle: policy.is_oracle(),
            parameters: policy.parameters(),
        },
        scene_name: &scene.name,
        scene_file: &scene.file,
        scene: &scene.spec,
        object_source: source.name(),
        renderer: RendererJson {
            name: renderer.name(),
            device: renderer.device(),
        },
        seed: scene.spec.seed,
        trials: req.trials,
        gripper: &gripper,
        protocol: &protocol,
        metrics: &metrics,
        per_trial: results
            .iter()
            .map(|t| TrialJson {
                trial: t.trial,
                seed: t.seed,
                end: t.end.name(),
                pile_settled: t.pile_settled,
                metrics: Metrics::of(std::slice::from_ref(t)),
            })
            .collect(),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::Internal(format!("summary.json: {e}")))?;
    write_atomic(&out.join("summary.json"), format!("{json}\n").as_bytes())?;
    Ok(RunOutcome {
        policy: policy.name().to_string(),
        scene: scene.name.clone(),
        renderer: renderer.name(),
        device: renderer.device(),
        fallback,
        metrics,
        out: out.clone(),
    })
}

/// The finished trials of an interrupted run in `state` (a prefix 0..k, as trials are written in
/// order), after checking that the run there is this one.
fn resumed(state: &Path, identity: &str, trials: u32) -> Result<Vec<TrialResult>> {
    let mismatch = |why: &str| Error::Argument {
        flag: "--resume".into(),
        message: format!("{}: {why}; run without --resume or use another --out", state.display()),
    };
    let Ok(previous) = std::fs::read_to_string(state.join("run.json")) else {
        return Ok(Vec::new());
    };
    if previous != identity {
        return Err(mismatch(
            "this folder holds a run of another scene or policy configuration",
        ));
    }
    let mut done = Vec::new();
    for t in 0..trials {
        let path = state.join(format!("trial-{t:03}.json"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            break;
        };
        let result: TrialResult =
            serde_json::from_str(&text).map_err(|e| mismatch(&format!("{}: unreadable ({e})", path.display())))?;
        done.push(result);
    }
    Ok(done)
}

/// What the writer of a run is handed, in order: attempts as they finish (any trial, for
/// progress) and whole trials in index order.
enum Written<'a> {
    Attempt(&'a AttemptRow),
    Trial(&'a [AttemptRow], &'a TrialResult),
}

enum Event {
    Attempt(Box<AttemptRow>),
    Done(u32, Result<TrialResult>),
}

/// Runs the trials of `req` on the rayon pool, one unit per trial (its own policy, renderer and
/// seed-derived pile), and hands `write` each finished trial in trial order.
fn run_trials(
    req: &RunRequest,
    first: u32,
    scene: &crate::scene::Scene,
    source: &dyn crate::catalog::ObjectSource,
    gripper: &GripperSpec,
    protocol: &ProtocolSpec,
    write: &mut dyn FnMut(Written) -> Result<()>,
) -> Result<Vec<TrialResult>> {
    let (tx, rx) = std::sync::mpsc::channel::<Event>();
    let count = req.trials.saturating_sub(first) as usize;
    let mut results: Vec<Option<TrialResult>> = (0..count).map(|_| None).collect();
    let mut failure: Option<Error> = None;
    rayon::in_place_scope(|s| {
        for trial in first..req.trials {
            let tx = tx.clone();
            s.spawn(move |_| {
                let unit = || -> Result<TrialResult> {
                    let mut policy = build_policy(&req.policy, &req.policy_config)?;
                    policy.set_debug(req.debug_dir.is_some());
                    let (mut renderer, _) = choose(req.renderer)?;
                    let mut with = Clearing {
                        gripper,
                        protocol,
                        renderer: renderer.as_mut(),
                        policy: policy.as_mut(),
                    };
                    run_trial(scene, source, trial, &mut with, &mut |row| {
                        if let (Some(dir), Some(img)) = (&req.debug_dir, &row.record.debug_image) {
                            let path = dir.join(format!("trial{:02}-attempt{:03}.png", row.trial, row.attempt));
                            super::render::encode_png(&path, img.clone())?;
                        }
                        // The writer may have stopped on an error; the trial finishes anyway.
                        let _ = tx.send(Event::Attempt(Box::new(row.clone())));
                        Ok(())
                    })
                };
                let _ = tx.send(Event::Done(trial, unit()));
            });
        }
        drop(tx);
        let mut rows: Vec<Vec<AttemptRow>> = (0..count).map(|_| Vec::new()).collect();
        let mut next = 0usize;
        for event in rx {
            if failure.is_some() {
                continue;
            }
            let outcome = match event {
                Event::Attempt(row) => {
                    let t = (row.trial - first) as usize;
                    let r = write(Written::Attempt(&row));
                    rows[t].push(*row);
                    r
                }
                Event::Done(t, result) => result.map(|r| results[(t - first) as usize] = Some(r)).and_then(|()| {
                    while let Some(Some(done)) = results.get(next) {
                        write(Written::Trial(&rows[next], done))?;
                        rows[next].clear();
                        next += 1;
                    }
                    Ok(())
                }),
            };
            if let Err(e) = outcome {
                failure = Some(e);
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    results
        .into_iter()
        .map(|r| r.ok_or_else(|| Error::Internal("a trial ended without a result".into())))
        .collect()
}

/// A CSV file written row by row.
struct CsvFile {
    path: PathBuf,
    writer: csv::Writer<File>,
}

impl CsvFile {
    fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(CsvFile {
            path: path.to_path_buf(),
            writer: csv::Writer::from_writer(file),
        })
    }

    fn row(&mut self, row: &impl Serialize) -> Result<()> {
        self.writer.serialize(row).map_err(|e| self.error(e))
    }

    fn flush(&mut self) -> Result<()> {
        self.writer.flush().map_err(|e| Error::io(&self.path, e))?;
        self.writer.get_ref().sync_data().map_err(|e| Error::io(&self.path, e))
    }

    fn error(&self, e: csv::Error) -> Error {
        match e.into_kind() {
            csv::ErrorKind::Io(io) => Error::io(&self.path, io),
            other => Error::Internal(format!("{}: {other:?}", self.path.display())),
        }
    }
}

struct Names<'a> {
    policy: &'static str,
    scene: &'a str,
}

/// Milliseconds, to the microsecond: the only columns that differ between identical runs.
fn ms(d: std::time::Duration) -> f64 {
    (d.as_secs_f64() * 1e6).round() / 1e3
}

fn ids(ids: &[u32]) -> String {
    ids.iter().map(u32::to_string).collect::<Vec<_>>().join(";")
}

fn opt(v: Option<f32>, decimals: usize) -> String {
    v.map(|v| format!("{v:.decimals$}")).unwrap_or_default()
}

/// One row of attempts.csv.
#[derive(Serialize)]
struct AttemptCsv<'a> {
    policy: &'a str,
    scene: &'a str,
    trial: u32,
    attempt: u32,
    seed: u64,
    target_id: Option<u32>,
    /// `success`, `multi_success` (several objects came up) or the failure cause.
    outcome: &'static str,
    success: bool,
    failure_cause: &'static str,
    lifted: String,
    /// What the fingers held once closed; how far above the planned height the descent stopped.
    held: String,
    stopped_short_mm: String,
    manual_removal: Option<u32>,
    put_back: String,
    objects_left: usize,
    /// The image grasp (pixels, radians) in the view it was planned in, and the gripper command
    /// (metres, radians) after eq. 1-3.
    grasp_x: String,
    grasp_y: String,
    grasp_w: String,
    grasp_theta: String,
    quality: String,
    x: String,
    y: String,
    z: String,
    width: String,
    yaw: String,
    plan_ms: f64,
    render_ms: f64,
    exec_ms: f64,
    settle_ms: f64,
    wall_ms: f64,
}

fn attempt_csv<'a>(names: &Names<'a>, row: &AttemptRow) -> AttemptCsv<'a> {
    let r = &row.record;
    let (outcome, cause) = match &r.outcome {
        Outcome::Success { lifted } if lifted.len() > 1 => ("multi_success", ""),
        Outcome::Success { .. } => ("success", ""),
        Outcome::Failure(c) => (c.name(), c.name()),
    };
    let g = r.grasp.as_ref();
    let c = r.command.as_ref();
    AttemptCsv {
        policy: names.policy,
        scene: names.scene,
        trial: row.trial,
        attempt: row.attempt,
        seed: row.seed,
        target_id: r.target,
        outcome,
        success: r.outcome.is_success(),
        failure_cause: cause,
        lifted: ids(&r.lifted),
        held: ids(&r.held),
        stopped_short_mm: opt(r.command.map(|_| r.stopped_short * 1e3), 1),
        manual_removal: row.manual_removal,
        put_back: ids(&row.put_back),
        objects_left: row.objects_left,
        grasp_x: opt(g.map(|g| g.x), 2),
        grasp_y: opt(g.map(|g| g.y), 2),
        grasp_w: opt(g.map(|g| g.w), 2),
        grasp_theta: opt(g.map(|g| g.theta), 4),
        quality: opt(g.map(|g| g.quality), 4),
        x: opt(c.map(|c| c.position[0]), 4),
        y: opt(c.map(|c| c.position[1]), 4),
        z: opt(c.map(|c| c.position[2]), 4),
        width: opt(c.map(|c| c.width), 4),
        yaw: opt(c.map(|c| c.yaw), 4),
        plan_ms: ms(r.plan),
        render_ms: ms(r.render),
        exec_ms: ms(r.exec),
        settle_ms: ms(row.settle),
        wall_ms: ms(row.wall),
    }
}

/// One row of trials.csv.
#[derive(Serialize)]
struct TrialCsv<'a> {
    policy: &'a str,
    scene: &'a str,
    trial: u32,
    seed: u64,
    objects: u64,
    attempts: u64,
    successes: u64,
    failures: u64,
    manual_removals: u64,
    put_back: u64,
    gsr_paper: String,
    success_rate: String,
    declutter_rate: String,
    /// `cleared` or `capped`.
    end: &'static str,
    no_grasp: u64,
    empty: u64,
    slipped: u64,
    collision: u64,
    wrong_object: u64,
    unreachable: u64,
    median_plan_ms: f64,
    median_render_ms: f64,
    median_exec_ms: f64,
    median_wall_ms: f64,
}

fn trial_csv<'a>(names: &Names<'a>, t: &TrialResult) -> TrialCsv<'a> {
    let m = Metrics::of(std::slice::from_ref(t));
    let cause = |k: usize| m.failures_by_cause[CAUSES[k].name()];
    let median = |stage: &str| (m.time[stage].median_ms * 1e3).round() / 1e3;
    TrialCsv {
        policy: names.policy,
        scene: names.scene,
        trial: t.trial,
        seed: t.seed,
        objects: m.objects,
        attempts: m.attempts,
        successes: m.successes,
        failures: m.failures,
        manual_removals: m.manual_removals,
        put_back: m.put_back,
        gsr_paper: format!("{:.4}", m.gsr_paper.value),
        success_rate: format!("{:.4}", m.success_rate.value),
        declutter_rate: format!("{:.4}", m.declutter_rate.value),
        end: t.end.name(),
        no_grasp: cause(0),
        empty: cause(1),
        slipped: cause(2),
        collision: cause(3),
        wrong_object: cause(4),
        unreachable: cause(5),
        median_plan_ms: median("plan"),
        median_render_ms: median("render"),
        median_exec_ms: median("exec"),
        median_wall_ms: median("wall"),
    }
}

#[derive(Serialize)]
struct PolicyJson {
    name: &'static str,
    oracle: bool,
    /// Resolved parameters (segmenter, detector, stage settings), where the policy has them.
    parameters: serde_json::Value,
}

#[derive(Serialize)]
struct RendererJson {
    name: &'static str,
    device: String,
}

#[derive(Serialize)]
struct TrialJson {
    trial: u32,
    seed: u64,
    end: &'static str,
    pile_settled: bool,
    metrics: Metrics,
}

/// summary.json: enough to repeat the run (the resolved scene, gripper and protocol, the
/// policy, renderer and seed) and its pooled metrics.
#[derive(Serialize)]
struct Summary<'a> {
    pmsgp_version: &'static str,
    command: &'static str,
    policy: PolicyJson,
    scene_name: &'a str,
    scene_file: &'a Path,
    scene: &'a SceneSpec,
    object_source: &'static str,
    renderer: RendererJson,
    seed: u64,
    trials: u32,
    gripper: &'a GripperSpec,
    protocol: &'a ProtocolSpec,
    metrics: &'a Metrics,
    per_trial: Vec<TrialJson>,
}

/// What an experiment did: the runs, and the rows skipped for want of their model files.
#[derive(Debug)]
pub struct ExperimentOutcome {
    pub runs: Vec<RunOutcome>,
    /// (row id, the missing files), one per skipped row.
    pub skipped: Vec<(String, Vec<PathBuf>)>,
}

/// Runs every scene of an experiment with every policy row, into `out/<scene>/<id>/`, and
/// copies the experiment file to `out/experiment.toml`. A row whose model files do not exist
/// is skipped and reported (a table says so rather than run another detector in its place);
/// every other row's policy is built (model files loaded) before anything is written, so a bad
/// row fails the whole experiment up front.
pub fn run_experiment(
    exp: &crate::experiment::Experiment,
    out: &Path,
    trials: Option<u32>,
    seed: Option<u64>,
    renderer: RendererChoice,
    resume: bool,
    progress: &mut dyn FnMut(Progress),
) -> Result<ExperimentOutcome> {
    let trials = trials.unwrap_or(exp.trials);
    let mut skipped = Vec::new();
    let mut rows = Vec::new();
    for e in &exp.entries {
        let missing = e.missing_models();
        if missing.is_empty() {
            build_policy(&e.policy, &e.config)?;
            rows.push(e);
        } else {
            skipped.push((e.id.clone(), missing.into_iter().map(Path::to_path_buf).collect()));
        }
    }
    let text = std::fs::read(&exp.file).map_err(|e| Error::io(&exp.file, e))?;
    ensure_dir(out)?;
    if resume {
        if let Ok(previous) = std::fs::read(out.join("experiment.toml")) {
            if previous != text {
                return Err(Error::Argument {
                    flag: "--resume".into(),
                    message: format!("{}: holds another experiment; use another --out", out.display()),
                });
            }
        }
    }
    write_atomic(&out.join("experiment.toml"), &text)?;
    let mut runs = Vec::new();
    for scene in &exp.scenes {
        for e in &rows {
            let req = RunRequest {
                pile: PileRequest {
                    scene: scene.file.clone(),
                    seed: seed.or(exp.seed),
                    objects: exp.objects,
                    mesh_dir: None,
                    out: out.join(&scene.name).join(&e.id),
                },
                policy: e.policy.clone(),
                policy_config: e.config.clone(),
                trials,
                renderer,
                debug_dir: None,
                resume,
            };
            runs.push(run(&req, progress)?);
        }
    }
    Ok(ExperimentOutcome { runs, skipped })
}
