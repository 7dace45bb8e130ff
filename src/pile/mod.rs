//! Piles: drop a scene's objects into the drop region and let rapier settle them.
//!
//! One pile is a documented sequence of phases:
//! 1. **Pour**: objects arrive in batches of `drop.batch`, `drop.interval` seconds apart; each
//!    gets a uniformly random orientation and a random position over the drop region,
//!    `drop.height` above whatever lies beneath it, without overlapping anything;
//! 2. **Settle**: the world steps until, over a quarter-second window, no point of any object
//!    moved faster on average than `physics.settle_speed`; with `drop.walls`, temporary walls
//!    around the drop region hold the pile meanwhile;
//! 3. **Lift the bin** (walls only): the walls are removed and the pile settles again;
//! 4. **Count**: objects that left the table are removed from the world and reported.
//!
//! Phases 1-3 share the step cap `physics.max_settle_steps`; a pile that hits it is reported
//! unsettled, not hidden.

mod report;
mod request;

pub use report::{PileObjectReport, PileReport};
pub use request::PileRequest;

use crate::catalog::{ObjectModel, ObjectSource};
use crate::error::{Error, Result};
use crate::physics::{BodyInfo, Held, PhysicsWorld};
use crate::rng::{rng_for, Stream};
use crate::scene::{DropSpec, PhysicsSpec, Scene};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use rand::Rng as _;

/// An object of a pile: its id (the instance id, >= 1), model and bodies in the world.
pub struct PileObject {
    pub id: u32,
    pub model: ObjectModel,
    pub bodies: Vec<BodyInfo>,
}

/// A settled pile and the world it lives in.
pub struct Pile {
    pub world: PhysicsWorld,
    /// Objects still on the table, in id order.
    pub objects: Vec<PileObject>,
    pub settled: bool,
    /// Steps taken by phases 1-3.
    pub settle_steps: u32,
    /// Ids of objects that left the table and were removed.
    pub fell_off: Vec<u32>,
    /// Those objects, their bodies out of the world, kept so a trial can put them back.
    pub off_table: Vec<PileObject>,
    /// The seed its objects and drops were drawn from: the scene's, or a rebuild's when the
    /// physics blew up while building with it (see [`build_with`]).
    pub seed: u64,
    /// How many builds blew up before this one.
    pub rebuilds: u32,
    /// Bodies held still while a grasp simulates only its neighbourhood
    /// ([`Pile::hold_still_beyond`]); empty otherwise.
    pub held: Vec<Held>,
}

/// Length of a settle window: a quarter second of simulated time.
fn window_steps(step_hz: f32) -> u32 {
    (step_hz / 4.0).ceil() as u32
}

