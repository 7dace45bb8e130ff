//! Each command: its request made from the parsed arguments, the library call, and what it
//! prints of its outcome.

use crate::args::*;
use pmsgp::catalog::store::MeshStore;
use pmsgp::commands::dataset::{self, DatasetRequest};
use pmsgp::commands::pile;
use pmsgp::commands::render::{self, RenderRequest};
use pmsgp::commands::reproduce::{self, ReproduceRequest};
use pmsgp::commands::run::{self, Progress, RunRequest};
use pmsgp::commands::sweep::{self, SweepRequest};
use pmsgp::dataset::{DatasetSpec, MeshSplit};
use std::io::IsTerminal as _;

/// Prints notes once each, in order (runs of one mesh folder share its notes).
fn print_notes<'a>(notes: impl IntoIterator<Item = &'a String>) {
    let mut seen = std::collections::BTreeSet::new();
    for n in notes {
        if seen.insert(n.as_str()) {
            eprintln!("note: {n}");
        }
    }
}

pub(crate) fn pile_command(PileCommand { pile: args }: PileCommand, store: MeshStore) -> anyhow::Result<()> {
    let req = args.request(store);
    let done = pile::run(&req)?;
    print_notes(&done.notes);
    let r = &done.report;
    let mix: Vec<String> = done.by_category.iter().map(|(c, n)| format!("{n} {c}")).collect();
    println!(
        "{} (seed {}): {} of {} objects on the table ({}), {} fell off",
        r.scene,
        r.seed,
        r.objects.len(),
        done.requested,
        mix.join(", "),
        r.fell_off
    );
    println!(
        "{} after {} steps ({:.2} s simulated, {:.2} s wall) -> {}",
        if r.settled {
            "settled"
        } else {
            "NOT settled (step cap reached)"
        },
        r.settle_steps,
        done.simulated_s,
        done.wall_s,
        done.pile_json.display()
    );
    Ok(())
}

pub(crate) fn render_command(
    RenderArgs {
        pile: args,
        renderer,
        no_noise,
        raw,
    }: RenderArgs,
    store: MeshStore,
) -> anyhow::Result<()> {
    let choice = renderer_choice(renderer.as_deref());
    let req = RenderRequest {
        pile: args.request(store),
        renderer: choice,
        no_noise,
        raw,
    };
    let done = render::run(&req)?;
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    println!(
        "rendered {} objects with {} [{}] -> {}",
        done.objects,
        done.renderer,
        done.device,
        done.out.display()
    );
    Ok(())
}

pub(crate) fn run_command(
    RunArgs {
        scene,
        experiment,
        overrides,
        policy,
        parts,
        trials,
        renderer,
        resume,
        resume_any_build,
        rerun_changed,
        debug_dir,
        shard,
    }: RunArgs,
    store: MeshStore,
) -> anyhow::Result<()> {
    let renderer = renderer_choice(renderer.as_deref());
    if let Some(file) = experiment {
        let shard = shard.as_deref().map(run::Shard::parse).transpose()?;
        let exp = pmsgp::experiment::Experiment::load(&file)?;
        let bar = progress_bar();
        let opts = run::ExperimentOptions {
            trials,
            seed: overrides.seed,
            quick: false,
            renderer,
            resume,
            resume_any_build,
            rerun_changed,
            cache: store,
        };
        if let Some(shard) = shard {
            let done = run::run_experiment_shard(&exp, &overrides.out, &opts, shard, command_line(), &mut |p| {
                show_progress(&bar, p)
            })?;
            bar.finish_and_clear();
            print_shard(&done);
            return Ok(());
        }
        let done = run::run_experiment(&exp, &overrides.out, &opts, &mut |p| show_progress(&bar, p))?;
        bar.finish_and_clear();
        print_notes(done.runs.iter().flat_map(|r| &r.notes));
        for (id, files) in &done.skipped {
            let files: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
            eprintln!("note: row `{id}` skipped: model file not found: {}", files.join(", "));
        }
        for d in &done.runs {
            print_run(d);
        }
        return Ok(());
    }
    let (Some(scene), Some(policy)) = (scene, policy) else {
        return Err(pmsgp::Error::Argument {
            name: "--scene/--policy".into(),
            message: "give --scene and --policy, or --experiment".into(),
        }
        .into());
    };
    if shard.is_some() {
        // A run of one scene and policy is not cut into shards; an experiment file of that
        // scene and policy can be.
        return Err(pmsgp::Error::Argument {
            name: "shard".into(),
            message: "shards a request of many runs: give --experiment (an experiment file with this scene and \
                      policy), or shard reproduce or sweep"
                .into(),
        }
        .into());
    }
    let req = RunRequest {
        pile: overrides.request(scene, store),
        policy,
        policy_config: parts.config(),
        custom_policy: None,
        trials: trials.unwrap_or(5),
        renderer,
        debug_dir,
        resume,
        resume_any_build,
        rerun_changed,
    };
    let bar = progress_bar();
    let done = run::run(&req, &mut |p| show_progress(&bar, p))?;
    bar.finish_and_clear();
    print_notes(&done.notes);
    print_run(&done);
    Ok(())
}

