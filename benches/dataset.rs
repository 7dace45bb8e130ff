//! `pmsgp dataset`'s cost per image (one core's worth: the command runs images in parallel):
//! - `lone_image_32_candidates`: a lone household object, settled, viewed, and 32 candidates
//!   executed (Cornell-like).
//! - `pile_image_default`: a 20-object mid-clutter pile (OCID-like), labelled as a dataset is
//!   by default (8 candidates on each of the objects that cover 90 % of the view).
//!
//! Images per second on N cores is about N / the median. CPU renderer, so the figure does not
//! depend on a GPU.

use criterion::{criterion_group, criterion_main, Criterion};
use pmsgp::dataset::{make, scene_for, DatasetSpec, ImagePlan, Setting};
use pmsgp::render::cpu::CpuRenderer;
use pmsgp::scene::Scene;

fn images(c: &mut Criterion) {
    let lone = DatasetSpec {
        candidates: 32,
        ..DatasetSpec::default()
    };
    let pile = DatasetSpec::default();
    let scene = Scene::load("scenes/mid-clutter.toml").expect("committed scene loads");
    let plans = ImagePlan::all(0, 1, 64, 0, &pile);
    let mut group = c.benchmark_group("dataset");
    group.sample_size(10);
    for (name, setting, spec) in [
        ("lone_image_32_candidates", Setting::Lone, &lone),
        ("pile_image_default", Setting::Pile, &pile),
    ] {
        // A handful of real plans of that setting, taken in turn, so the figure is an average
        // over views and objects rather than one lucky image.
        let chosen: Vec<&ImagePlan> = plans.iter().filter(|p| p.setting == setting).take(4).collect();
        let mut k = 0;
        let mut renderer = CpuRenderer::new();
        let source = pmsgp::catalog::source_for(&scene, &pmsgp::catalog::store::MeshStore::disabled())
            .expect("the scene's objects");
        group.bench_function(name, |b| {
            b.iter(|| {
                let plan = chosen[k % chosen.len()];
                k += 1;
                let s = scene_for(&scene, plan, None).expect("scene resolves");
                make(&s, source.as_ref(), plan, spec, &mut renderer).expect("image made")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, images);
criterion_main!(benches);
