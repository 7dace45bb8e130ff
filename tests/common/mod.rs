//! Helpers shared by the integration tests: running the real binary, writing small meshes.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn scene(name: &str) -> PathBuf {
    repo().join("scenes").join(format!("{name}.toml"))
}

/// Runs `pmsgp` with `args` and extra environment variables. Its store of mesh decompositions
/// is one folder under the build's test scratch space (not the repository's .cache/), shared by
/// the tests, which also exercises warm stores; `env` may override it.
pub fn pmsgp(args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_pmsgp"));
    cmd.args(args);
    cmd.env_remove("PMSGP_NO_CACHE");
    cmd.env(
        "PMSGP_CACHE_DIR",
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("mesh-store"),
    );
    for (k, v) in env {
        cmd.env(k, v);
    }
    cmd.output().expect("the pmsgp binary runs")
}

pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A closed axis-aligned box mesh as OBJ text, centred at `c`, sizes `s`, starting at vertex
/// index `base` (1-based OBJ indices are offset by it).
pub fn box_obj(c: [f32; 3], s: [f32; 3], base: usize) -> String {
    let mut out = String::new();
    for i in 0..8 {
        let x = c[0] + if i & 1 == 0 { -s[0] / 2.0 } else { s[0] / 2.0 };
        let y = c[1] + if i & 2 == 0 { -s[1] / 2.0 } else { s[1] / 2.0 };
        let z = c[2] + if i & 4 == 0 { -s[2] / 2.0 } else { s[2] / 2.0 };
        out += &format!("v {x} {y} {z}\n");
    }
    // Outward-facing quads split into triangles.
    let quads = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    for q in quads {
        let [a, b, c2, d] = q.map(|i| i + 1 + base);
        out += &format!("f {a} {b} {c2}\nf {a} {c2} {d}\n");
    }
    out
}

pub fn write(path: &Path, text: &str) {
    std::fs::write(path, text).expect("test file written");
}

/// A URDF with one link whose visual and collision are `mesh`, with mass, friction and colour.
pub fn urdf_with_mesh(name: &str, mesh: &str, scale: f32) -> String {
    format!(
        r#"<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <contact><lateral_friction value="0.8"/></contact>
    <inertial><origin xyz="0 0 0" rpy="0 0 0"/><mass value="0.25"/>
      <inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry>
      <material name="red"><color rgba="1 0 0 1"/></material></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry></collision>
  </link>
</robot>
"#
    )
}

/// Runs `pmsgp COMMAND --scene SCENE ARGS.. --out OUT`.
pub fn pmsgp_on(command: &str, scene: &Path, args: &[&str], out: &Path, env: &[(&str, &str)]) -> Output {
    let mut all = vec![command, "--scene", scene.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().unwrap()]);
    pmsgp(&all, env)
}

/// Runs `pmsgp pile --scene SCENE ARGS.. --out OUT`, asserts success, returns pile.json.
pub fn run_pile(scene: &Path, out: &Path, args: &[&str], env: &[(&str, &str)]) -> serde_json::Value {
    let o = pmsgp_on("pile", scene, args, out, env);
    assert!(o.status.success(), "pmsgp pile {args:?} failed: {}", stderr(&o));
    let text = std::fs::read_to_string(out.join("pile.json")).expect("pile.json written");
    serde_json::from_str(&text).expect("pile.json is JSON")
}

/// A folder `meshes` under `dir` holding `files` (name, contents).
pub fn mesh_dir(dir: &Path, files: &[(&str, &str)]) -> PathBuf {
    let m = dir.join("meshes");
    std::fs::create_dir_all(&m).expect("mesh folder created");
    for (name, text) in files {
        write(&m.join(name), text);
    }
    m
}

/// A model `scripts/setup.sh` made (scripts/make_onnx_models.py) in `.cache/models/`.
pub fn onnx_model(name: &str) -> PathBuf {
    let p = repo().join(".cache").join("models").join(name);
    assert!(
        p.is_file(),
        "{} is missing: run scripts/setup.sh (the README's test command does)",
        p.display()
    );
    p
}

