//! `--shard K/N`: a deterministic, balanced share of a request's (run, trial) units, run into a
//! folder of its own beside a manifest (`shard.json`) that `pmsgp merge` checks and reads.
//!
//! The assignment ([`assign`]) depends on the request alone: every run's object count and
//! trials, in the request's run order. Units are taken largest pile first (then run, then
//! trial) and each goes to the shard with the least estimated work so far, ties to the lowest
//! K. A trial's work is estimated as objects² (a trial makes about one attempt per object and
//! each attempt's physics steps the whole pile): in the committed full reproduction a
//! 100-object trial took 16-28 times a 20-object one, not 5 times. A trial's seed is derived
//! from (the run's seed, the trial index) only, so it gives the same rows in any shard.

use super::{CheckedRuns, Progress, RunRequest};
use crate::error::{Error, Result};
use crate::output::{ensure_dir, write_atomic};
use crate::policy::PolicyConfig;
use crate::provenance::{sha256, Build};
use crate::render::RendererChoice;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The manifest's name in a shard's folder.
pub const MANIFEST: &str = "shard.json";

/// The rule of [`assign`], recorded in every manifest: shards dealt by another rule do not mix.
pub const ASSIGNMENT: &str = "largest pile first, to the least loaded shard by objects^2";

/// Shard `k` of `n` (0-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub k: u32,
    pub n: u32,
}

impl Shard {
    /// `K/N` as given to `--shard`.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = |why: String| Error::Argument {
            name: "shard".into(),
            message: format!("`{text}`: {why}; give K/N, shard K (from 0) of N, e.g. --shard 0/4"),
        };
        let (k, n) = text.split_once('/').ok_or_else(|| bad("not of the form K/N".into()))?;
        let number = |s: &str, what: &str| {
            s.trim()
                .parse::<u32>()
                .map_err(|_| bad(format!("{what} `{s}` is not a whole number")))
        };
        let (k, n) = (number(k, "K")?, number(n, "N")?);
        if n == 0 {
            return Err(bad("N must be at least 1".into()));
        }
        if k >= n {
            return Err(bad(format!("K must be below N (the shards are 0 to {})", n - 1)));
        }
        Ok(Shard { k, n })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.k, self.n)
    }
}

/// The request a shard is a part of, as `pmsgp merge` rebuilds it: the command and the
/// arguments that decide its runs and report (not `--out`, `--resume` or `--shard`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "command", rename_all = "kebab-case")]
pub enum ShardedRequest {
    Reproduce {
        experiments: PathBuf,
        only: Vec<usize>,
        quick: bool,
        renderer: RendererChoice,
        /// `--acc-dataset`: the merge scores Table I's networks on it.
        #[serde(default)]
        accuracy_dataset: Option<PathBuf>,
    },
    Sweep {
        scene: PathBuf,
        policies: Vec<String>,
        densities: Vec<u32>,
        trials: u32,
        seed: Option<u64>,
        policy_config: PolicyConfig,
        renderer: RendererChoice,
    },
    Experiment {
        file: PathBuf,
        trials: Option<u32>,
        seed: Option<u64>,
        renderer: RendererChoice,
    },
}

impl ShardedRequest {
    pub fn command(&self) -> &'static str {
        match self {
            ShardedRequest::Reproduce { .. } => "pmsgp reproduce",
            ShardedRequest::Sweep { .. } => "pmsgp sweep",
            ShardedRequest::Experiment { .. } => "pmsgp run --experiment",
        }
    }
}

/// SHA-256 of files the report reads besides the runs' inputs (experiment files), by path.
pub type InputFiles = BTreeMap<String, String>;

/// A run of the request as the manifest lists it: its folder below the output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ManifestRun {
    pub run: String,
    /// trials/run.json's: everything that decides the run's results.
    pub results_hash: String,
    pub trials: u32,
    pub objects: u32,
}

/// One (run, trial) unit.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Unit {
    pub run: String,
    pub trial: u32,
}

impl std::fmt::Display for Unit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} trial {}", self.run, self.trial)
    }
}

/// The renderer that made a shard's trials.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RendererUsed {
    pub name: String,
    pub device: String,
}

