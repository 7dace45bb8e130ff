//! The gripper pads' contact patch: what lets a pad resist an object turning about the closing
//! axis.
//!
//! rapier's friction model (the default `Simplified` one) solves, per group of up to four
//! contact points of a manifold, one tangential friction constraint at the group's centre and
//! one *twist* constraint about the normal, whose limit is the friction coefficient times the
//! sum of each point's normal impulse times its distance from that centre. A pad pressed on a
//! round or edged object touches it at one point, or two a millimetre apart: the lever arm is
//! zero, and an object gripped off its centre of mass pivots out of the jaws however hard they
//! squeeze (measured: four of six losses in a snack pile pivoted with |w . closing axis| 0.84-0.99).
//! A real rubber pad is flattened into a patch of finite radius whose friction resists that
//! torque, which is what MuJoCo's torsional friction (`condim` 4, default coefficient 0.005 m) and
//! PhysX's `torsionalPatchRadius` model.
//!
//! This hook does the same inside rapier's own model: a pad's manifold whose points lie closer
//! together than the patch is given `points` solver contacts on a ring about their centre, in the
//! pad's plane and inside the pad's face, each a copy of the nearest original (its depth,
//! friction and warm start), so the normal force is shared among them and the twist limit gets
//! its lever arm. The ring's radius is the one whose twist limit equals the Hertzian patch's:
//! a contact of radius `a` under a parabolic pressure resists a torque of (3 pi / 16) mu N a, and
//! a ring of radius r with equal shares resists mu N r.

use nalgebra::{Point3, Vector3};
use rapier3d::prelude::*;

/// Bit of a collider's `user_data`, above the 32 bits of its object id, marking a gripper pad.
pub const PAD_FLAG: u128 = 1 << 64;

/// The pads' contact patch, passed per grasp step (see [`super::GraspStep`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PadPatch {
    /// Radius of the flattened patch, metres.
    pub radius: f32,
    /// Solver contacts on the ring; 1 leaves rapier's manifolds as they are.
    pub points: u32,
}

impl PadPatch {
    /// Radius of the ring whose twist friction equals a Hertzian patch of `radius`.
    pub fn ring_radius(&self) -> f32 {
        3.0 * std::f32::consts::PI / 16.0 * self.radius
    }
}

/// The hook rapier calls for every manifold of a collider marked with
/// `ActiveHooks::MODIFY_SOLVER_CONTACTS` (the pads).
pub(super) struct PadHooks(pub PadPatch);

impl PhysicsHooks for PadHooks {
    fn modify_solver_contacts(&self, ctx: &mut ContactModificationContext) {
        let patch = self.0;
        if patch.points < 2 || patch.radius <= 0.0 || ctx.solver_contacts.is_empty() {
            return;
        }
        let is_pad = |h: ColliderHandle| ctx.colliders.get(h).is_some_and(|c| c.user_data & PAD_FLAG != 0);
        let pad = if is_pad(ctx.collider1) {
            ctx.collider1
        } else if is_pad(ctx.collider2) {
            ctx.collider2
        } else {
            return;
        };
        let Some(collider) = ctx.colliders.get(pad) else { return };
        let Some(cuboid) = collider.shape().as_cuboid() else {
            return;
        };
        let pose = *collider.position();
        // The pad's face is the finger box's face across its local x (the closing axis); a
        // contact on the tip or the sides keeps rapier's points.
        let closing = pose.rotation * Vector3::x();
        if ctx.normal.dot(&closing).abs() < std::f32::consts::FRAC_1_SQRT_2 {
            return;
        }
        let n = ctx.solver_contacts.len() as f32;
        let centre = ctx
            .solver_contacts
            .iter()
            .fold(Vector3::zeros(), |a, c| a + c.point.coords / n);
        let ring = patch.ring_radius();
        let spread = ctx
            .solver_contacts
            .iter()
            .map(|c| (c.point.coords - centre).norm())
            .fold(0.0, f32::max);
        if spread >= ring {
            return;
        }
        // Ring points in the pad's plane (its local y: across the pad, z: along the finger),
        // kept on the face.
        let local_centre = pose.inverse_transform_point(&Point3::from(centre));
        let half = cuboid.half_extents;
        let originals = std::mem::take(ctx.solver_contacts);
        for j in 0..patch.points {
            let phi = std::f32::consts::TAU * j as f32 / patch.points as f32;
            let y = (local_centre.y + ring * phi.cos()).clamp(-half.y, half.y);
            let z = (local_centre.z + ring * phi.sin()).clamp(-half.z, half.z);
            let on_face = pose * Point3::new(local_centre.x, y, z);
            // On the contact's plane through the centre (normal to the manifold's normal, which
            // may lean off the closing axis): the depth and the lever arm are the contact's.
            let offset = on_face.coords - centre;
            let point = Point3::from(centre + offset - *ctx.normal * offset.dot(ctx.normal));
            let nearest = originals
                .iter()
                .min_by(|a, b| (a.point - point).norm().total_cmp(&(b.point - point).norm()))
                .copied();
            if let Some(mut c) = nearest {
                c.point = point;
                ctx.solver_contacts.push(c);
            }
        }
    }
}

/// How many solver contacts stand for each point of `manifold` (the patch's ring points share
/// their original's id, and rapier writes back only the last one's impulse): 1 for a point the
/// hook left alone or that is not active.
pub(super) fn shares(manifold: &ContactManifold, point: usize) -> f32 {
    let n = manifold
        .data
        .solver_contacts
        .iter()
        .filter(|c| c.contact_id[0] as usize == point)
        .count();
    n.max(1) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ring_resists_what_a_hertzian_patch_resists() {
        let p = PadPatch {
            radius: 0.005,
            points: 4,
        };
        // (3 pi / 16) a: 2.95 mm for a 5 mm patch.
        assert!((p.ring_radius() - 0.002945).abs() < 1e-5);
    }
}
