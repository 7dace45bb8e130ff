//! Mutation test of the input files: every committed scene and experiment file, edited at
//! random (seeded) the ways hand-edited files go wrong, through the real binary. Each ends in
//! exit 0 or exit 2 with one line, never a panic, and nothing is written on exit 2.

mod common;
use common::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Values that break a key: other types, out-of-range and non-finite numbers, huge strings.
const VALUES: [&str; 24] = [
    "-1",
    "0",
    "-0.0",
    "1e308",
    "-1e308",
    "1e-300",
    "nan",
    "inf",
    "-inf",
    "4294967296",
    "18446744073709551616",
    "9223372036854775807",
    "\"\"",
    "\"5\"",
    "true",
    "[]",
    "[1, 2, 3, 4]",
    "{}",
    "{ x = 1 }",
    "0.5",
    "1000000",
    "\"../nowhere.toml\"",
    "[\"../scenes/mid-clutter.toml\", 3]",
    "2026-12-15",
];

/// One seeded edit of `text` (bytes: an edit may make it invalid UTF-8).
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> Vec<u8> {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    if lines.is_empty() {
        lines.push(String::new());
    }
    let k = rng.random_range(0..lines.len());
    match rng.random_range(0..9) {
        0 => {
            lines.remove(k);
        }
        1 => {
            let l = lines[k].clone();
            lines.insert(k, l);
        }
        2 => {
            let j = rng.random_range(0..lines.len());
            lines.swap(k, j);
        }
        3 | 4 => {
            // Replace a value (a line's right-hand side, or a word of it) by a bad one.
            let v = VALUES[rng.random_range(0..VALUES.len())];
            if let Some((key, _)) = lines[k].split_once('=') {
                lines[k] = format!("{key}= {v}");
            } else {
                lines.insert(k, format!("seed = {v}"));
            }
        }
        5 => {
            let huge = "x".repeat(rng.random_range(1_000..200_000));
            if let Some((key, _)) = lines[k].split_once('=') {
                lines[k] = format!("{key}= \"{huge}\"");
            } else {
                lines[k] = huge;
            }
        }
        6 => {
            // Invalid UTF-8 in the middle of a line.
            let mut bytes = lines.join("\n").into_bytes();
            let at = rng.random_range(0..=bytes.len());
            bytes.splice(at..at, [0xff, 0xfe, 0xc3]);
            return bytes;
        }
        7 => {
            // A file cut short, as by a crash while saving.
            let bytes = lines.join("\n").into_bytes();
            let at = rng.random_range(0..=bytes.len());
            return bytes[..at].to_vec();
        }
        _ => {
            // A key a table does not have, or a table header broken.
            if rng.random_bool(0.5) {
                lines.insert(k, "no_such_key = 1".into());
            } else {
                lines.insert(k, "[objects".into());
            }
        }
    }
    lines.join("\n").into_bytes()
}

/// Runs pmsgp with a time limit: a mutated file must not make it hang either.
fn pmsgp_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_pmsgp"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the pmsgp binary runs");
    // Read both pipes meanwhile: a child whose output fills a pipe would wait for ever.
    let drain = |mut pipe: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            let _ = pipe.read_to_end(&mut bytes);
            bytes
        })
    };
    let out = drain(Box::new(child.stdout.take().expect("stdout piped")));
    let err = drain(Box::new(child.stderr.take().expect("stderr piped")));
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("waiting for pmsgp") {
            break status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("pmsgp {args:?} ran past {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    Output {
        status,
        stdout: out.join().expect("stdout read"),
        stderr: err.join().expect("stderr read"),
    }
}

/// Exit 0, or exit 2 with one line naming the file; never a panic.
fn check_outcome(o: &Output, what: &str, file: &Path) -> bool {
    let err: String = String::from_utf8_lossy(&o.stderr)
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR") && !l.starts_with("note: "))
        .map(|l| format!("{l}\n"))
        .collect();
    assert!(
        !err.contains("panicked") && !err.contains("RUST_BACKTRACE"),
        "{what}: {err}"
    );
    match o.status.code() {
        Some(0) => true,
        Some(2) => {
            assert_eq!(err.trim_end().lines().count(), 1, "{what}: not one line: {err}");
            assert!(err.len() < 2000, "{what}: a line of {} bytes", err.len());
            // The file itself, a file it names (an experiment's scene), or the flag.
            let named = err.contains(&*file.to_string_lossy()) || err.contains(".toml") || err.contains("--");
            assert!(named, "{what}: names no file: {err}");
            false
        }
        other => panic!("{what}: exit {other:?}: {err}"),
    }
}

