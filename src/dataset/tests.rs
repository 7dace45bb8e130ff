use super::label::{candidate, label};
use super::views::{Pose, Shot};
use super::*;
use crate::execution::Workspace;
use crate::render::cpu::CpuRenderer;
use crate::trial::test_piles::{default_scene, pile_of_boxes, BoxAt};

fn plans(n: u32, mesh: u32) -> Vec<ImagePlan> {
    ImagePlan::all(3, 2, n, mesh, &DatasetSpec::default())
}

#[test]
fn plans_depend_only_on_seed_and_index() {
    let a = plans(50, 5);
    assert_eq!(a, plans(50, 5));
    // A longer dataset starts with the same images: an image is decided by its own index.
    assert_eq!(
        &plans(80, 0)[..50],
        &ImagePlan::all(3, 2, 50, 0, &DatasetSpec::default())[..]
    );
    assert_ne!(a, ImagePlan::all(4, 2, 50, 5, &DatasetSpec::default()));
    assert!(a.iter().all(|p| p.scene == p.index as usize % 2));
}

#[test]
fn the_split_is_a_tenth_by_scene_seed_and_imported_objects_stand_apart() {
    let all = plans(2000, 100);
    let test = all.iter().filter(|p| p.split == Split::Test).count();
    assert!((150..=250).contains(&test), "{test} test images of 2000");
    assert!(all
        .iter()
        .all(|p| (p.split == Split::Test) == (!p.imported && p.seed % 10 == 0)));
    assert!(all.iter().filter(|p| p.imported).all(|p| p.split == Split::Objects));
    assert_eq!(all.iter().filter(|p| p.imported).count(), 100);
    let lone = all.iter().filter(|p| p.setting == Setting::Lone).count();
    let aligned = all.iter().filter(|p| p.view == ViewKind::Aligned).count();
    assert!(
        (900..=1200).contains(&lone) && (900..=1200).contains(&aligned),
        "{lone} lone, {aligned} aligned"
    );
}

/// A lone 8 x 4 x 3 cm box seen from above it, as PMSGP's block.
fn lone_box_shot(yaw: f32) -> (crate::scene::Scene, crate::pile::Pile, Shot) {
    let scene = default_scene();
    let pile = pile_of_boxes(&scene, &[BoxAt::small(0.02, -0.01, yaw)]);
    let mut r = CpuRenderer::new();
    r.prepare(&SceneGeometry::of_pile(&pile, &scene.spec.table)).unwrap();
    let pose = Pose::aligned(&scene, Point3::new(0.02, -0.01, 0.40), 0.3, 1);
    let shot = Shot::take(&mut r, &SceneGeometry::poses(&pile), &scene, pose, 224).unwrap();
    (scene, pile, shot)
}

#[test]
fn an_aligned_view_keeps_its_object_and_paints_the_rest_white() {
    let (_, _, shot) = lone_box_shot(0.4);
    assert_eq!(shot.rgb.len(), 224 * 224);
    let on: Vec<usize> = (0..shot.ids.len()).filter(|&k| shot.ids[k] == 1).collect();
    assert!(on.len() > 2000, "the box covers {} pixels", on.len());
    let off = (0..shot.ids.len()).find(|&k| shot.ids[k] == 0).unwrap();
    assert_eq!(shot.rgb[off], [255, 255, 255]);
    assert_ne!(shot.rgb[on[on.len() / 2]], [255, 255, 255]);
    // The box's top is 3 cm above the table, 0.37 m from the camera.
    let centre = on[on.len() / 2];
    assert!(
        (shot.perfect_depth[centre] - 0.37).abs() < 0.005,
        "{}",
        shot.perfect_depth[centre]
    );
    assert!(shot.stereo_depth[centre] > 0.0);
}

#[test]
fn candidates_lie_across_their_object() {
    let (_, _, shot) = lone_box_shot(0.4);
    let mut rng = rng_for(1, Stream::DatasetLabel, 0);
    let mut n = 0;
    for _ in 0..40 {
        let Some(g) = candidate(&shot, 1, 0.03, &mut rng) else {
            continue;
        };
        n += 1;
        let metres = g.w * shot.depth_at(g.x, g.y) / shot.fx();
        // No chord of an 8 x 4 cm face is longer than its diagonal.
        assert!(metres <= 0.092, "opening {metres} m");
        let id = |x: f32, y: f32| shot.ids[y as usize * 224 + x as usize];
        assert_eq!(id(g.x, g.y), 1, "the centre is on the box");
        // The opening is the box's extent along the line: half a pixel past either end the
        // line is off the box, and the centre is halfway.
        let (c, s) = (g.theta.cos(), g.theta.sin());
        for side in [-1.0f32, 1.0] {
            let outer = g.w / 2.0 + 0.5;
            assert_eq!(id(g.x + side * outer * c, g.y + side * outer * s), 0, "{g:?}");
        }
    }
    assert!(n >= 35, "{n} of 40 candidates drawn");
    assert!(
        candidate(&shot, 9, 0.03, &mut rng).is_none(),
        "no candidate on an object not in view"
    );
}

