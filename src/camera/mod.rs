//! The eye-in-hand camera: pinhole intrinsics, its pose in the world, projection and
//! deprojection (the paper's eq. 1), and the sensor model that turns rendered depth into what a
//! RealSense D435 reports.
//!
//! Conventions (OpenCV's): the camera frame has x right, y down and z along the optical axis;
//! a pixel (i, j) covers [i, i+1) x [j, j+1) in continuous image coordinates, so its centre is at
//! (i + 0.5, j + 0.5), and `cx = 640` on a 1280-wide image is the image centre. Depth is z in the
//! camera frame (not the ray length). Looking straight down with no yaw, image right is world +x
//! and image down is world -y.

pub mod sensor;

use crate::scene::CameraSpec;
use nalgebra::{Isometry3, Matrix3, Matrix4, Point2, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

/// Pinhole intrinsics in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f32,
    pub fy: f32,
    pub cx: f32,
    pub cy: f32,
}

impl Intrinsics {
    pub fn from_spec(c: &CameraSpec) -> Self {
        Intrinsics {
            width: c.width,
            height: c.height,
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
        }
    }

    /// Camera-frame point to continuous image coordinates and depth; `None` behind the camera.
    pub fn project(&self, p: &Point3<f32>) -> Option<(Point2<f32>, f32)> {
        (p.z > 0.0).then(|| {
            (
                Point2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy),
                p.z,
            )
        })
    }

    /// Eq. 1: image coordinates and depth to the camera-frame point.
    pub fn deproject(&self, uv: &Point2<f32>, depth: f32) -> Point3<f32> {
        Point3::new(
            (uv.x - self.cx) * depth / self.fx,
            (uv.y - self.cy) * depth / self.fy,
            depth,
        )
    }

    /// The centre of pixel (i, j) in continuous image coordinates.
    pub fn pixel_centre(i: u32, j: u32) -> Point2<f32> {
        Point2::new(i as f32 + 0.5, j as f32 + 0.5)
    }

    /// The 3x3 matrix K.
    pub fn matrix(&self) -> Matrix3<f32> {
        Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// A sub-window of the image: columns `x..x+width`, rows `y..y+height`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Region {
    pub x: u32,
    pub y: u32,
    pub width: u32,
    pub height: u32,
}

impl Region {
    /// The whole image.
    pub fn full(k: &Intrinsics) -> Region {
        Region {
            x: 0,
            y: 0,
            width: k.width,
            height: k.height,
        }
    }

    /// A `size` x `size` block centred on the image (TVA's local search, GD's crop), clamped to
    /// the image.
    pub fn centred(k: &Intrinsics, size: u32) -> Region {
        let w = size.min(k.width);
        let h = size.min(k.height);
        Region {
            x: (k.width - w) / 2,
            y: (k.height - h) / 2,
            width: w,
            height: h,
        }
    }

    pub fn pixels(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// The camera: intrinsics and its pose (`world_from_camera`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub intrinsics: Intrinsics,
    pub world_from_camera: Isometry3<f32>,
}

/// Rotation of a camera looking straight down with no yaw: camera x = world x, camera y =
/// world -y, camera z (optical axis) = world -z.
fn looking_down() -> UnitQuaternion<f32> {
    let m = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(m))
}

