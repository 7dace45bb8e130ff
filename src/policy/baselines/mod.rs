//! The baselines the paper compares PMSGP with, re-implemented as sampling strategies on the
//! same scenes, detectors and gripper (ARCHITECTURE.md, "Baselines", says what each shares
//! with its original and what not):
//!
//! - [`quality_argmax`]: `quality-argmax`, the best-quality candidate of a detector run once on
//!   the home view (GG-CNN, GG-CNN2, GR-ConvNet, SE-ResUNet, FCGnet; PMSGP without MSP);
//! - [`random`]: `random-antipodal`, a uniformly random antipodal grasp (a lower bound);
//! - [`planar`]: `graspnet-planar-style`, dense rectangles, NMS, a finger collision check;
//! - [`mask_guided`]: `mask-guided`, segment everything, keep unoccluded instances;
//! - [`dexnet`]: `dexnet4-style`, Dex-Net 4.0's antipodal sampler and cross-entropy method.
//!
//! All plan on the home view without moving the camera, through [`HomeCrop::cover`]: the
//! fewest squares that cover the home image, each resized to the detector's input, each
//! owning the pixels nearest its centre; a plan takes the best of its squares' grasps.

pub mod cem;
pub mod dexnet;
pub mod mask_guided;
pub mod planar;
pub mod quality_argmax;
pub mod random;

use super::{Observation, View};
use crate::camera::Region;
use crate::detect::DetectorInput;
use crate::error::Result;
use crate::execution::GripperSpec;
use crate::grasp::ImageGrasp;
use serde::Serialize;

/// The home-view crops: squares of `crop` pixels (clamped to the image) that cover the home
/// image, each resized to `input` pixels, as GG-CNN's real-time path crops 400 and resizes to
/// 300. The default 720 is the image's height: two squares, 45 cm of table each at 0.4 m,
/// cover the 1280 x 720 view (79 x 45 cm; the drop area is 56 x 36 cm). One centred square
/// left the view's outer 17 cm on each side unseen by every baseline, where a pile's edge lies
/// (ARCHITECTURE.md, "Baselines"). 224 is the detectors' input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CropSpec {
    pub crop: u32,
    pub input: u32,
}

impl Default for CropSpec {
    fn default() -> Self {
        CropSpec { crop: 720, input: 224 }
    }
}

/// The resized crop of the home view, and how to map its pixels back.
#[derive(Debug, Clone)]
pub struct HomeCrop {
    pub view: View,
    pub size: u32,
    /// Image pixels per crop pixel.
    pub scale: f32,
    pub rgb: Vec<[u8; 3]>,
    pub depth: Vec<f32>,
    /// Focal length in crop pixels.
    pub fx: f32,
    /// The image pixels this crop plans for (image coordinates): where crops overlap, each
    /// pixel belongs to the crop whose centre is nearest, so no pixel is sampled twice.
    pub own: Region,
}

impl HomeCrop {
    /// Renders the home image once and cuts it into the squares of [`cover`], each resized
    /// (bilinear, colour and depth), in row-major order.
    pub fn cover(obs: &mut Observation, spec: &CropSpec) -> Result<Vec<HomeCrop>> {
        let k = obs.camera().intrinsics;
        let full = obs.render(Region::full(&k))?;
        Ok(cover(k.width, k.height, spec.crop)
            .into_iter()
            .map(|(square, own)| HomeCrop {
                own,
                ..Self::of(cut(full, square), spec.input)
            })
            .collect())
    }

    /// The crop of a rendered (square) view; it owns the whole view.
    pub fn of(view: View, size: u32) -> HomeCrop {
        let side = view.region.width.min(view.region.height);
        let scale = side as f32 / size as f32;
        let fx = view.camera.intrinsics.fx / scale;
        let (rgb, depth) = if side == size && view.region.width == view.region.height {
            (view.rgb.clone(), view.depth.clone())
        } else {
            resize(&view, side, size)
        };
        HomeCrop {
            own: view.region,
            view,
            size,
            scale,
            rgb,
            depth,
            fx,
        }
    }

    /// A crop point in image coordinates.
    fn image_point(&self, x: f32, y: f32) -> (f32, f32) {
        (
            self.view.region.x as f32 + x * self.scale,
            self.view.region.y as f32 + y * self.scale,
        )
    }

    /// Whether a crop point (a grasp's centre) is this crop's to plan: it falls in [`Self::own`].
    pub fn owns(&self, x: f32, y: f32) -> bool {
        let (x, y) = self.image_point(x, y);
        let o = self.own;
        (o.x as f32..(o.x + o.width) as f32).contains(&x) && (o.y as f32..(o.y + o.height) as f32).contains(&y)
    }