/// Drops `objects` as `scene` says and settles them. A build whose physics blew up returns the
/// pile with its world's [`crate::physics::PhysicsWorld::fault`] set; [`build_with`] retries.
pub fn build(scene: &Scene, objects: Vec<ObjectModel>) -> Pile {
    let spec = &scene.spec;
    let seed = spec.seed;
    let mut world = PhysicsWorld::new(&spec.physics);
    let calm = window_steps(spec.physics.step_hz);
    let t = &spec.table;
    world.add_fixed_box(
        Isometry3::translation(0.0, 0.0, -t.thickness / 2.0),
        Vector3::new(t.size[0] / 2.0, t.size[1] / 2.0, t.thickness / 2.0),
        t.friction,
    );

    let d = &spec.drop;
    let (cx, cy) = (d.center[0], d.center[1]);
    let (hx, hy) = (d.size[0] / 2.0, d.size[1] / 2.0);
    let cap = spec.physics.max_settle_steps;
    let mut steps = 0;
    let mut walls = Vec::new();
    if d.walls {
        let wt = 0.01;
        let hz = d.wall_height / 2.0;
        for (x, y, sx, sy) in [
            (cx - hx - wt, cy, wt, hy + 2.0 * wt),
            (cx + hx + wt, cy, wt, hy + 2.0 * wt),
            (cx, cy - hy - wt, hx + 2.0 * wt, wt),
            (cx, cy + hy + wt, hx + 2.0 * wt, wt),
        ] {
            walls.push(world.add_fixed_box(Isometry3::translation(x, y, hz), Vector3::new(sx, sy, hz), 0.3));
        }
    }

    // Phase 1: pour, a batch at a time.
    let interval = ((d.interval * spec.physics.step_hz).round() as u32).max(1);
    let max_wait = spec.physics.step_hz.round() as u32;
    let mut pile_objects: Vec<PileObject> = Vec::with_capacity(objects.len());
    let mut queue: std::collections::VecDeque<(usize, ObjectModel)> = objects.into_iter().enumerate().collect();
    while !queue.is_empty() {
        let pile_boxes: Vec<Aabb> = pile_objects.iter().map(|o| world_aabb(&world, o)).collect();
        let mut batch: Vec<Aabb> = Vec::new();
        while batch.len() < d.batch as usize {
            let Some((i, model)) = queue.pop_front() else { break };
            // The same object gets the same draws whichever batch it lands in.
            let mut rng = rng_for(seed, Stream::Drop, i as u64);
            match drop_pose(&model, &mut rng, [cx, cy], [hx, hy], d.height, &pile_boxes, &batch) {
                Some((pose, aabb)) => {
                    batch.push(aabb);
                    let id = i as u32 + 1;
                    let bodies = world.spawn(&model, id, pose);
                    pile_objects.push(PileObject { id, model, bodies });
                }
                None => {
                    queue.push_front((i, model));
                    break;
                }
            }
        }
        // The next batch (or the settle phase) comes once this one has landed, or after a
        // second: released over a pile still in the air, it would fall from ever higher up and
        // bounce off the table.
        let mut waited = 0;
        let bodies: Vec<BodyInfo> = pile_objects.iter().flat_map(|o| o.bodies.iter().copied()).collect();
        while steps < cap && (waited < interval || (waited < max_wait && !landed(&world, &pile_objects))) {
            world.step();
            steps += 1;
            waited += 1;
            freeze_fallen(&mut world, &bodies);
        }
    }

    // Phase 2: settle (inside the walls, when there are walls). Everything has landed (slower
    // than LAND_SPEED), so nothing can tunnel any more.
    world.set_ccd(false);
    let all_bodies: Vec<BodyInfo> = pile_objects.iter().flat_map(|o| o.bodies.iter().copied()).collect();
    let mut settled = settle(
        &mut world,
        &all_bodies,
        spec.physics.settle_speed,
        calm,
        cap,
        &mut steps,
    );

    // Phase 3: lift the bin.
    if !walls.is_empty() {
        for w in walls {
            world.remove_static(w);
        }
        wake_all(&mut world, &pile_objects);
        settled = settle(
            &mut world,
            &all_bodies,
            spec.physics.settle_speed,
            calm,
            cap,
            &mut steps,
        );
    }

    // Phase 4: count what left the table.
    let (tx, ty) = (t.size[0] / 2.0, t.size[1] / 2.0);
    let (on, off): (Vec<PileObject>, Vec<PileObject>) = pile_objects.into_iter().partition(|o| {
        let p = world.pose(&o.bodies[0]).translation.vector;
        p.x.abs() <= tx && p.y.abs() <= ty && p.z > -0.01
    });
    for o in &off {
        world.remove_bodies(&o.bodies);
    }
    let mut pile = Pile {
        world,
        objects: on,
        settled,
        settle_steps: steps,
        fell_off: off.iter().map(|o| o.id).collect(),
        off_table: off,
        seed,
        rebuilds: 0,
        held: vec![],
    };
    // A pile that passed the settle test is at rest: put it to sleep now rather than simulate
    // the seconds rapier's own timer would take, so that the first grasp does not pay for
    // a whole pile trembling at solver-noise speeds.
    if settled {
        pile.sleep();
    }
    pile
}

