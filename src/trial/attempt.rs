//! One grasp attempt, end to end: the policy observes and plans, the grasp is converted by
//! eq. 1-3 and executed in the pile's world, and the outcome is recorded with the time of each
//! stage.

use crate::camera::sensor::CalibrationError;
use crate::camera::{Camera, Region};
use crate::error::Result;
use crate::execution::{execute_traced, GripperSpec, Mechanism, Outcome, Trace, Workspace};
use crate::grasp::{to_gripper, GripperCommand, ImageGrasp, WidthAngleMap};
use crate::pile::Pile;
use crate::policy::{Observation, Policy, View};
use crate::render::{Renderer, SceneGeometry};
use crate::scene::Scene;
use std::time::{Duration, Instant};

/// What one attempt did.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct AttemptRecord {
    pub grasp: Option<ImageGrasp>,
    pub command: Option<GripperCommand>,
    /// The object under the planned grasp centre (ground truth, bookkeeping only).
    pub target: Option<u32>,
    /// When no grasp was planned, the object the plan worked on (`Observation::aim`: the pixel
    /// it said, or the centre of its last view after it moved the camera; ground truth,
    /// bookkeeping only): the object an operator sees the robot stuck on, which the protocol
    /// counts the failure against.
    #[serde(default)]
    pub aimed: Option<u32>,
    pub outcome: Outcome,
    /// Every object that came up, also on a `wrong_object` failure.
    pub lifted: Vec<u32>,
    /// What the fingers held once closed, and how far above the planned height the descent
    /// stopped (metres): why a grasp failed, in numbers.
    pub held: Vec<u32>,
    pub stopped_short: f32,
    /// What blew up, when the outcome is `physics_error`.
    #[serde(default)]
    pub physics_error: Option<String>,
    /// The gripper's measurements about the target, and the mechanism of a failure.
    #[serde(default)]
    pub trace: Trace,
    #[serde(default)]
    pub mechanism: Option<Mechanism>,
    /// The cross-section through the jaws at closing, when asked for (a PNG beside the plan's).
    #[serde(skip)]
    pub side_view: Option<image::RgbImage>,
    /// The policy's picture of its plan, when it was asked for one (written as a PNG, not
    /// kept in the trial's JSON).
    #[serde(skip)]
    pub debug_image: Option<image::RgbImage>,
    /// Planning without rendering, all rendering, and the physics of execution.
    pub plan: Duration,
    pub render: Duration,
    pub exec: Duration,
}

/// Runs one attempt on `pile`. `renderer` must have been prepared with the pile's geometry.
#[allow(clippy::too_many_arguments)]
pub fn attempt(
    scene: &Scene,
    pile: &mut Pile,
    renderer: &mut dyn Renderer,
    policy: &mut dyn Policy,
    calibration: &CalibrationError,
    gripper: &GripperSpec,
    attempt_index: u64,
    side_view: bool,
) -> Result<AttemptRecord> {
    let poses = SceneGeometry::poses(pile);
    let home = Camera::home(&scene.spec.camera);
    let oracle = policy.is_oracle();
    let start = Instant::now();
    let mut obs = Observation::new(
        renderer,
        &poses,
        &scene.spec.sensor,
        home,
        scene.spec.seed,
        attempt_index,
        oracle,
        gripper,
    );
    let grasp = policy.plan(&mut obs)?;
    let mut render = obs.render_time;
    let plan = start.elapsed().saturating_sub(render);
    let view = obs.last_view().cloned();
    let aim = obs.aim();
    drop(obs);
    let debug_image = policy.debug_image();
    let (Some(g), Some(view)) = (grasp, view) else {
        let aimed = match aim {
            Some((camera, x, y)) => {
                let t = Instant::now();
                let aimed = object_at(renderer, pile, &camera, x, y)?;
                render += t.elapsed();
                aimed
            }
            None => None,
        };
        return Ok(AttemptRecord {
            grasp,
            command: None,
            target: None,
            aimed,
            outcome: Outcome::Failure(crate::execution::FailureCause::NoGrasp),
            lifted: vec![],
            held: vec![],
            stopped_short: 0.0,
            physics_error: None,
            trace: Trace::default(),
            mechanism: None,
            side_view: None,
            debug_image,
            plan,
            render,
            exec: Duration::ZERO,
        });
    };
    let planned = Planned {
        plan,
        render,
        debug_image,
    };
    execute_in_view(
        scene,
        pile,
        renderer,
        &g,
        &view,
        calibration,
        gripper,
        side_view,
        planned,
    )
}

/// What planning took and drew, carried into the record of the grasp it planned.
#[derive(Default)]
pub struct Planned {
    pub plan: Duration,
    pub render: Duration,
    pub debug_image: Option<image::RgbImage>,
}

/// Executes the image grasp `g`, planned in `view` (its centre's depth is read there), as an
/// attempt does after planning: eq. 1-3 through `calibration`, then the gripper in the pile's
/// world. `renderer` must have been prepared with the pile's geometry.
#[allow(clippy::too_many_arguments)]
pub fn execute_in_view(
    scene: &Scene,
    pile: &mut Pile,
    renderer: &mut dyn Renderer,
    g: &ImageGrasp,
    view: &View,
    calibration: &CalibrationError,
    gripper: &GripperSpec,
    side_view: bool,
    mut planned: Planned,
) -> Result<AttemptRecord> {
    // Bookkeeping: the true instance under the grasp centre, from a one-pixel render.
    let t = Instant::now();
    let target = object_at(renderer, pile, &view.camera, g.x.max(0.0) as u32, g.y.max(0.0) as u32)?;
    planned.render += t.elapsed();
    let (ix, iy) = (
        (g.x - view.region.x as f32).max(0.0) as usize,
        (g.y - view.region.y as f32).max(0.0) as usize,
    );
    let depth = view.depth[iy.min(view.region.height as usize - 1) * view.width() + ix.min(view.width() - 1)];
    let command = to_gripper(g, depth, &view.camera, calibration, &WidthAngleMap::default());
    let mut record = execute_command(scene, pile, &command, target, gripper, side_view, planned);
    record.grasp = Some(*g);
    Ok(record)
}

