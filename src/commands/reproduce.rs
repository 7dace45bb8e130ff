//! `pmsgp reproduce`: the paper's Tables I-V from the committed experiment files, all their runs
//! at once on the rayon pool, then the report: tables.md (each table shaped like the paper's,
//! with intervals, the paper's figures, Fisher tests against PMSGP and failures by cause),
//! tables.csv (tidy, a row per table, scene, policy and trial), and SVG figures in plots/.
//!
//! ```text
//! DIR/reproduce.json            what was asked and resolved (tables, quick, trials, objects)
//! DIR/tables.md, DIR/tables.csv
//! DIR/plots/table-N[-scene]-failures.svg, ...-gsr.svg
//! DIR/table-N/experiment.toml   the experiment file as run
//! DIR/table-N/accuracy.json     the Acc of each row's detector (an experiment with [accuracy])
//! DIR/table-N/<scene>/<id>/     attempts.csv, trials.csv, summary.json, scene.toml, trials/
//! ```

use super::accuracy::{experiment_accuracy, AccuracyOutcome};
use super::run::{
    check_runs, check_shard, plan_experiment, unsharded, ExperimentOptions, ExperimentPlan, InputFiles, Progress,
    RunOutcome, RunRequest, Shard, ShardOf, ShardOutcome, ShardedRequest, QUICK_TRIALS,
};
use crate::detect::card::training_note;
use crate::error::{Error, Result};
use crate::experiment::{AccuracySource, Experiment};
use crate::output::{ensure_dir, write_atomic};
use crate::render::RendererChoice;
use crate::report::effects::{effects_markdown, Effect};
use crate::report::ordering::orderings_markdown;
use crate::report::plot::{self, FailureSeries, GsrBar};
use crate::report::{markdown_table, RowResult, TableRow};
use crate::trial::metrics::{Metrics, CAUSES};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The paper's tables, in order; table N is `experiments/table-N.toml`.
pub const TABLES: [&str; 5] = ["I", "II", "III", "IV", "V"];

#[derive(Debug, Clone)]
pub struct ReproduceRequest {
    /// The folder holding table-1.toml ... table-5.toml.
    pub experiments: PathBuf,
    /// Table numbers (1-5) to run; all when empty.
    pub only: Vec<usize>,
    pub quick: bool,
    pub resume: bool,
    /// With `resume`: carry on runs made by another build (recorded).
    pub resume_any_build: bool,
    /// With `resume`: rows whose inputs changed (a model file's contents, above all) are run
    /// again, the others kept (`RunRequest::rerun_changed`).
    pub rerun_changed: bool,
    pub renderer: RendererChoice,
    pub out: PathBuf,
    /// The command line as typed, for the report's header.
    pub command: String,
    /// Scores the detector models on this dataset instead of the one an experiment's
    /// `[accuracy]` names (same split); experiments without `[accuracy]` are not scored.
    pub accuracy_dataset: Option<PathBuf>,
    /// Where imported meshes' decompositions are kept.
    pub cache: crate::catalog::store::MeshStore,
}

impl ReproduceRequest {
    /// What a shard's manifest records of the request.
    pub fn sharded(&self) -> ShardedRequest {
        ShardedRequest::Reproduce {
            experiments: self.experiments.clone(),
            only: self.only.clone(),
            quick: self.quick,
            renderer: self.renderer,
            accuracy_dataset: self.accuracy_dataset.clone(),
        }
    }
}

/// `--only I,III` (or `1,3`): table numbers, 1-based, in the paper's order without repeats.
pub fn parse_only(text: &str) -> Result<Vec<usize>> {
    let mut tables = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let n = TABLES
            .iter()
            .position(|t| t.eq_ignore_ascii_case(part))
            .map(|i| i + 1)
            .or_else(|| part.parse::<usize>().ok().filter(|n| (1..=TABLES.len()).contains(n)))
            .ok_or_else(|| Error::Argument {
                name: "only".into(),
                message: format!("`{part}` is not a table; give I, II, III, IV, V (or 1-5), comma-separated"),
            })?;
        if !tables.contains(&n) {
            tables.push(n);
        }
    }
    if tables.is_empty() {
        return Err(Error::Argument {
            name: "only".into(),
            message: "no table given; e.g. --only I,III".into(),
        });
    }
    tables.sort_unstable();
    Ok(tables)
}

