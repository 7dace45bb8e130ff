//! The `pmsgp` binary: parses arguments, calls the library, prints, and maps errors to exit
//! codes (2 for bad input, 1 for internal failures).

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use pmsgp::catalog::store::MeshStore;
use pmsgp::commands::dataset::{self, DatasetRequest};
use pmsgp::commands::pile::{self, PileRequest};
use pmsgp::commands::render::{self, RenderRequest, RendererChoice};
use pmsgp::commands::reproduce::{self, ReproduceRequest};
use pmsgp::commands::run::{self, Progress, RunRequest};
use pmsgp::commands::sweep::{self, SweepRequest};
use pmsgp::dataset::DatasetSpec;
use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "pmsgp",
    version,
    about = "Simulation harness for PMSGP and baseline grasping policies in dense clutter"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    cache: CacheArgs,
}

/// Where imported meshes' convex decompositions are kept between runs (every command).
#[derive(Args)]
struct CacheArgs {
    /// Folder of stored mesh decompositions (default .cache/pmsgp, or PMSGP_CACHE_DIR). They
    /// are keyed by the mesh's contents, scale and VHACD parameters, so results never depend on it.
    #[arg(long, global = true, value_name = "DIR")]
    cache_dir: Option<PathBuf>,
    /// Decompose every imported mesh afresh and store nothing (or PMSGP_NO_CACHE=1).
    #[arg(long, global = true)]
    no_cache: bool,
}

impl CacheArgs {
    fn store(self) -> MeshStore {
        MeshStore::resolve(self.cache_dir, self.no_cache, |k| std::env::var(k).ok())
    }
}

/// What every pile-building command takes: the scene and its overrides, and where to write.
#[derive(Args)]
struct PileArgs {
    /// Scene file (TOML), e.g. scenes/high-clutter-household.toml.
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    #[command(flatten)]
    overrides: SceneOverrides,
}

