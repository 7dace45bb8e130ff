//! Grasp execution in the physics world: an xArm Gripper (its parameters: `scene::GripperSpec`)
//! driven top-down.
//!
//! The palm is a kinematic body moved along a scripted path; the two fingers are dynamic bodies
//! driven as one symmetric actuator under a force limit (`gripper`), so what they hold is held
//! by contact and friction alone: no object is teleported or attached. Palm and fingers collide
//! with everything but each other, so neighbours the fingers hit get pushed.
//!
//! One execution is a sequence of phases, each a function: place the open gripper above the
//! target, [`descend`] to the grasp height, [`close`], [`lift_and_hold`]; the outcome is read
//! from contacts and heights.

mod gripper;
mod side_view;
mod trace;

use gripper::{palm_pose, Gripper, PALM_HALF_HEIGHT};

pub use side_view::section;
pub use trace::{Mechanism, Trace};

use crate::grasp::GripperCommand;
use crate::physics::PhysicsWorld;
use nalgebra::{Isometry3, Translation3, Vector3};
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

/// Moves the palm in a straight line to `to`, speeding up and slowing down at the spec's
/// acceleration to its speed (a trapezoidal profile, as the arm's linear moves), stepping the
/// world; after every step `each` says whether to go on (an arm stops when it meets
/// resistance). Returns where the palm stopped.
fn move_palm(
    world: &mut PhysicsWorld,
    g: &mut Gripper,
    to: Isometry3<f32>,
    speed: f32,
    spec: &GripperSpec,
    mut each: impl FnMut(&PhysicsWorld, &Gripper) -> bool,
) -> Isometry3<f32> {
    let from = *world[g.palm].position();
    let dist = (to.translation.vector - from.translation.vector).norm();
    let dt = world.dt();
    let (v, a) = (speed, spec.acceleration);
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
        g.palm_target = Isometry3::from_parts(
            Translation3::from(from.translation.vector.lerp(&to.translation.vector, t)),
            from.rotation.slerp(&to.rotation, t),
        );
        g.step(world);
        if !each(world, g) {
            return g.palm_target;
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

/// How far above everything under the jaws' reach the tips start their descent, metres.
const START_CLEARANCE: f32 = 0.01;

/// What the descent found: where the palm ended up, what it struck on the way.
struct Descent {
    /// The palm where the fingers will close.
    pose: Isometry3<f32>,
    /// The palm's planned height at the bottom of the descent.
    planned_z: f32,
    /// Every object palm or fingers touched on the way down.
    struck: Vec<u32>,
}

/// Descends from where the gripper is to `to` (palm pose), noting every object it touches,
/// and stops where the upward force on palm and fingers exceeds the arm's limit (it would
/// otherwise drive the fingers through whatever is under them); a stopped descent backs off
/// until the contact is relieved: closing while a finger still presses on a neighbour drags
/// the neighbour along and robs the grip (measured: nearly every slip in clutter followed such
/// a stop).
fn descend(
    world: &mut PhysicsWorld,
    g: &mut Gripper,
    to: Isometry3<f32>,
    spec: &GripperSpec,
    trace: &mut Trace,
) -> Descent {
    let mut struck: Vec<u32> = Vec::new();
    let colliders = g.colliders();
    let planned_z = to.translation.z;
    let mut stopped_on = None;
    let at = move_palm(world, g, to, spec.speed, spec, |w, _| {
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
    let stopped = at.translation.z > planned_z + 1e-4;
    let pose = if stopped {
        let back = Isometry3::from_parts(
            Translation3::from(at.translation.vector + Vector3::new(0.0, 0.0, spec.back_off)),
            at.rotation,
        );
        move_palm(world, g, back, spec.speed, spec, |_, _| true)
    } else {
        at
    };
    if let (true, Some((id, palm))) = (stopped, stopped_on) {
        trace.stopped_on = Some(id);
        trace.stopped_by_palm = palm;
    }
    Descent {
        pose,
        planned_z,
        struck,
    }
}

/// Closes the jaws with the palm held at `at` until they stall (the span stops shrinking for
/// 50 ms) or the full stroke's closing time has passed, noting whether the target touched a pad.
/// Returns the objects held between both pads.
fn close(
    world: &mut PhysicsWorld,
    g: &mut Gripper,
    at: Isometry3<f32>,
    spec: &GripperSpec,
    target: Option<u32>,
    trace: &mut Trace,
) -> Vec<u32> {
    g.close(world, spec);
    g.palm_target = at;
    let dt = world.dt();
    let longest = ((spec.stroke / spec.close_speed + 0.25) / dt).ceil() as usize;
    let window = (0.05 / dt).ceil().max(1.0) as usize;
    let mut spans: Vec<f32> = Vec::with_capacity(longest);
    for _ in 0..longest {
        g.step(world);
        // Each look reads every contact of a pad: once the target has touched one, no more.
        if !trace.touched_in_close {
            trace.touched_in_close = on_pad(world, g, target, 0).is_some() || on_pad(world, g, target, 1).is_some();
        }
        spans.push(g.span(world).0);
        if spans.len() > window && spans[spans.len() - 1 - window] - spans[spans.len() - 1] < 2e-4 {
            break;
        }
    }
    let a = touching_objects(world, g.pads[0]);
    let b = touching_objects(world, g.pads[1]);
    a.into_iter().filter(|id| b.contains(id)).collect()
}

/// The target's contact with pad `k`, if it touches it.
fn on_pad(w: &PhysicsWorld, g: &Gripper, target: Option<u32>, k: usize) -> Option<crate::physics::Touch> {
    target.and_then(|t| w.touches(g.pads[k]).into_iter().find(|x| x.object == t))
}

/// Lifts the palm from `from` by the spec's lift and holds it there, watching the target leave
/// the pads; with `stop_when_lost`, returns true as soon as a held target has left them.
fn lift_and_hold(
    world: &mut PhysicsWorld,
    g: &mut Gripper,
    from: Isometry3<f32>,
    spec: &GripperSpec,
    target: Option<u32>,
    trace: &mut Trace,
    stop_when_lost: bool,
) -> bool {
    let lifted_pose = Isometry3::from_parts(
        Translation3::from(from.translation.vector + Vector3::new(0.0, 0.0, spec.lift)),
        from.rotation,
    );
    let mut holding = trace.held_after_close;
    let mut watch = |w: &PhysicsWorld, g: &Gripper, trace: &mut Trace| {
        let (a, b) = (on_pad(w, g, target, 0), on_pad(w, g, target, 1));
        if let (Some(a), Some(b)) = (&a, &b) {
            trace.grip_force = trace.grip_force.max(a.force.min(b.force));
        } else if holding {
            holding = false;
            trace.lost_at = Some(w[g.palm].translation().z - from.translation.z);
        }
    };
    move_palm(world, g, lifted_pose, spec.lift_speed, spec, |w, g| {
        watch(w, g, trace);
        !(stop_when_lost && trace.lost_at.is_some())
    });
    if stop_when_lost && trace.lost_at.is_some() {
        return true;
    }
    g.palm_target = lifted_pose;
    for _ in 0..(spec.hold_s / world.dt()) as u32 {
        g.step(world);
        watch(world, g, trace);
        if stop_when_lost && trace.lost_at.is_some() {
            return true;
        }
    }
    false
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
    run(world, cmd, target, workspace, spec, side_view, Until::Done)
}

/// Whether executing `cmd` lifts `target`, for labelling a grasp in a copy of the world that
/// is thrown away after: the execution stops as soon as the target cannot come up any more
/// (it touches neither pad once the jaws have closed, or it left the pads during the lift), so
/// a failing candidate does not pay for the rest of the lift and the hold. An object carried up
/// without touching a pad (on top of another lifted one) is counted as not lifted.
pub fn lifts(
    world: &mut PhysicsWorld,
    cmd: &GripperCommand,
    target: u32,
    workspace: &Workspace,
    spec: &GripperSpec,
) -> bool {
    let done = run(world, cmd, Some(target), workspace, spec, false, Until::Decided);
    done.outcome.is_success() && done.lifted.contains(&target)
}

/// How long an execution runs: to the end, or until its outcome for the target is decided.
#[derive(Clone, Copy, PartialEq)]
enum Until {
    Done,
    Decided,
}

fn run(
    world: &mut PhysicsWorld,
    cmd: &GripperCommand,
    target: Option<u32>,
    workspace: &Workspace,
    spec: &GripperSpec,
    side_view: bool,
    until: Until,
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
    // The descent starts `approach` above the grasp height, or lower where nothing under the
    // jaws' reach comes that high: the arm's path through free space above the pile touches
    // nothing, and simulating it only costs time (a whole 12 cm at 0.1 m/s is 1.2 s of a 4 s
    // grasp). The simulator reads the world's boxes for it, as a robot's planner would clear
    // the pile by its known height; the policy never sees them.
    let free = world.top_within([x, y], spec.reach()) + START_CLEARANCE;
    let start_above = spec.approach.min((free - tip.z).max(START_CLEARANCE));
    let above = palm_pose(&(tip + Vector3::new(0.0, 0.0, start_above)), cmd.yaw, spec);
    let before: Vec<(u32, f32)> = world.object_heights();
    let mut g = Gripper::build(world, above, opening, spec);
    g.hold_open(world, opening, spec);

    let mut trace = Trace::default();
    let centre_of = |w: &PhysicsWorld| target.and_then(|t| w.object_mass_centre(t));
    let start = centre_of(world);
    trace.target_mass = start.map_or(0.0, |(m, _)| m);
    let descent = descend(world, &mut g, grasp_pose, spec, &mut trace);
    let before_close = centre_of(world);
    if let (Some((_, a)), Some((_, b))) = (start, before_close) {
        trace.target_shift = (b - a).norm();
    }
    let tip_z = descent.pose.translation.z - PALM_HALF_HEIGHT - spec.finger_length;
    if let Some(aabb) = target.and_then(|t| world.object_aabb(t)) {
        trace.grip_depth = (aabb.maxs.z - tip_z.max(aabb.mins.z)).max(0.0);
    }
    let view = |w: &PhysicsWorld| {
        let c = descent.pose.translation.vector;
        let top = c.z + PALM_HALF_HEIGHT + 0.01;
        section(w, nalgebra::Point3::new(c.x, c.y, 0.0), cmd.yaw, 0.08, top, target)
    };
    let first_view = side_view.then(|| view(world));

    let held = close(world, &mut g, descent.pose, spec, target, &mut trace);
    trace.held_after_close = target.is_some_and(|t| held.contains(&t));
    trace.jaws_shut = g.span(world).0 < spec.finger_thickness + 0.001;
    let after_close = centre_of(world);
    let on_pads = [on_pad(world, &g, target, 0), on_pad(world, &g, target, 1)];
    if let (Some((_, a)), Some((_, b))) = (before_close, after_close) {
        trace.rise_in_close = b.z - a.z;
        let pads: Vec<_> = on_pads.iter().flatten().collect();
        let points: Vec<f32> = pads.iter().flat_map(|t| t.points.iter().map(|p| p.z)).collect();
        if !points.is_empty() {
            trace.contact_above_centre = Some(points.iter().sum::<f32>() / points.len() as f32 - b.z);
            trace.grip_friction = pads.iter().map(|t| t.friction).sum::<f32>() / pads.len() as f32;
        }
    }
    let side_view = first_view.map(|a| side_view::side_by_side(&a, &view(world)));
    let decided_failure = |world: &mut PhysicsWorld, g: Gripper, trace: Trace| {
        g.remove(world);
        Execution {
            outcome: Outcome::Failure(FailureCause::Slipped),
            lifted: vec![],
            held: held.clone(),
            stopped_short: descent.pose.translation.z - descent.planned_z,
            trace,
            mechanism: None,
            side_view: None,
        }
    };
    if until == Until::Decided && on_pads.iter().all(Option::is_none) {
        return decided_failure(world, g, trace);
    }

    let lost = lift_and_hold(
        world,
        &mut g,
        descent.pose,
        spec,
        target,
        &mut trace,
        until == Until::Decided,
    );
    if lost {
        return decided_failure(world, g, trace);
    }
    let after = world.object_heights();
    g.remove(world);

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
        (_, true) if descent.struck.iter().any(|&id| Some(id) != target) => Outcome::Failure(FailureCause::Collision),
        (_, true) => Outcome::Failure(FailureCause::Empty),
    };
    let stopped_short = descent.pose.translation.z - descent.planned_z;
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
