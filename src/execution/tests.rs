use super::*;
use crate::catalog::{rigid, Appearance, Category, ObjectModel, Texture};
use crate::scene::PhysicsSpec;
use nalgebra::UnitQuaternion;
use parry3d::shape::SharedShape;

fn table_world() -> PhysicsWorld {
    let mut w = PhysicsWorld::new(&PhysicsSpec::default());
    w.add_fixed_box(
        Isometry3::translation(0.0, 0.0, -0.02),
        Vector3::new(0.6, 0.4, 0.02),
        0.5,
    );
    w
}

fn cuboid(hx: f32, hy: f32, hz: f32, mass: f32, friction: f32) -> ObjectModel {
    rigid(
        Category::Mesh,
        "box".into(),
        SharedShape::cuboid(hx, hy, hz),
        mass,
        friction,
        Appearance {
            color: [200, 0, 0],
            texture: Texture::Plain,
        },
    )
}

fn settle(w: &mut PhysicsWorld) {
    for _ in 0..120 {
        w.step();
    }
}

const WS: Workspace = Workspace {
    half_x: 0.6,
    half_y: 0.4,
    max_z: 0.4,
};

fn run(w: &mut PhysicsWorld, cmd: GripperCommand, target: Option<u32>) -> Outcome {
    execute(w, &cmd, target, &WS, &GripperSpec::default()).outcome
}

/// A settled box of half extents `h` (mass, friction) with its centre at `at`, id 1.
fn box_on_table(h: [f32; 3], mass: f32, friction: f32, at: [f32; 2]) -> PhysicsWorld {
    let mut w = table_world();
    w.spawn(
        &cuboid(h[0], h[1], h[2], mass, friction),
        1,
        Isometry3::translation(at[0], at[1], h[2]),
    );
    settle(&mut w);
    w
}

fn command(x: f32, y: f32, z: f32, width: f32, yaw: f32) -> GripperCommand {
    GripperCommand {
        position: [x, y, z],
        width,
        yaw,
    }
}

const ACROSS_Y: f32 = std::f32::consts::FRAC_PI_2;

#[test]
fn a_cuboid_grasped_across_its_short_side_at_its_centre_comes_up() {
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0]);
    // Closing along world y, across the 4 cm side.
    let outcome = run(&mut w, command(0.0, 0.0, 0.05, 0.04, ACROSS_Y), Some(1));
    assert_eq!(outcome, Outcome::Success { lifted: vec![1] });
}

#[test]
fn a_side_wider_than_the_stroke_cannot_be_grasped() {
    let mut w = box_on_table([0.06, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0]);
    // Closing along world x, across the 12 cm side.
    assert!(!run(&mut w, command(0.0, 0.0, 0.05, 0.12, 0.0), Some(1)).is_success());
}

#[test]
fn a_grasp_on_bare_table_is_empty() {
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.2, 0.2]);
    let outcome = run(&mut w, command(-0.2, -0.1, 0.0, 0.04, 0.0), None);
    assert_eq!(outcome, Outcome::Failure(FailureCause::Empty));
}

#[test]
fn an_object_heavier_than_the_grip_can_carry_slips() {
    // 8 kg: 78 N of weight against 2 x 30 N at the pads' friction of 1.0.
    let mut w = box_on_table([0.04, 0.02, 0.025], 8.0, 0.02, [0.0, 0.0]);
    let outcome = run(&mut w, command(0.0, 0.0, 0.05, 0.04, ACROSS_Y), Some(1));
    assert_eq!(outcome, Outcome::Failure(FailureCause::Slipped));
}

#[test]
fn outside_the_workspace_is_unreachable() {
    let mut w = table_world();
    let cmd = GripperCommand {
        position: [0.9, 0.0, 0.05],
        width: 0.04,
        yaw: 0.0,
    };
    assert_eq!(run(&mut w, cmd, None), Outcome::Failure(FailureCause::Unreachable));
}

#[test]
fn a_finger_landing_on_a_neighbour_collides_or_pushes_it() {
    let mut w = table_world();
    w.spawn(
        &cuboid(0.02, 0.04, 0.025, 0.15, 0.6),
        1,
        Isometry3::translation(0.0, 0.0, 0.025),
    );
    // A taller neighbour right where the +x finger comes down.
    let neighbour = w.spawn(
        &cuboid(0.015, 0.04, 0.04, 0.15, 0.6),
        2,
        Isometry3::translation(0.042, 0.0, 0.04),
    );
    let start = *w[neighbour[0].handle].translation();
    settle(&mut w);
    let start_settled = *w[neighbour[0].handle].translation();
    let cmd = GripperCommand {
        position: [0.0, 0.0, 0.05],
        width: 0.04,
        yaw: 0.0,
    };
    let outcome = run(&mut w, cmd, Some(1));
    let moved = (w[neighbour[0].handle].translation() - start_settled).norm();
    assert!(
        outcome == Outcome::Failure(FailureCause::Collision) || moved > 0.005,
        "{outcome:?}, neighbour moved {moved} m (from {start})"
    );
}