    /// Whether the centre of crop pixel `k` (row-major, as a detector's maps) is this crop's.
    pub fn owns_index(&self, k: usize) -> bool {
        let n = self.size as usize;
        self.owns((k % n) as f32 + 0.5, (k / n) as f32 + 0.5)
    }

    /// The image pixel under a crop pixel's centre.
    pub fn image_pixel(&self, x: u32, y: u32) -> (u32, u32) {
        let r = self.view.region;
        let at =
            |v: u32, offset: u32, len: u32| (offset + ((v as f32 + 0.5) * self.scale) as u32).min(offset + len - 1);
        (at(x, r.x, r.width), at(y, r.y, r.height))
    }

    /// The crop as a detector's input, for `gripper`.
    pub fn input<'a>(&'a self, gripper: &'a GripperSpec) -> DetectorInput<'a> {
        DetectorInput {
            size: self.size,
            rgb: &self.rgb,
            depth: &self.depth,
            fx: self.fx,
            gripper,
            focus: None,
        }
    }

    /// A grasp in crop pixels as a grasp in full-image pixels.
    pub fn to_image(&self, g: &ImageGrasp) -> ImageGrasp {
        let (x, y) = self.image_point(g.x, g.y);
        ImageGrasp {
            x,
            y,
            w: g.w * self.scale,
            h: g.h * self.scale,
            ..*g
        }
    }

    /// Depth at a crop point, 0 off the crop.
    pub fn depth_at(&self, x: f32, y: f32) -> f32 {
        crate::msp::depth_at(&self.depth, self.size, (x, y))
    }
}

/// The squares of `side` pixels (clamped to the image) that cover a `width x height` image,
/// row-major, each with the part of the image it owns: along each axis the fewest squares that
/// reach both edges, spread evenly (one centred where a square spans the axis), and each pixel
/// owned by the square whose centre is nearest.
pub fn cover(width: u32, height: u32, side: u32) -> Vec<(Region, Region)> {
    let side = side.min(width).min(height).max(1);
    let (xs, ys) = (spans(width, side), spans(height, side));
    ys.iter()
        .flat_map(|&(y, oy, oh)| {
            xs.iter().map(move |&(x, ox, ow)| {
                (
                    Region {
                        x,
                        y,
                        width: side,
                        height: side,
                    },
                    Region {
                        x: ox,
                        y: oy,
                        width: ow,
                        height: oh,
                    },
                )
            })
        })
        .collect()
}

/// Along one axis of `len` pixels: each square's offset, and the start and length it owns.
fn spans(len: u32, side: u32) -> Vec<(u32, u32, u32)> {
    let n = len.div_ceil(side);
    if n <= 1 {
        return vec![((len - side) / 2, 0, len)];
    }
    let offsets: Vec<u32> = (0..n).map(|i| (i * (len - side) + (n - 1) / 2) / (n - 1)).collect();
    // Owned parts meet halfway between neighbouring centres.
    let mut bounds = vec![0];
    bounds.extend(offsets.windows(2).map(|w| (w[0] + w[1] + side) / 2));
    bounds.push(len);
    offsets
        .iter()
        .zip(bounds.windows(2))
        .map(|(&o, b)| (o, b[0], b[1] - b[0]))
        .collect()
}

/// The part `r` (image coordinates, inside `v`) of a rendered view.
fn cut(v: &View, r: Region) -> View {
    let (w, x0, y0) = (v.region.width, r.x - v.region.x, r.y - v.region.y);
    let pick = |k: u32| ((y0 + k / r.width) * w + x0 + k % r.width) as usize;
    let n = r.width * r.height;
    View {
        camera: v.camera,
        region: r,
        rgb: (0..n).map(|k| v.rgb[pick(k)]).collect(),
        depth: (0..n).map(|k| v.depth[pick(k)]).collect(),
        ids: v.ids.as_ref().map(|ids| (0..n).map(|k| ids[pick(k)]).collect()),
    }
}

/// The detector's maps of every crop, as one batch (a network runs them in one session run).
pub fn detect_all(
    detector: &mut dyn crate::detect::GraspDetector,
    crops: &[HomeCrop],
    gripper: &GripperSpec,
) -> Result<Vec<crate::detect::GraspMaps>> {
    let inputs: Vec<_> = crops.iter().map(|c| c.input(gripper)).collect();
    detector.detect_batch(&inputs)
}

