//! A URDF file as one rigid object: its links composed through their joint origins, its
//! collision (or visual) geometry, and the mass, friction and colour it declares.
//!
//! Objects from PyBullet's and VGN's sets come as URDFs with these conventions, so a folder of
//! them behaves here as it does there.

use super::cache::{Imported, MeshCache};
use super::mesh::check_min_extent;
use super::{single_part, stem};
use crate::catalog::shapes::{self, Pieces};
use crate::catalog::{ObjectModel, VisualMesh};
use crate::error::{one_line, Error, Result};
use crate::scene::ObjectsSpec;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::BoundingVolume as _;
use parry3d::shape::SharedShape;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn pose_of(origin: &urdf_rs::Pose) -> Isometry3<f32> {
    let [x, y, z] = origin.xyz.0.map(|v| v as f32);
    let [r, p, yaw] = origin.rpy.0.map(|v| v as f32);
    Isometry3::from_parts(Translation3::new(x, y, z), UnitQuaternion::from_euler_angles(r, p, yaw))
}

/// Resolves a URDF mesh reference: relative to the URDF, `file://` absolute, or `package://`
/// looked up beside the URDF (the package's own folder is not known outside ROS).
fn mesh_path(urdf: &Path, filename: &str) -> PathBuf {
    let base = urdf.parent().unwrap_or(Path::new("."));
    if let Some(rest) = filename.strip_prefix("file://") {
        PathBuf::from(rest)
    } else if let Some(rest) = filename.strip_prefix("package://") {
        let inner = rest.split_once('/').map(|(_, r)| r).unwrap_or(rest);
        base.join(inner)
    } else {
        base.join(filename)
    }
}

/// Collision pieces of one URDF geometry, in the link frame after `pose`, its mesh, and the
/// fallback its mesh file needed, if any.
fn geometry(
    urdf: &Path,
    pose: Isometry3<f32>,
    g: &urdf_rs::Geometry,
    cache: &mut MeshCache,
    location: &str,
) -> Result<(Pieces, VisualMesh, Option<String>)> {
    let z_to_y = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2);
    let positive = |v: f64, what: &str| -> Result<f32> {
        if v.is_finite() && v > 0.0 {
            Ok(v as f32)
        } else {
            Err(Error::urdf(urdf, location, format!("{what} {v} must be > 0")))
        }
    };
    let shape = match g {
        urdf_rs::Geometry::Box { size } => {
            let [x, y, z] = size.0;
            SharedShape::cuboid(
                positive(x, "box size")? / 2.0,
                positive(y, "box size")? / 2.0,
                positive(z, "box size")? / 2.0,
            )
        }
        urdf_rs::Geometry::Sphere { radius } => SharedShape::ball(positive(*radius, "sphere radius")?),
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let c = SharedShape::cylinder(
                positive(*length, "cylinder length")? / 2.0,
                positive(*radius, "cylinder radius")?,
            );
            SharedShape::compound(vec![(Isometry3::from_parts(Translation3::identity(), z_to_y), c)])
        }
        urdf_rs::Geometry::Capsule { radius, length } => {
            let h = positive(*length, "capsule length")? / 2.0;
            SharedShape::capsule(
                Point3::new(0.0, 0.0, -h),
                Point3::new(0.0, 0.0, h),
                positive(*radius, "capsule radius")?,
            )
        }
        urdf_rs::Geometry::Mesh { filename, scale } => {
            let s = scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3]);
            let s = Vector3::new(
                positive(s[0], "mesh scale")?,
                positive(s[1], "mesh scale")?,
                positive(s[2], "mesh scale")?,
            );
            let file = mesh_path(urdf, filename);
            if !file.is_file() {
                return Err(Error::urdf(
                    urdf,
                    location,
                    format!("mesh file {} not found", file.display()),
                ));
            }
            let Imported {
                shape,
                visual,
                fallback,
            } = cache.scaled(&file, s)?;
            let mut v = VisualMesh::default();
            v.append(&pose, &visual.vertices, &visual.indices);
            let pieces = shapes::convex_pieces(&shape)
                .into_iter()
                .map(|(p, s)| (pose * p, s))
                .collect();
            let fallback = fallback.map(|f| format!("{}: {f}", file.display()));
            return Ok((pieces, v, fallback));
        }
    };
    let mut v = VisualMesh::default();
    let m = VisualMesh::of_shape(shape.as_ref());
    v.append(&pose, &m.vertices, &m.indices);
    let pieces = shapes::convex_pieces(&shape)
        .into_iter()
        .map(|(p, s)| (pose * p, s))
        .collect();
    Ok((pieces, v, None))
}

