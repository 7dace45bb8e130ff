//! In a settled 50-object pile (high-clutter-household), rebuilt outside the timed part:
//! - `one_grasp_50_object_pile`: one grasp executed, the physics cost of an attempt. The grasp
//!   aims at the topmost object's bounding-box centre, closing across its narrower horizontal
//!   extent.
//! - `snapshot_50_object_pile`: the copy of the pile the protocol takes before every attempt,
//!   to go back to if the physics blows up.
//! - `oracle_attempt_50_object_pile`: a whole attempt with the oracle: home render, alignment
//!   renders, planning, eq. 1-3, execution (GPU renderer, the CPU one where there is no adapter).
//!
//! In a settled 100-object pile (extreme-clutter-household), simulated whole and with
//! `physics.grasp_neighbourhood` = 20 cm (the recommended value) and 5 cm (objects farther
//! than that from the jaws' reach held still), the pile put back to its settled state before
//! every iteration:
//! - `one_grasp_100_object_pile/{whole,neighbourhood_20cm,neighbourhood_5cm}`: one grasp at
//!   the topmost object, as above;
//! - `settle_after_grasp_100_object_pile/{...}`: the protocol's settle after that grasp (what
//!   came up taken away, at most 2 s), and the release of what was held.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, SamplingMode};
use pmsgp::camera::sensor::CalibrationError;
use pmsgp::execution::{execute, Workspace};
use pmsgp::grasp::GripperCommand;
use pmsgp::pile::{build_from_scene, Pile};
use pmsgp::policy::policy_by_name;
use pmsgp::render::SceneGeometry;
use pmsgp::render::{choose, RendererChoice};
use pmsgp::scene::Scene;
use pmsgp::trial::attempt;
use std::time::{Duration, Instant};

fn topmost_grasp(pile: &Pile) -> (GripperCommand, u32) {
    let mut best: Option<(u32, parry3d::bounding_volume::Aabb)> = None;
    for o in &pile.objects {
        let rb = &pile.world[o.bodies[0].handle];
        let a = pile.world[rb.colliders()[0]].compute_aabb();
        if best.as_ref().is_none_or(|b| a.maxs.z > b.1.maxs.z) {
            best = Some((o.id, a));
        }
    }
    let (id, a) = best.expect("a pile has objects");
    let e = a.extents();
    let (yaw, width) = if e.x < e.y {
        (0.0, e.x)
    } else {
        (std::f32::consts::FRAC_PI_2, e.y)
    };
    let c = a.center();
    (
        GripperCommand {
            position: [c.x, c.y, a.maxs.z],
            width,
            yaw,
        },
        id,
    )
}

fn grasp(c: &mut Criterion) {
    let scene = Scene::load("scenes/high-clutter-household.toml").expect("committed scene loads");
    let ws = Workspace {
        half_x: 0.6,
        half_y: 0.4,
        max_z: 0.4,
    };
    let spec = scene.spec.gripper.clone();
    let mut group = c.benchmark_group("execution");
    group.sample_size(10);
    group.bench_function("one_grasp_50_object_pile", |b| {
        b.iter_batched(
            || build_from_scene(&scene).expect("pile").0,
            |mut pile| {
                let (cmd, id) = topmost_grasp(&pile);
                execute(&mut pile.world, &cmd, Some(id), &ws, &spec).outcome
            },
            BatchSize::PerIteration,
        )
    });
    let settled = build_from_scene(&scene).expect("pile").0;
    group.bench_function("snapshot_50_object_pile", |b| b.iter(|| settled.snapshot()));
    // Setup and timed part both need the renderer; they never run at the same time.
    let renderer = std::cell::RefCell::new(choose(RendererChoice::Auto).expect("a renderer").0);
    let mut policy = policy_by_name("oracle").expect("oracle is registered");
    let cal = CalibrationError::sample(&scene.spec.sensor, 0, 0);
    let mut k = 0;
    group.bench_function("oracle_attempt_50_object_pile", |b| {
        b.iter_batched(
            || {
                let pile = build_from_scene(&scene).expect("pile").0;
                renderer
                    .borrow_mut()
                    .prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))
                    .expect("prepared");
                pile
            },
            |mut pile| {
                k += 1;
                let mut r = renderer.borrow_mut();
                attempt(&scene, &mut pile, r.as_mut(), policy.as_mut(), &cal, &spec, k, false).expect("attempt")
            },
            BatchSize::PerIteration,
        )
    });
    group.finish();
}

/// The two variants of the 100-object benchmarks: name and `physics.grasp_neighbourhood`.
const REACH: [(&str, f32); 3] = [
    ("whole", 0.0),
    ("neighbourhood_20cm", 0.20),
    ("neighbourhood_5cm", 0.05),
];

fn neighbourhood(c: &mut Criterion) {
    let scene = Scene::load("scenes/extreme-clutter-household.toml").expect("committed scene loads");
    let (mut pile, _) = build_from_scene(&scene).expect("pile");
    let settled = pile.snapshot();
    let (cmd, id) = topmost_grasp(&pile);
    let ws = Workspace::of(&scene.spec);
    let spec = scene.spec.gripper.clone();
    let settle_steps = (2.0 * scene.spec.physics.step_hz).ceil() as u32;
    // Puts the pile back and runs the grasp; the grasp's time.
    let grasp = |pile: &mut Pile, reach: f32| -> (Duration, Vec<u32>) {
        pile.restore(settled.clone());
        let t = Instant::now();
        if reach > 0.0 {
            pile.hold_still_beyond([cmd.position[0], cmd.position[1]], spec.reach(), Some(id), reach);
        }
        let done = execute(&mut pile.world, &cmd, Some(id), &ws, &spec);
        (t.elapsed(), done.lifted)
    };
    let mut group = c.benchmark_group("execution");
    // Seconds an iteration: the same number of iterations in every sample, not criterion's
    // linear ramp (1 + 2 + ... + 10 grasps per benchmark).
    group.sample_size(10).sampling_mode(SamplingMode::Flat);
    for (name, reach) in REACH {
        group.bench_function(format!("one_grasp_100_object_pile/{name}"), |b| {
            b.iter_custom(|iters| (0..iters).map(|_| grasp(&mut pile, reach).0).sum())
        });
        group.bench_function(format!("settle_after_grasp_100_object_pile/{name}"), |b| {
            b.iter_custom(|iters| {
                (0..iters)
                    .map(|_| {
                        let (_, lifted) = grasp(&mut pile, reach);
                        let t = Instant::now();
                        pile.remove(&lifted);
                        pile.resettle(&scene.spec.physics, settle_steps);
                        t.elapsed()
                    })
                    .sum()
            })
        });
    }
    group.finish();
}

criterion_group!(benches, grasp, neighbourhood);
criterion_main!(benches);
