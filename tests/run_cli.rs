//! `pmsgp run` through the real binary: the result files, determinism, and bad input.

mod common;
use common::*;
use std::path::Path;

/// A mid-clutter run of `policy` on the CPU renderer, on `threads` rayon threads.
fn run_policy(out: &Path, policy: &str, objects: &str, trials: &str, seed: &str, threads: &str, extra: &[&str]) {
    let scene_path = scene("mid-clutter");
    let mut args = vec![
        "run",
        "--scene",
        scene_path.to_str().unwrap(),
        "--policy",
        policy,
        "--objects",
        objects,
        "--trials",
        trials,
        "--seed",
        seed,
        "--renderer",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = pmsgp(&args, &[("RAYON_NUM_THREADS", threads)]);
    assert!(o.status.success(), "{}", stderr(&o));
}

/// A 4-object mid-clutter run of 2 trials with the oracle.
fn small_run(out: &Path, seed: &str, threads: &str) {
    run_policy(out, "oracle", "4", "2", seed, threads, &[]);
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(String::from).collect())
        .collect();
    (header, rows)
}

#[test]
fn a_run_writes_attempts_trials_and_a_summary_that_agree() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("run");
    small_run(&out, "3", "2");

    let (h, attempts) = read_csv(&out.join("attempts.csv"));
    for col in [
        "policy",
        "scene",
        "trial",
        "attempt",
        "seed",
        "target_id",
        "outcome",
        "success",
        "failure_cause",
        "objects_left",
        "mechanism",
        "grip_depth_mm",
        "lost_at_mm",
        "plan_ms",
        "render_ms",
        "exec_ms",
        "wall_ms",
    ] {
        assert!(h.iter().any(|c| c == col), "attempts.csv lacks {col}: {h:?}");
    }
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    assert!(!attempts.is_empty());
    for row in &attempts {
        assert_eq!(row[col("policy")], "oracle");
        assert_eq!(row[col("scene")], "mid-clutter");
        let success = &row[col("success")];
        assert!(success == "true" || success == "false");
        // The cause is empty exactly on success; a success has no mechanism, and a failure
        // with a target always has one.
        assert_eq!(success == "true", row[col("failure_cause")].is_empty(), "{row:?}");
        let mechanism = &row[col("mechanism")];
        let judged = !row[col("target_id")].is_empty() && row[col("failure_cause")] != "physics_error";
        assert_eq!(!mechanism.is_empty(), success == "false" && judged, "{row:?}");
    }
    // Each trial ends with the table clear (the oracle on 4 objects does not hit the cap).
    for trial in ["0", "1"] {
        let last = attempts.iter().rfind(|r| r[col("trial")] == trial).unwrap();
        assert_eq!(last[col("objects_left")], "0", "{last:?}");
    }

    let (th, trials) = read_csv(&out.join("trials.csv"));
    assert_eq!(trials.len(), 2);
    let tcol = |name: &str| th.iter().position(|c| c == name).unwrap();
    let mut failures = 0;
    for t in &trials {
        let n: u64 = t[tcol("attempts")].parse().unwrap();
        let s: u64 = t[tcol("successes")].parse().unwrap();
        let f: u64 = t[tcol("failures")].parse().unwrap();
        assert_eq!(s + f, n);
        assert_eq!(t[tcol("objects")], "4");
        let gsr: f64 = t[tcol("gsr_paper")].parse().unwrap();
        assert!((gsr - 4.0 / (4.0 + f as f64)).abs() < 1e-4, "{t:?}");
        failures += f;
    }
    assert_eq!(
        attempts.iter().filter(|r| r[col("success")] == "false").count() as u64,
        failures
    );

    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["policy"]["name"], "oracle");
    assert_eq!(s["trials"], 2);
    assert_eq!(s["seed"], 3);
    assert_eq!(s["scene"]["objects"]["count"], 4);
    let m = &s["metrics"];
    assert_eq!(m["objects"], 8);
    assert_eq!(m["failures"].as_u64().unwrap(), failures);
    for rate in ["gsr_paper", "success_rate", "declutter_rate"] {
        let v = m[rate]["value"].as_f64().unwrap();
        let ci = m[rate]["ci95"].as_array().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(
            lo <= v && v <= hi && (0.0..=1.0).contains(&lo) && hi <= 1.0,
            "{rate}: {v} {lo} {hi}"
        );
    }
    assert!(out.join("scene.toml").exists());
}

/// Asserts that two runs wrote the same rows apart from the timing columns.
fn assert_same_rows(a: &Path, b: &Path) {
    for file in ["attempts.csv", "trials.csv"] {
        let (h, ra) = read_csv(&a.join(file));
        let (_, rb) = read_csv(&b.join(file));
        let keep: Vec<usize> = (0..h.len()).filter(|&i| !h[i].ends_with("_ms")).collect();
        let strip = |rows: &[Vec<String>]| -> Vec<Vec<String>> {
            rows.iter()
                .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
                .collect()
        };
        assert_eq!(strip(&ra), strip(&rb), "{file} differs between identical runs");
    }
}

