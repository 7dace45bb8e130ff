//! The owner of rapier's sets and pipeline, behind the operations the harness needs: spawn an
//! object model, add static boxes and gripper bodies, step, and measure motion. The sets are
//! private, so every change to the world goes through these operations.
//!
//! Stepping is single-threaded (rapier's `parallel` feature is off): a world's evolution then
//! depends only on what was inserted and in which order, never on the machine's thread count.
//! Parallelism in the harness is across independent worlds (trials), not inside one.

use super::pads::{shares, PadHooks, PadPatch};
use crate::catalog::ObjectModel;
use crate::scene::PhysicsSpec;
use nalgebra::{Isometry3, Vector3};
use rapier3d::prelude::*;

/// `user_data` of colliders that belong to no object (table, walls): instance id 0.
pub const STATIC_ID: u32 = 0;

/// Speed no point of a body in a table-top pile or a grasp reaches, m/s: an object falling
/// 20 m reaches it, one dropped into a pile 5 cm up reaches 1 m/s and the gripper moves at
/// 0.15 m/s. Faster is the solver blowing up (an absurd step, mass ratio or penetration).
pub const MAX_SPEED: f32 = 20.0;
/// Below this angular speed (rad/s) no point of a table-top object can reach [`MAX_SPEED`]
/// (20 m/s at 10 cm from the centre), so the exact point speed is not computed.
const SPIN_TO_CHECK: f32 = 200.0;

/// The simulation failed: a body's state went non-finite or faster than any real pile, or the
/// engine panicked. Latched by [`PhysicsWorld::step`]; after it the world no longer steps.
#[derive(Debug, Clone, PartialEq)]
pub struct PhysicsFault {
    /// Object id of the body (0 when it is no body's, `u32::MAX` for the gripper).
    pub object: u32,
    /// The step at which it was seen.
    pub step: u64,
    /// One line: what was seen.
    pub what: String,
}

impl std::fmt::Display for PhysicsFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let who = match self.object {
            0 => "the world".to_string(),
            u32::MAX => "the gripper".to_string(),
            id => format!("object {id}"),
        };
        write!(f, "{who} at step {}: {}", self.step, self.what)
    }
}

/// An object in touch with a collider (see [`PhysicsWorld::touches`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Touch {
    pub object: u32,
    /// Contact force over the last step, newtons: the sum of the contacts' magnitudes, and the
    /// net normal force the object exerts on the collider.
    pub force: f32,
    pub push: Vector3<f32>,
    /// Active contact points, world space.
    pub points: Vec<Point<f32>>,
    /// Mean combined friction coefficient of those points.
    pub friction: f32,
}

/// The parameters of one grasp step that differ from the world's own (see
/// [`PhysicsWorld::grasp_step`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspStep {
    /// Natural frequency of the soft contacts, Hz.
    pub contact_hz: f32,
    /// Solver iterations (substeps).
    pub solver_iterations: u32,
    /// The pads' contact patch.
    pub pads: PadPatch,
}

/// What the harness remembers about each dynamic body.
#[derive(Debug, Clone, Copy)]
pub struct BodyInfo {
    pub handle: RigidBodyHandle,
    /// Object id this body belongs to (>= 1).
    pub object: u32,
    /// Distance from the body's centre of mass to its farthest point, for point speeds.
    pub radius: f32,
}

/// A body held still by [`PhysicsWorld::hold_still`], and whether it was asleep then.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held {
    pub handle: RigidBodyHandle,
    slept: bool,
}

/// The simulation state.
pub struct PhysicsWorld {
    // Set once from the scene: a step that needs other parameters (a grasp's) passes them per
    // call (`grasp_step`), so nothing overwrites these and restores them later.
    gravity: Vector3<f32>,
    params: IntegrationParameters,
    // The sets are private: the harness reads bodies and colliders through `body`, `collider`
    // and indexing by handle, and changes the world only through the operations below, so
    // every insertion, removal and step goes through one place (and a step's parameters are
    // always the ones it was given).
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    ccd: CCDSolver,
    pipeline: PhysicsPipeline,
    /// Steps taken since creation.
    steps: u64,
    ccd_enabled: bool,
    fault: Option<PhysicsFault>,
}

