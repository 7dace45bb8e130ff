//! Grasp execution in the physics world: an xArm-like parallel-jaw gripper driven top-down.
//!
//! The palm is a kinematic body moved along a scripted path; the two fingers are dynamic bodies
//! on prismatic joints to the palm, closed by position motors under a force limit, so what they
//! hold is held by contact and friction alone: no object is teleported or attached. Palm and
//! fingers collide with everything but each other, so neighbours the fingers hit get pushed.
//!
//! One execution is a sequence of phases: place the open gripper above the target, descend to
//! the grasp height, close, lift, hold; the outcome is read from contacts and heights.

use crate::grasp::GripperCommand;
use crate::physics::PhysicsWorld;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::Serialize;

/// The gripper and its motion. Defaults are an xArm gripper's: 86 mm stroke, 20 mm pads.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GripperSpec {
    /// Largest jaw opening, metres.
    pub stroke: f32,
    /// Pad extent across the closing direction, metres.
    pub pad_width: f32,
    /// Finger thickness along the closing direction, metres.
    pub finger_thickness: f32,
    /// How much wider than the commanded width the jaws open, metres (half each side), so
    /// that a grasp planned at an object's exact width does not land its fingers on it.
    pub opening_margin: f32,
    /// Finger length below the palm, metres.
    pub finger_length: f32,
    /// Grip force limit per finger, newtons.
    pub force: f32,
    /// Friction coefficient of the pads (rubber).
    pub pad_friction: f32,
    /// How far below the surface at the grasp centre the finger tips go, metres. 3.5 cm puts
    /// them at or below the equator of the thickest round goods (r <= 3.5 cm); at 2 cm lone
    /// cans and bottles slipped out upwards (measured).
    pub insertion: f32,
    /// Lowest finger-tip height above the table, metres: the fingers never go into it.
    pub min_tip_height: f32,
    /// Start of the descent above the grasp height, metres.
    pub approach: f32,
    /// Lift height and hold time.
    pub lift: f32,
    pub hold_s: f32,
    /// Palm speed while descending and lifting, m/s.
    pub speed: f32,
    /// Contact force on palm and fingers at which the descent stops, newtons (the arm's
    /// collision detection).
    pub stop_force: f32,
    /// How far the palm backs off after a descent stopped on contact, metres.
    pub back_off: f32,
    /// Natural frequency of rapier's soft contacts during the grasp, Hz. Contact stiffness
    /// scales with its square: at the piles' 30 Hz a 30 N grip sank the fingers 14 mm into a
    /// 120 g box and rotated boxes slipped out; at 120 Hz the jaws stop at the surface.
    pub contact_hz: f32,
}

impl Default for GripperSpec {
    fn default() -> Self {
        GripperSpec {
            stroke: 0.086,
            pad_width: 0.020,
            finger_thickness: 0.010,
            opening_margin: 0.010,
            finger_length: 0.050,
            force: 30.0,
            pad_friction: 1.0,
            insertion: 0.035,
            min_tip_height: 0.003,
            approach: 0.12,
            lift: 0.20,
            hold_s: 0.5,
            speed: 0.15,
            stop_force: 10.0,
            back_off: 0.004,
            contact_hz: 120.0,
        }
    }
}

impl GripperSpec {
    /// Half extents of the palm's footprint [along the closing direction, across it], metres:
    /// it spans the full stroke and both fingers, with 4 mm of housing around them.
    pub fn palm_half_extents(&self) -> [f32; 2] {
        [
            self.stroke / 2.0 + self.finger_thickness + 0.004,
            self.pad_width / 2.0 + 0.004,
        ]
    }
}

/// Why a grasp attempt failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureCause {
    /// The policy planned none.
    NoGrasp,
    /// The jaws closed on nothing.
    Empty,
    /// Something was held after closing and lost during lift or hold.
    Slipped,
    /// The gripper struck a non-target object on the way down, and the grasp failed.
    Collision,
    /// Something other than the target came up.
    WrongObject,
    /// Outside the workspace or the height limits.
    Unreachable,
    /// The simulation blew up during the grasp or the settling after it (non-finite or
    /// impossibly fast bodies, or the engine panicked): the harness's failure, not the policy's
    /// success. The pile is put back to its state before the attempt.
    PhysicsError,
}

