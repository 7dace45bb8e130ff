//! The camera's renderers: a hand-made scene with a known answer, GPU against the CPU
//! reference on a real pile, region renders, and `pmsgp render` end to end.

mod common;
use common::*;
use nalgebra::{Isometry3, Point3};
use pmsgp::camera::{Camera, Region};
use pmsgp::catalog::{Appearance, Texture, VisualMesh};
use pmsgp::pile::build_from_scene;
use pmsgp::render::cpu::CpuRenderer;
use pmsgp::render::gpu::GpuRenderer;
use pmsgp::render::{Frame, RenderPart, Renderer, SceneGeometry};
use pmsgp::scene::{CameraSpec, Scene};
use std::sync::Arc;

/// The GPU renderer, or `None` with the reason printed (only where no adapter can be had).
fn gpu() -> Option<GpuRenderer> {
    match GpuRenderer::new() {
        Ok(r) => Some(r),
        Err(e) => {
            println!("skipping the GPU half of this test: {e}");
            None
        }
    }
}

/// A 10 x 6 x 4 cm box resting on the table at (0.05, 0.02).
fn box_scene() -> (SceneGeometry, Vec<Option<Isometry3<f32>>>) {
    let shape = parry3d::shape::Cuboid::new(nalgebra::Vector3::new(0.05, 0.03, 0.02));
    let (vertices, indices) = shape.to_trimesh();
    let part = RenderPart {
        object: 7,
        mesh: Arc::new(VisualMesh { vertices, indices }),
        appearance: Appearance {
            color: [200, 40, 40],
            texture: Texture::Plain,
        },
    };
    let geometry = SceneGeometry {
        table: [1.2, 0.8],
        parts: vec![part],
    };
    (geometry, vec![Some(Isometry3::translation(0.05, 0.02, 0.02))])
}

fn check_box_frame(f: &Frame, cam: &Camera) {
    let at = |p: Point3<f32>| {
        let (uv, _) = cam.project_world(&p).unwrap();
        (uv.y as usize) * f.region.width as usize + uv.x as usize
    };
    // The box's top is 4 cm above the table: 0.36 m from the camera; the table reads 0.40 m.
    let top = at(Point3::new(0.05, 0.02, 0.04));
    assert_eq!(f.ids[top], 7);
    assert!((f.depth[top] - 0.36).abs() < 1e-4, "box top at {}", f.depth[top]);
    assert!(f.rgb[top][0] > 150 && f.rgb[top][1] < 60, "box colour {:?}", f.rgb[top]);
    let table = at(Point3::new(-0.2, -0.1, 0.0));
    assert_eq!(f.ids[table], 0);
    assert!((f.depth[table] - 0.40).abs() < 1e-4, "table at {}", f.depth[table]);
    // Its footprint: 10 x 6 cm at 0.36 m is about 179 x 108 pixels.
    let n = f.ids.iter().filter(|&&i| i == 7).count() as f32;
    assert!((n / (179.0 * 107.5) - 1.0).abs() < 0.05, "{n} box pixels");
}

#[test]
fn a_box_on_the_table_renders_where_and_how_far_it_is() {
    let (geometry, poses) = box_scene();
    let cam = Camera::home(&CameraSpec::default());
    let full = Region::full(&cam.intrinsics);
    let mut cpu = CpuRenderer::new();
    cpu.prepare(&geometry).unwrap();
    check_box_frame(&cpu.render(&cam, &poses, full).unwrap(), &cam);
    if let Some(mut gpu) = gpu() {
        gpu.prepare(&geometry).unwrap();
        check_box_frame(&gpu.render(&cam, &poses, full).unwrap(), &cam);
    }
}