/// A scene's overrides and the output folder (shared by pile, render and run).
#[derive(Args)]
struct SceneOverrides {
    /// Experiment seed; overrides the scene's (or an experiment's) `seed`. Same seed, same
    /// results, byte for byte apart from timings.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    /// Number of objects (1-500); overrides the scene's `objects.count`.
    #[arg(long, value_name = "N")]
    objects: Option<u32>,
    /// Folder of URDF, OBJ or STL files that replaces the scene's object mix.
    #[arg(long, value_name = "DIR")]
    mesh_dir: Option<PathBuf>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

impl SceneOverrides {
    fn request(self, scene: PathBuf, cache: MeshStore) -> PileRequest {
        PileRequest {
            scene,
            seed: self.seed,
            objects: self.objects,
            mesh_dir: self.mesh_dir,
            out: self.out,
            cache,
        }
    }
}

impl PileArgs {
    fn request(self, cache: MeshStore) -> PileRequest {
        self.overrides.request(self.scene, cache)
    }
}

/// The swappable parts of the policies that have them.
#[derive(Args)]
struct PolicyArgs {
    /// Segmenter of the policies that segment: rgbd-grow (classical, the default), oracle
    /// (true masks) or sam-onnx (the default when --sam-encoder is given).
    #[arg(long, value_name = "NAME")]
    segmenter: Option<String>,
    /// SAM's image encoder, ONNX (input 1x3x1024x1024, SAM-normalised), for sam-onnx.
    #[arg(long, value_name = "FILE")]
    sam_encoder: Option<PathBuf>,
    /// SAM's prompt decoder, ONNX, as SAM's own export writes it, for sam-onnx.
    #[arg(long, value_name = "FILE")]
    sam_decoder: Option<PathBuf>,
    /// Grasp detector of the policies that detect: antipodal (model-free, the default) or
    /// grconvnet-onnx (the default when --detector-model is given).
    #[arg(long, value_name = "NAME")]
    detector: Option<String>,
    /// A GR-ConvNet-format ONNX model (1x4x224x224 -> quality, cos, sin, width).
    #[arg(long, value_name = "FILE")]
    detector_model: Option<PathBuf>,
    /// The baselines' centre crop of the home image, pixels, resized to the detector's 224
    /// (default 720; GG-CNN's real-time path used 400).
    #[arg(long, value_name = "PX")]
    crop: Option<u32>,
}

impl PolicyArgs {
    /// A model file picks its back-end unless a name is given.
    fn config(self) -> pmsgp::policy::PolicyConfig {
        pmsgp::policy::PolicyConfig {
            segmenter: self.segmenter.unwrap_or_else(|| {
                if self.sam_encoder.is_some() {
                    "sam-onnx"
                } else {
                    "rgbd-grow"
                }
                .into()
            }),
            detector: self.detector.unwrap_or_else(|| {
                if self.detector_model.is_some() {
                    "grconvnet-onnx"
                } else {
                    "antipodal"
                }
                .into()
            }),
            models: pmsgp::onnx::ModelFiles {
                sam_encoder: self.sam_encoder,
                sam_decoder: self.sam_decoder,
                detector_model: self.detector_model,
            },
            crop: self.crop,
        }
    }
}

// `run`'s variant is large (every flag of a run); the value is built once per process.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Drop a scene's objects on the table, settle them, and write DIR/pile.json (plus the
    /// resolved scene as DIR/scene.toml).
    Pile(PileCommand),
    /// Settle a scene's pile and write what the eye-in-hand camera sees at its home pose:
    /// DIR/rgb.png, DIR/depth.npy (f32 metres, what the policy sees), DIR/depth.png (16-bit
    /// millimetres, the sensor's raw output), DIR/instances.png (16-bit ids, 0 = table) and
    /// DIR/camera.json (intrinsics and world_from_camera).
    Render(RenderArgs),
    /// Run trials of a policy on a scene by the clearing protocol and write DIR/attempts.csv (a
    /// row per attempt), DIR/trials.csv (a row per trial), DIR/summary.json (the resolved
    /// configuration and the pooled metrics with 95 % intervals) and DIR/scene.toml.
    Run(RunArgs),
    /// Run the paper's Tables I-V (experiments/table-N.toml, 5 trials each at the paper's
    /// object counts) and write DIR/tables.md (the tables with 95 % intervals, the paper's
    /// figures, Fisher tests against PMSGP and failures by cause), DIR/tables.csv (a row per
    /// table, scene, policy and trial), SVG figures in DIR/plots/ and every run beneath.
    Reproduce(ReproduceArgs),
    /// GSR against clutter: every policy at every object count on one scene; writes
    /// DIR/sweep.csv (GSR with 95 % intervals per policy and count), DIR/sweep.svg and every
    /// run beneath.
    Sweep(SweepArgs),
    /// Read scene and experiment files as a run would (scenes resolved, mesh folders loaded,
    /// policies built with their model files) and write nothing: exit 0 when every file is
    /// usable, 2 naming the first problem.
    Check(CheckArgs),
    /// Print the default value of every scene key, as a scene file.
    Defaults,
    /// Write a grasp-detection dataset labelled by the harness's physics, in Jacquard's layout:
    /// DIR/<group>/<id>_{RGB.png,perfect_depth.tiff,stereo_depth.tiff,mask.png,grasps.txt},
    /// DIR/manifest.csv (a row per image: scene, seed, view, split, candidates, positives) and
    /// DIR/dataset.json (the resolved request).
    Dataset(DatasetArgs),
    /// Score a GR-ConvNet-format ONNX model on a split of a `pmsgp dataset` folder by the paper's
    /// detection accuracy (the top grasp within 30 degrees and over 25 % IoU of a true rectangle),
    /// with a 95 % interval.
    Accuracy(AccuracyArgs),
    /// Merge the folders of `--shard K/N` runs (reproduce, sweep, run --experiment) into what
    /// one run would have written: every run's files, tables.md, tables.csv and plots (or
    /// sweep.csv and sweep.svg). Run it where the shards ran: it reads the same experiment,
    /// scene and model files, and checks that the folders are the N shards of one request made
    /// by this build, every (run, trial) exactly once.
    Merge(MergeArgs),
}

#[derive(Args)]
struct MergeArgs {
    /// The shards' --out folders, one for each K of N.
    #[arg(value_name = "DIR", required = true)]
    shards: Vec<PathBuf>,
    /// Merge although another build of pmsgp made the shards (the builds are recorded in
    /// every summary.json's earlier_builds).
    #[arg(long)]
    any_build: bool,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Args)]
struct PileCommand {
    #[command(flatten)]
    pile: PileArgs,
}