/// A copy of the world to go back to (the state before a grasp). The pipeline holds only
/// scratch buffers and is made anew.
impl Clone for PhysicsWorld {
    fn clone(&self) -> Self {
        Self {
            gravity: self.gravity,
            params: self.params,
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            ccd: self.ccd.clone(),
            pipeline: PhysicsPipeline::new(),
            steps: self.steps,
            ccd_enabled: self.ccd_enabled,
            fault: self.fault.clone(),
        }
    }
}

/// A body by a handle the caller holds for a live body (as rapier's sets index): panics if it
/// was removed. [`PhysicsWorld::body`] is the checked form.
impl std::ops::Index<RigidBodyHandle> for PhysicsWorld {
    type Output = RigidBody;
    fn index(&self, handle: RigidBodyHandle) -> &RigidBody {
        &self.bodies[handle]
    }
}

impl std::ops::IndexMut<RigidBodyHandle> for PhysicsWorld {
    fn index_mut(&mut self, handle: RigidBodyHandle) -> &mut RigidBody {
        &mut self.bodies[handle]
    }
}

/// A collider by a handle the caller holds for a live collider: panics if it was removed.
impl std::ops::Index<ColliderHandle> for PhysicsWorld {
    type Output = Collider;
    fn index(&self, handle: ColliderHandle) -> &Collider {
        &self.colliders[handle]
    }
}

impl std::ops::IndexMut<ColliderHandle> for PhysicsWorld {
    fn index_mut(&mut self, handle: ColliderHandle) -> &mut Collider {
        &mut self.colliders[handle]
    }
}

impl PhysicsWorld {
    pub fn new(spec: &PhysicsSpec) -> Self {
        let params = IntegrationParameters {
            dt: 1.0 / spec.step_hz,
            num_solver_iterations: spec.solver_iterations as usize,
            contact_softness: SpringCoefficients {
                natural_frequency: spec.contact_hz,
                damping_ratio: 5.0,
            },
            ..IntegrationParameters::default()
        };
        Self {
            gravity: Vector3::new(0.0, 0.0, -spec.gravity),
            params,
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::new(),
            narrow_phase: NarrowPhase::new(),
            ccd: CCDSolver::new(),
            pipeline: PhysicsPipeline::new(),
            steps: 0,
            ccd_enabled: spec.ccd,
            fault: None,
        }
    }

    /// Advances the world by one step of `params.dt`, then checks every dynamic body (see
    /// [`PhysicsFault`]). A world with a fault does not step again: stepping non-finite state
    /// only spreads it, and can make the engine panic.
    pub fn step(&mut self) {
        let params = self.params;
        self.step_inner(&params, &());
    }

    /// One step of a grasp: the world's own step with the grasp's contact stiffness, solver
    /// iterations and pad patch, passed per call as rapier's `step` takes its parameters, so
    /// nothing of the world's own is overwritten and restored around a grasp.
    pub fn grasp_step(&mut self, grasp: &GraspStep) {
        let params = IntegrationParameters {
            num_solver_iterations: grasp.solver_iterations.max(1) as usize,
            contact_softness: SpringCoefficients {
                natural_frequency: grasp.contact_hz,
                ..self.params.contact_softness
            },
            ..self.params
        };
        self.step_inner(&params, &PadHooks(grasp.pads));
    }

    fn step_inner(&mut self, params: &IntegrationParameters, hooks: &dyn PhysicsHooks) {
        if self.fault.is_some() {
            return;
        }
        let stepped = crate::guard::catch(|| {
            self.pipeline.step(
                &self.gravity,
                params,
                &mut self.islands,
                &mut self.broad_phase,
                &mut self.narrow_phase,
                &mut self.bodies,
                &mut self.colliders,
                &mut self.impulse_joints,
                &mut self.multibody_joints,
                &mut self.ccd,
                hooks,
                &(),
            )
        });
        self.steps += 1;
        self.fault = match stepped {
            Ok(()) => self.check_bodies(),
            Err(p) => Some(PhysicsFault {
                object: 0,
                step: self.steps,
                what: format!("the physics engine panicked: {p}"),
            }),
        };
    }

