//! `pmsgp merge`: the folders of `--shard K/N` runs made into what one run of the request would
//! have written (every run's files, and the reproduction's tables and plots or the sweep's
//! csv and svg), by the commands' own writers.
//!
//! Before anything is written it checks, from the manifests: one request, one build (this
//! one, unless `--any-build`), one N and every K exactly once; then it plans the request again
//! (so it runs where the shards ran, with the same experiment, scene and model files) and
//! checks that the inputs still hash as the shards recorded, that each shard holds the units
//! the assignment gives it, and it reads every unit's trial. Then the runs are written as a
//! resumed run writes its finished trials.

use super::reproduce::{self, Made, ReproduceOutcome, ReproduceRequest};
use super::run::resume::{resumed, ResumeRules};
use super::run::{
    assign, check_runs_to_merge, plan_experiment, request_hash, short, sizes, unsharded, CheckedRuns,
    ExperimentOptions, ExperimentOutcome, InputFiles, ManifestRun, RendererUsed, RunRequest, ShardManifest,
    ShardedRequest, Unit, ASSIGNMENT, MANIFEST,
};
use super::sweep::{self, SweepOutcome, SweepRequest};
use crate::error::{Error, Result};
use crate::output::write_atomic;
use crate::provenance::Build;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

#[derive(Debug, Clone)]
pub struct MergeRequest {
    /// The shards' output folders, every K of N once.
    pub shards: Vec<PathBuf>,
    /// Merge shards made by other builds than this one (recorded as earlier builds).
    pub any_build: bool,
    pub out: PathBuf,
    /// The command line as typed, for the report's header.
    pub command: String,
    /// Where imported meshes' decompositions are kept.
    pub cache: crate::catalog::store::MeshStore,
}

/// What the merged request wrote, as its own command would report it.
#[derive(Debug)]
pub enum Merged {
    Reproduce(ReproduceOutcome),
    Sweep(SweepOutcome),
    Experiment(ExperimentOutcome),
}

#[derive(Debug)]
pub struct MergeOutcome {
    pub shards: u32,
    pub units: usize,
    pub merged: Merged,
}

/// One shard given to merge.
struct Given {
    dir: PathBuf,
    manifest: ShardManifest,
}

pub fn run(req: &MergeRequest) -> Result<MergeOutcome> {
    let started = Instant::now();
    let shards = read_shards(req)?;
    let first = &shards[0].manifest;
    let n = first.shard.n;
    let units = shards.iter().map(|s| s.manifest.units.len()).sum();
    let made = Made::Merged {
        shards: n,
        command: &first.command,
    };
    let merged = match first.request.clone() {
        ShardedRequest::Reproduce {
            experiments,
            only,
            quick,
            renderer,
            accuracy_dataset,
        } => {
            let r = ReproduceRequest {
                experiments,
                only,
                quick,
                resume: false,
                resume_any_build: false,
                rerun_changed: false,
                renderer,
                out: req.out.clone(),
                command: req.command.clone(),
                accuracy_dataset,
                cache: req.cache.clone(),
            };
            let planned = reproduce::plan(&r)?;
            let checked = from_shards(&planned.requests, &shards, &planned.files(), req)?;
            planned.write_setup(&r)?;
            let outcomes = checked.run(&mut |_| {})?;
            Merged::Reproduce(planned.report(&r, outcomes, started, made)?)
        }
        ShardedRequest::Sweep {
            scene,
            policies,
            densities,
            trials,
            seed,
            policy_config,
            renderer,
        } => {
            let r = SweepRequest {
                scene,
                policies,
                densities,
                trials,
                seed,
                policy_config,
                renderer,
                resume: false,
                resume_any_build: false,
                out: req.out.clone(),
                cache: req.cache.clone(),
            };
            let plan = sweep::plan(&r)?;
            let checked = from_shards(&plan.requests, &shards, &InputFiles::new(), req)?;
            let outcomes = checked.run(&mut |_| {})?;
            Merged::Sweep(plan.report(&r, &outcomes)?)
        }
        ShardedRequest::Experiment {
            file,
            trials,
            seed,
            renderer,
        } => {
            let exp = crate::experiment::Experiment::load(&file)?;
            let opts = ExperimentOptions {
                trials,
                seed,
                quick: false,
                renderer,
                resume: false,
                resume_any_build: false,
                rerun_changed: false,
                cache: req.cache.clone(),
            };
            let plan = plan_experiment(&exp, &req.out, &opts)?;
            let requests: Vec<RunRequest> = plan.runs.iter().map(|r| r.request.clone()).collect();
            let files = [(exp.file.display().to_string(), plan.text_sha256())].into();
            let checked = from_shards(&requests, &shards, &files, req)?;
            plan.write_experiment_file()?;
            let runs = checked.run(&mut |_| {})?;
            Merged::Experiment(ExperimentOutcome {
                runs,
                skipped: plan.skipped,
            })
        }
    };
    write_merge_json(req, &shards)?;
    Ok(MergeOutcome {
        shards: n,
        units,
        merged,
    })
}