#[derive(Args)]
struct RenderArgs {
    #[command(flatten)]
    pile: PileArgs,
    /// `gpu` (wgpu: Vulkan, or GL; a software driver where there is no GPU) or `cpu` (the
    /// ray-casting reference). Default: gpu, falling back to cpu with a note when no
    /// adapter exists; an explicit `gpu` without an adapter is an error.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    renderer: Option<String>,
    /// Exact depth: turn the sensor model (noise, dropouts, quantisation) off.
    #[arg(long)]
    no_noise: bool,
    /// Keep sensor holes as 0 in depth.npy instead of filling them.
    #[arg(long)]
    raw: bool,
}

#[derive(Args)]
struct RunArgs {
    /// Scene file (TOML), e.g. scenes/mid-clutter.toml.
    #[arg(long, value_name = "FILE", required_unless_present = "experiment")]
    scene: Option<PathBuf>,
    /// An experiment file (experiments/*.toml): its scenes x its policies, each run in
    /// DIR/<scene>/<id>/; instead of --scene and --policy.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scene", "policy", "segmenter", "detector", "sam_encoder", "sam_decoder", "detector_model", "crop", "objects", "mesh_dir", "debug_dir"])]
    experiment: Option<PathBuf>,
    #[command(flatten)]
    overrides: SceneOverrides,
    /// Policy by registry name: oracle, pmsgp, pmsgp-no-tva, pmsgp-no-cps, pmsgp-no-msp,
    /// pmsgp-no-gac, pmsgp-no-ogr, quality-argmax, dexnet4-style, graspnet-planar-style,
    /// mask-guided, random-antipodal.
    #[arg(long, value_name = "NAME", required_unless_present = "experiment")]
    policy: Option<String>,
    #[command(flatten)]
    parts: PolicyArgs,
    /// Trials, each a fresh pile seeded from the experiment seed and the trial index
    /// (default 5, or the experiment's).
    #[arg(long, value_name = "N")]
    trials: Option<u32>,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    renderer: Option<String>,
    /// Carry on a run that was interrupted (even by kill -9) in the same --out: finished
    /// trials are kept, unfinished ones run again; no row is lost or written twice.
    #[arg(long)]
    resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    resume_any_build: bool,
    /// Write a picture of every plan here (pmsgp and its ablations): the aligned view with
    /// M_f and M_r outlined and the CPS prompts; the candidates, MGA's survivors and g*.
    #[arg(long, value_name = "DIR")]
    debug_dir: Option<PathBuf>,
    /// Run only shard K of N (K from 0) of the request's (run, trial) units into --out, with
    /// a manifest (shard.json) for `pmsgp merge`; the units are dealt out by pile size, so
    /// the shards take about as long.
    #[arg(long, value_name = "K/N", requires = "experiment")]
    shard: Option<String>,
}

