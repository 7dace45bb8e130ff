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

use super::shapes::{hull, volume, Pieces};
use super::{Appearance, Category, ObjectModel, ObjectSource, Part, Texture, VisualMesh};
use crate::error::{Error, Result};
use crate::rng::{rng_for, Stream};
use crate::scene::ObjectsSpec;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::VHACDParameters;
use rand::Rng as _;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// A mesh as read from its file, unscaled.
#[derive(Debug, Clone)]
pub struct RawMesh {
    pub vertices: Vec<Point3<f32>>,
    pub indices: Vec<[u32; 3]>,
}

/// Largest object extent accepted after scaling; a larger one is almost always a mesh in
/// millimetres, and would make nonsense physics.
const MAX_EXTENT: f32 = 0.6;

/// Meshes loaded so far, keyed by canonical path (raw) and by path and scale (shapes).
#[derive(Default)]
pub struct MeshCache {
    raw: HashMap<PathBuf, Arc<RawMesh>>,
    shapes: HashMap<(PathBuf, [u32; 3]), (SharedShape, Arc<VisualMesh>)>,
    /// Number of mesh files read from disk.
    pub files_read: usize,
}

impl MeshCache {
    /// The raw mesh of a file, reading it only the first time.
    pub fn raw(&mut self, path: &Path) -> Result<Arc<RawMesh>> {
        self.raw_keyed(path).map(|(m, _)| m)
    }

    /// The raw mesh and its canonical path, so callers need not resolve the path again.
    fn raw_keyed(&mut self, path: &Path) -> Result<(Arc<RawMesh>, PathBuf)> {
        let key = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
        if let Some(m) = self.raw.get(&key) {
            return Ok((m.clone(), key));
        }
        let mesh = Arc::new(read_mesh(path)?);
        self.files_read += 1;
        self.raw.insert(key.clone(), mesh.clone());
        Ok((mesh, key))
    }

    /// Collision shape and visual mesh of a file at a scale, computed once.
    pub fn scaled(&mut self, path: &Path, scale: Vector3<f32>) -> Result<(SharedShape, Arc<VisualMesh>)> {
        let (raw, canonical) = self.raw_keyed(path)?;
        let key = (canonical, scale.map(f32::to_bits).into());
        if let Some(v) = self.shapes.get(&key) {
            return Ok(v.clone());
        }
        let vertices: Vec<Point3<f32>> = raw
            .vertices
            .iter()
            .map(|p| Point3::from(p.coords.component_mul(&scale)))
            .collect();
        let ext = extent(&vertices);
        if ext > MAX_EXTENT {
            return Err(Error::mesh(
                path,
                "scale",
                format!("the mesh is {ext:.2} m across after scaling; is it in millimetres? set a scale"),
            ));
        }
        let shape = decompose(path, &vertices, &raw.indices)?;
        let visual = Arc::new(VisualMesh {
            vertices,
            indices: raw.indices.clone(),
        });
        self.shapes.insert(key, (shape.clone(), visual.clone()));
        Ok((shape, visual))
    }
}

fn extent(v: &[Point3<f32>]) -> f32 {
    let (mut lo, mut hi) = (Vector3::repeat(f32::INFINITY), Vector3::repeat(f32::NEG_INFINITY));
    for p in v {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (hi - lo).max()
}

/// Signed volume of a closed triangle mesh (divergence theorem); meaningless for open meshes,
/// which then fail the convexity test and go to VHACD, which voxelises and copes.
fn mesh_volume(v: &[Point3<f32>], idx: &[[u32; 3]]) -> f32 {
    idx.iter()
        .map(|t| {
            let (a, b, c) = (
                v[t[0] as usize].coords,
                v[t[1] as usize].coords,
                v[t[2] as usize].coords,
            );
            a.dot(&b.cross(&c)) / 6.0
        })
        .sum::<f32>()
        .abs()
}

/// Convex hull for (nearly) convex meshes, VHACD for the rest.
pub fn decompose(path: &Path, vertices: &[Point3<f32>], indices: &[[u32; 3]]) -> Result<SharedShape> {
    let convex =
        hull(vertices).map_err(|_| Error::mesh(path, "mesh", "degenerate: its triangles enclose no volume"))?;
    let hull_volume = volume(convex.as_ref());
    if hull_volume <= 0.0 {
        return Err(Error::mesh(path, "mesh", "degenerate: its triangles enclose no volume"));
    }
    // Within 5 % of its hull it is convex for every purpose of a grasp.
    if mesh_volume(vertices, indices) >= 0.95 * hull_volume {
        return Ok(convex);
    }
    let params = VHACDParameters {
        resolution: 64,
        max_convex_hulls: 32,
        ..VHACDParameters::default()
    };
    let shape = SharedShape::convex_decomposition_with_params(vertices, indices, &params);
    let parts = shape.as_compound().map(|c| c.shapes().len()).unwrap_or(1);
    Ok(if parts == 0 { convex } else { shape })
}

/// Reads an OBJ or STL file, rejecting non-finite vertices and meshes without triangles.
pub fn read_mesh(path: &Path) -> Result<RawMesh> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let mesh = match ext.as_deref() {
        Some("obj") => read_obj(path)?,
        Some("stl") => read_stl(path)?,
        _ => return Err(Error::mesh(path, "file", "unsupported mesh format: give .obj or .stl")),
    };
    if mesh.indices.is_empty() {
        return Err(Error::mesh(path, "mesh", "has no triangles"));
    }
    Ok(mesh)
}

