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
    tune_allocator();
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

/// Keeps freed memory in the process for the next view. A view's buffers (a 1280x720 frame's
/// colour, depth and ids, the sensor's draws, the policies' resampled maps) are megabytes each,
/// allocated and freed per view; glibc serves blocks that large with `mmap` and gives them back
/// on `free` (or trims the heap under them), so every view paid the kernel for fresh zeroed
/// pages: half of a full frame's 5.6 ms read-back was page faults (`benches/render.rs`
/// `gpu_table_only_full`, 2026-12-25: 2.2 ms with these settings). Allocations up to 32 MiB
/// (glibc's largest allowed threshold) come from the heap, and the heap is not trimmed below
/// 1 GiB of free space; the process's footprint stays at its peak instead of shrinking. No
/// result depends on where memory comes from.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only sets allocator parameters; it is called before any thread starts.
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 1 << 30);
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

/// The error's message with the library's value names as the flags that give them: the library
/// names a value (`image_size: ...` leading an [`pmsgp::Error::Argument`], or `` `detector_model=` ``
/// inside any message: backticks around a name and `=`, which no name of a user's thing ends with),
/// the command line shows `--image-size: ...` and `--detector-model`. A name that is no flag of
/// this CLI stays as it is.
fn as_flags(e: &anyhow::Error) -> String {
    let cli = <Cli as clap::CommandFactory>::command();
    let flags: Vec<String> = cli
        .get_arguments()
        .chain(cli.get_subcommands().flat_map(|c| c.get_arguments()))
        .filter_map(|a| a.get_long().map(str::to_owned))
        .collect();
    let is_flag = |name: &str| flags.iter().any(|f| *f == name.replace('_', "-"));
    let mut full = format!("{e:#}");
    if let Some(pmsgp::Error::Argument { name, message }) = e.downcast_ref::<pmsgp::Error>() {
        if is_flag(name) {
            let flag = name.replace('_', "-");
            full = full.replacen(&format!("{name}: {message}"), &format!("--{flag}: {message}"), 1);
        }
    }
    backticked_as_flags(&full, is_flag)
}

/// Each `` `name=` `` in `text` for which `is_flag(name)` holds, as `--name` (underscores as
/// dashes). Backticks around anything else (a policy's name, a file's key) stay as they are.
fn backticked_as_flags(text: &str, is_flag: impl Fn(&str) -> bool) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while let Some(open) = rest.find('`') {
        let Some(len) = rest[open + 1..].find('`') else { break };
        let quoted = &rest[open + 1..open + 1 + len];
        out.push_str(&rest[..open]);
        let name = quoted.strip_suffix('=').unwrap_or("");
        if !name.is_empty() && name.chars().all(|c| c.is_ascii_lowercase() || c == '_') && is_flag(name) {
            out.push_str("--");
            out.push_str(&name.replace('_', "-"));
        } else {
            out.push_str(&rest[open..open + len + 2]);
        }
        rest = &rest[open + len + 2..];
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::backticked_as_flags;

    #[test]
    fn backticked_value_names_become_flags_and_nothing_else_changes() {
        let is_flag = |n: &str| matches!(n, "detector_model" | "renderer");
        assert_eq!(
            backticked_as_flags("needs `detector_model=`; or (`renderer=` cpu)", is_flag),
            "needs --detector-model; or (--renderer cpu)"
        );
        // A name without `=` (a user's policy called `renderer`, a file's key), not a flag, not
        // a plain name, or an unclosed quote: left as written.
        let kept = "unknown policy `renderer`; `trial=` x `a-b=` `Z=` `=` `";
        assert_eq!(backticked_as_flags(kept, is_flag), kept);
    }
}
