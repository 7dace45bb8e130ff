//! Labels by physics, as Jacquard made its own: candidate grasps sampled from the true geometry
//! of the visible objects are executed, each in its own copy of the settled world, by the same
//! gripper and the same eq. 1-3 as a trial; those that lift their object are the positives.
//!
//! A candidate on object `o`: a centre drawn from the pixels inside `o`'s mask (its outline
//! eroded by one pixel, so the centre is on the object), a closing angle drawn uniformly from
//! [0, pi), the centre moved to the middle of the object's extent along that line (a person
//! grasps across an object, not off its middle); the jaw size is the pad width in pixels at
//! the centre's depth, and the object's extent along the line under the whole jaw, with the
//! centre at its middle, what the fingers must clear. Its opening is that extent plus the
//! finger clearance ([`crate::grasp::FINGER_CLEARANCE`]), the opening it is executed with.
//! Objects wider than the stroke along the line are drawn again (up to eight times): they
//! cannot close on anything and would only add executions that teach nothing. Every labelled
//! object gets the same number of candidates, so a pile's objects are labelled alike.

use super::views::Shot;
use crate::camera::sensor::CalibrationError;
use crate::execution::{lifts, Workspace};
use crate::grasp::{to_gripper, ImageGrasp, WidthAngleMap, FINGER_CLEARANCE};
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

/// A candidate grasp on `object` for pads `pad_width` metres wide, image pixels, or none when
/// its mask gave no usable line. Its width is the object's extent under the pads (see
/// [`label`] for the opening it is executed with).
pub fn candidate(shot: &Shot, object: u32, pad_width: f32, rng: &mut Rng) -> Option<ImageGrasp> {
    let pixels = pixels_of(shot, object);
    candidate_in(shot, object, &interior(shot, object, &pixels), &pixels, pad_width, rng)
}

/// The object id at image pixel (x, y); 0 (the table) outside the image.
fn id_at(shot: &Shot, x: i64, y: i64) -> u32 {
    let n = shot.size as i64;
    if x < 0 || y < 0 || x >= n || y >= n {
        0
    } else {
        shot.ids[(y * n + x) as usize]
    }
}

/// Pixels of `object`, as indices into the image.
fn pixels_of(shot: &Shot, object: u32) -> Vec<usize> {
    (0..shot.ids.len()).filter(|&k| shot.ids[k] == object).collect()
}

/// Of the object's `pixels`, those whose four neighbours are also `object` (its mask eroded by
/// one pixel): where a candidate's centre may be drawn. The same for every candidate on it.
fn interior(shot: &Shot, object: u32, pixels: &[usize]) -> Vec<usize> {
    let n = shot.size as i64;
    pixels
        .iter()
        .copied()
        .filter(|&k| {
            let (x, y) = ((k as i64) % n, (k as i64) / n);
            [(-1, 0), (1, 0), (0, -1), (0, 1)]
                .iter()
                .all(|&(dx, dy)| id_at(shot, x + dx, y + dy) == object)
        })
        .collect()
}

/// [`candidate`] with the object's [`interior`] and pixels already found.
fn candidate_in(
    shot: &Shot,
    object: u32,
    inside: &[usize],
    pixels: &[usize],
    pad_width: f32,
    rng: &mut Rng,
) -> Option<ImageGrasp> {
    let n = shot.size as i64;
    let at = |x: i64, y: i64| id_at(shot, x, y);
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
    if ahead + behind < 2.0 {
        return None;
    }
    let mid = (ahead - behind) / 2.0;
    let (x1, y1) = (x0 + mid * c, y0 + mid * s);
    let depth = shot.depth_at(x1, y1);
    if depth <= 0.0 {
        return None;
    }
    let jaw = pad_width * shot.fx() / depth;
    // The object's extent along the line wherever a pad lies across it: a gripper opens to
    // clear all of it, and MGA looks for the fingers along the rectangle's whole short sides.
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for &k in pixels {
        let (dx, dy) = ((k % n as usize) as f32 + 0.5 - x1, (k / n as usize) as f32 + 0.5 - y1);
        if (-dx * s + dy * c).abs() <= jaw / 2.0 {
            let along = dx * c + dy * s;
            (lo, hi) = (lo.min(along - 0.5), hi.max(along + 0.5));
        }
    }
    // Centred on that extent, which must still be on the object (the depth the arm aims by).
    let (x, y) = (x1 + (lo + hi) / 2.0 * c, y1 + (lo + hi) / 2.0 * s);
    if at(x.floor() as i64, y.floor() as i64) != object || shot.depth_at(x, y) <= 0.0 {
        return None;
    }
    Some(ImageGrasp {
        x,
        y,
        w: hi - lo,
        h: jaw,
        theta,
        quality: 1.0,
    })
}

/// Draws of a candidate before one that fits the stroke is given up: drawing costs no physics,
/// and under 3 cm pads most directions across a 6-8 cm object need more than the stroke.
const REDRAWS: usize = 8;

/// Tries `per_object` candidates on each of `objects` and keeps those that lift their object.
/// A candidate's opening is its object's extent under the pads along the drawn line plus
/// [`FINGER_CLEARANCE`], at most the stroke: the opening the gripper is commanded with, the
/// width convention a detector trained on the labels decodes to. An object wider than the
/// stroke along the line is drawn again ([`REDRAWS`] times at most). `pile` is not changed: each
/// candidate runs in a copy of its world.
pub fn label(
    pile: &Pile,
    shot: &Shot,
    objects: &[u32],
    per_object: u32,
    gripper: &GripperSpec,
    workspace: &Workspace,
    rng: &mut Rng,
) -> Labels {
    let mut labels = Labels::default();
    // Labels are about the grasp, not the robot: the camera pose is known exactly.
    let exact = CalibrationError {
        translation: Vector3::zeros(),
        yaw: 0.0,
    };
    let command_of = |g: &ImageGrasp| {
        to_gripper(
            &shot.to_camera(g),
            shot.depth_at(g.x, g.y),
            &shot.pose.camera,
            &exact,
            &WidthAngleMap::default(),
        )
    };
    for &object in objects {
        let pixels = pixels_of(shot, object);
        let inside = interior(shot, object, &pixels);
        for _ in 0..per_object {
            let Some((g, command)) = (0..REDRAWS).find_map(|_| {
                let g = candidate_in(shot, object, &inside, &pixels, gripper.pad_width, rng)?;
                let extent = command_of(&g).width;
                if !(extent > 0.0 && extent <= gripper.stroke) {
                    return None;
                }
                let opening = (extent + FINGER_CLEARANCE).min(gripper.stroke);
                let g = ImageGrasp {
                    w: g.w * opening / extent,
                    ..g
                };
                Some((g, command_of(&g)))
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
    }
    labels
}
