//! Piles through the library: every category settles on the table, deterministically.

mod common;
use pmsgp::catalog::{apportion, Category};
use pmsgp::pile::{build_from_scene, PileReport};
use pmsgp::scene::{ObjectSource, Scene};

#[test]
fn every_committed_scene_loads_with_the_papers_count_and_mix() {
    type Expected<'a> = (&'a str, u32, &'a [(Category, u32)]);
    let expect: &[Expected] = &[
        ("mid-clutter", 20, &[(Category::Snacks, 10), (Category::Household, 10)]),
        ("mid-clutter-household", 20, &[(Category::Household, 20)]),
        ("high-clutter-ragdolls", 50, &[(Category::Ragdolls, 50)]),
        ("high-clutter-snacks", 50, &[(Category::Snacks, 50)]),
        ("high-clutter-toys", 50, &[(Category::Toys, 50)]),
        ("high-clutter-household", 50, &[(Category::Household, 50)]),
        ("extreme-clutter-snacks", 100, &[(Category::Snacks, 100)]),
        ("extreme-clutter-household", 100, &[(Category::Household, 100)]),
    ];
    for (name, count, mix) in expect {
        let s = Scene::load(common::scene(name)).unwrap();
        assert_eq!(s.name, *name);
        assert_eq!(s.spec.objects.count, *count, "{name}");
        let ObjectSource::Procedural(weights) = &s.source else {
            panic!("{name} is not procedural")
        };
        assert_eq!(apportion(weights, *count), mix.to_vec(), "{name}");
    }
}

#[test]
fn fifty_object_piles_of_every_category_settle_on_the_table() {
    for cat in Category::ALL {
        let scene = Scene::load(common::scene(&format!("high-clutter-{}", cat.name())))
            .unwrap()
            .with_seed(1);
        let (pile, _) = build_from_scene(&scene).unwrap();
        assert!(pile.settled, "{cat:?}: not settled after {} steps", pile.settle_steps);
        assert!(
            pile.fell_off.len() <= 2,
            "{cat:?}: {} of 50 fell off",
            pile.fell_off.len()
        );
        assert_eq!(pile.objects.len() + pile.fell_off.len(), 50);
        for o in &pile.objects {
            let t = pile.world.pose(&o.bodies[0]).translation.vector;
            assert!(
                t.x.abs() < 0.6 && t.y.abs() < 0.4,
                "{}: off the table at {t:?}",
                o.model.name
            );
            assert!(t.z > 0.0 && t.z < 0.4, "{}: at height {}", o.model.name, t.z);
        }
    }
}

#[test]
fn a_pile_that_hits_the_step_cap_is_reported_unsettled() {
    let mut scene = Scene::load(common::scene("mid-clutter")).unwrap();
    scene.spec.physics.max_settle_steps = 20;
    let (pile, _) = build_from_scene(&scene).unwrap();
    assert!(!pile.settled);
    assert_eq!(pile.settle_steps, 20);
}

#[test]
fn the_same_seed_gives_the_same_pile_and_another_seed_another() {
    let scene = Scene::load(common::scene("high-clutter-snacks"))
        .unwrap()
        .with_object_count(15)
        .unwrap();
    let report = |s: &Scene| {
        let (pile, source) = build_from_scene(s).unwrap();
        PileReport::new(&pile, &s.name, s.spec.seed, source)
    };
    let a = report(&scene.clone().with_seed(4));
    assert_eq!(a, report(&scene.clone().with_seed(4)));
    assert_ne!(a.objects, report(&scene.with_seed(5)).objects);
}