/// One table of the report (Table II gives one per scene).
#[derive(Debug)]
pub struct TableReport {
    pub table: usize,
    pub scene: String,
    pub title: String,
    pub rows: Vec<TableRow>,
    /// The row the others are tested against: PMSGP.
    pub reference: usize,
    /// Beside each row: its run's figures, or None for a row that was not run.
    pub runs: Vec<Option<RunStats>>,
    /// Whether the experiment has several scenes (one table each).
    pub per_scene: bool,
    /// Where the Acc column was measured, when the table has one.
    pub accuracy: Option<AccuracySource>,
    /// The experiment's note, printed under the table.
    pub note: Option<String>,
    /// Each ablation row against PMSGP on the same detector.
    pub effects: Vec<Effect>,
}

/// What the report keeps of a run.
#[derive(Debug)]
pub struct RunStats {
    pub id: String,
    pub policy: String,
    pub metrics: Metrics,
    /// (trial, pile seed, the trial's metrics), in trial order.
    pub trials: Vec<(u32, u64, Metrics)>,
}

#[derive(Debug)]
pub struct ReproduceOutcome {
    pub tables: Vec<TableReport>,
    pub tables_md: PathBuf,
    pub tables_csv: PathBuf,
    pub plots: Vec<PathBuf>,
    /// Trials run by this invocation and trials taken from an earlier one (`--resume`).
    pub trials_run: u32,
    pub trials_resumed: u32,
    pub wall_s: f64,
    /// A line to print when the GPU was asked for implicitly and could not be had.
    pub fallback: Option<String>,
    /// Every run's notes (collision-shape fallbacks, runs done again by `rerun_changed`).
    pub notes: Vec<String>,
}

/// What reproduce.json records beside the results.
#[derive(Serialize)]
struct Resolved<'a> {
    pmsgp_version: &'static str,
    command: &'a str,
    tables: Vec<&'static str>,
    experiments: Vec<&'a Path>,
    quick: bool,
    /// Trials per row of each table.
    trials: Vec<u32>,
    objects: &'static str,
    renderer: String,
    threads: usize,
}

struct Loaded {
    table: usize,
    exp: Experiment,
    plan: ExperimentPlan,
    /// Per row, how far its network was trained, as the record beside its file says.
    trained: Vec<Option<String>>,
}

/// `table-N/accuracy.json`: where the Acc column comes from.
#[derive(Serialize)]
struct AccuracyFile<'a> {
    source: &'a AccuracySource,
    /// By row id; rows without a model are absent.
    rows: BTreeMap<&'a str, &'a AccuracyOutcome>,
}

/// A reproduction's tables loaded and planned as runs; nothing checked or written yet.
pub struct Planned {
    tables: Vec<usize>,
    loaded: Vec<Loaded>,
    /// Every table's runs, in table order.
    pub requests: Vec<RunRequest>,
}

/// How the report's trials were made, for its header.
pub enum Made<'a> {
    /// By this invocation (and any it resumed).
    Here,
    /// By `shards` shards (`pmsgp merge`), the first run as `command`.
    Merged { shards: u32, command: &'a str },
}

/// Runs the tables and writes the report. Every experiment is loaded and every run checked
/// before anything is written.
pub fn run(req: &ReproduceRequest, progress: &mut dyn FnMut(Progress)) -> Result<ReproduceOutcome> {
    let started = Instant::now();
    let planned = plan(req)?;
    let checked = check_runs(&planned.requests)?;
    unsharded(&req.out, req.resume)?;
    planned.write_setup(req)?;
    let outcomes = checked.run(progress)?;
    planned.report(req, outcomes, started, Made::Here)
}

/// Runs shard `shard` of the reproduction's units into `req.out` (no report: the shards'
/// folders are merged by `pmsgp merge`). Every run is checked, as for a whole reproduction.
pub fn run_shard(req: &ReproduceRequest, shard: Shard, progress: &mut dyn FnMut(Progress)) -> Result<ShardOutcome> {
    let planned = plan(req)?;
    let of = ShardOf {
        request: req.sharded(),
        files: planned.files(),
        command: req.command.clone(),
    };
    let runs = check_shard(&planned.requests, &req.out, shard, of)?;
    planned.write_setup(req)?;
    runs.run(progress)
}