impl FailureCause {
    pub fn name(self) -> &'static str {
        match self {
            FailureCause::NoGrasp => "no_grasp",
            FailureCause::Empty => "empty",
            FailureCause::Slipped => "slipped",
            FailureCause::Collision => "collision",
            FailureCause::WrongObject => "wrong_object",
            FailureCause::Unreachable => "unreachable",
            FailureCause::PhysicsError => "physics_error",
        }
    }
}

/// What came of one executed grasp.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
pub enum Outcome {
    /// The target came up; `lifted` lists every object that came up with it.
    Success {
        lifted: Vec<u32>,
    },
    Failure(FailureCause),
}

impl Outcome {
    pub fn is_success(&self) -> bool {
        matches!(self, Outcome::Success { .. })
    }
}

/// An executed grasp: its outcome, and every object that came up (also when the outcome is
/// `wrong_object`: those are in the gripper, and the protocol takes them away).
#[derive(Debug, Clone, PartialEq)]
pub struct Execution {
    pub outcome: Outcome,
    pub lifted: Vec<u32>,
    /// What the fingers held between them when they had closed.
    pub held: Vec<u32>,
    /// How far above the planned grasp height the descent stopped (contact force over the
    /// arm's limit), metres; 0 when it got there.
    pub stopped_short: f32,
}

/// Where the gripper may go: the table's extent in x/y and a height ceiling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub half_x: f32,
    pub half_y: f32,
    pub max_z: f32,
}

/// The gripper's bodies in the world during one execution.
struct Gripper {
    palm: RigidBodyHandle,
    fingers: [RigidBodyHandle; 2],
    finger_colliders: [ColliderHandle; 2],
    joints: [ImpulseJointHandle; 2],
}

const GRIPPER_GROUP: Group = Group::GROUP_32;
/// Finger position servo (N/m, N s/m): stiff enough that the force limit, not the spring, sets
/// the grip once a finger is more than 1 cm from its target.
const FINGER_STIFFNESS: f32 = 3000.0;
const FINGER_DAMPING: f32 = 60.0;
const PALM_HALF_HEIGHT: f32 = 0.01;

fn groups() -> InteractionGroups {
    InteractionGroups::new(
        GRIPPER_GROUP,
        Group::ALL.difference(GRIPPER_GROUP),
        InteractionTestMode::And,
    )
}