#[derive(Args)]
struct ReproduceArgs {
    /// A quick run (2 trials, a fifth of each scene's objects): minutes instead of hours,
    /// for CI; tables.md says so.
    #[arg(long)]
    quick: bool,
    /// Only these tables, e.g. I,III (or 1,3).
    #[arg(long, value_name = "TABLES")]
    only: Option<String>,
    /// Carry on an interrupted reproduction in the same --out (finished trials are kept).
    #[arg(long)]
    resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    resume_any_build: bool,
    /// The folder of table-1.toml ... table-5.toml.
    #[arg(long, value_name = "DIR", default_value = "experiments")]
    experiments: PathBuf,
    /// Score Table I's networks (the Acc column) on this `pmsgp dataset` folder instead of the
    /// one its experiment file names (the same split).
    #[arg(long, value_name = "DIR")]
    acc_dataset: Option<PathBuf>,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    renderer: Option<String>,
    /// Run only shard K of N (K from 0) of the request's (run, trial) units into --out, with
    /// a manifest (shard.json) for `pmsgp merge`; the units are dealt out by pile size, so
    /// the shards take about as long.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Args)]
struct SweepArgs {
    /// Scene file (TOML); its object count is replaced by each density.
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// Policies by registry name, comma-separated.
    #[arg(long, value_name = "A,B,...", value_delimiter = ',', required = true)]
    policies: Vec<String>,
    /// Object counts, comma-separated, e.g. 10,20,50,100.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', required = true)]
    densities: Vec<u32>,
    /// Trials per policy and count.
    #[arg(long, value_name = "N", default_value_t = 5)]
    trials: u32,
    /// Experiment seed; overrides the scene's `seed`.
    #[arg(long, value_name = "N")]
    seed: Option<u64>,
    #[command(flatten)]
    parts: PolicyArgs,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    renderer: Option<String>,
    /// Carry on an interrupted sweep in the same --out.
    #[arg(long)]
    resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    resume_any_build: bool,
    /// Run only shard K of N (K from 0) of the request's (run, trial) units into --out, with
    /// a manifest (shard.json) for `pmsgp merge`; the units are dealt out by pile size, so
    /// the shards take about as long.
    #[arg(long, value_name = "K/N")]
    shard: Option<String>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

#[derive(Args)]
struct AccuracyArgs {
    /// The model (1 x 4 x 224 x 224 input; quality, cos, sin, width outputs).
    #[arg(long, value_name = "FILE")]
    model: PathBuf,
    /// A folder written by `pmsgp dataset`.
    #[arg(long, value_name = "DIR")]
    dataset: PathBuf,
    /// Which split: train, test or objects.
    #[arg(long, value_name = "NAME", default_value = "test")]
    split: String,
    /// Depth given to the model: stereo (the sensor model's, what policies see) or perfect.
    #[arg(long, value_name = "KIND", default_value = "stereo", value_parser = ["stereo", "perfect"])]
    depth: String,
    /// Count images without a positive rectangle as misses instead of leaving them out.
    #[arg(long)]
    include_empty: bool,
    /// Write a row per image (id, correct, the top grasp) to this CSV.
    #[arg(long, value_name = "FILE")]
    per_image: Option<PathBuf>,
    /// Write the result as JSON to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

#[derive(Args)]
struct CheckArgs {
    /// Scene or experiment files (an experiment has `[[policies]]`).
    #[arg(value_name = "FILE", required = true)]
    files: Vec<PathBuf>,
}

#[derive(Args)]
struct DatasetArgs {
    /// Scene files, comma-separated; images go round them in turn.
    #[arg(long, value_name = "FILE,FILE,...", value_delimiter = ',', required = true)]
    scenes: Vec<PathBuf>,
    /// Images of procedural objects (the train and test splits).
    #[arg(long, value_name = "N")]
    images: u32,
    /// Dataset seed: every image's scene, view and candidates derive from it and the image's
    /// index.
    #[arg(long, value_name = "N", default_value_t = 0)]
    seed: u64,
    /// Folder of URDF, OBJ or STL files for the `objects` split (imported objects, never
    /// trained on).
    #[arg(long, value_name = "DIR")]
    mesh_dir: Option<PathBuf>,
    /// Images of imported objects; default a tenth of --images when --mesh-dir is given.
    #[arg(long, value_name = "N", requires = "mesh_dir")]
    mesh_images: Option<u32>,
    /// Candidate grasps executed per image.
    #[arg(long, value_name = "N", default_value_t = DatasetSpec::default().candidates)]
    candidates: u32,
    /// Side of the written images, pixels (224: the networks' input; 1024: Jacquard's, for its
    /// public loaders).
    #[arg(long, value_name = "PX", default_value_t = DatasetSpec::default().image_size)]
    image_size: u32,
    /// Share of lone-object (Cornell-like) images; the rest are piles at the scenes' densities.
    #[arg(long, value_name = "F", default_value_t = DatasetSpec::default().lone_fraction)]
    lone_fraction: f64,
    /// Share of images seen as PMSGP's aligned block; the rest are the baselines' home crop.
    #[arg(long, value_name = "F", default_value_t = DatasetSpec::default().aligned_fraction)]
    aligned_fraction: f64,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    renderer: Option<String>,
    /// Carry on an interrupted dataset in the same --out (same request and build).
    #[arg(long)]
    resume: bool,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

fn renderer_choice(name: Option<&str>) -> RendererChoice {
    match name {
        Some("gpu") => RendererChoice::Gpu,
        Some(_) => RendererChoice::Cpu,
        None => RendererChoice::Auto,
    }
}

fn main() -> ExitCode {
    // The last line of defence: a panic anywhere (a bug) is one line and exit 1, not a
    // backtrace; RUST_BACKTRACE=1 shows it as usual.
    let outcome = if std::env::var_os("RUST_BACKTRACE").is_some() {
        Ok(run())
    } else {
        pmsgp::guard::catch(run)
    };
    match outcome {
        Ok(Ok(())) => ExitCode::SUCCESS,
        Ok(Err(e)) => {
            let input = e.downcast_ref::<pmsgp::Error>().is_some_and(|e| e.is_input_error());
            // Messages quote what the user gave; a 200 kB value is still one readable line.
            eprintln!("error: {}", pmsgp::error::shorten(format!("{e:#}"), 1500));
            ExitCode::from(if input { 2 } else { 1 })
        }
        Err(p) => {
            eprintln!("error: internal error (a bug in pmsgp; please report it): panicked: {p}");
            ExitCode::from(1)
        }
    }
}

/// Prints notes once each, in order (runs of one mesh folder share its notes).
fn print_notes<'a>(notes: impl IntoIterator<Item = &'a String>) {
    let mut seen = std::collections::BTreeSet::new();
    for n in notes {
        if seen.insert(n.as_str()) {
            eprintln!("note: {n}");
        }
    }
}

fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let store = cli.cache.store();
    match cli.command {
        Command::Pile(args) => pile_command(args, store)?,
        Command::Render(args) => render_command(args, store)?,
        Command::Run(args) => run_command(args, store)?,
        Command::Reproduce(args) => reproduce_command(args, store)?,
        Command::Sweep(args) => sweep_command(args, store)?,
        Command::Dataset(args) => dataset_command(args, store)?,
        Command::Accuracy(args) => accuracy_command(args)?,
        Command::Check(args) => check_command(args, &store)?,
        Command::Merge(args) => merge_command(args, store)?,
        Command::Defaults => {
            let text = toml::to_string(&pmsgp::scene::SceneSpec::default()).context("serialising defaults")?;
            println!("# Every scene key at its default (documented in src/scene/spec.rs).");
            println!("# objects.mix defaults to all four categories with weight 1; objects.mesh_dir to none.");
            print!("{text}");
        }
    }
    Ok(())
}

fn pile_command(PileCommand { pile: args }: PileCommand, store: MeshStore) -> anyhow::Result<()> {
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

fn render_command(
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

fn run_command(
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
        anyhow::bail!("give --scene and --policy, or --experiment");
    };
    let req = RunRequest {
        pile: overrides.request(scene, store),
        policy,
        policy_config: parts.config(),
        trials: trials.unwrap_or(5),
        renderer,
        debug_dir,
        resume,
        resume_any_build,
    };
    let bar = progress_bar();
    let done = run::run(&req, &mut |p| show_progress(&bar, p))?;
    bar.finish_and_clear();
    print_notes(&done.notes);
    print_run(&done);
    Ok(())
}

fn reproduce_command(
    ReproduceArgs {
        quick,
        only,
        resume,
        resume_any_build,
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

fn print_reproduce(done: &reproduce::ReproduceOutcome) {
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

fn sweep_command(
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

fn print_sweep(done: &sweep::SweepOutcome) {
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
fn print_shard(done: &run::ShardOutcome) {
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

fn merge_command(MergeArgs { shards, any_build, out }: MergeArgs, store: MeshStore) -> anyhow::Result<()> {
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

fn accuracy_command(
    AccuracyArgs {
        model,
        dataset,
        split,
        depth,
        include_empty,
        per_image,
        json,
    }: AccuracyArgs,
) -> anyhow::Result<()> {
    let req = pmsgp::commands::accuracy::AccuracyRequest {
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
        done.model.display()
    );
    Ok(())
}

fn check_command(CheckArgs { files }: CheckArgs, store: &MeshStore) -> anyhow::Result<()> {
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
fn command_line() -> String {
    let mut args = std::env::args();
    let program = args.next().map(|_| "pmsgp".to_string()).unwrap_or_default();
    std::iter::once(program).chain(args).collect::<Vec<_>>().join(" ")
}

/// A bar over trials on stderr; hidden when stderr is not a terminal (CI logs, pipes).
fn print_run(done: &run::RunOutcome) {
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
fn dataset_command(args: DatasetArgs, store: MeshStore) -> anyhow::Result<()> {
    let req = DatasetRequest {
        mesh_images: args.mesh_images.unwrap_or(if args.mesh_dir.is_some() {
            args.images.div_ceil(10)
        } else {
            0
        }),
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
        dataset::Progress::Started { images, resumed } => {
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
    let made = done.images - done.resumed;
    println!(
        "{} images ({} made now, {} resumed), {} of {} candidates lifted their object; {:.2} images/s [{} {}] -> {}",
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

fn progress_bar() -> indicatif::ProgressBar {
    progress_bar_with("{elapsed_precise} [{bar:30}] trial {pos}/{len} {msg}")
}

fn progress_bar_with(template: &str) -> indicatif::ProgressBar {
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

fn show_progress(bar: &indicatif::ProgressBar, p: Progress) {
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
