//! The learned back-ends through ONNX Runtime, on the small models `scripts/setup.sh` makes with
//! the real models' signatures (no SAM or GR-ConvNet weights can be downloaded here).

mod common;
use common::*;
use pmsgp::detect::{candidates, detector_by_name, DetectorInput};
use pmsgp::onnx::ModelFiles;
use pmsgp::scene::GripperSpec;
use pmsgp::segment::{segmenter_by_name, SegmentInput};

fn sam_files() -> ModelFiles {
    ModelFiles {
        sam_encoder: Some(onnx_model("sam-tiny-encoder.onnx")),
        sam_decoder: Some(onnx_model("sam-tiny-decoder.onnx")),
        detector_model: None,
    }
}

#[test]
fn sam_onnx_segments_the_prompted_square_of_a_non_square_view() {
    // 640 x 480, grey, with a red square at x 200..360, y 100..260.
    let (w, h) = (640u32, 480u32);
    let inside = |x: u32, y: u32| (200..360).contains(&x) && (100..260).contains(&y);
    let rgb: Vec<[u8; 3]> = (0..w * h)
        .map(|k| {
            if inside(k % w, k / w) {
                [220, 30, 30]
            } else {
                [120, 120, 120]
            }
        })
        .collect();
    let depth = vec![0.5; (w * h) as usize];
    let img = SegmentInput {
        width: w,
        height: h,
        rgb: &rgb,
        depth: &depth,
        ids: None,
    };
    let mut sam = segmenter_by_name("sam-onnx", &sam_files()).unwrap();
    assert_eq!(sam.name(), "sam-onnx");
    let mask = sam.segment(&img, &[(280, 180)]).unwrap();
    let (mut both, mut either) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let (m, t) = (mask.get(x as i64, y as i64), inside(x, y));
            both += (m && t) as u32;
            either += (m || t) as u32;
        }
    }
    let iou = both as f32 / either as f32;
    // The tiny decoder works on 16 x 16 cells of the 1024 frame (10 px here): edges are coarse.
    assert!(iou > 0.85, "IoU {iou}");
    // A prompt on the background gives the background, not the square.
    let bg = sam.segment(&img, &[(20, 20)]).unwrap();
    assert!(bg.get(600, 400) && !bg.get(280, 180));
    // Several positive points are one prompt: their union.
    let union = sam.segment(&img, &[(280, 180), (20, 20)]).unwrap();
    assert!(union.get(280, 180) && union.get(600, 400));
}

#[test]
fn grconvnet_onnx_decodes_quality_angle_and_width_from_the_model_outputs() {
    let files = ModelFiles {
        detector_model: Some(onnx_model("grconvnet-tiny.onnx")),
        ..Default::default()
    };
    let mut det = detector_by_name("grconvnet-onnx", &files).unwrap();
    // A 40 x 40 px box top 3 cm above the table; the box is dark, the table white, so a model
    // that read RGB as depth would find nothing on it.
    let n = 224u32;
    let on_box = |x: u32, y: u32| (90..130).contains(&x) && (60..100).contains(&y);
    let depth: Vec<f32> = (0..n * n)
        .map(|k| if on_box(k % n, k / n) { 0.47 } else { 0.5 })
        .collect();
    let rgb: Vec<[u8; 3]> = (0..n * n)
        .map(|k| if on_box(k % n, k / n) { [20; 3] } else { [255; 3] })
        .collect();
    let gripper = GripperSpec::default();
    let input = DetectorInput {
        size: n,
        rgb: &rgb,
        depth: &depth,
        fx: 600.0,
        gripper: &gripper,
        focus: None,
    };
    let maps = det.detect(&input).unwrap();
    let cands = candidates(&maps, &det.peak_spec());
    assert!(!cands.is_empty());
    for g in &cands {
        assert!(
            on_box(g.x as u32, g.y as u32),
            "candidate off the box at ({}, {})",
            g.x,
            g.y
        );
        // The model says 30 degrees counter-clockwise (GR-ConvNet's sense): -30 in ours.
        assert!(
            (g.theta + 30f32.to_radians()).abs() < 1e-3,
            "theta {}",
            g.theta.to_degrees()
        );
        assert!((g.w - 45.0).abs() < 0.01, "width {}", g.w);
    }
    assert_eq!(det.model_files(), vec![onnx_model("grconvnet-tiny.onnx")]);
}