fn execute_with(w: &mut PhysicsWorld, cmd: GripperCommand, target: Option<u32>, spec: &GripperSpec) -> Execution {
    execute(w, &cmd, target, &WS, spec)
}

/// A lying 16-sided cylinder along world x (a bottle or a tube, as the catalog makes them) of
/// radius `r` and half length `h`, its centre at the origin.
fn cylinder_x(r: f32, h: f32, mass: f32, friction: f32) -> ObjectModel {
    let lying = Isometry3::from_parts(
        Translation3::new(-h, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), std::f32::consts::FRAC_PI_2),
    );
    let pieces = crate::catalog::shapes::lathe(&[(r, 0.0), (r, 2.0 * h)], 16).unwrap();
    let shape = SharedShape::compound(pieces.into_iter().map(|(p, s)| (lying * p, s)).collect());
    let mut m = cuboid(0.01, 0.01, 0.01, mass, friction);
    m.parts[0].shape = shape;
    m
}

#[test]
fn a_rubber_pad_grips_a_smooth_object_like_rubber_not_like_the_object() {
    // A 300 g PET-like box (friction 0.2): pads take the larger coefficient, so 2 x 30 N at 1.0.
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.3, 0.2, [0.0, 0.0]);
    let e = execute_with(
        &mut w,
        command(0.0, 0.0, 0.05, 0.04, ACROSS_Y),
        Some(1),
        &GripperSpec::default(),
    );
    assert!(e.outcome.is_success(), "{:?}", e.outcome);
    assert!((e.trace.grip_friction - 1.0).abs() < 1e-3, "{:?}", e.trace);
    assert!(e.trace.grip_force > 20.0, "{:?}", e.trace);
}

#[test]
fn a_bag_on_a_pile_is_lifted_from_a_grasp_15_mm_deep() {
    // A 60 g snack bag, 20 mm thick, lying on a box; the tips aim 15 mm below its top.
    let mut w = table_world();
    w.spawn(
        &cuboid(0.06, 0.05, 0.02, 0.3, 0.5),
        2,
        Isometry3::translation(0.0, 0.0, 0.02),
    );
    w.spawn(
        &cuboid(0.035, 0.025, 0.01, 0.06, 0.5),
        1,
        Isometry3::translation(0.0, 0.0, 0.05),
    );
    settle(&mut w);
    let top = w.object_aabb(1).unwrap().maxs.z;
    let spec = GripperSpec {
        insertion: 0.015,
        ..GripperSpec::default()
    };
    let e = execute_with(&mut w, command(0.0, 0.0, top, 0.05, ACROSS_Y), Some(1), &spec);
    assert_eq!(e.outcome, Outcome::Success { lifted: vec![1] }, "{:?}", e.trace);
    assert!((e.trace.grip_depth - 0.015).abs() < 0.003, "{:?}", e.trace);
}

#[test]
fn a_bottle_lying_on_a_box_is_held_through_the_lift() {
    // A full 500 ml bottle (510 g, r 33 mm, 20 cm, PET friction 0.25) lying on a box.
    let mut w = table_world();
    w.spawn(
        &cuboid(0.08, 0.06, 0.03, 0.4, 0.5),
        2,
        Isometry3::translation(0.0, 0.0, 0.03),
    );
    w.spawn(
        &cylinder_x(0.033, 0.1, 0.51, 0.25),
        1,
        Isometry3::translation(0.0, 0.0, 0.06 + 0.033),
    );
    settle(&mut w);
    let top = w.object_aabb(1).unwrap().maxs.z;
    let e = execute_with(
        &mut w,
        command(0.0, 0.0, top, 0.066, ACROSS_Y),
        Some(1),
        &GripperSpec::default(),
    );
    assert_eq!(e.outcome, Outcome::Success { lifted: vec![1] }, "{:?}", e.trace);
    assert_eq!(e.trace.lost_at, None, "{:?}", e.trace);
}

