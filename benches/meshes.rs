//! Importing a folder of meshes and building a pile of 50 of its objects, as `pmsgp pile
//! --mesh-dir assets/objects --objects 50` does: with an empty store of decompositions (cold:
//! every drawn non-convex mesh goes through VHACD, on every core), with a full one (warm), and
//! the pile build alone for comparison. The objects are the 32 URDFs of assets/objects
//! (scripts/make-objects.py). The side-by-side with PyBullet on the same files is
//! scripts/bench-pybullet.py.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use pmsgp::catalog::source_for;
use pmsgp::catalog::store::MeshStore;
use pmsgp::scene::Scene;

const OBJECTS: u32 = 50;

fn scene() -> Scene {
    let mut scene = Scene::load("scenes/high-clutter-household.toml")
        .expect("committed scene loads")
        .with_mesh_dir("assets/objects".into());
    scene.spec.objects.count = OBJECTS;
    scene
}

fn load_and_build(scene: &Scene, store: &MeshStore) {
    let source = source_for(scene, store).expect("assets/objects loads");
    let objects = source.objects(OBJECTS, scene.spec.seed).expect("objects");
    pmsgp::pile::build(scene, objects);
}

fn meshes(c: &mut Criterion) {
    let scene = scene();
    let mut group = c.benchmark_group("mesh_pile_50");
    group.sample_size(10);
    group.bench_function("cold", |b| {
        b.iter_batched(
            || tempfile::tempdir().expect("a temporary store"),
            |dir| load_and_build(&scene, &MeshStore::at(dir.path())),
            BatchSize::PerIteration,
        )
    });
    let warm = tempfile::tempdir().expect("a temporary store");
    let store = MeshStore::at(warm.path());
    load_and_build(&scene, &store);
    group.bench_function("warm", |b| b.iter(|| load_and_build(&scene, &store)));
    let source = source_for(&scene, &store).expect("assets/objects loads");
    group.bench_function("build_only", |b| {
        b.iter_batched(
            || source.objects(OBJECTS, scene.spec.seed).expect("objects"),
            |objects| pmsgp::pile::build(&scene, objects),
            BatchSize::LargeInput,
        )
    });
    group.finish();
}

criterion_group!(benches, meshes);
criterion_main!(benches);
