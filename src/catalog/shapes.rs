//! Geometry helpers for building objects: convex pieces, exact decompositions of solids of
//! revolution and shells, and the triangle meshes the renderer draws.

use crate::error::{Error, Result};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::shape::{Shape, SharedShape};
use std::f32::consts::TAU;

/// A triangle mesh in a part's frame: what the renderer draws.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VisualMesh {
    pub vertices: Vec<Point3<f32>>,
    pub indices: Vec<[u32; 3]>,
}

impl VisualMesh {
    /// Appends another mesh placed at `pose`.
    pub fn append(&mut self, pose: &Isometry3<f32>, vertices: &[Point3<f32>], indices: &[[u32; 3]]) {
        let base = self.vertices.len() as u32;
        self.vertices.extend(vertices.iter().map(|p| pose * p));
        self.indices
            .extend(indices.iter().map(|t| [t[0] + base, t[1] + base, t[2] + base]));
    }

    /// The mesh of a collision shape, tessellating curved primitives.
    pub fn of_shape(shape: &dyn Shape) -> VisualMesh {
        let mut mesh = VisualMesh::default();
        mesh.append_shape(&Isometry3::identity(), shape);
        mesh
    }

    fn append_shape(&mut self, pose: &Isometry3<f32>, shape: &dyn Shape) {
        if let Some(c) = shape.as_compound() {
            for (p, s) in c.shapes() {
                self.append_shape(&(pose * p), s.as_ref());
            }
        } else if let Some(s) = shape.as_cuboid() {
            let (v, i) = s.to_trimesh();
            self.append(pose, &v, &i);
        } else if let Some(s) = shape.as_ball() {
            let (v, i) = s.to_trimesh(16, 8);
            self.append(pose, &v, &i);
        } else if let Some(s) = shape.as_capsule() {
            let (v, i) = s.to_trimesh(16, 8);
            self.append(pose, &v, &i);
        } else if let Some(s) = shape.as_cylinder() {
            let (v, i) = s.to_trimesh(24);
            self.append(pose, &v, &i);
        } else if let Some(s) = shape.as_convex_polyhedron() {
            let (v, i) = s.to_trimesh();
            self.append(pose, &v, &i);
        } else if let Some(s) = shape.as_trimesh() {
            self.append(pose, s.vertices(), s.indices());
        }
    }
}

/// Convex pieces of a shape with their poses: what a compound is made of.
pub type Pieces = Vec<(Isometry3<f32>, SharedShape)>;

/// The convex hull of `points` as a shape. Fails only on degenerate (flat or repeated) input,
/// which for procedural objects is a bug and for imported meshes is reported by the caller.
pub fn hull(points: &[Point3<f32>]) -> Result<SharedShape> {
    SharedShape::convex_hull(points)
        .ok_or_else(|| Error::Internal(format!("degenerate convex hull of {} points", points.len())))
}

/// A ring of `n` points of radius `r` at height `z` (about the z axis).
pub fn circle(r: f32, z: f32, n: usize) -> impl Iterator<Item = Point3<f32>> {
    (0..n).map(move |k| {
        let a = TAU * k as f32 / n as f32;
        Point3::new(r * a.cos(), r * a.sin(), z)
    })
}

/// Exact convex decomposition of a solid of revolution about z: one frustum per profile segment.
/// `profile` is a list of (radius, z) from bottom to top. Each frustum is convex, their union is
/// the solid, so non-convex shapes (a bottle's neck) are represented without approximation.
pub fn lathe(profile: &[(f32, f32)], segments: usize) -> Result<Pieces> {
    profile
        .windows(2)
        .map(|w| {
            let pts: Vec<_> = circle(w[0].0, w[0].1, segments)
                .chain(circle(w[1].0, w[1].1, segments))
                .collect();
            Ok((Isometry3::identity(), hull(&pts)?))
        })
        .collect()
}

/// Exact convex decomposition of an open cylindrical shell (a mug's wall): `n` convex wedges.
pub fn shell(r_in: f32, r_out: f32, z0: f32, z1: f32, n: usize) -> Result<Pieces> {
    (0..n)
        .map(|k| {
            let a0 = TAU * k as f32 / n as f32;
            let a1 = TAU * (k + 1) as f32 / n as f32;
            let mut pts = Vec::with_capacity(8);
            for a in [a0, a1] {
                for r in [r_in, r_out] {
                    for z in [z0, z1] {
                        pts.push(Point3::new(r * a.cos(), r * a.sin(), z));
                    }
                }
            }
            Ok((Isometry3::identity(), hull(&pts)?))
        })
        .collect()
}

/// A box-shaped convex piece with half extents `h`, placed at `pose`.
pub fn cuboid_at(pose: Isometry3<f32>, h: Vector3<f32>) -> (Isometry3<f32>, SharedShape) {
    (pose, SharedShape::cuboid(h.x, h.y, h.z))
}

/// Volume of a shape (mass at unit density).
pub fn volume(shape: &dyn Shape) -> f32 {
    shape.mass_properties(1.0).mass()
}

/// Leaf convex pieces of a shape with their poses in the shape's frame.
pub fn convex_pieces(shape: &SharedShape) -> Pieces {
    match shape.as_compound() {
        Some(c) => c.shapes().to_vec(),
        None => vec![(Isometry3::identity(), shape.clone())],
    }
}

/// Axis-aligned extents (full sizes, sorted ascending) of a piece in its own frame.
pub fn sorted_extents(pose: &Isometry3<f32>, shape: &dyn Shape) -> [f32; 3] {
    let aabb = shape.compute_aabb(pose);
    let e = aabb.extents();
    let mut v = [e.x, e.y, e.z];
    v.sort_by(f32::total_cmp);
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lathe_of_a_cylinder_has_the_cylinder_volume() {
        let pieces = lathe(&[(0.03, 0.0), (0.03, 0.1)], 64).unwrap();
        let v = volume(SharedShape::compound(pieces).as_ref());
        let exact = std::f32::consts::PI * 0.03 * 0.03 * 0.1;
        assert!((v - exact).abs() / exact < 0.01, "{v} vs {exact}");
    }

    #[test]
    fn shell_volume_is_the_annulus_volume() {
        let pieces = shell(0.03, 0.035, 0.0, 0.1, 48).unwrap();
        assert_eq!(pieces.len(), 48);
        let v = volume(SharedShape::compound(pieces).as_ref());
        let exact = std::f32::consts::PI * (0.035f32.powi(2) - 0.03f32.powi(2)) * 0.1;
        assert!((v - exact).abs() / exact < 0.02, "{v} vs {exact}");
    }

    #[test]
    fn visual_mesh_of_a_compound_covers_every_piece() {
        let s = SharedShape::compound(vec![
            cuboid_at(Isometry3::translation(0.1, 0.0, 0.0), Vector3::new(0.01, 0.01, 0.01)),
            cuboid_at(Isometry3::translation(-0.1, 0.0, 0.0), Vector3::new(0.01, 0.01, 0.01)),
        ]);
        let m = VisualMesh::of_shape(s.as_ref());
        assert_eq!(m.indices.len(), 24);
        let xs: Vec<f32> = m.vertices.iter().map(|p| p.x).collect();
        assert!(xs.iter().any(|&x| x > 0.1) && xs.iter().any(|&x| x < -0.1));
    }
}
