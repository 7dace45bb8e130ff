//! Faults in the middle of a run, through the real binary: a panicking trial unit, a pile whose
//! physics blows up, a resume by another build, output that cannot be written, meshes that
//! need a fallback or are too small.

mod common;
use common::*;
use std::path::Path;
use std::process::Output;

/// stderr without Mesa's XDG_RUNTIME_DIR complaints (they are the driver's, not pmsgp's).
fn errors(o: &Output) -> String {
    stderr(o)
        .lines()
        .filter(|l| !l.contains("XDG_RUNTIME_DIR"))
        .map(|l| format!("{l}\n"))
        .collect()
}

fn run_args<'a>(
    policy: &'a str,
    trials: &'a str,
    out: &'a str,
    scene_path: &'a str,
    extra: &[&'a str],
) -> Vec<&'a str> {
    let mut args = vec![
        "run",
        "--scene",
        scene_path,
        "--policy",
        policy,
        "--objects",
        "3",
        "--trials",
        trials,
        "--seed",
        "5",
        "--renderer",
        "cpu",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

fn data_rows(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    r.records()
        .map(|r| r.unwrap().iter().map(String::from).collect())
        .collect()
}

/// Rows with the timing columns (`*_ms`) blanked: the only ones that differ between equal runs.
fn without_timings(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let timing: Vec<bool> = r.headers().unwrap().iter().map(|h| h.ends_with("_ms")).collect();
    r.records()
        .map(|row| {
            row.unwrap()
                .iter()
                .zip(&timing)
                .map(|(v, &t)| if t { String::new() } else { v.to_string() })
                .collect()
        })
        .collect()
}

#[test]
fn a_panicking_trial_unit_exits_1_naming_run_trial_and_seed_and_resume_reruns_it() {
    let d = tempfile::tempdir().unwrap();
    let s = scene("mid-clutter");
    let (s, out, whole) = (s.to_str().unwrap(), d.path().join("out"), d.path().join("whole"));
    let (o_str, w_str) = (out.to_str().unwrap(), whole.to_str().unwrap());
    let seed1 = pmsgp::trial::trial_seed(5, 1);
    let at = format!("{seed1}:0");
    let one = [("RAYON_NUM_THREADS", "1")];
    let o = pmsgp(
        &run_args("test-panic-oracle", "3", o_str, s, &[]),
        &[("RAYON_NUM_THREADS", "1"), ("PMSGP_TEST_PANIC_AT", &at)],
    );
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("stack backtrace") && !err.contains("thread '"), "{err}");
    for part in [
        "test-panic-oracle on mid-clutter",
        "trial 1",
        &format!("seed {seed1}"),
        "panicked",
        "--resume",
    ] {
        assert!(err.contains(part), "{err:?} does not name {part:?}");
    }
    // Trial 0 finished before the panic and is written; nothing of trial 1 is.
    let trials = data_rows(&out.join("trials.csv"));
    assert_eq!(trials.len(), 1, "{trials:?}");
    assert!(!out.join("summary.json").exists());

    // Carried on without the fault, it is the run that never panicked.
    let o = pmsgp(&run_args("test-panic-oracle", "3", o_str, s, &["--resume"]), &one);
    assert!(o.status.success(), "{}", errors(&o));
    let o = pmsgp(&run_args("test-panic-oracle", "3", w_str, s, &[]), &one);
    assert!(o.status.success(), "{}", errors(&o));
    for file in ["attempts.csv", "trials.csv"] {
        assert_eq!(
            without_timings(&out.join(file)),
            without_timings(&whole.join(file)),
            "{file}"
        );
    }
}

#[test]
fn a_pile_whose_physics_blows_up_on_every_build_is_an_error_naming_scene_and_seed() {
    let d = tempfile::tempdir().unwrap();
    // Gravity of a million g: objects dropped 5 cm hit the table at a kilometre a second.
    let s = d.path().join("heavy.toml");
    write(&s, "seed = 3\n[objects]\ncount = 3\n[physics]\ngravity = 1e7\n");
    let out = d.path().join("out");
    let o = pmsgp_on("pile", &s, &[], &out, &[]);
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for part in ["heavy.toml", "seed 3", "blew up", "m/s", "physics.gravity"] {
        assert!(err.contains(part), "{err:?} does not name {part:?}");
    }
    assert!(!out.exists(), "nothing is written");
}

fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn edit_json(path: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let mut v = read_json(path);
    edit(&mut v);
    std::fs::write(path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
}

#[test]
fn runs_record_their_build_and_a_resume_by_another_build_is_refused_unless_asked_for() {
    let d = tempfile::tempdir().unwrap();
    let s = scene("mid-clutter");
    let s = s.to_str().unwrap();
    let out = d.path().join("out");
    let o_str = out.to_str().unwrap();
    let o = pmsgp(&run_args("oracle", "1", o_str, s, &[]), &[]);
    assert!(o.status.success(), "{}", errors(&o));
    let summary: serde_json::Value = read_json(&out.join("summary.json"));
    let build = &summary["build"];
    assert_eq!(build["version"], env!("CARGO_PKG_VERSION"));
    assert!(build["revision"].as_str().is_some_and(|r| !r.is_empty()), "{build}");
    let hash = summary["results_hash"].as_str().unwrap();
    assert_eq!(hash.len(), 64, "a sha256: {hash}");
    let run_json = out.join("trials").join("run.json");
    let recorded = read_json(&run_json);
    assert_eq!(recorded["results_hash"], hash);

    // As if another build had made the finished trial.
    edit_json(&run_json, |v| v["build"]["revision"] = "v0.0.0-other".into());
    let o = pmsgp(&run_args("oracle", "2", o_str, s, &["--resume"]), &[]);
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("v0.0.0-other") && err.contains("--resume-any-build"),
        "{err}"
    );
    let o = pmsgp(
        &run_args("oracle", "2", o_str, s, &["--resume", "--resume-any-build"]),
        &[],
    );
    assert!(o.status.success(), "{}", errors(&o));
    let summary: serde_json::Value = read_json(&out.join("summary.json"));
    assert_eq!(
        summary["earlier_builds"][0]["revision"], "v0.0.0-other",
        "{}",
        summary["earlier_builds"]
    );
    assert_eq!(data_rows(&out.join("trials.csv")).len(), 2);
    assert_eq!(summary["results_hash"], hash, "the same inputs, the same hash");
}

#[test]
fn an_out_folder_that_cannot_be_made_is_one_line_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let file = d.path().join("a-file");
    write(&file, "not a folder");
    pile_refused_naming_out(&file.join("out"));
}

/// A small `pmsgp pile` into `out` exits 2 with one line naming `out`.
fn pile_refused_naming_out(out: &Path) {
    let o = pmsgp_on("pile", &scene("mid-clutter"), &["--objects", "2"], out, &[]);
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains(out.to_str().unwrap()), "{err}");
}

