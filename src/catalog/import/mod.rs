//! User objects: a folder of URDF files, or of bare OBJ/STL meshes.
//!
//! Each file becomes one rigid object. Every mesh file is read from disk once, however many
//! URDFs reference it, and decomposed once per scale ([`MeshCache`]). Collision shapes are the
//! convex hull when the mesh is (nearly) convex, otherwise a VHACD convex decomposition.
//!
//! URDF conventions followed: links are composed into one rigid body through their joint origins
//! (moving joints frozen at zero); `<collision>` gives the collision shape, or `<visual>` when a
//! file has no collision element at all; mass is the sum of `<inertial><mass>`; friction is
//! PyBullet's `<contact><lateral_friction value=.../>`; colour is the first visual material.

mod cache;
mod decompose;
mod dir;
mod mesh;
mod urdf;

pub use cache::{Imported, MeshCache};
pub use decompose::{decompose, scaled_decomposition, Decomposition, VhacdSpec};
pub use dir::{mesh_object, MeshDirSource};
pub use mesh::{read_mesh, RawMesh};
pub use urdf::load_urdf;

use super::{Appearance, Category, ObjectModel, Part, Texture};
use nalgebra::Isometry3;
use std::path::Path;

// Both kinds of object file end in one part made the same way; here, so neither loader
// depends on the other for it.

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn single_part(name: String, imported: Imported, mass: f32, friction: f32, color: [u8; 3]) -> ObjectModel {
    let Imported {
        shape,
        visual,
        fallback,
    } = imported;
    ObjectModel {
        category: Category::Mesh,
        name,
        parts: vec![Part {
            pose: Isometry3::identity(),
            shape,
            visual,
            mass,
            friction,
            restitution: 0.05,
            linear_damping: 0.05,
            angular_damping: 1.0,
        }],
        joints: vec![],
        appearance: Appearance {
            color,
            texture: Texture::Plain,
        },
        collision_fallback: fallback,
    }
}

/// The OBJ and URDF texts the tests of several stages write into temporary folders.
#[cfg(test)]
mod test_support {
    pub(super) fn box_obj(s: [f32; 3], offset: [f32; 3]) -> String {
        let mut out = String::new();
        for i in 0..8 {
            let p: Vec<f32> = (0..3)
                .map(|k| offset[k] + if i & (1 << k) == 0 { -s[k] / 2.0 } else { s[k] / 2.0 })
                .collect();
            out += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        for q in [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ] {
            out += &format!(
                "f {} {} {}\nf {} {} {}\n",
                q[0] + 1,
                q[1] + 1,
                q[2] + 1,
                q[0] + 1,
                q[2] + 1,
                q[3] + 1
            );
        }
        out
    }

    pub(super) fn urdf(mesh: &str, scale: f32, extra: &str) -> String {
        format!(
            r#"<robot name="r"><link name="base">{extra}
            <inertial><mass value="0.3"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
            <visual><geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry>
            <material name="m"><color rgba="0 0.5 1 1"/></material></visual>
            <collision><geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry></collision>
            </link></robot>"#
        )
    }
}