#[test]
fn a_batch_of_crops_gives_each_crop_the_maps_it_gets_alone() {
    let files = ModelFiles {
        detector_model: Some(onnx_model("grconvnet-tiny.onnx")),
        ..Default::default()
    };
    let mut det = detector_by_name("grconvnet-onnx", &files).unwrap();
    let n = 224u32;
    // Two crops with a raised box in different places: a batch that mixed up or repeated its
    // images would give one crop the other's quality map.
    let crop = |x0: u32| -> (Vec<f32>, Vec<[u8; 3]>) {
        let on = |k: u32| (x0..x0 + 40).contains(&(k % n)) && (60..100).contains(&(k / n));
        (
            (0..n * n).map(|k| if on(k) { 0.47 } else { 0.5 }).collect(),
            (0..n * n).map(|k| if on(k) { [20; 3] } else { [255; 3] }).collect(),
        )
    };
    let (a, b) = (crop(20), crop(150));
    static GRIPPER: std::sync::LazyLock<GripperSpec> = std::sync::LazyLock::new(GripperSpec::default);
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
    let batch = det.detect_batch(&[input(&a), input(&b)]).unwrap();
    // A detector of its own for the crops alone: `det` remembers what it ran on and would serve
    // them from its memo.
    let mut fresh = detector_by_name("grconvnet-onnx", &files).unwrap();
    let alone = [fresh.detect(&input(&a)).unwrap(), fresh.detect(&input(&b)).unwrap()];
    assert_eq!(batch.len(), 2);
    assert_ne!(alone[0].quality, alone[1].quality);
    for (got, want) in batch.iter().zip(&alone) {
        assert_eq!(got, want);
    }
}

#[test]
fn a_model_with_the_wrong_input_shape_is_rejected_naming_the_file_and_the_shape() {
    let files = ModelFiles {
        detector_model: Some(onnx_model("grconvnet-wrong-input.onnx")),
        ..Default::default()
    };
    let e = detector_by_name("grconvnet-onnx", &files).err().unwrap();
    let msg = e.to_string();
    assert!(e.is_input_error());
    assert!(
        msg.contains("grconvnet-wrong-input.onnx") && msg.contains("[1, 4, 224, 224]"),
        "{msg}"
    );
    // A GR-ConvNet model is not a SAM encoder either.
    let files = ModelFiles {
        sam_encoder: Some(onnx_model("grconvnet-tiny.onnx")),
        sam_decoder: Some(onnx_model("sam-tiny-decoder.onnx")),
        detector_model: None,
    };
    let msg = segmenter_by_name("sam-onnx", &files).err().unwrap().to_string();
    assert!(msg.contains("grconvnet-tiny.onnx") && msg.contains("1024"), "{msg}");
    // Nor is an encoder a decoder.
    let files = ModelFiles {
        sam_decoder: Some(onnx_model("sam-tiny-encoder.onnx")),
        ..sam_files()
    };
    let msg = segmenter_by_name("sam-onnx", &files).err().unwrap().to_string();
    assert!(
        msg.contains("sam-tiny-encoder.onnx") && msg.contains("point_coords"),
        "{msg}"
    );
}

#[test]
fn a_corrupt_or_missing_model_file_is_an_input_error_naming_it() {
    let d = tempfile::tempdir().unwrap();
    let bad = d.path().join("broken.onnx");
    std::fs::write(&bad, b"this is not a protobuf").unwrap();
    for file in [bad, d.path().join("absent.onnx")] {
        let files = ModelFiles {
            detector_model: Some(file.clone()),
            ..Default::default()
        };
        let e = detector_by_name("grconvnet-onnx", &files).err().unwrap();
        assert!(e.is_input_error());
        let msg = e.to_string();
        assert!(msg.contains(file.to_str().unwrap()) && !msg.contains('\n'), "{msg}");
        // The library names the value, not a command-line flag (the CLI rewrites it).
        assert!(msg.contains("`detector_model=`") && !msg.contains("--"), "{msg}");
    }
}