impl Camera {
    /// A camera with its optical centre at `position`, looking straight down, turned by `yaw`
    /// radians about the world z axis.
    pub fn looking_down_at(intrinsics: Intrinsics, position: Point3<f32>, yaw: f32) -> Camera {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw) * looking_down();
        Camera {
            intrinsics,
            world_from_camera: Isometry3::from_parts(Translation3::from(position.coords), rot),
        }
    }

    /// The scene's camera at its home pose.
    pub fn home(spec: &CameraSpec) -> Camera {
        let [x, y, z] = spec.home;
        Camera::looking_down_at(Intrinsics::from_spec(spec), Point3::new(x, y, z), 0.0)
    }

    /// The same camera moved in x/y only (eye-in-hand TVA moves), keeping height and yaw.
    pub fn moved_to_xy(&self, x: f32, y: f32) -> Camera {
        let mut c = *self;
        c.world_from_camera.translation.vector.x = x;
        c.world_from_camera.translation.vector.y = y;
        c
    }

    /// Optical centre in the world.
    pub fn position(&self) -> Point3<f32> {
        Point3::from(self.world_from_camera.translation.vector)
    }

    /// World point to image coordinates and depth.
    pub fn project_world(&self, p: &Point3<f32>) -> Option<(Point2<f32>, f32)> {
        self.intrinsics
            .project(&self.world_from_camera.inverse_transform_point(p))
    }

    /// Image coordinates and depth to the world point.
    pub fn deproject_world(&self, uv: &Point2<f32>, depth: f32) -> Point3<f32> {
        self.world_from_camera * self.intrinsics.deproject(uv, depth)
    }

    /// Unit direction, in the world, of the ray through image point `uv`.
    pub fn ray_direction(&self, uv: &Point2<f32>) -> Vector3<f32> {
        (self.world_from_camera * self.intrinsics.deproject(uv, 1.0).coords).normalize()
    }

    /// The optical axis (camera z) in the world.
    pub fn axis(&self) -> Vector3<f32> {
        self.world_from_camera * Vector3::z()
    }

    /// `world_from_camera` as a homogeneous 4x4 matrix (row-major when printed).
    pub fn world_from_camera_matrix(&self) -> Matrix4<f32> {
        self.world_from_camera.to_homogeneous()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn k() -> Intrinsics {
        Intrinsics::from_spec(&CameraSpec::default())
    }

    #[test]
    fn project_then_deproject_is_the_identity() {
        let k = k();
        for p in [
            Point3::new(0.1, -0.05, 0.4),
            Point3::new(-0.2, 0.13, 0.37),
            Point3::new(0.0, 0.0, 0.25),
        ] {
            let (uv, d) = k.project(&p).unwrap();
            let q = k.deproject(&uv, d);
            assert!((p - q).norm() < 1e-6, "{p} -> {uv} {d} -> {q}");
        }
        for (u, v, d) in [(0.5, 0.5, 0.4), (1279.5, 719.5, 0.3), (640.0, 360.0, 0.41)] {
            let p = k.deproject(&Point2::new(u, v), d);
            let (uv, dd) = k.project(&p).unwrap();
            assert!((uv - Point2::new(u, v)).norm() < 1e-3 && (dd - d).abs() < 1e-7);
        }
    }

    #[test]
    fn home_camera_sees_the_table_centre_at_the_image_centre_0_4_m_away() {
        let cam = Camera::home(&CameraSpec::default());
        let (uv, d) = cam.project_world(&Point3::origin()).unwrap();
        assert!((uv - Point2::new(640.0, 360.0)).norm() < 1e-4, "{uv}");
        assert!((d - 0.40).abs() < 1e-6);
        // Image right is world +x, image down is world -y.
        let (right, _) = cam.project_world(&Point3::new(0.1, 0.0, 0.0)).unwrap();
        let (down, _) = cam.project_world(&Point3::new(0.0, -0.1, 0.0)).unwrap();
        assert!(right.x > 640.0 && (right.y - 360.0).abs() < 1e-3);
        assert!(down.y > 360.0 && (down.x - 640.0).abs() < 1e-3);
        assert!((cam.axis() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-6);
    }

    #[test]
    fn home_view_covers_about_0_8_by_0_45_m_of_table() {
        let cam = Camera::home(&CameraSpec::default());
        let a = cam.deproject_world(&Point2::new(0.0, 0.0), 0.4);
        let b = cam.deproject_world(&Point2::new(1280.0, 720.0), 0.4);
        assert!(
            ((b.x - a.x) - 0.794).abs() < 0.01 && ((a.y - b.y) - 0.447).abs() < 0.01,
            "{a} {b}"
        );
        assert!(a.z.abs() < 1e-6);
    }

    #[test]
    fn moving_in_xy_keeps_height_and_orientation() {
        let cam = Camera::home(&CameraSpec::default());
        let moved = cam.moved_to_xy(0.1, -0.05);
        assert_eq!(moved.position(), Point3::new(0.1, -0.05, 0.4));
        assert_eq!(moved.world_from_camera.rotation, cam.world_from_camera.rotation);
        let (uv, _) = moved.project_world(&Point3::new(0.1, -0.05, 0.0)).unwrap();
        assert!((uv - Point2::new(640.0, 360.0)).norm() < 1e-4);
    }

    #[test]
    fn centred_region_is_the_224_block() {
        let r = Region::centred(&k(), 224);
        assert_eq!(
            r,
            Region {
                x: 528,
                y: 248,
                width: 224,
                height: 224
            }
        );
    }
}
