//! The clearing protocol of the paper's section V-A (DESIGN.md, "Trial protocol and metrics").
//!
//! A trial is a fresh pile, seeded from (experiment seed, trial index), cleared attempt by
//! attempt. Before the first attempt, objects that fell off while the pile was built are put
//! back and the pile settles. Then each attempt is a sequence of phases:
//! 1. **End?** The table is clear: the trial ends `cleared`. The attempt cap
//!    (`cap_per_object` x objects + `cap_extra`) is reached: it ends `capped`, recorded.
//! 2. **Attempt**: the policy plans, the grasp is executed ([`super::attempt`]).
//! 3. **Take away** what came up (a success, or the wrong object: it is in the gripper).
//! 4. **Count** a failure against the target, the object under the grasp centre (ground truth,
//!    bookkeeping only), or, when no grasp was planned, against the object the plan worked on
//!    (`Observation::aim`: the pixel the policy named, else its last view's centre after a
//!    camera move, as TVA makes): the one an operator sees the robot stuck on. After
//!    `failures_before_removal` failures on one object it is removed by hand, already counted.
//!    Failures with no target on the table (no grasp and no aim, or an aim or grasp on bare
//!    table) count against the trial;
//!    after as many of them in a row the operator removes the topmost object, so a policy that
//!    sees nothing cannot loop until the cap.
//! 5. **Settle**, then **put back** objects pushed off the table or out of the camera's home
//!    view into the pile area, and settle again. With `physics.grasp_neighbourhood` the
//!    grasp and the first settle simulate only the objects near the gripper; the rest are
//!    released, at rest, before the put-back.
//!
//! When the physics blows up during phases 2-5 ([`crate::physics::PhysicsFault`]), the attempt
//! is recorded as a `physics_error` failure against its target, the pile goes back to its state
//! before the attempt, and the protocol goes on from there; if it blows up again from that
//! state, the trial ends `physics_error`.

use super::attempt::{attempt, AttemptRecord};
use crate::camera::sensor::CalibrationError;
use crate::camera::Camera;
use crate::catalog::ObjectSource;
use crate::error::{Error, Result};
use crate::execution::{FailureCause, Outcome};
use crate::pile::{build_with, Pile};
use crate::policy::Policy;
use crate::render::{Renderer, SceneGeometry};
use crate::rng::{derive_seed, rng_for, Stream};
use crate::scene::Scene;
use nalgebra::Point3;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// The protocol's rules. Defaults follow the paper (2-3 failures before a manual assist) and
/// DESIGN.md.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtocolSpec {
    /// Failures on one object after which it is removed by hand. Default 3.
    pub failures_before_removal: u32,
    /// The attempt cap is `cap_per_object` x objects + `cap_extra`. Defaults 4 and 10.
    pub cap_per_object: u32,
    pub cap_extra: u32,
    /// Longest settle after an attempt, simulated seconds. Default 2.
    pub settle_s: f32,
}

impl Default for ProtocolSpec {
    fn default() -> Self {
        ProtocolSpec {
            failures_before_removal: 3,
            cap_per_object: 4,
            cap_extra: 10,
            settle_s: 2.0,
        }
    }
}

impl ProtocolSpec {
    pub fn cap(&self, objects: usize) -> usize {
        self.cap_per_object as usize * objects + self.cap_extra as usize
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialEnd {
    Cleared,
    Capped,
    /// The physics blew up again from the state restored after a `physics_error` attempt.
    PhysicsError,
}

impl TrialEnd {
    pub fn name(self) -> &'static str {
        match self {
            TrialEnd::Cleared => "cleared",
            TrialEnd::Capped => "capped",
            TrialEnd::PhysicsError => "physics_error",
        }
    }
}

/// One attempt as the protocol saw it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AttemptRow {
    pub trial: u32,
    /// 0-based within the trial.
    pub attempt: u32,
    /// The trial's seed (the pile's, the sensor's and the calibration's).
    pub seed: u64,
    pub record: AttemptRecord,
    /// The object the operator removed by hand after this attempt.
    pub manual_removal: Option<u32>,
    /// Objects put back into the pile area after this attempt.
    pub put_back: Vec<u32>,
    /// Objects on the table after this attempt.
    pub objects_left: usize,
    /// Physics after the grasp: settling, put-backs.
    pub settle: Duration,
    /// The whole attempt, protocol included.
    pub wall: Duration,
}

/// One trial. Serialised as `trials/trial-NN.json` when it finishes, so `--resume` can carry on.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct TrialResult {
    pub trial: u32,
    pub seed: u64,
    pub objects: usize,
    pub rows: Vec<AttemptRow>,
    pub end: TrialEnd,
    /// Whether the pile settled before the first attempt.
    pub pile_settled: bool,
    /// Objects that fell off while the pile was built and were put back before the first attempt.
    pub put_back_at_start: usize,
    /// Builds of the pile whose physics blew up before this one (each retried with the next
    /// seed stream).
    #[serde(default)]
    pub pile_rebuilds: u32,
}

