//! `physics.grasp_neighbourhood` and `physics.sleep_after_settle` (issue 16's physics levers)
//! keep grasp outcomes at a 20 cm neighbourhood. On a fixed set of grasps in settled 50-object
//! piles, each executed from the same state with the whole pile simulated and with only the
//! gripper's neighbourhood (objects farther than 20 cm from the jaws' reach and from the
//! grasped object held still; the pile put to sleep after), every grasp whose whole-pile outcome is
//! *determined* keeps its success or failure, and the settle after it leaves nothing held.
//!
//! "Determined" is measured, not assumed: a grasp in clutter can be on a knife edge, where
//! moving it by half a millimetre flips its outcome (one of these twelve flips success ->
//! slipped under every 0.5 mm shift, and under holding one object at the far side of the pile
//! still, which changes nothing but the solver's order). No change to the simulation keeps
//! those, so they are reported, not compared. On this set smaller neighbourhoods do change
//! determined outcomes (5 cm and 10 cm: one of eleven each, slipped -> success; measured
//! 2026-12-17, ARCHITECTURE.md "What a grasp simulates"), which is why the key is
//! off by default. `examples/grasp_neighbourhood.rs` measures more piles, with times.

mod common;

use pmsgp::execution::{execute, Outcome, Workspace};
use pmsgp::grasp::GripperCommand;
use pmsgp::pile::{build_from_scene, Pile};
use pmsgp::scene::Scene;

/// A grasp at each of the `n` highest objects: at the top of its box's centre, closing across
/// its narrower horizontal extent (no planner: some of these fail, which the set needs).
fn grasps(pile: &Pile, n: usize) -> Vec<(GripperCommand, u32)> {
    let mut tops: Vec<(u32, parry3d::bounding_volume::Aabb)> = pile
        .objects
        .iter()
        .map(|o| {
            let rb = &pile.world[o.bodies[0].handle];
            (o.id, pile.world[rb.colliders()[0]].compute_aabb())
        })
        .collect();
    tops.sort_by(|a, b| b.1.maxs.z.total_cmp(&a.1.maxs.z).then(a.0.cmp(&b.0)));
    tops.into_iter()
        .take(n)
        .map(|(id, a)| {
            let (e, c) = (a.extents(), a.center());
            let (yaw, width) = if e.x < e.y {
                (0.0, e.x)
            } else {
                (std::f32::consts::FRAC_PI_2, e.y)
            };
            let cmd = GripperCommand {
                position: [c.x, c.y, a.maxs.z],
                width,
                yaw,
            };
            (cmd, id)
        })
        .collect()
}

/// One grasp's outcomes: whole pile, whole pile with the grasp shifted 0.5 mm along x and
/// along y, and the neighbourhood.
#[derive(Debug)]
struct Compared {
    scene: &'static str,
    object: u32,
    whole: Outcome,
    shifted: [Outcome; 2],
    near: Outcome,
}

impl Compared {
    fn determined(&self) -> bool {
        self.shifted.iter().all(|o| o.is_success() == self.whole.is_success())
    }
}

#[test]
fn a_grasp_on_its_neighbourhood_keeps_every_determined_outcome_of_the_whole_pile() {
    let mut all: Vec<Compared> = Vec::new();
    for (scene_name, seed) in [
        ("high-clutter-household", 3),
        ("high-clutter-toys", 1),
        ("high-clutter-snacks", 0),
    ] {
        let scene = Scene::load(common::scene(scene_name)).unwrap().with_seed(seed);
        let mut local = scene.clone();
        local.spec.physics.grasp_neighbourhood = 0.20;
        local.spec.physics.sleep_after_settle = true;
        let (mut pile, _) = build_from_scene(&scene).unwrap();
        assert!(pile.settled, "{scene_name}: the pile did not settle");
        let settled = pile.snapshot();
        let ws = Workspace::of(&scene.spec);
        let g = &scene.spec.gripper;
        for (cmd, id) in grasps(&pile, 4) {
            let whole = |pile: &mut Pile, dx: f32, dy: f32| {
                pile.restore(settled.clone());
                let mut c = cmd;
                c.position[0] += dx;
                c.position[1] += dy;
                execute(&mut pile.world, &c, Some(id), &ws, g).outcome
            };
            let reference = whole(&mut pile, 0.0, 0.0);
            let shifted = [whole(&mut pile, 5e-4, 0.0), whole(&mut pile, 0.0, 5e-4)];
            pile.restore(settled.clone());
            let [x, y, _] = cmd.position;
            pile.hold_still_beyond([x, y], g.reach(), Some(id), local.spec.physics.grasp_neighbourhood);
            assert!(!pile.held.is_empty(), "{scene_name}: nothing is far from object {id}");
            let done = execute(&mut pile.world, &cmd, Some(id), &ws, g);
            pile.remove(&done.lifted);
            pile.resettle(&local.spec.physics, 240);
            assert!(
                pile.held.is_empty(),
                "{scene_name}: the settle after the grasp released nothing"
            );
            all.push(Compared {
                scene: scene_name,
                object: id,
                whole: reference,
                shifted,
                near: done.outcome,
            });
        }
    }
    let table: String = all
        .iter()
        .map(|c| format!("\n{c:?} determined: {}", c.determined()))
        .collect();
    let determined: Vec<&Compared> = all.iter().filter(|c| c.determined()).collect();
    for c in &determined {
        assert_eq!(
            c.whole.is_success(),
            c.near.is_success(),
            "{} object {}: the neighbourhood changed a determined outcome{table}",
            c.scene,
            c.object
        );
    }
    // The set must hold determined successes and failures, or it tests little.
    let successes = determined.iter().filter(|c| c.whole.is_success()).count();
    assert!(successes >= 2 && determined.len() - successes >= 2, "{table}");
}
