//! A run's files: attempts.csv and trials.csv (rows flushed as trials finish), trials/ (a JSON
//! per finished trial, for --resume) and summary.json.

use crate::error::{Error, Result};
use crate::execution::{GripperSpec, Outcome};
use crate::output::{ensure_dir, write_atomic};
use crate::provenance::Build;
use crate::scene::SceneSpec;
use crate::trial::metrics::CAUSES;
use crate::trial::{AttemptRow, Metrics, ProtocolSpec, TrialResult};
use serde::Serialize;
use std::fs::File;
use std::path::{Path, PathBuf};

use super::plan::RunPlan;
use super::RunOutcome;

pub(super) struct RunWriter {
    out: PathBuf,
    state: PathBuf,
    scene: String,
    policy: Box<dyn crate::policy::Policy>,
    renderer: &'static str,
    device: String,
    fallback: Option<String>,
    attempts_csv: CsvFile,
    trials_csv: CsvFile,
    /// Written in order: the first k of the plan's `held` trials (0..k unless a shard).
    pub(super) results: Vec<TrialResult>,
    resumed: u32,
}

impl RunWriter {
    /// Prepares the folder; `done` are the finished trials of a resumed run, written again.
    pub(super) fn open(plan: &RunPlan, policy: Box<dyn crate::policy::Policy>, done: Vec<TrialResult>) -> Result<Self> {
        let req = plan.req;
        let out = req.pile.out.clone();
        let state = out.join("trials");
        ensure_dir(&out)?;
        // Nothing kept (a run started afresh, one run again because the folder held another,
        // `rerun_changed`, or a resumed one with no finished trial, perhaps beside an unreadable
        // run.json): no trial of what was there may be taken for one of this run's after an
        // interruption.
        if done.is_empty() && state.exists() {
            std::fs::remove_dir_all(&state).map_err(|e| Error::io(&state, e))?;
        }
        ensure_dir(&state)?;
        // The summary of an earlier run in this folder would sit beside new, partial rows.
        let summary = out.join("summary.json");
        if summary.exists() {
            std::fs::remove_file(&summary).map_err(|e| Error::io(&summary, e))?;
        }
        let run_json =
            serde_json::to_string_pretty(&plan.run_json).map_err(|e| Error::Internal(format!("run.json: {e}")))?;
        write_atomic(&state.join("run.json"), format!("{run_json}\n").as_bytes())?;
        if let Some(dir) = &req.debug_dir {
            ensure_dir(dir)?;
        }
        write_atomic(&out.join("scene.toml"), plan.resolved.as_bytes())?;
        Ok(RunWriter {
            attempts_csv: CsvFile::create(&out.join("attempts.csv"))?,
            trials_csv: CsvFile::create(&out.join("trials.csv"))?,
            out,
            state,
            scene: plan.scene.name.clone(),
            policy,
            renderer: plan.renderer.name,
            device: plan.renderer.device.clone(),
            fallback: plan.renderer.fallback.clone(),
            resumed: done.len() as u32,
            results: done,
        })
    }

    /// A finished trial: its rows appended and flushed, then its JSON written (atomically), so a
    /// trial without JSON is one whose rows a resumed run rewrites from scratch.
    pub(super) fn write(&mut self, result: &TrialResult) -> Result<()> {
        let names = Names {
            policy: self.policy.name(),
            scene: &self.scene,
        };
        for row in &result.rows {
            self.attempts_csv.row(&attempt_csv(&names, row))?;
        }
        self.attempts_csv.flush()?;
        self.trials_csv.row(&trial_csv(&names, result))?;
        self.trials_csv.flush()?;
        let json = serde_json::to_string(result).map_err(|e| Error::Internal(format!("trial JSON: {e}")))?;
        write_atomic(
            &self.state.join(format!("trial-{:03}.json", result.trial)),
            json.as_bytes(),
        )
    }

