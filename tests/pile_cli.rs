//! `pmsgp pile` end to end: the real binary on small scenes in a temporary folder.

mod common;
use common::*;
use serde_json::Value;

fn pile_json(out: &std::path::Path) -> Value {
    let text = std::fs::read_to_string(out.join("pile.json")).expect("pile.json written");
    serde_json::from_str(&text).expect("pile.json is JSON")
}

#[test]
fn same_arguments_give_byte_identical_pile_json_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("mid-clutter");
    let mut files = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        let o = pmsgp(
            &[
                "pile",
                "--scene",
                scene.to_str().unwrap(),
                "--seed",
                "3",
                "--objects",
                "12",
                "--out",
                out.to_str().unwrap(),
            ],
            &[("RAYON_NUM_THREADS", threads)],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        files.push(std::fs::read(out.join("pile.json")).unwrap());
    }
    assert_eq!(files[0], files[1]);
}

#[test]
fn different_seeds_give_different_piles() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene("mid-clutter");
    let run = |seed: &str| {
        let out = dir.path().join(seed);
        let o = pmsgp(
            &[
                "pile",
                "--scene",
                scene.to_str().unwrap(),
                "--seed",
                seed,
                "--objects",
                "8",
                "--out",
                out.to_str().unwrap(),
            ],
            &[],
        );
        assert!(o.status.success(), "{}", stderr(&o));
        pile_json(&out)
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
    let scene = scene("mid-clutter");
    let o = pmsgp(
        &[
            "pile",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v = pile_json(&out);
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
    let out = dir.path().join("p");
    let scene = scene("high-clutter-toys");
    let o = pmsgp(
        &[
            "pile",
            "--scene",
            scene.to_str().unwrap(),
            "--objects",
            "5",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v = pile_json(&out);
    assert_eq!(
        v["objects"].as_array().unwrap().len() as u64 + v["fell_off"].as_u64().unwrap(),
        5
    );
    assert!(v["objects"].as_array().unwrap().iter().all(|o| o["category"] == "toys"));
}

#[test]
fn mesh_dir_replaces_the_mix_with_urdf_obj_and_stl_objects() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = dir.path().join("meshes");
    std::fs::create_dir(&meshes).unwrap();
    // Two URDFs share one mesh; a bare OBJ and an ASCII STL are objects of their own.
    write(&meshes.join("block.obj"), &box_obj([0.0; 3], [0.04, 0.06, 0.03], 0));
    write(
        &meshes.join("red_block.urdf"),
        &urdf_with_mesh("red_block", "block.obj", 1.0),
    );
    write(
        &meshes.join("big_block.urdf"),
        &urdf_with_mesh("big_block", "block.obj", 1.2),
    );
    write(&meshes.join("bar.obj"), &box_obj([0.0; 3], [0.10, 0.03, 0.03], 0));
    write(
        &meshes.join("wedge.stl"),
        "solid w\nfacet normal 0 0 -1\nouter loop\nvertex 0 0 0\nvertex 0.05 0 0\nvertex 0 0.05 0\nendloop\nendfacet\n\
         facet normal 0 -1 0\nouter loop\nvertex 0 0 0\nvertex 0 0 0.05\nvertex 0.05 0 0\nendloop\nendfacet\n\
         facet normal -1 0 0\nouter loop\nvertex 0 0 0\nvertex 0 0.05 0\nvertex 0 0 0.05\nendloop\nendfacet\n\
         facet normal 1 1 1\nouter loop\nvertex 0.05 0 0\nvertex 0 0 0.05\nvertex 0 0.05 0\nendloop\nendfacet\nendsolid w\n",
    );
    let out = dir.path().join("p");
    let scene = scene("mid-clutter");
    let o = pmsgp(
        &[
            "pile",
            "--scene",
            scene.to_str().unwrap(),
            "--mesh-dir",
            meshes.to_str().unwrap(),
            "--objects",
            "12",
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let v = pile_json(&out);
    assert_eq!(v["object_source"], "mesh-dir");
    let names: std::collections::BTreeSet<String> = v["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["name"].as_str().unwrap().to_string())
        .collect();
    assert!(v["objects"].as_array().unwrap().iter().all(|o| o["category"] == "mesh"));
    // block.obj is a part of the URDFs, not an object of its own.
    assert!(!names.contains("block"), "{names:?}");
    assert!(
        names
            .iter()
            .all(|n| ["red_block", "big_block", "bar", "wedge"].contains(&n.as_str())),
        "{names:?}"
    );
    assert!(names.len() >= 3, "12 draws from 4 files gave only {names:?}");
}