/// The pile seed of trial `trial` of an experiment seeded `seed`.
pub fn trial_seed(seed: u64, trial: u32) -> u64 {
    derive_seed(seed, Stream::Trial, trial as u64)
}

/// What clears a pile: the protocol's rules, and the renderer and policy that see and plan (the
/// gripper is the scene's).
pub struct Clearing<'a> {
    pub protocol: &'a ProtocolSpec,
    pub renderer: &'a mut dyn Renderer,
    pub policy: &'a mut dyn Policy,
    /// Draw the cross-section through the jaws of every attempt (`--debug-dir`).
    pub side_view: bool,
}

/// Runs trial `trial` of `scene` (the experiment's scene and seed): builds its pile from
/// `source` and clears it. `on_attempt` sees every row as it is made (progress, streaming
/// results).
pub fn run_trial(
    scene: &Scene,
    source: &dyn ObjectSource,
    trial: u32,
    with: &mut Clearing,
    on_attempt: &mut dyn FnMut(&AttemptRow) -> Result<()>,
) -> Result<TrialResult> {
    let scene = scene.clone().with_seed(trial_seed(scene.spec.seed, trial));
    let pile = build_with(&scene, source)?;
    clear_pile(&scene, pile, trial, with, on_attempt)
}

/// Clears `pile` by the protocol. `scene` carries the trial's seed.
pub fn clear_pile(
    scene: &Scene,
    mut pile: Pile,
    trial: u32,
    with: &mut Clearing,
    on_attempt: &mut dyn FnMut(&AttemptRow) -> Result<()>,
) -> Result<TrialResult> {
    let (gripper, protocol) = (&scene.spec.gripper, with.protocol);
    let spec = &scene.spec;
    let seed = spec.seed;
    let settle_steps = (protocol.settle_s * spec.physics.step_hz).ceil() as u32;
    let pile_settled = pile.settled;

    let fallen = ready(scene, &mut pile, protocol);
    with.renderer.prepare(&SceneGeometry::of_pile(&pile, &spec.table))?;
    let objects = pile.objects.len();
    let calibration = CalibrationError::sample(&spec.sensor, seed, 0);

    if let Some(f) = pile.world.fault() {
        return Err(Error::Physics {
            file: scene.file.clone(),
            seed,
            message: format!("the physics blew up while the pile settled before the first attempt: {f}"),
        });
    }

    let cap = protocol.cap(objects);
    let mut counts = FailureCounts::default();
    let mut rows = Vec::new();
    let end = loop {
        let on_table = pile.present_ids();
        if on_table.is_empty() {
            break TrialEnd::Cleared;
        }
        if rows.len() >= cap {
            break TrialEnd::Capped;
        }
        let index = rows.len() as u32;
        let start = Instant::now();
        // The state to go back to if the physics blows up during this attempt.
        let before = pile.snapshot();
        let mut record = attempt(
            scene,
            &mut pile,
            with.renderer,
            with.policy,
            &calibration,
            gripper,
            index as u64,
            with.side_view,
        )?;
        let t = Instant::now();
        let mut fault = pile.world.fault().map(ToString::to_string);
        if fault.is_some() {
            pile.restore(before.clone());
            void(&mut record);
        }
        pile.remove(&record.lifted);
        let mut manual_removal = judge(&record, &on_table, &mut counts, &pile, protocol);
        if let Some(id) = manual_removal {
            pile.remove(&[id]);
        }
        let mut put_back = tidy(&mut pile, scene, settle_steps, index);
        if let (None, Some(f)) = (&fault, pile.world.fault()) {
            // It blew up while settling after the grasp: the grasp's outcome is void too.
            fault = Some(f.to_string());
            pile.restore(before);
            let judged = !record.outcome.is_success();
            void(&mut record);
            if !judged {
                manual_removal = judge(&record, &on_table, &mut counts, &pile, protocol);
            }
            if let Some(id) = manual_removal {
                pile.remove(&[id]);
            }
            put_back = tidy(&mut pile, scene, settle_steps, index);
        }
        record.physics_error = fault;
        let row = AttemptRow {
            trial,
            attempt: index,
            seed,
            record,
            manual_removal,
            put_back,
            objects_left: pile.present_ids().len(),
            settle: t.elapsed(),
            wall: start.elapsed(),
        };
        on_attempt(&row)?;
        rows.push(row);
        if pile.world.fault().is_some() {
            // It blew up again from the state restored before this attempt: the trial ends here.
            break TrialEnd::PhysicsError;
        }
    };
    Ok(TrialResult {
        trial,
        seed,
        objects,
        rows,
        end,
        pile_settled,
        put_back_at_start: fallen.len(),
        pile_rebuilds: pile.rebuilds,
    })
}