/// A one-image dataset by hand: a 13-px raised square (a single smoothed peak, at pixel 98)
/// in a 224-px view, and one true rectangle there at `theta` degrees (Jacquard's convention).
pub fn hand_made(dir: &Path, theta: f32) {
    let n = 224u32;
    std::fs::create_dir_all(dir.join("g")).unwrap();
    let raised = |x: u32, y: u32| (92..105).contains(&x) && (92..105).contains(&y);
    let depth: Vec<f32> = (0..n * n)
        .map(|k| if raised(k % n, k / n) { 0.38 } else { 0.40 })
        .collect();
    for name in ["perfect", "stereo"] {
        let mut bytes = std::io::Cursor::new(Vec::new());
        tiff::encoder::TiffEncoder::new(&mut bytes)
            .unwrap()
            .write_image::<tiff::encoder::colortype::Gray32Float>(n, n, &depth)
            .unwrap();
        std::fs::write(dir.join(format!("g/000000_{name}_depth.tiff")), bytes.get_ref()).unwrap();
    }
    let rgb = image::RgbImage::from_fn(n, n, |x, y| {
        image::Rgb(if raised(x, y) { [200, 30, 30] } else { [120, 110, 90] })
    });
    rgb.save(dir.join("g/000000_RGB.png")).unwrap();
    image::GrayImage::from_fn(n, n, |x, y| image::Luma([if raised(x, y) { 255 } else { 0 }]))
        .save(dir.join("g/000000_mask.png"))
        .unwrap();
    std::fs::write(
        dir.join("g/000000_grasps.txt"),
        format!("98.00;98.00;{theta:.2};45.00;22.50\n"),
    )
    .unwrap();
    std::fs::write(
        dir.join("manifest.csv"),
        format!(
            "{}\n000000,g,hand,1,1,aligned,test,1,1,224,lone,1,0,0.4,0,645,0,0\n",
            pmsgp::dataset::MANIFEST_HEADER
        ),
    )
    .unwrap();
}

/// A folder with a table-1.toml (Table I's shape: a row without its model, a baseline, PMSGP)
/// and a table-3.toml, each on 4-object piles with 2 trials once --quick applies.
pub fn experiments(dir: &Path) -> PathBuf {
    let exps = dir.join("experiments");
    std::fs::create_dir_all(&exps).unwrap();
    let mid = scene("mid-clutter");
    let one = format!(
        r#"name = "table-1"
title = "Table I: small"
scenes = ["{}"]
seed = 3

[[policies]]
id = "ggcnn"
label = "GG-CNN (quality-score sampling)"
policy = "quality-argmax"
detector_model = "absent.onnx"
paper_gsr = {{ mid-clutter = 82.6 }}

[[policies]]
id = "random"
label = "random antipodal"
policy = "random-antipodal"

[[policies]]
id = "pmsgp"
label = "PMSGP"
policy = "pmsgp"
segmenter = "oracle"
paper_gsr = {{ mid-clutter = 93.5 }}
"#,
        mid.display()
    );
    std::fs::write(exps.join("table-1.toml"), one).unwrap();
    let three = format!(
        r#"name = "table-3"
title = "Table III: small"
scenes = ["{}"]
seed = 4

[[policies]]
id = "pmsgp-no-tva"
label = "PMSGP without TVA"
policy = "pmsgp-no-tva"
segmenter = "oracle"

[[policies]]
id = "pmsgp"
label = "PMSGP"
policy = "pmsgp"
segmenter = "oracle"
"#,
        mid.display()
    );
    std::fs::write(exps.join("table-3.toml"), three).unwrap();
    exps
}

pub fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// tables.csv without its timing columns, which are the only ones that differ between runs.
pub fn csv_without_timing(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let headers = r.headers().unwrap().clone();
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            headers
                .iter()
                .zip(rec.iter())
                .filter(|(h, _)| !h.ends_with("_ms"))
                .map(|(_, v)| v.to_string())
                .collect()
        })
        .collect()
}

/// tables.md from the first table to the timing section (the header has the wall time).
pub fn tables_part(md: &str) -> &str {
    let start = md.find("### ").unwrap();
    let end = md.find("## Time per attempt").unwrap();
    &md[start..end]
}

/// `pmsgp reproduce --quick` on `exps` (see [`experiments`]) on the CPU renderer, with `extra`
/// arguments and environment variables.
pub fn reproduce(exps: &Path, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut args = vec![
        "reproduce",
        "--quick",
        "--experiments",
        exps.to_str().unwrap(),
        "--renderer",
        "cpu",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    pmsgp(&args, env)
}