/// The committed scenes and experiments, copied side by side (experiments name
/// `../scenes/...`) into `dir`.
fn copy_inputs(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    for sub in ["scenes", "experiments"] {
        std::fs::create_dir_all(dir.join(sub)).unwrap();
        let mut names: Vec<PathBuf> = std::fs::read_dir(repo().join(sub))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        names.sort();
        for p in names {
            let to = dir.join(sub).join(p.file_name().unwrap());
            std::fs::copy(&p, &to).unwrap();
            files.push(to);
        }
    }
    files
}

fn mutations() -> u64 {
    std::env::var("PMSGP_MUTATIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40)
}

#[test]
fn mutated_scene_and_experiment_files_are_checked_or_refused_in_one_line() {
    let d = tempfile::tempdir().unwrap();
    let files = copy_inputs(d.path());
    assert!(files.len() >= 13, "every committed scene and experiment: {files:?}");
    let (mut ok, mut refused) = (0, 0);
    for file in &files {
        let original = std::fs::read_to_string(file).unwrap();
        let mutated = file.with_file_name(format!("mutated-{}", file.file_name().unwrap().to_string_lossy()));
        for m in 0..mutations() {
            let mut rng = ChaCha8Rng::seed_from_u64(0x6d75_7461 ^ m ^ (original.len() as u64) << 20);
            let bytes = mutate(&original, &mut rng);
            std::fs::write(&mutated, &bytes).unwrap();
            let what = format!("check of {} mutation {m}", file.display());
            let o = pmsgp_within(&["check", mutated.to_str().unwrap()], Duration::from_secs(60));
            if check_outcome(&o, &what, &mutated) {
                ok += 1;
            } else {
                refused += 1;
            }
        }
    }
    // Some edits are harmless (a duplicated comment), most are not: both paths are taken.
    assert!(ok > 0 && refused > 0, "{ok} accepted, {refused} refused");
    eprintln!("{ok} mutated files accepted, {refused} refused in one line");
}

#[test]
fn mutated_scenes_build_a_pile_or_are_refused_writing_nothing() {
    let d = tempfile::tempdir().unwrap();
    let files: Vec<PathBuf> = copy_inputs(d.path())
        .into_iter()
        .filter(|f| f.parent().is_some_and(|p| p.ends_with("scenes")))
        .collect();
    let (mut ok, mut refused) = (0, 0);
    for (i, file) in files.iter().enumerate() {
        let original = std::fs::read_to_string(file).unwrap();
        let mutated = file.with_file_name(format!("mutated-{}", file.file_name().unwrap().to_string_lossy()));
        for m in 0..mutations() / 5 {
            let mut rng = ChaCha8Rng::seed_from_u64(0x7069_6c65 ^ (i as u64) << 32 ^ m);
            std::fs::write(&mutated, mutate(&original, &mut rng)).unwrap();
            let out = d.path().join(format!("out-{i}-{m}"));
            let what = format!("pile of {} mutation {m}", file.display());
            let args = [
                "pile",
                "--scene",
                mutated.to_str().unwrap(),
                "--objects",
                "2",
                "--out",
                out.to_str().unwrap(),
            ];
            let o = pmsgp_within(&args, Duration::from_secs(120));
            if check_outcome(&o, &what, &mutated) {
                assert!(out.join("pile.json").is_file(), "{what}: exit 0 without pile.json");
                ok += 1;
            } else {
                assert!(!out.exists(), "{what}: exit 2 but {} was written", out.display());
                refused += 1;
            }
        }
    }
    assert!(ok > 0 && refused > 0, "{ok} accepted, {refused} refused");
    eprintln!("{ok} mutated scenes built a pile, {refused} refused in one line");
}