    /// Seconds per step.
    pub fn dt(&self) -> f32 {
        self.params.dt
    }

    /// The first fault seen, if any.
    pub fn fault(&self) -> Option<&PhysicsFault> {
        self.fault.as_ref()
    }

    /// The first moving body with non-finite state, or with a point faster than [`MAX_SPEED`].
    fn check_bodies(&self) -> Option<PhysicsFault> {
        self.bodies
            .iter()
            .filter(|(_, rb)| rb.is_dynamic() && rb.is_enabled() && !rb.is_sleeping())
            .find_map(|(_, rb)| {
                let (v, w) = (rb.linvel().norm(), rb.angvel().norm());
                let p = rb.position();
                let finite = v.is_finite()
                    && w.is_finite()
                    && p.translation.vector.iter().all(|c| c.is_finite())
                    && p.rotation.coords.iter().all(|c| c.is_finite());
                let fastest = if finite && w > SPIN_TO_CHECK {
                    v + self.spin_speed(rb)
                } else {
                    v
                };
                let what = if !finite {
                    "its pose or velocity is not finite".to_string()
                } else if fastest <= MAX_SPEED {
                    return None;
                } else {
                    // An object knocked off the table falls freely (there is no floor) until
                    // the settle after the grasp takes it out of the world, and after 2 s of a
                    // long grasp it passes 20 m/s: that is gravity, not the solver. Below the
                    // table top (z = 0) a body may add what a fall from there explains,
                    // sqrt(2 g depth); on and above the table nothing changes. Worked out only
                    // past 20 m/s, off the per-step path of every body.
                    let fallen = (-p.translation.z).max(0.0);
                    let limit = MAX_SPEED + (2.0 * self.gravity.norm() * fallen).sqrt();
                    if fastest <= limit {
                        return None;
                    }
                    let over = if fallen > 0.0 {
                        format!(
                            "{MAX_SPEED} m/s no real pile reaches and the {:.1} m/s of a fall of {fallen:.2} m \
                             from the table top",
                            limit - MAX_SPEED
                        )
                    } else {
                        format!("{MAX_SPEED} m/s no real pile reaches")
                    };
                    // How it was moving and what it pressed on, so a fault can be traced
                    // from its row alone.
                    format!(
                        "a point of it moves at {fastest:.1} m/s, over the {over} ({v:.1} m/s along, {w:.0} \
                         rad/s about its centre, {:.0} g; {})",
                        rb.mass() * 1000.0,
                        self.what_touches(rb)
                    )
                };
                Some(PhysicsFault {
                    object: rb.user_data as u32,
                    step: self.steps,
                    what,
                })
            })
    }

    /// What a body's colliders touch now, in words: "touching the gripper, the table or a wall, objects
    /// 3, 17" or "touching nothing".
    fn what_touches(&self, rb: &RigidBody) -> String {
        let mut ids: Vec<u32> = rb.colliders().iter().flat_map(|&h| self.touching(h)).collect();
        ids.sort_unstable();
        ids.dedup();
        // Another body of the same object (a ragdoll's limb, the gripper's other finger) is
        // not news.
        ids.retain(|&id| id != rb.user_data as u32);
        if ids.is_empty() {
            return "touching nothing".to_string();
        }
        let mut parts = Vec::new();
        if ids.contains(&u32::MAX) {
            parts.push("the gripper".to_string());
        }
        if ids.contains(&STATIC_ID) {
            parts.push("the table or a wall".to_string());
        }
        let objects: Vec<String> = ids
            .iter()
            .filter(|&&id| id != u32::MAX && id != STATIC_ID)
            .map(u32::to_string)
            .collect();
        match objects.len() {
            0 => {}
            1 => parts.push(format!("object {}", objects[0])),
            _ => parts.push(format!("objects {}", objects.join(", "))),
        }
        format!("touching {}", parts.join(", "))
    }

