//! What the units of a run share, checked before anything is written, and one trial as a unit.

use super::resume::{changed, resumed, ResumeRules, RunIdentity, RunJson};
use crate::catalog::source_for;
use crate::error::{Error, Result};
use crate::provenance::FileHashes;
use crate::render::{choose, RendererChoice};
use crate::trial::{run_trial, AttemptRow, Clearing, ProtocolSpec, TrialResult};
use serde::Serialize;
use std::collections::BTreeMap;

use super::RunRequest;

pub(super) fn json_text(v: &impl Serialize) -> Result<String> {
    serde_json::to_string(v).map_err(|e| Error::Internal(format!("run.json: {e}")))
}

/// What the units of a run share: the request, the resolved scene and its object source.
pub(super) struct RunPlan<'a> {
    pub(super) req: &'a RunRequest,
    pub(super) scene: crate::scene::Scene,
    pub(super) source: Box<dyn crate::catalog::ObjectSource>,
    pub(super) protocol: ProtocolSpec,
    pub(super) resolved: String,
    /// What decides the results and the build, as trials/run.json records them; a resumed run
    /// must match.
    pub(super) run_json: RunJson,
    pub(super) renderer: RendererInfo,
    /// The trials this invocation holds, in order: all of them, or a shard's (`--shard`).
    pub(super) held: Vec<u32>,
    /// Why the folder's earlier run is not this one, when `rerun_changed` runs it again (its
    /// trials are then cleared before the first is written).
    pub(super) rerun: Option<String>,
}

/// What a run reports of its renderer: the name, the device, and a fallback note.
#[derive(Debug, Clone)]
pub(super) struct RendererInfo {
    pub(super) choice: RendererChoice,
    pub(super) name: &'static str,
    pub(super) device: String,
    pub(super) fallback: Option<String>,
}

impl<'a> RunPlan<'a> {
    /// Everything but the renderer, which [`check_runs`] fills in.
    pub(super) fn new(req: &'a RunRequest, hashes: &mut FileHashes) -> Result<(Self, Box<dyn crate::policy::Policy>)> {
        if req.trials == 0 {
            return Err(Error::Argument {
                name: "trials".into(),
                message: "0 trials: give at least 1".into(),
            });
        }
        let policy = req.build_policy()?;
        let scene = req.pile.resolve()?;
        let source = source_for(&scene, &req.pile.cache)?;
        let resolved = scene.resolved_toml()?;
        let protocol = ProtocolSpec::default();
        let mut models = BTreeMap::new();
        let m = &req.policy_config.models;
        for path in [&m.sam_encoder, &m.sam_decoder, &m.detector_model]
            .into_iter()
            .flatten()
        {
            models.insert(path.display().to_string(), hashes.sha256(path)?);
        }
        let identity = RunIdentity {
            scene: resolved.clone(),
            policy: req.policy.clone(),
            config: json_text(&req.policy_config)?,
            gripper: json_text(&scene.spec.gripper)?,
            protocol: json_text(&protocol)?,
            models,
            objects: source.inputs(),
        };
        let plan = RunPlan {
            req,
            scene,
            source,
            protocol,
            resolved,
            run_json: RunJson::new(identity),
            renderer: RendererInfo {
                choice: req.renderer,
                name: "",
                device: String::new(),
                fallback: None,
            },
            held: (0..req.trials).collect(),
            rerun: None,
        };
        Ok((plan, policy))
    }

    /// The trials an interrupted run already finished, when resuming (and the builds that made
    /// them, into `run_json`).
    pub(super) fn resumed(&mut self) -> Result<Vec<TrialResult>> {
        if self.req.resume {
            let state = self.req.pile.out.join("trials");
            if self.req.rerun_changed {
                if let Some(why) = changed(&state, &self.run_json, self.req.resume_any_build) {
                    self.rerun = Some(why);
                    return Ok(Vec::new());
                }
            }
            let rules = ResumeRules {
                trials: &self.held,
                any_build: self.req.resume_any_build,
                merging: false,
            };
            resumed(&state, &mut self.run_json, rules)
        } else {
            Ok(Vec::new())
        }
    }

    /// Whether this invocation holds only some of the run's trials (a shard).
    pub(super) fn partial(&self) -> bool {
        self.held.len() != self.req.trials as usize
    }

    /// The error of trial `trial`'s unit, which panicked.
    pub(super) fn panicked(&self, trial: u32, p: crate::guard::Panic) -> Error {
        Error::TrialPanicked {
            run: self.title(),
            trial,
            seed: crate::trial::trial_seed(self.scene.spec.seed, trial),
            message: p.to_string(),
        }
    }

    /// The run as errors name it.
    fn title(&self) -> String {
        format!(
            "{} on {} ({})",
            self.req.policy,
            self.scene.name,
            self.req.pile.out.display()
        )
    }

    /// One trial, as one unit of work: its own policy and renderer. A policy's own error
    /// ([`Error::PolicyRaised`]) comes back naming the run and the trial.
    pub(super) fn trial(&self, trial: u32, sent: &mut dyn FnMut(&AttemptRow)) -> Result<TrialResult> {
        self.clear_trial(trial, sent).map_err(|e| match e {
            Error::PolicyRaised { message, .. } => Error::TrialRaised {
                run: self.title(),
                trial,
                seed: crate::trial::trial_seed(self.scene.spec.seed, trial),
                message,
            },
            e => e,
        })
    }

    fn clear_trial(&self, trial: u32, sent: &mut dyn FnMut(&AttemptRow)) -> Result<TrialResult> {
        let req = self.req;
        let mut policy = req.build_policy()?;
        policy.set_debug(req.debug_dir.is_some());
        let (mut renderer, _) = choose(self.renderer.choice)?;
        let mut with = Clearing {
            side_view: req.debug_dir.is_some(),
            protocol: &self.protocol,
            renderer: renderer.as_mut(),
            policy: policy.as_mut(),
        };
        run_trial(&self.scene, self.source.as_ref(), trial, &mut with, &mut |row| {
            if let (Some(dir), Some(img)) = (&req.debug_dir, &row.record.debug_image) {
                let path = dir.join(format!("trial{:02}-attempt{:03}.png", row.trial, row.attempt));
                crate::output::encode_png(&path, img.clone())?;
            }
            if let (Some(dir), Some(img)) = (&req.debug_dir, &row.record.side_view) {
                let path = dir.join(format!("trial{:02}-attempt{:03}-jaws.png", row.trial, row.attempt));
                crate::output::encode_png(&path, img.clone())?;
            }
            sent(row);
            Ok(())
        })
    }
}
