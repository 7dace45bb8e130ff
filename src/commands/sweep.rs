//! `pmsgp sweep`: GSR against clutter density. One scene, several policies, several object
//! counts; every (policy, count, trial) is a unit on the rayon pool (see `run::run_many`).
//!
//! ```text
//! DIR/sweep.json                 what was asked and resolved
//! DIR/sweep.csv                  a row per policy and object count: GSR with its interval, ...
//! DIR/sweep.svg                  GSR against object count, a line per policy, 95 % intervals
//! DIR/<policy>/objects-<n>/      each run's attempts.csv, trials.csv, summary.json
//! ```

use super::run::{
    check_runs, check_shard, unsharded, Progress, RunOutcome, RunRequest, Shard, ShardOf, ShardOutcome, ShardedRequest,
};
use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::pile::PileRequest;
use crate::policy::PolicyConfig;
use crate::render::RendererChoice;
use crate::report::plot::{self, SweepSeries};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Debug, Clone)]
pub struct SweepRequest {
    pub scene: PathBuf,
    pub policies: Vec<String>,
    /// Object counts.
    pub densities: Vec<u32>,
    pub trials: u32,
    pub seed: Option<u64>,
    /// The segmenter and detector of every policy that uses them.
    pub policy_config: PolicyConfig,
    pub renderer: RendererChoice,
    pub resume: bool,
    /// With `resume`: carry on runs made by another build (recorded).
    pub resume_any_build: bool,
    pub out: PathBuf,
    /// Where imported meshes' decompositions are kept.
    pub cache: crate::catalog::store::MeshStore,
}

/// One point of the sweep.
#[derive(Debug, Serialize)]
pub struct SweepRow {
    pub policy: String,
    pub objects_per_trial: u32,
    pub trials: u32,
    /// Pooled over the trials.
    pub objects: u64,
    pub attempts: u64,
    pub failures: u64,
    pub gsr_paper: f64,
    pub gsr_ci_low: f64,
    pub gsr_ci_high: f64,
    pub success_rate: f64,
    pub declutter_rate: f64,
    pub median_plan_ms: f64,
    pub median_render_ms: f64,
    pub median_exec_ms: f64,
}

#[derive(Debug)]
pub struct SweepOutcome {
    pub rows: Vec<SweepRow>,
    /// A line to print when the GPU was asked for implicitly and could not be had.
    pub fallback: Option<String>,
    pub csv: PathBuf,
    pub svg: PathBuf,
}

fn argument(name: &str, message: String) -> Error {
    Error::Argument {
        name: name.into(),
        message,
    }
}

impl SweepRequest {
    /// What a shard's manifest records of the request.
    pub fn sharded(&self) -> ShardedRequest {
        ShardedRequest::Sweep {
            scene: self.scene.clone(),
            policies: self.policies.clone(),
            densities: self.densities.clone(),
            trials: self.trials,
            seed: self.seed,
            policy_config: self.policy_config.clone(),
            renderer: self.renderer,
        }
    }
}

/// A sweep's runs: one per (policy, object count), densities ascending.
pub struct SweepPlan {
    densities: Vec<u32>,
    pub requests: Vec<RunRequest>,
}

pub fn run(req: &SweepRequest, progress: &mut dyn FnMut(Progress)) -> Result<SweepOutcome> {
    let plan = plan(req)?;
    // Every run is checked (policy names, scene, renderer, resumed folders) before anything is
    // written.
    let checked = check_runs(&plan.requests)?;
    unsharded(&req.out, req.resume)?;
    let outcomes = checked.run(progress)?;
    plan.report(req, &outcomes)
}

/// Runs shard `shard` of the sweep's units into `req.out` (no sweep.csv: the shards' folders
/// are merged by `pmsgp merge`); `command` is the command line, for the merged report.
pub fn run_shard(
    req: &SweepRequest,
    shard: Shard,
    command: String,
    progress: &mut dyn FnMut(Progress),
) -> Result<ShardOutcome> {
    let plan = plan(req)?;
    let of = ShardOf {
        request: req.sharded(),
        files: Default::default(),
        command,
    };
    check_shard(&plan.requests, &req.out, shard, of)?.run(progress)
}