    /// The fastest speed of the corners of a body's colliders' boxes from its rotation alone:
    /// a needle spinning about its own axis is not fast, one tumbling end over end may be.
    fn spin_speed(&self, rb: &RigidBody) -> f32 {
        let w_local = rb.position().rotation.inverse() * rb.angvel();
        let com = rb.mass_properties().local_mprops.local_com;
        rb.colliders()
            .iter()
            .filter_map(|h| self.colliders.get(*h))
            .flat_map(|c| {
                let at = c.position_wrt_parent().copied().unwrap_or_else(Isometry3::identity);
                c.shape().compute_aabb(&at).vertices()
            })
            .map(|corner| w_local.cross(&(corner - com)).norm())
            .fold(0.0, f32::max)
    }

    /// The body of `handle`, if it is (still) in the world.
    pub fn body(&self, handle: RigidBodyHandle) -> Option<&RigidBody> {
        self.bodies.get(handle)
    }

    /// The body of `handle`, to change its state (velocity, sleep, enabled), if it is in the world.
    pub fn body_mut(&mut self, handle: RigidBodyHandle) -> Option<&mut RigidBody> {
        self.bodies.get_mut(handle)
    }

    /// The collider of `handle`, if it is in the world.
    pub fn collider(&self, handle: ColliderHandle) -> Option<&Collider> {
        self.colliders.get(handle)
    }

    /// Every collider in the world, with its handle.
    pub fn colliders(&self) -> impl Iterator<Item = (ColliderHandle, &Collider)> {
        self.colliders.iter()
    }

    /// Steps taken since the world was made.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Adds a body (a gripper's palm or finger; objects come in through [`Self::spawn`]).
    pub fn insert_body(&mut self, body: RigidBody) -> RigidBodyHandle {
        self.bodies.insert(body)
    }

    /// Adds a collider attached to `parent`.
    pub fn insert_collider(&mut self, collider: Collider, parent: RigidBodyHandle) -> ColliderHandle {
        self.colliders.insert_with_parent(collider, parent, &mut self.bodies)
    }

    /// Adds a joint between two bodies, waking both.
    pub fn insert_joint(
        &mut self,
        a: RigidBodyHandle,
        b: RigidBodyHandle,
        joint: impl Into<GenericJoint>,
    ) -> ImpulseJointHandle {
        self.impulse_joints.insert(a, b, joint, true)
    }

    /// The joint of `handle`, to drive its motor; `wake` wakes the bodies it joins.
    pub fn joint_mut(&mut self, handle: ImpulseJointHandle, wake: bool) -> Option<&mut ImpulseJoint> {
        self.impulse_joints.get_mut(handle, wake)
    }

    /// Removes a body with its colliders and joints.
    pub fn remove_body(&mut self, handle: RigidBodyHandle) {
        self.bodies.remove(
            handle,
            &mut self.islands,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            true,
        );
    }

    /// A fixed box (table, wall) with half extents `half` at `pose`.
    pub fn add_fixed_box(&mut self, pose: Isometry3<f32>, half: Vector3<f32>, friction: f32) -> ColliderHandle {
        let collider = ColliderBuilder::cuboid(half.x, half.y, half.z)
            .position(pose)
            .friction(friction)
            .user_data(STATIC_ID as u128)
            .build();
        self.colliders.insert(collider)
    }

    /// Turns continuous collision detection on or off for every dynamic body. It is needed while
    /// objects fall (at 120 Hz a fast one could pass through the table) and costs a fifth of a
    /// step for nothing once they crawl, so piles switch it off to settle.
    pub fn set_ccd(&mut self, enabled: bool) {
        for (_, rb) in self.bodies.iter_mut() {
            if rb.is_dynamic() {
                rb.enable_ccd(enabled && self.ccd_enabled);
            }
        }
    }