/// The manifests, checked against each other and this build: nothing else is read yet.
fn read_shards(req: &MergeRequest) -> Result<Vec<Given>> {
    let out = std::fs::canonicalize(&req.out).ok();
    let mut shards = Vec::new();
    for dir in &req.shards {
        if out.is_some() && std::fs::canonicalize(dir).ok() == out {
            return Err(Error::Argument {
                name: "out".into(),
                message: format!("{}: is one of the shards; merge into another folder", req.out.display()),
            });
        }
        shards.push(Given {
            dir: dir.clone(),
            manifest: ShardManifest::read(dir)?,
        });
    }
    let Some(first) = shards.first() else {
        return Err(Error::Argument {
            name: "merge".into(),
            message: "no shard folder given".into(),
        });
    };
    let (d0, m0) = (&first.dir, &first.manifest);
    let here = Build::current();
    for Given { dir, manifest: m } in &shards {
        let bad = |message: String| Error::Shard {
            dir: dir.clone(),
            message,
        };
        if m.assignment != ASSIGNMENT {
            return Err(bad(format!(
                "its units were dealt by another rule (`{}`); merge it with the pmsgp that made it",
                m.assignment
            )));
        }
        if m.request != m0.request {
            return Err(bad(format!(
                "a shard of another request than {}: {}",
                d0.display(),
                request_difference(m, m0)
            )));
        }
        if m.shard.n != m0.shard.n {
            return Err(bad(format!(
                "shard {} of {} shards, but {} is shard {}: all must be of one N",
                m.shard,
                m.shard.n,
                d0.display(),
                m0.shard
            )));
        }
        if !req.any_build {
            if m.build != m0.build {
                return Err(bad(format!(
                    "made by {}, {} by {}; pass --any-build to merge anyway (recorded)",
                    m.build,
                    d0.display(),
                    m0.build
                )));
            }
            if m.build != here {
                return Err(bad(format!(
                    "made by {}, this is {}; pass --any-build to merge anyway (recorded in summary.json's earlier_builds)",
                    m.build, here
                )));
            }
        }
    }
    // Every K once. The manifests' own run list gives the units of a missing shard, to name one.
    let shares = assign(&sizes(&m0.runs), m0.shard.n);
    let example = |k: u32| {
        shares[k as usize]
            .first()
            .map_or(String::from("(it holds no unit)"), |&(i, t)| {
                format!(
                    "{} is in none of the folders",
                    Unit {
                        run: m0.runs[i].run.clone(),
                        trial: t
                    }
                )
            })
    };
    for (i, a) in shards.iter().enumerate() {
        if let Some(b) = shards[..i].iter().find(|b| b.manifest.shard.k == a.manifest.shard.k) {
            let twice = a
                .manifest
                .units
                .first()
                .map_or(String::new(), |u| format!(": {u} is in both"));
            return Err(Error::Shard {
                dir: a.dir.clone(),
                message: format!(
                    "shard {} is given twice, here and in {}{twice}",
                    a.manifest.shard,
                    b.dir.display()
                ),
            });
        }
    }
    for k in 0..m0.shard.n {
        if !shards.iter().any(|s| s.manifest.shard.k == k) {
            return Err(Error::Argument {
                name: "merge".into(),
                message: format!(
                    "shard {k}/{} is missing: {}; give its folder too",
                    m0.shard.n,
                    example(k)
                ),
            });
        }
    }
    Ok(shards)
}