/// `shard.json`: which request a shard is part of, which build ran it, and its units.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardManifest {
    pub pmsgp_version: String,
    pub shard: Shard,
    /// [`request_hash`]: shards with the same value are parts of one request.
    pub request_hash: String,
    pub request: ShardedRequest,
    pub files: InputFiles,
    pub build: Build,
    pub renderer: RendererUsed,
    /// The command line as typed, for the merged report.
    pub command: String,
    /// [`ASSIGNMENT`].
    pub assignment: String,
    /// Every run of the request, in its order.
    pub runs: Vec<ManifestRun>,
    /// This shard's units, by run then trial.
    pub units: Vec<Unit>,
    /// This shard's work and the request's, in [`assign`]'s estimate (objects² per trial).
    pub estimated_cost: u64,
    pub total_estimated_cost: u64,
}

impl ShardManifest {
    /// The manifest in a shard's folder.
    pub fn read(dir: &Path) -> Result<ShardManifest> {
        let path = dir.join(MANIFEST);
        let text = std::fs::read_to_string(&path).map_err(|e| Error::Shard {
            dir: dir.to_path_buf(),
            message: format!("no readable {MANIFEST} ({e}): not a folder written with --shard K/N"),
        })?;
        serde_json::from_str(&text).map_err(|e| Error::Shard {
            dir: dir.to_path_buf(),
            message: format!(
                "{MANIFEST}: {} (written by another pmsgp, or damaged)",
                crate::error::one_line(e)
            ),
        })
    }
}

/// SHA-256 of a request, its input files and its runs (each run's results_hash and trials).
pub fn request_hash(request: &ShardedRequest, files: &InputFiles, runs: &[ManifestRun]) -> Result<String> {
    let text = serde_json::to_string(&(request, files, runs))
        .map_err(|e| Error::Internal(format!("{MANIFEST}: the request as JSON: {e}")))?;
    Ok(sha256(text.as_bytes()))
}

/// A trial's estimated work.
fn cost(objects: u32) -> u64 {
    u64::from(objects).pow(2)
}

/// Deals the units of runs given as (objects, trials) out to `n` shards (see the module's
/// documentation): for each shard, its units (run index, trial) by run then trial.
pub fn assign(runs: &[(u32, u32)], n: u32) -> Vec<Vec<(usize, u32)>> {
    let mut units: Vec<(usize, u32)> = runs
        .iter()
        .enumerate()
        .flat_map(|(i, &(_, trials))| (0..trials).map(move |t| (i, t)))
        .collect();
    units.sort_by_key(|&(i, t)| (std::cmp::Reverse(runs[i].0), i, t));
    let n = n.max(1) as usize;
    let mut load = vec![0u64; n];
    let mut shards = vec![Vec::new(); n];
    for (i, t) in units {
        let k = (0..n).min_by_key(|&k| (load[k], k)).unwrap_or(0);
        load[k] += cost(runs[i].0);
        shards[k].push((i, t));
    }
    for s in &mut shards {
        s.sort_unstable();
    }
    shards
}

impl CheckedRuns<'_> {
    /// Every run as a manifest lists it, its folder relative to `root`.
    pub fn listing(&self, root: &Path) -> Result<Vec<ManifestRun>> {
        self.plans
            .iter()
            .map(|p| {
                let out = &p.req.pile.out;
                let rel = out
                    .strip_prefix(root)
                    .map_err(|_| Error::Internal(format!("{} is not below {}", out.display(), root.display())))?;
                let parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into())
                    .collect();
                Ok(ManifestRun {
                    run: parts.join("/"),
                    results_hash: p.run_json.results_hash.clone(),
                    trials: p.req.trials,
                    objects: p.scene.spec.objects.count,
                })
            })
            .collect()
    }
}

/// (objects, trials) of listed runs, as [`assign`] takes them.
pub fn sizes(runs: &[ManifestRun]) -> Vec<(u32, u32)> {
    runs.iter().map(|r| (r.objects, r.trials)).collect()
}

/// A shard's share of a request's runs, checked, with its manifest; nothing written yet.
pub struct ShardRuns<'a> {
    runs: CheckedRuns<'a>,
    pub manifest: ShardManifest,
    root: PathBuf,
}