/// Poses of every link in the root link's frame, joints at zero.
fn link_poses(urdf: &Path, robot: &urdf_rs::Robot) -> Result<HashMap<String, Isometry3<f32>>> {
    let parent_of: HashMap<&str, (&str, Isometry3<f32>)> = robot
        .joints
        .iter()
        .map(|j| (j.child.link.as_str(), (j.parent.link.as_str(), pose_of(&j.origin))))
        .collect();
    let mut out = HashMap::new();
    for link in &robot.links {
        let mut pose = Isometry3::identity();
        let mut name = link.name.as_str();
        let mut hops = 0;
        while let Some((parent, origin)) = parent_of.get(name) {
            pose = origin * pose;
            name = parent;
            hops += 1;
            if hops > robot.links.len() {
                return Err(Error::urdf(
                    urdf,
                    format!("link {}", link.name),
                    "the joints form a cycle",
                ));
            }
        }
        out.insert(link.name.clone(), pose);
    }
    Ok(out)
}

/// PyBullet's friction convention, `<link><contact><lateral_friction value="..."/>`.
fn lateral_friction(urdf: &Path, text: &str) -> Result<Option<f32>> {
    let doc = roxmltree::Document::parse(text).map_err(|e| Error::urdf(urdf, "xml", one_line(e)))?;
    let node = doc
        .descendants()
        .find(|n| n.has_tag_name("lateral_friction") && n.parent().is_some_and(|p| p.has_tag_name("contact")));
    let Some(node) = node else { return Ok(None) };
    let value = node.attribute("value").and_then(|v| v.parse::<f32>().ok());
    match value {
        Some(f) if f.is_finite() && f >= 0.0 => Ok(Some(f)),
        _ => Err(Error::urdf(
            urdf,
            "contact/lateral_friction",
            "value must be a number >= 0",
        )),
    }
}