/// Before the first attempt: objects that fell off while the pile was built are put back and
/// the pile settles again. Returns them.
pub fn ready(scene: &Scene, pile: &mut Pile, protocol: &ProtocolSpec) -> Vec<u32> {
    let spec = &scene.spec;
    let settle_steps = (protocol.settle_s * spec.physics.step_hz).ceil() as u32;
    let fallen: Vec<u32> = pile.off_table.iter().map(|o| o.id).collect();
    let mut rng = rng_for(spec.seed, Stream::PutBack, 0);
    for &id in &fallen {
        pile.put_back(id, &spec.drop, &mut rng);
    }
    if !fallen.is_empty() {
        pile.resettle(&spec.physics, settle_steps);
    }
    pile.objects.sort_by_key(|o| o.id);
    fallen
}

/// What the protocol counts between attempts to decide manual removals.
#[derive(Default)]
struct FailureCounts {
    per_object: BTreeMap<u32, u32>,
    targetless_in_a_row: u32,
}

/// Phase 4: counts a failure against its target (or the trial) and says which object, if any,
/// the operator removes by hand now.
fn judge(
    record: &AttemptRecord,
    on_table: &[u32],
    counts: &mut FailureCounts,
    pile: &Pile,
    protocol: &ProtocolSpec,
) -> Option<u32> {
    if record.outcome.is_success() {
        counts.targetless_in_a_row = 0;
        return None;
    }
    // A plan that found no grasp after aiming the camera counts against what it aimed at.
    match record.target.or(record.aimed).filter(|t| on_table.contains(t)) {
        Some(target) => {
            counts.targetless_in_a_row = 0;
            let n = counts.per_object.entry(target).or_default();
            *n += 1;
            (*n >= protocol.failures_before_removal && pile.present_ids().contains(&target)).then_some(target)
        }
        None => {
            counts.targetless_in_a_row += 1;
            if counts.targetless_in_a_row >= protocol.failures_before_removal {
                counts.targetless_in_a_row = 0;
                topmost(pile)
            } else {
                None
            }
        }
    }
}

/// Phase 5: settle, put strays back into the pile area, settle again; returns what was put back.
/// `index` is the attempt's, which seeds where strays go.
pub fn tidy(pile: &mut Pile, scene: &Scene, settle_steps: u32, index: u32) -> Vec<u32> {
    let spec = &scene.spec;
    // Also releases what the grasp held still (`physics.grasp_neighbourhood`) once the
    // neighbourhood has settled, before strays are put back anywhere on the pile.
    pile.resettle(&spec.physics, settle_steps);
    let put_back = strays(pile, scene);
    if !put_back.is_empty() {
        let mut rng = rng_for(spec.seed, Stream::PutBack, index as u64 + 1);
        for &id in &put_back {
            pile.put_back(id, &spec.drop, &mut rng);
        }
        pile.resettle(&spec.physics, settle_steps);
    }
    put_back
}

/// Turns an attempt the physics blew up in into a `physics_error` failure: nothing came up.
fn void(record: &mut AttemptRecord) {
    record.outcome = Outcome::Failure(FailureCause::PhysicsError);
    record.lifted.clear();
    record.held.clear();
    record.mechanism = None;
}

/// The highest object on the table (what an operator would take first).
fn topmost(pile: &Pile) -> Option<u32> {
    pile.present_ids()
        .into_iter()
        .filter_map(|id| pile.position(id).map(|p| (id, p.z)))
        .max_by(|a, b| a.1.total_cmp(&b.1).then(b.0.cmp(&a.0)))
        .map(|(id, _)| id)
}

/// Objects off the table (or fallen out of the simulation) or outside the camera's home view.
fn strays(pile: &Pile, scene: &Scene) -> Vec<u32> {
    let home = Camera::home(&scene.spec.camera);
    let k = home.intrinsics;
    let (tx, ty) = (scene.spec.table.size[0] / 2.0, scene.spec.table.size[1] / 2.0);
    pile.objects
        .iter()
        .filter(|o| pile.is_present(o))
        .filter(|o| {
            let rb = &pile.world[o.bodies[0].handle];
            let p = *rb.translation();
            let off_table = !rb.is_enabled() || p.x.abs() > tx || p.y.abs() > ty || p.z < -0.01;
            let in_view = home
                .project_world(&Point3::from(p))
                .is_some_and(|(uv, _)| uv.x >= 0.0 && uv.y >= 0.0 && uv.x <= k.width as f32 && uv.y <= k.height as f32);
            off_table || !in_view
        })
        .map(|o| o.id)
        .collect()
}

#[cfg(test)]
mod tests;