fn read_obj(path: &Path) -> Result<RawMesh> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    // tobj accepts "nan" as a float; find it ourselves so the message can name the line.
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() == Some("v") {
            let bad = words
                .take(3)
                .any(|w| w.parse::<f32>().map(|x| !x.is_finite()).unwrap_or(true));
            if bad {
                return Err(Error::mesh(
                    path,
                    format!("line {}", n + 1),
                    "vertex is not a finite number",
                ));
            }
        }
    }
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _materials) =
        tobj::load_obj_buf(&mut text.as_bytes(), &opts, |_| Err(tobj::LoadError::OpenFileFailed))
            .map_err(|e| Error::mesh(path, "obj", e.to_string()))?;
    let mut mesh = RawMesh {
        vertices: vec![],
        indices: vec![],
    };
    for m in models {
        let base = mesh.vertices.len() as u32;
        let p = &m.mesh.positions;
        mesh.vertices
            .extend(p.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])));
        mesh.indices.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
    }
    Ok(mesh)
}

fn read_stl(path: &Path) -> Result<RawMesh> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let stl = stl_io::read_stl(&mut file).map_err(|e| Error::mesh(path, "stl", e.to_string()))?;
    if let Some(k) = stl.vertices.iter().position(|v| !v.0.iter().all(|c| c.is_finite())) {
        return Err(Error::mesh(
            path,
            format!("vertex {k}"),
            "vertex is not a finite number",
        ));
    }
    let vertices = stl
        .vertices
        .iter()
        .map(|v| Point3::new(v.0[0], v.0[1], v.0[2]))
        .collect();
    let indices = stl
        .faces
        .iter()
        .map(|f| [f.vertices[0] as u32, f.vertices[1] as u32, f.vertices[2] as u32])
        .collect();
    Ok(RawMesh { vertices, indices })
}

/// A folder of user objects, loaded and checked up front.
pub struct MeshDirSource {
    /// One template per file, in file-name order.
    pub templates: Vec<ObjectModel>,
    /// Mesh files read from disk (each once).
    pub mesh_files_read: usize,
}

impl MeshDirSource {
    /// Scans `dir` for `.urdf`, `.obj` and `.stl` files. Bare meshes that a URDF of the folder
    /// references are that URDF's parts, not objects of their own.
    pub fn load(dir: &Path, spec: &ObjectsSpec) -> Result<MeshDirSource> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::MeshDir {
            dir: dir.to_path_buf(),
            message: format!("cannot read the mesh folder: {e}"),
        })?;
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        files.sort();
        let ext = |p: &Path| {
            p.extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase)
                .unwrap_or_default()
        };
        let urdfs: Vec<&PathBuf> = files.iter().filter(|p| ext(p) == "urdf").collect();
        let mut cache = MeshCache::default();
        let mut templates = Vec::new();
        for path in &urdfs {
            templates.push(load_urdf(path, spec, &mut cache)?);
        }
        let referenced: Vec<PathBuf> = cache.raw.keys().cloned().collect();
        for path in files.iter().filter(|p| matches!(ext(p).as_str(), "obj" | "stl")) {
            let canon = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
            if referenced.contains(&canon) {
                continue;
            }
            templates.push(load_bare_mesh(path, spec, &mut cache)?);
        }
        if templates.is_empty() {
            return Err(Error::MeshDir {
                dir: dir.to_path_buf(),
                message: "holds no .urdf, .obj or .stl file".into(),
            });
        }
        Ok(MeshDirSource {
            templates,
            mesh_files_read: cache.files_read,
        })
    }
}