#[test]
fn a_model_is_loaded_once_per_concurrent_use_and_lent_again_to_later_trials() {
    // Each trial's policy borrows its sessions and gives them back when dropped: two policies at
    // once hold two sessions, and the ones after them reuse those instead of loading the file.
    let file = onnx_model("grconvnet-tiny.onnx");
    let copy = tempfile::tempdir().unwrap();
    let file = {
        // A file of this test's own, so no other test's sessions are counted.
        let f = copy.path().join("pooled.onnx");
        std::fs::copy(&file, &f).unwrap();
        f
    };
    let files = ModelFiles {
        detector_model: Some(file.clone()),
        ..Default::default()
    };
    assert_eq!(pmsgp::onnx::idle_sessions(&file), 0);
    let (a, b) = (
        detector_by_name("grconvnet-onnx", &files).unwrap(),
        detector_by_name("grconvnet-onnx", &files).unwrap(),
    );
    assert_eq!(pmsgp::onnx::idle_sessions(&file), 0, "both lent");
    drop((a, b));
    assert_eq!(pmsgp::onnx::idle_sessions(&file), 2);
    for _ in 0..3 {
        let c = detector_by_name("grconvnet-onnx", &files).unwrap();
        assert_eq!(pmsgp::onnx::idle_sessions(&file), 1, "one reused, none loaded");
        drop(c);
    }
    assert_eq!(pmsgp::onnx::idle_sessions(&file), 2);
}

#[test]
fn a_crop_whose_pixels_did_not_change_is_served_its_maps_without_another_forward() {
    let mut det = pmsgp::detect::grconvnet::GrConvNetOnnx::load(&onnx_model("grconvnet-tiny.onnx")).unwrap();
    let n = 224u32;
    let gripper = GripperSpec::default();
    let depth: Vec<f32> = (0..n * n)
        .map(|k| if (60..100).contains(&(k / n)) { 0.47 } else { 0.5 })
        .collect();
    let rgb: Vec<[u8; 3]> = (0..n * n)
        .map(|k| {
            if (60..100).contains(&(k / n)) {
                [20; 3]
            } else {
                [255; 3]
            }
        })
        .collect();
    let mut moved = depth.clone();
    moved[5 * n as usize + 7] += 1e-4;
    fn input<'a>(depth: &'a [f32], rgb: &'a [[u8; 3]], gripper: &'a GripperSpec) -> DetectorInput<'a> {
        DetectorInput {
            size: 224,
            rgb,
            depth,
            fx: 600.0,
            gripper,
            focus: None,
        }
    }
    let gripper = &gripper;
    use pmsgp::detect::GraspDetector as _;
    let (depth, rgb, moved) = (&depth[..], &rgb[..], &moved[..]);
    let first = det.detect(&input(depth, rgb, gripper)).unwrap();
    assert_eq!(det.forwards(), 1);
    let again = det.detect(&input(depth, rgb, gripper)).unwrap();
    assert_eq!(det.forwards(), 1, "the same pixels ran the network again");
    assert_eq!(again, first);
    // One depth value a tenth of a millimetre off is another input: it runs, and its maps are
    // what a detector that never saw the first crop computes.
    let other = det.detect(&input(moved, rgb, gripper)).unwrap();
    assert_eq!(det.forwards(), 2);
    let mut fresh = pmsgp::detect::grconvnet::GrConvNetOnnx::load(&onnx_model("grconvnet-tiny.onnx")).unwrap();
    assert_eq!(other, fresh.detect(&input(moved, rgb, gripper)).unwrap());
    // In a batch, the remembered crop is served and only the new one runs.
    let batch = det
        .detect_batch(&[input(depth, rgb, gripper), input(moved, rgb, gripper)])
        .unwrap();
    assert_eq!(det.forwards(), 2);
    assert_eq!(batch, vec![first, other]);
}
