//! The gripper's bodies in the world and how they are driven.
//!
//! The palm is a kinematic body moved along a scripted path. The fingers are one symmetric
//! actuator, as the xArm Gripper's linkage is (one motor; every finger joint a `mimic` of the
//! drive joint in xarm_ros): finger 0 slides on a prismatic joint to the palm, finger 1 on a
//! prismatic joint to finger 0. The joint between the fingers is the drive: it holds the
//! opening on the way down and closes at `close_speed` until its force limit stalls it, pushing
//! both jaws with the same force, as a current-limited servo does. The joint to the palm is the
//! linkage's symmetry: a stiff, critically damped motor that keeps finger 0 where the mimic
//! ratio puts it for the present opening, so the pair cannot slide sideways in the palm and a
//! pinched object is not left floating between two independent force limits (measured before:
//! objects spun out at 20-90 rad/s).

use super::GripperSpec;
use crate::physics::{GraspStep, PadPatch, PhysicsWorld, PAD_FLAG};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

const GRIPPER_GROUP: Group = Group::GROUP_32;
/// The drive's position servo while the jaws hold an opening (N/m, N s/m): stiff enough that
/// the force limit, not the spring, is what yields when a finger meets something.
const HOLD_STIFFNESS: f32 = 3000.0;
const HOLD_DAMPING: f32 = 60.0;
/// The drive's velocity gain while closing, N s/m: demanding far more than the force limit at
/// a stall (0.15 m/s x 2000 = 300 N), so the limit is what squeezes.
const CLOSE_GAIN: f32 = 2000.0;
/// Mass of each finger, kg (the xArm URDF's finger links weigh 34-48 g each).
const FINGER_MASS: f32 = 0.05;
pub(super) const PALM_HALF_HEIGHT: f32 = 0.01;

fn groups() -> InteractionGroups {
    InteractionGroups::new(
        GRIPPER_GROUP,
        Group::ALL.difference(GRIPPER_GROUP),
        InteractionTestMode::And,
    )
}