    /// Removes a collider that has no parent body (a wall), waking what rested on it.
    pub fn remove_static(&mut self, handle: ColliderHandle) {
        self.colliders.remove(handle, &mut self.islands, &mut self.bodies, true);
    }

    /// Instantiates `model` with its object frame at `pose`; returns one entry per part.
    pub fn spawn(&mut self, model: &ObjectModel, id: u32, pose: Isometry3<f32>) -> Vec<BodyInfo> {
        let infos: Vec<BodyInfo> = model
            .parts
            .iter()
            .map(|part| {
                let body = RigidBodyBuilder::dynamic()
                    .pose(pose * part.pose)
                    .ccd_enabled(self.ccd_enabled)
                    .linear_damping(part.linear_damping)
                    .angular_damping(part.angular_damping)
                    .user_data(id as u128)
                    .build();
                let handle = self.bodies.insert(body);
                let volume = part.shape.mass_properties(1.0).mass();
                let collider = ColliderBuilder::new(part.shape.clone())
                    .density(part.mass / volume)
                    .friction(part.friction)
                    .restitution(part.restitution)
                    .user_data(id as u128)
                    .build();
                self.colliders.insert_with_parent(collider, handle, &mut self.bodies);
                let com = self.bodies[handle].mass_properties().local_mprops.local_com;
                let aabb = part.shape.compute_local_aabb();
                let radius = aabb.vertices().iter().map(|v| (v - com).norm()).fold(0.0, f32::max);
                BodyInfo {
                    handle,
                    object: id,
                    radius,
                }
            })
            .collect();
        for j in &model.joints {
            let (parent, child) = (&model.parts[j.parent], &model.parts[j.child]);
            let mut joint = SphericalJointBuilder::new()
                .local_anchor1(parent.pose.inverse() * j.anchor)
                .local_anchor2(child.pose.inverse() * j.anchor)
                .contacts_enabled(false);
            for axis in [JointAxis::AngX, JointAxis::AngY, JointAxis::AngZ] {
                joint = joint.motor_model(axis, MotorModel::AccelerationBased).motor_position(
                    axis,
                    0.0,
                    j.stiffness,
                    j.damping,
                );
            }
            self.impulse_joints
                .insert(infos[j.parent].handle, infos[j.child].handle, joint, true);
        }
        infos
    }

    /// Holds dynamic bodies still: they become fixed bodies, which the solver does not move
    /// and through which rapier does not spread wakefulness, so a disturbance of the bodies
    /// left dynamic stops at them (their contacts with held bodies are still solved).
    /// [`PhysicsWorld::release`] makes them dynamic again, asleep if they slept.
    pub fn hold_still(&mut self, handles: impl IntoIterator<Item = RigidBodyHandle>) -> Vec<Held> {
        let mut held = Vec::new();
        for handle in handles {
            let Some(rb) = self.bodies.get_mut(handle) else {
                continue;
            };
            if !rb.is_dynamic() || !rb.is_enabled() {
                continue;
            }
            held.push(Held {
                handle,
                slept: rb.is_sleeping(),
            });
            rb.set_body_type(RigidBodyType::Fixed, false);
        }
        held
    }

    /// Makes bodies held by [`PhysicsWorld::hold_still`] dynamic again, at rest: asleep if
    /// they slept when held, else awake. Bodies removed meanwhile are skipped.
    pub fn release(&mut self, held: &[Held]) {
        for h in held {
            let Some(rb) = self.bodies.get_mut(h.handle) else {
                continue;
            };
            if !rb.is_fixed() {
                continue;
            }
            rb.set_body_type(RigidBodyType::Dynamic, false);
            if h.slept {
                rb.sleep();
            } else {
                rb.wake_up(true);
            }
        }
    }

    /// Removes bodies with their colliders and joints.
    pub fn remove_bodies(&mut self, bodies: &[BodyInfo]) {
        for b in bodies {
            self.remove_body(b.handle);
        }
    }

