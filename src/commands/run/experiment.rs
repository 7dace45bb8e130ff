//! An experiment file as runs: its scenes x its policy rows, overrides applied, rows whose model
//! files are missing skipped.

use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::pile::PileRequest;
use crate::render::RendererChoice;
use std::path::{Path, PathBuf};

use super::{check_runs, check_shard, unsharded, Progress, RunOutcome, RunRequest};
use super::{Shard, ShardOf, ShardOutcome, ShardedRequest};

/// How an experiment is run: overrides of its trials and seed, a quick run, the renderer.
#[derive(Debug, Clone, Default)]
pub struct ExperimentOptions {
    /// Overrides the experiment's trials (a quick run's default: [`QUICK_TRIALS`]).
    pub trials: Option<u32>,
    pub seed: Option<u64>,
    /// A quick run: each scene at [`quick_objects`] objects and [`QUICK_TRIALS`] trials.
    pub quick: bool,
    pub renderer: RendererChoice,
    pub resume: bool,
    /// With `resume`: carry on runs made by another build (recorded).
    pub resume_any_build: bool,
    /// With `resume`: run again the runs whose folder holds another run (`RunRequest::rerun_changed`).
    pub rerun_changed: bool,
    /// Where imported meshes' decompositions are kept.
    pub cache: crate::catalog::store::MeshStore,
}

/// A quick run's trials per row.
pub const QUICK_TRIALS: u32 = 2;

/// A quick run's object count for a scene of `count` objects: a fifth, at least 4, so that
/// the five tables' relative clutter survives (20 -> 4, 50 -> 10, 100 -> 20).
pub fn quick_objects(count: u32) -> u32 {
    (count / 5).max(4)
}

/// One run of an experiment: the scene and row it stands for, and the request.
#[derive(Debug, Clone)]
pub struct PlannedRun {
    pub scene: String,
    /// Index into the experiment's entries.
    pub entry: usize,
    pub request: RunRequest,
}

/// An experiment as runs, checked but not started: nothing is written yet.
#[derive(Debug)]
pub struct ExperimentPlan {
    pub runs: Vec<PlannedRun>,
    /// Trials per row, overrides applied.
    pub trials: u32,
    /// (row id, the missing files), one per skipped row.
    pub skipped: Vec<(String, Vec<PathBuf>)>,
    out: PathBuf,
    text: Vec<u8>,
}

/// What an experiment did: the runs, and the rows skipped for want of their model files.
#[derive(Debug)]
pub struct ExperimentOutcome {
    pub runs: Vec<RunOutcome>,
    /// (row id, the missing files), one per skipped row.
    pub skipped: Vec<(String, Vec<PathBuf>)>,
}

/// Every scene of an experiment with every policy row, into `out/<scene>/<id>/`. A row whose
/// model files do not exist is skipped and reported (a table says so rather than run another
/// detector in its place). Nothing is built or written here: [`check_runs`] builds every run's
/// policy (model files loaded) before anything is written, so a bad row fails the whole
/// experiment up front.
pub fn plan_experiment(
    exp: &crate::experiment::Experiment,
    out: &Path,
    opts: &ExperimentOptions,
) -> Result<ExperimentPlan> {
    let trials = opts.trials.unwrap_or(if opts.quick {
        QUICK_TRIALS.min(exp.trials)
    } else {
        exp.trials
    });
    let mut skipped = Vec::new();
    let mut rows = Vec::new();
    for (i, e) in exp.entries.iter().enumerate() {
        let missing = e.missing_models();
        if missing.is_empty() {
            rows.push(i);
        } else {
            skipped.push((e.id.clone(), missing.into_iter().map(Path::to_path_buf).collect()));
        }
    }
    let text = std::fs::read(&exp.file).map_err(|e| Error::io(&exp.file, e))?;
    if opts.resume {
        if let Ok(previous) = std::fs::read(out.join("experiment.toml")) {
            if !same_experiment(&previous, &text) {
                return Err(Error::Argument {
                    name: "resume".into(),
                    message: format!("{}: holds another experiment; use another `out=`", out.display()),
                });
            }
        }
    }
    let mut runs = Vec::new();
    for scene in &exp.scenes {
        let count = scene.spec.objects.count;
        for &i in &rows {
            let e = &exp.entries[i];
            runs.push(PlannedRun {
                scene: scene.name.clone(),
                entry: i,
                request: RunRequest {
                    pile: PileRequest {
                        scene: scene.file.clone(),
                        seed: opts.seed.or(exp.seed),
                        objects: if opts.quick {
                            Some(quick_objects(count))
                        } else {
                            exp.objects
                        },
                        mesh_dir: None,
                        out: out.join(&scene.name).join(&e.id),
                        cache: opts.cache.clone(),
                    },
                    policy: e.policy.clone(),
                    policy_config: e.config.clone(),
                    custom_policy: None,
                    trials,
                    renderer: opts.renderer,
                    debug_dir: None,
                    resume: opts.resume,
                    resume_any_build: opts.resume_any_build,
                    rerun_changed: opts.rerun_changed,
                },
            });
        }
    }
    Ok(ExperimentPlan {
        runs,
        trials,
        skipped,
        out: out.to_path_buf(),
        text,
    })
}

