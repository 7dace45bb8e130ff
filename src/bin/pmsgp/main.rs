//! The `pmsgp` binary: parses arguments, hands each command to its function in
//! [`commands`], and maps errors to exit codes (2 for bad input, 1 for internal failures).
//! [`args`] holds what each command takes.

mod args;
mod commands;

use anyhow::Context as _;
use args::{Cli, Command};
use clap::Parser as _;
use commands::*;
use std::process::ExitCode;

fn main() -> ExitCode {
    pmsgp::render::prepare_environment();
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
            eprintln!("error: {}", pmsgp::error::shorten(as_flags(&e), 1500));
            ExitCode::from(if input { 2 } else { 1 })
        }
        Err(p) => {
            eprintln!("error: internal error (a bug in pmsgp; please report it): panicked: {p}");
            ExitCode::from(1)
        }
    }
}

fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    let store = cli.cache.store();
    pmsgp::onnx::use_provider(cli.ort_provider.parse()?)?;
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

/// The error's message with a request value's name as the flag that gives it: the library names
/// the value (`image_size: ...`), the command line shows `--image-size: ...`.
fn as_flags(e: &anyhow::Error) -> String {
    let full = format!("{e:#}");
    let Some(pmsgp::Error::Argument { name, message }) = e.downcast_ref::<pmsgp::Error>() else {
        return full;
    };
    let flag = name.replace('_', "-");
    let cli = <Cli as clap::CommandFactory>::command();
    let is_flag = cli
        .get_arguments()
        .chain(cli.get_subcommands().flat_map(|c| c.get_arguments()))
        .any(|a| a.get_long() == Some(flag.as_str()));
    if !is_flag {
        return full;
    }
    full.replacen(&format!("{name}: {message}"), &format!("--{flag}: {message}"), 1)
}