/// Loads the tables' experiment files and plans their runs.
pub fn plan(req: &ReproduceRequest) -> Result<Planned> {
    let tables: Vec<usize> = if req.only.is_empty() {
        (1..=TABLES.len()).collect()
    } else {
        req.only.clone()
    };
    let opts = ExperimentOptions {
        trials: None,
        seed: None,
        quick: req.quick,
        renderer: req.renderer,
        resume: req.resume,
        resume_any_build: req.resume_any_build,
        rerun_changed: req.rerun_changed,
        cache: req.cache.clone(),
    };
    let mut loaded = Vec::new();
    let mut hashes = crate::provenance::FileHashes::default();
    for &t in &tables {
        let exp = Experiment::load(req.experiments.join(format!("table-{t}.toml")))?;
        let plan = plan_experiment(&exp, &req.out.join(format!("table-{t}")), &opts)?;
        let source = exp.accuracy.clone().map(|a| AccuracySource {
            dataset: req.accuracy_dataset.clone().unwrap_or(a.dataset),
            ..a
        });
        // The models are scored with the report (a shard does not score them); the dataset is
        // checked now, so that a wrong path fails before any trial runs, not after them.
        if let Some(source) = &source {
            check_accuracy_source(source)?;
        }
        let mut exp = exp;
        exp.accuracy = source;
        // Read now, so that a broken models.json fails before any trial runs.
        let trained = exp
            .entries
            .iter()
            .map(|e| {
                let model = e.config.models.detector_model.as_deref();
                model.map(|m| training_note(m, &mut hashes)).transpose()
            })
            .collect::<Result<Vec<_>>>()?
            .into_iter()
            .map(Option::flatten)
            .collect();
        loaded.push(Loaded {
            table: t,
            exp,
            plan,
            trained,
        });
    }
    let requests: Vec<RunRequest> = loaded
        .iter()
        .flat_map(|l| l.plan.runs.iter().map(|r| r.request.clone()))
        .collect();
    Ok(Planned {
        tables,
        loaded,
        requests,
    })
}

impl Planned {
    /// The experiment files' SHA-256 (their labels and the paper's figures are in the report).
    pub fn files(&self) -> InputFiles {
        self.loaded
            .iter()
            .map(|l| (l.exp.file.display().to_string(), l.plan.text_sha256()))
            .collect()
    }

    /// reproduce.json and each table's experiment file, once every run is checked; an earlier
    /// report in the folder goes.
    pub fn write_setup(&self, req: &ReproduceRequest) -> Result<()> {
        let (tables, loaded) = (&self.tables, &self.loaded);
        ensure_dir(&req.out)?;
        let resolved = Resolved {
            pmsgp_version: env!("CARGO_PKG_VERSION"),
            command: &req.command,
            tables: tables.iter().map(|&t| TABLES[t - 1]).collect(),
            experiments: loaded.iter().map(|l| l.exp.file.as_path()).collect(),
            quick: req.quick,
            trials: loaded.iter().map(|l| l.plan.trials).collect(),
            objects: if req.quick {
                "quick: a fifth of each scene's objects, at least 4"
            } else {
                "each scene's own count"
            },
            renderer: format!("{:?}", req.renderer).to_lowercase(),
            threads: rayon::current_num_threads(),
        };
        let json =
            serde_json::to_string_pretty(&resolved).map_err(|e| Error::Internal(format!("reproduce.json: {e}")))?;
        write_atomic(&req.out.join("reproduce.json"), format!("{json}\n").as_bytes())?;
        for l in loaded {
            l.plan.write_experiment_file()?;
        }
        // An earlier report in this folder must not sit beside a new, unfinished one.
        for old in ["tables.md", "tables.csv"] {
            let path = req.out.join(old);
            if path.exists() {
                std::fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
            }
        }
        let plots_dir = req.out.join("plots");
        if plots_dir.exists() {
            std::fs::remove_dir_all(&plots_dir).map_err(|e| Error::io(&plots_dir, e))?;
        }
        Ok(())
    }

