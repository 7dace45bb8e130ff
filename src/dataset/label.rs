//! Labels by physics, as Jacquard made its own: candidate grasps sampled from the true geometry
//! of the visible objects are executed, each in its own copy of the settled world, by the same
//! gripper and the same eq. 1-3 as a trial; those that lift their object are the positives.
//!
//! A candidate on object `o`: a centre drawn from the pixels inside `o`'s mask (its outline
//! eroded by one pixel, so the centre is on the object), a closing angle drawn uniformly from
//! [0, pi), the opening the object's extent along that line through the centre, and the centre
//! moved to the middle of that extent (a person grasps across an object, not off its middle).
//! The jaw size is the pad width in pixels at the centre's depth. Candidates wider than the
//! stroke are drawn again (up to three times): they cannot close on anything and would only
//! add executions that teach nothing.

use super::views::Shot;
use crate::camera::sensor::CalibrationError;
use crate::execution::{lifts, Workspace};
use crate::grasp::{to_gripper, ImageGrasp, WidthAngleMap};
use crate::pile::Pile;
use crate::rng::Rng;
use crate::scene::GripperSpec;
use nalgebra::Vector3;
use rand::Rng as _;

/// What labelling one image found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Labels {
    /// The rectangles that lifted their object, image pixels.
    pub positives: Vec<ImageGrasp>,
    /// Candidates executed.
    pub tried: u32,
    /// Executions whose physics blew up (counted as failures).
    pub faults: u32,
}

/// A candidate grasp on `object`, image pixels, or none when its mask gave no usable line.
pub fn candidate(shot: &Shot, object: u32, rng: &mut Rng) -> Option<ImageGrasp> {
    candidate_in(shot, object, &interior(shot, object), rng)
}

/// Pixels of `object` whose four neighbours are also `object` (its mask eroded by one pixel):
/// where a candidate's centre may be drawn. The same for every candidate on the object.
fn interior(shot: &Shot, object: u32) -> Vec<usize> {
    let n = shot.size as i64;
    let at = |x: i64, y: i64| -> u32 {
        if x < 0 || y < 0 || x >= n || y >= n {
            0
        } else {
            shot.ids[(y * n + x) as usize]
        }
    };
    (0..shot.ids.len())
        .filter(|&k| {
            let (x, y) = ((k as i64) % n, (k as i64) / n);
            at(x, y) == object
                && at(x - 1, y) == object
                && at(x + 1, y) == object
                && at(x, y - 1) == object
                && at(x, y + 1) == object
        })
        .collect()
}

/// [`candidate`] with the object's [`interior`] already found.
fn candidate_in(shot: &Shot, object: u32, inside: &[usize], rng: &mut Rng) -> Option<ImageGrasp> {
    let n = shot.size as i64;
    let at = |x: i64, y: i64| -> u32 {
        if x < 0 || y < 0 || x >= n || y >= n {
            0
        } else {
            shot.ids[(y * n + x) as usize]
        }
    };
    if inside.is_empty() {
        return None;
    }
    let k = inside[rng.random_range(0..inside.len())];
    let (x0, y0) = ((k % n as usize) as f32 + 0.5, (k / n as usize) as f32 + 0.5);
    let theta: f32 = rng.random_range(0.0..std::f32::consts::PI);
    let (c, s) = (theta.cos(), theta.sin());
    // March from the centre both ways until the line leaves the object (or the image).
    let reach = |sign: f32| -> f32 {
        let mut t = 0.0f32;
        loop {
            let (x, y) = (x0 + sign * (t + 0.5) * c, y0 + sign * (t + 0.5) * s);
            if at(x.floor() as i64, y.floor() as i64) != object {
                return t;
            }
            t += 0.5;
        }
    };
    let (ahead, behind) = (reach(1.0), reach(-1.0));
    let opening = ahead + behind;
    if opening < 2.0 {
        return None;
    }
    let mid = (ahead - behind) / 2.0;
    let (x, y) = (x0 + mid * c, y0 + mid * s);
    let depth = shot.depth_at(x, y);
    if depth <= 0.0 {
        return None;
    }
    Some(ImageGrasp {
        x,
        y,
        w: opening,
        h: 0.0,
        theta,
        quality: 1.0,
    })
}

/// Tries `count` candidates spread evenly over `objects` (in turn) and keeps those that lift
/// their object. `pile` is not changed: each candidate runs in a copy of its world.
pub fn label(
    pile: &Pile,
    shot: &Shot,
    objects: &[u32],
    count: u32,
    gripper: &GripperSpec,
    workspace: &Workspace,
    rng: &mut Rng,
) -> Labels {
    let mut labels = Labels::default();
    if objects.is_empty() {
        return labels;
    }
    // Labels are about the grasp, not the robot: the camera pose is known exactly.
    let exact = CalibrationError {
        translation: Vector3::zeros(),
        yaw: 0.0,
    };
    let interiors: Vec<Vec<usize>> = objects.iter().map(|&o| interior(shot, o)).collect();
    for k in 0..count {
        let i = k as usize % objects.len();
        let object = objects[i];
        let Some((g, command)) = (0..3).find_map(|_| {
            let g = candidate_in(shot, object, &interiors[i], rng)?;
            let depth = shot.depth_at(g.x, g.y);
            let command = to_gripper(
                &shot.to_camera(&g),
                depth,
                &shot.pose.camera,
                &exact,
                &WidthAngleMap::default(),
            );
            (command.width <= gripper.stroke).then(|| {
                let jaw = gripper.pad_width * shot.fx() / depth;
                (ImageGrasp { h: jaw, ..g }, command)
            })
        }) else {
            continue;
        };
        let mut world = pile.world.clone();
        let lifted = lifts(&mut world, &command, object, workspace, gripper);
        labels.tried += 1;
        if world.fault().is_some() {
            labels.faults += 1;
            continue;
        }
        if lifted {
            labels.positives.push(g);
        }
    }
    labels
}
