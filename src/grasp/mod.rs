//! Grasps: the planar image grasp a policy plans, and its conversion into a gripper command by
//! the paper's eq. 1-3.
//!
//! - Eq. 1: the grasp centre (x, y) and the depth d there deproject through the intrinsics to the
//!   camera-frame point (x_c, y_c, z_c).
//! - Eq. 2: (x_r, y_r, z_r) = T_rc (x_c, y_c, z_c). In the simulation the gripper is commanded in
//!   the world frame, so T_rc is the camera's pose as execution believes it: the true pose
//!   composed with the trial's calibration error ([`CalibrationError`]). A policy never sees the
//!   error; a grasp lands off by it, as on the real robot.
//! - Eq. 3: (w_r, theta_r) = P_ri(w, theta), a linear map: metric width w x d / f_x, scaled and
//!   offset ([`WidthAngleMap`]); the image angle becomes a yaw about the world z axis.

use crate::camera::sensor::CalibrationError;
use crate::camera::Camera;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;

/// How much wider than its object a grasp rectangle is, metres, both sides together: the
/// finger clearance of the learned chain's one width convention (ARCHITECTURE.md, "Widths").
/// A dataset label's opening is its object's extent plus this, the opening the gripper was
/// commanded with when the label was made; the antipodal detector decodes its widths the same
/// way; MGA looks for the fingers at the rectangle's short sides, which then lie 1 cm off the
/// object, beside it. Measured on the committed split before this convention (labels at the
/// bare extent): 0 of 193 positives on aligned images passed MGA, 118 with 1 cm added and 167
/// with 2 cm. The executor opens a further `GripperSpec::opening_margin` for every grasp alike.
pub const FINGER_CLEARANCE: f32 = 0.02;

/// A planar grasp rectangle in image coordinates, as GR-ConvNet-style detectors give it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct ImageGrasp {
    /// Centre, continuous pixel coordinates.
    pub x: f32,
    pub y: f32,
    /// Opening of the jaws (the rectangle's extent along the closing direction), pixels.
    pub w: f32,
    /// Extent across it (the finger pads), pixels.
    pub h: f32,
    /// Direction of closing in the image, radians from the image x axis towards the image y
    /// axis (down). A grasp is the same at theta and theta + pi.
    pub theta: f32,
    /// The planner's quality for it, in [0, 1].
    pub quality: f32,
}

/// What execution is told: where the finger-tip centre goes, how wide to open, which way to
/// close. Top-down only, so the orientation is one yaw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct GripperCommand {
    /// Target of the finger-tip centre in the world, metres (z: the surface at the grasp centre).
    pub position: [f32; 3],
    /// Jaw opening, metres.
    pub width: f32,
    /// Closing direction as a yaw about world z, radians in (-pi/2, pi/2].
    pub yaw: f32,
}

/// P_ri of eq. 3: the linear adjustment between the image rectangle and the gripper's stroke and
/// rotation, as the paper's operators tune it by hand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WidthAngleMap {
    pub width_scale: f32,
    /// Added after scaling, metres.
    pub width_offset: f32,
    /// Added to the yaw, radians.
    pub yaw_offset: f32,
}

impl Default for WidthAngleMap {
    fn default() -> Self {
        WidthAngleMap {
            width_scale: 1.0,
            width_offset: 0.0,
            yaw_offset: 0.0,
        }
    }
}

/// Wraps an angle of a symmetric grasp into (-pi/2, pi/2].
pub fn wrap_half_turn(a: f32) -> f32 {
    use std::f32::consts::PI;
    let mut a = a.rem_euclid(PI);
    if a > PI / 2.0 {
        a -= PI;
    }
    a
}

/// The camera pose execution believes in: the true one with the calibration error applied in
/// the camera's own frame.
pub fn believed_camera(camera: &Camera, error: &CalibrationError) -> Camera {
    let offset = Isometry3::from_parts(
        Translation3::from(error.translation),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), error.yaw),
    );
    Camera {
        intrinsics: camera.intrinsics,
        world_from_camera: camera.world_from_camera * offset,
    }
}

/// Eq. 1-3: the image grasp at depth `depth` (metres, the depth image at the grasp centre) seen
/// by `camera` to a gripper command, through the calibration `error` and the map `p`.
pub fn to_gripper(
    g: &ImageGrasp,
    depth: f32,
    camera: &Camera,
    error: &CalibrationError,
    p: &WidthAngleMap,
) -> GripperCommand {
    let believed = believed_camera(camera, error);
    let centre = believed.deproject_world(&Point2::new(g.x, g.y), depth);
    // The closing direction: an image vector turned into the world through the camera's rotation.
    let dir_cam = Vector3::new(g.theta.cos(), g.theta.sin(), 0.0);
    let dir_world = believed.world_from_camera.rotation * dir_cam;
    let yaw = wrap_half_turn(dir_world.y.atan2(dir_world.x) + p.yaw_offset);
    let width = g.w * depth / camera.intrinsics.fx * p.width_scale + p.width_offset;
    GripperCommand {
        position: [centre.x, centre.y, centre.z],
        width,
        yaw,
    }
}

