//! The store of mesh decompositions (`--cache-dir`, `--no-cache`), through the real binary:
//! a pile and a run come out the same cold, warm, from a corrupt store and with no store; only
//! the files a pile draws are decomposed; nothing is stored when the store is off.

mod common;

use common::{box_obj, mesh_dir, pmsgp, run_pile, scene, stderr, urdf_with_mesh};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Two boxes a gap apart, as one OBJ: its hull is mostly air, so it goes to VHACD.
fn dumbbell(size: f32, gap: f32) -> String {
    let s = [size; 3];
    let half = (size + gap) / 2.0;
    box_obj([-half, 0.0, 0.0], s, 0) + &box_obj([half, 0.0, 0.0], s, 8)
}

/// Four non-convex objects (URDFs and a bare OBJ) and one box.
fn objects(dir: &Path) -> PathBuf {
    mesh_dir(
        dir,
        &[
            ("a.obj", &dumbbell(0.03, 0.02)),
            ("a.urdf", &urdf_with_mesh("a", "a.obj", 1.0)),
            ("b.obj", &dumbbell(0.025, 0.03)),
            ("b.urdf", &urdf_with_mesh("b", "b.obj", 1.0)),
            ("c.obj", &dumbbell(0.035, 0.015)),
            ("c.urdf", &urdf_with_mesh("c", "c.obj", 1.0)),
            ("d.obj", &dumbbell(0.02, 0.02)),
            ("box.obj", &box_obj([0.0; 3], [0.05, 0.04, 0.03], 0)),
        ],
    )
}

fn entries(store: &Path) -> BTreeSet<PathBuf> {
    std::fs::read_dir(store.join("decompositions"))
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default()
}

fn pile_with(meshes: &Path, out: &Path, objects: &str, cache: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "--mesh-dir",
        meshes.to_str().unwrap(),
        "--objects",
        objects,
        "--seed",
        "3",
    ];
    args.extend_from_slice(cache);
    run_pile(&scene("mid-clutter"), out, &args, &[])
}

fn names(pile: &serde_json::Value) -> BTreeSet<String> {
    pile["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["name"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn a_pile_is_the_same_cold_warm_from_a_corrupt_store_and_without_a_store() {
    let d = tempfile::tempdir().unwrap();
    let meshes = objects(d.path());
    let store = d.path().join("store");
    let flag = ["--cache-dir", store.to_str().unwrap()];
    let uncached = pile_with(&meshes, &d.path().join("none"), "8", &["--no-cache"]);
    assert!(!store.exists(), "--no-cache stores nothing");
    let cold = pile_with(&meshes, &d.path().join("cold"), "8", &flag);
    let stored = entries(&store);
    assert!(!stored.is_empty(), "the cold run stores its decompositions");
    let bytes: Vec<Vec<u8>> = stored.iter().map(|p| std::fs::read(p).unwrap()).collect();
    let warm = pile_with(&meshes, &d.path().join("warm"), "8", &flag);
    assert_eq!(cold, uncached, "a stored decomposition gives the same pile as none");
    assert_eq!(warm, cold, "a warm store gives the same pile as a cold one");
    assert_eq!(entries(&store), stored, "a warm run adds nothing");

    // Every entry damaged: each is found out, computed again and written again as it was.
    for p in &stored {
        let mut b = std::fs::read(p).unwrap();
        let mid = b.len() / 2;
        b[mid] ^= 0x55;
        std::fs::write(p, &b).unwrap();
    }
    let mended = pile_with(&meshes, &d.path().join("mended"), "8", &flag);
    assert_eq!(mended, cold, "a corrupt store is not trusted");
    let again: Vec<Vec<u8>> = stored.iter().map(|p| std::fs::read(p).unwrap()).collect();
    assert_eq!(again, bytes, "the damaged entries are rewritten");
}

#[test]
fn only_the_files_a_pile_draws_are_decomposed() {
    let d = tempfile::tempdir().unwrap();
    let meshes = objects(d.path());
    let store = d.path().join("store");
    let flag = ["--cache-dir", store.to_str().unwrap()];
    let one = pile_with(&meshes, &d.path().join("one"), "1", &flag);
    let drawn = names(&one);
    assert_eq!(drawn.len(), 1);
    // The box is convex and never goes to VHACD; each dumbbell takes one VHACD call.
    let expected = usize::from(!drawn.contains("box"));
    assert_eq!(
        entries(&store).len(),
        expected,
        "a pile of one decomposed {:?}",
        entries(&store)
    );
    let many = pile_with(&meshes, &d.path().join("many"), "12", &flag);
    let non_convex = names(&many).iter().filter(|n| n.as_str() != "box").count();
    assert_eq!(entries(&store).len(), non_convex, "one entry per non-convex file drawn");
}

#[test]
fn the_environment_names_the_store_and_can_turn_it_off() {
    let d = tempfile::tempdir().unwrap();
    let meshes = objects(d.path());
    let store = d.path().join("from-env");
    let run = |out: &str, env: &[(&str, &str)]| {
        let o = pmsgp(
            &[
                "pile",
                "--scene",
                scene("mid-clutter").to_str().unwrap(),
                "--mesh-dir",
                meshes.to_str().unwrap(),
                "--objects",
                "6",
                "--out",
                d.path().join(out).to_str().unwrap(),
            ],
            env,
        );
        assert!(o.status.success(), "{}", stderr(&o));
    };
    run(
        "off",
        &[("PMSGP_CACHE_DIR", store.to_str().unwrap()), ("PMSGP_NO_CACHE", "1")],
    );
    assert!(!store.exists(), "PMSGP_NO_CACHE=1 stores nothing");
    run("on", &[("PMSGP_CACHE_DIR", store.to_str().unwrap())]);
    assert!(!entries(&store).is_empty(), "PMSGP_CACHE_DIR is where it stores");
}

#[test]
fn a_run_gives_the_same_rows_from_a_warm_store_as_without_one() {
    let d = tempfile::tempdir().unwrap();
    let meshes = objects(d.path());
    let store = d.path().join("store");
    let mid = scene("mid-clutter");
    let run = |out: &str, cache: &[&str]| {
        let out = d.path().join(out);
        let mut args = vec![
            "run",
            "--scene",
            mid.to_str().unwrap(),
            "--mesh-dir",
            meshes.to_str().unwrap(),
            "--objects",
            "4",
            "--policy",
            "oracle",
            "--trials",
            "1",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(cache);
        let o = pmsgp(&args, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        let attempts = std::fs::read_to_string(out.join("attempts.csv")).unwrap();
        // Every column but the timings.
        let mut lines = attempts.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let keep: Vec<usize> = (0..header.len()).filter(|&i| !header[i].ends_with("_ms")).collect();
        lines
            .map(|l| {
                let cells: Vec<&str> = l.split(',').collect();
                keep.iter().map(|&i| cells[i]).collect::<Vec<_>>().join(",")
            })
            .collect::<Vec<_>>()
    };
    let flag = ["--cache-dir", store.to_str().unwrap()];
    let cold = run("cold", &flag);
    let warm = run("warm", &flag);
    let none = run("none", &["--no-cache"]);
    assert!(!cold.is_empty());
    assert_eq!(warm, cold);
    assert_eq!(none, cold);
}
