//! The Table I networks' inference through ONNX Runtime, as the harness runs them: one session per
//! trial unit on `pmsgp::onnx::INTRA_THREADS` intra-op thread, graph optimisation
//! `pmsgp::onnx::OPTIMIZATION`, so two trial units keep the 2 cores busy.
//!
//! - `detect/<network>/1`: one 224 x 224 crop (input tensor, forward, decoding).
//! - `detect/<network>/5`: MGA's five rotated fallback views as one batch.
//! - `detect/<network>/5x1`: the same five views one after another, what the fallback costs
//!   when it needs all five without batching.
//!
//! The models are `assets/models/<network>.onnx`, or those in `PMSGP_BENCH_MODELS` (a folder);
//! a missing one is skipped with a note. Weights do not change the cost, so untrained exports
//! (`python -m pmsgp_train.export` of a fresh network) measure the same.

use criterion::{criterion_group, criterion_main, Criterion};
use pmsgp::detect::DetectorInput;
use pmsgp::onnx::ModelFiles;
use pmsgp::scene::GripperSpec;
use std::path::PathBuf;
use std::sync::LazyLock;

const NETWORKS: [&str; 5] = ["ggcnn", "ggcnn2", "grconvnet", "se-resunet", "fcgnet"];

fn crop(k: u32) -> (Vec<f32>, Vec<[u8; 3]>) {
    let n = 224u32;
    let depth = (0..n * n)
        .map(|p| 0.45 + 0.05 * (((p + 31 * k) % 97) as f32 / 97.0))
        .collect();
    let rgb = (0..n * n)
        .map(|p| [((p + k) % 251) as u8, (p % 13) as u8 * 19, 128])
        .collect();
    (depth, rgb)
}

/// The jaws the crops are detected for: the scene default's.
static GRIPPER: LazyLock<GripperSpec> = LazyLock::new(GripperSpec::default);

fn input((depth, rgb): &(Vec<f32>, Vec<[u8; 3]>)) -> DetectorInput<'_> {
    DetectorInput {
        size: 224,
        rgb,
        depth,
        fx: 600.0,
        gripper: &GRIPPER,
        focus: None,
    }
}

fn detectors(c: &mut Criterion) {
    let folder = std::env::var_os("PMSGP_BENCH_MODELS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("assets/models"));
    eprintln!(
        "detect: models from {}, {} intra-op thread, {}",
        folder.display(),
        pmsgp::onnx::INTRA_THREADS,
        pmsgp::onnx::OPTIMIZATION
    );
    let crops: Vec<_> = (0..5).map(crop).collect();
    let inputs: Vec<DetectorInput> = crops.iter().map(input).collect();
    let mut group = c.benchmark_group("detect");
    group.sample_size(10);
    for name in NETWORKS {
        let file = folder.join(format!("{name}.onnx"));
        let files = ModelFiles {
            detector_model: Some(file.clone()),
            ..Default::default()
        };
        let mut det =
            match pmsgp::detect::grconvnet::GrConvNetOnnx::load(files.detector_model.as_deref().expect("a model file"))
                // The same crop every iteration: without the memo each one runs the network.
                .map(|d| Box::new(d.with_memo(0)) as Box<dyn pmsgp::detect::GraspDetector>)
            {
                Ok(d) => d,
                Err(e) => {
                    eprintln!("detect/{name} skipped: {e}");
                    continue;
                }
            };
        group.bench_function(format!("{name}/1"), |b| {
            b.iter(|| det.detect(&inputs[0]).expect("runs"))
        });
        group.bench_function(format!("{name}/5"), |b| {
            b.iter(|| det.detect_batch(&inputs).expect("runs"))
        });
        group.bench_function(format!("{name}/5x1"), |b| {
            b.iter(|| inputs.iter().map(|i| det.detect(i).expect("runs")).collect::<Vec<_>>())
        });
    }
    group.finish();
}

criterion_group!(benches, detectors);
criterion_main!(benches);