/// A pile's state to go back to: its world and which bodies each object has (putting an object
/// back gives it new ones).
#[derive(Clone)]
pub struct PileSnapshot {
    world: PhysicsWorld,
    bodies: Vec<(u32, Vec<BodyInfo>)>,
}

/// What the clearing protocol does to a pile between grasps: take objects away, put strays
/// back, and let it settle again.
impl Pile {
    /// The state now, for [`Pile::restore`].
    pub fn snapshot(&self) -> PileSnapshot {
        PileSnapshot {
            world: self.world.clone(),
            bodies: self.objects.iter().map(|o| (o.id, o.bodies.clone())).collect(),
        }
    }

    /// Goes back to a snapshot of this pile (objects taken away since come back).
    pub fn restore(&mut self, snapshot: PileSnapshot) {
        self.world = snapshot.world;
        // Snapshots are taken before a grasp holds anything still.
        self.held.clear();
        for (id, bodies) in snapshot.bodies {
            if let Some(o) = self.objects.iter_mut().find(|o| o.id == id) {
                o.bodies = bodies;
            }
        }
    }

    /// Whether object `o` is still in the world (not lifted away, not removed by hand).
    pub fn is_present(&self, o: &PileObject) -> bool {
        o.bodies.first().is_some_and(|b| self.world.body(b.handle).is_some())
    }

    /// Ids of the objects still in the world.
    pub fn present_ids(&self) -> Vec<u32> {
        self.objects
            .iter()
            .filter(|o| self.is_present(o))
            .map(|o| o.id)
            .collect()
    }

    /// Position of object `id`'s first body, if it is in the world.
    pub fn position(&self, id: u32) -> Option<Vector3<f32>> {
        let o = self.objects.iter().find(|o| o.id == id)?;
        let b = o.bodies.first()?;
        self.world.body(b.handle).map(|rb| *rb.translation())
    }

    /// Takes objects out of the world (lifted away, or removed by hand). They stay in
    /// `objects`, so a renderer prepared with the pile's geometry simply stops drawing them.
    pub fn remove(&mut self, ids: &[u32]) {
        for o in self.objects.iter().filter(|o| ids.contains(&o.id)) {
            self.world.remove_bodies(&o.bodies);
        }
    }

    /// Puts object `id` back over the drop region, as a person tidying up would: a random
    /// orientation and position drawn from `rng`, `drop.height` above whatever lies beneath,
    /// at rest. Objects that fell off while the pile was built (`off_table`) come back into
    /// `objects` at the end, so prepare renderers after putting those back.
    pub fn put_back(&mut self, id: u32, drop: &DropSpec, rng: &mut crate::rng::Rng) {
        if let Some(k) = self.off_table.iter().position(|o| o.id == id) {
            let o = self.off_table.remove(k);
            self.objects.push(o);
        }
        let Some(k) = self.objects.iter().position(|o| o.id == id) else {
            return;
        };
        let bodies = std::mem::take(&mut self.objects[k].bodies);
        self.world.remove_bodies(&bodies);
        let others: Vec<Aabb> = self
            .objects
            .iter()
            .filter(|o| o.id != id && self.is_present(o))
            .map(|o| world_aabb(&self.world, o))
            .collect();
        let model = &self.objects[k].model;
        let (cx, cy) = (drop.center[0], drop.center[1]);
        let half = [drop.size[0] / 2.0, drop.size[1] / 2.0];
        // Never None with an empty batch: every position is clear of it.
        let pose = drop_pose(model, rng, [cx, cy], half, drop.height, &others, &[])
            .map(|(p, _)| p)
            .unwrap_or_else(|| Isometry3::translation(cx, cy, drop.height));
        self.objects[k].bodies = self.world.spawn(model, id, pose);
    }