/// What a shard did.
#[derive(Debug)]
pub struct ShardOutcome {
    pub shard: Shard,
    pub manifest: PathBuf,
    /// Its units, and the runs they belong to.
    pub units: usize,
    pub runs: usize,
    pub trials_run: u32,
    pub trials_resumed: u32,
    /// This shard's share of the request's estimated work.
    pub share: f64,
    pub wall_s: f64,
    pub fallback: Option<String>,
    pub notes: Vec<String>,
}

/// What a shard is made of besides its runs: the request as merge rebuilds it, the files its
/// report reads, and the command line.
pub struct ShardOf {
    pub request: ShardedRequest,
    pub files: InputFiles,
    pub command: String,
}

/// Checks every run of the request (as an unsharded run does) and keeps shard `shard`'s units;
/// a run without any is left out (its folder is not written). `root` is the request's output
/// folder. Resuming, the folder must hold this very shard.
pub fn check_shard<'a>(reqs: &'a [RunRequest], root: &Path, shard: Shard, of: ShardOf) -> Result<ShardRuns<'a>> {
    let mut runs = super::plan_runs(reqs, true)?;
    let listing = runs.listing(root)?;
    let shares = assign(&sizes(&listing), shard.n);
    let cost_of = |units: &[(usize, u32)]| units.iter().map(|&(i, _)| cost(listing[i].objects)).sum::<u64>();
    let mine = &shares[shard.k as usize];
    let renderer = runs.plans.first().map_or_else(
        || RendererUsed {
            name: String::new(),
            device: String::new(),
        },
        |p| RendererUsed {
            name: p.renderer.name.into(),
            device: p.renderer.device.clone(),
        },
    );
    for p in &mut runs.plans {
        p.held.clear();
    }
    for &(i, t) in mine {
        runs.plans[i].held.push(t);
    }
    let keep: Vec<bool> = runs.plans.iter().map(|p| !p.held.is_empty()).collect();
    let mut kept = keep.iter();
    runs.plans.retain(|_| kept.next().copied().unwrap_or(false));
    let mut kept = keep.iter();
    runs.policies.retain(|_| kept.next().copied().unwrap_or(false));
    runs.done.truncate(runs.plans.len());

    let manifest = ShardManifest {
        pmsgp_version: env!("CARGO_PKG_VERSION").into(),
        shard,
        request_hash: request_hash(&of.request, &of.files, &listing)?,
        request: of.request,
        files: of.files,
        build: Build::current(),
        renderer,
        command: of.command,
        assignment: ASSIGNMENT.into(),
        units: mine
            .iter()
            .map(|&(i, t)| Unit {
                run: listing[i].run.clone(),
                trial: t,
            })
            .collect(),
        estimated_cost: cost_of(mine),
        total_estimated_cost: shares.iter().map(|s| cost_of(s)).sum(),
        runs: listing,
    };
    if reqs.iter().any(|r| r.resume) && root.join(MANIFEST).exists() {
        let was = ShardManifest::read(root)?;
        if was.shard != shard || was.request_hash != manifest.request_hash {
            return Err(Error::Shard {
                dir: root.to_path_buf(),
                message: format!(
                    "--resume: holds shard {} of request {}, this is shard {shard} of request {}; use another --out",
                    was.shard,
                    short(&was.request_hash),
                    short(&manifest.request_hash)
                ),
            });
        }
    }
    runs.resume()?;
    Ok(ShardRuns {
        runs,
        manifest,
        root: root.to_path_buf(),
    })
}

/// A hash's first 12 digits, as messages quote it.
pub fn short(hash: &str) -> &str {
    &hash[..12.min(hash.len())]
}