/// The world point a command aims at.
pub fn target(c: &GripperCommand) -> Point3<f32> {
    Point3::from(c.position)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::CameraSpec;
    use std::f32::consts::FRAC_PI_2;

    fn exact() -> CalibrationError {
        CalibrationError {
            translation: Vector3::zeros(),
            yaw: 0.0,
        }
    }

    fn grasp(x: f32, y: f32, w: f32, theta: f32) -> ImageGrasp {
        ImageGrasp {
            x,
            y,
            w,
            h: 20.0,
            theta,
            quality: 1.0,
        }
    }

    #[test]
    fn a_grasp_on_a_projected_point_aims_back_at_that_point() {
        let cam = Camera::home(&CameraSpec::default()).moved_to_xy(0.05, -0.03);
        let p = Point3::new(0.12, 0.04, 0.03);
        let (uv, d) = cam.project_world(&p).unwrap();
        let c = to_gripper(
            &grasp(uv.x, uv.y, 60.0, 0.0),
            d,
            &cam,
            &exact(),
            &WidthAngleMap::default(),
        );
        assert!((target(&c) - p).norm() < 1e-5, "{:?} vs {p}", c.position);
    }

    #[test]
    fn width_is_pixels_times_depth_over_focal_length() {
        let cam = Camera::home(&CameraSpec::default());
        let c = to_gripper(
            &grasp(640.0, 360.0, 100.0, 0.0),
            0.4,
            &cam,
            &exact(),
            &WidthAngleMap::default(),
        );
        assert!((c.width - 0.4 * 100.0 / 645.0).abs() < 1e-6);
        let tuned = WidthAngleMap {
            width_scale: 1.1,
            width_offset: 0.005,
            yaw_offset: 0.0,
        };
        let c2 = to_gripper(&grasp(640.0, 360.0, 100.0, 0.0), 0.4, &cam, &exact(), &tuned);
        assert!((c2.width - (c.width * 1.1 + 0.005)).abs() < 1e-6);
    }

    #[test]
    fn image_angles_become_world_yaws() {
        let cam = Camera::home(&CameraSpec::default());
        let yaw = |theta| {
            to_gripper(
                &grasp(640.0, 360.0, 50.0, theta),
                0.4,
                &cam,
                &exact(),
                &WidthAngleMap::default(),
            )
            .yaw
        };
        // Image x is world +x; image y (down) is world -y.
        assert!(yaw(0.0).abs() < 1e-6);
        assert!((yaw(FRAC_PI_2).abs() - FRAC_PI_2).abs() < 1e-6);
        assert!(
            (yaw(0.3) + 0.3).abs() < 1e-6,
            "a clockwise image angle is a negative yaw"
        );
        // Symmetric: theta and theta + pi are one grasp.
        assert!((yaw(0.3) - yaw(0.3 + std::f32::consts::PI)).abs() < 1e-5);
    }

    #[test]
    fn calibration_error_moves_the_target_by_about_its_size() {
        let cam = Camera::home(&CameraSpec::default());
        let err = CalibrationError {
            translation: Vector3::new(0.002, -0.001, 0.0),
            yaw: 0.0,
        };
        let g = grasp(640.0, 360.0, 50.0, 0.0);
        let a = to_gripper(&g, 0.4, &cam, &exact(), &WidthAngleMap::default());
        let b = to_gripper(&g, 0.4, &cam, &err, &WidthAngleMap::default());
        let shift = target(&b) - target(&a);
        // The error is in the camera frame, whose y is world -y.
        assert!((shift - Vector3::new(0.002, 0.001, 0.0)).norm() < 1e-6, "{shift}");
    }

    #[test]
    fn wrap_half_turn_stays_in_range() {
        for a in [-7.0f32, -1.6, -0.2, 0.0, 1.57, 1.6, 3.2, 10.0] {
            let w = wrap_half_turn(a);
            assert!(w > -FRAC_PI_2 - 1e-6 && w <= FRAC_PI_2 + 1e-6, "{a} -> {w}");
            let d = (w - a).rem_euclid(std::f32::consts::PI);
            assert!(
                d < 1e-4 || (std::f32::consts::PI - d) < 1e-4,
                "{a} -> {w} is not a half-turn multiple"
            );
        }
    }
}