/// Whether two experiment files plan the same trials and report them alike: equal, or equal but
/// for their top-level `note` (Markdown printed under the table, read by nothing that runs), so
/// that a reworded note does not make a finished reproduction another experiment's.
fn same_experiment(a: &[u8], b: &[u8]) -> bool {
    if a == b {
        return true;
    }
    let without_note = |bytes: &[u8]| -> Option<toml::Table> {
        let mut t: toml::Table = std::str::from_utf8(bytes).ok()?.parse().ok()?;
        t.remove("note");
        Some(t)
    };
    matches!((without_note(a), without_note(b)), (Some(x), Some(y)) if x == y)
}

impl ExperimentPlan {
    /// SHA-256 of the experiment file as planned (its labels and figures go into reports).
    pub fn text_sha256(&self) -> String {
        crate::provenance::sha256(&self.text)
    }

    /// Copies the experiment file to `out/experiment.toml`, beside its runs.
    pub fn write_experiment_file(&self) -> Result<()> {
        ensure_dir(&self.out)?;
        write_atomic(&self.out.join("experiment.toml"), &self.text)
    }
}

/// Plans and runs an experiment (all its runs at once, see [`run_many`]).
pub fn run_experiment(
    exp: &crate::experiment::Experiment,
    out: &Path,
    opts: &ExperimentOptions,
    progress: &mut dyn FnMut(Progress),
) -> Result<ExperimentOutcome> {
    let plan = plan_experiment(exp, out, opts)?;
    let requests: Vec<RunRequest> = plan.runs.iter().map(|r| r.request.clone()).collect();
    // Every run is checked before the experiment file marks the folder as this experiment's.
    let checked = check_runs(&requests)?;
    unsharded(out, opts.resume)?;
    plan.write_experiment_file()?;
    let runs = checked.run(progress)?;
    Ok(ExperimentOutcome {
        runs,
        skipped: plan.skipped,
    })
}

/// Plans an experiment and runs shard `shard` of its units into `out` (see
/// [`check_shard`]); `command` is the command line, for the merged report.
pub fn run_experiment_shard(
    exp: &crate::experiment::Experiment,
    out: &Path,
    opts: &ExperimentOptions,
    shard: Shard,
    command: String,
    progress: &mut dyn FnMut(Progress),
) -> Result<ShardOutcome> {
    let plan = plan_experiment(exp, out, opts)?;
    let requests: Vec<RunRequest> = plan.runs.iter().map(|r| r.request.clone()).collect();
    let of = ShardOf {
        request: ShardedRequest::Experiment {
            file: exp.file.clone(),
            trials: opts.trials,
            seed: opts.seed,
            renderer: opts.renderer,
        },
        files: [(exp.file.display().to_string(), plan.text_sha256())].into(),
        command,
    };
    let runs = check_shard(&requests, out, shard, of)?;
    plan.write_experiment_file()?;
    runs.run(progress)
}

#[cfg(test)]
mod tests {
    use super::same_experiment;

    #[test]
    fn a_reworded_note_or_comment_is_the_same_experiment_and_anything_else_is_not() {
        let base = "name = \"t\"\nnote = \"old words\"\ntrials = 5\n\n[[policies]]\nid = \"a\"\nlabel = \"A\"\n";
        let same = [
            base.replace("old words", "new words"),
            base.replace("note = \"old words\"\n", ""),
            format!("# a comment\n{base}"),
        ];
        for b in &same {
            assert!(same_experiment(base.as_bytes(), b.as_bytes()), "{b}");
        }
        let other = [
            base.replace("trials = 5", "trials = 4"),
            base.replace("label = \"A\"", "label = \"B\""),
            "not toml = = =".to_string(),
        ];
        for b in &other {
            assert!(!same_experiment(base.as_bytes(), b.as_bytes()), "{b}");
        }
    }
}
