//! The sensor model: what a RealSense D435 makes of exact rendered depth, and the hole filling
//! the paper applies before grasping.
//!
//! In order: occlusion-edge dropouts (stereo matching fails beside depth steps; the pixel on the
//! far side reads 0 with probability `edge_dropout`), axial Gaussian noise with standard
//! deviation `noise_at_400mm * (z / 0.4)^2` (stereo depth error grows with z^2), quantisation to
//! `quantisation` metres. All draws come from the view's own seed.

use crate::rng::{rng_for, Stream};
use crate::scene::SensorSpec;
use nalgebra::Vector3;
use pmsgp_kernels::depth_noise::{self, DepthNoise};
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;

/// The depth a policy reads, from exact rendered depth: the sensor model ([`apply`]), then the
/// paper's hole filling where the scene asks for it ([`fill_holes`]). Every view a policy or
/// the Python API sees goes through this one function, numbered `view` within the trial.
pub fn read(spec: &SensorSpec, depth: &mut [f32], width: usize, seed: u64, view: u64) {
    apply(spec, depth, width, seed, view);
    if spec.fill_holes {
        fill_holes(depth, width);
    }
}

/// Applies noise, dropouts and quantisation to `depth` (row-major, `width` wide; 0 = no
/// reading) in place. `view` numbers the rendered view so every view has its own noise. The
/// per-pixel work is `pmsgp_kernels::depth_noise` (an optimised crate in every profile).
pub fn apply(spec: &SensorSpec, depth: &mut [f32], width: usize, seed: u64, view: u64) {
    if !spec.enabled {
        return;
    }
    let noise = DepthNoise {
        edge_step: spec.edge_step,
        edge_dropout: spec.edge_dropout,
        noise_at_400mm: spec.noise_at_400mm,
        quantisation: spec.quantisation,
    };
    depth_noise::apply(&noise, depth, width, &mut rng_for(seed, Stream::Sensor, view));
}

/// Fills holes (depth 0) from their farthest valid 4-neighbour, growing inwards from each
/// hole's border (RealSense's "farthest from around" hole filling, run to completion). The
/// farthest neighbour is the background side of an occlusion edge, so filling never invents an
/// obstacle in front of the scene. An image without any valid pixel is left as it is.
pub fn fill_holes(depth: &mut [f32], width: usize) {
    let height = depth.len() / width.max(1);
    let neighbours = |k: usize| {
        let (i, j) = (k % width, k / width);
        let mut v = [usize::MAX; 4];
        if i > 0 {
            v[0] = k - 1;
        }
        if i + 1 < width {
            v[1] = k + 1;
        }
        if j > 0 {
            v[2] = k - width;
        }
        if j + 1 < height {
            v[3] = k + width;
        }
        v
    };
    let mut queue: VecDeque<usize> = (0..depth.len())
        .filter(|&k| depth[k] <= 0.0 && neighbours(k).iter().any(|&n| n != usize::MAX && depth[n] > 0.0))
        .collect();
    let mut queued = vec![false; depth.len()];
    for &k in &queue {
        queued[k] = true;
    }
    while let Some(k) = queue.pop_front() {
        let fill = neighbours(k)
            .iter()
            .filter(|&&n| n != usize::MAX)
            .map(|&n| depth[n])
            .fold(0.0, f32::max);
        depth[k] = fill;
        for n in neighbours(k) {
            if n != usize::MAX && depth[n] <= 0.0 && !queued[n] {
                queued[n] = true;
                queue.push_back(n);
            }
        }
    }
}

/// The camera-to-gripper calibration error of one trial: where execution believes the camera
/// is, minus where it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CalibrationError {
    pub translation: Vector3<f32>,
    /// Rotation about the optical axis, radians.
    pub yaw: f32,
}

