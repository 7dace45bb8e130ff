//! The command line: what each command takes, as clap parses it, and how raw arguments turn
//! into the library's requests.

use clap::{Args, Parser, Subcommand};
use pmsgp::catalog::store::MeshStore;
use pmsgp::dataset::DatasetSpec;
use pmsgp::pile::PileRequest;
use pmsgp::render::RendererChoice;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "pmsgp",
    version,
    about = "Simulation harness for PMSGP and baseline grasping policies in dense clutter"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) command: Command,
    #[command(flatten)]
    pub(crate) cache: CacheArgs,
    /// Where the networks run (every command that loads one): `cpu`, `cuda` (ONNX Runtime's
    /// CUDA provider; scripts/setup.sh installs the GPU runtime where it finds an NVIDIA
    /// driver), or `auto`, the default: cuda where that runtime is installed and a GPU is
    /// there, else cpu. summary.json records which ran.
    #[arg(long, global = true, value_name = "NAME", value_parser = pmsgp::onnx::Provider::NAMES, default_value = "auto")]
    pub(crate) ort_provider: String,
}

/// Where imported meshes' convex decompositions are kept between runs (every command).
#[derive(Args)]
pub(crate) struct CacheArgs {
    /// Folder of stored mesh decompositions (default .cache/pmsgp, or PMSGP_CACHE_DIR). They
    /// are keyed by the mesh's contents, scale and VHACD parameters, so results never depend on it.
    #[arg(long, global = true, value_name = "DIR")]
    pub(crate) cache_dir: Option<PathBuf>,
    /// Decompose every imported mesh afresh and store nothing (or PMSGP_NO_CACHE=1).
    #[arg(long, global = true)]
    pub(crate) no_cache: bool,
}

impl CacheArgs {
    pub(crate) fn store(self) -> MeshStore {
        MeshStore::resolve(self.cache_dir, self.no_cache, |k| std::env::var(k).ok())
    }
}

/// What every pile-building command takes: the scene and its overrides, and where to write.
#[derive(Args)]
pub(crate) struct PileArgs {
    /// Scene file (TOML), e.g. scenes/high-clutter-household.toml.
    #[arg(long, value_name = "FILE")]
    pub(crate) scene: PathBuf,
    #[command(flatten)]
    pub(crate) overrides: SceneOverrides,
}

/// A scene's overrides and the output folder (shared by pile, render and run).
#[derive(Args)]
pub(crate) struct SceneOverrides {
    /// Experiment seed; overrides the scene's (or an experiment's) `seed`. Same seed, same
    /// results, byte for byte apart from timings.
    #[arg(long, value_name = "N")]
    pub(crate) seed: Option<u64>,
    /// Number of objects (1-500); overrides the scene's `objects.count`.
    #[arg(long, value_name = "N")]
    pub(crate) objects: Option<u32>,
    /// Folder of URDF, OBJ or STL files that replaces the scene's object mix.
    #[arg(long, value_name = "DIR")]
    pub(crate) mesh_dir: Option<PathBuf>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
}