/// The best of each crop's grasp (crop pixels, with a score): the highest score, the first
/// crop on a tie. Mapped to image pixels.
pub fn best_of<T: PartialOrd + Copy>(
    crops: &[HomeCrop],
    grasps: impl IntoIterator<Item = Option<(ImageGrasp, T)>>,
) -> Option<ImageGrasp> {
    let mut best: Option<(usize, ImageGrasp, T)> = None;
    for (i, found) in grasps.into_iter().enumerate() {
        if let Some((g, score)) = found {
            if best.as_ref().is_none_or(|b| score > b.2) {
                best = Some((i, g, score));
            }
        }
    }
    best.map(|(i, g, _)| crops[i].to_image(&g))
}

/// How every crop reaches a detector (pmsgp-kernels: an optimised crate in every profile).
use pmsgp_kernels::resample::resize_square;

fn resize(view: &View, side: u32, size: u32) -> (Vec<[u8; 3]>, Vec<f32>) {
    resize_square(&view.rgb, &view.depth, view.region.width, side, size)
}

/// Whether both fingers of `g` (crop pixels) can go down beside the object: every depth pixel
/// under each finger's footprint (finger thickness along the closing axis, pad width across,
/// just outside the opening) lies at least `clearance` metres below the surface at the centre.
/// Holes count as free.
pub fn fingers_clear(crop: &HomeCrop, g: &ImageGrasp, gripper: &GripperSpec, clearance: f32) -> bool {
    let d0 = crop.depth_at(g.x, g.y);
    if d0 <= 0.0 {
        return false;
    }
    let px = crop.fx / d0;
    let (t, pad) = (
        (gripper.finger_thickness * px).max(1.0),
        (gripper.pad_width * px).max(1.0),
    );
    let (c, s) = (g.theta.cos(), g.theta.sin());
    for side in [-1.0f32, 1.0] {
        let mut a = g.w / 2.0;
        while a <= g.w / 2.0 + t {
            let mut b = -pad / 2.0;
            while b <= pad / 2.0 {
                let (x, y) = (g.x + side * a * c - b * s, g.y + side * a * s + b * c);
                let d = crop.depth_at(x, y);
                if d > 0.0 && d < d0 + clearance {
                    return false;
                }
                b += 1.0;
            }
            a += 1.0;
        }
    }
    true
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::camera::{Camera, Intrinsics};

    /// A square view `n` px with the given depth (table 0.4 m) and grey colour.
    pub fn view_of(n: u32, depth: impl Fn(u32, u32) -> f32) -> View {
        view_sized(n, n, depth)
    }

    /// A whole `w x h` image of a camera at home (fx 645, 0.4 m), grey, with the given depth.
    fn view_sized(w: u32, h: u32, depth: impl Fn(u32, u32) -> f32) -> View {
        let spec = crate::scene::CameraSpec {
            width: w,
            height: h,
            fx: 645.0,
            fy: 645.0,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
            home: [0.0, 0.0, 0.4],
        };
        let (k, camera) = (Intrinsics::from_spec(&spec), Camera::home(&spec));
        View {
            camera,
            region: Region::full(&k),
            rgb: vec![[128; 3]; (w * h) as usize],
            depth: (0..w * h).map(|k| depth(k % w, k / w)).collect(),
            ids: None,
        }
    }

    #[test]
    fn a_crop_maps_its_pixels_back_to_the_image_at_its_scale() {
        let v = view_of(448, |x, _| if x < 224 { 0.35 } else { 0.4 });
        let crop = HomeCrop::of(v, 224);
        assert_eq!(crop.scale, 2.0);
        assert!((crop.fx - 322.5).abs() < 1e-3);
        assert!((crop.depth_at(50.0, 50.0) - 0.35).abs() < 1e-4);
        assert!((crop.depth_at(200.0, 50.0) - 0.4).abs() < 1e-4);
        let g = crop.to_image(&ImageGrasp {
            x: 10.0,
            y: 20.0,
            w: 30.0,
            h: 15.0,
            theta: 0.3,
            quality: 0.9,
        });
        assert_eq!((g.x, g.y, g.w, g.h, g.theta), (20.0, 40.0, 60.0, 30.0, 0.3));
    }

    #[test]
    fn two_squares_cover_the_home_image_and_split_it_at_its_middle() {
        let sq = |x, y, width, height| Region { x, y, width, height };
        assert_eq!(
            cover(1280, 720, 720),
            vec![
                (sq(0, 0, 720, 720), sq(0, 0, 640, 720)),
                (sq(560, 0, 720, 720), sq(640, 0, 640, 720))
            ]
        );
        // A square that spans the image: one, centred, owning everything (the old centre crop).
        assert_eq!(cover(720, 720, 900), vec![(sq(0, 0, 720, 720), sq(0, 0, 720, 720))]);
        // A square larger than the image's short side is clamped to it.
        assert_eq!(cover(1280, 720, 1280), cover(1280, 720, 720));
    }

    #[test]
    fn the_squares_reach_every_pixel_and_each_pixel_has_one_owner_inside_its_square() {
        for (w, h, side) in [
            (1280, 720, 720),
            (1280, 720, 400),
            (640, 480, 224),
            (300, 200, 97),
            (224, 224, 224),
        ] {
            let tiles = cover(w, h, side);
            let mut owners = vec![0u8; (w * h) as usize];
            let mut seen = vec![false; (w * h) as usize];
            for (sq, own) in &tiles {
                assert!(sq.x + sq.width <= w && sq.y + sq.height <= h, "{sq:?} leaves {w} x {h}");
                assert!(
                    own.x >= sq.x && own.x + own.width <= sq.x + sq.width,
                    "{own:?} outside {sq:?}"
                );
                assert!(
                    own.y >= sq.y && own.y + own.height <= sq.y + sq.height,
                    "{own:?} outside {sq:?}"
                );
                for y in sq.y..sq.y + sq.height {
                    for x in sq.x..sq.x + sq.width {
                        seen[(y * w + x) as usize] = true;
                    }
                }
                for y in own.y..own.y + own.height {
                    for x in own.x..own.x + own.width {
                        owners[(y * w + x) as usize] += 1;
                    }
                }
            }
            assert!(seen.iter().all(|&s| s), "{w} x {h} by {side}: a pixel no square sees");
            assert!(
                owners.iter().all(|&n| n == 1),
                "{w} x {h} by {side}: a pixel owned {:?} times",
                owners.iter().find(|&&n| n != 1)
            );
        }
    }

    #[test]
    fn a_cut_square_keeps_its_pixels_and_owns_only_its_half() {
        // A 1280 x 720 view whose depth and ids encode the column; the right square starts at 560.
        let full = View {
            ids: Some((0..1280 * 720).map(|i| i % 1280).collect()),
            ..view_sized(1280, 720, |x, _| 0.3 + x as f32 * 1e-4)
        };
        let (square, own) = cover(1280, 720, 720)[1];
        let crop = HomeCrop {
            own,
            ..HomeCrop::of(cut(&full, square), 720)
        };
        assert_eq!(crop.view.region, square);
        assert!((crop.depth_at(0.5, 10.5) - (0.3 + 560.0 * 1e-4)).abs() < 1e-6);
        assert_eq!(crop.view.ids.as_ref().map(|ids| ids[5]), Some(565));
        assert_eq!(crop.image_pixel(5, 3), (565, 3));
        // Image column 639 is the left square's, 640 this one's.
        assert!(!crop.owns(79.5, 10.0) && crop.owns(80.5, 10.0));
        assert_eq!(
            crop.to_image(&ImageGrasp {
                x: 80.5,
                y: 1.0,
                w: 0.0,
                h: 0.0,
                theta: 0.0,
                quality: 0.0
            })
            .x,
            640.5
        );
    }

    #[test]
    fn the_best_of_the_crops_is_the_highest_score_mapped_from_its_own_crop() {
        let full = view_of(448, |_, _| 0.4);
        let tiles: Vec<HomeCrop> = cover(448, 448, 224)
            .into_iter()
            .map(|(sq, own)| HomeCrop {
                own,
                ..HomeCrop::of(cut(&full, sq), 224)
            })
            .collect();
        let g = |q: f32| ImageGrasp {
            x: 10.0,
            y: 20.0,
            w: 30.0,
            h: 15.0,
            theta: 0.1,
            quality: q,
        };
        let best = best_of(
            &tiles,
            [Some((g(0.5), 0.5)), None, Some((g(0.9), 0.9)), Some((g(0.9), 0.9))],
        );
        // The third square (row-major: bottom left) wins the tie with the fourth.
        assert_eq!(best.map(|b| (b.x, b.y, b.quality)), Some((10.0, 244.0, 0.9)));
        assert_eq!(best_of::<f32>(&tiles, [None, None, None, None]), None);
    }

    #[test]
    fn fingers_are_clear_beside_a_lone_box_and_not_on_a_neighbour() {
        // A 40 px box (0.36 m) at x 92..132; a neighbour box right of it from x 140 when `close`.
        for close in [false, true] {
            let v = view_of(224, |x, y| {
                let on = (92..132).contains(&x) && (92..132).contains(&y);
                let next = close && (140..200).contains(&x) && (92..132).contains(&y);
                if on || next {
                    0.36
                } else {
                    0.40
                }
            });
            let crop = HomeCrop::of(v, 224);
            let g = ImageGrasp {
                x: 112.0,
                y: 112.0,
                w: 50.0,
                h: 25.0,
                theta: 0.0,
                quality: 1.0,
            };
            assert_eq!(fingers_clear(&crop, &g, &GripperSpec::default(), 0.02), !close);
        }
    }
}