#[test]
fn a_failure_names_its_mechanism_and_a_success_none() {
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0]);
    let ok = execute_with(
        &mut w,
        command(0.0, 0.0, 0.05, 0.04, ACROSS_Y),
        Some(1),
        &GripperSpec::default(),
    );
    assert!(ok.outcome.is_success() && ok.mechanism.is_none());
    // 3 kg at friction 0.02 against pads of friction 0.02 (pad_friction 0): too heavy to hold.
    let mut w = box_on_table([0.04, 0.02, 0.025], 3.0, 0.02, [0.0, 0.0]);
    let slick = GripperSpec {
        pad_friction: 0.0,
        ..GripperSpec::default()
    };
    let e = execute_with(&mut w, command(0.0, 0.0, 0.05, 0.04, ACROSS_Y), Some(1), &slick);
    assert_eq!(e.outcome, Outcome::Failure(FailureCause::Slipped));
    assert_eq!(e.mechanism, Some(Mechanism::Heavy), "{:?}", e.trace);
}

#[test]
fn the_side_view_shows_fingers_target_and_table() {
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0]);
    let e = execute_traced(
        &mut w,
        &command(0.0, 0.0, 0.05, 0.04, ACROSS_Y),
        Some(1),
        &WS,
        &GripperSpec::default(),
        true,
    );
    let img = e.side_view.expect("asked for");
    let count = |rgb: [u8; 3]| img.pixels().filter(|p| p.0 == rgb).count();
    assert!(count([40, 170, 60]) > 1000, "the target is drawn green");
    assert!(count([90, 90, 90]) > 1000, "the gripper grey");
    assert!(count([150, 110, 70]) > 1000, "the table brown");
}

/// A dumbbell lying along world y: a 2 cm ball at the origin (id 1) and a 2.5 cm ball 8 cm
/// along y, 80 g in all; its centre of mass is 5 cm from the small ball's centre.
fn dumbbell_on_table() -> PhysicsWorld {
    let mut w = table_world();
    let shape = SharedShape::compound(vec![
        (Isometry3::identity(), SharedShape::ball(0.02)),
        (Isometry3::translation(0.0, 0.08, 0.005), SharedShape::ball(0.025)),
    ]);
    let model = rigid(
        Category::Mesh,
        "dumbbell".into(),
        shape,
        0.08,
        0.5,
        Appearance {
            color: [0, 200, 0],
            texture: Texture::Plain,
        },
    );
    w.spawn(&model, 1, Isometry3::translation(0.0, 0.0, 0.02));
    settle(&mut w);
    w
}

/// How far the dumbbell's axis (small ball to big ball) leans from where it was, degrees.
/// The dumbbell's body: the parent of object 1's collider.
fn dumbbell(w: &PhysicsWorld) -> &rapier3d::prelude::RigidBody {
    let (_, c) = w.colliders().find(|(_, c)| c.user_data == 1).unwrap();
    &w[c.parent().unwrap()]
}

fn dumbbell_turn(w: &PhysicsWorld, before: &Isometry3<f32>) -> f32 {
    let rb = dumbbell(w);
    let axis = |p: &Isometry3<f32>| p.rotation * Vector3::y();
    axis(rb.position()).angle(&axis(before)).to_degrees()
}

#[test]
fn the_pad_patch_keeps_an_object_gripped_off_its_centre_of_mass_from_pivoting() {
    // Gripped at the small ball's equator, closing along x: each pad touches it at one point,
    // and the weight's torque about the closing axis is 0.04 N m.
    let turn = |points: u32| {
        let mut w = dumbbell_on_table();
        let rb = dumbbell(&w);
        let before = *rb.position();
        let spec = GripperSpec {
            pad_patch_points: points,
            ..GripperSpec::default()
        };
        let e = execute_with(&mut w, command(0.0, 0.0, 0.04, 0.04, 0.0), Some(1), &spec);
        (e.outcome, dumbbell_turn(&w, &before))
    };
    let (patched, patched_turn) = turn(4);
    assert!(patched.is_success(), "{patched:?}");
    assert!(patched_turn < 12.0, "turned {patched_turn} degrees with the patch");
    // One point per pad resists no twist: the big ball swings down.
    let (_, bare_turn) = turn(1);
    assert!(bare_turn > 30.0, "turned only {bare_turn} degrees without the patch");
}

#[test]
fn the_jaws_squeeze_a_thin_object_with_the_full_force_and_stay_centred() {
    // A 12 mm thick card standing on its edge, 1 cm off the grasp centre along the closing
    // axis: a spring to the closed position gave it a fraction of the force.
    let mut w = box_on_table([0.006, 0.03, 0.03], 0.05, 0.5, [0.01, 0.0]);
    let spec = GripperSpec::default();
    let e = execute_with(&mut w, command(0.0, 0.0, 0.06, 0.032, 0.0), Some(1), &spec);
    assert!(e.outcome.is_success(), "{:?}", e.outcome);
    assert!(
        e.trace.grip_force > 0.9 * spec.force,
        "squeezed with {} N of {}",
        e.trace.grip_force,
        spec.force
    );
    // Both jaws move together about the palm's axis, so the card ends up on it.
    let rb = dumbbell(&w);
    assert!(rb.translation().x.abs() < 0.002, "card at x = {}", rb.translation().x);
}

