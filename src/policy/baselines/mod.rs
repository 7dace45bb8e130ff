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
//! All plan on the home view without moving the camera, through [`HomeCrop`]: a square centre
//! crop covering the pile, resized to the detector's input.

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
use image::{ImageBuffer, Luma, Rgb};
use serde::Serialize;

/// The home-view crop: `crop` pixels square at the image centre (clamped to the image),
/// resized to `input` pixels, as GG-CNN's real-time path crops 400 and resizes to 300. The
/// default 720, the largest centred square of the home image, covers 45 cm of the table (the
/// drop area is 56 x 36 cm); 224 is the detectors' input.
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
}

impl HomeCrop {
    /// Renders the crop region at the home pose and resizes it (bilinear, colour and depth).
    pub fn take(obs: &mut Observation, spec: &CropSpec) -> Result<HomeCrop> {
        let region = Region::centred(&obs.camera().intrinsics, spec.crop);
        let view = obs.render(region)?.clone();
        Ok(Self::of(view, spec.input))
    }

    /// The crop of a rendered (square) view.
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
            view,
            size,
            scale,
            rgb,
            depth,
            fx,
        }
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
        ImageGrasp {
            x: self.view.region.x as f32 + g.x * self.scale,
            y: self.view.region.y as f32 + g.y * self.scale,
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

fn resize(view: &View, side: u32, size: u32) -> (Vec<[u8; 3]>, Vec<f32>) {
    resize_square(&view.rgb, &view.depth, view.region.width, side, size)
}

/// The top-left `side x side` of row-major colour and depth images `width` pixels wide,
/// resampled to `size x size` (bilinear): how every crop reaches a detector.
///
/// Depth is resampled as depth, which `image`'s filters alone do not do: they clamp a float
/// sample to [0, 1] (a crop of a table 1.2 m below the camera would read 1.0 m), and a hole
/// (0: no return) would be averaged into its neighbours as if it were a surface at the lens.
/// So depth goes through the filter scaled by a power of two into [0, 1] (exact: the result is
/// the unscaled filter's, bit for bit), and where the crop has holes each resampled pixel is
/// the filter-weighted mean of the valid pixels under it, or a hole where they carry under half
/// the filter's weight. A crop without holes and within 1 m takes the filter as it is.
pub(crate) fn resize_square(
    rgb: &[[u8; 3]],
    depth: &[f32],
    width: u32,
    side: u32,
    size: u32,
) -> (Vec<[u8; 3]>, Vec<f32>) {
    let w = width;
    let at = |x: u32, y: u32| depth[(y * w + x) as usize];
    let rgb: ImageBuffer<Rgb<u8>, Vec<u8>> = ImageBuffer::from_fn(side, side, |x, y| Rgb(rgb[(y * w + x) as usize]));
    let f = image::imageops::FilterType::Triangle;
    let rgb = image::imageops::resize(&rgb, size, size, f);
    let (mut far, mut holes) = (0.0f32, false);
    for y in 0..side {
        for x in 0..side {
            let d = at(x, y);
            far = far.max(d);
            holes |= d <= 0.0;
        }
    }
    // The least power of two at or above the farthest depth (1 within a metre).
    let scale = if far > 1.0 {
        2f32.powi(far.log2().ceil() as i32)
    } else {
        1.0
    };
    let filtered = |value: &dyn Fn(u32, u32) -> f32| {
        let img: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(side, side, |x, y| Luma([value(x, y)]));
        image::imageops::resize(&img, size, size, f).into_raw()
    };
    let mut out = filtered(&|x, y| at(x, y).max(0.0) / scale);
    if holes {
        let weight = filtered(&|x, y| if at(x, y) > 0.0 { 1.0 } else { 0.0 });
        for (d, w) in out.iter_mut().zip(&weight) {
            *d = if *w >= 0.5 { *d / *w } else { 0.0 };
        }
    }
    if scale != 1.0 {
        out.iter_mut().for_each(|d| *d *= scale);
    }
    (rgb.pixels().map(|p| p.0).collect(), out)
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
        let spec = crate::scene::CameraSpec {
            width: n,
            height: n,
            fx: 645.0,
            fy: 645.0,
            cx: n as f32 / 2.0,
            cy: n as f32 / 2.0,
            home: [0.0, 0.0, 0.4],
        };
        let (k, camera) = (Intrinsics::from_spec(&spec), Camera::home(&spec));
        View {
            camera,
            region: Region::full(&k),
            rgb: vec![[128; 3]; (n * n) as usize],
            depth: (0..n * n).map(|k| depth(k % n, k / n)).collect(),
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

    /// A 720 px crop resized to 224 (the baselines' 3.2x), depth only.
    fn resized(depth: impl Fn(u32, u32) -> f32) -> Vec<f32> {
        let n = 720;
        let d: Vec<f32> = (0..n * n).map(|k| depth(k % n, k / n)).collect();
        resize_square(&vec![[0; 3]; d.len()], &d, n, n, 224).1
    }

    #[test]
    fn depth_beyond_a_metre_keeps_its_value_through_the_resize() {
        // `image`'s float filter alone clamps to [0, 1]: this table would read 1.0 m.
        let far: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_pixel(720, 720, Luma([1.2]));
        let plain = image::imageops::resize(&far, 224, 224, image::imageops::FilterType::Triangle);
        assert_eq!(plain.get_pixel(0, 0).0[0], 1.0);
        let out = resized(|x, _| if x < 360 { 1.2 } else { 1.7 });
        assert!((out[0] - 1.2).abs() < 1e-5, "{}", out[0]);
        assert!((out[223] - 1.7).abs() < 1e-5, "{}", out[223]);
        assert!(out.iter().all(|&d| (1.2 - 1e-5..=1.7 + 1e-5).contains(&d)));
    }

    #[test]
    fn holes_stay_holes_and_never_pull_a_depth_towards_the_lens() {
        // A table at 0.6 m, a box top at 0.5 m, and a band of holes across both.
        let out = resized(|x, y| {
            if (300..420).contains(&y) {
                0.0
            } else if (200..500).contains(&x) {
                0.5
            } else {
                0.6
            }
        });
        let holes = out.iter().filter(|&&d| d == 0.0).count();
        assert!(holes > 30 * 224 && holes < 45 * 224, "{holes} holes");
        // Every other pixel is a depth of the scene: none blended with a hole's 0.
        assert!(out.iter().all(|&d| d == 0.0 || (0.5 - 1e-5..=0.6 + 1e-5).contains(&d)));
    }

    #[test]
    fn a_crop_without_holes_within_a_metre_is_the_plain_filter_bit_for_bit() {
        // What every committed scene's policies see (hole-filled depth under 1 m): the resize
        // must not change a single sample, or every baseline's outcomes would move.
        let depth = |x: u32, y: u32| 0.35 + ((x * 7 + y * 13) % 97) as f32 * 0.002;
        let n = 720;
        let img: ImageBuffer<Luma<f32>, Vec<f32>> = ImageBuffer::from_fn(n, n, |x, y| Luma([depth(x, y)]));
        let plain = image::imageops::resize(&img, 224, 224, image::imageops::FilterType::Triangle).into_raw();
        let ours = resized(depth);
        assert!(plain.iter().zip(&ours).all(|(a, b)| a.to_bits() == b.to_bits()));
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
