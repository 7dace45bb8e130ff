//! Bad input: exit code 2, one line on stderr naming the file (and key or line), no output.

mod common;
use common::*;
use std::path::Path;

/// Runs `pile` expecting failure: checks exit 2, a single line naming `names`, and that the
/// output folder was never created.
fn expect_rejected(args: &[&str], out: &Path, names: &[&str]) {
    let mut all = vec!["pile"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    let o = pmsgp(&all, &[]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "not one line: {err}");
    assert!(!err.contains("panicked"), "{err}");
    for n in names {
        assert!(err.contains(n), "{err:?} does not name {n:?}");
    }
    assert!(!out.exists(), "output written despite the error");
}

fn scene_file(dir: &Path, text: &str) -> String {
    let p = dir.join("s.toml");
    write(&p, text);
    p.to_str().unwrap().to_string()
}

#[test]
fn malformed_scene_names_file_and_line() {
    let d = tempfile::tempdir().unwrap();
    let s = scene_file(d.path(), "seed = 1\n[objects\ncount = 3\n");
    expect_rejected(&["--scene", &s], &d.path().join("out"), &["s.toml", "line 2"]);
}

#[test]
fn unknown_key_names_the_key() {
    let d = tempfile::tempdir().unwrap();
    let s = scene_file(d.path(), "[camera]\nfov = 90\n");
    expect_rejected(&["--scene", &s], &d.path().join("out"), &["s.toml", "fov"]);
}

#[test]
fn zero_or_too_many_objects_in_the_file() {
    for n in ["0", "501"] {
        let d = tempfile::tempdir().unwrap();
        let s = scene_file(d.path(), &format!("[objects]\ncount = {n}\n"));
        expect_rejected(&["--scene", &s], &d.path().join("out"), &["s.toml", "objects.count"]);
    }
}

#[test]
fn zero_or_too_many_objects_on_the_command_line() {
    for n in ["0", "501"] {
        let d = tempfile::tempdir().unwrap();
        let s = scene("mid-clutter");
        expect_rejected(
            &["--scene", s.to_str().unwrap(), "--objects", n],
            &d.path().join("out"),
            &["--objects"],
        );
    }
}

#[test]
fn missing_scene_file() {
    let d = tempfile::tempdir().unwrap();
    let s = d.path().join("nope.toml");
    expect_rejected(&["--scene", s.to_str().unwrap()], &d.path().join("out"), &["nope.toml"]);
}

/// `pile` on mid-clutter with `--mesh-dir` set to a folder holding `files`.
fn expect_mesh_dir_rejected(files: &[(&str, &str)], names: &[&str]) {
    let d = tempfile::tempdir().unwrap();
    let m = mesh_dir(d.path(), files);
    let s = scene("mid-clutter");
    expect_rejected(
        &["--scene", s.to_str().unwrap(), "--mesh-dir", m.to_str().unwrap()],
        &d.path().join("out"),
        names,
    );
}

#[test]
fn missing_mesh_folder() {
    let d = tempfile::tempdir().unwrap();
    let s = scene("mid-clutter");
    let m = d.path().join("no-such-dir");
    expect_rejected(
        &["--scene", s.to_str().unwrap(), "--mesh-dir", m.to_str().unwrap()],
        &d.path().join("out"),
        &["no-such-dir"],
    );
}

#[test]
fn empty_mesh_folder() {
    expect_mesh_dir_rejected(&[("notes.txt", "not a mesh")], &["meshes", "no .urdf"]);
}

#[test]
fn mesh_with_a_nan_vertex_names_its_line() {
    let obj = box_obj([0.0; 3], [0.04; 3], 0).replacen("v -0.02 0.02 -0.02", "v -0.02 nan -0.02", 1);
    assert!(obj.contains("nan"));
    expect_mesh_dir_rejected(&[("bad.obj", &obj)], &["bad.obj", "line 3"]);
}

#[test]
fn mesh_without_triangles() {
    expect_mesh_dir_rejected(
        &[("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n")],
        &["points.obj", "no triangles"],
    );
}

#[test]
fn urdf_without_geometry() {
    let urdf = r#"<robot name="ghost"><link name="base"/></robot>"#;
    expect_mesh_dir_rejected(
        &[("ghost.urdf", urdf)],
        &["ghost.urdf", "no visual or collision geometry"],
    );
}

#[test]
fn urdf_naming_a_missing_mesh() {
    expect_mesh_dir_rejected(
        &[("lost.urdf", &urdf_with_mesh("lost", "gone.obj", 1.0))],
        &["lost.urdf", "gone.obj"],
    );
}

#[test]
fn gripper_actuator_and_pad_keys_out_of_range_name_the_key() {
    for (text, key) in [
        ("[gripper]\nmimic_stiffness = -5.0\n", "gripper.mimic_stiffness"),
        ("[gripper]\nmimic_ratio = 0.0\n", "gripper.mimic_ratio"),
        ("[gripper]\npad_patch_points = 0\n", "gripper.pad_patch_points"),
        ("[gripper]\npad_patch_points = 9\n", "gripper.pad_patch_points"),
        ("[gripper]\npad_patch_radius = -0.001\n", "gripper.pad_patch_radius"),
        ("[gripper]\nclose_speed = 0.0\n", "gripper.close_speed"),
    ] {
        let d = tempfile::tempdir().unwrap();
        let s = scene_file(d.path(), text);
        expect_rejected(&["--scene", &s], &d.path().join("out"), &["s.toml", key]);
    }
}