    /// summary.json, once every trial is written; a shard's part of a run has none, as its
    /// metrics would be of some trials only (`pmsgp merge` writes it).
    pub(super) fn finish(self, plan: &RunPlan) -> Result<RunOutcome> {
        let metrics = Metrics::of(&self.results);
        if !plan.partial() {
            self.write_summary(plan, &metrics)?;
        }
        let rerun = plan.rerun.iter().map(|why| {
            format!(
                "{}: run again from its first trial (--rerun-changed): {why}",
                self.out.display()
            )
        });
        let notes = plan.source.notes().into_iter().chain(rerun).collect();
        Ok(RunOutcome {
            policy: self.policy.name().to_string(),
            scene: plan.scene.name.clone(),
            renderer: self.renderer,
            device: self.device,
            fallback: self.fallback,
            metrics,
            out: self.out,
            trials: self.results,
            resumed: self.resumed,
            notes,
        })
    }

    fn write_summary(&self, plan: &RunPlan, metrics: &Metrics) -> Result<()> {
        let (req, scene) = (plan.req, &plan.scene);
        let summary = Summary {
            pmsgp_version: env!("CARGO_PKG_VERSION"),
            build: Build::current(),
            earlier_builds: &plan.run_json.earlier_builds,
            results_hash: &plan.run_json.results_hash,
            command: "run",
            policy: PolicyJson {
                name: self.policy.name(),
                oracle: self.policy.is_oracle(),
                parameters: self.policy.parameters(),
            },
            scene_name: &scene.name,
            scene_file: &scene.file,
            scene: &scene.spec,
            object_source: plan.source.name(),
            collision_fallbacks: plan.source.notes(),
            renderer: RendererJson {
                name: self.renderer,
                device: self.device.clone(),
            },
            inference: if plan.run_json.identity.models.is_empty() {
                None
            } else {
                crate::onnx::provider_in_use().map(|p| InferenceJson {
                    runtime: format!("onnxruntime {}", crate::onnx::RUNTIME_VERSION),
                    provider: p.name(),
                    intra_threads: crate::onnx::INTRA_THREADS,
                    optimization: crate::onnx::OPTIMIZATION,
                })
            },
            seed: scene.spec.seed,
            trials: req.trials,
            gripper: &plan.scene.spec.gripper,
            protocol: &plan.protocol,
            metrics,
            per_trial: self
                .results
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
        write_atomic(&self.out.join("summary.json"), format!("{json}\n").as_bytes())
    }
}

/// A CSV file written row by row: rows are formatted in memory and written and synced at each
/// flush. After a failed write the file is cut back to its last flushed length, so it never
/// ends in a torn row or half a trial.
struct CsvFile {
    path: PathBuf,
    file: File,
    /// Rows formatted since the last flush (the header first, in a new file).
    pending: Vec<u8>,
    header: bool,
    /// Bytes on disk after the last successful flush.
    flushed: u64,
}

impl CsvFile {
    fn create(path: &Path) -> Result<Self> {
        let file = File::create(path).map_err(|e| Error::io(path, e))?;
        Ok(CsvFile {
            path: path.to_path_buf(),
            file,
            pending: Vec::new(),
            header: false,
            flushed: 0,
        })
    }