/// One URDF file as one rigid object.
pub fn load_urdf(path: &Path, spec: &ObjectsSpec, cache: &mut MeshCache) -> Result<ObjectModel> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let friction = lateral_friction(path, &text)?.unwrap_or(spec.mesh_friction);
    let robot = urdf_rs::read_from_string(&text).map_err(|e| Error::urdf(path, "xml", one_line(e)))?;
    let poses = link_poses(path, &robot)?;
    let has_collision = robot.links.iter().any(|l| !l.collision.is_empty());
    let mut pieces = Vec::new();
    let mut visual = VisualMesh::default();
    let mut color = None;
    let mut fallbacks: Vec<String> = Vec::new();
    for link in &robot.links {
        let link_pose = poses[&link.name];
        for (k, c) in link.collision.iter().enumerate() {
            let loc = format!("link {} collision {k}", link.name);
            let (p, _, fallback) = geometry(path, link_pose * pose_of(&c.origin), &c.geometry, cache, &loc)?;
            pieces.extend(p);
            fallbacks.extend(fallback);
        }
        for (k, v) in link.visual.iter().enumerate() {
            let loc = format!("link {} visual {k}", link.name);
            let (p, mesh, fallback) = geometry(path, link_pose * pose_of(&v.origin), &v.geometry, cache, &loc)?;
            if !has_collision {
                pieces.extend(p);
                fallbacks.extend(fallback);
            }
            visual.append(&Isometry3::identity(), &mesh.vertices, &mesh.indices);
            if color.is_none() {
                color = v.material.as_ref().and_then(|m| {
                    m.color.clone().or_else(|| {
                        robot
                            .materials
                            .iter()
                            .find(|n| n.name == m.name)
                            .and_then(|n| n.color.clone())
                    })
                });
            }
        }
    }
    if pieces.is_empty() {
        return Err(Error::urdf(
            path,
            format!("robot {}", robot.name),
            "has no visual or collision geometry",
        ));
    }
    if visual.indices.is_empty() {
        // Collision-only files are still drawn, as their collision shape.
        for (pose, s) in &pieces {
            let m = VisualMesh::of_shape(s.as_ref());
            visual.append(pose, &m.vertices, &m.indices);
        }
    }
    let mass: f64 = robot.links.iter().map(|l| l.inertial.mass.value).sum();
    let mass = if mass.is_finite() && mass > 0.0 {
        mass as f32
    } else {
        spec.mesh_mass
    };
    let color = color
        .map(|c| c.rgba.0.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
        .map(|c| [c[0], c[1], c[2]])
        .unwrap_or([180, 180, 180]);
    let size = pieces
        .iter()
        .map(|(pose, s)| s.compute_aabb(pose))
        .reduce(|a, b| a.merged(&b))
        .map(|b| b.extents().max())
        .unwrap_or(0.0);
    check_min_extent(path, size)?;
    let shape = if pieces.len() == 1 && pieces[0].0 == Isometry3::identity() {
        pieces.remove(0).1
    } else {
        SharedShape::compound(pieces)
    };
    fallbacks.dedup();
    let imported = Imported {
        shape,
        visual: Arc::new(visual),
        fallback: (!fallbacks.is_empty()).then(|| fallbacks.join("; ")),
    };
    Ok(single_part(stem(path), imported, mass, friction, color))
}

#[cfg(test)]
mod tests {
    use super::super::test_support::{box_obj, urdf};
    use super::super::MeshDirSource;
    use crate::catalog::store::MeshStore;
    use crate::catalog::Category;
    use crate::scene::ObjectsSpec;
    use nalgebra::Isometry3;

    #[test]
    fn urdf_mass_friction_colour_and_scale_are_honoured() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("m.obj"), box_obj([0.05, 0.04, 0.03], [0.0; 3])).unwrap();
        let friction = "<contact><lateral_friction value=\"0.9\"/></contact>";
        std::fs::write(d.path().join("a.urdf"), urdf("package://objects/m.obj", 2.0, friction)).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        let m = &templates[0];
        assert_eq!(m.name, "a");
        assert_eq!(m.category, Category::Mesh);
        assert!((m.mass() - 0.3).abs() < 1e-6);
        assert!((m.parts[0].friction - 0.9).abs() < 1e-6);
        assert_eq!(m.appearance.color, [0, 128, 255]);
        let e = crate::catalog::shapes::sorted_extents(&Isometry3::identity(), m.parts[0].shape.as_ref());
        assert!(
            (e[2] - 0.10).abs() < 1e-4 && (e[0] - 0.06).abs() < 1e-4,
            "scale 2 not applied: {e:?}"
        );
    }

    #[test]
    fn urdf_primitives_follow_urdf_axes() {
        let d = tempfile::tempdir().unwrap();
        let text = r#"<robot name="can"><link name="base">
            <collision><geometry><cylinder radius="0.03" length="0.12"/></geometry></collision>
            </link></robot>"#;
        std::fs::write(d.path().join("can.urdf"), text).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        let m = &templates[0];
        let aabb = m.parts[0].shape.compute_aabb(&Isometry3::identity());
        assert!(
            (aabb.extents().z - 0.12).abs() < 1e-4,
            "URDF cylinders run along z: {:?}",
            aabb.extents()
        );
        assert!(
            !m.parts[0].visual.indices.is_empty(),
            "collision-only files are drawn as their collision"
        );
        assert!((m.mass() - 0.1).abs() < 1e-6, "no inertial: the scene's mesh_mass");
    }
}
