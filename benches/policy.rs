//! Planning time per attempt, rendering excluded (the renders a policy asks for are timed by
//! the observation and subtracted), on the home views of four settled 50-object piles
//! (high-clutter-household, seeds 0-3, one benchmark each: a view whose top object is an
//! ungraspable box runs MGA's five-view fallback and costs several times a usual plan, so a
//! mean over mixed views would say little), and the inference time of a GR-ConvNet-size network:
//! - `plan/pmsgp/seedN`: PMSGP with its defaults (rgbd-grow, antipodal): TVA's arithmetic,
//!   segmentation, CPS, detection, MSP. Target <= 50 ms.
//! - `plan/pmsgp-grconvnet/seedN`: PMSGP as the paper's tables run it, on the committed
//!   GR-ConvNet (assets/models/grconvnet.onnx; skipped when it is missing). Target <= 250 ms.
//! - `plan/pmsgp-no-cps-grconvnet/seedN`: Table IV's ablation on the same network (M_r = M_f:
//!   the mask a single prompt gives, so MGA's five-view fallback runs on most plans).
//! - `plan/pmsgp-no-msp/seedN`, `plan/pmsgp-no-tva/seedN`: the ablations' planning.
//! - `plan/{quality-argmax,random-antipodal,graspnet-planar-style,mask-guided,dexnet4-style}/seed0`:
//!   the baselines' planning on the first view.
//! - `onnx/grconvnet_random_224`: one 224 x 224 forward of GR-ConvNet's full architecture
//!   (1.9 M parameters, random weights, made by scripts/setup.sh) on one intra-op thread, as
//!   the harness runs it.

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Isometry3;
use pmsgp::camera::Camera;
use pmsgp::detect::DetectorInput;
use pmsgp::onnx::ModelFiles;
use pmsgp::pile::build_from_scene;
use pmsgp::policy::{build_policy, policy_by_name, Observation, Policy, PolicyConfig};
use pmsgp::render::Renderer;
use pmsgp::render::SceneGeometry;
use pmsgp::render::{choose, RendererChoice};
use pmsgp::scene::{GripperSpec, Scene};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// Planning time of `iters` attempts on one view, the renders the policy asks for excluded.
fn plan_time(
    policy: &mut dyn Policy,
    renderer: &mut dyn Renderer,
    poses: &[Option<Isometry3<f32>>],
    scene: &Scene,
    attempt: &mut u64,
    iters: u64,
) -> Duration {
    let mut planning = Duration::ZERO;
    for _ in 0..iters {
        *attempt += 1;
        let home = Camera::home(&scene.spec.camera);
        let mut obs = Observation::new(
            renderer,
            poses,
            &scene.spec.sensor,
            home,
            scene.spec.seed,
            *attempt,
            false,
            &scene.spec.gripper,
        );
        let start = Instant::now();
        let grasp = policy.plan(&mut obs).expect("plans");
        planning += start.elapsed().saturating_sub(obs.render_time);
        criterion::black_box(grasp);
    }
    planning
}

