//! What simulating only a grasp's neighbourhood (`physics.grasp_neighbourhood`) and putting
//! settled piles to sleep (`physics.sleep_after_settle`) do to outcomes and to the physics
//! time of an attempt, grasp by grasp.
//!
//! For each pile (a scene, seeds 0..N), the oracle clears it for a number of attempts with the
//! whole pile simulated (the reference chain). Before each of its attempts the pile's state is
//! copied and the same attempt (same plan: the oracle is deterministic) is run from that state
//! with each variant; the outcome, the objects that came up and, after the settle that follows,
//! how far every object ended from where the reference left it are compared with the
//! reference's.
//!
//! ```text
//! cargo run --release --example grasp_neighbourhood -- scenes/extreme-clutter-household.toml 2 6
//! ```
//! (scene, piles, attempts per pile). ARCHITECTURE.md, "What a grasp simulates",
//! records what it printed.

use pmsgp::camera::sensor::CalibrationError;
use pmsgp::pile::{build_from_scene, Pile};
use pmsgp::policy::policy_by_name;
use pmsgp::render::cpu::CpuRenderer;
use pmsgp::render::{Renderer, SceneGeometry};
use pmsgp::scene::Scene;
use pmsgp::trial::{attempt, trial_seed};
use std::time::{Duration, Instant};

struct Variant {
    name: &'static str,
    neighbourhood: f32,
    sleep: bool,
}

const VARIANTS: [Variant; 6] = [
    Variant {
        name: "whole pile",
        neighbourhood: 0.0,
        sleep: false,
    },
    Variant {
        name: "asleep",
        neighbourhood: 0.0,
        sleep: true,
    },
    Variant {
        name: "asleep, neighbourhood 20 cm",
        neighbourhood: 0.20,
        sleep: true,
    },
    Variant {
        name: "asleep, neighbourhood 10 cm",
        neighbourhood: 0.10,
        sleep: true,
    },
    Variant {
        name: "asleep, neighbourhood 5 cm",
        neighbourhood: 0.05,
        sleep: true,
    },
    Variant {
        name: "neighbourhood 5 cm",
        neighbourhood: 0.05,
        sleep: false,
    },
];

#[derive(Default)]
struct Tally {
    attempts: u32,
    same_outcome: u32,
    successes: u32,
    exec: Duration,
    settle: Duration,
    /// Largest distance an object ended from the reference's end position, per attempt.
    drift: Vec<f32>,
}

/// What one attempt did.
struct Run {
    outcome: String,
    lifted: Vec<u32>,
    /// End positions of the objects left, after the settle.
    ends: Vec<(u32, [f32; 3])>,
    exec: Duration,
    settle: Duration,
    /// Whether the settle after it passed the settle test.
    settled: bool,
}

/// One attempt from the pile's current state with `scene`'s physics.
fn run_one(scene: &Scene, pile: &mut Pile, renderer: &mut dyn Renderer, index: u64) -> Run {
    let mut policy = policy_by_name("oracle").expect("oracle is registered");
    let cal = CalibrationError::sample(&scene.spec.sensor, scene.spec.seed, 0);
    let rec = attempt(
        scene,
        pile,
        renderer,
        policy.as_mut(),
        &cal,
        &scene.spec.gripper,
        index,
        false,
    )
    .expect("attempt");
    let t = Instant::now();
    pile.remove(&rec.lifted);
    let steps = (2.0 * scene.spec.physics.step_hz).ceil() as u32;
    let (settled, _) = pile.resettle(&scene.spec.physics, steps);
    let settle = t.elapsed();
    let ends = pile
        .present_ids()
        .into_iter()
        .filter_map(|id| pile.position(id).map(|p| (id, [p.x, p.y, p.z])))
        .collect();
    let outcome = match &rec.outcome {
        pmsgp::execution::Outcome::Success { .. } => "success".to_string(),
        pmsgp::execution::Outcome::Failure(c) => c.name().to_string(),
    };
    Run {
        outcome,
        lifted: rec.lifted,
        ends,
        exec: rec.exec,
        settle,
        settled,
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args
        .get(1)
        .map_or("scenes/extreme-clutter-household.toml", String::as_str);
    let piles: u32 = args.get(2).and_then(|a| a.parse().ok()).unwrap_or(2);
    let attempts: u64 = args.get(3).and_then(|a| a.parse().ok()).unwrap_or(6);
    let base = Scene::load(path).expect("scene loads");
    let mut tallies: Vec<Tally> = VARIANTS.iter().map(|_| Tally::default()).collect();
    for p in 0..piles {
        let scene = base.clone().with_seed(trial_seed(base.spec.seed, p));
        let (mut pile, _) = build_from_scene(&scene).expect("pile");
        let mut renderer = CpuRenderer::new();
        renderer
            .prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))
            .expect("prepared");
        let mut settled = pile.settled;
        for k in 0..attempts {
            if pile.present_ids().is_empty() {
                break;
            }
            let before = pile.snapshot();
            let mut results = Vec::new();
            // The reference last, so the chain goes on from its state.
            for v in VARIANTS.iter().rev() {
                pile.restore(before.clone());
                if v.sleep && settled {
                    // As `sleep_after_settle` would have left it after the last settle.
                    pile.sleep();
                }
                let mut s = scene.clone();
                s.spec.physics.grasp_neighbourhood = v.neighbourhood;
                s.spec.physics.sleep_after_settle = v.sleep;
                results.push(run_one(&s, &mut pile, &mut renderer, k));
            }
            results.reverse();
            let reference = &results[0];
            settled = reference.settled;
            for (t, r) in tallies.iter_mut().zip(&results) {
                t.attempts += 1;
                t.same_outcome += u32::from(r.outcome == reference.outcome && r.lifted == reference.lifted);
                t.successes += u32::from(r.outcome == "success");
                t.exec += r.exec;
                t.settle += r.settle;
                let drift = r
                    .ends
                    .iter()
                    .filter_map(|(id, a)| {
                        let b = reference.ends.iter().find(|(j, _)| j == id)?.1;
                        Some(((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt())
                    })
                    .fold(0.0, f32::max);
                t.drift.push(drift);
            }
            println!(
                "pile {p} attempt {k}: {}",
                results
                    .iter()
                    .map(|r| format!(
                        "{} {:?} exec {:.0} ms settle {:.0} ms",
                        r.outcome,
                        r.lifted,
                        r.exec.as_secs_f64() * 1e3,
                        r.settle.as_secs_f64() * 1e3
                    ))
                    .collect::<Vec<_>>()
                    .join(" | ")
            );
        }
    }
    println!("\n{path}: {piles} piles, up to {attempts} attempts each");
    println!("| variant | same outcome | successes | exec per attempt | settle per attempt | median / max drift |");
    println!("|---|---|---|---|---|---|");
    for (v, t) in VARIANTS.iter().zip(&mut tallies) {
        t.drift.sort_by(f32::total_cmp);
        let n = t.attempts.max(1) as f64;
        println!(
            "| {} | {} of {} | {} | {:.0} ms | {:.0} ms | {:.1} / {:.1} mm |",
            v.name,
            t.same_outcome,
            t.attempts,
            t.successes,
            t.exec.as_secs_f64() * 1e3 / n,
            t.settle.as_secs_f64() * 1e3 / n,
            t.drift.get(t.drift.len() / 2).copied().unwrap_or(0.0) * 1e3,
            t.drift.last().copied().unwrap_or(0.0) * 1e3,
        );
    }
}
