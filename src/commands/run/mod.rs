//! `pmsgp run`: trials of one policy on one scene, written as attempts.csv (a row per attempt,
//! appended as attempts finish), trials.csv (a row per trial) and summary.json (the resolved
//! configuration and the pooled metrics).
//!
//! One file per concern: this one holds the requests and their checking; [`plan`] what the units
//! of a run share (the resolved scene, the identity a resumed run must match, one trial as a
//! unit); [`schedule`] runs the units on threads and hands finished trials to the writers in
//! order; [`write`] the files (attempts.csv, trials.csv, summary.json, trials/); [`experiment`]
//! turns an experiment file into runs; [`shard`] deals a request's units out to `--shard K/N`
//! and records what a shard holds; [`resume`] what a run is, for carrying it on (`--resume`,
//! and `pmsgp merge`'s check of shards).

mod experiment;
mod plan;
pub mod resume;
mod schedule;
mod shard;
mod write;

pub use experiment::*;
pub use shard::*;

use crate::error::{Error, Result};
use crate::pile::PileRequest;
use crate::policy::{CustomPolicy, PolicyConfig};
use crate::provenance::FileHashes;
use crate::render::{choose, RendererChoice};
use crate::trial::{AttemptRow, Metrics, TrialResult};
use resume::RunJson;
use std::path::PathBuf;

use plan::{RendererInfo, RunPlan};
use schedule::run_units;
use write::RunWriter;

#[derive(Debug, Clone)]
pub struct RunRequest {
    /// Scene, seed, object count, mesh folder and output folder, as for `pmsgp pile`.
    pub pile: PileRequest,
    pub policy: String,
    /// The segmenter and detector of policies that use them.
    pub policy_config: PolicyConfig,
    /// A policy from outside the registry (the Python bindings' callables); `policy` is then
    /// its name.
    pub custom_policy: Option<CustomPolicy>,
    pub trials: u32,
    pub renderer: RendererChoice,
    /// Where to write a picture of every plan (policies that draw one: pmsgp and its ablations).
    pub debug_dir: Option<PathBuf>,
    /// Carry on an interrupted run in the same output folder: finished trials are kept (from
    /// `trials/trial-NNN.json`), the rest run again.
    pub resume: bool,
    /// With `resume`: carry on a run whose trials another build of pmsgp made (recorded).
    pub resume_any_build: bool,
    /// With `resume`: a folder holding another run (another model or object file's contents, a
    /// scene, a policy configuration, or another build without `resume_any_build`) is run again
    /// from its first trial instead of refused, and the outcome says why in its notes. What
    /// lets a reproduction rerun only the rows a new model file changes (`reproduce
    /// --rerun-changed`).
    pub rerun_changed: bool,
}

impl RunRequest {
    /// A new instance of the run's policy: the custom one, or the registry's by name.
    pub fn build_policy(&self) -> Result<Box<dyn crate::policy::Policy>> {
        match &self.custom_policy {
            Some(custom) if custom.name() != self.policy => Err(Error::Internal(format!(
                "a run of `{}` was given the custom policy `{}`",
                self.policy,
                custom.name()
            ))),
            Some(custom) => custom.build(),
            None => crate::policy::build_policy(&self.policy, &self.policy_config),
        }
    }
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
    /// Every trial, in order (the report's failures per trial).
    pub trials: Vec<TrialResult>,
    /// How many of them an earlier, interrupted invocation had finished (`--resume`).
    pub resumed: u32,
    /// One line per object file whose collision shape needed a fallback.
    pub notes: Vec<String>,
}

/// Runs the trials. Everything that can be wrong with the input (trials, policy, scene, mesh
/// folder, renderer) is found before the output folder is touched.
pub fn run(req: &RunRequest, progress: &mut dyn FnMut(Progress)) -> Result<RunOutcome> {
    let mut done = run_many(std::slice::from_ref(req), progress)?;
    done.pop()
        .ok_or_else(|| Error::Internal("a run ended without an outcome".into()))
}

/// Runs several runs at once. Every (run, trial) is one unit on the rayon pool with its own
/// policy, renderer and seed-derived pile, so a reproduction keeps every core busy to the end
/// instead of waiting on each run's last trial; units are taken largest scene first, which
/// shortens the tail, and after a failed unit nothing new starts. The calling
/// thread writes each run's trials strictly in trial order, so every file is the same on any
/// number of threads. Every run is validated before any folder is touched, and every folder is
/// prepared before any unit starts.
pub fn run_many(reqs: &[RunRequest], progress: &mut dyn FnMut(Progress)) -> Result<Vec<RunOutcome>> {
    check_runs(reqs)?.run(progress)
}

/// Checks runs' input as [`check_runs`] does (policy built, scene resolved, object and model
/// files read and hashed) without choosing a renderer or looking at their folders.
pub fn check_requests(reqs: &[RunRequest]) -> Result<()> {
    let mut hashes = FileHashes::default();
    reqs.iter().try_for_each(|r| RunPlan::new(r, &mut hashes).map(|_| ()))
}

