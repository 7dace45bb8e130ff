//! Settling a pile of 20, 50 and 100 objects: the first cost of every trial.
//!
//! Each iteration generates the objects (outside the timed part) and times pouring plus
//! settling, the whole of `pile::build`. Scenes are the committed ones at their defaults.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use pmsgp::catalog::source_for;
use pmsgp::scene::Scene;

fn settle(c: &mut Criterion) {
    let mut group = c.benchmark_group("pile_settle");
    group.sample_size(10);
    for (label, scene, count) in [
        ("20_mid_clutter", "scenes/mid-clutter.toml", 20),
        ("50_household", "scenes/high-clutter-household.toml", 50),
        ("100_household", "scenes/extreme-clutter-household.toml", 100),
        ("100_snacks", "scenes/extreme-clutter-snacks.toml", 100),
    ] {
        let scene = Scene::load(scene).expect("committed scene loads");
        assert_eq!(scene.spec.objects.count, count);
        let source = source_for(&scene, &pmsgp::catalog::store::MeshStore::disabled()).expect("object source");
        group.bench_function(label, |b| {
            b.iter_batched(
                || source.objects(count, scene.spec.seed).expect("objects"),
                |objects| pmsgp::pile::build(&scene, objects),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, settle);
criterion_main!(benches);