/// Two parts of one square drawn at one pose tie at every pixel: the GPU renderer's depth
/// pre-pass and reversed colour pass (a full frame) must keep the one pass's rule (a small
/// region), the first part drawn wins (its id, its colour), and a part above both wins where it
/// lies.
#[test]
fn where_two_parts_tie_the_first_drawn_wins_and_a_higher_one_wins_over_both() {
    let Some(mut gpu) = gpu() else { return };
    let square = Arc::new(VisualMesh {
        vertices: vec![
            Point3::new(-0.04, -0.04, 0.0),
            Point3::new(0.04, -0.04, 0.0),
            Point3::new(0.04, 0.04, 0.0),
            Point3::new(-0.04, 0.04, 0.0),
        ],
        indices: vec![[0, 1, 2], [0, 2, 3]],
    });
    let part = |object, color| RenderPart {
        object,
        mesh: square.clone(),
        appearance: Appearance {
            color,
            texture: Texture::Plain,
        },
    };
    let geometry = SceneGeometry {
        table: [1.2, 0.8],
        parts: vec![part(3, [200, 30, 30]), part(5, [30, 30, 200]), part(9, [30, 200, 30])],
    };
    let at = Isometry3::translation(0.0, 0.0, 0.03);
    // The third square 1 cm above the others and 6 cm to the side: it covers their right quarter.
    let poses = vec![Some(at), Some(at), Some(Isometry3::translation(0.06, 0.0, 0.04))];
    let cam = Camera::home(&CameraSpec::default());
    gpu.prepare(&geometry).unwrap();
    let f = gpu.render(&cam, &poses, Region::full(&cam.intrinsics)).unwrap();
    let pixel = |x: f32, y: f32, z: f32| {
        let (uv, _) = cam.project_world(&Point3::new(x, y, z)).unwrap();
        (uv.y as usize) * f.region.width as usize + uv.x as usize
    };
    let tied = pixel(-0.02, 0.01, 0.03);
    assert_eq!(f.ids[tied], 3, "the first of two tied parts");
    assert!(
        f.rgb[tied][0] > 150 && f.rgb[tied][2] < 60,
        "its colour {:?}",
        f.rgb[tied]
    );
    let above = pixel(0.03, 0.0, 0.04);
    assert_eq!(f.ids[above], 9, "the part above");
    assert!((f.depth[above] - (f.depth[tied] - 0.01)).abs() < 1e-4);
    // A small region is drawn in one pass, without the pre-pass: the same rule.
    let (uv, _) = cam.project_world(&Point3::new(-0.02, 0.01, 0.03)).unwrap();
    let small = Region {
        x: uv.x as u32 - 32,
        y: uv.y as u32 - 32,
        width: 64,
        height: 64,
    };
    let g = gpu.render(&cam, &poses, small).unwrap();
    assert_eq!((g.ids[32 * 64 + 32], g.rgb[32 * 64 + 32]), (f.ids[tied], f.rgb[tied]));
    // With the first part gone, the second wins the same pixels.
    let f = gpu
        .render(&cam, &[None, Some(at), poses[2]], Region::full(&cam.intrinsics))
        .unwrap();
    assert_eq!(f.ids[tied], 5);
}

fn agreement(a: &Frame, b: &Frame) -> (f64, f64) {
    let same = a.ids.iter().zip(&b.ids).filter(|(x, y)| x == y).count() as f64 / a.ids.len() as f64;
    let (sum, n) = a
        .depth
        .iter()
        .zip(&b.depth)
        .filter(|(x, y)| **x > 0.0 && **y > 0.0)
        .fold((0.0, 0), |(s, n), (x, y)| (s + (x - y).abs() as f64, n + 1));
    (same, sum / n.max(1) as f64)
}

#[test]
fn gpu_and_cpu_renderers_agree_on_a_real_pile() {
    let Some(mut gpu) = gpu() else { return };
    let scene = Scene::load(scene("high-clutter-snacks")).unwrap().with_seed(2);
    let (pile, _) = build_from_scene(&scene).unwrap();
    let geometry = SceneGeometry::of_pile(&pile, &scene.spec.table);
    let poses = SceneGeometry::poses(&pile);
    let cam = Camera::home(&scene.spec.camera);
    let mut cpu = CpuRenderer::new();
    cpu.prepare(&geometry).unwrap();
    gpu.prepare(&geometry).unwrap();
    for view in [cam, cam.moved_to_xy(0.08, -0.05)] {
        let full = Region::full(&view.intrinsics);
        let (a, b) = (
            cpu.render(&view, &poses, full).unwrap(),
            gpu.render(&view, &poses, full).unwrap(),
        );
        let (ids, depth) = agreement(&a, &b);
        assert!(
            ids >= 0.995,
            "instance ids agree on only {:.3} % of pixels",
            100.0 * ids
        );
        assert!(depth < 0.001, "mean depth difference {:.3} mm", depth * 1000.0);
        // It is a pile: most of the view is objects, not table.
        assert!(a.ids.iter().filter(|&&i| i > 0).count() > a.ids.len() / 4);
    }
}

