//! `pmsgp`: the paper's policy, and its ablations by name.
//!
//! One plan is the paper's sequence (DESIGN.md "PSP", "GD", "MSP"):
//! 1. TVA ([`super::tva`]) to V''' (the topmost point under the image centre), a 512 px square
//!    around the central 224 block;
//! 2. segmentation of V''' prompted at its centre, M_f;
//! 3. CPS: contour prompts, a second segmentation M_s, and M_r = M_s union the depth mask;
//! 4. grasp detection on the block with the RGB outside M_r painted white;
//! 5. MSP on V''' (where the fingers land, which may lie beyond the block): GAC on every
//!    candidate, MGA's mask and depth tests, g* nearest the camera, OGR.
//!
//! Ablations (each a [`super::REGISTRY`] entry with its stages): `pmsgp-no-tva` (no camera moves; the prompt is the best-quality pixel of the
//! detector on the home view's crops (the baselines'), and the block is the home image's
//! 224 around it), `pmsgp-no-cps` (M_r = M_f), `pmsgp-no-msp` (the best-quality
//! candidate, no GAC, MGA or OGR), `pmsgp-no-gac`, `pmsgp-no-ogr`.

use super::baselines::{best_of, detect_all, CropSpec, HomeCrop};
use super::debug::{render as render_trace, PlanTrace};
use super::tva::{align, TvaSpec};
use super::{Observation, Policy, View};
use crate::camera::Region;
use crate::detect::{candidates, DetectorInput, GraspDetector};
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;
use crate::msp::{depth_test, gac_all, mask_test, ogr, select, MspSpec};
use crate::segment::cps::{prompts, refine, CpsSpec};
use crate::segment::{Mask, SegmentInput, Segmenter};

/// Which stages run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Stages {
    pub tva: bool,
    pub cps: bool,
    pub msp: bool,
    pub gac: bool,
    pub ogr: bool,
}

impl Stages {
    pub const ALL: Stages = Stages {
        tva: true,
        cps: true,
        msp: true,
        gac: true,
        ogr: true,
    };
}

pub struct PmsgpPolicy {
    pub name: &'static str,
    pub stages: Stages,
    pub tva: TvaSpec,
    pub cps: CpsSpec,
    pub msp: MspSpec,
    pub segmenter: Box<dyn Segmenter>,
    pub detector: Box<dyn GraspDetector>,
    /// What the last plan saw, when debugging.
    trace: Option<PlanTrace>,
    debug: bool,
}

impl PmsgpPolicy {
    pub fn new(
        name: &'static str,
        stages: Stages,
        segmenter: Box<dyn Segmenter>,
        detector: Box<dyn GraspDetector>,
    ) -> Self {
        PmsgpPolicy {
            name,
            stages,
            tva: TvaSpec::default(),
            cps: CpsSpec::default(),
            msp: MspSpec::default(),
            segmenter,
            detector,
            trace: None,
            debug: false,
        }
    }