    /// The report (tables.md, tables.csv, plots/) from every run's outcome, in request order.
    pub fn report(
        &self,
        req: &ReproduceRequest,
        outcomes: Vec<RunOutcome>,
        started: Instant,
        made: Made,
    ) -> Result<ReproduceOutcome> {
        let mut outcomes = outcomes.into_iter();
        let (mut trials_run, mut trials_resumed) = (0, 0);
        let mut reports = Vec::new();
        let mut every_trial = Vec::new();
        let mut fallback = None;
        let mut notes = Vec::new();
        for l in &self.loaded {
            let runs: Vec<RunOutcome> = outcomes.by_ref().take(l.plan.runs.len()).collect();
            for r in &runs {
                fallback = fallback.or_else(|| r.fallback.clone());
                notes.extend(r.notes.iter().cloned());
                trials_run += r.trials.len() as u32 - r.resumed;
                trials_resumed += r.resumed;
                every_trial.extend(r.trials.iter().cloned());
            }
            let accuracy = match &l.exp.accuracy {
                Some(source) => {
                    let scored = experiment_accuracy(&l.exp, source)?;
                    write_accuracy(&req.out, l, source, &scored)?;
                    scored
                }
                None => vec![None; l.exp.entries.len()],
            };
            reports.extend(table_reports(l, runs, &accuracy));
        }
        let pooled = Metrics::of(&every_trial);
        drop(every_trial);

        let plots_dir = req.out.join("plots");
        ensure_dir(&plots_dir)?;
        let mut plots = Vec::new();
        for t in &reports {
            plots.extend(write_plots(&plots_dir, t)?);
        }
        let tables_csv = req.out.join("tables.csv");
        write_atomic(&tables_csv, &tables_csv_bytes(&reports)?)?;
        let wall_s = started.elapsed().as_secs_f64();
        let tables_md = req.out.join("tables.md");
        let header = match made {
            Made::Here => {
                let resumed = if trials_resumed > 0 {
                    format!(" (and {trials_resumed} taken from an earlier invocation, `--resume`)")
                } else {
                    String::new()
                };
                format!(
                    "{trials_run} trials run{resumed} in {wall_s:.0} s on {} threads",
                    rayon::current_num_threads()
                )
            }
            Made::Merged { shards, command } => format!(
                "{} trials merged in {wall_s:.0} s from {shards} shards, the first made by `{command}`",
                trials_run + trials_resumed
            ),
        };
        let md = tables_md_text(req, &reports, &pooled, &header);
        write_atomic(&tables_md, md.as_bytes())?;
        Ok(ReproduceOutcome {
            tables: reports,
            tables_md,
            tables_csv,
            plots,
            trials_run,
            trials_resumed,
            wall_s,
            fallback,
            notes,
        })
    }
}

/// A dataset the Acc column can come from: its manifest reads and the split has images.
fn check_accuracy_source(source: &AccuracySource) -> Result<()> {
    let rows = crate::dataset::read::manifest(&source.dataset)?;
    if !rows.iter().any(|r| r.split == source.split) {
        return Err(Error::Dataset {
            file: source.dataset.join("manifest.csv"),
            message: format!(
                "no image in the `{}` split to score Table I's networks on",
                source.split
            ),
        });
    }
    Ok(())
}

/// `table-N/accuracy.json`: the source and each scored row's result.
fn write_accuracy(out: &Path, l: &Loaded, source: &AccuracySource, scored: &[Option<AccuracyOutcome>]) -> Result<()> {
    let file = AccuracyFile {
        source,
        rows: l
            .exp
            .entries
            .iter()
            .zip(scored)
            .filter_map(|(e, a)| a.as_ref().map(|a| (e.id.as_str(), a)))
            .collect(),
    };
    let text = serde_json::to_string_pretty(&file).map_err(|e| Error::Internal(format!("accuracy.json: {e}")))?;
    let dir = out.join(format!("table-{}", l.table));
    ensure_dir(&dir)?;
    write_atomic(&dir.join("accuracy.json"), format!("{text}\n").as_bytes())
}

