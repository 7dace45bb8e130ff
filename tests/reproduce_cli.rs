//! `pmsgp reproduce` and `pmsgp sweep` through the real binary, on small experiments.

mod common;

use common::{csv_without_timing, experiments, pmsgp, read, reproduce, scene, stderr, tables_part};
use std::path::{Path, PathBuf};

#[test]
fn a_quick_reproduction_writes_the_tables_the_csv_and_the_plots_and_resumes_to_the_same_report() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let out = d.path().join("out");
    let o = reproduce(&exps, &out, &["--only", "I,III"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));

    let md = read(&out.join("tables.md"));
    assert!(md.contains("**Quick run**"), "{md}");
    for want in [
        "### Table I: small",
        "### Table III: small",
        "| GG-CNN (quality-score sampling) | | | not run: model file not found: ",
        "absent.onnx",
        "| random antipodal | ",
        "| PMSGP without TVA | ",
        "Fisher p vs PMSGP",
        "Failures by cause:",
        "| I | mid-clutter | pmsgp |",
        // Table III's pair (same detector, the stage alone differs) gets its effect.
        "Ablation effects: PMSGP's GSR minus the ablation's",
        "| TVA | antipodal | ",
    ] {
        assert!(md.contains(want), "missing {want:?} in\n{md}");
    }
    // The paper's figure beside ours, and a p value on every row but PMSGP's.
    let pmsgp_row = md.lines().find(|l| l.starts_with("| PMSGP |")).unwrap();
    assert!(pmsgp_row.contains("| 93.5 | - |"), "{pmsgp_row}");

    // Tidy CSV: a row per (table, policy, trial) that ran; its failures add up to the run's.
    let rows = csv_without_timing(&out.join("tables.csv"));
    assert_eq!(rows.len(), 4 * 2, "{rows:?}");
    let mut r = csv::Reader::from_path(out.join("tables.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let recs: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    for (table, scene_id, id) in [("I", "mid-clutter", "random"), ("III", "mid-clutter", "pmsgp-no-tva")] {
        let dir = if table == "I" { "table-1" } else { "table-3" };
        let mine: Vec<&csv::StringRecord> = recs
            .iter()
            .filter(|rec| &rec[col("table")] == table && &rec[col("id")] == id)
            .collect();
        assert_eq!(mine.len(), 2);
        let failures: u64 = mine
            .iter()
            .map(|rec| rec[col("failures")].parse::<u64>().unwrap())
            .sum();
        let objects: u64 = mine.iter().map(|rec| rec[col("objects")].parse::<u64>().unwrap()).sum();
        assert_eq!(objects, 8, "quick: 20 objects / 5 = 4 per trial");
        let summary: serde_json::Value =
            serde_json::from_str(&read(&out.join(dir).join(scene_id).join(id).join("summary.json"))).unwrap();
        assert_eq!(summary["metrics"]["failures"], failures);
        assert_eq!(summary["trials"], 2);
    }
    assert!(!out.join("table-1").join("mid-clutter").join("ggcnn").exists());

    // The figures: well-formed SVG naming the policies that ran.
    for (plot, label) in [
        ("table-1-failures.svg", "random antipodal"),
        ("table-1-gsr.svg", "random"),
        ("table-3-failures.svg", "PMSGP without TVA"),
        ("table-3-gsr.svg", "pmsgp-no-tva"),
    ] {
        let text = read(&out.join("plots").join(plot));
        let doc = roxmltree::Document::parse(&text).unwrap();
        assert!(
            doc.descendants()
                .any(|n| n.has_tag_name("text") && n.text().map(str::trim) == Some(label)),
            "{plot} lacks {label:?}"
        );
    }
    let resolved: serde_json::Value = serde_json::from_str(&read(&out.join("reproduce.json"))).unwrap();
    assert_eq!(resolved["quick"], true);
    assert_eq!(resolved["tables"], serde_json::json!(["I", "III"]));

    // A resumed reproduction of a finished one runs nothing and says the same.
    let again = reproduce(&exps, &out, &["--only", "I,III", "--resume"], &[]);
    assert!(again.status.success(), "{}", stderr(&again));
    let said = String::from_utf8_lossy(&again.stdout);
    assert!(said.contains("0 trials run (8 resumed)"), "{said}");
    let md2 = read(&out.join("tables.md"));
    assert_eq!(tables_part(&md), tables_part(&md2));
    assert_eq!(rows, csv_without_timing(&out.join("tables.csv")));
}

