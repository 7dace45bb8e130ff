//! Where a dataset image is seen from, and the image itself: exactly what a detector is handed
//! at that pose in a trial, plus the ground truth a trial hides (exact depth, instance ids).
//!
//! - [`ViewKind::Home`]: the baselines' input, a 720 px square of the home view ([`CropSpec`];
//!   the centred one, the baselines' other squares being the same scale) resized to the
//!   detector's 224; for a lone object the camera is first brought over it, as Cornell's
//!   images centre their object.
//! - [`ViewKind::Aligned`]: PMSGP's input, the central 224-px block of a view aligned over one
//!   object (TVA brings the camera over the pile's topmost point; here over the chosen object,
//!   with TVA's residual error), every pixel off that object painted white as PMSGP paints what
//!   its segmentation left out.
//!
//! The camera's height and its turn about the optical axis are varied around the home pose, so
//! a network sees objects at the scales and orientations a trial shows it.

use crate::camera::{sensor, Camera, Region};
use crate::error::{Error, Result};
use crate::grasp::ImageGrasp;
use crate::policy::baselines::{CropSpec, HomeCrop};
use crate::policy::View;
use crate::render::Renderer;
use crate::scene::Scene;
use nalgebra::{Isometry3, Point2, Point3};
use serde::{Deserialize, Serialize};

/// Which of the policies' inputs an image reproduces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViewKind {
    Home,
    Aligned,
}

impl ViewKind {
    pub fn name(self) -> &'static str {
        match self {
            ViewKind::Home => "home",
            ViewKind::Aligned => "aligned",
        }
    }
}

/// A camera pose and the square part of its image that becomes the dataset image.
#[derive(Debug, Clone, Copy)]
pub struct Pose {
    pub kind: ViewKind,
    pub camera: Camera,
    /// The crop of the full image, square.
    pub region: Region,
    /// For an aligned view, the object kept; the rest is painted white.
    pub target: Option<u32>,
}

/// Side of PMSGP's block (TVA's default), pixels.
pub const BLOCK: u32 = 224;

impl Pose {
    /// The home crop of a camera at `position` turned by `yaw`.
    pub fn home(scene: &Scene, position: Point3<f32>, yaw: f32) -> Pose {
        let camera = Camera::looking_down_at(Camera::home(&scene.spec.camera).intrinsics, position, yaw);
        Pose {
            kind: ViewKind::Home,
            camera,
            region: Region::centred(&camera.intrinsics, CropSpec::default().crop),
            target: None,
        }
    }

    /// PMSGP's block of a camera at `position` turned by `yaw`, keeping `target`.
    pub fn aligned(scene: &Scene, position: Point3<f32>, yaw: f32, target: u32) -> Pose {
        let camera = Camera::looking_down_at(Camera::home(&scene.spec.camera).intrinsics, position, yaw);
        Pose {
            kind: ViewKind::Aligned,
            camera,
            region: Region::centred(&camera.intrinsics, BLOCK),
            target: Some(target),
        }
    }
}

/// One dataset image, `size x size`, row-major, and how its pixels map to the camera's.
#[derive(Debug, Clone)]
pub struct Shot {
    pub pose: Pose,
    pub size: u32,
    /// What the detector is given (painted for aligned views).
    pub rgb: Vec<[u8; 3]>,
    /// Exact depth, metres.
    pub perfect_depth: Vec<f32>,
    /// Through the sensor model, holes filled where the scene fills them: what a policy sees.
    pub stereo_depth: Vec<f32>,
    /// Instance ids (0: table), nearest-neighbour resampled.
    pub ids: Vec<u32>,
    /// The region's exact depth at the camera's own resolution, to aim grasps with.
    region_depth: Vec<f32>,
}