/// A table per scene of the experiment: a row per policy entry, in the file's order.
fn table_reports(l: &Loaded, runs: Vec<RunOutcome>, accuracy: &[Option<AccuracyOutcome>]) -> Vec<TableReport> {
    let mut runs: Vec<Option<RunOutcome>> = runs.into_iter().map(Some).collect();
    let per_scene = l.exp.scenes.len() > 1;
    // PMSGP is what every other row is tested against: the row with id `pmsgp` (the paper's
    // PMSGP; Table I also has PMSGP on another detector), else the last row of that policy.
    let entries = &l.exp.entries;
    let reference = entries
        .iter()
        .position(|e| e.id == "pmsgp")
        .or_else(|| entries.iter().rposition(|e| e.policy == "pmsgp"))
        .unwrap_or(entries.len().saturating_sub(1));
    let mut reports = Vec::new();
    for scene in &l.exp.scenes {
        let mut rows = Vec::new();
        let mut stats = Vec::new();
        for (i, e) in l.exp.entries.iter().enumerate() {
            let run = l
                .plan
                .runs
                .iter()
                .position(|r| r.scene == scene.name && r.entry == i)
                .and_then(|k| runs[k].take());
            let (result, stat) = match run {
                Some(run) => {
                    let stat = RunStats {
                        id: e.id.clone(),
                        policy: e.policy.clone(),
                        trials: run
                            .trials
                            .iter()
                            .map(|t| (t.trial, t.seed, Metrics::of(std::slice::from_ref(t))))
                            .collect(),
                        metrics: run.metrics,
                    };
                    (ran(&stat), Some(stat))
                }
                None => {
                    let missing: Vec<String> = l
                        .plan
                        .skipped
                        .iter()
                        .filter(|(id, _)| id == &e.id)
                        .flat_map(|(_, files)| files.iter().map(|f| f.display().to_string()))
                        .collect();
                    (
                        RowResult::NotAvailable(format!("model file not found: {}", missing.join(", "))),
                        None,
                    )
                }
            };
            rows.push(TableRow {
                label: e.label.clone(),
                paper_gsr: e.paper_gsr.get(&scene.name).copied(),
                acc: accuracy[i].as_ref().map(|a| a.acc),
                paper_acc: e.paper_acc,
                trained: l.trained[i].clone(),
                result,
            });
            stats.push(stat);
        }
        let effects = ablation_effects(&l.exp.entries, &rows);
        reports.push(TableReport {
            effects,
            table: l.table,
            scene: scene.name.clone(),
            title: if per_scene {
                format!("{} ({})", l.exp.title, scene.name)
            } else {
                l.exp.title.clone()
            },
            rows,
            reference,
            runs: stats,
            per_scene,
            accuracy: l.exp.accuracy.clone(),
            note: l.exp.note.clone(),
        });
    }
    reports
}

/// Each row of a `pmsgp-no-<stage>` policy paired with the `pmsgp` row of the same detector
/// and models (so the pair differs in the stage alone), both run.
fn ablation_effects(entries: &[crate::experiment::Entry], rows: &[TableRow]) -> Vec<Effect> {
    let gsr = |i: usize| match &rows[i].result {
        RowResult::Ran { gsr, .. } => Some(*gsr),
        RowResult::NotAvailable(_) => None,
    };
    let mut out = Vec::new();
    for (i, e) in entries.iter().enumerate() {
        let Some(stage) = e.policy.strip_prefix("pmsgp-no-") else {
            continue;
        };
        let Some(j) = entries.iter().position(|f| f.policy == "pmsgp" && f.config == e.config) else {
            continue;
        };
        let (Some(full), Some(ablated)) = (gsr(j), gsr(i)) else {
            continue;
        };
        let c = &e.config;
        let detector = match &c.models.detector_model {
            Some(m) => format!(
                "{} ({})",
                c.detector,
                m.file_name()
                    .map_or(m.display().to_string(), |f| f.to_string_lossy().into_owned())
            ),
            None => c.detector.clone(),
        };
        out.push(Effect {
            stage: stage.to_uppercase(),
            detector,
            full,
            ablated,
            paper_points: rows[j].paper_gsr.zip(rows[i].paper_gsr).map(|(f, a)| f - a),
        });
    }
    out
}

fn ran(stat: &RunStats) -> RowResult {
    RowResult::Ran {
        failures_per_trial: stat.trials.iter().map(|(_, _, m)| m.failures).collect(),
        gsr: stat.metrics.gsr_paper,
        failures_by_cause: stat
            .metrics
            .failures_by_cause
            .iter()
            .map(|(c, n)| (c.to_string(), *n))
            .collect(),
    }
}

