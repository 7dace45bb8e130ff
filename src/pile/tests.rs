use crate::trial::test_piles::{default_scene, pile_of_boxes, BoxAt};
use rapier3d::prelude::RigidBodyType;

fn z_of(pile: &super::Pile, id: u32) -> f32 {
    pile.position(id).expect("present").z
}

#[test]
fn objects_beyond_the_neighbourhood_are_held_still_and_released_as_they_were() {
    let scene = default_scene();
    // Box 1 at the grasp, box 2 within 10 cm of it, box 3 far off.
    let mut pile = pile_of_boxes(
        &scene,
        &[
            BoxAt::small(0.0, 0.0, 0.0),
            BoxAt::small(0.12, 0.0, 0.0),
            BoxAt::small(0.0, 0.3, 0.0),
        ],
    );
    pile.sleep();
    pile.hold_still_beyond([0.0, 0.0], 0.0, None, 0.10);
    let kind = |pile: &super::Pile, id: u32| {
        let o = pile.objects.iter().find(|o| o.id == id).expect("object");
        pile.world[o.bodies[0].handle].body_type()
    };
    assert_eq!(kind(&pile, 1), RigidBodyType::Dynamic);
    assert_eq!(
        kind(&pile, 2),
        RigidBodyType::Dynamic,
        "box 2's nearest edge is 8 cm away"
    );
    assert_eq!(kind(&pile, 3), RigidBodyType::Fixed);
    assert_eq!(pile.held.len(), 1);

    // Shove box 1 into box 3's path: box 3 does not give way while held.
    let o1 = pile.objects[0].bodies[0].handle;
    pile.world[o1].set_linvel(nalgebra::Vector3::new(0.0, 3.0, 0.0), true);
    let at = pile.position(3).unwrap();
    for _ in 0..120 {
        pile.world.step();
    }
    assert_eq!(pile.position(3).unwrap(), at, "a held object moved");
    assert!(
        pile.position(1).unwrap().y > 0.2,
        "box 1 did not travel: {:?}",
        pile.position(1)
    );

    pile.release_held();
    assert!(pile.held.is_empty());
    assert_eq!(kind(&pile, 3), RigidBodyType::Dynamic);
    let o3 = pile.objects[2].bodies[0].handle;
    assert!(
        pile.world[o3].is_sleeping(),
        "it slept when held, and is released asleep"
    );
}

#[test]
fn a_released_object_still_rests_on_the_table() {
    // Contacts between two fixed colliders are not computed while held; the table's contact
    // with a released box must come back, or it falls through.
    let scene = default_scene();
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.0), BoxAt::small(0.0, 0.3, 0.0)]);
    let z = z_of(&pile, 2);
    pile.hold_still_beyond([0.0, 0.0], 0.0, None, 0.05);
    for _ in 0..60 {
        pile.world.step();
    }
    pile.release_held();
    let o2 = pile.objects[1].bodies[0].handle;
    pile.world[o2].wake_up(true);
    for _ in 0..120 {
        pile.world.step();
    }
    assert!(
        (z_of(&pile, 2) - z).abs() < 1e-3,
        "box 2 went from z {z} to {}",
        z_of(&pile, 2)
    );
}

#[test]
fn a_settled_pile_sleeps_after_resettling_only_when_asked() {
    let mut scene = default_scene();
    scene.spec.physics.sleep_after_settle = false;
    let mut pile = pile_of_boxes(&scene, &[BoxAt::small(0.0, 0.0, 0.0), BoxAt::small(0.1, 0.1, 0.5)]);
    let asleep = |pile: &super::Pile| {
        pile.objects
            .iter()
            .all(|o| pile.world[o.bodies[0].handle].is_sleeping())
    };
    for o in &pile.objects {
        pile.world[o.bodies[0].handle].wake_up(true);
    }
    let (settled, _) = pile.resettle(&scene.spec.physics, 240);
    assert!(settled);
    assert!(
        !asleep(&pile),
        "rapier's own timer (2 s) put it to sleep within the settle"
    );
    scene.spec.physics.sleep_after_settle = true;
    for o in &pile.objects {
        pile.world[o.bodies[0].handle].wake_up(true);
    }
    let (settled, _) = pile.resettle(&scene.spec.physics, 240);
    assert!(settled);
    assert!(asleep(&pile));
}
