//! One view of a settled 100-object pile (extreme-clutter-household) on each renderer: the
//! full 1280x720 frame (TVA's global search; drawn with the depth pre-pass), the 512x512 context
//! PMSGP segments on (where the pre-pass breaks even, so drawn in one pass), the 224x224 centre
//! region that local view alignment re-renders, and the one pixel under a grasp centre that an attempt's bookkeeping
//! renders for the true instance; the full frame of the table alone on the GPU (the per-pixel
//! floor of a frame: clears, shading the table, copies and read-back, with no part drawn); and
//! a trial's renderer start (a new renderer, its pile's
//! meshes prepared, one 224 region drawn), which every trial pays once; and the sensor model
//! with hole filling on the full frame's depth, which every rendered view pays.
//! The GPU half is skipped, saying why, where no adapter exists.

use criterion::{criterion_group, criterion_main, Criterion};
use pmsgp::camera::{Camera, Region};
use pmsgp::pile::build_from_scene;
use pmsgp::render::cpu::CpuRenderer;
use pmsgp::render::gpu::GpuRenderer;
use pmsgp::render::{Renderer, SceneGeometry};
use pmsgp::scene::Scene;

fn render(c: &mut Criterion) {
    let scene = Scene::load("scenes/extreme-clutter-household.toml").expect("committed scene loads");
    let (pile, _) = build_from_scene(&scene).expect("pile");
    let geometry = SceneGeometry::of_pile(&pile, &scene.spec.table);
    let poses = SceneGeometry::poses(&pile);
    let cam = Camera::home(&scene.spec.camera);
    let mut renderers: Vec<Box<dyn Renderer>> = vec![Box::new(CpuRenderer::new())];
    match GpuRenderer::new() {
        Ok(g) => renderers.push(Box::new(g)),
        Err(e) => eprintln!("skipping the GPU renderer: {e}"),
    }
    let mut group = c.benchmark_group("render_100_objects");
    group.sample_size(20);
    for r in renderers.iter_mut() {
        r.prepare(&geometry).expect("prepare");
        eprintln!("{}: {}", r.name(), r.device());
        for (label, region) in [
            ("full_1280x720", Region::full(&cam.intrinsics)),
            ("region_512", Region::centred(&cam.intrinsics, 512)),
            ("region_224", Region::centred(&cam.intrinsics, 224)),
            ("pixel", Region::centred(&cam.intrinsics, 1)),
        ] {
            group.bench_function(format!("{}_{label}", r.name()), |b| {
                b.iter(|| r.render(&cam, &poses, region).expect("render"))
            });
        }
    }
    // The floor under every full frame: the same view with no part in it.
    if let Ok(mut g) = GpuRenderer::new() {
        let empty = SceneGeometry {
            table: geometry.table,
            parts: vec![],
        };
        g.prepare(&empty).expect("prepare");
        group.bench_function("gpu_table_only_full", |b| {
            b.iter(|| g.render(&cam, &[], Region::full(&cam.intrinsics)).expect("render"))
        });
    }
    group.finish();

    // What a policy reads of the full frame: the sensor model and the hole filling on its
    // exact depth (camera::sensor::read), per view, beside the render itself.
    let mut group = c.benchmark_group("sensor_100_objects");
    let exact = renderers[0]
        .render(&cam, &poses, Region::full(&cam.intrinsics))
        .expect("render")
        .depth;
    let width = cam.intrinsics.width as usize;
    group.bench_function("read_full_1280x720", |b| {
        b.iter_batched_ref(
            || exact.clone(),
            |depth| pmsgp::camera::sensor::read(&scene.spec.sensor, depth, width, 7, 0),
            criterion::BatchSize::LargeInput,
        )
    });
    group.finish();

    let mut group = c.benchmark_group("renderer_start_100_objects");
    group.sample_size(10);
    let region = Region::centred(&cam.intrinsics, 224);
    let start = |mut r: Box<dyn Renderer>| {
        r.prepare(&geometry).expect("prepare");
        r.render(&cam, &poses, region).expect("render")
    };
    group.bench_function("cpu_new_prepare_render", |b| {
        b.iter(|| start(Box::new(CpuRenderer::new())))
    });
    if GpuRenderer::new().is_ok() {
        group.bench_function("gpu_new_prepare_render", |b| {
            b.iter(|| start(Box::new(GpuRenderer::new().expect("adapter"))))
        });
    }
    group.finish();
}

criterion_group!(benches, render);
criterion_main!(benches);