fn write_plots(dir: &Path, t: &TableReport) -> Result<Vec<PathBuf>> {
    let stem = if t.per_scene {
        format!("table-{}-{}", t.table, t.scene)
    } else {
        format!("table-{}", t.table)
    };
    let ran: Vec<(&TableRow, &RunStats)> = t
        .rows
        .iter()
        .zip(&t.runs)
        .filter_map(|(row, run)| Some((row, run.as_ref()?)))
        .collect();
    let failures: Vec<Vec<u64>> = ran
        .iter()
        .map(|(_, s)| s.trials.iter().map(|(_, _, m)| m.failures).collect())
        .collect();
    let series: Vec<FailureSeries> = ran
        .iter()
        .zip(&failures)
        .map(|((row, _), f)| FailureSeries {
            label: &row.label,
            failures: f,
        })
        .collect();
    // Ids on the bars' axis: the labels are sentences.
    let bars: Vec<GsrBar> = ran
        .iter()
        .map(|(row, s)| GsrBar {
            label: &s.id,
            gsr: s.metrics.gsr_paper,
            paper: row.paper_gsr,
        })
        .collect();
    let title = format!("Table {}: {}", TABLES[t.table - 1], t.scene);
    let failures_svg = dir.join(format!("{stem}-failures.svg"));
    // Table II's scenes as the paper's Fig. 9 (bars), the others as its Fig. 8 (lines).
    let failures = if t.per_scene {
        let by_id: Vec<FailureSeries> = ran
            .iter()
            .zip(&series)
            .map(|((_, run), s)| FailureSeries {
                label: &run.id,
                failures: s.failures,
            })
            .collect();
        plot::failures_bars(&title, &by_id)?
    } else {
        plot::failures_per_trial(&title, &series)?
    };
    write_atomic(&failures_svg, failures.as_bytes())?;
    let gsr_svg = dir.join(format!("{stem}-gsr.svg"));
    write_atomic(&gsr_svg, plot::gsr_bars(&title, &bars)?.as_bytes())?;
    Ok(vec![failures_svg, gsr_svg])
}

/// `header`: how the trials were made, for the line under the title.
fn tables_md_text(req: &ReproduceRequest, reports: &[TableReport], pooled: &Metrics, header: &str) -> String {
    let mut md = String::from("# PMSGP in simulation: the paper's Tables I-V\n\n");
    if req.quick {
        md += &format!(
            "> **Quick run**: {QUICK_TRIALS} trials per row and a fifth of each scene's objects (at least 4). \
             It shows that the harness runs end to end; its figures are not comparable with the paper's.\n\n"
        );
    }
    md += &format!("`{}` (pmsgp {}): {header}.\n\n", req.command, env!("CARGO_PKG_VERSION"));
    md += "GSR is the paper's: objects / (objects + failures), pooled over the trials, with its 95 % \
           Wilson interval; T1, T2, ... are each trial's grasp failures; p is a two-sided Fisher exact \
           test of the row's (objects, failures) against PMSGP's. A row whose model file is missing is \
           not run. Each run's attempts.csv, trials.csv and summary.json are in table-N/<scene>/<id>/; \
           the figures are in plots/.\n\n";
    for t in reports {
        md += &markdown_table(&t.title, &t.rows, t.reference);
        if !t.effects.is_empty() {
            md += "\n";
            md += &effects_markdown(&t.effects);
        }
        let orderings = orderings_markdown(&t.rows);
        if !orderings.is_empty() {
            md += "\n";
            md += &orderings;
        }
        if let Some(a) = &t.accuracy {
            md += &format!(
                "\nAcc: the detection accuracy of the row's detector (its network, or the model-free \
                 antipodal one) on the `{}` split of `{}` (`pmsgp accuracy`: the top-quality grasp of \
                 each image with a positive rectangle is correct when it overlaps one by IoU > 25 % \
                 within 30 degrees), with its 95 % Wilson interval and the images scored; per row in \
                 table-{}/accuracy.json.\n",
                a.split,
                a.dataset.display(),
                t.table
            );
        }
        if let Some(note) = &t.note {
            md += &format!("\n{note}\n");
        }
        md += "\n";
    }
    md += "## Time per attempt\n\nMedians over each run's attempts, milliseconds. render: the views \
           the policy asks for; plan: the policy, rendering excluded; exec: the grasp's physics; wall: \
           all of an attempt, settling included.\n\n\
           | table | scene | policy | attempts | render | plan | exec | wall |\n\
           | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |\n";
    // `cells`: the row's table, scene and policy cells.
    let row = |cells: &str, m: &Metrics| {
        let median = |stage: &str| m.time[stage].median_ms;
        format!(
            "{cells} {} | {:.0} | {:.0} | {:.0} | {:.0} |\n",
            m.attempts,
            median("render"),
            median("plan"),
            median("exec"),
            median("wall")
        )
    };
    md += &row("| all | | |", pooled);
    for t in reports {
        for run in t.runs.iter().flatten() {
            let cells = format!("| {} | {} | {} |", TABLES[t.table - 1], t.scene, run.id);
            md += &row(&cells, &run.metrics);
        }
    }
    let total = |stage: &str| pooled.time[stage].total_ms / 1e3;
    let wall = total("wall").max(1e-9);
    let share = |stage: &str| format!("{:.0} s ({:.0} %)", total(stage), 100.0 * total(stage) / wall);
    md += &format!(
        "\nWhere the time goes: the attempts took {:.0} s of work in all (summed over the parallel \
         units, including trials taken from an earlier invocation): render {}, plan {}, exec {}, \
         settling after each attempt (and putting objects back) {}. Building each trial's pile and \
         starting its renderer come on top.\n",
        total("wall"),
        share("render"),
        share("plan"),
        share("exec"),
        share("settle")
    );
    md
}