impl CalibrationError {
    /// Draws trial `trial`'s error from the experiment seed.
    pub fn sample(spec: &SensorSpec, seed: u64, trial: u64) -> Self {
        let mut rng = rng_for(seed, Stream::Calibration, trial);
        let mut n = || -> f32 { StandardNormal.sample(&mut rng) };
        let translation = Vector3::new(n(), n(), n()) * spec.calibration_translation;
        let yaw = n() * spec.calibration_yaw_deg.to_radians();
        CalibrationError { translation, yaw }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(d: f32, w: usize, h: usize) -> Vec<f32> {
        vec![d; w * h]
    }

    #[test]
    fn noise_is_about_1_mm_at_0_4_m_and_grows_with_z_squared() {
        let spec = SensorSpec {
            quantisation: 0.0,
            ..SensorSpec::default()
        };
        let std = |z: f32| {
            let mut d = plane(z, 200, 200);
            apply(&spec, &mut d, 200, 1, 0);
            let mean = d.iter().sum::<f32>() / d.len() as f32;
            assert!((mean - z).abs() < 2e-4, "noise is biased: {mean} vs {z}");
            (d.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / d.len() as f32).sqrt()
        };
        let s4 = std(0.4);
        let s8 = std(0.8);
        assert!((s4 - 0.001).abs() < 5e-5, "sigma at 0.4 m: {s4}");
        assert!((s8 / s4 - 4.0).abs() < 0.2, "sigma ratio 0.8 m / 0.4 m: {}", s8 / s4);
    }

    #[test]
    fn depth_is_quantised_to_1_mm() {
        let mut d = plane(0.4003, 50, 50);
        apply(&SensorSpec::default(), &mut d, 50, 2, 0);
        for z in d {
            let mm = z * 1000.0;
            assert!((mm - mm.round()).abs() < 1e-3, "{z} is not a whole millimetre");
        }
    }

    #[test]
    fn dropouts_fall_on_the_far_side_of_depth_steps_only() {
        // A box (0.35 m) on a table (0.40 m): the step is at column 20.
        let (w, h) = (40, 30);
        let mut d: Vec<f32> = (0..w * h).map(|k| if k % w < 20 { 0.35 } else { 0.40 }).collect();
        let spec = SensorSpec {
            edge_dropout: 1.0,
            ..SensorSpec::default()
        };
        apply(&spec, &mut d, w, 3, 0);
        for j in 0..h {
            for i in 0..w {
                let dropped = d[j * w + i] == 0.0;
                assert_eq!(dropped, i == 20, "pixel ({i}, {j})");
            }
        }
    }

    #[test]
    fn the_sensor_is_seeded_per_view() {
        let spec = SensorSpec::default();
        let run = |view| {
            let mut d = plane(0.4, 30, 30);
            apply(&spec, &mut d, 30, 9, view);
            d
        };
        assert_eq!(run(0), run(0));
        assert_ne!(run(0), run(1));
    }

    #[test]
    fn off_switch_leaves_depth_exact() {
        let mut d = plane(0.4003, 10, 10);
        apply(
            &SensorSpec {
                enabled: false,
                ..SensorSpec::default()
            },
            &mut d,
            10,
            1,
            0,
        );
        assert!(d.iter().all(|&z| z == 0.4003));
    }

    #[test]
    fn holes_fill_from_the_farthest_neighbour_and_leave_no_zero() {
        let w = 5;
        #[rustfmt::skip]
        let mut d = vec![
            0.30, 0.30, 0.0, 0.40, 0.40,
            0.30, 0.30, 0.0, 0.40, 0.40,
            0.30, 0.0,  0.0, 0.0,  0.40,
        ];
        fill_holes(&mut d, w);
        assert!(d.iter().all(|&z| z > 0.0));
        // Between the near box (0.30) and the table (0.40) the hole takes the table's depth.
        assert_eq!(d[2], 0.40);
        assert_eq!(d[7], 0.40);
        // Valid pixels are untouched.
        assert_eq!(d[0], 0.30);
        assert_eq!(d[4], 0.40);
    }

    #[test]
    fn an_image_without_valid_depth_stays_empty() {
        let mut d = vec![0.0; 12];
        fill_holes(&mut d, 4);
        assert!(d.iter().all(|&z| z == 0.0));
    }

    #[test]
    fn calibration_error_is_small_seeded_and_per_trial() {
        let spec = SensorSpec::default();
        let a = CalibrationError::sample(&spec, 1, 0);
        assert_eq!(a, CalibrationError::sample(&spec, 1, 0));
        assert_ne!(a, CalibrationError::sample(&spec, 1, 1));
        assert!(a.translation.norm() < 0.02 && a.yaw.abs() < 0.05);
    }
}