/// Palm pose for finger tips at `tip` (world), closing along the yaw.
pub(super) fn palm_pose(tip: &Vector3<f32>, yaw: f32, spec: &GripperSpec) -> Isometry3<f32> {
    let z = tip.z + spec.finger_length + PALM_HALF_HEIGHT;
    Isometry3::from_parts(
        Translation3::new(tip.x, tip.y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
    )
}

/// The gripper's bodies during one execution, and the parameters of its steps.
pub(super) struct Gripper {
    pub palm: RigidBodyHandle,
    pub palm_collider: ColliderHandle,
    pub fingers: [RigidBodyHandle; 2],
    pub pads: [ColliderHandle; 2],
    /// Finger 0 to the palm (the symmetry), finger 0 to finger 1 (the drive).
    mimic: ImpulseJointHandle,
    drive: ImpulseJointHandle,
    /// Where the palm is commanded to be at the next step.
    pub palm_target: Isometry3<f32>,
    ratio: f32,
    stiffness: f32,
    damping: f32,
    step: GraspStep,
}

impl Gripper {
    /// Adds the gripper at `palm_at`, its jaws open to `opening` (between the pads).
    pub fn build(world: &mut PhysicsWorld, palm_at: Isometry3<f32>, opening: f32, spec: &GripperSpec) -> Gripper {
        let t = spec.finger_thickness;
        let palm = world.insert_body(RigidBodyBuilder::kinematic_position_based().pose(palm_at).build());
        let [half_span, half_width] = spec.palm_half_extents();
        let palm_collider = ColliderBuilder::cuboid(half_span, half_width, PALM_HALF_HEIGHT)
            .collision_groups(groups())
            .user_data(u32::MAX as u128)
            .build();
        let palm_collider = world.insert_collider(palm_collider, palm);
        let below = -(PALM_HALF_HEIGHT + spec.finger_length / 2.0);
        let ratio = spec.mimic_ratio;
        let span = opening + t;
        let x0 = -span / (1.0 + ratio);
        let mut fingers = [palm; 2];
        let mut pads = [ColliderHandle::invalid(); 2];
        for (k, x) in [x0, x0 + span].into_iter().enumerate() {
            let body = world.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(palm_at * Isometry3::translation(x, 0.0, below))
                    .ccd_enabled(true)
                    // A fault on a finger names the gripper, not the world.
                    .user_data(u32::MAX as u128)
                    .build(),
            );
            let collider = ColliderBuilder::cuboid(t / 2.0, spec.pad_width / 2.0, spec.finger_length / 2.0)
                .mass(FINGER_MASS)
                .friction(spec.pad_friction)
                .friction_combine_rule(CoefficientCombineRule::Max)
                .collision_groups(groups())
                .active_hooks(ActiveHooks::MODIFY_SOLVER_CONTACTS)
                .user_data(u32::MAX as u128 | PAD_FLAG)
                .build();
            pads[k] = world.insert_collider(collider, body);
            fingers[k] = body;
        }
        // Finger 0 on the palm: anywhere from fully open to closed on the centre line.
        let reach = spec.stroke + t;
        let mimic = PrismaticJointBuilder::new(Vector::x_axis())
            .local_anchor1(point![0.0, 0.0, below])
            .local_anchor2(point![0.0, 0.0, 0.0])
            .limits([-reach, 0.0])
            .motor_model(MotorModel::ForceBased)
            .contacts_enabled(false);
        let mimic = world.insert_joint(palm, fingers[0], mimic);
        // Finger 1 on finger 0: its centre from touching finger 0 (t) to the stroke apart.
        let drive = PrismaticJointBuilder::new(Vector::x_axis())
            .limits([t, reach])
            .motor_model(MotorModel::ForceBased)
            .motor_position(span, HOLD_STIFFNESS, HOLD_DAMPING)
            .motor_max_force(spec.force)
            .contacts_enabled(false);
        let drive = world.insert_joint(fingers[0], fingers[1], drive);
        let stiffness = spec.mimic_stiffness;
        // Critically damped for the two fingers the linkage carries.
        let damping = 2.0 * (stiffness * 2.0 * FINGER_MASS).sqrt();
        let mut g = Gripper {
            palm,
            palm_collider,
            fingers,
            pads,
            mimic,
            drive,
            palm_target: palm_at,
            ratio,
            stiffness,
            damping,
            step: GraspStep {
                contact_hz: spec.contact_hz,
                solver_iterations: spec.solver_iterations,
                pads: PadPatch {
                    radius: spec.pad_patch_radius,
                    points: spec.pad_patch_points,
                },
            },
        };
        g.couple(world);
        g
    }

    /// The palm's x axis in the world: the closing axis.
    fn axis(&self, world: &PhysicsWorld) -> Vector3<f32> {
        world[self.palm].position().rotation * Vector3::x()
    }

    /// Distance between the fingers' centres (the opening plus a finger thickness) and how
    /// fast it changes.
    pub fn span(&self, world: &PhysicsWorld) -> (f32, f32) {
        let x = self.axis(world);
        let (a, b) = (&world[self.fingers[0]], &world[self.fingers[1]]);
        (
            (b.translation() - a.translation()).dot(&x),
            (b.linvel() - a.linvel()).dot(&x),
        )
    }

    /// Points the symmetry motor at where finger 0 belongs for the present span, moving as
    /// the span moves: the linkage's constraint, renewed each step.
    fn couple(&mut self, world: &mut PhysicsWorld) {
        let (span, rate) = self.span(world);
        let share = 1.0 / (1.0 + self.ratio);
        if let Some(j) = world.joint_mut(self.mimic, false) {
            j.data.set_motor(
                JointAxis::LinX,
                -span * share,
                -rate * share,
                self.stiffness,
                self.damping,
            );
        }
    }

    /// Holds the jaws at `opening` (between the pads).
    pub fn hold_open(&self, world: &mut PhysicsWorld, opening: f32, spec: &GripperSpec) {
        if let Some(j) = world.joint_mut(self.drive, true) {
            j.data.set_motor_position(
                JointAxis::LinX,
                opening + spec.finger_thickness,
                HOLD_STIFFNESS,
                HOLD_DAMPING,
            );
        }
    }

    /// Closes the jaws at the spec's speed until the force limit stalls them.
    pub fn close(&self, world: &mut PhysicsWorld, spec: &GripperSpec) {
        if let Some(j) = world.joint_mut(self.drive, true) {
            j.data
                .set_motor_velocity(JointAxis::LinX, -spec.close_speed, CLOSE_GAIN);
        }
    }

    /// One grasp step with the palm at `palm_target`.
    pub fn step(&mut self, world: &mut PhysicsWorld) {
        self.couple(world);
        world[self.palm].set_next_kinematic_position(self.palm_target);
        world.grasp_step(&self.step);
    }

    /// The gripper's colliders: palm, then the two fingers.
    pub fn colliders(&self) -> [ColliderHandle; 3] {
        [self.palm_collider, self.pads[0], self.pads[1]]
    }

    pub fn remove(self, world: &mut PhysicsWorld) {
        for b in [self.palm, self.fingers[0], self.fingers[1]] {
            world.remove_body(b);
        }
    }
}
