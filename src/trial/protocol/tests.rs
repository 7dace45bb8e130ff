use super::*;
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;
use crate::policy::{policy_by_name, Observation};
use crate::render::cpu::CpuRenderer;
use crate::trial::metrics::Metrics;
use crate::trial::test_piles::{default_scene, pile_of_boxes, BoxAt};

/// Never plans a grasp.
struct Blind;
impl Policy for Blind {
    fn name(&self) -> &'static str {
        "blind"
    }
    fn plan(&mut self, obs: &mut crate::policy::Observation) -> Result<Option<ImageGrasp>> {
        obs.render_full()?;
        Ok(None)
    }
}

/// Grasps the centroid of object 1's true mask, 8 cm open along the image x axis: on an object
/// wider than the stroke every such grasp fails, with object 1 as its target.
struct Stubborn;
impl Policy for Stubborn {
    fn name(&self) -> &'static str {
        "stubborn-oracle"
    }
    fn is_oracle(&self) -> bool {
        true
    }
    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        obs.render_full()?;
        let ids = obs.ground_truth_ids()?.to_vec();
        let w = obs.camera().intrinsics.width as usize;
        let px: Vec<(f32, f32)> = ids
            .iter()
            .enumerate()
            .filter(|(_, &id)| id == 1)
            .map(|(k, _)| ((k % w) as f32 + 0.5, (k / w) as f32 + 0.5))
            .collect();
        if px.is_empty() {
            return Ok(None);
        }
        let n = px.len() as f32;
        let (x, y) = px.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
        Ok(Some(ImageGrasp {
            x,
            y,
            w: 130.0,
            h: 30.0,
            theta: 0.0,
            quality: 1.0,
        }))
    }
}

fn clear_with(
    pile: Pile,
    policy: &mut dyn Policy,
    protocol: &ProtocolSpec,
    on: &mut dyn FnMut(&AttemptRow) -> Result<()>,
) -> TrialResult {
    clear_with_gripper(pile, policy, protocol, &GripperSpec::default(), on)
}

fn clear_with_gripper(
    pile: Pile,
    policy: &mut dyn Policy,
    protocol: &ProtocolSpec,
    gripper: &GripperSpec,
    on: &mut dyn FnMut(&AttemptRow) -> Result<()>,
) -> TrialResult {
    let mut scene = default_scene();
    scene.spec.gripper = gripper.clone();
    let mut renderer = CpuRenderer::new();
    let mut with = Clearing {
        side_view: false,
        protocol,
        renderer: &mut renderer,
        policy,
    };
    clear_pile(&scene, pile, 0, &mut with, on).unwrap()
}

fn clear(pile: Pile, policy: &mut dyn Policy, protocol: &ProtocolSpec) -> TrialResult {
    clear_with(pile, policy, protocol, &mut |_| Ok(()))
}

#[test]
fn a_trial_ends_when_the_table_is_clear() {
    let scene = default_scene();
    let pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.3), BoxAt::small(0.12, 0.05, 1.2)]);
    let mut oracle = policy_by_name("oracle").unwrap();
    let t = clear(pile, oracle.as_mut(), &ProtocolSpec::default());
    assert_eq!(t.end, TrialEnd::Cleared);
    assert_eq!(t.objects, 2);
    let left: Vec<usize> = t.rows.iter().map(|r| r.objects_left).collect();
    assert_eq!(
        left,
        vec![1, 0],
        "{:?}",
        t.rows.iter().map(|r| &r.record.outcome).collect::<Vec<_>>()
    );
    let m = Metrics::of(&[t]);
    assert_eq!((m.successes, m.failures, m.gsr_paper.value), (2, 0, 1.0));
}

#[test]
fn an_object_failed_three_times_is_removed_by_hand() {
    let scene = default_scene();
    let wide = BoxAt {
        half: [0.05, 0.05, 0.015],
        x: 0.0,
        y: 0.0,
        yaw: 0.0,
    };
    let pile = pile_of_boxes(&scene, &[wide]);
    let t = clear(pile, &mut Stubborn, &ProtocolSpec::default());
    assert_eq!(t.end, TrialEnd::Cleared);
    assert_eq!(t.rows.len(), 3);
    assert!(t
        .rows
        .iter()
        .all(|r| r.record.target == Some(1) && !r.record.outcome.is_success()));
    let removals: Vec<Option<u32>> = t.rows.iter().map(|r| r.manual_removal).collect();
    assert_eq!(removals, vec![None, None, Some(1)]);
    let m = Metrics::of(&[t]);
    // 1 object, 3 failures: 1 / (1 + 3); nothing taken away by the robot.
    assert_eq!(m.gsr_paper.value, 0.25);
    assert_eq!((m.manual_removals, m.declutter_rate.value), (1, 0.0));
}

