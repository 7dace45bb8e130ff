//! Reading a mesh file and the checks on it that need no decomposition.
//!
//! Kept apart from decomposing because a folder is checked whole before any simulation starts:
//! a bad file must fail here, cheaply, with the line or vertex it is bad at, not after minutes
//! of VHACD on its neighbours.

use crate::error::{Error, Result};
use nalgebra::{Point3, Vector3};
use std::path::Path;

/// A mesh as read from its file, unscaled.
#[derive(Debug, Clone)]
pub struct RawMesh {
    pub vertices: Vec<Point3<f32>>,
    pub indices: Vec<[u32; 3]>,
    /// The triangles of each object of an OBJ file with several (`o`/`g`), in order; empty for
    /// a mesh of one part.
    pub parts: Vec<std::ops::Range<usize>>,
}

/// Smallest object extent accepted after scaling: 5 mm, below anything a parallel-jaw gripper
/// picks from clutter. A smaller one is almost always a unit slip (a mesh in metres given a
/// millimetre scale, or a file in kilometres), and its physics would be a speck.
const MIN_EXTENT: f32 = 0.005;

/// An object under [`MIN_EXTENT`] across is refused with the `scale` hint. Checked on whole
/// objects: one mesh of a URDF may be a small detail of a large object.
pub(super) fn check_min_extent(path: &Path, ext: f32) -> Result<()> {
    if ext < MIN_EXTENT {
        return Err(Error::mesh(
            path,
            "scale",
            format!(
                "the object is {:.2} mm across after scaling, under the 5 mm a gripper can pick; \
                 is it in metres with a millimetre scale? set a scale",
                ext * 1e3
            ),
        ));
    }
    Ok(())
}

/// The mesh without vertices that no triangle uses, as an OBJ loader reads it: a stray point
/// is not part of the surface, and must not widen its hull.
pub(super) fn compact(raw: &RawMesh) -> RawMesh {
    let mut map = vec![u32::MAX; raw.vertices.len()];
    let mut vertices = Vec::new();
    let indices = raw
        .indices
        .iter()
        .map(|t| {
            t.map(|i| {
                let slot = &mut map[i as usize];
                if *slot == u32::MAX {
                    *slot = vertices.len() as u32;
                    vertices.push(raw.vertices[i as usize]);
                }
                *slot
            })
        })
        .collect();
    RawMesh {
        vertices,
        indices,
        parts: raw.parts.clone(),
    }
}

pub(super) fn first_non_finite(v: &[Point3<f32>]) -> Option<usize> {
    v.iter().position(|p| !p.coords.iter().all(|c| c.is_finite()))
}

/// A mesh has triangles, finite vertices, and indices that name vertices.
pub(super) fn check_mesh(path: &Path, raw: &RawMesh) -> Result<()> {
    if raw.indices.is_empty() {
        return Err(Error::mesh(path, "mesh", "has no triangles"));
    }
    if let Some(k) = first_non_finite(&raw.vertices) {
        return Err(Error::mesh(
            path,
            format!("vertex {k}"),
            "vertex is not a finite number",
        ));
    }
    let n = raw.vertices.len();
    if let Some(k) = raw.indices.iter().position(|t| t.iter().any(|&i| i as usize >= n)) {
        return Err(Error::mesh(
            path,
            format!("triangle {k}"),
            format!("names a vertex beyond the mesh's {n}"),
        ));
    }
    Ok(())
}

pub(super) fn extent(v: &[Point3<f32>]) -> f32 {
    let (mut lo, mut hi) = (Vector3::repeat(f32::INFINITY), Vector3::repeat(f32::NEG_INFINITY));
    for p in v {
        lo = lo.inf(&p.coords);
        hi = hi.sup(&p.coords);
    }
    (hi - lo).max()
}

/// Reads an OBJ or STL file, rejecting non-finite vertices and meshes without triangles.
pub fn read_mesh(path: &Path) -> Result<RawMesh> {
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let mesh = match ext.as_deref() {
        Some("obj") => read_obj(path)?,
        Some("stl") => read_stl(path)?,
        _ => return Err(Error::mesh(path, "file", "unsupported mesh format: give .obj or .stl")),
    };
    check_mesh(path, &mesh)?;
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
        parts: vec![],
    };
    let several = models.len() > 1;
    for m in models {
        let base = mesh.vertices.len() as u32;
        let first = mesh.indices.len();
        let p = &m.mesh.positions;
        mesh.vertices
            .extend(p.chunks_exact(3).map(|c| Point3::new(c[0], c[1], c[2])));
        mesh.indices.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|t| [t[0] + base, t[1] + base, t[2] + base]),
        );
        if several && mesh.indices.len() > first {
            mesh.parts.push(first..mesh.indices.len());
        }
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
    Ok(RawMesh {
        vertices,
        indices,
        parts: vec![],
    })
}