/// Checks the policies and counts and plans a run per point.
pub fn plan(req: &SweepRequest) -> Result<SweepPlan> {
    if req.policies.is_empty() {
        return Err(argument("policies", "no policy given".into()));
    }
    if req.densities.is_empty() {
        return Err(argument("densities", "no object count given".into()));
    }
    for (i, p) in req.policies.iter().enumerate() {
        if req.policies[..i].contains(p) {
            return Err(argument("policies", format!("`{p}` is given twice")));
        }
    }
    for (i, &n) in req.densities.iter().enumerate() {
        if n == 0 || n > 500 {
            return Err(argument(
                "--densities",
                format!("{n}: give object counts from 1 to 500"),
            ));
        }
        if req.densities[..i].contains(&n) {
            return Err(argument("densities", format!("{n} is given twice")));
        }
    }
    let mut densities = req.densities.clone();
    densities.sort_unstable();
    let mut requests = Vec::new();
    for policy in &req.policies {
        for &n in &densities {
            requests.push(RunRequest {
                pile: PileRequest {
                    scene: req.scene.clone(),
                    seed: req.seed,
                    objects: Some(n),
                    mesh_dir: None,
                    out: req.out.join(policy).join(format!("objects-{n}")),
                    cache: req.cache.clone(),
                },
                policy: policy.clone(),
                policy_config: req.policy_config.clone(),
                custom_policy: None,
                trials: req.trials,
                renderer: req.renderer,
                debug_dir: None,
                resume: req.resume,
                resume_any_build: req.resume_any_build,
                rerun_changed: false,
            });
        }
    }
    Ok(SweepPlan { densities, requests })
}

impl SweepPlan {
    /// sweep.json, sweep.csv and sweep.svg from every run's outcome, in request order.
    pub fn report(&self, req: &SweepRequest, outcomes: &[RunOutcome]) -> Result<SweepOutcome> {
        let (densities, requests) = (&self.densities, &self.requests);
        let rows: Vec<SweepRow> = requests.iter().zip(outcomes).map(|(r, o)| row(r, o)).collect();

        let json = serde_json::to_string_pretty(&serde_json::json!({
            "pmsgp_version": env!("CARGO_PKG_VERSION"),
            "scene": req.scene,
            "policies": req.policies,
            "densities": densities,
            "trials": req.trials,
            "seed": req.seed,
            "policy_config": req.policy_config,
            "renderer": format!("{:?}", req.renderer).to_lowercase(),
        }))
        .map_err(|e| Error::Internal(format!("sweep.json: {e}")))?;
        ensure_dir(&req.out)?;
        write_atomic(&req.out.join("sweep.json"), format!("{json}\n").as_bytes())?;
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r).map_err(|e| Error::Internal(format!("sweep.csv: {e}")))?;
        }
        let bytes = w.into_inner().map_err(|e| Error::Internal(format!("sweep.csv: {e}")))?;
        let csv = req.out.join("sweep.csv");
        write_atomic(&csv, &bytes)?;

        let scene = outcomes.first().map_or(String::new(), |o| o.scene.clone());
        let series: Vec<SweepSeries> = req
            .policies
            .iter()
            .map(|p| SweepSeries {
                label: p,
                points: requests
                    .iter()
                    .zip(outcomes)
                    .filter(|(r, _)| &r.policy == p)
                    .map(|(r, o)| (r.pile.objects.unwrap_or(0), o.metrics.gsr_paper))
                    .collect(),
            })
            .collect();
        let title = format!("{scene}: GSR against clutter ({} trials per point)", req.trials);
        let svg = req.out.join("sweep.svg");
        write_atomic(&svg, plot::gsr_against_objects(&title, &series)?.as_bytes())?;
        let fallback = outcomes.iter().find_map(|o| o.fallback.clone());
        Ok(SweepOutcome {
            rows,
            fallback,
            csv,
            svg,
        })
    }
}

fn row(req: &RunRequest, o: &RunOutcome) -> SweepRow {
    let m = &o.metrics;
    let round = |v: f64| (v * 1e4).round() / 1e4;
    SweepRow {
        policy: req.policy.clone(),
        objects_per_trial: req.pile.objects.unwrap_or(0),
        trials: req.trials,
        objects: m.objects,
        attempts: m.attempts,
        failures: m.failures,
        gsr_paper: round(m.gsr_paper.value),
        gsr_ci_low: round(m.gsr_paper.ci95[0]),
        gsr_ci_high: round(m.gsr_paper.ci95[1]),
        success_rate: round(m.success_rate.value),
        declutter_rate: round(m.declutter_rate.value),
        median_plan_ms: (m.time["plan"].median_ms * 10.0).round() / 10.0,
        median_render_ms: (m.time["render"].median_ms * 10.0).round() / 10.0,
        median_exec_ms: (m.time["exec"].median_ms * 10.0).round() / 10.0,
    }
}
