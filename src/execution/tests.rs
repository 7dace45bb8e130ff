use super::*;
use crate::catalog::{rigid, Appearance, Category, ObjectModel, Texture};
use crate::scene::PhysicsSpec;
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
fn a_heavy_smooth_object_slips() {
    let mut w = box_on_table([0.04, 0.02, 0.025], 3.0, 0.02, [0.0, 0.0]);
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
    let start = *w.bodies[neighbour[0].handle].translation();
    settle(&mut w);
    let start_settled = *w.bodies[neighbour[0].handle].translation();
    let cmd = GripperCommand {
        position: [0.0, 0.0, 0.05],
        width: 0.04,
        yaw: 0.0,
    };
    let outcome = run(&mut w, cmd, Some(1));
    let moved = (w.bodies[neighbour[0].handle].translation() - start_settled).norm();
    assert!(
        outcome == Outcome::Failure(FailureCause::Collision) || moved > 0.005,
        "{outcome:?}, neighbour moved {moved} m (from {start})"
    );
}