    /// Holds still every object whose box lies, horizontally, farther than `margin` from both
    /// the disc of radius `reach` about `centre` (world x, y: where the open jaws can go) and
    /// the box of the grasp's `target`, so that the steps until [`Pile::release_held`] simulate
    /// only the objects near the gripper and near what it lifts (`physics.grasp_neighbourhood`).
    /// The target counts because a long object's far end drags its own neighbours: held still,
    /// they would pin it. Objects partly inside are simulated whole.
    pub fn hold_still_beyond(&mut self, centre: [f32; 2], reach: f32, target: Option<u32>, margin: f32) {
        let target_box = target
            .and_then(|t| self.objects.iter().find(|o| o.id == t && self.is_present(o)))
            .map(|o| world_aabb(&self.world, o));
        let far: Vec<_> = self
            .objects
            .iter()
            .filter(|o| self.is_present(o))
            .filter(|o| {
                let a = world_aabb(&self.world, o);
                let from_jaws = {
                    let dx = (a.mins.x - centre[0]).max(centre[0] - a.maxs.x).max(0.0);
                    let dy = (a.mins.y - centre[1]).max(centre[1] - a.maxs.y).max(0.0);
                    dx.hypot(dy) - reach
                };
                let from_target = target_box.map_or(f32::INFINITY, |b| {
                    let dx = (a.mins.x - b.maxs.x).max(b.mins.x - a.maxs.x).max(0.0);
                    let dy = (a.mins.y - b.maxs.y).max(b.mins.y - a.maxs.y).max(0.0);
                    dx.hypot(dy)
                });
                from_jaws.min(from_target) > margin
            })
            .flat_map(|o| o.bodies.iter().map(|b| b.handle))
            .collect();
        let held = self.world.hold_still(far);
        self.held.extend(held);
    }

    /// Releases what [`Pile::hold_still_beyond`] held: dynamic again, at rest as it was.
    pub fn release_held(&mut self) {
        let held = std::mem::take(&mut self.held);
        self.world.release(&held);
    }

    /// Steps until the pile is settled again (the criterion of phase 2), at most `max_steps`;
    /// returns whether it settled and the steps taken. Then what a grasp held still
    /// ([`Pile::hold_still_beyond`]) is released, and a pile that settled is put to sleep when
    /// `physics.sleep_after_settle` says so.
    pub fn resettle(&mut self, physics: &PhysicsSpec, max_steps: u32) -> (bool, u32) {
        let bodies: Vec<BodyInfo> = self
            .objects
            .iter()
            .filter(|o| self.is_present(o))
            .flat_map(|o| o.bodies.iter().copied())
            .collect();
        let mut steps = 0;
        let settled = settle(
            &mut self.world,
            &bodies,
            physics.settle_speed,
            window_steps(physics.step_hz),
            max_steps,
            &mut steps,
        );
        self.release_held();
        if settled && physics.sleep_after_settle {
            self.sleep();
        }
        (settled, steps)
    }

    /// Puts every object in the world to sleep (a settled pile's state: see phase 2). Only the
    /// whole pile can sleep: rapier wakes a sleeping body that touches an awake one.
    pub fn sleep(&mut self) {
        for o in &self.objects {
            for b in &o.bodies {
                if let Some(rb) = self.world.body_mut(b.handle) {
                    if rb.is_dynamic() {
                        rb.sleep();
                    }
                }
            }
        }
    }
}

/// Steps until a settle window passes in which no point of any object moved farther than
/// `speed` x window, or the cap. The test is on displacement over the window (mean speed), not
/// on instantaneous velocity: rapier leaves light, high-friction bodies in a pile trembling in
/// place at up to a few cm/s, which is solver noise, not motion; sliding and rolling are motion
/// and fail the test.
fn settle(world: &mut PhysicsWorld, bodies: &[BodyInfo], speed: f32, window: u32, cap: u32, steps: &mut u32) -> bool {
    let snapshot = |w: &PhysicsWorld| -> Vec<Option<Isometry3<f32>>> {
        bodies
            .iter()
            .map(|b| w.body(b.handle).map(|rb| *rb.position()))
            .collect()
    };
    let limit = speed * window as f32 * world.dt();
    let mut start = snapshot(world);
    while *steps < cap {
        world.step();
        *steps += 1;
        if *steps % window != 0 {
            continue;
        }
        freeze_fallen(world, bodies);
        let now = snapshot(world);
        let moved = bodies
            .iter()
            .zip(start.iter().zip(&now))
            .any(|(b, (a, c))| match (a, c) {
                (Some(a), Some(c)) => point_displacement(a, c, b.radius) > limit,
                _ => false,
            });
        if !moved {
            return true;
        }
        start = now;
    }
    false
}