/// Palm pose for finger tips at `tip` (world), closing along the yaw.
fn palm_pose(tip: &Vector3<f32>, yaw: f32, spec: &GripperSpec) -> Isometry3<f32> {
    let z = tip.z + spec.finger_length + PALM_HALF_HEIGHT;
    Isometry3::from_parts(
        Translation3::new(tip.x, tip.y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// Finger centre offsets along the closing axis (palm x) for a jaw opening.
fn finger_offsets(opening: f32, spec: &GripperSpec) -> [f32; 2] {
    let o = opening / 2.0 + spec.finger_thickness / 2.0;
    [-o, o]
}

fn build(world: &mut PhysicsWorld, palm_at: Isometry3<f32>, opening: f32, spec: &GripperSpec) -> Gripper {
    let palm = world
        .bodies
        .insert(RigidBodyBuilder::kinematic_position_based().pose(palm_at).build());
    let [half_span, half_width] = spec.palm_half_extents();
    let palm_collider = ColliderBuilder::cuboid(half_span, half_width, PALM_HALF_HEIGHT)
        .collision_groups(groups())
        .user_data(u32::MAX as u128)
        .build();
    world
        .colliders
        .insert_with_parent(palm_collider, palm, &mut world.bodies);
    let below = -(PALM_HALF_HEIGHT + spec.finger_length / 2.0);
    let offsets = finger_offsets(opening, spec);
    let mut fingers = [palm; 2];
    let mut finger_colliders = [ColliderHandle::invalid(); 2];
    let mut joints = [ImpulseJointHandle::invalid(); 2];
    for k in 0..2 {
        let local = Isometry3::translation(offsets[k], 0.0, below);
        let body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(palm_at * local)
                .ccd_enabled(true)
                .build(),
        );
        let collider = ColliderBuilder::cuboid(
            spec.finger_thickness / 2.0,
            spec.pad_width / 2.0,
            spec.finger_length / 2.0,
        )
        .mass(0.05)
        .friction(spec.pad_friction)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
        .collision_groups(groups())
        .user_data(u32::MAX as u128)
        .build();
        finger_colliders[k] = world.colliders.insert_with_parent(collider, body, &mut world.bodies);
        let limits = if k == 0 {
            [
                -(spec.stroke / 2.0 + spec.finger_thickness / 2.0),
                -spec.finger_thickness / 2.0,
            ]
        } else {
            [
                spec.finger_thickness / 2.0,
                spec.stroke / 2.0 + spec.finger_thickness / 2.0,
            ]
        };
        let joint = PrismaticJointBuilder::new(Vector::x_axis())
            .local_anchor1(point![0.0, 0.0, below])
            .local_anchor2(point![0.0, 0.0, 0.0])
            .limits(limits)
            .motor_model(MotorModel::ForceBased)
            .motor_position(offsets[k], FINGER_STIFFNESS, FINGER_DAMPING)
            .motor_max_force(spec.force)
            .contacts_enabled(false);
        joints[k] = world.impulse_joints.insert(palm, body, joint, true);
        fingers[k] = body;
    }
    Gripper {
        palm,
        fingers,
        finger_colliders,
        joints,
    }
}

fn set_fingers(world: &mut PhysicsWorld, g: &Gripper, opening: f32, spec: &GripperSpec) {
    for (joint, offset) in g.joints.iter().zip(finger_offsets(opening, spec)) {
        if let Some(j) = world.impulse_joints.get_mut(*joint, true) {
            j.data
                .set_motor_position(JointAxis::LinX, offset, FINGER_STIFFNESS, FINGER_DAMPING);
        }
    }
}

fn remove(world: &mut PhysicsWorld, g: &Gripper) {
    for b in [g.palm, g.fingers[0], g.fingers[1]] {
        world.bodies.remove(
            b,
            &mut world.islands,
            &mut world.colliders,
            &mut world.impulse_joints,
            &mut world.multibody_joints,
            true,
        );
    }
}

/// Moves the palm in a straight line to `to` at `speed`, stepping the world; after every step
/// `each` says whether to go on (an arm stops when it meets resistance). Returns where the
/// palm stopped.
fn move_palm(
    world: &mut PhysicsWorld,
    g: &Gripper,
    to: Isometry3<f32>,
    speed: f32,
    mut each: impl FnMut(&PhysicsWorld) -> bool,
) -> Isometry3<f32> {
    let from = *world.bodies[g.palm].position();
    let dist = (to.translation.vector - from.translation.vector).norm();
    let steps = ((dist / speed / world.params.dt).ceil() as u32).max(1);
    for s in 1..=steps {
        let t = s as f32 / steps as f32;
        let pose = Isometry3::from_parts(
            Translation3::from(from.translation.vector.lerp(&to.translation.vector, t)),
            from.rotation.slerp(&to.rotation, t),
        );
        world.bodies[g.palm].set_next_kinematic_position(pose);
        world.step();
        if !each(world) {
            return pose;
        }
    }
    to
}

fn touching_objects(world: &PhysicsWorld, c: ColliderHandle) -> Vec<u32> {
    world
        .touching(c)
        .into_iter()
        .filter(|&id| id != 0 && id != u32::MAX)
        .collect()
}

/// Executes `cmd` in `world`. `target` is the object under the grasp centre (bookkeeping, from
/// ground truth). What came up is told from the heights of the objects' bodies before and after.
pub fn execute(
    world: &mut PhysicsWorld,
    cmd: &GripperCommand,
    target: Option<u32>,

    workspace: &Workspace,
    spec: &GripperSpec,
) -> Execution {
    let [x, y, z] = cmd.position;
    if !(x.is_finite() && y.is_finite() && z.is_finite() && cmd.width.is_finite() && cmd.yaw.is_finite())
        || x.abs() > workspace.half_x
        || y.abs() > workspace.half_y
        || z < -0.01
        || z > workspace.max_z
    {
        return Execution {
            outcome: Outcome::Failure(FailureCause::Unreachable),
            lifted: vec![],
            held: vec![],
            stopped_short: 0.0,
        };
    }
    let opening = (cmd.width + spec.opening_margin).clamp(0.0, spec.stroke);
    let tip = Vector3::new(x, y, (z - spec.insertion).max(spec.min_tip_height));
    let grasp_pose = palm_pose(&tip, cmd.yaw, spec);
    let above = palm_pose(&(tip + Vector3::new(0.0, 0.0, spec.approach)), cmd.yaw, spec);
    let before: Vec<(u32, f32)> = world.object_heights();
    let softness = world.params.contact_softness;
    world.params.contact_softness.natural_frequency = spec.contact_hz;
    let g = build(world, above, opening, spec);

    // Descend; note every object the gripper touches on the way, and stop where it meets more
    // resistance than the arm's collision detection allows (it would otherwise drive the
    // fingers through whatever is under them).
    let mut struck: Vec<u32> = Vec::new();
    let palm_collider = world.bodies[g.palm].colliders()[0];
    let planned_z = grasp_pose.translation.z;
    let grasp_pose = move_palm(world, &g, grasp_pose, spec.speed, |w| {
        let colliders = [palm_collider, g.finger_colliders[0], g.finger_colliders[1]];
        for &c in &colliders {
            struck.extend(touching_objects(w, c));
        }
        let go = colliders.iter().map(|&c| w.contact_force(c)).sum::<f32>() < spec.stop_force;
        go
    });

    // A guarded move that stopped on contact backs off until the contact is relieved: closing
    // while a finger still presses on a neighbour drags the neighbour along and robs the grip
    // (measured: nearly every slip in clutter followed such a stop).
    let grasp_pose = if grasp_pose.translation.z > planned_z + 1e-4 {
        let back = Isometry3::from_parts(
            Translation3::from(grasp_pose.translation.vector + Vector3::new(0.0, 0.0, spec.back_off)),
            grasp_pose.rotation,
        );
        move_palm(world, &g, back, spec.speed, |_| true)
    } else {
        grasp_pose
    };

    // Close under the force limit until the fingers stop.
    set_fingers(world, &g, 0.0, spec);
    let close_steps = (0.6 / world.params.dt) as u32;
    for _ in 0..close_steps {
        world.bodies[g.palm].set_next_kinematic_position(grasp_pose);
        world.step();
    }
    let held_by = |w: &PhysicsWorld| {
        let a = touching_objects(w, g.finger_colliders[0]);
        let b = touching_objects(w, g.finger_colliders[1]);
        a.into_iter().filter(|id| b.contains(id)).collect::<Vec<u32>>()
    };
    let held = held_by(world);

    // Lift and hold.
    let lifted_pose = Isometry3::from_parts(
        Translation3::from(grasp_pose.translation.vector + Vector3::new(0.0, 0.0, spec.lift)),
        grasp_pose.rotation,
    );
    move_palm(world, &g, lifted_pose, spec.speed, |_| true);
    for _ in 0..(spec.hold_s / world.params.dt) as u32 {
        world.bodies[g.palm].set_next_kinematic_position(lifted_pose);
        world.step();
    }
    let after = world.object_heights();
    remove(world, &g);
    world.params.contact_softness = softness;

    let lifted: Vec<u32> = after
        .iter()
        .filter(|(id, z)| before.iter().any(|(b, z0)| b == id && *z > z0 + spec.lift / 2.0))
        .map(|(id, _)| *id)
        .collect();
    let outcome = match (target, lifted.is_empty()) {
        (Some(t), false) if lifted.contains(&t) => Outcome::Success { lifted: lifted.clone() },
        (None, false) => Outcome::Success { lifted: lifted.clone() },
        (_, false) => Outcome::Failure(FailureCause::WrongObject),
        (_, true) if !held.is_empty() => Outcome::Failure(FailureCause::Slipped),
        (_, true) if struck.iter().any(|&id| Some(id) != target) => Outcome::Failure(FailureCause::Collision),
        (_, true) => Outcome::Failure(FailureCause::Empty),
    };
    Execution {
        outcome,
        lifted,
        held,
        stopped_short: grasp_pose.translation.z - planned_z,
    }
}

#[cfg(test)]
mod tests;