#[test]
fn labels_lift_a_lone_box_and_leave_the_pile_as_it_was() {
    let (scene, pile, shot) = lone_box_shot(0.4);
    let before = pile.world.object_heights();
    let mut rng = rng_for(1, Stream::DatasetLabel, 1);
    let labels = label(
        &pile,
        &shot,
        &[1],
        12,
        &scene.spec.gripper,
        &Workspace::of(&scene.spec),
        &mut rng,
    );
    // Lines along the box's 8 cm length or its diagonal, under the 3 cm pads, need more than the
    // 8.4 cm stroke and are drawn again, at most eight times.
    assert!((10..=12).contains(&labels.tried), "{} tried", labels.tried);
    assert_eq!(labels.faults, 0);
    assert!(
        labels.positives.len() >= 3,
        "{} of 12 lifted a lone box",
        labels.positives.len()
    );
    assert_eq!(pile.world.object_heights(), before);
    let jaw = scene.spec.gripper.pad_width * shot.fx() / 0.37;
    assert!(
        labels.positives.iter().all(|g| (g.h - jaw).abs() < 0.1 * jaw),
        "jaw size is the pad width in pixels"
    );
}

#[test]
fn a_lone_image_is_made_end_to_end() {
    let scene = default_scene();
    let plan = ImagePlan {
        index: 0,
        scene: 0,
        setting: Setting::Lone,
        view: ViewKind::Home,
        seed: 11,
        split: Split::Train,
        imported: false,
    };
    let scene = scene_for(&scene, &plan, None).unwrap();
    assert_eq!(scene.spec.seed, 11);
    let spec = DatasetSpec {
        candidates: 6,
        ..DatasetSpec::default()
    };
    let source = crate::catalog::source_for(&scene, &crate::catalog::store::MeshStore::disabled()).unwrap();
    let image = make(&scene, source.as_ref(), &plan, &spec, &mut CpuRenderer::new()).unwrap();
    assert_eq!(image.objects, 1);
    assert_eq!(image.labelled.len(), 1, "the lone object is seen and labelled");
    // Directions across the object that need more than the stroke under the pads are given
    // up after a few draws; the rest are executed.
    assert!((1..=6).contains(&image.labels.tried), "{} tried", image.labels.tried);
    assert_eq!(image.shot.pose.kind, ViewKind::Home);
    assert_eq!(image.shot.size, 224);
}

/// The width convention end to end: labels made as a dataset makes them, on aligned views (the
/// block PMSGP's MSP sees), pass MGA's mask and depth tests with their object's true mask as
/// M_r, on the sensor's depth, as a detector that learned them exactly would be tested.
#[test]
fn labels_on_aligned_views_pass_mga() {
    use crate::msp::{depth_test, mask_test, MspSpec};
    use crate::segment::Mask;
    let scene = Scene::load("scenes/mid-clutter.toml").unwrap();
    let source = crate::catalog::source_for(&scene, &crate::catalog::store::MeshStore::disabled()).unwrap();
    let spec = DatasetSpec::default();
    let (mut positives, mut pass) = (0, 0);
    for index in 0..10u32 {
        let plan = ImagePlan {
            index,
            scene: 0,
            setting: if index % 3 == 2 { Setting::Pile } else { Setting::Lone },
            view: ViewKind::Aligned,
            seed: 40 + index as u64,
            split: Split::Train,
            imported: false,
        };
        let s = scene_for(&scene, &plan, None).unwrap();
        let image = make(&s, source.as_ref(), &plan, &spec, &mut CpuRenderer::new()).unwrap();
        if image.shot.pose.kind != ViewKind::Aligned {
            continue;
        }
        let n = image.shot.size;
        let target = image.labelled[0];
        let mask = Mask::from_fn(n, n, |x, y| image.shot.ids[(y * n + x) as usize] == target);
        for g in &image.labels.positives {
            positives += 1;
            if mask_test(g, &mask) && depth_test(g, &image.shot.stereo_depth, n, &MspSpec::default()) {
                pass += 1;
            }
        }
    }
    assert!(positives >= 20, "{positives} positives");
    assert!(pass * 10 >= positives * 9, "{pass} of {positives} positives pass MGA");
}

#[test]
fn a_mesh_folder_to_train_on_splits_by_scene_seed_and_changes_nothing_else() {
    let spec = DatasetSpec::default();
    let objects = ImagePlan::all(3, 2, 200, 300, &spec);
    let train = ImagePlan::all_in(3, 2, 200, 300, MeshSplit::Train, &spec);
    assert!(train.iter().all(|p| p.split != Split::Objects));
    assert!(train.iter().all(|p| (p.split == Split::Test) == (p.seed % 10 == 0)));
    let test = train.iter().filter(|p| p.imported && p.split == Split::Test).count();
    assert!((10..=55).contains(&test), "{test} test images of 300 imported");
    for (a, b) in objects.iter().zip(&train) {
        assert_eq!(
            (a.index, a.scene, a.setting, a.view, a.seed, a.imported),
            (b.index, b.scene, b.setting, b.view, b.seed, b.imported)
        );
        if !a.imported {
            assert_eq!(a.split, b.split);
        }
    }
}
