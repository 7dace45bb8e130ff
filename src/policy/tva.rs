//! Top View Alignment (paper section IV-A, DESIGN.md "PSP"): bring the camera straight above
//! the pile's topmost point in three moves.
//!
//! 1. **Global**: in the full home view, the pixel of minimum valid depth; its point (eq. 1) is
//!    brought under the image centre by moving the camera in x/y.
//! 2. **Local**, twice: the same search in the central block only (rendered as a region), and a
//!    move; the last view rendered, V''', is the aligned one. It is rendered as the `context`
//!    square around the block: the detector sees the block, but the fingers of a grasp centred
//!    in it land up to about 150 pixels from its centre, and MGA and OGR must see the mask and
//!    the depth there (ARCHITECTURE.md, "PMSGP": with the block alone, a finger beyond its edge
//!    passed both tests unseen and OGR cut the object's extent at the edge).
//!
//! Depth outside the working range (nearer than `min_depth`, or within `table_margin` of the
//! table, whose depth the robot knows from its own camera height) is ignored; when nothing is
//! left in the global view, the pile is reported cleared.

use super::{Observation, View};
use crate::camera::Region;
use crate::error::Result;
use nalgebra::Point2;
use serde::Serialize;

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TvaSpec {
    /// Side of the central block of the local alignments, pixels. Default 224.
    pub block: u32,
    /// Nearest depth taken seriously, metres. Default 0.10.
    pub min_depth: f32,
    /// Depth within this of the table's is the table, metres. Default 0.008.
    pub table_margin: f32,
    /// Local alignments after the global one. Default 2.
    pub local_steps: u32,
    /// Side of the square V''' is rendered as, around the block, pixels (at most the image's
    /// height). Default 512: a finger lands at most half the opening plus the finger's
    /// thickness from the grasp's centre (the xArm's 84 mm stroke, the 10 mm opening margin
    /// and 10 mm fingers: 57 mm, 123 px at 0.30 m with fx 645), and the centre lies in the
    /// block, up to 112 px from its middle along an axis, so 2 x (112 + 123) plus some slack.
    pub context: u32,
}

impl Default for TvaSpec {
    fn default() -> Self {
        TvaSpec {
            block: 224,
            min_depth: 0.10,
            table_margin: 0.008,
            local_steps: 2,
            context: 512,
        }
    }
}

/// The pixel (full-image coordinates, its centre) of minimum depth within the working range.
fn topmost(view: &View, spec: &TvaSpec) -> Option<(Point2<f32>, f32)> {
    let table = view.camera.position().z;
    let w = view.width();
    view.depth
        .iter()
        .enumerate()
        .filter(|(_, &d)| d >= spec.min_depth && d < table - spec.table_margin)
        .min_by(|a, b| a.1.total_cmp(b.1).then(a.0.cmp(&b.0)))
        .map(|(k, &d)| {
            let uv = Point2::new(
                (k % w) as f32 + 0.5 + view.region.x as f32,
                (k / w) as f32 + 0.5 + view.region.y as f32,
            );
            (uv, d)
        })
}

/// Aligns the camera; returns V''' as the `context` square centred on the image (the central
/// block is its middle), or `None` when nothing stands above the table. The local searches look
/// in the block only; the last view is rendered at the context's size instead of the block's.
pub fn align(obs: &mut Observation, spec: &TvaSpec) -> Result<Option<View>> {
    let view = obs.render_full()?.clone();
    let Some((uv, d)) = topmost(&view, spec) else {
        return Ok(None);
    };
    let p = view.camera.deproject_world(&uv, d);
    obs.move_camera_to(p.x, p.y);
    let k = obs.camera().intrinsics;
    let block = Region::centred(&k, spec.block);
    let context = Region::centred(&k, spec.context.max(spec.block));
    let mut left = spec.local_steps;
    let mut view = obs.render(if left == 0 { context } else { block })?.clone();
    while left > 0 {
        let Some((uv, d)) = topmost(&view, spec) else {
            // Nothing in the block's working range (a sensor dropout): V''' is this pose's.
            return Ok(Some(obs.render(context)?.clone()));
        };
        let p = view.camera.deproject_world(&uv, d);
        obs.move_camera_to(p.x, p.y);
        left -= 1;
        view = obs.render(if left == 0 { context } else { block })?.clone();
    }
    Ok(Some(view))
}