#[test]
fn a_region_render_gives_the_same_pixels_as_the_full_frame() {
    let scene = Scene::load(scene("mid-clutter")).unwrap();
    let (pile, _) = build_from_scene(&scene).unwrap();
    let geometry = SceneGeometry::of_pile(&pile, &scene.spec.table);
    let poses = SceneGeometry::poses(&pile);
    let cam = Camera::home(&scene.spec.camera);
    let region = Region::centred(&cam.intrinsics, 224);
    let mut renderers: Vec<Box<dyn Renderer>> = vec![Box::new(CpuRenderer::new())];
    if let Some(g) = gpu() {
        renderers.push(Box::new(g));
    }
    for r in renderers.iter_mut() {
        r.prepare(&geometry).unwrap();
        let full = r.render(&cam, &poses, Region::full(&cam.intrinsics)).unwrap();
        let part = r.render(&cam, &poses, region).unwrap();
        assert_eq!(part.ids.len(), 224 * 224);
        let mut same = 0;
        for j in 0..224usize {
            for i in 0..224usize {
                let k_full = (region.y as usize + j) * 1280 + region.x as usize + i;
                let k = j * 224 + i;
                if part.ids[k] == full.ids[k_full] && (part.depth[k] - full.depth[k_full]).abs() < 1e-4 {
                    same += 1;
                }
            }
        }
        assert!(
            same as f64 >= 0.999 * 224.0 * 224.0,
            "{}: {same} of 50176 pixels match",
            r.name()
        );
    }
}

#[test]
fn the_cpu_renderer_gives_the_same_image_on_one_thread_and_two() {
    let (geometry, poses) = box_scene();
    let cam = Camera::home(&CameraSpec::default());
    let render = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| {
                let mut r = CpuRenderer::new();
                r.prepare(&geometry).unwrap();
                r.render(&cam, &poses, Region::full(&cam.intrinsics)).unwrap()
            })
    };
    assert_eq!(render(1), render(2));
}

fn png_info(path: &std::path::Path) -> (u32, u32, image::ColorType) {
    let img = image::open(path).unwrap();
    (img.width(), img.height(), img.color())
}

fn read_npy(path: &std::path::Path) -> ndarray::Array2<f32> {
    ndarray_npy::read_npy(path).unwrap()
}

#[test]
fn render_cli_writes_images_depth_and_camera() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let s = scene("mid-clutter");
    let o = pmsgp_on("render", &s, &["--objects", "6", "--renderer", "cpu"], &out, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(png_info(&out.join("rgb.png")), (1280, 720, image::ColorType::Rgb8));
    assert_eq!(png_info(&out.join("depth.png")), (1280, 720, image::ColorType::L16));
    assert_eq!(png_info(&out.join("instances.png")), (1280, 720, image::ColorType::L16));
    let depth = read_npy(&out.join("depth.npy"));
    assert_eq!(depth.dim(), (720, 1280));
    assert!(
        depth.iter().all(|&d| d > 0.2 && d < 0.45),
        "filled depth has holes or strays"
    );
    let cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("camera.json")).unwrap()).unwrap();
    assert_eq!(cam["width"], 1280);
    assert_eq!(cam["fx"], 645.0);
    let m = &cam["world_from_camera"];
    assert!(
        (m[2][3].as_f64().unwrap() - 0.4).abs() < 1e-6,
        "camera height {}",
        m[2][3]
    );
    assert_eq!(m[2][2], -1.0, "the optical axis looks down");
    // depth.png is the sensor's output in millimetres, holes included.
    let mm = image::open(out.join("depth.png")).unwrap().into_luma16();
    let table_mm = mm.get_pixel(5, 5)[0];
    assert!((398..=402).contains(&table_mm), "table at {table_mm} mm");
}