fn planning(c: &mut Criterion) {
    let scene = Scene::load("scenes/high-clutter-household.toml").expect("committed scene loads");
    let piles: Vec<_> = (0..4)
        .map(|seed| build_from_scene(&scene.clone().with_seed(seed)).expect("pile").0)
        .collect();
    let poses: Vec<_> = piles.iter().map(SceneGeometry::poses).collect();
    let (mut renderer, _) = choose(RendererChoice::Auto).expect("a renderer");
    let mut group = c.benchmark_group("plan");
    group.sample_size(10);
    let grconvnet = PathBuf::from("assets/models/grconvnet.onnx");
    let paper_pmsgp = |policy: &str| -> Option<Box<dyn Policy>> {
        if !grconvnet.is_file() {
            eprintln!("plan/{policy}-grconvnet skipped: {} is missing", grconvnet.display());
            return None;
        }
        let config = PolicyConfig {
            detector: "grconvnet-onnx".into(),
            models: ModelFiles {
                detector_model: Some(grconvnet.clone()),
                ..Default::default()
            },
            ..Default::default()
        };
        Some(build_policy(policy, &config).expect("the committed GR-ConvNet loads"))
    };
    let policies: Vec<(&str, Box<dyn Policy>)> = [
        ("pmsgp", Some(policy_by_name("pmsgp").expect("registered"))),
        ("pmsgp-grconvnet", paper_pmsgp("pmsgp")),
        ("pmsgp-no-cps-grconvnet", paper_pmsgp("pmsgp-no-cps")),
        (
            "pmsgp-no-msp",
            Some(policy_by_name("pmsgp-no-msp").expect("registered")),
        ),
        (
            "pmsgp-no-tva",
            Some(policy_by_name("pmsgp-no-tva").expect("registered")),
        ),
    ]
    .into_iter()
    .filter_map(|(name, p)| p.map(|p| (name, p)))
    .collect();
    for (name, mut policy) in policies {
        let mut attempt = 0u64;
        for k in 0..piles.len() {
            renderer
                .prepare(&SceneGeometry::of_pile(&piles[k], &scene.spec.table))
                .expect("prepared");
            group.bench_function(format!("{name}/seed{k}"), |b| {
                b.iter_custom(|iters| {
                    plan_time(
                        policy.as_mut(),
                        renderer.as_mut(),
                        &poses[k],
                        &scene,
                        &mut attempt,
                        iters,
                    )
                })
            });
        }
    }
    // The baselines plan on the home view without moving the camera: one benchmark per view.
    for name in [
        "quality-argmax",
        "random-antipodal",
        "graspnet-planar-style",
        "mask-guided",
        "dexnet4-style",
    ] {
        let mut policy = policy_by_name(name).expect("registered");
        let mut attempt = 0u64;
        renderer
            .prepare(&SceneGeometry::of_pile(&piles[0], &scene.spec.table))
            .expect("prepared");
        group.bench_function(format!("{name}/seed0"), |b| {
            b.iter_custom(|iters| {
                plan_time(
                    policy.as_mut(),
                    renderer.as_mut(),
                    &poses[0],
                    &scene,
                    &mut attempt,
                    iters,
                )
            })
        });
    }
    group.finish();
}

fn inference(c: &mut Criterion) {
    let model = PathBuf::from(".cache/models/grconvnet-random.onnx");
    if !model.is_file() {
        eprintln!(
            "onnx/grconvnet_random_224 skipped: {} is missing; run scripts/setup.sh",
            model.display()
        );
        return;
    }
    let files = ModelFiles {
        detector_model: Some(model),
        ..Default::default()
    };
    let mut det =
        match pmsgp::detect::grconvnet::GrConvNetOnnx::load(files.detector_model.as_deref().expect("a model file"))
            // The same crop every iteration: without the memo each one runs the network.
            .map(|d| Box::new(d.with_memo(0)) as Box<dyn pmsgp::detect::GraspDetector>)
        {
            Ok(d) => d,
            Err(e) => {
                eprintln!("onnx/grconvnet_random_224 skipped: {e}");
                return;
            }
        };
    let n = 224u32;
    let depth: Vec<f32> = (0..n * n).map(|k| 0.45 + 0.05 * ((k % 97) as f32 / 97.0)).collect();
    let rgb: Vec<[u8; 3]> = (0..n * n)
        .map(|k| [(k % 251) as u8, (k % 13) as u8 * 19, 128])
        .collect();
    let gripper = GripperSpec::default();
    let input = DetectorInput {
        size: n,
        rgb: &rgb,
        depth: &depth,
        fx: 600.0,
        gripper: &gripper,
        focus: None,
    };
    let mut group = c.benchmark_group("onnx");
    group.sample_size(10);
    group.bench_function("grconvnet_random_224", |b| b.iter(|| det.detect(&input).expect("runs")));
    group.finish();
}

criterion_group!(benches, planning, inference);
criterion_main!(benches);