#[test]
fn a_write_that_fails_mid_run_is_one_line_naming_the_file_and_leaves_no_partial_file() {
    if !Path::new("/dev/full").exists() {
        eprintln!("no /dev/full here: skipped");
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    // The disk is full by the time the first trial's rows are written.
    std::os::unix::fs::symlink("/dev/full", out.join("attempts.csv")).unwrap();
    let s = scene("mid-clutter");
    let o = pmsgp(
        &run_args("oracle", "1", out.to_str().unwrap(), s.to_str().unwrap(), &[]),
        &[],
    );
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("attempts.csv") && err.contains("space"), "{err}");
    assert!(!out.join("summary.json").exists());
    let leftovers: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .chain(std::fs::read_dir(out.join("trials")).unwrap())
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") || n.starts_with("trial-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn a_read_only_out_folder_is_one_line_naming_the_path() {
    use std::os::unix::fs::PermissionsExt as _;
    let d = tempfile::tempdir().unwrap();
    let ro = d.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
    if std::fs::write(ro.join("probe"), "x").is_ok() {
        // root ignores permission bits: there is no read-only folder to test with here.
        eprintln!("running as root: a read-only folder cannot be made, skipped");
        return;
    }
    pile_refused_naming_out(&ro.join("out"));
}

#[test]
fn a_mesh_that_needs_a_fallback_loads_with_a_note_and_pile_json_says_which() {
    let d = tempfile::tempdir().unwrap();
    // A mesh of the corpus whose VHACD pieces have no faces: parry panicked on them in contact.
    let corpus = repo().join("tests/corpus/fuzz-1835365224-643-soup.obj");
    let text = std::fs::read_to_string(&corpus).unwrap();
    let dir = mesh_dir(
        d.path(),
        &[
            ("odd.obj", text.as_str()),
            ("box.obj", &box_obj([0.0; 3], [0.05, 0.04, 0.03], 0)),
        ],
    );
    let s = d.path().join("s.toml");
    write(&s, "[objects]\ncount = 6\n[physics]\nmax_settle_steps = 600\n");
    let out = d.path().join("out");
    let o = pmsgp_on(
        "pile",
        &s,
        &["--mesh-dir", dir.to_str().unwrap(), "--objects", "6"],
        &out,
        &[],
    );
    let err = errors(&o);
    assert!(o.status.success(), "{err}");
    // Notes cover the objects the pile drew (a file is decomposed when drawn); 6 draws of this
    // scene's seed take odd.obj twice.
    let notes: Vec<&str> = err.lines().filter(|l| l.starts_with("note: ")).collect();
    assert_eq!(notes.len(), 1, "{err}");
    assert!(
        notes[0].contains("odd.obj") && notes[0].contains("after VHACD"),
        "{err}"
    );
    let pile: serde_json::Value = read_json(&out.join("pile.json"));
    let objects = pile["objects"].as_array().unwrap();
    assert!(
        objects.iter().any(|o| o["name"] == "odd"),
        "the pile holds the odd mesh"
    );
    for o in objects {
        let fallback = o.get("collision_fallback");
        assert_eq!(fallback.is_some(), o["name"] == "odd", "{o}");
    }
}

#[test]
fn a_mesh_under_5_mm_is_rejected_with_the_scale_hint() {
    let d = tempfile::tempdir().unwrap();
    let dir = mesh_dir(d.path(), &[("speck.obj", &box_obj([0.0; 3], [0.004, 0.003, 0.002], 0))]);
    let out = d.path().join("out");
    let o = pmsgp_on(
        "pile",
        &scene("mid-clutter"),
        &["--mesh-dir", dir.to_str().unwrap()],
        &out,
        &[],
    );
    let err = errors(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for part in ["speck.obj", "scale", "4.00 mm", "millimetre scale"] {
        assert!(err.contains(part), "{err:?} does not name {part:?}");
    }
    assert!(!out.exists());
}

#[test]
fn the_real_world_mesh_that_crashed_vhacd_loads_with_a_note() {
    // pybullet_data/random_urdfs/702: parry's VHACD panics on it at resolution 64. The file is
    // four convex objects, which is a decomposition already and never goes to VHACD; written as
    // one object (its `o` lines dropped), it is what VHACD panicked on.
    let d = tempfile::tempdir().unwrap();
    let corpus = repo().join("tests/corpus/pybullet-702");
    let dir = d.path().join("702-as-one");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(corpus.join("702.urdf"), dir.join("702.urdf")).unwrap();
    let text = std::fs::read_to_string(corpus.join("702.obj")).unwrap();
    let one: String = text
        .lines()
        .filter(|l| !l.starts_with("o "))
        .map(|l| format!("{l}\n"))
        .collect();
    std::fs::write(dir.join("702.obj"), one).unwrap();
    let s = scene("mid-clutter");
    let pile_of = |dir: &Path, out: &Path| {
        let o = pmsgp_on(
            "pile",
            &s,
            &["--mesh-dir", dir.to_str().unwrap(), "--objects", "3"],
            out,
            &[],
        );
        let err = errors(&o);
        assert!(o.status.success(), "{err}");
        let pile: serde_json::Value = read_json(&out.join("pile.json"));
        (err, pile["objects"].as_array().unwrap().clone())
    };
    let (err, objects) = pile_of(&dir, &d.path().join("one"));
    assert!(
        err.contains("702.obj: VHACD at resolution 48 (after VHACD at resolution 64: panicked: ")
            && err.contains("exiting an unfinished work"),
        "{err}"
    );
    assert!(!objects.is_empty());
    assert!(objects.iter().all(|o| o["collision_fallback"]
        .as_str()
        .is_some_and(|f| f.contains("resolution 48"))));
    let (err, objects) = pile_of(&corpus, &d.path().join("parts"));
    assert!(!err.contains("702.obj"), "its own four parts need no fallback: {err}");
    assert!(objects.iter().all(|o| o["collision_fallback"].is_null()), "{objects:?}");
}