    fn row(&mut self, row: &impl Serialize) -> Result<()> {
        let bad = |e: &dyn std::fmt::Display| Error::Internal(format!("{}: {e}", self.path.display()));
        let mut w = csv::WriterBuilder::new()
            .has_headers(!self.header)
            .from_writer(std::mem::take(&mut self.pending));
        w.serialize(row).map_err(|e| bad(&e))?;
        self.pending = w.into_inner().map_err(|e| bad(&e))?;
        self.header = true;
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        let bytes = std::mem::take(&mut self.pending);
        let written = std::io::Write::write_all(&mut self.file, &bytes).and_then(|()| self.file.sync_data());
        match written {
            Ok(()) => {
                self.flushed += bytes.len() as u64;
                Ok(())
            }
            Err(e) => {
                // Best effort: a device such as /dev/full cannot be cut, and holds nothing.
                let _ = self.file.set_len(self.flushed);
                let _ = std::io::Seek::seek(&mut self.file, std::io::SeekFrom::Start(self.flushed));
                Err(Error::io(&self.path, e))
            }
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
    /// A `no_grasp`: the object its plan worked on (the pixel it named, else its last view's
    /// centre after a camera move), which the failure is counted against.
    aimed_id: Option<u32>,
    /// `success`, `multi_success` (several objects came up) or the failure cause.
    outcome: &'static str,
    success: bool,
    failure_cause: &'static str,
    lifted: String,
    /// What the fingers held once closed; how far above the planned height the descent stopped.
    held: String,
    stopped_short_mm: String,
    /// Why a failure with a target failed (execution::Mechanism), and the gripper's numbers
    /// behind it: what stopped the descent, the target's shift under it, the grip's depth below
    /// the target's top, the pad contacts' height above its centre, the palm's rise when it was
    /// lost, its mass, the pads' friction and the largest squeeze during the lift.
    mechanism: &'static str,
    stopped_on: Option<u32>,
    /// `palm` or `finger`: which part met the contact that stopped the descent.
    stopped_by: &'static str,
    target_shift_mm: String,
    grip_depth_mm: String,
    contact_above_centre_mm: String,
    lost_at_mm: String,
    target_mass_g: String,
    grip_friction: String,
    grip_force_n: String,
    /// What blew up, on a `physics_error` attempt.
    physics_error: String,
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
        aimed_id: r.aimed,
        outcome,
        success: r.outcome.is_success(),
        failure_cause: cause,
        lifted: ids(&r.lifted),
        held: ids(&r.held),
        stopped_short_mm: opt(r.command.map(|_| r.stopped_short * 1e3), 1),
        mechanism: r.mechanism.map_or("", |m| m.name()),
        stopped_on: r.trace.stopped_on,
        stopped_by: match (r.trace.stopped_on, r.trace.stopped_by_palm) {
            (None, _) => "",
            (Some(_), true) => "palm",
            (Some(_), false) => "finger",
        },
        target_shift_mm: opt(r.target.map(|_| r.trace.target_shift * 1e3), 1),
        grip_depth_mm: opt(r.target.map(|_| r.trace.grip_depth * 1e3), 1),
        contact_above_centre_mm: opt(r.trace.contact_above_centre.map(|v| v * 1e3), 1),
        lost_at_mm: opt(r.trace.lost_at.map(|v| v * 1e3), 1),
        target_mass_g: opt(r.target.map(|_| r.trace.target_mass * 1e3), 1),
        grip_friction: opt(
            r.target
                .filter(|_| r.trace.grip_friction > 0.0)
                .map(|_| r.trace.grip_friction),
            2,
        ),
        grip_force_n: opt(r.target.map(|_| r.trace.grip_force), 1),
        physics_error: r.physics_error.clone().unwrap_or_default(),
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
    /// `cleared`, `capped` or `physics_error`.
    end: &'static str,
    no_grasp: u64,
    empty: u64,
    slipped: u64,
    collision: u64,
    wrong_object: u64,
    unreachable: u64,
    physics_error: u64,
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
        physics_error: cause(6),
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
struct InferenceJson {
    runtime: String,
    provider: &'static str,
    intra_threads: usize,
    optimization: &'static str,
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
    /// The build that wrote this summary, and those that made earlier trials of a run resumed
    /// with `--resume-any-build`.
    build: Build,
    earlier_builds: &'a [Build],
    /// SHA-256 of everything that decides the results (trials/run.json's identity).
    results_hash: &'a str,
    command: &'static str,
    policy: PolicyJson,
    scene_name: &'a str,
    scene_file: &'a Path,
    scene: &'a SceneSpec,
    object_source: &'static str,
    /// Object files whose collision shape needed a fallback, and what was used.
    collision_fallbacks: Vec<String>,
    renderer: RendererJson,
    /// Where the run's networks ran (absent for a run without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    inference: Option<InferenceJson>,
    seed: u64,
    trials: u32,
    gripper: &'a GripperSpec,
    protocol: &'a ProtocolSpec,
    metrics: &'a Metrics,
    per_trial: Vec<TrialJson>,
}