/// A batch has landed when everything moves slower than this (m/s): what is left is sliding
/// and settling, which the next batch does not disturb.
const LAND_SPEED: f32 = 2.0;

/// Below this height a body has left the table for good.
const FALLEN_Z: f32 = -0.5;

/// Takes bodies that fell off the table out of the simulation (they stay in the set, disabled,
/// so the count at the end still sees them): they cannot come back, and would otherwise fall
/// for ever and keep the pile from counting as settled.
fn freeze_fallen(world: &mut PhysicsWorld, bodies: &[BodyInfo]) {
    for b in bodies {
        if let Some(rb) = world.body_mut(b.handle) {
            if rb.is_enabled() && rb.translation().z < FALLEN_Z {
                rb.set_enabled(false);
            }
        }
    }
}

/// Every body still in the simulation slower than [`LAND_SPEED`].
fn landed(world: &PhysicsWorld, objects: &[PileObject]) -> bool {
    objects
        .iter()
        .flat_map(|o| o.bodies.iter())
        .all(|b| !world[b.handle].is_enabled() || world.point_speed(b) < LAND_SPEED)
}

/// Upper bound on how far any point within `radius` of the body origin moved from `a` to `b`.
fn point_displacement(a: &Isometry3<f32>, b: &Isometry3<f32>, radius: f32) -> f32 {
    (b.translation.vector - a.translation.vector).norm() + a.rotation.angle_to(&b.rotation) * radius
}

fn wake_all(world: &mut PhysicsWorld, objects: &[PileObject]) {
    for b in objects.iter().flat_map(|o| o.bodies.iter()) {
        if let Some(rb) = world.body_mut(b.handle) {
            rb.wake_up(true);
        }
    }
}

/// A pose for `model` over the drop region: a uniformly random orientation, and of 40 random
/// positions whose footprint is clear of this batch's objects (`batch`) the one that can be
/// released lowest, `height` above whatever of the pile (`pile`) lies beneath it, so it
/// overlaps nothing. `None` when no position is clear: the batch is full. Choosing the lowest
/// spreads objects over the region instead of stacking them into towers that fall from high up.
fn drop_pose(
    model: &ObjectModel,
    rng: &mut crate::rng::Rng,
    centre: [f32; 2],
    half: [f32; 2],
    height: f32,
    pile: &[Aabb],
    batch: &[Aabb],
) -> Option<(Isometry3<f32>, Aabb)> {
    let rot = random_rotation(rng);
    let local = model_aabb(model, &Isometry3::from_parts(Translation3::identity(), rot));
    let he = local.half_extents();
    let c = local.center().coords;
    let (mx, my) = ((half[0] - he.x).max(0.0), (half[1] - he.y).max(0.0));
    let overlaps_xy =
        |a: &Aabb, b: &Aabb| a.mins.x < b.maxs.x && a.maxs.x > b.mins.x && a.mins.y < b.maxs.y && a.maxs.y > b.mins.y;
    let mut best: Option<(f32, f32, f32)> = None;
    for _ in 0..40 {
        let x = centre[0] + rng.random_range(-mx..=mx) - c.x;
        let y = centre[1] + rng.random_range(-my..=my) - c.y;
        let fp = local.transform_by(&Isometry3::translation(x, y, 0.0));
        if batch.iter().any(|a| overlaps_xy(a, &fp)) {
            continue;
        }
        let below = pile
            .iter()
            .filter(|a| overlaps_xy(a, &fp))
            .map(|a| a.maxs.z)
            .fold(0.0, f32::max);
        let z = below + height - local.mins.z;
        if best.is_none_or(|b| z < b.2) {
            best = Some((x, y, z));
        }
    }
    let (x, y, z) = best?;
    Some((
        Isometry3::from_parts(Translation3::new(x, y, z), rot),
        local.transform_by(&Isometry3::translation(x, y, z)),
    ))
}