#[test]
fn the_same_seed_gives_the_same_rows_apart_from_timings_whatever_the_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a"), d.path().join("b"));
    small_run(&a, "5", "1");
    small_run(&b, "5", "2");
    assert_same_rows(&a, &b);
}

#[test]
fn sampling_baselines_repeat_exactly_whatever_the_thread_count() {
    let d = tempfile::tempdir().unwrap();
    for policy in ["dexnet4-style", "random-antipodal"] {
        let (a, b) = (
            d.path().join(format!("{policy}-1")),
            d.path().join(format!("{policy}-2")),
        );
        run_policy(&a, policy, "3", "1", "4", "1", &[]);
        run_policy(&b, policy, "3", "1", "4", "2", &[]);
        assert_same_rows(&a, &b);
    }
}

#[test]
fn every_home_view_baseline_grasps_an_object_at_the_side_of_the_view() {
    // One snack dropped 30 cm off the table's centre: inside the 1280 x 720 home view (it sees
    // +-39 cm) but outside its centred 720 px square (columns 280-1000), which was all the
    // baselines saw until they covered the view with squares: each planned nothing three
    // times and the operator removed the object.
    let d = tempfile::tempdir().unwrap();
    let scene = d.path().join("edge.toml");
    write(
        &scene,
        "name = \"edge\"\nseed = 3\n[objects]\ncount = 1\nmix = { snacks = 1 }\n[drop]\ncenter = [0.30, 0.0]\nsize = [0.04, 0.04]\n",
    );
    for policy in [
        "quality-argmax",
        "graspnet-planar-style",
        "dexnet4-style",
        "random-antipodal",
        "mask-guided",
    ] {
        let out = d.path().join(policy);
        let o = pmsgp_on(
            "run",
            &scene,
            &["--policy", policy, "--trials", "1", "--renderer", "cpu"],
            &out,
            &[],
        );
        assert!(o.status.success(), "{policy}: {}", stderr(&o));
        let (header, rows) = read_csv(&out.join("attempts.csv"));
        let col = |name: &str| header.iter().position(|h| h == name).unwrap();
        let first = &rows[0];
        assert_ne!(
            first[col("failure_cause")],
            "no_grasp",
            "{policy} did not see the object"
        );
        let x: f32 = first[col("grasp_x")].parse().unwrap();
        assert!(x > 1000.0, "{policy} planned at column {x}, not on the object");
    }
}