impl ObjectSource for MeshDirSource {
    fn name(&self) -> &'static str {
        "mesh-dir"
    }

    /// Draws each object uniformly from the folder's files; instances share shapes and meshes.
    fn objects(&self, count: u32, seed: u64) -> Result<Vec<ObjectModel>> {
        Ok((0..count)
            .map(|i| {
                let k = rng_for(seed, Stream::Mix, i as u64).random_range(0..self.templates.len());
                self.templates[k].clone()
            })
            .collect())
    }
}

fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

fn single_part(
    name: String,
    shape: SharedShape,
    visual: Arc<VisualMesh>,
    mass: f32,
    friction: f32,
    color: [u8; 3],
) -> ObjectModel {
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
    }
}

fn load_bare_mesh(path: &Path, spec: &ObjectsSpec, cache: &mut MeshCache) -> Result<ObjectModel> {
    let (shape, visual) = cache.scaled(path, Vector3::repeat(spec.mesh_scale))?;
    // A stable colour from the name, so the same file looks the same in every run.
    let h = stem(path)
        .bytes()
        .fold(0u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32));
    let color = super::hsv((h % 360) as f32 / 360.0, 0.5, 0.8);
    Ok(single_part(
        stem(path),
        shape,
        visual,
        spec.mesh_mass,
        spec.mesh_friction,
        color,
    ))
}

fn one_line(s: impl std::fmt::Display) -> String {
    s.to_string().split_whitespace().collect::<Vec<_>>().join(" ")
}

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

