//! Grasp execution in the physics world: an xArm Gripper (its parameters: `scene::GripperSpec`)
//! driven top-down.
//!
//! The palm is a kinematic body moved along a scripted path; the two fingers are dynamic bodies
//! on prismatic joints to the palm, closed by position motors under a force limit, so what they
//! hold is held by contact and friction alone: no object is teleported or attached. Palm and
//! fingers collide with everything but each other, so neighbours the fingers hit get pushed.
//!
//! One execution is a sequence of phases: place the open gripper above the target, descend to
//! the grasp height, close, lift, hold; the outcome is read from contacts and heights.

mod side_view;
mod trace;

pub use side_view::section;
pub use trace::{Mechanism, Trace};

use crate::grasp::GripperCommand;
use crate::physics::PhysicsWorld;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use serde::Serialize;

pub use crate::scene::GripperSpec;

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
    /// The measurements about the target, and the mechanism of a failure with a target.
    pub trace: Trace,
    pub mechanism: Option<Mechanism>,
    /// Cross-sections of the world through the jaws when closing began and when it ended (see
    /// [`section`]), when asked for.
    pub side_view: Option<image::RgbImage>,
}

/// Where the gripper may go: the table's extent in x/y and a height ceiling.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workspace {
    pub half_x: f32,
    pub half_y: f32,
    pub max_z: f32,
}

impl Workspace {
    /// A scene's: its table, and nothing above the camera's home height.
    pub fn of(spec: &crate::scene::SceneSpec) -> Workspace {
        Workspace {
            half_x: spec.table.size[0] / 2.0,
            half_y: spec.table.size[1] / 2.0,
            max_z: spec.camera.home[2],
        }
    }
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
                // A fault on a finger names the gripper, not the world.
                .user_data(u32::MAX as u128)
                .build(),
        );
        let collider = ColliderBuilder::cuboid(
            spec.finger_thickness / 2.0,
            spec.pad_width / 2.0,
            spec.finger_length / 2.0,
        )
        .mass(0.05)
        .friction(spec.pad_friction)
        .friction_combine_rule(CoefficientCombineRule::Max)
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