/// Current bounding box of an object in the world, over all its colliders.
fn world_aabb(world: &PhysicsWorld, o: &PileObject) -> Aabb {
    o.bodies
        .iter()
        .filter_map(|b| world.body(b.handle))
        .flat_map(|rb| rb.colliders().iter().map(|h| world[*h].compute_aabb()))
        .reduce(|a, b| a.merged(&b))
        .unwrap_or_else(|| Aabb::new(Point3::origin(), Point3::origin()))
}

/// Uniform random rotation (Shoemake's method).
fn random_rotation(rng: &mut crate::rng::Rng) -> UnitQuaternion<f32> {
    let (u1, u2, u3): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
    let tau = std::f32::consts::TAU;
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = nalgebra::Quaternion::new(
        b * (tau * u3).cos(),
        a * (tau * u2).sin(),
        a * (tau * u2).cos(),
        b * (tau * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q)
}

/// Bounding box of a model at `pose`, over all parts.
fn model_aabb(model: &ObjectModel, pose: &Isometry3<f32>) -> Aabb {
    model
        .parts
        .iter()
        .map(|p| p.shape.compute_aabb(&(pose * p.pose)))
        .reduce(|a, b| a.merged(&b))
        .unwrap_or_else(|| Aabb::new(Point3::origin(), Point3::origin()))
}

/// Loads the scene's objects from its source and builds the pile (imported meshes are
/// decomposed afresh: [`crate::catalog::source_for`] with a store keeps them between runs).
pub fn build_from_scene(scene: &Scene) -> Result<(Pile, &'static str)> {
    let source: Box<dyn ObjectSource> =
        crate::catalog::source_for(scene, &crate::catalog::store::MeshStore::disabled())?;
    Ok((build_with(scene, source.as_ref())?, source.name()))
}

/// Builds a pile whose physics blew up at most this many times before it is an error.
pub const MAX_BUILDS: u32 = 3;

/// Builds the pile from an object source already loaded (a run loads a mesh folder once for
/// all its trials). A build whose physics blows up (see [`crate::physics::PhysicsFault`]) is
/// retried with the next seed stream, `derive_seed(seed, Rebuild, k)`, and after
/// [`MAX_BUILDS`] builds is an error naming the scene and seed.
pub fn build_with(scene: &Scene, source: &dyn ObjectSource) -> Result<Pile> {
    let seed = scene.spec.seed;
    let mut faults = Vec::new();
    for k in 0..MAX_BUILDS {
        let seed_k = if k == 0 {
            seed
        } else {
            crate::rng::derive_seed(seed, Stream::Rebuild, k as u64)
        };
        let attempt = scene.clone().with_seed(seed_k);
        let objects = source.objects(attempt.spec.objects.count, seed_k)?;
        let mut pile = build(&attempt, objects);
        match pile.world.fault() {
            None => {
                pile.rebuilds = k;
                return Ok(pile);
            }
            Some(f) => faults.push(format!("seed {seed_k}: {f}")),
        }
    }
    Err(Error::Physics {
        file: scene.file.clone(),
        seed,
        message: format!(
            "the physics blew up in all {MAX_BUILDS} builds of the pile ({}); check physics.step_hz, \
             physics.gravity and the objects' masses and sizes",
            faults.join("; ")
        ),
    })
}

#[cfg(test)]
mod tests;
