//! `--shard K/N` and `pmsgp merge` through the real binary: shards merged give the files of one
//! run, the Slurm recipe runs as committed, and merge refuses folders that do not belong
//! together, naming the problem.

mod common;

use common::{csv_without_timing, experiments, pmsgp, read, repo, reproduce, scene, stderr, tables_part};
use std::path::{Path, PathBuf};
use std::process::Output;

/// `pmsgp reproduce --quick --only I` on the test experiments: two runs of 2 trials on 4
/// objects.
fn table_one(exps: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--only", "I"];
    args.extend_from_slice(extra);
    reproduce(exps, out, &args, &[])
}

fn ok(o: &Output) -> String {
    assert!(o.status.success(), "{}", stderr(o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn merge(shards: &[&Path], out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["merge"];
    args.extend(shards.iter().map(|s| s.to_str().unwrap()));
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    args.extend_from_slice(extra);
    pmsgp(&args, &[])
}

/// Exit 2 with one line naming every one of `names`, and nothing at `out`.
fn refused(o: &Output, out: &Path, names: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line: {err}");
    for n in names {
        assert!(err.contains(n), "{n:?} missing from {err}");
    }
    assert!(!out.exists(), "{} written", out.display());
}

const RUNS: [&str; 2] = ["table-1/mid-clutter/random", "table-1/mid-clutter/pmsgp"];

/// The units (run, trial) a shard's manifest lists.
fn units(shard: &Path) -> Vec<(String, u64)> {
    let m: serde_json::Value = serde_json::from_str(&read(&shard.join("shard.json"))).unwrap();
    m["units"]
        .as_array()
        .unwrap()
        .iter()
        .map(|u| (u["run"].as_str().unwrap().to_string(), u["trial"].as_u64().unwrap()))
        .collect()
}

/// A JSON file without what timing decides: summary.json's stage times (`time`) and a trial's
/// durations (`{secs, nanos}`).
fn json_without_timing(path: &Path) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, x| k != "time" && !(x.get("secs").is_some() && x.get("nanos").is_some()));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_str(&read(path)).unwrap();
    strip(&mut v);
    v
}

/// Asserts that `merged` holds what the single run `whole` wrote, apart from timings.
fn assert_same_report(whole: &Path, merged: &Path) {
    assert_eq!(
        tables_part(&read(&whole.join("tables.md"))),
        tables_part(&read(&merged.join("tables.md")))
    );
    assert_eq!(
        csv_without_timing(&whole.join("tables.csv")),
        csv_without_timing(&merged.join("tables.csv"))
    );
    for plot in ["table-1-failures.svg", "table-1-gsr.svg"] {
        assert_eq!(
            read(&whole.join("plots").join(plot)),
            read(&merged.join("plots").join(plot)),
            "{plot}"
        );
    }
    for run in RUNS {
        let (a, b) = (whole.join(run), merged.join(run));
        for file in ["trials.csv", "attempts.csv"] {
            assert_eq!(
                csv_without_timing(&a.join(file)),
                csv_without_timing(&b.join(file)),
                "{run}/{file}"
            );
        }
        assert_eq!(
            json_without_timing(&a.join("summary.json")),
            json_without_timing(&b.join("summary.json")),
            "{run}"
        );
        // Every number of every attempt, at full precision, apart from its durations.
        for t in 0..2 {
            let trial = format!("trials/trial-{t:03}.json");
            assert_eq!(
                json_without_timing(&a.join(&trial)),
                json_without_timing(&b.join(&trial)),
                "{run}/{trial}"
            );
        }
    }
}

#[test]
fn three_shards_run_by_the_slurm_recipe_merge_into_the_report_of_one_run() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let whole = d.path().join("whole");
    ok(&table_one(&exps, &whole, &[]));

    let slurm = repo().join("scripts").join("slurm");
    for script in ["reproduce.sbatch", "merge.sbatch", "submit.sh", "local.sh"] {
        let o = std::process::Command::new("bash")
            .arg("-n")
            .arg(slurm.join(script))
            .output()
            .unwrap();
        assert!(o.status.success(), "{script}: {}", stderr(&o));
    }
    // The array's tasks one by one, as Slurm would run them, then the dependent merge job.
    let (shards, merged) = (d.path().join("shards"), d.path().join("merged"));
    let args = format!("--quick --only I --experiments {} --renderer cpu", exps.display());
    let o = std::process::Command::new("bash")
        .arg(slurm.join("local.sh"))
        .arg("3")
        .args(args.split(' '))
        .env("PMSGP", env!("CARGO_BIN_EXE_pmsgp"))
        .env("SHARDS", &shards)
        .env("OUT", &merged)
        .output()
        .unwrap();
    let said = ok(&o);
    assert!(said.contains("merged 4 units from 3 shards"), "{said}");
    assert_same_report(&whole, &merged);

    // Each shard holds its units only, every unit is in one shard, and no shard has a report.
    let mut all = Vec::new();
    for k in 0..3 {
        let shard = shards.join(k.to_string());
        let mine = units(&shard);
        assert!(!mine.is_empty(), "shard {k} has no unit");
        for name in ["tables.md", "tables.csv", "plots"] {
            assert!(!shard.join(name).exists(), "shard {k} wrote {name}");
        }
        for run in RUNS {
            let trials: Vec<String> = mine
                .iter()
                .filter(|(r, _)| r == run)
                .map(|(_, t)| t.to_string())
                .collect();
            let folder = shard.join(run);
            if trials.is_empty() {
                assert!(!folder.exists(), "shard {k} wrote {run} without a unit of it");
                continue;
            }
            assert!(!folder.join("summary.json").exists(), "a partial run has no summary");
            let rows = csv_without_timing(&folder.join("trials.csv"));
            let held: Vec<String> = rows.iter().map(|r| r[2].clone()).collect();
            assert_eq!(held, trials, "shard {k} {run}: trials.csv holds its trials, in order");
        }
        all.extend(mine);
    }
    all.sort();
    let mut want: Vec<(String, u64)> = RUNS
        .iter()
        .flat_map(|r| (0..2).map(move |t| (r.to_string(), t)))
        .collect();
    want.sort();
    assert_eq!(all, want, "every unit exactly once");
    // Shard 0 has two units, so that the runs' trials really are split across shards.
    assert_eq!(units(&shards.join("0")).len(), 2);

    // A shard killed after its first trial carries on with --resume and runs only the other.
    let zero = shards.join("0");
    let (run, trial) = units(&zero).last().cloned().unwrap();
    let last = zero.join(&run).join("trials").join(format!("trial-{trial:03}.json"));
    std::fs::remove_file(&last).unwrap();
    let shard_args = ["--shard", "0/3", "--resume"];
    let said = ok(&table_one(&exps, &zero, &shard_args));
    assert!(said.contains("1 trials run (1 resumed)"), "{said}");
    let again = d.path().join("again");
    ok(&merge(&[&zero, &shards.join("1"), &shards.join("2")], &again, &[]));
    assert_same_report(&whole, &again);
    // A shard's folder is carried on only as that shard.
    let o = table_one(&exps, &zero, &["--shard", "1/3", "--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("holds shard 0/3"), "{}", stderr(&o));
    let o = table_one(&exps, &zero, &["--resume"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--shard 0/3"), "{}", stderr(&o));
}

/// Shards 0, 1 and 2 of 3 of the quick Table I, run directly.
fn three_shards(dir: &Path, exps: &Path) -> Vec<PathBuf> {
    (0..3)
        .map(|k| {
            let shard = dir.join(format!("shard-{k}"));
            ok(&table_one(exps, &shard, &["--shard", &format!("{k}/3")]));
            shard
        })
        .collect()
}

/// Replaces `from` by `to` in a file, returning its old text.
fn edit(path: &Path, from: &str, to: &str) -> String {
    let text = read(path);
    assert!(text.contains(from), "{from:?} not in {}", path.display());
    std::fs::write(path, text.replace(from, to)).unwrap();
    text
}

#[test]
fn merge_refuses_shards_that_do_not_make_one_request_naming_the_shard_or_unit() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let s = three_shards(d.path(), &exps);
    let (s0, s1, s2) = (s[0].as_path(), s[1].as_path(), s[2].as_path());
    let out = d.path().join("merged");
    let random_1 = "table-1/mid-clutter/random trial 1";
    assert!(units(s1).contains(&("table-1/mid-clutter/random".into(), 1)));

    refused(&merge(&[s0, s2], &out, &[]), &out, &["shard 1/3 is missing", random_1]);
    refused(
        &merge(&[s0, s1, s1, s2], &out, &[]),
        &out,
        &["shard 1/3 is given twice", random_1],
    );
    // A shard of another request: Table III's shard 1 of 3.
    let other = d.path().join("other");
    ok(&reproduce(&exps, &other, &["--only", "III", "--shard", "1/3"], &[]));
    refused(
        &merge(&[s0, &other, s2], &out, &[]),
        &out,
        &["other: a shard of another request", "only"],
    );
    // Another build (the manifest says so); --any-build lets it through.
    let manifest = s2.join("shard.json");
    let was = edit(&manifest, "\"revision\": \"", "\"revision\": \"v0-elsewhere-");
    refused(
        &merge(&[s0, s1, s2], &out, &[]),
        &out,
        &["shard-2: made by pmsgp", "v0-elsewhere-", "--any-build"],
    );
    let any = d.path().join("any");
    ok(&merge(&[s0, s1, s2], &any, &["--any-build"]));
    std::fs::write(&manifest, was).unwrap();
    // A shard that did not finish: one of its trials is not on disk.
    let (run, trial) = units(s1)[0].clone();
    let file = s1.join(&run).join("trials").join(format!("trial-{trial:03}.json"));
    let aside = d.path().join("aside.json");
    std::fs::rename(&file, &aside).unwrap();
    refused(
        &merge(&[s0, s1, s2], &out, &[]),
        &out,
        &[&format!("{run} trial {trial} is missing"), "--resume"],
    );
    std::fs::rename(&aside, &file).unwrap();
    // The experiment file changed since the shards ran (a label only: the report would differ).
    let table = exps.join("table-1.toml");
    let was = edit(&table, "label = \"random antipodal\"", "label = \"random\"");
    refused(
        &merge(&[s0, s1, s2], &out, &[]),
        &out,
        &["changed since this shard ran", "table-1.toml"],
    );
    std::fs::write(&table, was).unwrap();
    // The output folder must not be one of the shards; a folder that is no shard is named.
    let o = merge(&[s0, s1, s2], s1, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--out") && stderr(&o).contains("one of the shards"));
    refused(
        &merge(&[s0, s1, s2, &exps], &out, &[]),
        &out,
        &["experiments: no readable shard.json"],
    );
    // With everything put back, the same folders merge.
    ok(&merge(&[s2, s0, s1], &out, &[]));
    assert!(out.join("tables.md").is_file());
}

#[test]
fn a_bad_shard_is_refused_naming_the_flag_and_value_before_anything_is_written() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let out = d.path().join("out");
    let experiment = exps.join("table-1.toml");
    let mid = scene("mid-clutter");
    for bad in ["3/2", "x", "0/0", "1/2/3", "-1/2"] {
        let shard = format!("--shard={bad}");
        for args in [
            vec!["reproduce", "--quick", "--experiments", exps.to_str().unwrap(), &shard],
            vec![
                "sweep",
                "--scene",
                mid.to_str().unwrap(),
                "--policies",
                "random-antipodal",
                "--densities",
                "2",
                &shard,
            ],
            vec!["run", "--experiment", experiment.to_str().unwrap(), &shard],
        ] {
            let mut args = args.clone();
            args.extend_from_slice(&["--out", out.to_str().unwrap()]);
            refused(&pmsgp(&args, &[]), &out, &["--shard", &format!("`{bad}`")]);
        }
    }
    // A run of one scene and policy is not sharded: refused, not run whole under a shard's name.
    let o = pmsgp(
        &[
            "run",
            "--scene",
            mid.to_str().unwrap(),
            "--policy",
            "random-antipodal",
            "--shard",
            "0/2",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    refused(&o, &out, &["--shard", "--experiment"]);
    // The array task outside an array says so, and runs nothing.
    let o = std::process::Command::new("bash")
        .arg(repo().join("scripts/slurm/reproduce.sbatch"))
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env("PMSGP", env!("CARGO_BIN_EXE_pmsgp"))
        .env("SHARDS", &out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(stderr(&o).contains("sbatch --array"), "{}", stderr(&o));
    assert!(!out.exists());
}

fn sweep(out: &Path, extra: &[&str]) -> Output {
    let mid = scene("mid-clutter");
    let mut args = vec![
        "sweep",
        "--scene",
        mid.to_str().unwrap(),
        "--policies",
        "random-antipodal",
        "--densities",
        "2,3",
        "--trials",
        "2",
        "--seed",
        "5",
        "--renderer",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    pmsgp(&args, &[])
}

#[test]
fn a_sweep_and_an_experiment_run_as_shards_merge_into_the_files_of_one_run() {
    let d = tempfile::tempdir().unwrap();
    let whole = d.path().join("whole");
    ok(&sweep(&whole, &[]));
    let shards: Vec<PathBuf> = (0..2)
        .map(|k| {
            let shard = d.path().join(format!("sweep-{k}"));
            ok(&sweep(&shard, &["--shard", &format!("{k}/2")]));
            assert!(!shard.join("sweep.csv").exists());
            shard
        })
        .collect();
    let merged = d.path().join("merged");
    ok(&merge(&[&shards[0], &shards[1]], &merged, &[]));
    assert_eq!(
        csv_without_timing(&whole.join("sweep.csv")),
        csv_without_timing(&merged.join("sweep.csv"))
    );
    assert_eq!(read(&whole.join("sweep.svg")), read(&merged.join("sweep.svg")));
    for n in [2, 3] {
        let run = format!("random-antipodal/objects-{n}");
        assert_eq!(
            csv_without_timing(&whole.join(&run).join("attempts.csv")),
            csv_without_timing(&merged.join(&run).join("attempts.csv")),
            "{run}"
        );
    }

    // `pmsgp run --experiment`: one row on 2-object piles, 2 trials, 2 shards.
    let file = d.path().join("small.toml");
    let text = format!(
        "name = \"small\"\nscenes = [\"{}\"]\ntrials = 2\nseed = 2\nobjects = 2\n\n[[policies]]\nid = \"random\"\npolicy = \"random-antipodal\"\n",
        scene("mid-clutter").display()
    );
    std::fs::write(&file, text).unwrap();
    let run = |out: &Path, extra: &[&str]| {
        let mut args = vec!["run", "--experiment", file.to_str().unwrap(), "--renderer", "cpu"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", out.to_str().unwrap()]);
        ok(&pmsgp(&args, &[]))
    };
    let whole = d.path().join("exp-whole");
    run(&whole, &[]);
    let parts: Vec<PathBuf> = (0..2)
        .map(|k| {
            let shard = d.path().join(format!("exp-{k}"));
            run(&shard, &["--shard", &format!("{k}/2")]);
            shard
        })
        .collect();
    let merged = d.path().join("exp-merged");
    ok(&merge(&[&parts[0], &parts[1]], &merged, &[]));
    let folder = "mid-clutter/random";
    for f in ["trials.csv", "attempts.csv"] {
        assert_eq!(
            csv_without_timing(&whole.join(folder).join(f)),
            csv_without_timing(&merged.join(folder).join(f)),
            "{f}"
        );
    }
    assert_eq!(
        json_without_timing(&whole.join(folder).join("summary.json")),
        json_without_timing(&merged.join(folder).join("summary.json"))
    );
}