#[test]
fn raw_keeps_holes_and_no_noise_keeps_depth_exact() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene("mid-clutter");
    let run = |flags: &[&str], name: &str| {
        let out = dir.path().join(name);
        let mut args = vec!["--objects", "6", "--renderer", "cpu"];
        args.extend_from_slice(flags);
        let o = pmsgp_on("render", &s, &args, &out, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        read_npy(&out.join("depth.npy"))
    };
    let raw = run(&["--raw"], "raw");
    assert!(raw.iter().any(|&d| d == 0.0), "no dropouts at object edges");
    let exact = run(&["--no-noise"], "exact");
    assert_eq!(exact[[5, 5]], 0.4f32, "table depth without noise");
    let whole_mm = |d: f32| ((d * 1000.0) - (d * 1000.0).round()).abs() < 1e-3;
    assert!(
        raw.iter().all(|&d| whole_mm(d)),
        "sensor depth is not quantised to 1 mm"
    );
    assert!(exact.iter().any(|&d| !whole_mm(d)), "exact depth was quantised");
}

#[test]
fn a_render_without_a_runtime_folder_prints_nothing_about_it() {
    // Headless machines often have no XDG_RUNTIME_DIR, and Mesa's llvmpipe then complains on
    // every device it opens; the binary gives it a private folder first.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_pmsgp"))
        .args(["render", "--renderer", "gpu", "--scene"])
        .arg(scene("mid-clutter"))
        .arg("--out")
        .arg(&out)
        .env_remove("XDG_RUNTIME_DIR")
        .env(
            "PMSGP_CACHE_DIR",
            std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("mesh-store"),
        )
        .output()
        .unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn gpu_without_an_adapter_is_exit_2_naming_the_fix() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r");
    let s = scene("mid-clutter");
    // No adapter for a backend this platform does not have.
    let o = pmsgp_on("render", &s, &["--renderer", "gpu"], &out, &[("WGPU_BACKEND", "metal")]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let last = err.trim_end().lines().last().unwrap_or("");
    assert!(
        last.contains("mesa-vulkan-drivers") && last.contains("--renderer cpu"),
        "{err}"
    );
    assert!(!out.exists());
    // Without --renderer the same machine falls back to the CPU, saying so.
    let o = pmsgp_on("render", &s, &["--objects", "3"], &out, &[("WGPU_BACKEND", "metal")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("CPU reference renderer"));
}

#[test]
fn zero_absurd_or_over_8k_intrinsics_are_exit_2() {
    for (text, key) in [
        ("[camera]\nfx = 0.0\n", "camera.fx"),
        ("[camera]\nfy = 1e9\n", "camera.fy"),
        ("[camera]\nwidth = 8000\n", "camera.width"),
        ("[camera]\nheight = 0\n", "camera.width"),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let s = dir.path().join("cam.toml");
        write(&s, text);
        let out = dir.path().join("r");
        let o = pmsgp(
            &[
                "render",
                "--scene",
                s.to_str().unwrap(),
                "--renderer",
                "cpu",
                "--out",
                out.to_str().unwrap(),
            ],
            &[],
        );
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains("cam.toml") && err.contains(key), "{text}: {err}");
        assert!(!out.exists());
    }
}

#[test]
fn the_gl_fallback_backend_renders_the_same_instances_as_the_cpu() {
    let dir = tempfile::tempdir().unwrap();
    let s = scene("mid-clutter");
    let run = |renderer: &str, env: &[(&str, &str)], name: &str| {
        let out = dir.path().join(name);
        let o = pmsgp_on("render", &s, &["--renderer", renderer, "--no-noise"], &out, env);
        (o.status.code(), stderr(&o), out)
    };
    let (code, err, gl) = run("gpu", &[("WGPU_BACKEND", "gl")], "gl");
    if code == Some(2) && err.contains("no GPU adapter") {
        println!(
            "skipping: no GL adapter here ({})",
            err.trim_end().lines().last().unwrap_or("")
        );
        return;
    }
    assert_eq!(code, Some(0), "{err}");
    let (code, err, cpu) = run("cpu", &[], "cpu");
    assert_eq!(code, Some(0), "{err}");
    let a = image::open(gl.join("instances.png")).unwrap().into_luma16();
    let b = image::open(cpu.join("instances.png")).unwrap().into_luma16();
    let same = a.pixels().zip(b.pixels()).filter(|(x, y)| x == y).count() as f64 / (1280.0 * 720.0);
    assert!(same >= 0.995, "GL and CPU ids agree on {:.3} %", 100.0 * same);
    let cam: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(gl.join("camera.json")).unwrap()).unwrap();
    assert_eq!(cam["renderer"], "gpu");
}