    /// Plans on V''' as `view` (the context square) with the prompt `centre` (view pixels) for
    /// `gripper`: segmentation, MGA and OGR on the whole view, where the fingers land; the
    /// detector on `block` (image pixels, inside the view), the input its networks take. The
    /// grasp is in view pixels.
    fn plan_view(
        &mut self,
        view: &View,
        block: Region,
        ids: Option<&[u32]>,
        centre: (u32, u32),
        gripper: &GripperSpec,
    ) -> Result<Option<ImageGrasp>> {
        let (w, h) = (view.region.width, view.region.height);
        let inner = Inner::of(view, block)?;
        let input = SegmentInput {
            width: w,
            height: h,
            rgb: &view.rgb,
            depth: &view.depth,
            ids,
        };
        let first = self.segmenter.segment(&input, &[centre])?;
        let mut prompted = vec![centre];
        let refined = if self.stages.cps {
            prompted = prompts(&first, centre);
            let second = self.segmenter.segment(&input, &prompted)?;
            refine(&second, &view.depth, centre, &self.cps)
        } else {
            first.clone()
        };
        if self.debug {
            self.trace = Some(PlanTrace {
                size: w,
                rgb: view.rgb.clone(),
                block: Some((inner.x, inner.y, inner.n)),
                first: Some(first),
                refined: Some(refined.clone()),
                prompts: prompted,
                ..PlanTrace::default()
            });
        }
        if refined.count() == 0 {
            return Ok(None);
        }
        // Only the detector's block is painted: nothing else of V''' reaches a network.
        let painted: Vec<[u8; 3]> = inner
            .crop(&view.rgb, w)
            .into_iter()
            .zip(inner.crop(&refined.data, w))
            .map(|(c, inside)| if inside { c } else { [255, 255, 255] })
            .collect();
        // MGA keeps only grasps centred in M_r, so the detector need not look elsewhere; the
        // margin keeps the quality smoothing at M_r's border as if it had.
        let focus = focus_of(&refined);
        let block_view = BlockInput {
            rgb: painted,
            depth: inner.crop(&view.depth, w),
            focus: inner.crop(&focus.data, w),
        };
        let maps = self
            .detector
            .detect(&block_view.input(inner.n, view.camera.intrinsics.fx, gripper))?;
        let found: Vec<ImageGrasp> = candidates(&maps, &self.detector.peak_spec())
            .iter()
            .map(|g| inner.out(g))
            .collect();
        if !self.stages.msp {
            let best = found.first().copied();
            self.record(|t| {
                t.candidates = found.clone();
                t.chosen = best;
            });
            return Ok(best);
        }
        let turned: Vec<ImageGrasp> = if self.stages.gac {
            gac_all(&found, &refined, &self.msp)
        } else {
            found
        };
        if self.debug {
            let masked: Vec<ImageGrasp> = turned.iter().filter(|g| mask_test(g, &refined)).copied().collect();
            let deep: Vec<ImageGrasp> = masked
                .iter()
                .filter(|g| depth_test(g, &view.depth, w, &self.msp))
                .copied()
                .collect();
            self.record(|t| {
                t.candidates = turned.clone();
                t.mask_survivors = masked;
                t.depth_survivors = deep;
            });
        }
        let best = match select(&turned, &refined, &view.depth, &self.msp) {
            Some(g) => Some(g),
            None => self.rotated_views(view, &inner, &block_view, &refined, gripper)?,
        };
        let Some(best) = best else { return Ok(None) };
        let best = if self.stages.ogr {
            self.regrasp(&best, &refined, view)
        } else {
            best
        };
        self.record(|t| t.chosen = Some(best));
        Ok(Some(best))
    }

    fn record(&mut self, f: impl FnOnce(&mut PlanTrace)) {
        if let Some(t) = self.trace.as_mut() {
            f(t);
        }
    }

    /// MGA's fallback: detect again on the block turned by each of the fallback angles (a lower
    /// peak threshold), map the candidates back (eq. 8) into the view, and select among them
    /// on the view's mask and depth.
    fn rotated_views(
        &mut self,
        view: &View,
        inner: &Inner,
        block: &BlockInput,
        mask: &Mask,
        gripper: &GripperSpec,
    ) -> Result<Option<ImageGrasp>> {
        let n = inner.n;
        let spec = crate::detect::PeakSpec {
            threshold: self.msp.fallback_threshold,
            ..self.detector.peak_spec()
        };
        let fx = view.camera.intrinsics.fx;
        let turned: Vec<_> = self
            .msp
            .fallback_rotations_deg
            .iter()
            .map(|&deg| {
                let a = deg.to_radians();
                Turned {
                    a,
                    block: BlockInput {
                        rgb: rotate(&block.rgb, n, a, [255, 255, 255]),
                        depth: rotate(&block.depth, n, a, 0.0),
                        focus: rotate(&block.focus, n, a, false),
                    },
                }
            })
            .collect();
        // A network runs the views as one batch; a per-pixel detector stops at the first view
        // with a grasp. Either way the views are tried in the same order, so the grasp is the same.
        let mut batch = if self.detector.batches() {
            let inputs: Vec<DetectorInput> = turned.iter().map(|t| t.block.input(n, fx, gripper)).collect();
            Some(self.detector.detect_batch(&inputs)?.into_iter())
        } else {
            None
        };
        for view_k in &turned {
            let maps = match batch.as_mut().and_then(Iterator::next) {
                Some(maps) => maps,
                None => self.detector.detect(&view_k.block.input(n, fx, gripper))?,
            };
            let a = view_k.a;
            let back: Vec<ImageGrasp> = candidates(&maps, &spec)
                .iter()
                .map(|g| inner.out(&unrotate(g, n, a)))
                .collect();
            let back = if self.stages.gac {
                gac_all(&back, mask, &self.msp)
            } else {
                back
            };
            if let Some(g) = select(&back, mask, &view.depth, &self.msp) {
                return Ok(Some(g));
            }
        }
        Ok(None)
    }

    fn regrasp(&self, g: &ImageGrasp, mask: &Mask, view: &View) -> ImageGrasp {
        let w = view.width();
        let k = (g.y as usize).min(view.region.height as usize - 1) * w + (g.x as usize).min(w - 1);
        let depth = view.depth[k].max(0.05);
        ogr(g, mask, self.msp.calibration_margin * view.camera.intrinsics.fx / depth)
    }
}