/// The first argument two shards' requests differ in, in words.
fn request_difference(a: &ShardManifest, b: &ShardManifest) -> String {
    if a.request.command() != b.request.command() {
        return format!(
            "this is of `{}`, that of `{}`",
            a.request.command(),
            b.request.command()
        );
    }
    let (va, vb) = (
        serde_json::to_value(&a.request).unwrap_or_default(),
        serde_json::to_value(&b.request).unwrap_or_default(),
    );
    if let (Some(oa), Some(ob)) = (va.as_object(), vb.as_object()) {
        for (key, x) in oa {
            let y = ob.get(key).cloned().unwrap_or_default();
            if *x != y {
                return format!("its {key} is {x}, that one's {y}");
            }
        }
    }
    "the arguments differ".into()
}

/// The request's runs checked again and given their trials from the shards (see [`gather`]);
/// only then may the output folder be written.
fn from_shards<'a>(
    requests: &'a [RunRequest],
    shards: &[Given],
    files: &InputFiles,
    req: &MergeRequest,
) -> Result<CheckedRuns<'a>> {
    let mut checked = check_runs_to_merge(requests)?;
    gather(&mut checked, shards, files, req)?;
    unsharded(&req.out, false)?;
    Ok(checked)
}

/// Checks the re-planned request against the shards (same inputs, the units the assignment
/// gives each) and gives every run its trials from the shards' folders.
fn gather(checked: &mut CheckedRuns, shards: &[Given], files: &InputFiles, req: &MergeRequest) -> Result<()> {
    let listing = checked.listing(&req.out)?;
    let m0 = &shards[0].manifest;
    let hash = request_hash(&m0.request, files, &listing)?;
    for Given { dir, manifest: m } in shards {
        if m.request_hash != hash {
            return Err(Error::Shard {
                dir: dir.clone(),
                message: format!(
                    "the request's inputs changed since this shard ran ({}): request {} then, {} now",
                    changed_input(m, files, &listing),
                    short(&m.request_hash),
                    short(&hash)
                ),
            });
        }
    }
    let shares = assign(&sizes(&listing), m0.shard.n);
    for Given { dir, manifest: m } in shards {
        let want: Vec<Unit> = shares[m.shard.k as usize]
            .iter()
            .map(|&(i, t)| Unit {
                run: listing[i].run.clone(),
                trial: t,
            })
            .collect();
        if let Some(u) = m.units.iter().find(|u| !want.contains(u)) {
            return Err(Error::Shard {
                dir: dir.clone(),
                message: format!(
                    "{MANIFEST} lists {u}, which the assignment does not give shard {}",
                    m.shard
                ),
            });
        }
        if let Some(u) = want.iter().find(|u| !m.units.contains(u)) {
            return Err(Error::Shard {
                dir: dir.clone(),
                message: format!("{MANIFEST} lacks {u}, which the assignment gives shard {}", m.shard),
            });
        }
    }
    let (renderer, device) = renderer_of(shards);
    checked.take_finished(renderer, &device, |i, run_json| {
        let run = &listing[i].run;
        let mut trials = Vec::new();
        let mut builds: Vec<Build> = Vec::new();
        for Given { dir, manifest: m } in shards {
            let held: Vec<u32> = m.units.iter().filter(|u| &u.run == run).map(|u| u.trial).collect();
            if held.is_empty() {
                continue;
            }
            let mut this = run_json.clone();
            let rules = ResumeRules {
                trials: &held,
                any_build: req.any_build,
                merging: true,
            };
            let got = resumed(&dir.join(run).join("trials"), &mut this, rules)?;
            if let Some(&t) = held.get(got.len()) {
                return Err(Error::Shard {
                    dir: dir.clone(),
                    message: format!(
                        "{} is missing (no readable {run}/trials/trial-{t:03}.json): the shard did not finish; carry it on with its command and --resume",
                        Unit { run: run.clone(), trial: t }
                    ),
                });
            }
            for b in this.earlier_builds {
                if !builds.contains(&b) {
                    builds.push(b);
                }
            }
            trials.extend(got);
        }
        trials.sort_by_key(|t| t.trial);
        run_json.earlier_builds = builds;
        Ok(trials)
    })
}