impl Shot {
    /// Renders `pose` and turns it into a `size`-pixel image. `view` numbers the sensor noise
    /// draw (a dataset image has its own scene seed, so one view index is enough).
    pub fn take(
        renderer: &mut dyn Renderer,
        poses: &[Option<Isometry3<f32>>],
        scene: &Scene,
        pose: Pose,
        size: u32,
    ) -> Result<Shot> {
        let frame = renderer.render(&pose.camera, poses, pose.region)?;
        let side = pose.region.width;
        if pose.region.height != side {
            return Err(Error::Internal(format!(
                "dataset view crop is {} x {} pixels, not square: the camera image is smaller than the crop",
                side, pose.region.height
            )));
        }
        let mut stereo = frame.depth.clone();
        let sensor = &scene.spec.sensor;
        sensor::read(sensor, &mut stereo, side as usize, scene.spec.seed, 0);
        let rgb: Vec<[u8; 3]> = match pose.target {
            Some(t) => frame
                .rgb
                .iter()
                .zip(&frame.ids)
                .map(|(&c, &id)| if id == t { c } else { [255, 255, 255] })
                .collect(),
            None => frame.rgb.clone(),
        };
        // The same resampling the policies apply (HomeCrop: bilinear), so a network trains on
        // the pixels it is later shown.
        let seen = HomeCrop::of(View::new(pose.camera, pose.region, rgb, stereo), size);
        let exact = HomeCrop::of(
            View::new(
                pose.camera,
                pose.region,
                vec![[0; 3]; frame.depth.len()],
                frame.depth.clone(),
            ),
            size,
        );
        let scale = side as f32 / size as f32;
        let ids = (0..size * size)
            .map(|k| {
                let x = (((k % size) as f32 + 0.5) * scale) as u32;
                let y = (((k / size) as f32 + 0.5) * scale) as u32;
                frame.ids[(y.min(side - 1) * side + x.min(side - 1)) as usize]
            })
            .collect();
        Ok(Shot {
            pose,
            size,
            rgb: seen.rgb,
            perfect_depth: exact.depth,
            stereo_depth: seen.depth,
            ids,
            region_depth: frame.depth,
        })
    }

    /// Camera pixels per image pixel.
    pub fn scale(&self) -> f32 {
        self.pose.region.width as f32 / self.size as f32
    }

    /// Focal length in image pixels.
    pub fn fx(&self) -> f32 {
        self.pose.camera.intrinsics.fx / self.scale()
    }

    /// A grasp in image pixels (continuous coordinates) as one in the camera's full image.
    pub fn to_camera(&self, g: &ImageGrasp) -> ImageGrasp {
        let s = self.scale();
        ImageGrasp {
            x: self.pose.region.x as f32 + g.x * s,
            y: self.pose.region.y as f32 + g.y * s,
            w: g.w * s,
            h: g.h * s,
            ..*g
        }
    }

    /// Exact depth at an image point, at the camera's resolution (0: nothing there).
    pub fn depth_at(&self, x: f32, y: f32) -> f32 {
        let side = self.pose.region.width;
        let s = self.scale();
        let (cx, cy) = ((x * s) as u32, (y * s) as u32);
        if cx >= side || cy >= side {
            return 0.0;
        }
        self.region_depth[(cy * side + cx) as usize]
    }

    /// The world point under an image point, by its exact depth.
    pub fn point_at(&self, x: f32, y: f32) -> Option<Point3<f32>> {
        let d = self.depth_at(x, y);
        let s = self.scale();
        let uv = Point2::new(self.pose.region.x as f32 + x * s, self.pose.region.y as f32 + y * s);
        (d > 0.0).then(|| self.pose.camera.deproject_world(&uv, d))
    }

    /// Pixels of each object in the image, most first, then by id.
    pub fn visible(&self) -> Vec<(u32, u32)> {
        let mut counts = std::collections::BTreeMap::new();
        for &id in self.ids.iter().filter(|&&id| id != 0) {
            *counts.entry(id).or_insert(0u32) += 1;
        }
        let mut v: Vec<(u32, u32)> = counts.into_iter().collect();
        v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
        v
    }
}