/// Collision pieces of one URDF geometry, in the link frame after `pose`.
fn geometry(
    urdf: &Path,
    pose: Isometry3<f32>,
    g: &urdf_rs::Geometry,
    cache: &mut MeshCache,
    location: &str,
) -> Result<(Pieces, VisualMesh)> {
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
            let (shape, visual) = cache.scaled(&file, s)?;
            let mut v = VisualMesh::default();
            v.append(&pose, &visual.vertices, &visual.indices);
            let pieces = super::shapes::convex_pieces(&shape)
                .into_iter()
                .map(|(p, s)| (pose * p, s))
                .collect();
            return Ok((pieces, v));
        }
    };
    let mut v = VisualMesh::default();
    let m = VisualMesh::of_shape(shape.as_ref());
    v.append(&pose, &m.vertices, &m.indices);
    let pieces = super::shapes::convex_pieces(&shape)
        .into_iter()
        .map(|(p, s)| (pose * p, s))
        .collect();
    Ok((pieces, v))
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
    for link in &robot.links {
        let link_pose = poses[&link.name];
        for (k, c) in link.collision.iter().enumerate() {
            let loc = format!("link {} collision {k}", link.name);
            let (p, _) = geometry(path, link_pose * pose_of(&c.origin), &c.geometry, cache, &loc)?;
            pieces.extend(p);
        }
        for (k, v) in link.visual.iter().enumerate() {
            let loc = format!("link {} visual {k}", link.name);
            let (p, mesh) = geometry(path, link_pose * pose_of(&v.origin), &v.geometry, cache, &loc)?;
            if !has_collision {
                pieces.extend(p);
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
    let shape = if pieces.len() == 1 && pieces[0].0 == Isometry3::identity() {
        pieces.remove(0).1
    } else {
        SharedShape::compound(pieces)
    };
    Ok(single_part(stem(path), shape, Arc::new(visual), mass, friction, color))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn box_obj(s: [f32; 3], offset: [f32; 3]) -> String {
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

    fn urdf(mesh: &str, scale: f32, extra: &str) -> String {
        format!(
            r#"<robot name="r"><link name="base">{extra}
            <inertial><mass value="0.3"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>
            <visual><geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry>
            <material name="m"><color rgba="0 0.5 1 1"/></material></visual>
            <collision><geometry><mesh filename="{mesh}" scale="{scale} {scale} {scale}"/></geometry></collision>
            </link></robot>"#
        )
    }

    #[test]
    fn a_mesh_referenced_by_two_urdfs_is_read_once() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("m.obj"), box_obj([0.05, 0.04, 0.03], [0.0; 3])).unwrap();
        std::fs::write(d.path().join("a.urdf"), urdf("m.obj", 1.0, "")).unwrap();
        std::fs::write(d.path().join("b.urdf"), urdf("./m.obj", 1.0, "")).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default()).unwrap();
        assert_eq!(src.mesh_files_read, 1);
        assert_eq!(src.templates.len(), 2, "the referenced OBJ is not an object of its own");
        // Same file and scale: the very same collision shape.
        let (a, b) = (&src.templates[0].parts[0].shape, &src.templates[1].parts[0].shape);
        assert!(std::ptr::eq(
            a.as_ref() as *const _ as *const u8,
            b.as_ref() as *const _ as *const u8
        ));
    }

    #[test]
    fn urdf_mass_friction_colour_and_scale_are_honoured() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("m.obj"), box_obj([0.05, 0.04, 0.03], [0.0; 3])).unwrap();
        let friction = "<contact><lateral_friction value=\"0.9\"/></contact>";
        std::fs::write(d.path().join("a.urdf"), urdf("package://objects/m.obj", 2.0, friction)).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default()).unwrap();
        let m = &src.templates[0];
        assert_eq!(m.name, "a");
        assert_eq!(m.category, Category::Mesh);
        assert!((m.mass() - 0.3).abs() < 1e-6);
        assert!((m.parts[0].friction - 0.9).abs() < 1e-6);
        assert_eq!(m.appearance.color, [0, 128, 255]);
        let e = super::super::shapes::sorted_extents(&Isometry3::identity(), m.parts[0].shape.as_ref());
        assert!(
            (e[2] - 0.10).abs() < 1e-4 && (e[0] - 0.06).abs() < 1e-4,
            "scale 2 not applied: {e:?}"
        );
    }

    #[test]
    fn a_convex_mesh_is_one_hull_and_a_non_convex_one_is_decomposed() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("box.obj"), box_obj([0.05, 0.04, 0.03], [0.0; 3])).unwrap();
        // Two boxes apart: their hull is mostly empty space.
        let two = box_obj([0.03; 3], [-0.04, 0.0, 0.0])
            + &box_obj([0.03; 3], [0.04, 0.0, 0.0])
                .lines()
                .map(|l| match l.strip_prefix("f ") {
                    Some(rest) => {
                        let idx: Vec<usize> = rest.split(' ').map(|i| i.parse::<usize>().unwrap() + 8).collect();
                        format!("f {} {} {}\n", idx[0], idx[1], idx[2])
                    }
                    None => format!("{l}\n"),
                })
                .collect::<String>();
        std::fs::write(d.path().join("dumbbell.obj"), two).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default()).unwrap();
        let pieces = |name: &str| {
            let m = src.templates.iter().find(|m| m.name == name).unwrap();
            super::super::shapes::convex_pieces(&m.parts[0].shape).len()
        };
        assert_eq!(pieces("box"), 1);
        assert!(pieces("dumbbell") >= 2);
        let m = src.templates.iter().find(|m| m.name == "dumbbell").unwrap();
        let v = m.volume();
        assert!((v - 2.0 * 0.03f32.powi(3)).abs() / v < 0.3, "decomposition volume {v}");
    }

    #[test]
    fn urdf_primitives_follow_urdf_axes() {
        let d = tempfile::tempdir().unwrap();
        let text = r#"<robot name="can"><link name="base">
            <collision><geometry><cylinder radius="0.03" length="0.12"/></geometry></collision>
            </link></robot>"#;
        std::fs::write(d.path().join("can.urdf"), text).unwrap();
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default()).unwrap();
        let m = &src.templates[0];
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

    #[test]
    fn millimetre_meshes_are_caught() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("mm.obj"), box_obj([50.0, 40.0, 30.0], [0.0; 3])).unwrap();
        let err = MeshDirSource::load(d.path(), &ObjectsSpec::default())
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("mm.obj") && err.contains("millimetres"), "{err}");
    }
}