/// One row of tables.csv: a table, scene, policy row and trial.
#[derive(Serialize)]
struct CsvRow<'a> {
    table: &'static str,
    scene: &'a str,
    id: &'a str,
    label: &'a str,
    policy: &'a str,
    trial: u32,
    seed: u64,
    objects: u64,
    attempts: u64,
    successes: u64,
    failures: u64,
    gsr_paper: String,
    manual_removals: u64,
    no_grasp: u64,
    empty: u64,
    slipped: u64,
    collision: u64,
    wrong_object: u64,
    unreachable: u64,
    physics_error: u64,
    median_render_ms: String,
    median_plan_ms: String,
    median_exec_ms: String,
}

fn tables_csv_bytes(reports: &[TableReport]) -> Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for t in reports {
        for (row, run) in t.rows.iter().zip(&t.runs) {
            let Some(run) = run else { continue };
            for (trial, seed, m) in &run.trials {
                let cause = |k: usize| m.failures_by_cause[CAUSES[k].name()];
                let ms = |stage: &str| format!("{:.1}", m.time[stage].median_ms);
                w.serialize(CsvRow {
                    table: TABLES[t.table - 1],
                    scene: &t.scene,
                    id: &run.id,
                    label: &row.label,
                    policy: &run.policy,
                    trial: *trial,
                    seed: *seed,
                    objects: m.objects,
                    attempts: m.attempts,
                    successes: m.successes,
                    failures: m.failures,
                    gsr_paper: format!("{:.4}", m.gsr_paper.value),
                    manual_removals: m.manual_removals,
                    no_grasp: cause(0),
                    empty: cause(1),
                    slipped: cause(2),
                    collision: cause(3),
                    wrong_object: cause(4),
                    unreachable: cause(5),
                    physics_error: cause(6),
                    median_render_ms: ms("render"),
                    median_plan_ms: ms("plan"),
                    median_exec_ms: ms("exec"),
                })
                .map_err(|e| Error::Internal(format!("tables.csv: {e}")))?;
            }
        }
    }
    w.into_inner().map_err(|e| Error::Internal(format!("tables.csv: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_takes_roman_or_arabic_numerals_in_the_papers_order() {
        assert_eq!(parse_only("I,III").unwrap(), vec![1, 3]);
        assert_eq!(parse_only("v, 2 ,ii").unwrap(), vec![2, 5]);
        for bad in ["VI", "0", "table-1", ",", ""] {
            let e = parse_only(bad).unwrap_err();
            assert!(e.to_string().starts_with("only: "), "{bad}: {e}");
        }
    }
}