/// Moves the palm in a straight line to `to`, speeding up and slowing down at the spec's
/// acceleration to its speed (a trapezoidal profile, as the arm's linear moves), stepping the
/// world; after every step `each` says whether to go on (an arm stops when it meets
/// resistance). Returns where the palm stopped.
fn move_palm(
    world: &mut PhysicsWorld,
    g: &Gripper,
    to: Isometry3<f32>,
    spec: &GripperSpec,
    mut each: impl FnMut(&PhysicsWorld) -> bool,
) -> Isometry3<f32> {
    let from = *world.bodies[g.palm].position();
    let dist = (to.translation.vector - from.translation.vector).norm();
    let dt = world.params.dt;
    let (v, a) = (spec.speed, spec.acceleration);
    // Distance covered by time t of a move that accelerates to v (or to the peak speed a short
    // move reaches), cruises and brakes symmetrically.
    let ramp = (v / a).min((dist / a).sqrt());
    let peak = a * ramp;
    let cruise = if peak > 0.0 {
        (dist - a * ramp * ramp) / peak
    } else {
        0.0
    };
    let total = 2.0 * ramp + cruise.max(0.0);
    let along = |t: f32| -> f32 {
        if t <= ramp {
            0.5 * a * t * t
        } else if t <= ramp + cruise {
            0.5 * a * ramp * ramp + peak * (t - ramp)
        } else {
            let r = (total - t).max(0.0);
            dist - 0.5 * a * r * r
        }
    };
    let steps = ((total / dt).ceil() as u32).max(1);
    for s in 1..=steps {
        let t = if dist > 0.0 {
            (along(s as f32 * dt) / dist).min(1.0)
        } else {
            1.0
        };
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
    execute_traced(world, cmd, target, workspace, spec, false)
}

/// [`execute`], with the side view of the jaws at closing when `side_view` is set.
pub fn execute_traced(
    world: &mut PhysicsWorld,
    cmd: &GripperCommand,
    target: Option<u32>,
    workspace: &Workspace,
    spec: &GripperSpec,
    side_view: bool,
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
            trace: Trace::default(),
            mechanism: None,
            side_view: None,
        };
    }
    let opening = (cmd.width + spec.opening_margin).clamp(0.0, spec.stroke);
    let tip = Vector3::new(x, y, (z - spec.insertion).max(spec.min_tip_height));
    let grasp_pose = palm_pose(&tip, cmd.yaw, spec);
    let above = palm_pose(&(tip + Vector3::new(0.0, 0.0, spec.approach)), cmd.yaw, spec);
    let before: Vec<(u32, f32)> = world.object_heights();
    let softness = world.params.contact_softness;
    world.params.contact_softness.natural_frequency = spec.contact_hz;
    let iterations = world.params.num_solver_iterations;
    world.params.num_solver_iterations = spec.solver_iterations as usize;
    let g = build(world, above, opening, spec);

    // Descend; note every object the gripper touches on the way, and stop where it meets more
    // resistance than the arm's collision detection allows (it would otherwise drive the
    // fingers through whatever is under them).
    let mut trace = Trace::default();
    let centre_of = |w: &PhysicsWorld| target.and_then(|t| w.object_mass_centre(t));
    let start = centre_of(world);
    trace.target_mass = start.map_or(0.0, |(m, _)| m);
    let mut struck: Vec<u32> = Vec::new();
    let palm_collider = world.bodies[g.palm].colliders()[0];
    let colliders = [palm_collider, g.finger_colliders[0], g.finger_colliders[1]];
    let planned_z = grasp_pose.translation.z;
    let mut stopped_on = None;
    let grasp_pose = move_palm(world, &g, grasp_pose, spec, |w| {
        let touches: Vec<(usize, crate::physics::Touch)> = colliders
            .iter()
            .enumerate()
            .flat_map(|(k, &c)| w.touches(c).into_iter().map(move |t| (k, t)))
            .collect();
        struck.extend(
            touches
                .iter()
                .map(|(_, t)| t.object)
                .filter(|&id| id != 0 && id != u32::MAX),
        );
        let go = touches.iter().map(|(_, t)| t.push.z).sum::<f32>() < spec.stop_force;
        if !go {
            stopped_on = touches
                .iter()
                .filter(|(_, t)| t.object != u32::MAX)
                .max_by(|a, b| a.1.push.z.total_cmp(&b.1.push.z))
                .map(|(k, t)| (t.object, *k == 0));
        }
        go
    });

    // A guarded move that stopped on contact backs off until the contact is relieved: closing
    // while a finger still presses on a neighbour drags the neighbour along and robs the grip
    // (measured: nearly every slip in clutter followed such a stop).
    let stopped = grasp_pose.translation.z > planned_z + 1e-4;
    let grasp_pose = if stopped {
        let back = Isometry3::from_parts(
            Translation3::from(grasp_pose.translation.vector + Vector3::new(0.0, 0.0, spec.back_off)),
            grasp_pose.rotation,
        );
        move_palm(world, &g, back, spec, |_| true)
    } else {
        grasp_pose
    };
    if let (true, Some((id, palm))) = (stopped, stopped_on) {
        trace.stopped_on = Some(id);
        trace.stopped_by_palm = palm;
    }
    let before_close = centre_of(world);
    if let (Some((_, a)), Some((_, b))) = (start, before_close) {
        trace.target_shift = (b - a).norm();
    }
    let tip_z = grasp_pose.translation.z - PALM_HALF_HEIGHT - spec.finger_length;
    if let Some(aabb) = target.and_then(|t| world.object_aabb(t)) {
        trace.grip_depth = (aabb.maxs.z - tip_z.max(aabb.mins.z)).max(0.0);
    }
    let view = |w: &PhysicsWorld| {
        let c = grasp_pose.translation.vector;
        let top = c.z + PALM_HALF_HEIGHT + 0.01;
        section(w, nalgebra::Point3::new(c.x, c.y, 0.0), cmd.yaw, 0.08, top, target)
    };
    let first_view = side_view.then(|| view(world));

    // Close under the force limit until the fingers stop.
    set_fingers(world, &g, 0.0, spec);
    let close_steps = (0.6 / world.params.dt) as u32;
    let on_pad = |w: &PhysicsWorld, k: usize| {
        target.and_then(|t| w.touches(g.finger_colliders[k]).into_iter().find(|x| x.object == t))
    };
    for _ in 0..close_steps {
        world.bodies[g.palm].set_next_kinematic_position(grasp_pose);
        world.step();
        trace.touched_in_close |= on_pad(world, 0).is_some() || on_pad(world, 1).is_some();
    }
    let held_by = |w: &PhysicsWorld| {
        let a = touching_objects(w, g.finger_colliders[0]);
        let b = touching_objects(w, g.finger_colliders[1]);
        a.into_iter().filter(|id| b.contains(id)).collect::<Vec<u32>>()
    };
    let held = held_by(world);
    trace.held_after_close = target.is_some_and(|t| held.contains(&t));
    let after_close = centre_of(world);
    if let (Some((_, a)), Some((_, b))) = (before_close, after_close) {
        trace.rise_in_close = b.z - a.z;
        let pads: Vec<_> = [on_pad(world, 0), on_pad(world, 1)].into_iter().flatten().collect();
        let points: Vec<f32> = pads.iter().flat_map(|t| t.points.iter().map(|p| p.z)).collect();
        if !points.is_empty() {
            trace.contact_above_centre = Some(points.iter().sum::<f32>() / points.len() as f32 - b.z);
            trace.grip_friction = pads.iter().map(|t| t.friction).sum::<f32>() / pads.len() as f32;
        }
    }
    let side_view = first_view.map(|a| side_view::side_by_side(&a, &view(world)));

    // Lift and hold, watching the target leave the pads.
    let lifted_pose = Isometry3::from_parts(
        Translation3::from(grasp_pose.translation.vector + Vector3::new(0.0, 0.0, spec.lift)),
        grasp_pose.rotation,
    );
    let mut holding = trace.held_after_close;
    let mut watch = |w: &PhysicsWorld, trace: &mut Trace| {
        let (a, b) = (on_pad(w, 0), on_pad(w, 1));
        if let (Some(a), Some(b)) = (&a, &b) {
            trace.grip_force = trace.grip_force.max(a.force.min(b.force));
        } else if holding {
            holding = false;
            trace.lost_at = Some(w.bodies[g.palm].translation().z - grasp_pose.translation.z);
        }
    };
    move_palm(world, &g, lifted_pose, spec, |w| {
        watch(w, &mut trace);
        true
    });
    for _ in 0..(spec.hold_s / world.params.dt) as u32 {
        world.bodies[g.palm].set_next_kinematic_position(lifted_pose);
        world.step();
        watch(world, &mut trace);
    }
    let after = world.object_heights();
    remove(world, &g);
    world.params.contact_softness = softness;
    world.params.num_solver_iterations = iterations;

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
    let stopped_short = grasp_pose.translation.z - planned_z;
    let mechanism = match (&outcome, target) {
        (Outcome::Failure(_), Some(t)) => Some(Mechanism::of(&trace, t, stopped_short, spec.force)),
        _ => None,
    };
    Execution {
        outcome,
        lifted,
        held,
        stopped_short,
        trace,
        mechanism,
        side_view,
    }
}

#[cfg(test)]
mod tests;