/// A small box (1) at (-0.1, 0) beside a tall one (2), the top, at (0.1, 0).
fn small_beside_tall() -> Pile {
    let tall = BoxAt {
        half: [0.03, 0.03, 0.04],
        x: 0.1,
        y: 0.0,
        yaw: 0.0,
    };
    pile_of_boxes(&default_scene(), &[BoxAt::small(-0.1, 0.0, 0.0), tall])
}

#[test]
fn failures_without_a_target_end_in_the_topmost_object_removed_by_hand() {
    let pile = small_beside_tall();
    let t = clear(pile, &mut Blind, &ProtocolSpec::default());
    assert_eq!(t.end, TrialEnd::Cleared);
    let removals: Vec<Option<u32>> = t.rows.iter().map(|r| r.manual_removal).collect();
    assert_eq!(removals, vec![None, None, Some(2), None, None, Some(1)]);
    let m = Metrics::of(&[t]);
    assert_eq!(m.failures_by_cause["no_grasp"], 6);
}

/// Aims the camera over (-0.1, 0), as TVA aims at a local top, and never finds a grasp there.
struct Fixated;
impl Policy for Fixated {
    fn name(&self) -> &'static str {
        "fixated"
    }
    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        obs.move_camera_to(-0.1, 0.0);
        obs.render_full()?;
        Ok(None)
    }
}

#[test]
fn no_grasp_after_aiming_counts_against_the_object_aimed_at() {
    // The tall box (2) is the pile's top; the policy is stuck on the small one (1) beside it.
    let pile = small_beside_tall();
    let t = clear(pile, &mut Fixated, &ProtocolSpec::default());
    assert_eq!(t.end, TrialEnd::Cleared);
    let aimed: Vec<Option<u32>> = t.rows.iter().map(|r| r.record.aimed).collect();
    assert_eq!(aimed, vec![Some(1), Some(1), Some(1), None, None, None]);
    // The operator takes the object the robot is stuck on, not the pile's top; once it is gone
    // the camera looks at bare table and the target-less rule takes the top.
    let removals: Vec<Option<u32>> = t.rows.iter().map(|r| r.manual_removal).collect();
    assert_eq!(removals, vec![None, None, Some(1), None, None, Some(2)]);
    assert!(t.rows.iter().all(|r| r.record.target.is_none()));
}

/// Plans from the home view, says it works on the pixel over (-0.1, 0) (as PMSGP without TVA
/// names its prompt), and finds no grasp.
struct Pointing;
impl Policy for Pointing {
    fn name(&self) -> &'static str {
        "pointing"
    }
    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        obs.render_full()?;
        let (uv, _) = obs
            .camera()
            .project_world(&nalgebra::Point3::new(-0.1, 0.0, 0.01))
            .ok_or_else(|| crate::error::Error::Internal("behind the camera".into()))?;
        obs.aim_at(uv.x as u32, uv.y as u32);
        Ok(None)
    }
}

#[test]
fn no_grasp_on_a_named_pixel_counts_against_the_object_there() {
    let pile = small_beside_tall();
    let t = clear(pile, &mut Pointing, &ProtocolSpec::default());
    let removals: Vec<Option<u32>> = t.rows.iter().map(|r| r.manual_removal).collect();
    assert_eq!(removals, vec![None, None, Some(1), None, None, Some(2)]);
}

#[test]
fn a_trial_that_reaches_the_cap_ends_capped() {
    let scene = default_scene();
    let pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.0)]);
    let protocol = ProtocolSpec {
        failures_before_removal: 100,
        cap_per_object: 1,
        cap_extra: 2,
        ..ProtocolSpec::default()
    };
    let t = clear(pile, &mut Blind, &protocol);
    assert_eq!(t.end, TrialEnd::Capped);
    assert_eq!(t.rows.len(), 3);
    assert_eq!(t.rows.last().unwrap().objects_left, 1);
    assert_eq!(Metrics::of(&[t]).capped_trials, 1);
}