/// Where the detector's block lies in V''' (view pixels): its corner and side.
struct Inner {
    x: u32,
    y: u32,
    n: u32,
}

impl Inner {
    /// `block` (image pixels) within `view`; a block not inside the view is an internal error.
    fn of(view: &View, block: Region) -> Result<Inner> {
        let r = view.region;
        let inside = block.width == block.height
            && block.x >= r.x
            && block.y >= r.y
            && block.x + block.width <= r.x + r.width
            && block.y + block.height <= r.y + r.height;
        if !inside {
            return Err(crate::error::Error::Internal(format!(
                "pmsgp: the detector's block {block:?} is not inside the view {r:?}"
            )));
        }
        Ok(Inner {
            x: block.x - r.x,
            y: block.y - r.y,
            n: block.width,
        })
    }

    /// The block's pixels of a `width`-wide view image.
    fn crop<T: Copy>(&self, img: &[T], width: u32) -> Vec<T> {
        (self.y..self.y + self.n)
            .flat_map(|y| {
                let row = (y * width + self.x) as usize;
                img[row..row + self.n as usize].iter().copied()
            })
            .collect()
    }

    /// A grasp in block pixels, in view pixels.
    fn out(&self, g: &ImageGrasp) -> ImageGrasp {
        ImageGrasp {
            x: g.x + self.x as f32,
            y: g.y + self.y as f32,
            ..*g
        }
    }
}

/// What the detector is given: the block's painted colour, depth and focus.
struct BlockInput {
    rgb: Vec<[u8; 3]>,
    depth: Vec<f32>,
    focus: Vec<bool>,
}

impl BlockInput {
    fn input<'a>(&'a self, n: u32, fx: f32, gripper: &'a GripperSpec) -> DetectorInput<'a> {
        DetectorInput {
            size: n,
            rgb: &self.rgb,
            depth: &self.depth,
            fx,
            gripper,
            focus: Some(&self.focus),
        }
    }
}

/// One of MGA's fallback views: the block turned by `a` radians.
struct Turned {
    a: f32,
    block: BlockInput,
}

/// Where the detector looks: M_r and `FOCUS_MARGIN` pixels around it.
const FOCUS_MARGIN: u8 = 4;

fn focus_of(mask: &Mask) -> Mask {
    mask.dilate(FOCUS_MARGIN)
}

/// The `n x n` image turned by `a` radians about its centre (image axes: x right, y down, so a
/// positive angle turns x towards y), nearest neighbour, `fill` where nothing maps.
fn rotate<T: Copy>(img: &[T], n: u32, a: f32, fill: T) -> Vec<T> {
    let c = n as f32 / 2.0;
    let (s, co) = a.sin_cos();
    (0..n * n)
        .map(|k| {
            // The source of output pixel p is R(-a) (p - c) + c.
            let (dx, dy) = ((k % n) as f32 + 0.5 - c, (k / n) as f32 + 0.5 - c);
            let (x, y) = (co * dx + s * dy + c, -s * dx + co * dy + c);
            if x >= 0.0 && y >= 0.0 && (x as u32) < n && (y as u32) < n {
                img[(y as u32 * n + x as u32) as usize]
            } else {
                fill
            }
        })
        .collect()
}

/// Eq. 8: a grasp found in the block turned by `a`, in the unturned block.
fn unrotate(g: &ImageGrasp, n: u32, a: f32) -> ImageGrasp {
    let c = n as f32 / 2.0;
    let (s, co) = a.sin_cos();
    let (dx, dy) = (g.x - c, g.y - c);
    ImageGrasp {
        x: co * dx + s * dy + c,
        y: -s * dx + co * dy + c,
        theta: crate::grasp::wrap_half_turn(g.theta - a),
        ..*g
    }
}

