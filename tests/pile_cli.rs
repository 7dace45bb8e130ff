//! `pmsgp pile` end to end: the real binary on small scenes in a temporary folder.

mod common;
use common::*;

#[test]
fn same_arguments_give_byte_identical_pile_json_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let files: Vec<Vec<u8>> = ["1", "2"]
        .iter()
        .map(|threads| {
            let out = dir.path().join(format!("t{threads}"));
            run_pile(
                &scene("mid-clutter"),
                &out,
                &["--seed", "3", "--objects", "12"],
                &[("RAYON_NUM_THREADS", threads)],
            );
            std::fs::read(out.join("pile.json")).unwrap()
        })
        .collect();
    assert_eq!(files[0], files[1]);
}

#[test]
fn different_seeds_give_different_piles() {
    let dir = tempfile::tempdir().unwrap();
    let run = |seed: &str| {
        run_pile(
            &scene("mid-clutter"),
            &dir.path().join(seed),
            &["--seed", seed, "--objects", "8"],
            &[],
        )
    };
    let (a, b) = (run("1"), run("2"));
    assert_ne!(a["objects"], b["objects"]);
    assert_eq!(a["seed"], 1);
    assert_eq!(b["seed"], 2);
}

#[test]
fn pile_json_has_every_documented_field_and_objects_rest_on_the_table() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("p");
    let v = run_pile(&scene("mid-clutter"), &out, &[], &[]);
    assert_eq!(v["scene"], "mid-clutter");
    assert_eq!(v["seed"], 0);
    assert_eq!(v["settled"], true);
    assert!(v["settle_steps"].as_u64().unwrap() > 0);
    let objects = v["objects"].as_array().unwrap();
    assert_eq!(objects.len() as u64 + v["fell_off"].as_u64().unwrap(), 20);
    let mut per_category = std::collections::BTreeMap::new();
    for obj in objects {
        *per_category
            .entry(obj["category"].as_str().unwrap().to_string())
            .or_insert(0) += 1;
        assert!(obj["id"].as_u64().unwrap() >= 1);
        assert!(obj["name"].as_str().unwrap().contains('/'));
        let t: Vec<f64> = obj["translation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(
            t[0].abs() <= 0.6 && t[1].abs() <= 0.4 && t[2] > 0.0 && t[2] < 0.3,
            "{t:?}"
        );
        let q: Vec<f64> = obj["rotation"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let n = q.iter().map(|x| x * x).sum::<f64>().sqrt();
        assert!((n - 1.0).abs() < 1e-4, "quaternion norm {n}");
    }
    // The scene is 10 snacks + 10 household goods, and at most one fell off.
    assert!(
        per_category["snacks"] >= 9 && per_category["household"] >= 9,
        "{per_category:?}"
    );
    // The resolved configuration is written beside the result.
    let resolved = std::fs::read_to_string(out.join("scene.toml")).unwrap();
    assert!(resolved.contains("count = 20") && resolved.contains("step_hz"));
}

#[test]
fn objects_flag_overrides_the_scene_count() {
    let dir = tempfile::tempdir().unwrap();
    let v = run_pile(
        &scene("high-clutter-toys"),
        &dir.path().join("p"),
        &["--objects", "5"],
        &[],
    );
    let objects = v["objects"].as_array().unwrap();
    assert_eq!(objects.len() as u64 + v["fell_off"].as_u64().unwrap(), 5);
    assert!(objects.iter().all(|o| o["category"] == "toys"));
}

const WEDGE_STL: &str = "solid w
facet normal 0 0 -1
outer loop
vertex 0 0 0
vertex 0.05 0 0
vertex 0 0.05 0
endloop
endfacet
facet normal 0 -1 0
outer loop
vertex 0 0 0
vertex 0 0 0.05
vertex 0.05 0 0
endloop
endfacet
facet normal -1 0 0
outer loop
vertex 0 0 0
vertex 0 0.05 0
vertex 0 0 0.05
endloop
endfacet
facet normal 1 1 1
outer loop
vertex 0.05 0 0
vertex 0 0 0.05
vertex 0 0.05 0
endloop
endfacet
endsolid w
";

#[test]
fn mesh_dir_replaces_the_mix_with_urdf_obj_and_stl_objects() {
    let dir = tempfile::tempdir().unwrap();
    // Two URDFs share one mesh; a bare OBJ and an ASCII STL are objects of their own.
    let block = box_obj([0.0; 3], [0.04, 0.06, 0.03], 0);
    let bar = box_obj([0.0; 3], [0.10, 0.03, 0.03], 0);
    let meshes = mesh_dir(
        dir.path(),
        &[
            ("block.obj", &block),
            ("red_block.urdf", &urdf_with_mesh("red_block", "block.obj", 1.0)),
            ("big_block.urdf", &urdf_with_mesh("big_block", "block.obj", 1.2)),
            ("bar.obj", &bar),
            ("wedge.stl", WEDGE_STL),
        ],
    );
    let args = ["--mesh-dir", meshes.to_str().unwrap(), "--objects", "12"];
    let v = run_pile(&scene("mid-clutter"), &dir.path().join("p"), &args, &[]);
    assert_eq!(v["object_source"], "mesh-dir");
    let objects = v["objects"].as_array().unwrap();
    assert!(objects.iter().all(|o| o["category"] == "mesh"));
    let names: std::collections::BTreeSet<&str> = objects.iter().map(|o| o["name"].as_str().unwrap()).collect();
    // block.obj is a part of the URDFs, not an object of its own.
    assert!(!names.contains("block"), "{names:?}");
    assert!(
        names
            .iter()
            .all(|n| ["red_block", "big_block", "bar", "wedge"].contains(n)),
        "{names:?}"
    );
    assert!(names.len() >= 3, "12 draws from 4 files gave only {names:?}");
}