#[test]
fn an_object_outside_the_home_view_is_put_back_into_the_pile_area() {
    let scene = default_scene();
    // The home view reaches about 0.40 m either side of the centre at table height.
    let pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.0), BoxAt::small(0.5, 0.0, 0.0)]);
    let protocol = ProtocolSpec {
        cap_per_object: 0,
        cap_extra: 1,
        ..ProtocolSpec::default()
    };
    let mut seen = None;
    let t = clear_with(pile, &mut Blind, &protocol, &mut |r| {
        seen = Some(r.put_back.clone());
        Ok(())
    });
    assert_eq!(seen, Some(vec![2]));
    assert_eq!(t.rows[0].objects_left, 2);
    assert_eq!(Metrics::of(&[t]).put_back, 1);
}

#[test]
fn put_back_lands_inside_the_drop_region_at_rest() {
    let scene = default_scene();
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.0), BoxAt::small(0.5, 0.0, 0.0)]);
    let mut rng = rng_for(7, Stream::PutBack, 0);
    pile.put_back(2, &scene.spec.drop, &mut rng);
    let (settled, _) = pile.resettle(&scene.spec.physics, 600);
    assert!(settled);
    let p = pile.position(2).unwrap();
    let half = [scene.spec.drop.size[0] / 2.0, scene.spec.drop.size[1] / 2.0];
    assert!(
        p.x.abs() <= half[0] && p.y.abs() <= half[1] && p.z > 0.0 && p.z < 0.1,
        "{p:?}"
    );
    assert!(strays(&pile, &scene).is_empty());
}

#[test]
fn objects_that_fell_off_while_the_pile_was_built_are_put_back_before_the_first_attempt() {
    let scene = default_scene();
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.0), BoxAt::small(0.1, 0.0, 0.0)]);
    let gone = pile.objects.remove(1);
    pile.world.remove_bodies(&gone.bodies);
    pile.fell_off = vec![gone.id];
    pile.off_table = vec![gone];
    let protocol = ProtocolSpec {
        cap_per_object: 0,
        cap_extra: 1,
        ..ProtocolSpec::default()
    };
    let t = clear(pile, &mut Blind, &protocol);
    assert_eq!((t.objects, t.put_back_at_start), (2, 1));
    assert_eq!(t.rows[0].objects_left, 2);
}

#[test]
fn a_trial_is_the_same_for_the_same_seed() {
    let scene = default_scene();
    let run = || {
        let pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.3), BoxAt::small(0.12, 0.05, 1.2)]);
        let mut oracle = policy_by_name("oracle").unwrap();
        let t = clear(pile, oracle.as_mut(), &ProtocolSpec::default());
        t.rows
            .iter()
            .map(|r| (r.record.grasp, r.record.outcome.clone(), r.objects_left))
            .collect::<Vec<_>>()
    };
    assert_eq!(format!("{:?}", run()), format!("{:?}", run()));
}

#[test]
fn an_attempt_the_physics_blows_up_in_is_a_physics_error_and_the_pile_goes_back() {
    // A gripper moving 1 km/s (reached at once): it crosses its whole path in one step and flings what it meets
    // (or its own fingers) faster than anything in a pile moves.
    let scene = default_scene();
    let pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.3), BoxAt::small(0.12, 0.05, 1.2)]);
    let wild = GripperSpec {
        speed: 1000.0,
        lift_speed: 1000.0,
        acceleration: 1e9,
        ..GripperSpec::default()
    };
    let mut oracle = policy_by_name("oracle").unwrap();
    let mut after_first = None;
    let t = clear_with_gripper(pile, oracle.as_mut(), &ProtocolSpec::default(), &wild, &mut |r| {
        after_first.get_or_insert(r.objects_left);
        Ok(())
    });
    let first = &t.rows[0].record;
    assert_eq!(first.outcome, Outcome::Failure(FailureCause::PhysicsError));
    assert!(first.lifted.is_empty() && first.physics_error.is_some(), "{first:?}");
    // The row says which body, how it moved and what it pressed on: a finger flung out of its
    // linkage by the palm's jump, or the box the jump hit (which one passes 20 m/s first
    // depends on where the descent starts).
    let why = first.physics_error.as_deref().unwrap();
    assert!(
        why.starts_with("the gripper at step") || why.starts_with("object 1 at step"),
        "{why}"
    );
    assert!(why.contains("m/s along") && why.contains("rad/s"), "{why}");
    assert!(why.contains("; touching "), "{why}");
    // Nothing came up: both objects are back where they were and the protocol went on.
    assert_eq!(after_first, Some(2));
    assert_eq!(t.end, TrialEnd::Cleared, "three failures each, then removed by hand");
    let m = Metrics::of(std::slice::from_ref(&t));
    assert_eq!((m.successes, m.failures_by_cause["physics_error"]), (0, 6));
    assert_eq!(m.manual_removals, 2);
}