pub(crate) fn reproduce_command(
    ReproduceArgs {
        quick,
        only,
        resume,
        resume_any_build,
        rerun_changed,
        experiments,
        acc_dataset,
        renderer,
        shard,
        out,
    }: ReproduceArgs,
    store: MeshStore,
) -> anyhow::Result<()> {
    let shard = shard.as_deref().map(run::Shard::parse).transpose()?;
    let req = ReproduceRequest {
        experiments,
        only: match only.as_deref() {
            Some(text) => reproduce::parse_only(text)?,
            None => Vec::new(),
        },
        quick,
        resume,
        resume_any_build,
        rerun_changed,
        renderer: renderer_choice(renderer.as_deref()),
        out,
        command: command_line(),
        accuracy_dataset: acc_dataset,
        cache: store,
    };
    let bar = progress_bar();
    if let Some(shard) = shard {
        let done = reproduce::run_shard(&req, shard, &mut |p| show_progress(&bar, p))?;
        bar.finish_and_clear();
        print_shard(&done);
        return Ok(());
    }
    let done = reproduce::run(&req, &mut |p| show_progress(&bar, p))?;
    bar.finish_and_clear();
    print_notes(&done.notes);
    print_reproduce(&done);
    println!(
        "{} trials run ({} resumed) in {:.0} s -> {}, {}, {} plots",
        done.trials_run,
        done.trials_resumed,
        done.wall_s,
        done.tables_md.display(),
        done.tables_csv.display(),
        done.plots.len()
    );
    Ok(())
}

pub(crate) fn print_reproduce(done: &reproduce::ReproduceOutcome) {
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    for t in &done.tables {
        for (row, run) in t.rows.iter().zip(&t.runs) {
            match run {
                Some(r) => println!(
                    "Table {} {} {}: paper GSR {:.1} % [{:.1}, {:.1}]",
                    reproduce::TABLES[t.table - 1],
                    t.scene,
                    r.id,
                    100.0 * r.metrics.gsr_paper.value,
                    100.0 * r.metrics.gsr_paper.ci95[0],
                    100.0 * r.metrics.gsr_paper.ci95[1]
                ),
                None => println!(
                    "Table {} {} {}: not run (model file not found)",
                    reproduce::TABLES[t.table - 1],
                    t.scene,
                    row.label
                ),
            }
        }
    }
}

pub(crate) fn sweep_command(
    SweepArgs {
        scene,
        policies,
        densities,
        trials,
        seed,
        parts,
        renderer,
        resume,
        resume_any_build,
        shard,
        out,
    }: SweepArgs,
    store: MeshStore,
) -> anyhow::Result<()> {
    let shard = shard.as_deref().map(run::Shard::parse).transpose()?;
    let req = SweepRequest {
        scene,
        policies,
        densities,
        trials,
        seed,
        policy_config: parts.config(),
        renderer: renderer_choice(renderer.as_deref()),
        resume,
        resume_any_build,
        out,
        cache: store,
    };
    let bar = progress_bar();
    if let Some(shard) = shard {
        let done = sweep::run_shard(&req, shard, command_line(), &mut |p| show_progress(&bar, p))?;
        bar.finish_and_clear();
        print_shard(&done);
        return Ok(());
    }
    let done = sweep::run(&req, &mut |p| show_progress(&bar, p))?;
    bar.finish_and_clear();
    print_sweep(&done);
    Ok(())
}

pub(crate) fn print_sweep(done: &sweep::SweepOutcome) {
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    for r in &done.rows {
        println!(
            "{} at {} objects: paper GSR {:.1} % [{:.1}, {:.1}] ({} trials, {} attempts)",
            r.policy,
            r.objects_per_trial,
            100.0 * r.gsr_paper,
            100.0 * r.gsr_ci_low,
            100.0 * r.gsr_ci_high,
            r.trials,
            r.attempts
        );
    }
    println!("-> {}, {}", done.csv.display(), done.svg.display());
}