fn expect_run_rejected(extra: &[&str], names: &[&str]) {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let scene_path = scene("mid-clutter");
    let mut args = vec!["run", "--scene", scene_path.to_str().unwrap()];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = pmsgp(&args, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    for n in names {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
    assert!(!out.exists(), "output written despite the error");
}

#[test]
fn an_unknown_policy_is_rejected_with_the_known_ones() {
    expect_run_rejected(&["--policy", "gqcnn"], &["--policy", "gqcnn", "oracle"]);
}

#[test]
fn a_crop_smaller_than_the_detector_input_is_rejected() {
    expect_run_rejected(&["--policy", "quality-argmax", "--crop", "100"], &["--crop", "224"]);
}

#[test]
fn zero_trials_is_rejected() {
    expect_run_rejected(&["--policy", "oracle", "--trials", "0"], &["--trials"]);
}

#[test]
fn pmsgp_and_its_ablations_run_and_record_their_segmenter_and_detector() {
    let d = tempfile::tempdir().unwrap();
    for policy in ["pmsgp", "pmsgp-no-tva", "pmsgp-no-msp"] {
        let out = d.path().join(policy);
        run_policy(&out, policy, "2", "1", "0", "2", &[]);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["policy"]["name"], policy);
        assert_eq!(s["policy"]["oracle"], false);
        assert_eq!(s["policy"]["parameters"]["segmenter"], "rgbd-grow");
        assert_eq!(s["policy"]["parameters"]["detector"], "antipodal");
        let (_, rows) = read_csv(&out.join("attempts.csv"));
        assert!(!rows.is_empty());
    }
    // With the oracle segmenter the policy reads ground truth, and says so; --debug-dir gets a
    // picture per attempt.
    let out = d.path().join("oracle-seg");
    let debug = d.path().join("debug");
    run_policy(
        &out,
        "pmsgp",
        "2",
        "1",
        "0",
        "2",
        &["--segmenter", "oracle", "--debug-dir", debug.to_str().unwrap()],
    );
    let (h, rows) = read_csv(&out.join("attempts.csv"));
    let names: Vec<String> = std::fs::read_dir(&debug)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let jaws = names.iter().filter(|n| n.ends_with("-jaws.png")).count();
    let plans = names.len() - jaws;
    assert!(
        plans >= 1 && plans <= rows.len(),
        "{plans} plan pictures for {} attempts",
        rows.len()
    );
    // A cross-section through the jaws for every attempt that executed a grasp.
    let x = h.iter().position(|c| c == "x").unwrap();
    let executed = rows.iter().filter(|r| !r[x].is_empty()).count();
    assert_eq!(jaws, executed, "{names:?}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["policy"]["oracle"], true);
    assert_eq!(s["policy"]["parameters"]["segmenter"], "oracle");
}

#[test]
fn an_unknown_segmenter_or_detector_is_rejected_with_the_known_ones() {
    expect_run_rejected(
        &["--policy", "pmsgp", "--segmenter", "sam2"],
        &["--segmenter", "rgbd-grow"],
    );
    expect_run_rejected(
        &["--policy", "pmsgp", "--detector", "ggcnn"],
        &["--detector", "antipodal"],
    );
}

#[test]
fn the_learned_back_ends_without_their_files_or_with_bad_ones_are_rejected() {
    expect_run_rejected(
        &[
            "--policy",
            "pmsgp",
            "--segmenter",
            "sam-onnx",
            "--sam-decoder",
            "x.onnx",
        ],
        &["sam-onnx", "--sam-encoder"],
    );
    expect_run_rejected(
        &["--policy", "pmsgp", "--detector", "grconvnet-onnx"],
        &["grconvnet-onnx", "--detector-model"],
    );
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("corrupt.onnx");
    std::fs::write(&bad, [0xffu8; 64]).unwrap();
    expect_run_rejected(
        &["--policy", "pmsgp", "--detector-model", bad.to_str().unwrap()],
        &["corrupt.onnx", "ONNX", "(--detector-model)"],
    );
}

#[test]
fn a_missing_onnx_runtime_library_is_rejected_with_the_fix() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let scene_path = scene("mid-clutter");
    let model = onnx_model("grconvnet-tiny.onnx");
    let args = [
        "run",
        "--scene",
        scene_path.to_str().unwrap(),
        "--policy",
        "pmsgp",
        "--detector-model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = pmsgp(&args, &[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so")]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("ORT_DYLIB_PATH") && err.contains("scripts/setup.sh"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn the_cuda_provider_without_its_runtime_is_rejected_naming_the_flag_and_the_fix() {
    // ORT_DYLIB_PATH at the CPU build: its folder holds no CUDA libraries on any machine, so
    // `cuda` fails the same way with or without a GPU, before the output folder is touched.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    let scene_path = scene("mid-clutter");
    let model = onnx_model("grconvnet-tiny.onnx");
    let cpu_build = repo()
        .join(".cache")
        .join("onnxruntime")
        .join("libonnxruntime.so.1.32.0");
    let args = [
        "--ort-provider",
        "cuda",
        "run",
        "--scene",
        scene_path.to_str().unwrap(),
        "--policy",
        "pmsgp",
        "--detector-model",
        model.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ];
    let o = pmsgp(&args, &[("ORT_DYLIB_PATH", cpu_build.to_str().unwrap())]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: --ort-provider cuda: "), "{err}");
    assert!(err.contains("libcudart") && err.contains("--ort-provider cpu"), "{err}");
    assert!(!out.exists());
}

#[test]
fn pmsgp_runs_end_to_end_on_sam_onnx_and_grconvnet_onnx() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("onnx");
    let (enc, dec, det) = (
        onnx_model("sam-tiny-encoder.onnx"),
        onnx_model("sam-tiny-decoder.onnx"),
        onnx_model("grconvnet-tiny.onnx"),
    );
    run_policy(
        &out,
        "pmsgp",
        "2",
        "1",
        "0",
        "2",
        &[
            "--sam-encoder",
            enc.to_str().unwrap(),
            "--sam-decoder",
            dec.to_str().unwrap(),
            "--detector-model",
            det.to_str().unwrap(),
        ],
    );
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    let p = &s["policy"]["parameters"];
    assert_eq!(p["segmenter"], "sam-onnx");
    assert_eq!(p["detector"], "grconvnet-onnx");
    assert_eq!(p["detector_models"][0], det.to_str().unwrap());
    assert_eq!(p["segmenter_models"][1], dec.to_str().unwrap());
    let (_, rows) = read_csv(&out.join("attempts.csv"));
    assert!(!rows.is_empty());
}

#[test]
fn every_baseline_runs_through_pmsgp_run_and_records_its_parameters() {
    let d = tempfile::tempdir().unwrap();
    for (policy, key) in [
        ("quality-argmax", "detector"),
        ("random-antipodal", "detector"),
        ("graspnet-planar-style", "planar"),
        ("mask-guided", "segmenter"),
        ("dexnet4-style", "cem"),
    ] {
        let out = d.path().join(policy);
        run_policy(&out, policy, "3", "1", "0", "2", &[]);
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        assert_eq!(s["policy"]["name"], policy);
        assert_eq!(s["policy"]["oracle"], false);
        assert!(
            !s["policy"]["parameters"][key].is_null(),
            "{policy}: no `{key}` in {}",
            s["policy"]
        );
        let (_, rows) = read_csv(&out.join("attempts.csv"));
        assert!(!rows.is_empty(), "{policy} made no attempt");
    }
}

/// A small experiment in `dir`: mid-clutter with 2 objects, 1 trial, two rows and a row whose
/// model file is missing.
fn small_experiment(dir: &Path, first_policy: &str) -> std::path::PathBuf {
    let scene_path = scene("mid-clutter");
    let text = format!(
        r#"name = "small"
scenes = ["{}"]
trials = 1
seed = 2
objects = 2

[[policies]]
policy = "{first_policy}"

[[policies]]
id = "random"
policy = "random-antipodal"

[[policies]]
id = "net"
label = "a network we do not have"
policy = "quality-argmax"
detector_model = "absent.onnx"
"#,
        scene_path.display()
    );
    let file = dir.join("small.toml");
    std::fs::write(&file, text).unwrap();
    file
}

fn run_experiment(file: &Path, out: &Path) -> std::process::Output {
    let args = [
        "run",
        "--experiment",
        file.to_str().unwrap(),
        "--renderer",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    pmsgp(&args, &[])
}

#[test]
fn an_experiment_runs_every_row_on_every_scene_and_skips_a_row_without_its_model() {
    let d = tempfile::tempdir().unwrap();
    let file = small_experiment(d.path(), "oracle");
    let out = d.path().join("out");
    let o = run_experiment(&file, &out);
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("`net` skipped") && err.contains("absent.onnx"), "{err}");
    for id in ["oracle", "random"] {
        let s: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("mid-clutter").join(id).join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(s["trials"], 1);
        assert_eq!(s["seed"], 2);
        assert_eq!(s["scene"]["objects"]["count"], 2);
    }
    assert!(!out.join("mid-clutter").join("net").exists());
    assert_eq!(
        std::fs::read_to_string(out.join("experiment.toml")).unwrap(),
        std::fs::read_to_string(&file).unwrap()
    );
}

#[test]
fn a_bad_experiment_is_rejected_naming_the_file_and_the_row() {
    let d = tempfile::tempdir().unwrap();
    let file = small_experiment(d.path(), "gqcnn");
    let out = d.path().join("out");
    let o = run_experiment(&file, &out);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(
        err.contains("small.toml") && err.contains("policies[0].policy") && err.contains("gqcnn"),
        "{err}"
    );
    assert!(!out.exists());
}

#[test]
fn a_run_killed_mid_way_resumes_with_no_row_lost_or_written_twice() {
    let d = tempfile::tempdir().unwrap();
    let (whole, killed) = (d.path().join("whole"), d.path().join("killed"));
    run_policy(&whole, "oracle", "3", "4", "8", "2", &[]);
    let scene_path = scene("mid-clutter");
    let args = |out: &Path| -> Vec<String> {
        [
            "run",
            "--scene",
            scene_path.to_str().unwrap(),
            "--policy",
            "oracle",
            "--objects",
            "3",
            "--trials",
            "4",
            "--seed",
            "8",
            "--renderer",
            "cpu",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_pmsgp"))
        .args(args(&killed))
        .env("RAYON_NUM_THREADS", "2")
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Kill -9 as soon as the first trial is on disk.
    let first = killed.join("trials").join("trial-000.json");
    let start = std::time::Instant::now();
    while !first.exists() && start.elapsed() < std::time::Duration::from_secs(300) {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(first.exists(), "the first trial never finished");
    let mut resume = args(&killed);
    resume.push("--resume".into());
    let resume: Vec<&str> = resume.iter().map(String::as_str).collect();
    let o = pmsgp(&resume, &[("RAYON_NUM_THREADS", "2")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_same_rows(&whole, &killed);
    let metrics = |dir: &Path| -> serde_json::Value {
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
        s["metrics"]["gsr_paper"].clone()
    };
    assert_eq!(metrics(&whole), metrics(&killed));
    // A resumed run must be the same run: another policy in that folder is refused.
    let mut other = args(&killed);
    other[4] = "random-antipodal".into();
    other.push("--resume".into());
    let other: Vec<&str> = other.iter().map(String::as_str).collect();
    let o = pmsgp(&other, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--resume"));
}