impl SceneOverrides {
    pub(crate) fn request(self, scene: PathBuf, cache: MeshStore) -> PileRequest {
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
    pub(crate) fn request(self, cache: MeshStore) -> PileRequest {
        self.overrides.request(self.scene, cache)
    }
}

/// The swappable parts of the policies that have them.
#[derive(Args)]
pub(crate) struct PolicyArgs {
    /// Segmenter of the policies that segment: rgbd-grow (classical, the default), oracle
    /// (true masks) or sam-onnx (the default when --sam-encoder is given).
    #[arg(long, value_name = "NAME")]
    pub(crate) segmenter: Option<String>,
    /// SAM's image encoder, ONNX (input 1x3x1024x1024, SAM-normalised), for sam-onnx.
    #[arg(long, value_name = "FILE")]
    pub(crate) sam_encoder: Option<PathBuf>,
    /// SAM's prompt decoder, ONNX, as SAM's own export writes it, for sam-onnx.
    #[arg(long, value_name = "FILE")]
    pub(crate) sam_decoder: Option<PathBuf>,
    /// Grasp detector of the policies that detect: antipodal (model-free, the default) or
    /// grconvnet-onnx (the default when --detector-model is given).
    #[arg(long, value_name = "NAME")]
    pub(crate) detector: Option<String>,
    /// A GR-ConvNet-format ONNX model (1x4x224x224 -> quality, cos, sin, width).
    #[arg(long, value_name = "FILE")]
    pub(crate) detector_model: Option<PathBuf>,
    /// The side of the squares, pixels, that the baselines cover the home image with, each
    /// resized to the detector's 224 (default 720: two squares; GG-CNN's real-time path used 400).
    #[arg(long, value_name = "PX")]
    pub(crate) crop: Option<u32>,
}

impl PolicyArgs {
    /// A model file picks its back-end unless a name is given.
    pub(crate) fn config(self) -> pmsgp::policy::PolicyConfig {
        pmsgp::policy::PolicyConfig::resolve(
            self.segmenter,
            self.detector,
            pmsgp::onnx::ModelFiles {
                sam_encoder: self.sam_encoder,
                sam_decoder: self.sam_decoder,
                detector_model: self.detector_model,
            },
            self.crop,
        )
    }
}

// `run`'s variant is large (every flag of a run); the value is built once per process.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
pub(crate) enum Command {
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
    /// DIR/<group>/<id>_{RGB.png,perfect_depth.tiff,stereo_depth.tiff,mask.png,ignore.png,grasps.txt},
    /// DIR/manifest.csv (a row per image: scene, seed, view, split, candidates, positives) and
    /// DIR/dataset.json (the resolved request).
    Dataset(DatasetArgs),
    /// Score a grasp detector (a GR-ConvNet-format ONNX model, or the model-free `antipodal`) on
    /// a split of a `pmsgp dataset` folder by the paper's detection accuracy (the top grasp
    /// within 30 degrees and over 25 % IoU of a true rectangle), with a 95 % interval.
    Accuracy(AccuracyArgs),
    /// Merge the folders of `--shard K/N` runs (reproduce, sweep, run --experiment) into what
    /// one run would have written: every run's files, tables.md, tables.csv and plots (or
    /// sweep.csv and sweep.svg). Run it where the shards ran: it reads the same experiment,
    /// scene and model files, and checks that the folders are the N shards of one request made
    /// by this build, every (run, trial) exactly once.
    Merge(MergeArgs),
}

#[derive(Args)]
pub(crate) struct MergeArgs {
    /// The shards' --out folders, one for each K of N.
    #[arg(value_name = "DIR", required = true)]
    pub(crate) shards: Vec<PathBuf>,
    /// Merge although another build of pmsgp made the shards (the builds are recorded in
    /// every summary.json's earlier_builds).
    #[arg(long)]
    pub(crate) any_build: bool,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
}

#[derive(Args)]
pub(crate) struct PileCommand {
    #[command(flatten)]
    pub(crate) pile: PileArgs,
}

#[derive(Args)]
pub(crate) struct RenderArgs {
    #[command(flatten)]
    pub(crate) pile: PileArgs,
    /// `gpu` (wgpu: Vulkan, or GL; a software driver where there is no GPU) or `cpu` (the
    /// ray-casting reference). Default: gpu, falling back to cpu with a note when no
    /// adapter exists; an explicit `gpu` without an adapter is an error.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    pub(crate) renderer: Option<String>,
    /// Exact depth: turn the sensor model (noise, dropouts, quantisation) off.
    #[arg(long)]
    pub(crate) no_noise: bool,
    /// Keep sensor holes as 0 in depth.npy instead of filling them.
    #[arg(long)]
    pub(crate) raw: bool,
}

#[derive(Args)]
pub(crate) struct RunArgs {
    /// Scene file (TOML), e.g. scenes/mid-clutter.toml.
    #[arg(long, value_name = "FILE", required_unless_present = "experiment")]
    pub(crate) scene: Option<PathBuf>,
    /// An experiment file (experiments/*.toml): its scenes x its policies, each run in
    /// DIR/<scene>/<id>/; instead of --scene and --policy.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["scene", "policy", "segmenter", "detector", "sam_encoder", "sam_decoder", "detector_model", "crop", "objects", "mesh_dir", "debug_dir"])]
    pub(crate) experiment: Option<PathBuf>,
    #[command(flatten)]
    pub(crate) overrides: SceneOverrides,
    /// Policy by registry name: oracle, pmsgp, pmsgp-no-tva, pmsgp-no-cps, pmsgp-no-msp,
    /// pmsgp-no-gac, pmsgp-no-ogr, quality-argmax, dexnet4-style, graspnet-planar-style,
    /// mask-guided, random-antipodal.
    #[arg(long, value_name = "NAME", required_unless_present = "experiment")]
    pub(crate) policy: Option<String>,
    #[command(flatten)]
    pub(crate) parts: PolicyArgs,
    /// Trials, each a fresh pile seeded from the experiment seed and the trial index
    /// (default 5, or the experiment's).
    #[arg(long, value_name = "N")]
    pub(crate) trials: Option<u32>,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    pub(crate) renderer: Option<String>,
    /// Carry on a run that was interrupted (even by kill -9) in the same --out: finished
    /// trials are kept, unfinished ones run again; no row is lost or written twice.
    #[arg(long)]
    pub(crate) resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    pub(crate) resume_any_build: bool,
    /// With --resume: a folder that holds another run (a model or object file whose contents
    /// changed, or another build without --resume-any-build; for `run --scene`, also another
    /// scene or policy configuration) is run again from its first trial instead of refused; a
    /// note names each. With --resume-any-build, a new model file reruns only the rows that use
    /// it. The experiment files themselves must be unchanged, and a shard (--shard) whose
    /// request changed is still refused.
    #[arg(long, requires = "resume")]
    pub(crate) rerun_changed: bool,
    /// Write a picture of every plan here (pmsgp and its ablations): the aligned view with
    /// M_f and M_r outlined and the CPS prompts; the candidates, MGA's survivors and g*.
    #[arg(long, value_name = "DIR")]
    pub(crate) debug_dir: Option<PathBuf>,
    /// With --experiment: run only shard K of N (K from 0) of the request's (run, trial)
    /// units into --out, with a manifest (shard.json) for `pmsgp merge`; the units are dealt
    /// out by pile size, so the shards take about as long.
    // "With --experiment" is checked in `run_command`: clap's `requires = "experiment"` let
    // `--scene` runs through whole.
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,
}

#[derive(Args)]
pub(crate) struct ReproduceArgs {
    /// A quick run (2 trials, a fifth of each scene's objects): minutes instead of hours,
    /// for CI; tables.md says so.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Only these tables, e.g. I,III (or 1,3).
    #[arg(long, value_name = "TABLES")]
    pub(crate) only: Option<String>,
    /// Carry on an interrupted reproduction in the same --out (finished trials are kept).
    #[arg(long)]
    pub(crate) resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    pub(crate) resume_any_build: bool,
    /// With --resume: a folder that holds another run (a model or object file whose contents
    /// changed, or another build without --resume-any-build; for `run --scene`, also another
    /// scene or policy configuration) is run again from its first trial instead of refused; a
    /// note names each. With --resume-any-build, a new model file reruns only the rows that use
    /// it. The experiment files themselves must be unchanged, and a shard (--shard) whose
    /// request changed is still refused.
    #[arg(long, requires = "resume")]
    pub(crate) rerun_changed: bool,
    /// The folder of table-1.toml ... table-5.toml.
    #[arg(long, value_name = "DIR", default_value = "experiments")]
    pub(crate) experiments: PathBuf,
    /// Score Table I's networks (the Acc column) on this `pmsgp dataset` folder instead of the
    /// one its experiment file names (the same split).
    #[arg(long, value_name = "DIR")]
    pub(crate) acc_dataset: Option<PathBuf>,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    pub(crate) renderer: Option<String>,
    /// Run only shard K of N (K from 0) of the request's (run, trial) units into --out, with
    /// a manifest (shard.json) for `pmsgp merge`; the units are dealt out by pile size, so
    /// the shards take about as long.
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
}

#[derive(Args)]
pub(crate) struct SweepArgs {
    /// Scene file (TOML); its object count is replaced by each density.
    #[arg(long, value_name = "FILE")]
    pub(crate) scene: PathBuf,
    /// Policies by registry name, comma-separated.
    #[arg(long, value_name = "A,B,...", value_delimiter = ',', required = true)]
    pub(crate) policies: Vec<String>,
    /// Object counts, comma-separated, e.g. 10,20,50,100.
    #[arg(long, value_name = "N,N,...", value_delimiter = ',', required = true)]
    pub(crate) densities: Vec<u32>,
    /// Trials per policy and count.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub(crate) trials: u32,
    /// Experiment seed; overrides the scene's `seed`.
    #[arg(long, value_name = "N")]
    pub(crate) seed: Option<u64>,
    #[command(flatten)]
    pub(crate) parts: PolicyArgs,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    pub(crate) renderer: Option<String>,
    /// Carry on an interrupted sweep in the same --out.
    #[arg(long)]
    pub(crate) resume: bool,
    /// With --resume: carry on although another build of pmsgp made the finished trials;
    /// the builds are recorded in trials/run.json and summary.json.
    #[arg(long, requires = "resume")]
    pub(crate) resume_any_build: bool,
    /// Run only shard K of N (K from 0) of the request's (run, trial) units into --out, with
    /// a manifest (shard.json) for `pmsgp merge`; the units are dealt out by pile size, so
    /// the shards take about as long.
    #[arg(long, value_name = "K/N")]
    pub(crate) shard: Option<String>,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
}

#[derive(Args)]
pub(crate) struct AccuracyArgs {
    /// The model (1 x 4 x 224 x 224 input; quality, cos, sin, width outputs), run by
    /// `grconvnet-onnx`.
    #[arg(long, value_name = "FILE", required_unless_present = "detector")]
    pub(crate) model: Option<PathBuf>,
    /// A registered detector instead of a model file: `antipodal` (model-free), the reference
    /// a network's Acc can be read against.
    #[arg(long, value_name = "NAME")]
    pub(crate) detector: Option<String>,
    /// A folder written by `pmsgp dataset`.
    #[arg(long, value_name = "DIR")]
    pub(crate) dataset: PathBuf,
    /// Which split: train, test or objects.
    #[arg(long, value_name = "NAME", default_value = "test")]
    pub(crate) split: String,
    /// Depth given to the model: stereo (the sensor model's, what policies see) or perfect.
    #[arg(long, value_name = "KIND", default_value = "stereo", value_parser = ["stereo", "perfect"])]
    pub(crate) depth: String,
    /// Count images without a positive rectangle as misses instead of leaving them out.
    #[arg(long)]
    pub(crate) include_empty: bool,
    /// Write a row per image (id, correct, the top grasp) to this CSV.
    #[arg(long, value_name = "FILE")]
    pub(crate) per_image: Option<PathBuf>,
    /// Write the result as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub(crate) json: Option<PathBuf>,
}

#[derive(Args)]
pub(crate) struct CheckArgs {
    /// Scene or experiment files (an experiment has `[[policies]]`).
    #[arg(value_name = "FILE", required = true)]
    pub(crate) files: Vec<PathBuf>,
}

#[derive(Args)]
pub(crate) struct DatasetArgs {
    /// Scene files, comma-separated; images go round them in turn.
    #[arg(long, value_name = "FILE,FILE,...", value_delimiter = ',', required = true)]
    pub(crate) scenes: Vec<PathBuf>,
    /// Images of procedural objects (the train and test splits).
    #[arg(long, value_name = "N")]
    pub(crate) images: u32,
    /// Dataset seed: every image's scene, view and candidates derive from it and the image's
    /// index.
    #[arg(long, value_name = "N", default_value_t = 0)]
    pub(crate) seed: u64,
    /// Folder of URDF, OBJ or STL files for the `objects` split (imported objects, never
    /// trained on).
    #[arg(long, value_name = "DIR")]
    pub(crate) mesh_dir: Option<PathBuf>,
    /// Images of imported objects; default a tenth of --images when --mesh-dir is given.
    #[arg(long, value_name = "N", requires = "mesh_dir")]
    pub(crate) mesh_images: Option<u32>,
    /// The imported images' split: `objects` (never trained on), or `train` to split them into
    /// train and test by scene seed as the procedural ones (a mesh folder to train on).
    #[arg(long, value_name = "SPLIT", value_parser = ["objects", "train"], requires = "mesh_dir")]
    pub(crate) mesh_split: Option<String>,
    /// Candidate grasps executed per labelled object (a home view labels the objects that
    /// cover 90 % of its object pixels, an aligned view its target).
    #[arg(long, value_name = "N", default_value_t = DatasetSpec::default().candidates)]
    pub(crate) candidates: u32,
    /// Side of the written images, pixels (224: the networks' input; 1024: Jacquard's, for its
    /// public loaders).
    #[arg(long, value_name = "PX", default_value_t = DatasetSpec::default().image_size)]
    pub(crate) image_size: u32,
    /// Share of lone-object (Cornell-like) images; the rest are piles at the scenes' densities.
    #[arg(long, value_name = "F", default_value_t = DatasetSpec::default().lone_fraction)]
    pub(crate) lone_fraction: f64,
    /// Share of images seen as PMSGP's aligned block; the rest are the baselines' home crop.
    #[arg(long, value_name = "F", default_value_t = DatasetSpec::default().aligned_fraction)]
    pub(crate) aligned_fraction: f64,
    /// `gpu` or `cpu`; default gpu, falling back to cpu with a note when no adapter exists.
    #[arg(long, value_name = "NAME", value_parser = ["gpu", "cpu"])]
    pub(crate) renderer: Option<String>,
    /// Carry on an interrupted dataset in the same --out (same request and build).
    #[arg(long)]
    pub(crate) resume: bool,
    /// Output folder, created if missing.
    #[arg(long, value_name = "DIR")]
    pub(crate) out: PathBuf,
}

pub(crate) fn renderer_choice(name: Option<&str>) -> RendererChoice {
    match name {
        Some("gpu") => RendererChoice::Gpu,
        Some(_) => RendererChoice::Cpu,
        None => RendererChoice::Auto,
    }
}