#[test]
fn an_object_falling_off_the_table_during_a_grasp_does_not_void_it() {
    // Box 2 starts beyond the table's edge (the table is 1.2 m long): it falls throughout the
    // first grasp, which lasts seconds, and passes 20 m/s on the way down. That is a fall,
    // not a blow-up: the grasp keeps its outcome and the box is put back on the table.
    let scene = default_scene();
    let pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.3), BoxAt::small(0.7, 0.0, 0.0)]);
    let mut oracle = policy_by_name("oracle").unwrap();
    let t = clear(pile, oracle.as_mut(), &ProtocolSpec::default());
    let first = &t.rows[0];
    assert_eq!(first.record.physics_error, None, "{:?}", first.record);
    assert!(first.record.outcome.is_success(), "{:?}", first.record.outcome);
    assert!(
        first.put_back.contains(&2),
        "the fallen box is put back: {:?}",
        first.put_back
    );
    assert!(t.rows.iter().all(|r| r.record.physics_error.is_none()));
    assert_eq!(t.end, TrialEnd::Cleared);
}

#[test]
fn a_pile_that_blows_up_again_from_its_restored_state_ends_the_trial_flagged() {
    // A 1 mg box resting on the table: its contact alone blows up at the next step, and again
    // from the state before the attempt.
    let scene = default_scene();
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.3), BoxAt::small(0.12, 0.05, 1.2)]);
    let body = pile.objects[0].bodies[0].handle;
    let collider = pile.world[body].colliders()[0];
    pile.world[collider].set_mass(1e-6);
    let mut oracle = policy_by_name("oracle").unwrap();
    let t = clear(pile, oracle.as_mut(), &ProtocolSpec::default());
    assert_eq!(t.end, TrialEnd::PhysicsError);
    assert_eq!(t.rows.len(), 1);
    assert_eq!(t.rows[0].record.outcome, Outcome::Failure(FailureCause::PhysicsError));
    let m = Metrics::of(&[t]);
    assert_eq!((m.physics_error_trials, m.successes), (1, 0));
}

#[test]
fn a_grasp_on_its_neighbourhood_holds_the_rest_still_until_the_settle_after_it() {
    let mut scene = default_scene();
    scene.spec.physics.grasp_neighbourhood = 0.05;
    scene.spec.physics.sleep_after_settle = true;
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(-0.1, 0.0, 0.3), BoxAt::small(0.15, 0.1, 1.2)]);
    let mut renderer = CpuRenderer::new();
    renderer
        .prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table))
        .unwrap();
    let mut oracle = policy_by_name("oracle").unwrap();
    let cal = CalibrationError::sample(&scene.spec.sensor, 0, 0);
    let gripper = GripperSpec::default();
    let rec = attempt(
        &scene,
        &mut pile,
        &mut renderer,
        oracle.as_mut(),
        &cal,
        &gripper,
        0,
        false,
    )
    .unwrap();
    assert!(rec.outcome.is_success(), "{:?}", rec.outcome);
    // The boxes are 27 cm apart: the one not grasped was held still.
    assert_eq!(pile.held.len(), 1);
    pile.remove(&rec.lifted);
    tidy(&mut pile, &scene, 240, 0);
    assert!(
        pile.held.is_empty(),
        "the settle after the attempt releases what was held"
    );
    let left = pile.present_ids();
    assert_eq!(left.len(), 1);
    let o = pile.objects.iter().find(|o| o.id == left[0]).unwrap();
    let rb = &pile.world[o.bodies[0].handle];
    assert!(
        rb.is_dynamic() && rb.is_sleeping(),
        "released at rest, and the pile put to sleep"
    );
}