#[test]
fn a_reproduction_gives_the_same_rows_on_one_thread_as_on_two() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let (one, two) = (d.path().join("one"), d.path().join("two"));
    let a = reproduce(&exps, &one, &["--only", "I"], &[("RAYON_NUM_THREADS", "1")]);
    assert!(a.status.success(), "{}", stderr(&a));
    let b = reproduce(&exps, &two, &["--only", "I"], &[("RAYON_NUM_THREADS", "2")]);
    assert!(b.status.success(), "{}", stderr(&b));
    assert_eq!(
        csv_without_timing(&one.join("tables.csv")),
        csv_without_timing(&two.join("tables.csv"))
    );
    for id in ["random", "pmsgp"] {
        let rows =
            |root: &Path| csv_without_timing(&root.join("table-1").join("mid-clutter").join(id).join("attempts.csv"));
        assert_eq!(rows(&one), rows(&two), "{id}");
    }
}

#[test]
fn reproduce_rejects_a_bad_table_list_or_a_missing_experiment_before_writing() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let out = d.path().join("out");
    let o = reproduce(&exps, &out, &["--only", "I,VI"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--only") && err.contains("VI"), "{err}");
    // Table II's file is not in the folder: the error names it, and nothing is written.
    let o = reproduce(&exps, &out, &["--only", "I,II"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("table-2.toml"), "{err}");
    assert!(!out.exists());
}

fn sweep(out: &Path, policies: &str, densities: &str) -> std::process::Output {
    let scene = scene("mid-clutter");
    pmsgp(
        &[
            "sweep",
            "--scene",
            scene.to_str().unwrap(),
            "--policies",
            policies,
            "--densities",
            densities,
            "--trials",
            "1",
            "--seed",
            "5",
            "--segmenter",
            "oracle",
            "--renderer",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    )
}

#[test]
fn a_sweep_writes_gsr_against_object_count_per_policy() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("sweep");
    let o = sweep(&out, "random-antipodal,pmsgp", "5,2");
    assert!(o.status.success(), "{}", stderr(&o));
    let mut r = csv::Reader::from_path(out.join("sweep.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let recs: Vec<csv::StringRecord> = r.records().map(Result::unwrap).collect();
    let got: Vec<(String, String, String)> = recs
        .iter()
        .map(|rec| {
            (
                rec[col("policy")].to_string(),
                rec[col("objects_per_trial")].to_string(),
                rec[col("objects")].to_string(),
            )
        })
        .collect();
    let want: Vec<(String, String, String)> = [
        ("random-antipodal", "2"),
        ("random-antipodal", "5"),
        ("pmsgp", "2"),
        ("pmsgp", "5"),
    ]
    .iter()
    .map(|(p, n)| (p.to_string(), n.to_string(), n.to_string()))
    .collect();
    assert_eq!(got, want);
    for rec in &recs {
        let gsr: f64 = rec[col("gsr_paper")].parse().unwrap();
        let (lo, hi): (f64, f64) = (
            rec[col("gsr_ci_low")].parse().unwrap(),
            rec[col("gsr_ci_high")].parse().unwrap(),
        );
        assert!(lo <= gsr && gsr <= hi && gsr > 0.0, "{rec:?}");
        // Each point's run is beneath, and agrees with the row.
        let run = out
            .join(&rec[col("policy")])
            .join(format!("objects-{}", &rec[col("objects_per_trial")]));
        let s: serde_json::Value = serde_json::from_str(&read(&run.join("summary.json"))).unwrap();
        assert_eq!(s["metrics"]["attempts"].to_string(), rec[col("attempts")].to_string());
    }
    let svg = read(&out.join("sweep.svg"));
    let doc = roxmltree::Document::parse(&svg).unwrap();
    assert!(doc.descendants().filter(|n| n.has_tag_name("polyline")).count() >= 2);
}

#[test]
fn a_sweep_rejects_an_unknown_policy_or_count_before_writing() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("sweep");
    let o = sweep(&out, "pmsgp,gqcnn", "2");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("gqcnn"), "{err}");
    let o = sweep(&out, "pmsgp", "2,0");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--densities") && err.contains('0'), "{err}");
    assert!(!out.exists());
}

#[test]
fn a_reproduction_killed_mid_way_resumes_to_the_rows_of_an_uninterrupted_one() {
    let d = tempfile::tempdir().unwrap();
    let exps = experiments(d.path());
    let (whole, killed) = (d.path().join("whole"), d.path().join("killed"));
    let o = reproduce(&exps, &whole, &["--only", "I,III"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));

    let args = [
        "reproduce",
        "--quick",
        "--only",
        "I,III",
        "--experiments",
        exps.to_str().unwrap(),
        "--renderer",
        "cpu",
        "--out",
        killed.to_str().unwrap(),
    ];
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pmsgp"))
        .args(args)
        .env("RAYON_NUM_THREADS", "2")
        .stderr(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill -9 as soon as any run has a finished trial on disk, while the others are mid-way.
    let runs: Vec<PathBuf> = [
        "table-1/mid-clutter/random",
        "table-1/mid-clutter/pmsgp",
        "table-3/mid-clutter/pmsgp",
    ]
    .iter()
    .map(|r| killed.join(r).join("trials").join("trial-000.json"))
    .collect();
    let start = std::time::Instant::now();
    while !runs.iter().any(|f| f.exists()) && start.elapsed() < std::time::Duration::from_secs(300) {
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(runs.iter().any(|f| f.exists()), "no trial finished");
    assert!(!killed.join("tables.md").exists(), "killed before the report");

    let mut resume = args.to_vec();
    resume.push("--resume");
    let o = pmsgp(&resume, &[("RAYON_NUM_THREADS", "2")]);
    assert!(o.status.success(), "{}", stderr(&o));
    // Some trials were kept, and only the others ran again.
    let said = String::from_utf8_lossy(&o.stdout);
    let line = said.lines().find(|l| l.contains("trials run (")).unwrap();
    let numbers: Vec<u32> = line
        .split(|c: char| !c.is_ascii_digit())
        .filter_map(|w| w.parse().ok())
        .take(2)
        .collect();
    let (ran, kept) = (numbers[0], numbers[1]);
    assert!(kept > 0 && kept < 8 && ran + kept == 8, "{line}");
    assert_eq!(
        csv_without_timing(&whole.join("tables.csv")),
        csv_without_timing(&killed.join("tables.csv"))
    );
    for run in ["table-1/mid-clutter/random", "table-3/mid-clutter/pmsgp-no-tva"] {
        assert_eq!(
            csv_without_timing(&whole.join(run).join("attempts.csv")),
            csv_without_timing(&killed.join(run).join("attempts.csv")),
            "{run}"
        );
    }
    assert_eq!(
        tables_part(&read(&whole.join("tables.md"))),
        tables_part(&read(&killed.join("tables.md")))
    );
}

#[test]
fn table_one_scores_its_networks_on_the_accuracy_dataset_beside_the_papers_acc() {
    let d = tempfile::tempdir().unwrap();
    let exps = d.path().join("experiments");
    std::fs::create_dir_all(&exps).unwrap();
    // The tiny model's grasp is Jacquard's -30 degrees: right on `hit`, wrong on `miss`.
    let (hit, miss) = (d.path().join("hit"), d.path().join("miss"));
    common::hand_made(&hit, -30.0);
    common::hand_made(&miss, 30.0);
    // The model sits with a card's record (models.json, as pmsgp_train.card writes it), so its
    // row says how far it was trained.
    let models = d.path().join("models");
    std::fs::create_dir_all(&models).unwrap();
    let model = models.join("tiny.onnx");
    std::fs::copy(common::onnx_model("grconvnet-tiny.onnx"), &model).unwrap();
    let sha = pmsgp::provenance::sha256(&std::fs::read(&model).unwrap());
    let record =
        |training: &str| format!(r#"{{"tiny": {{"file": "tiny.onnx", "sha256": "{sha}", "training": {training}}}}}"#);
    std::fs::write(
        models.join("models.json"),
        record(r#"{"epochs": 7, "kept_epoch": 5, "samples": 28000, "images": 4297, "patience": 5, "stalled": 2}"#),
    )
    .unwrap();
    let table = format!(
        r#"name = "table-1"
title = "Table I: small"
scenes = ["{}"]
seed = 3
note = "The tiny network is the test model of scripts/make_onnx_models.py."

[accuracy]
dataset = "{}"

[[policies]]
id = "tiny"
label = "tiny network (quality-score sampling)"
policy = "quality-argmax"
detector_model = "{}"
paper_acc = 52.0

[[policies]]
id = "pmsgp"
label = "PMSGP"
policy = "pmsgp"
segmenter = "oracle"
"#,
        scene("mid-clutter").display(),
        hit.display(),
        model.display()
    );
    std::fs::write(exps.join("table-1.toml"), table).unwrap();
    let out = d.path().join("out");
    let o = reproduce(&exps, &out, &["--only", "I"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = read(&out.join("tables.md"));
    assert!(md.contains("| Acc % [95 % CI] (images) | paper Acc % |"), "{md}");
    let row = md.lines().find(|l| l.starts_with("| tiny network")).unwrap();
    assert!(
        row.contains(
            "| 100.0 [20.7, 100.0] (1) | 52.0 | epoch 5 of 7, 28,000 samples, 4,297 images; not converged (2 of 5) |"
        ),
        "{row}"
    );
    let pmsgp_row = md.lines().find(|l| l.starts_with("| PMSGP |")).unwrap();
    assert!(
        pmsgp_row.contains(" (1) | - | - |"),
        "the model-free detector's Acc, no paper Acc, no training record: {pmsgp_row}"
    );
    assert!(md.contains(&format!("`test` split of `{}`", hit.display())), "{md}");
    // The experiment's note is printed under its table, before the next section.
    let note = md
        .find("The tiny network is the test model")
        .expect("the note is in tables.md");
    assert!(note > md.find("| tiny network").unwrap() && note < md.find("## Time per attempt").unwrap());
    let acc: serde_json::Value = serde_json::from_str(&read(&out.join("table-1").join("accuracy.json"))).unwrap();
    assert_eq!(acc["rows"]["tiny"]["acc"]["k"], 1);
    // PMSGP here runs the model-free detector (the default): it is scored too.
    assert_eq!(acc["rows"]["pmsgp"]["detector"], "antipodal", "{acc}");
    assert!(acc["rows"]["pmsgp"].get("model").is_none(), "{acc}");

    // Another dataset, given on the command line, is what the column then says; the trials
    // are the same ones (resumed).
    let o = reproduce(
        &exps,
        &out,
        &["--only", "I", "--resume", "--acc-dataset", miss.to_str().unwrap()],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let md = read(&out.join("tables.md"));
    let row = md.lines().find(|l| l.starts_with("| tiny network")).unwrap();
    assert!(row.contains("| 0.0 [0.0, 79.3] (1) | 52.0 |"), "{row}");

    // A dataset that is not there fails before anything is written.
    let fresh = d.path().join("fresh");
    let o = reproduce(
        &exps,
        &fresh,
        &["--only", "I", "--acc-dataset", "/nonexistent/data"],
        &[],
    );
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("/nonexistent/data"), "{}", stderr(&o));
    assert!(!fresh.join("tables.md").exists() && !fresh.join("reproduce.json").exists());

    // So does a model record that is not one, naming the file and the key.
    std::fs::write(models.join("models.json"), record(r#"{"epochs": "seven"}"#)).unwrap();
    let o = reproduce(&exps, &fresh, &["--only", "I"], &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.contains("models.json: `tiny.training`:"), "{err}");
    assert!(!fresh.join("tables.md").exists() && !fresh.join("reproduce.json").exists());
}

#[test]
fn a_new_model_file_reruns_only_the_rows_that_use_it_and_gives_a_fresh_runs_report() {
    // The reference's rebuild after a network is exported: `--resume --rerun-changed` runs again
    // the rows whose model file changed and keeps the others, and the report equals one made
    // from scratch with the new file.
    let d = tempfile::tempdir().unwrap();
    let exps = d.path().join("experiments");
    std::fs::create_dir_all(&exps).unwrap();
    let models = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/models");
    let net = d.path().join("net.onnx");
    std::fs::copy(models.join("ggcnn.onnx"), &net).unwrap();
    let table = format!(
        r#"name = "table-1"
title = "Table I: small"
scenes = ["{}"]
seed = 3

[[policies]]
id = "net"
label = "a network (quality-score sampling)"
policy = "quality-argmax"
detector_model = "{}"

[[policies]]
id = "random"
label = "random antipodal"
policy = "random-antipodal"
"#,
        scene("mid-clutter").display(),
        net.display()
    );
    std::fs::write(exps.join("table-1.toml"), table).unwrap();
    let (out, fresh) = (d.path().join("out"), d.path().join("fresh"));
    let o = reproduce(&exps, &out, &["--only", "I"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let random_trial = out.join("table-1/mid-clutter/random/trials/trial-000.json");
    let kept = read(&random_trial);

    std::fs::copy(models.join("ggcnn2.onnx"), &net).unwrap();
    // A plain resume refuses the folder whose model changed, naming the file.
    let o = reproduce(&exps, &out, &["--only", "I", "--resume"], &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("net.onnx"), "{err}");
    // --rerun-changed runs that row again and keeps the other.
    let o = reproduce(&exps, &out, &["--only", "I", "--resume", "--rerun-changed"], &[]);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(said.contains("2 trials run (2 resumed)"), "{said}");
    assert!(
        err.contains("table-1/mid-clutter/net: run again from its first trial (--rerun-changed)")
            && err.contains("net.onnx"),
        "{err}"
    );
    assert!(!err.contains("mid-clutter/random: run again"), "{err}");
    assert_eq!(
        read(&random_trial),
        kept,
        "the unchanged row's trials are the ones made before"
    );

    let o = reproduce(&exps, &fresh, &["--only", "I"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        tables_part(&read(&out.join("tables.md"))),
        tables_part(&read(&fresh.join("tables.md")))
    );
    assert_eq!(
        csv_without_timing(&out.join("tables.csv")),
        csv_without_timing(&fresh.join("tables.csv"))
    );
    for id in ["net", "random"] {
        let rows = |root: &Path| csv_without_timing(&root.join("table-1/mid-clutter").join(id).join("attempts.csv"));
        assert_eq!(rows(&out), rows(&fresh), "{id}");
    }
    // Once rerun, the folder is this run: a plain resume takes every trial.
    let o = reproduce(&exps, &out, &["--only", "I", "--resume"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("0 trials run (4 resumed)"));
}