    /// Object ids (collider `user_data`, 0 = static) in touch with `collider` right now: a
    /// contact manifold with at least one point that the solver acts on.
    pub fn touching(&self, collider: ColliderHandle) -> Vec<u32> {
        let mut ids: Vec<u32> = self
            .narrow_phase
            .contact_pairs_with(collider)
            .filter(|pair| pair.has_any_active_contact)
            .filter_map(|pair| {
                let other = if pair.collider1 == collider {
                    pair.collider2
                } else {
                    pair.collider1
                };
                self.colliders.get(other).map(|c| c.user_data as u32)
            })
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    }

    /// What `collider` touches right now, one entry per object (0 = static): the force over
    /// the last step, the active contact points in world space and their mean combined friction.
    pub fn touches(&self, collider: ColliderHandle) -> Vec<Touch> {
        let mut out: Vec<Touch> = Vec::new();
        for pair in self.narrow_phase.contact_pairs_with(collider) {
            if !pair.has_any_active_contact {
                continue;
            }
            let other = if pair.collider1 == collider {
                pair.collider2
            } else {
                pair.collider1
            };
            let Some(object) = self.colliders.get(other).map(|c| c.user_data as u32) else {
                continue;
            };
            let k = match out.iter().position(|t| t.object == object) {
                Some(k) => k,
                None => {
                    out.push(Touch {
                        object,
                        force: 0.0,
                        push: Vector3::zeros(),
                        points: vec![],
                        friction: 0.0,
                    });
                    out.len() - 1
                }
            };
            let t = &mut out[k];
            // A manifold's normal points from collider1 to collider2: collider1 is pushed back
            // along it. A pad's patch writes one ring point's impulse back for all of them.
            let sign = if pair.collider1 == collider { -1.0 } else { 1.0 };
            for m in &pair.manifolds {
                let impulse: f32 = m
                    .points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| p.data.impulse * shares(m, i))
                    .sum();
                t.force += impulse / self.params.dt;
                t.push += m.data.normal * (impulse * sign / self.params.dt);
            }
            for m in &pair.manifolds {
                for c in &m.data.solver_contacts {
                    let n = t.points.len() as f32;
                    t.friction = (t.friction * n + c.friction) / (n + 1.0);
                    t.points.push(c.point);
                }
            }
        }
        out.sort_by_key(|t| t.object);
        out
    }

    /// Box around every collider of object `id`, or `None` when it has none in the world.
    pub fn object_aabb(&self, id: u32) -> Option<parry3d::bounding_volume::Aabb> {
        use parry3d::bounding_volume::BoundingVolume;
        self.colliders
            .iter()
            .filter(|(_, c)| c.user_data as u32 == id && c.parent().is_some())
            .map(|(_, c)| c.compute_aabb())
            .reduce(|a, b| a.merged(&b))
    }

    /// Height of the highest object collider whose box reaches within `radius` (horizontally)
    /// of `centre`, or 0 (the table top) when none does.
    pub fn top_within(&self, centre: [f32; 2], radius: f32) -> f32 {
        self.colliders
            .iter()
            .filter(|(_, c)| {
                c.parent().is_some() && (c.user_data as u32) != STATIC_ID && (c.user_data as u32) != u32::MAX
            })
            .map(|(_, c)| c.compute_aabb())
            .filter(|a| {
                let dx = (centre[0] - centre[0].clamp(a.mins.x, a.maxs.x)).abs();
                let dy = (centre[1] - centre[1].clamp(a.mins.y, a.maxs.y)).abs();
                dx.hypot(dy) <= radius
            })
            .map(|a| a.maxs.z)
            .fold(0.0, f32::max)
    }

    /// Mass (kg) and centre of mass (world) of object `id`'s bodies.
    pub fn object_mass_centre(&self, id: u32) -> Option<(f32, Point<f32>)> {
        let (mut m, mut c) = (0.0, Vector3::zeros());
        for (_, rb) in self
            .bodies
            .iter()
            .filter(|(_, rb)| rb.is_dynamic() && rb.user_data as u32 == id)
        {
            m += rb.mass();
            c += rb.mass() * rb.center_of_mass().coords;
        }
        (m > 0.0).then(|| (m, Point::from(c / m)))
    }

    /// Height of every enabled dynamic body that belongs to an object, as (object id, z).
    pub fn object_heights(&self) -> Vec<(u32, f32)> {
        self.bodies
            .iter()
            .filter(|(_, rb)| rb.is_dynamic() && rb.is_enabled())
            .map(|(_, rb)| (rb.user_data as u32, rb.translation().z))
            .filter(|&(id, _)| id != STATIC_ID && id != u32::MAX)
            .collect()
    }

    /// Upper bound on the speed of any point of `body`: |v| + |w| r.
    pub fn point_speed(&self, body: &BodyInfo) -> f32 {
        let rb = &self.bodies[body.handle];
        rb.linvel().norm() + rb.angvel().norm() * body.radius
    }

    pub fn pose(&self, body: &BodyInfo) -> Isometry3<f32> {
        *self.bodies[body.handle].position()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 100 g ball of 2 cm radius, object 1, at `z` moving at `v`.
    fn ball(w: &mut PhysicsWorld, z: f32, v: Vector3<f32>) -> RigidBodyHandle {
        let body = w.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector3::new(0.0, 0.0, z))
                .linvel(v)
                .user_data(1)
                .build(),
        );
        let collider = ColliderBuilder::ball(0.02).mass(0.1).user_data(1).build();
        w.colliders.insert_with_parent(collider, body, &mut w.bodies);
        body
    }

    #[test]
    fn the_top_within_a_disc_is_the_highest_box_that_reaches_into_it() {
        let mut w = PhysicsWorld::new(&PhysicsSpec::default());
        ball(&mut w, 0.05, Vector3::zeros());
        let far = w.bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector3::new(0.3, 0.0, 0.2))
                .user_data(2)
                .build(),
        );
        let collider = ColliderBuilder::ball(0.02).user_data(2).build();
        w.colliders.insert_with_parent(collider, far, &mut w.bodies);
        // The near ball's box top is at 7 cm; the far one (30 cm away, top 22 cm) only counts
        // once the disc reaches its box.
        assert!((w.top_within([0.0, 0.0], 0.1) - 0.07).abs() < 1e-5);
        assert!((w.top_within([0.0, 0.0], 0.29) - 0.22).abs() < 1e-5);
        assert_eq!(w.top_within([-0.5, 0.0], 0.1), 0.0);
    }

    #[test]
    fn an_object_falling_off_the_table_is_no_fault_however_long_it_falls() {
        let mut w = PhysicsWorld::new(&PhysicsSpec::default());
        let b = ball(&mut w, -0.01, Vector3::zeros());
        // 4 s: past the 2 s after which a free fall passes 20 m/s.
        for _ in 0..(4.0 * PhysicsSpec::default().step_hz) as u32 {
            w.step();
        }
        assert_eq!(w.fault(), None);
        assert!(w.bodies[b].linvel().norm() > 35.0, "it fell for 4 s");
    }

    #[test]
    fn a_body_faster_than_a_pile_or_a_fall_explains_is_a_fault_on_or_below_the_table() {
        for (z, speed) in [(0.1, 25.0), (-1.0, 30.0)] {
            let mut w = PhysicsWorld::new(&PhysicsSpec::default());
            ball(&mut w, z, Vector3::new(speed, 0.0, 0.0));
            w.step();
            let f = w.fault().unwrap_or_else(|| panic!("no fault at z {z}, {speed} m/s"));
            assert_eq!((f.object, f.step), (1, 1));
            assert!(f.what.contains("touching nothing"), "{}", f.what);
            // Below the table the line says what a fall explains (4.4 m/s for 1 m).
            assert_eq!(f.what.contains("a fall of 1.00 m"), z < 0.0, "{}", f.what);
        }
    }
}