/// The object under pixel (`x`, `y`) of `camera`'s image, clamped into it (ground truth,
/// bookkeeping only).
pub fn object_at(renderer: &mut dyn Renderer, pile: &Pile, camera: &Camera, x: u32, y: u32) -> Result<Option<u32>> {
    let poses = SceneGeometry::poses(pile);
    let k = &camera.intrinsics;
    let pixel = Region {
        x: x.min(k.width - 1),
        y: y.min(k.height - 1),
        width: 1,
        height: 1,
    };
    let truth = renderer.render(camera, &poses, pixel)?;
    Ok(truth.ids.first().copied().filter(|&id| id != 0))
}

/// Executes a gripper command in the pile's world, as an attempt does: `target` is the object
/// under it (ground truth, for the simulation's neighbourhood and the record's mechanism).
pub fn execute_command(
    scene: &Scene,
    pile: &mut Pile,
    command: &GripperCommand,
    target: Option<u32>,
    gripper: &GripperSpec,
    side_view: bool,
    planned: Planned,
) -> AttemptRecord {
    let t = Instant::now();
    let workspace = Workspace::of(&scene.spec);
    let margin = scene.spec.physics.grasp_neighbourhood;
    if margin > 0.0 {
        // Held until the settle after this attempt (the protocol's resettle releases them).
        // The target is ground truth: the simulation uses it, the policy never sees it.
        let [x, y, _] = command.position;
        pile.hold_still_beyond([x, y], gripper.reach(), target, margin);
    }
    let done = execute_traced(&mut pile.world, command, target, &workspace, gripper, side_view);
    AttemptRecord {
        grasp: None,
        command: Some(*command),
        target,
        aimed: None,
        outcome: done.outcome,
        lifted: done.lifted,
        held: done.held,
        stopped_short: done.stopped_short,
        physics_error: None,
        trace: done.trace,
        mechanism: done.mechanism,
        side_view: done.side_view,
        debug_image: planned.debug_image,
        plan: planned.plan,
        render: planned.render,
        exec: t.elapsed(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pile::build_from_scene;
    use crate::policy::policy_by_name;
    use crate::render::cpu::CpuRenderer;
    use crate::trial::test_piles::{default_scene, pile_of_boxes, BoxAt};
    use std::path::Path;

    fn lone_box(x: f32, y: f32, yaw: f32) -> (Scene, Pile) {
        let scene = default_scene();
        let pile = pile_of_boxes(&scene, &[BoxAt::small(x, y, yaw)]);
        (scene, pile)
    }

    #[test]
    fn the_oracle_lifts_a_lone_box_whatever_its_pose() {
        for (k, (x, y, yaw)) in [
            (0.0, 0.0, 0.0),
            (0.1, -0.05, 0.7),
            (-0.15, 0.08, 1.9),
            (0.05, 0.12, -0.4),
        ]
        .into_iter()
        .enumerate()
        {
            let (scene, mut pile) = lone_box(x, y, yaw);
            let mut renderer = CpuRenderer::new();
            renderer
                .prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))
                .unwrap();
            let mut policy = policy_by_name("oracle").unwrap();
            let cal = CalibrationError::sample(&scene.spec.sensor, 0, k as u64);
            let rec = attempt(
                &scene,
                &mut pile,
                &mut renderer,
                policy.as_mut(),
                &cal,
                &GripperSpec::default(),
                0,
                false,
            )
            .unwrap();
            assert_eq!(
                rec.target,
                Some(1),
                "pose {k}: the grasp centre is not on the box: {:?}",
                rec.grasp
            );
            assert_eq!(
                rec.outcome,
                Outcome::Success { lifted: vec![1] },
                "pose {k}: {:?} {:?}",
                rec.grasp,
                rec.command
            );
            // Across the 4 cm side, not the 8 cm one, opened by the oracle's calibration
            // allowance (3 sigma of 2 mm per jaw) on top of it.
            let spare = 2.0 * 3.0 * scene.spec.sensor.calibration_translation;
            assert!(
                (rec.command.unwrap().width - (0.04 + spare)).abs() < 0.006,
                "pose {k}: {:?}",
                rec.command
            );
        }
    }

    #[test]
    fn a_policy_that_is_not_an_oracle_cannot_read_ground_truth() {
        struct Peeker;
        impl Policy for Peeker {
            fn name(&self) -> &'static str {
                "peeker"
            }
            fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
                obs.render_full()?;
                obs.ground_truth_ids()?;
                Ok(None)
            }
        }
        let scene = Scene::from_toml(Path::new("lone.toml"), "[objects]\ncount = 1\n").unwrap();
        let (mut pile, _) = build_from_scene(&scene).unwrap();
        let mut renderer = CpuRenderer::new();
        renderer
            .prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))
            .unwrap();
        let cal = CalibrationError::sample(&scene.spec.sensor, 0, 0);
        let r = attempt(
            &scene,
            &mut pile,
            &mut renderer,
            &mut Peeker,
            &cal,
            &GripperSpec::default(),
            0,
            false,
        );
        assert!(r.is_err());
    }

    #[test]
    fn unknown_policies_are_named_with_the_known_ones() {
        let e = policy_by_name("gqcnn").err().unwrap().to_string();
        assert!(e.starts_with("policy: ") && e.contains("oracle"), "{e}");
    }
}