/// Runs whose input has been checked (policies built, scenes resolved, renderer found, resumed
/// folders matched) and whose folders are not touched yet.
pub struct CheckedRuns<'a> {
    plans: Vec<RunPlan<'a>>,
    policies: Vec<Box<dyn crate::policy::Policy>>,
    done: Vec<Vec<TrialResult>>,
}

/// Checks every run; see [`run_many`].
pub fn check_runs(reqs: &[RunRequest]) -> Result<CheckedRuns<'_>> {
    let mut checked = plan_runs(reqs, true)?;
    checked.resume()?;
    Ok(checked)
}

/// Checks runs as [`check_runs`] does but neither starts a renderer nor reads their folders:
/// for `pmsgp merge`, which takes every trial from shard folders
/// ([`CheckedRuns::take_finished`]).
pub fn check_runs_to_merge(reqs: &[RunRequest]) -> Result<CheckedRuns<'_>> {
    plan_runs(reqs, false)
}

/// Every run checked, its renderer chosen when `renderer`; nothing resumed yet.
fn plan_runs(reqs: &[RunRequest], renderer: bool) -> Result<CheckedRuns<'_>> {
    let mut plans = Vec::new();
    let mut policies = Vec::new();
    // Starting a GPU device takes a while; one per choice tells every run what it will get.
    let mut renderers: Vec<(RendererChoice, RendererInfo)> = Vec::new();
    let mut hashes = FileHashes::default();
    for (i, r) in reqs.iter().enumerate() {
        if reqs[..i].iter().any(|o| o.pile.out == r.pile.out) {
            return Err(Error::Argument {
                name: "out".into(),
                message: format!("{}: two runs would write this folder", r.pile.out.display()),
            });
        }
        // Input errors (trials, policy, scene) come before the renderer, whose driver may talk.
        let (mut plan, policy) = RunPlan::new(r, &mut hashes)?;
        if !renderer {
            plans.push(plan);
            policies.push(policy);
            continue;
        }
        plan.renderer = match renderers.iter().find(|(c, _)| *c == r.renderer) {
            Some((_, info)) => info.clone(),
            None => {
                let (renderer, fallback) = choose(r.renderer)?;
                let info = RendererInfo {
                    // Every trial gets what the check got: `auto` is decided once, here.
                    choice: match (r.renderer, renderer.name()) {
                        (RendererChoice::Auto, "cpu") => RendererChoice::Cpu,
                        (RendererChoice::Auto, _) => RendererChoice::Gpu,
                        (chosen, _) => chosen,
                    },
                    name: renderer.name(),
                    device: renderer.device(),
                    fallback,
                };
                renderers.push((r.renderer, info.clone()));
                info
            }
        };
        plans.push(plan);
        policies.push(policy);
    }
    let done = plans.iter().map(|_| Vec::new()).collect();
    Ok(CheckedRuns { plans, policies, done })
}

impl CheckedRuns<'_> {
    /// The trials that interrupted runs finished (`--resume`), up to their held trials.
    fn resume(&mut self) -> Result<()> {
        self.done = self.plans.iter_mut().map(RunPlan::resumed).collect::<Result<_>>()?;
        Ok(())
    }

    /// Gives every run all its trials from elsewhere instead of running them (`pmsgp merge`):
    /// `trials(run, its run.json)` returns run `run`'s trials, all of them in order, and may
    /// record earlier builds in the run.json; `renderer` and `device` are what made them.
    pub fn take_finished(
        &mut self,
        renderer: &'static str,
        device: &str,
        mut trials: impl FnMut(usize, &mut RunJson) -> Result<Vec<TrialResult>>,
    ) -> Result<()> {
        for (i, plan) in self.plans.iter_mut().enumerate() {
            let done = trials(i, &mut plan.run_json)?;
            if !done.iter().map(|t| t.trial).eq(0..plan.req.trials) {
                return Err(Error::Internal(format!(
                    "{}: merged trials are not 0..{}",
                    plan.req.pile.out.display(),
                    plan.req.trials
                )));
            }
            plan.renderer = RendererInfo {
                choice: plan.req.renderer,
                name: renderer,
                device: device.to_string(),
                fallback: None,
            };
            self.done[i] = done;
        }
        Ok(())
    }

    /// Prepares every folder, then runs every unit; see [`run_many`].
    pub fn run(self, progress: &mut dyn FnMut(Progress)) -> Result<Vec<RunOutcome>> {
        self.run_until(progress, &std::sync::atomic::AtomicBool::new(false))
    }

    /// As [`CheckedRuns::run`], until `stop` is set (by `progress`, or another thread, on a
    /// user's interrupt): then no new trial starts, those running finish and are written, and
    /// the run ends as [`Error::Interrupted`], resumable.
    pub fn run_until(
        self,
        progress: &mut dyn FnMut(Progress),
        stop: &std::sync::atomic::AtomicBool,
    ) -> Result<Vec<RunOutcome>> {
        let CheckedRuns { plans, policies, done } = self;
        let mut writers: Vec<RunWriter> = plans
            .iter()
            .zip(policies)
            .zip(done)
            .map(|((p, policy), done)| RunWriter::open(p, policy, done))
            .collect::<Result<_>>()?;
        run_units(&plans, &mut writers, progress, stop)?;
        plans.iter().zip(writers).map(|(p, w)| w.finish(p)).collect()
    }
}