impl ShardRuns<'_> {
    /// Writes the manifest, then runs the shard's units into their runs' folders.
    pub fn run(self, progress: &mut dyn FnMut(Progress)) -> Result<ShardOutcome> {
        let started = Instant::now();
        ensure_dir(&self.root)?;
        let path = self.root.join(MANIFEST);
        let json =
            serde_json::to_string_pretty(&self.manifest).map_err(|e| Error::Internal(format!("{MANIFEST}: {e}")))?;
        write_atomic(&path, format!("{json}\n").as_bytes())?;
        let outcomes = self.runs.run(progress)?;
        let m = &self.manifest;
        let resumed: u32 = outcomes.iter().map(|o| o.resumed).sum();
        Ok(ShardOutcome {
            shard: m.shard,
            manifest: path,
            units: m.units.len(),
            runs: outcomes.len(),
            trials_run: m.units.len() as u32 - resumed,
            trials_resumed: resumed,
            share: m.estimated_cost as f64 / m.total_estimated_cost.max(1) as f64,
            wall_s: started.elapsed().as_secs_f64(),
            fallback: outcomes.iter().find_map(|o| o.fallback.clone()),
            notes: outcomes.into_iter().flat_map(|o| o.notes).collect(),
        })
    }
}

/// An unsharded run into `root`: a shard's manifest there would claim the folder for a merge,
/// so it goes; resuming a shard's folder without `--shard` is refused (it holds some trials).
pub fn unsharded(root: &Path, resume: bool) -> Result<()> {
    let path = root.join(MANIFEST);
    if !path.exists() {
        return Ok(());
    }
    if resume {
        let was = ShardManifest::read(root)?;
        return Err(Error::Shard {
            dir: root.to_path_buf(),
            message: format!(
                "--resume: holds shard {}; carry it on with --shard {}, or merge the shards with pmsgp merge",
                was.shard, was.shard
            ),
        });
    }
    std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_flags_are_k_of_n_from_zero_and_name_the_flag_otherwise() {
        assert_eq!(Shard::parse("0/1").unwrap(), Shard { k: 0, n: 1 });
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { k: 2, n: 3 });
        for bad in ["3/2", "2/2", "x", "0/0", "1", "-1/2", "1/x", "/", ""] {
            let e = Shard::parse(bad).unwrap_err().to_string();
            assert!(
                e.starts_with("shard: ") && e.contains(&format!("`{bad}`")),
                "{bad}: {e}"
            );
        }
    }

    fn every_unit_once(shares: &[Vec<(usize, u32)>], runs: &[(u32, u32)]) {
        let mut all: Vec<(usize, u32)> = shares.iter().flatten().copied().collect();
        all.sort_unstable();
        let want: Vec<(usize, u32)> = runs
            .iter()
            .enumerate()
            .flat_map(|(i, &(_, t))| (0..t).map(move |t| (i, t)))
            .collect();
        assert_eq!(all, want);
    }

    #[test]
    fn the_assignment_holds_every_unit_once_and_balances_the_estimated_work() {
        // The quick reproduction's shape: piles of 4, 10 and 20 objects, 2 trials a row.
        let runs: Vec<(u32, u32)> = [4, 4, 4, 10, 10, 10, 10, 4, 4, 20, 20, 20, 20]
            .iter()
            .map(|&n| (n, 2))
            .collect();
        for n in 1..=8 {
            let shares = assign(&runs, n);
            assert_eq!(shares.len(), n as usize);
            every_unit_once(&shares, &runs);
            let loads: Vec<u64> = shares
                .iter()
                .map(|s| s.iter().map(|&(i, _)| cost(runs[i].0)).sum())
                .collect();
            let (lo, hi) = (loads.iter().min().unwrap(), loads.iter().max().unwrap());
            // Greedy largest-first is within the largest unit of the least loaded shard.
            assert!(hi - lo <= cost(20), "{n} shards: {loads:?}");
        }
        assert_eq!(assign(&runs, 3), assign(&runs, 3), "depends on the request only");
    }

    #[test]
    fn more_shards_than_units_leaves_some_empty_and_the_big_piles_spread_first() {
        let runs = [(2, 1), (100, 2)];
        let shares = assign(&runs, 4);
        every_unit_once(&shares, &runs);
        assert_eq!(shares[0], vec![(1, 0)]);
        assert_eq!(shares[1], vec![(1, 1)]);
        assert_eq!(shares[2], vec![(0, 0)]);
        assert!(shares[3].is_empty());
    }
}