/// What a shard ran, and what comes next.
pub(crate) fn print_shard(done: &run::ShardOutcome) {
    print_notes(&done.notes);
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    println!(
        "shard {}: {} units of {} runs ({:.0} % of the estimated work), {} trials run ({} resumed) in {:.0} s -> {}; merge the shards' folders with `pmsgp merge DIR... --out DIR`",
        done.shard,
        done.units,
        done.runs,
        100.0 * done.share,
        done.trials_run,
        done.trials_resumed,
        done.wall_s,
        done.manifest.display()
    );
}

pub(crate) fn merge_command(MergeArgs { shards, any_build, out }: MergeArgs, store: MeshStore) -> anyhow::Result<()> {
    let req = pmsgp::commands::merge::MergeRequest {
        shards,
        any_build,
        out,
        command: command_line(),
        cache: store,
    };
    let done = pmsgp::commands::merge::run(&req)?;
    use pmsgp::commands::merge::Merged;
    let wrote = match &done.merged {
        Merged::Reproduce(r) => {
            print_reproduce(r);
            format!(
                "{}, {}, {} plots",
                r.tables_md.display(),
                r.tables_csv.display(),
                r.plots.len()
            )
        }
        Merged::Sweep(r) => {
            print_sweep(r);
            String::new()
        }
        Merged::Experiment(r) => {
            r.runs.iter().for_each(print_run);
            format!("{} runs", r.runs.len())
        }
    };
    println!(
        "merged {} units from {} shards -> {} {wrote}",
        done.units,
        done.shards,
        req.out.display()
    );
    Ok(())
}

pub(crate) fn accuracy_command(
    AccuracyArgs {
        model,
        detector,
        dataset,
        split,
        depth,
        include_empty,
        per_image,
        json,
    }: AccuracyArgs,
) -> anyhow::Result<()> {
    // A model file names its back-end, as everywhere (`PolicyConfig::resolve`).
    let detector = pmsgp::policy::PolicyConfig::resolve(
        None,
        detector,
        pmsgp::onnx::ModelFiles {
            detector_model: model.clone(),
            ..Default::default()
        },
        None,
    )
    .detector;
    let req = pmsgp::commands::accuracy::AccuracyRequest {
        detector,
        model,
        dataset,
        split,
        depth: if depth == "perfect" {
            pmsgp::dataset::read::DepthSource::Perfect
        } else {
            pmsgp::dataset::read::DepthSource::Stereo
        },
        include_empty,
        per_image,
        json,
    };
    let done = pmsgp::commands::accuracy::run(&req)?;
    let a = &done.acc;
    println!(
        "Acc {:.1} % (95 % CI {:.1}-{:.1}): {} of {} {} images of {} ({} without a positive rectangle left out) by {}",
        100.0 * a.value,
        100.0 * a.ci95[0],
        100.0 * a.ci95[1],
        a.k,
        a.n,
        done.split,
        done.dataset.display(),
        done.excluded_empty,
        done.model
            .as_ref()
            .map_or(done.detector.clone(), |m| m.display().to_string())
    );
    if done.by_setting.len() > 1 {
        let parts: Vec<String> = done
            .by_setting
            .iter()
            .map(|(s, r)| format!("{s} {:.1} % ({} of {})", 100.0 * r.value, r.k, r.n))
            .collect();
        println!("  by setting and view: {}", parts.join(", "));
    }
    Ok(())
}

pub(crate) fn check_command(CheckArgs { files }: CheckArgs, store: &MeshStore) -> anyhow::Result<()> {
    use pmsgp::commands::check::{check, Checked};
    for f in &files {
        match check(f, store)? {
            Checked::Scene {
                file,
                name,
                objects,
                notes,
            } => {
                print_notes(&notes);
                println!("{}: scene `{name}`, {objects} objects: ok", file.display());
            }
            Checked::Experiment {
                file,
                name,
                runs,
                skipped,
            } => {
                let skipped = if skipped.is_empty() {
                    String::new()
                } else {
                    format!(
                        " ({} skipped for want of model files: {})",
                        skipped.len(),
                        skipped.join(", ")
                    )
                };
                println!("{}: experiment `{name}`, {runs} runs{skipped}: ok", file.display());
            }
        }
    }
    Ok(())
}

/// The command as typed, for reports.
pub(crate) fn command_line() -> String {
    let mut args = std::env::args();
    let program = args.next().map(|_| "pmsgp".to_string()).unwrap_or_default();
    std::iter::once(program).chain(args).collect::<Vec<_>>().join(" ")
}

