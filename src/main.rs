//! The `pmsgp` binary: parses arguments, calls the library, prints, and maps errors to exit
//! codes (2 for bad input, 1 for internal failures).

use anyhow::Context as _;
use clap::{Args, Parser, Subcommand};
use pmsgp::commands::pile::{self, PileRequest};
use pmsgp::commands::render::{self, RenderRequest, RendererChoice};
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
}

/// What every pile-building command takes: the scene and its overrides, and where to write.
#[derive(Args)]
struct PileArgs {
    /// Scene file (TOML), e.g. scenes/high-clutter-household.toml.
    #[arg(long, value_name = "FILE")]
    scene: PathBuf,
    /// Experiment seed; overrides the scene's `seed`. Same seed, same pile, byte for byte.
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

impl From<PileArgs> for PileRequest {
    fn from(a: PileArgs) -> Self {
        PileRequest {
            scene: a.scene,
            seed: a.seed,
            objects: a.objects,
            mesh_dir: a.mesh_dir,
            out: a.out,
        }
    }
}

#[derive(Subcommand)]
enum Command {
    /// Drop a scene's objects on the table, settle them, and write DIR/pile.json (plus the
    /// resolved scene as DIR/scene.toml).
    Pile {
        #[command(flatten)]
        pile: PileArgs,
    },
    /// Settle a scene's pile and write what the eye-in-hand camera sees at its home pose:
    /// DIR/rgb.png, DIR/depth.npy (f32 metres, what the policy sees), DIR/depth.png (16-bit
    /// millimetres, the sensor's raw output), DIR/instances.png (16-bit ids, 0 = table) and
    /// DIR/camera.json (intrinsics and world_from_camera).
    Render {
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
    },
    /// Print the default value of every scene key, as a scene file.
    Defaults,
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let input = e.downcast_ref::<pmsgp::Error>().is_some_and(|e| e.is_input_error());
            eprintln!("error: {e:#}");
            ExitCode::from(if input { 2 } else { 1 })
        }
    }
}

fn run() -> anyhow::Result<()> {
    match Cli::parse().command {
        Command::Pile { pile: args } => {
            let req = PileRequest::from(args);
            let done = pile::run(&req)?;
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
        }
        Command::Render {
            pile: args,
            renderer,
            no_noise,
            raw,
        } => {
            let choice = match renderer.as_deref() {
                Some("gpu") => RendererChoice::Gpu,
                Some(_) => RendererChoice::Cpu,
                None => RendererChoice::Auto,
            };
            let req = RenderRequest {
                pile: args.into(),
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
        }
        Command::Defaults => {
            let text = toml::to_string(&pmsgp::scene::SceneSpec::default()).context("serialising defaults")?;
            println!("# Every scene key at its default (documented in src/scene/spec.rs).");
            println!("# objects.mix defaults to all four categories with weight 1; objects.mesh_dir to none.");
            print!("{text}");
        }
    }
    Ok(())
}