impl Policy for PmsgpPolicy {
    fn name(&self) -> &'static str {
        self.name
    }

    fn is_oracle(&self) -> bool {
        self.segmenter.is_oracle()
    }

    fn parameters(&self) -> serde_json::Value {
        super::parameters_with(
            Some(self.segmenter.as_ref()),
            self.detector.as_ref(),
            serde_json::json!({ "stages": self.stages, "tva": self.tva, "cps": self.cps, "msp": self.msp }),
        )
    }

    fn set_debug(&mut self, on: bool) {
        self.debug = on;
    }

    fn debug_image(&self) -> Option<image::RgbImage> {
        self.trace.as_ref().map(render_trace)
    }

    fn plan(&mut self, obs: &mut Observation) -> Result<Option<ImageGrasp>> {
        self.trace = None;
        let gripper = obs.gripper();
        let (view, block, centre) = if self.stages.tva {
            let Some(view) = align(obs, &self.tva)? else {
                return Ok(None);
            };
            let block = Region::centred(&view.camera.intrinsics, self.tva.block);
            let c = (
                block.x - view.region.x + block.width / 2,
                block.y - view.region.y + block.height / 2,
            );
            (view, block, c)
        } else {
            // No camera moves: the prompt is the best-quality pixel of the detector run on the
            // home view's crops (the baselines'), and the block is the home image's 224 around
            // it, rendered from where the camera is, inside the context square around the same
            // pixel.
            let crops = HomeCrop::cover(obs, &CropSpec::default())?;
            let maps = detect_all(self.detector.as_mut(), &crops, gripper)?;
            let pixel = |n: u32, k: usize| ImageGrasp {
                x: (k % n as usize) as f32 + 0.5,
                y: (k / n as usize) as f32 + 0.5,
                w: 0.0,
                h: 0.0,
                theta: 0.0,
                quality: 0.0,
            };
            // Each crop's best owned pixel (the first of equals), then the best of the crops.
            let found = crops.iter().zip(&maps).map(|(crop, m)| {
                m.quality
                    .iter()
                    .enumerate()
                    .filter(|(k, &q)| q > 0.0 && crop.owns_index(*k))
                    .max_by(|a, b| a.1.total_cmp(b.1).then(b.0.cmp(&a.0)))
                    .map(|(k, &q)| (pixel(m.size, k), q))
            });
            let Some(at) = best_of(&crops, found) else {
                return Ok(None);
            };
            let intrinsics = obs.camera().intrinsics;
            let around = |side: u32| {
                let b = side.min(intrinsics.width).min(intrinsics.height);
                let clamp = |v: f32, limit: u32| ((v as i64 - b as i64 / 2).max(0) as u32).min(limit - b);
                Region {
                    x: clamp(at.x, intrinsics.width),
                    y: clamp(at.y, intrinsics.height),
                    width: b,
                    height: b,
                }
            };
            let block = around(self.tva.block);
            let context = around(self.tva.context.max(self.tva.block));
            let view = obs.render(context)?.clone();
            let c = (
                (at.x as u32).saturating_sub(context.x).min(context.width - 1),
                (at.y as u32).saturating_sub(context.y).min(context.height - 1),
            );
            (view, block, c)
        };
        // The prompt is what this plan works on (the operator's view of a plan that finds no grasp).
        obs.aim_at(view.region.x + centre.0, view.region.y + centre.1);
        let ids = if self.is_oracle() {
            Some(obs.ground_truth_ids()?.to_vec())
        } else {
            None
        };
        let g = self.plan_view(&view, block, ids.as_deref(), centre, gripper)?;
        Ok(g.map(|g| ImageGrasp {
            x: g.x + view.region.x as f32,
            y: g.y + view.region.y as f32,
            ..g
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_grasp_found_in_a_turned_block_maps_back_onto_the_same_pixels_and_direction() {
        // Two markers in the block; in each turned block, a grasp on the first closing towards
        // the second must come back on the first, closing towards the second.
        let n = 64;
        // 3 x 3 markers: nearest-neighbour turning may skip a single pixel.
        let mut img = vec![0u8; (n * n) as usize];
        for (cx, cy, v) in [(40, 20, 1u8), (30, 45, 2)] {
            for y in cy - 1..=cy + 1 {
                for x in cx - 1..=cx + 1 {
                    img[(y * n + x) as usize] = v;
                }
            }
        }
        let phi = (45.0f32 - 20.0).atan2(30.0 - 40.0);
        let find = |img: &[u8], v: u8| {
            let ks: Vec<u32> = (0..n * n).filter(|&k| img[k as usize] == v).collect();
            assert!(!ks.is_empty(), "the marker survives the turn");
            let m = ks.len() as f32;
            let x = ks.iter().map(|k| (k % n) as f32 + 0.5).sum::<f32>() / m;
            let y = ks.iter().map(|k| (k / n) as f32 + 0.5).sum::<f32>() / m;
            (x, y)
        };
        for deg in [30.0f32, 97.5, 165.0, 232.5, 300.0] {
            let a = deg.to_radians();
            let turned = rotate(&img, n, a, 0);
            let (p, q) = (find(&turned, 1), find(&turned, 2));
            let g = ImageGrasp {
                x: p.0,
                y: p.1,
                w: 10.0,
                h: 5.0,
                theta: (q.1 - p.1).atan2(q.0 - p.0),
                quality: 1.0,
            };
            let back = unrotate(&g, n, a);
            assert!(
                (back.x - 40.5).abs() <= 1.0 && (back.y - 20.5).abs() <= 1.0,
                "{deg}: {back:?}"
            );
            let diff = crate::grasp::wrap_half_turn(back.theta - phi);
            assert!(diff.abs() < 0.06, "{deg}: {} vs {phi}", back.theta);
        }
    }

    /// A detector that offers one grasp wherever it is asked: a 9 x 9 patch of quality 1 at
    /// block pixel `at`, closing along x, `width` pixels open.
    struct Fixed {
        at: (u32, u32),
        width: f32,
    }

    impl GraspDetector for Fixed {
        fn name(&self) -> &'static str {
            "fixed"
        }

        fn detect(&mut self, input: &DetectorInput) -> Result<crate::detect::GraspMaps> {
            let n = input.size;
            let near = |k: u32| (k % n).abs_diff(self.at.0) <= 4 && (k / n).abs_diff(self.at.1) <= 4;
            Ok(crate::detect::GraspMaps {
                size: n,
                quality: (0..n * n).map(|k| if near(k) { 1.0 } else { 0.0 }).collect(),
                angle: vec![0.0; (n * n) as usize],
                width: vec![self.width; (n * n) as usize],
            })
        }
    }

    /// V''' as `align` renders it (the 512 context around the 224 block, home camera) showing
    /// one slab at 0.30 m over `xs` x `ys` (view pixels) on the table at 0.40 m, and the plan's
    /// grasp in view pixels with OGR's margin e_c in pixels at the slab. The oracle segmenter;
    /// the fixed detector's grasp is centred at view pixel (310.5, 256.5), 150 px open, so its
    /// fingers land at x = 235.5 and 385.5, the second beyond the block's right edge (x = 368).
    fn plan_slab(xs: std::ops::Range<u32>, ys: std::ops::Range<u32>) -> (Option<ImageGrasp>, f32) {
        let spec = crate::scene::CameraSpec::default();
        let camera = crate::camera::Camera::home(&spec);
        let k = camera.intrinsics;
        let (region, block) = (Region::centred(&k, 512), Region::centred(&k, 224));
        let n = region.width;
        let on = |p: u32| xs.contains(&(p % n)) && ys.contains(&(p / n));
        let ids: Vec<u32> = (0..n * n).map(|p| if on(p) { 7 } else { 0 }).collect();
        let depth: Vec<f32> = (0..n * n).map(|p| if on(p) { 0.30 } else { 0.40 }).collect();
        let rgb: Vec<[u8; 3]> = (0..n * n)
            .map(|p| if on(p) { [200, 60, 60] } else { [90, 80, 70] })
            .collect();
        let view = View::new(camera, region, rgb, depth);
        let mut policy = PmsgpPolicy::new(
            "pmsgp",
            Stages::ALL,
            Box::new(crate::segment::OracleSegmenter),
            Box::new(Fixed {
                at: (166, 112),
                width: 150.0,
            }),
        );
        let gripper = GripperSpec::default();
        let g = policy
            .plan_view(&view, block, Some(&ids), (256, 256), &gripper)
            .unwrap();
        (g, policy.msp.calibration_margin * k.fx / 0.30)
    }

    #[test]
    fn mga_sees_a_finger_that_lands_beyond_the_block() {
        // A slab 170 x 180 px: no 150 px opening clears it either way. The grasp's right
        // finger lands on it beyond the block, where a block-sized view saw nothing and let
        // it pass; every other candidate (the rotated views) has a finger on it too.
        let (g, _) = plan_slab(250..420, 150..330);
        assert_eq!(g, None, "a grasp whose finger lands on the target");
    }

    #[test]
    fn ogr_takes_the_objects_extent_beyond_the_block() {
        // The slab ends at x = 375, 7 px beyond the block: both fingers land off it, and OGR
        // opens over all of it (x 249-375 with CPS's one-pixel depth-mask dilation: 127 px,
        // plus e_c), not over its part inside the block (119 px), which put a finger on it.
        let (g, margin) = plan_slab(250..375, 150..330);
        let g = g.expect("a grasp across the slab");
        assert!((g.w - (127.0 + margin)).abs() < 1.5, "{g:?}, margin {margin}");
        assert!((g.x - 312.5).abs() < 1.0, "{g:?}");
        assert!(g.x + (g.w - margin) / 2.0 >= 375.5, "{g:?}");
    }
}