/// A bar over trials on stderr; hidden when stderr is not a terminal (CI logs, pipes).
pub(crate) fn print_run(done: &run::RunOutcome) {
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    let m = &done.metrics;
    let causes: Vec<String> = m
        .failures_by_cause
        .iter()
        .filter(|(_, &n)| n > 0)
        .map(|(c, n)| format!("{c} {n}"))
        .collect();
    println!(
        "{} on {}: paper GSR {:.1} % [{:.1}, {:.1}] ({} objects, {} failures{}{}), success rate {:.1} %, declutter {:.1} %",
        done.policy,
        done.scene,
        100.0 * m.gsr_paper.value,
        100.0 * m.gsr_paper.ci95[0],
        100.0 * m.gsr_paper.ci95[1],
        m.objects,
        m.failures,
        if causes.is_empty() { String::new() } else { format!(": {}", causes.join(", ")) },
        if m.capped_trials > 0 { format!("; {} trial(s) CAPPED", m.capped_trials) } else { String::new() },
        100.0 * m.success_rate.value,
        100.0 * m.declutter_rate.value,
    );
    println!(
        "{} trials, {} attempts, {} manual removals; median per attempt: render {:.0} ms, plan {:.0} ms, execution {:.0} ms, wall {:.0} ms [{} {}] -> {}",
        m.trials,
        m.attempts,
        m.manual_removals,
        m.time["render"].median_ms,
        m.time["plan"].median_ms,
        m.time["exec"].median_ms,
        m.time["wall"].median_ms,
        done.renderer,
        done.device,
        done.out.display()
    );
}

/// `pmsgp dataset`: makes it with a progress bar and prints what it made.
pub(crate) fn dataset_command(args: DatasetArgs, store: MeshStore) -> anyhow::Result<()> {
    let req = DatasetRequest {
        mesh_images: args.mesh_images.unwrap_or(if args.mesh_dir.is_some() {
            args.images.div_ceil(10)
        } else {
            0
        }),
        mesh_split: match args.mesh_split.as_deref() {
            Some("train") => MeshSplit::Train,
            _ => MeshSplit::Objects,
        },
        scenes: args.scenes,
        images: args.images,
        seed: args.seed,
        mesh_dir: args.mesh_dir,
        spec: DatasetSpec {
            candidates: args.candidates,
            image_size: args.image_size,
            lone_fraction: args.lone_fraction,
            aligned_fraction: args.aligned_fraction,
            ..DatasetSpec::default()
        },
        renderer: renderer_choice(args.renderer.as_deref()),
        resume: args.resume,
        out: args.out,
        cache: store,
    };
    let bar = progress_bar_with("{elapsed_precise} [{bar:30}] image {pos}/{len} {msg}");
    let done = dataset::run(&req, &|p| match p {
        dataset::Progress::Started { images, resumed, .. } => {
            bar.set_length(images as u64);
            bar.set_position(resumed as u64);
        }
        dataset::Progress::Image { row } => {
            bar.set_message(format!(
                "{} {} {}: {}/{} lifted",
                row.id, row.setting, row.view, row.positives, row.candidates
            ));
            bar.inc(1);
        }
    })?;
    bar.finish_and_clear();
    if let Some(note) = &done.fallback {
        eprintln!("note: {note}");
    }
    let made = done.images - done.resumed - done.pictures;
    let pictures = match done.pictures {
        0 => String::new(),
        n => format!(", {n} seen again for their labels' pictures"),
    };
    println!(
        "{} images ({} made now, {} resumed{pictures}), {} of {} candidates lifted their object; {:.2} images/s [{} {}] -> {}",
        done.images,
        made,
        done.resumed,
        done.positives,
        done.candidates,
        made as f64 / done.wall_s.max(1e-9),
        done.renderer,
        done.device,
        done.out.display()
    );
    Ok(())
}

pub(crate) fn progress_bar() -> indicatif::ProgressBar {
    progress_bar_with("{elapsed_precise} [{bar:30}] trial {pos}/{len} {msg}")
}

pub(crate) fn progress_bar_with(template: &str) -> indicatif::ProgressBar {
    if !std::io::stderr().is_terminal() {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    let style = indicatif::ProgressStyle::with_template(template)
        .map(|s| s.progress_chars("=> "))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar
}

pub(crate) fn show_progress(bar: &indicatif::ProgressBar, p: Progress) {
    match p {
        Progress::Started { trials } => bar.inc_length(trials as u64),
        Progress::Attempt { row, .. } => bar.set_message(format!(
            "attempt {}: {}, {} objects left",
            row.attempt + 1,
            match &row.record.outcome {
                pmsgp::execution::Outcome::Success { .. } => "success",
                pmsgp::execution::Outcome::Failure(c) => c.name(),
            },
            row.objects_left
        )),
        Progress::TrialDone { .. } => bar.inc(1),
    }
}