/// What differs between a shard's recorded inputs and the request's now, in words.
fn changed_input(m: &ShardManifest, files: &InputFiles, runs: &[ManifestRun]) -> String {
    for (path, hash) in files {
        match m.files.get(path) {
            Some(h) if h == hash => {}
            Some(h) => return format!("{path} has sha256 {} now, {} then", short(hash), short(h)),
            None => return format!("{path} is new"),
        }
    }
    if m.runs.len() != runs.len() {
        return format!("{} runs now, {} then", runs.len(), m.runs.len());
    }
    for (now, then) in runs.iter().zip(&m.runs) {
        if now != then {
            return format!(
                "run {}: results_hash {} now, {} then (its scene, policy or model files)",
                now.run,
                short(&now.results_hash),
                short(&then.results_hash)
            );
        }
    }
    "the files differ".into()
}

/// The renderer the shards used: one name, or `mixed`; their devices, each once.
fn renderer_of(shards: &[Given]) -> (&'static str, String) {
    let mut names = Vec::new();
    let mut devices = Vec::new();
    for s in shards.iter().filter(|s| !s.manifest.renderer.name.is_empty()) {
        let r = &s.manifest.renderer;
        if !names.contains(&r.name.as_str()) {
            names.push(r.name.as_str());
        }
        if !devices.contains(&r.device.as_str()) {
            devices.push(r.device.as_str());
        }
    }
    let name = match names.as_slice() {
        ["gpu"] => "gpu",
        ["cpu"] => "cpu",
        _ => "mixed",
    };
    (name, devices.join("; "))
}

/// `merge.json`: which shards went into the folder.
fn write_merge_json(req: &MergeRequest, shards: &[Given]) -> Result<()> {
    #[derive(Serialize)]
    struct MergeJson<'a> {
        pmsgp_version: &'static str,
        command: &'a str,
        build: Build,
        request_hash: &'a str,
        shards: Vec<MergedShard<'a>>,
    }
    #[derive(Serialize)]
    struct MergedShard<'a> {
        dir: &'a Path,
        shard: String,
        build: &'a Build,
        renderer: &'a RendererUsed,
        units: usize,
    }
    let json = MergeJson {
        pmsgp_version: env!("CARGO_PKG_VERSION"),
        command: &req.command,
        build: Build::current(),
        request_hash: &shards[0].manifest.request_hash,
        shards: shards
            .iter()
            .map(|s| MergedShard {
                dir: &s.dir,
                shard: s.manifest.shard.to_string(),
                build: &s.manifest.build,
                renderer: &s.manifest.renderer,
                units: s.manifest.units.len(),
            })
            .collect(),
    };
    let text = serde_json::to_string_pretty(&json).map_err(|e| Error::Internal(format!("merge.json: {e}")))?;
    write_atomic(&req.out.join("merge.json"), format!("{text}\n").as_bytes())
}