#[test]
fn a_label_stopped_once_decided_agrees_with_the_whole_execution() {
    // Grasps that lift, slip, miss and land on the object, on a box and a dumbbell.
    let mut cases: Vec<(fn() -> PhysicsWorld, GripperCommand)> = Vec::new();
    fn a_box() -> PhysicsWorld {
        box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0])
    }
    for (dx, width, yaw) in [
        (0.0, 0.04, ACROSS_Y),
        (0.03, 0.04, ACROSS_Y),
        (0.0, 0.04, 0.0),
        (0.06, 0.04, ACROSS_Y),
        (0.0, 0.02, ACROSS_Y),
    ] {
        cases.push((a_box, command(dx, 0.0, 0.05, width, yaw)));
    }
    for (dy, yaw) in [(0.0, 0.0), (0.05, 0.0), (0.08, 0.0), (0.0, ACROSS_Y)] {
        cases.push((dumbbell_on_table, command(0.0, dy, 0.04, 0.045, yaw)));
    }
    let spec = GripperSpec::default();
    let mut outcomes = Vec::new();
    for (world, cmd) in cases {
        let whole = execute(&mut world(), &cmd, Some(1), &WS, &spec);
        let label = lifts(&mut world(), &cmd, 1, &WS, &spec);
        assert_eq!(label, whole.outcome.is_success(), "{cmd:?}: {:?}", whole.outcome);
        outcomes.push(whole.outcome.is_success());
    }
    // The set holds both kinds, or it tests nothing.
    assert!(outcomes.contains(&true) && outcomes.contains(&false), "{outcomes:?}");
}

/// The phases of an execution, driven one at a time as `run` sequences them: a descent onto a
/// box's top stops on it (and backs off), a descent beside it reaches the planned height; the
/// jaws then close on the box and hold it, and the lift carries it without losing it.
#[test]
fn the_phases_descend_close_and_lift_each_do_their_part() {
    let spec = GripperSpec::default();
    let yaw = ACROSS_Y;
    let palm_at = |z: f32| palm_pose(&Vector3::new(0.0, 0.0, z), yaw, &spec);

    // Jaws 2 cm open above a 4 cm box: the fingers land on its top, 5 cm up.
    let mut w = box_on_table([0.04, 0.02, 0.025], 0.15, 0.6, [0.0, 0.0]);
    let mut g = Gripper::build(&mut w, palm_at(0.09), 0.02, &spec);
    g.hold_open(&mut w, 0.02, &spec);
    let mut trace = Trace::default();
    let d = descend(&mut w, &mut g, palm_at(0.02), &spec, &mut trace);
    assert_eq!(trace.stopped_on, Some(1));
    assert!(d.struck.contains(&1));
    let tip_z = d.pose.translation.z - PALM_HALF_HEIGHT - spec.finger_length;
    assert!(tip_z > 0.045, "stopped with the tips at {tip_z}");
    g.remove(&mut w);

    // Open wider than the box: the descent reaches the planned height, then close and lift.
    let opening = 0.04 + spec.opening_margin;
    let mut g = Gripper::build(&mut w, palm_at(0.09), opening, &spec);
    g.hold_open(&mut w, opening, &spec);
    let mut trace = Trace::default();
    let planned = palm_at(0.025);
    let d = descend(&mut w, &mut g, planned, &spec, &mut trace);
    assert_eq!(trace.stopped_on, None);
    assert!((d.pose.translation.z - planned.translation.z).abs() < 1e-3);
    let held = close(&mut w, &mut g, d.pose, &spec, Some(1), &mut trace);
    assert_eq!(held, vec![1]);
    assert!(trace.touched_in_close);
    assert!(
        g.span(&w).0 < 0.04 + spec.finger_thickness + 0.002,
        "the jaws stalled on the box"
    );
    trace.held_after_close = true;
    let start_z = w.object_mass_centre(1).unwrap().1.z;
    let lost = lift_and_hold(&mut w, &mut g, d.pose, &spec, Some(1), &mut trace, true);
    assert!(!lost && trace.lost_at.is_none());
    let rise = w.object_mass_centre(1).unwrap().1.z - start_z;
    assert!(
        (rise - spec.lift).abs() < 0.01,
        "the box rose {rise} m of the {} m lift",
        spec.lift
    );
}
