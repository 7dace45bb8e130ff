//! From a checked mesh to a collision shape: the mesh's hull when it is (nearly) convex, the
//! parts of an OBJ that is a decomposition already, otherwise VHACD.
//!
//! Everything here runs third-party geometry behind [`crate::guard::catch`] and ends in a shape
//! or a typed error, never a panic: one odd file in a user's folder must not take down a run.

use super::mesh::{check_mesh, compact, extent, first_non_finite, RawMesh};
use crate::catalog::shapes::{self, hull, volume, Pieces};
use crate::catalog::store::{MeshStore, VhacdOutput};
use crate::catalog::VisualMesh;
use crate::error::{Error, Result};
use crate::scene::ObjectsSpec;
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::VHACDParameters;
use std::path::Path;

/// A collision shape and, when the usual way of making it failed, what was used instead.
#[derive(Debug, Clone)]
pub struct Decomposition {
    pub shape: SharedShape,
    /// One line: what was used and why (`convex hull (VHACD panicked: ...)`); None when the
    /// mesh got its convex hull or VHACD decomposition at the usual parameters.
    pub fallback: Option<String>,
}

/// How non-convex meshes are decomposed: the scene's `objects.vhacd_*` keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct VhacdSpec {
    pub resolution: u32,
    pub max_hulls: u32,
}

impl VhacdSpec {
    pub fn of(spec: &ObjectsSpec) -> VhacdSpec {
        VhacdSpec {
            resolution: spec.vhacd_resolution,
            max_hulls: spec.vhacd_max_hulls,
        }
    }
}

impl Default for VhacdSpec {
    fn default() -> Self {
        VhacdSpec::of(&ObjectsSpec::default())
    }
}

/// Largest object extent accepted after scaling; a larger one is almost always a mesh in
/// millimetres, and would make nonsense physics.
const MAX_EXTENT: f32 = 0.6;

/// Checks a raw mesh, scales it, checks its size and decomposes it: everything between a file's
/// contents and a collision shape. Never panics: see [`decompose`]. With no `store`, it makes
/// every check and stops before VHACD (the shape is the mesh's hull): what checking a folder
/// up front needs, without the cost of decomposing what a pile may never draw.
pub fn scaled_decomposition(
    path: &Path,
    raw: &RawMesh,
    scale: Vector3<f32>,
    vhacd: VhacdSpec,
    store: Option<&MeshStore>,
) -> Result<(VisualMesh, Decomposition)> {
    check_mesh(path, raw)?;
    let raw = &compact(raw);
    let vertices: Vec<Point3<f32>> = raw
        .vertices
        .iter()
        .map(|p| Point3::from(p.coords.component_mul(&scale)))
        .collect();
    if let Some(k) = first_non_finite(&vertices) {
        return Err(Error::mesh(
            path,
            "scale",
            format!("vertex {k} is not finite after scaling; give a smaller scale"),
        ));
    }
    let ext = extent(&vertices);
    if ext > MAX_EXTENT {
        return Err(Error::mesh(
            path,
            "scale",
            format!("the mesh is {ext:.2} m across after scaling; is it in millimetres? set a scale"),
        ));
    }
    let given = given_pieces(&vertices, &raw.indices, &raw.parts).map(|shape| Decomposition { shape, fallback: None });
    let d = match (given, store) {
        (Some(d), _) => d,
        (None, Some(store)) => decompose(path, &vertices, &raw.indices, vhacd, store)?,
        (None, None) => decompose_with(path, &vertices, &raw.indices, vhacd, &MeshStore::disabled(), None)?,
    };
    let visual = VisualMesh {
        vertices,
        indices: raw.indices.clone(),
    };
    Ok((visual, d))
}

/// An OBJ of several objects, each of them convex, is a convex decomposition already: what
/// VHACD writes, and what PyBullet's and VGN's object sets ship as collision meshes. It becomes
/// the compound of its parts' hulls, as PyBullet loads it, with no VHACD. None when the mesh has
/// one part, or any part is not convex (within 5 % of its hull, as for a whole mesh) or has no
/// usable hull: then the mesh is decomposed as a whole.
fn given_pieces(
    vertices: &[Point3<f32>],
    indices: &[[u32; 3]],
    parts: &[std::ops::Range<usize>],
) -> Option<SharedShape> {
    if parts.len() < 2 {
        return None;
    }
    let mut pieces: Pieces = Vec::new();
    for range in parts {
        let triangles = indices.get(range.clone())?;
        let mut seen = std::collections::HashSet::new();
        let corners: Vec<Point3<f32>> = triangles
            .iter()
            .flatten()
            .filter(|&&i| seen.insert(i))
            .map(|&i| vertices[i as usize])
            .collect();
        let piece = match crate::guard::catch(|| hull(&corners)) {
            Ok(Ok(h)) if usable(&h) => h,
            _ => return None,
        };
        let v = volume(piece.as_ref());
        if !(v.is_finite() && v > 0.0 && mesh_volume(vertices, triangles) >= 0.95 * v) {
            return None;
        }
        pieces.push((Isometry3::identity(), piece));
    }
    let shape = crate::guard::catch(|| SharedShape::compound(pieces)).ok()?;
    usable(&shape).then_some(shape)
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

/// The VHACD parameters tried in turn. The first are the scene's; parry's VHACD can panic
/// inside its convex hulls on some voxelisations (an `InternalError` unwrapped in
/// `convex_hull3`), and another grid, or exact hulls of the cut pieces, changes the point sets
/// it hulls, so the next usually works.
fn vhacd_attempts(spec: VhacdSpec) -> [(VHACDParameters, String); 3] {
    let usual = VHACDParameters {
        resolution: spec.resolution,
        max_convex_hulls: spec.max_hulls,
        ..VHACDParameters::default()
    };
    let finer = (spec.resolution * 3 / 4).max(8);
    let half = (spec.resolution / 2).max(8);
    [
        (usual, format!("VHACD at resolution {}", spec.resolution)),
        (
            VHACDParameters {
                resolution: finer,
                ..usual
            },
            format!("VHACD at resolution {finer}"),
        ),
        (
            VHACDParameters {
                resolution: half,
                convex_hull_approximation: false,
                ..usual
            },
            format!("VHACD at resolution {half} with exact hulls"),
        ),
    ]
}

/// A convex piece parry can collide: a polyhedron needs faces (its contact code indexes the
/// first one, and panics on a polyhedron without any) and at least a tetrahedron's corners.
fn whole_piece(s: &SharedShape) -> bool {
    s.as_convex_polyhedron()
        .is_none_or(|c| c.faces().len() >= 4 && c.points().len() >= 4)
}

/// One piece as VHACD gave it: a polyhedron's corners, or another shape, kept as it is.
enum RawPiece {
    Corners(Vec<Point3<f32>>),
    Other(SharedShape),
}

fn raw_pieces(shape: &SharedShape) -> Vec<(Isometry3<f32>, RawPiece)> {
    shapes::convex_pieces(shape)
        .into_iter()
        .map(|(pose, piece)| match piece.as_convex_polyhedron() {
            Some(c) => (pose, RawPiece::Corners(c.points().to_vec())),
            None => (pose, RawPiece::Other(piece)),
        })
        .collect()
}

/// VHACD's output as the store keeps it: only when every piece is a polyhedron (parry's VHACD
/// makes nothing else).
fn storable(pieces: &[(Isometry3<f32>, RawPiece)]) -> Option<VhacdOutput> {
    pieces
        .iter()
        .map(|(pose, piece)| match piece {
            RawPiece::Corners(c) => Some((*pose, c.clone())),
            RawPiece::Other(_) => None,
        })
        .collect::<Option<Vec<_>>>()
        .map(VhacdOutput::Pieces)
}

/// VHACD's pieces made anew as the convex hulls of their own corners, without those parry
/// cannot collide. VHACD assembles each piece from triangles it takes to be a convex,
/// outward-facing hull; on messy input some are neither (measured: a 7-vertex soup's piece let
/// the table 10 mm into it, its hull rests on it), and some have no faces at all, which parry's
/// contact code indexes and panics on.
fn whole_pieces(pieces: Vec<(Isometry3<f32>, RawPiece)>) -> Option<SharedShape> {
    let mut kept: Pieces = Vec::new();
    for (pose, piece) in pieces {
        let rebuilt = match piece {
            RawPiece::Corners(c) => match crate::guard::catch(|| hull(&c)) {
                Ok(Ok(h)) => h,
                _ => continue,
            },
            RawPiece::Other(shape) => shape,
        };
        if whole_piece(&rebuilt) {
            kept.push((pose, rebuilt));
        }
    }
    if kept.is_empty() {
        return None;
    }
    crate::guard::catch(|| SharedShape::compound(kept)).ok()
}

/// A usable solid: finite inertia (what rapier divides by) and a volume no rounding error
/// makes: over a millionth of its bounding cube. A flat triangle's "hull" can come out with a
/// volume of 1e-12 m^3, and as a body it would have an absurd density; the thinnest real object
/// (a sheet of card 0.3 mm thick, 20 cm across) is at 1e-3.
fn usable(shape: &SharedShape) -> bool {
    let pieces = shapes::convex_pieces(shape);
    if pieces.is_empty() || !pieces.iter().all(|(_, s)| whole_piece(s)) {
        return false;
    }
    let mp = shape.mass_properties(1.0);
    let v = mp.mass();
    let size = shape.compute_local_aabb().extents().max();
    v.is_finite()
        && size.is_finite()
        && v > 1e-6 * size.powi(3)
        && mp.principal_inertia().iter().all(|i| i.is_finite() && *i >= 0.0)
}

/// Convex hull for (nearly) convex meshes, VHACD for the rest. Third-party geometry runs behind
/// [`crate::guard::catch`]: when VHACD panics or yields nothing usable, other parameters are
/// tried, then the mesh's convex hull is used, and the result says so. Only a mesh whose convex
/// hull cannot be made (flat, a line, or a hull that panics) is an error. VHACD's answers come
/// from `store` when it has them ([`MeshStore`]; the shapes are the same either way).
pub fn decompose(
    path: &Path,
    vertices: &[Point3<f32>],
    indices: &[[u32; 3]],
    vhacd: VhacdSpec,
    store: &MeshStore,
) -> Result<Decomposition> {
    decompose_with(
        path,
        vertices,
        indices,
        vhacd,
        store,
        Some(&|v, i, p| SharedShape::convex_decomposition_with_params(v, i, p)),
    )
}

/// A VHACD implementation (parry's, or a test's that fails on purpose).
type Vhacd<'a> = dyn Fn(&[Point3<f32>], &[[u32; 3]], &VHACDParameters) -> SharedShape + 'a;

/// [`decompose`] with the VHACD to call; with none, a mesh that needs one gets its hull.
fn decompose_with(
    path: &Path,
    vertices: &[Point3<f32>],
    indices: &[[u32; 3]],
    vhacd: VhacdSpec,
    store: &MeshStore,
    run_vhacd: Option<&Vhacd<'_>>,
) -> Result<Decomposition> {
    let degenerate = || Error::mesh(path, "mesh", "degenerate: its triangles enclose no volume");
    let try_hull = |points: &[Point3<f32>]| match crate::guard::catch(|| hull(points)) {
        Ok(Ok(c)) if usable(&c) => Ok(c),
        Ok(_) => Err(None),
        Err(p) => Err(Some(p.message)),
    };
    // parry's hull gives up on some point sets through rounding alone ("exiting an unfinished
    // work"); the same vertices welded to a 1/10000 of the mesh's size hull fine.
    let mut hull_note = None;
    let convex = match try_hull(vertices) {
        Ok(c) => c,
        Err(first) => {
            let welded = weld(vertices, extent(vertices) * 1e-4);
            match try_hull(&welded) {
                Ok(c) => {
                    let why = first
                        .map(|m| format!("parry panicked: {m}"))
                        .unwrap_or("it failed".into());
                    hull_note = Some(format!(
                        "the hull of its vertices welded at 1e-4 of its size (the exact hull: {why})"
                    ));
                    c
                }
                Err(None) => return Err(degenerate()),
                Err(Some(m)) => {
                    return Err(Error::mesh(
                        path,
                        "mesh",
                        format!("its convex hull cannot be computed (parry panicked: {m})"),
                    ))
                }
            }
        }
    };
    let hull_volume = volume(convex.as_ref());
    if !(hull_volume.is_finite() && hull_volume > 0.0) {
        return Err(degenerate());
    }
    // Within 5 % of its hull it is convex for every purpose of a grasp.
    if mesh_volume(vertices, indices) >= 0.95 * hull_volume {
        return Ok(Decomposition {
            shape: convex,
            fallback: hull_note,
        });
    }
    let Some(run_vhacd) = run_vhacd else {
        return Ok(Decomposition {
            shape: convex,
            fallback: hull_note,
        });
    };
    let mut failures: Vec<String> = Vec::new();
    for (k, (params, name)) in vhacd_attempts(vhacd).into_iter().enumerate() {
        // What VHACD made, as the store keeps it, or (for a shape it cannot keep) as it is.
        let mut unstored = None;
        let out = store.vhacd(vertices, indices, &params, || {
            match crate::guard::catch(|| run_vhacd(vertices, indices, &params)) {
                Ok(shape) => {
                    let pieces = raw_pieces(&shape);
                    storable(&pieces).unwrap_or_else(|| {
                        unstored = Some(pieces);
                        VhacdOutput::Uncacheable
                    })
                }
                Err(p) => VhacdOutput::Panicked(p.message),
            }
        });
        let pieces = match out {
            VhacdOutput::Pieces(p) => Some(p.into_iter().map(|(pose, c)| (pose, RawPiece::Corners(c))).collect()),
            VhacdOutput::Uncacheable => unstored.take(),
            VhacdOutput::Panicked(m) => {
                failures.push(format!("{name}: panicked: {m}"));
                continue;
            }
        };
        if let Some(shape) = pieces.and_then(whole_pieces).filter(usable) {
            let fallback = (k > 0).then(|| format!("{name} (after {})", failures.join("; ")));
            return Ok(Decomposition { shape, fallback });
        }
        let why = "no usable pieces".to_string();
        failures.push(format!("{name}: {why}"));
    }
    let hull = hull_note.unwrap_or_else(|| "convex hull".into());
    Ok(Decomposition {
        shape: convex,
        fallback: Some(format!("{hull} (after {})", failures.join("; "))),
    })
}

/// Vertices snapped to a grid of `step` with repeats dropped, in first-seen order.
fn weld(vertices: &[Point3<f32>], step: f32) -> Vec<Point3<f32>> {
    let mut seen = std::collections::HashSet::new();
    vertices
        .iter()
        .map(|p| p.map(|c| (c / step).round() * step))
        .filter(|p| seen.insert(p.coords.map(f32::to_bits).data.0))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::mesh::read_mesh;
    use super::super::test_support::box_obj;
    use super::super::MeshDirSource;
    use super::*;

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
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        let pieces = |name: &str| {
            let m = templates.iter().find(|m| m.name == name).unwrap();
            crate::catalog::shapes::convex_pieces(&m.parts[0].shape).len()
        };
        assert_eq!(pieces("box"), 1);
        assert!(pieces("dumbbell") >= 2);
        let m = templates.iter().find(|m| m.name == "dumbbell").unwrap();
        let v = m.volume();
        assert!((v - 2.0 * 0.03f32.powi(3)).abs() / v < 0.3, "decomposition volume {v}");
    }

    /// An L-shaped solid (two boxes' corners): far from convex, so VHACD is asked.
    fn l_shape() -> (Vec<Point3<f32>>, Vec<[u32; 3]>) {
        let text = box_obj([0.06, 0.02, 0.02], [0.0; 3]) + &box_obj([0.02, 0.02, 0.06], [-0.02, 0.0, 0.04]);
        let d = tempfile::tempdir().unwrap();
        let path = d.path().join("l.obj");
        // The second box's faces index its own 8 vertices.
        let text: String = text
            .lines()
            .enumerate()
            .map(|(n, l)| match (n >= 20, l.strip_prefix("f ")) {
                (true, Some(rest)) => {
                    let idx: Vec<usize> = rest.split(' ').map(|i| i.parse::<usize>().unwrap() + 8).collect();
                    format!("f {} {} {}\n", idx[0], idx[1], idx[2])
                }
                _ => format!("{l}\n"),
            })
            .collect();
        std::fs::write(&path, text).unwrap();
        let raw = read_mesh(&path).unwrap();
        (raw.vertices, raw.indices)
    }

    #[test]
    fn a_mesh_vhacd_panics_on_is_retried_then_gets_its_convex_hull_and_says_so() {
        let (v, i) = l_shape();
        let calls = std::cell::Cell::new(0);
        // VHACD as parry 0.25.3 fails on some real-world meshes.
        let failing = |_: &[Point3<f32>], _: &[[u32; 3]], _: &VHACDParameters| -> SharedShape {
            calls.set(calls.get() + 1);
            panic!("called `Result::unwrap()` on an `Err` value: InternalError(\"Internal error: exiting an unfinished work.\")")
        };
        let d = decompose_with(
            Path::new("odd.obj"),
            &v,
            &i,
            VhacdSpec::default(),
            &MeshStore::disabled(),
            Some(&failing),
        )
        .unwrap();
        assert_eq!(calls.get(), 3, "three parameter sets are tried");
        let note = d.fallback.expect("the fallback is recorded");
        assert!(
            note.starts_with("convex hull (after VHACD at resolution 64: panicked: called"),
            "{note}"
        );
        assert!(
            note.contains("VHACD at resolution 32 with exact hulls: panicked"),
            "{note}"
        );
        assert!(d.shape.as_convex_polyhedron().is_some(), "the mesh's hull");
    }

    #[test]
    fn a_second_vhacd_parameter_set_is_used_when_the_first_panics() {
        let (v, i) = l_shape();
        let first = std::cell::Cell::new(true);
        let flaky = |v: &[Point3<f32>], i: &[[u32; 3]], p: &VHACDParameters| -> SharedShape {
            if first.replace(false) {
                panic!("exiting an unfinished work");
            }
            SharedShape::convex_decomposition_with_params(v, i, p)
        };
        let d = decompose_with(
            Path::new("odd.obj"),
            &v,
            &i,
            VhacdSpec::default(),
            &MeshStore::disabled(),
            Some(&flaky),
        )
        .unwrap();
        assert_eq!(
            d.fallback.as_deref(),
            Some("VHACD at resolution 48 (after VHACD at resolution 64: panicked: exiting an unfinished work)")
        );
        assert!(crate::catalog::shapes::convex_pieces(&d.shape).len() >= 2);
        // Parry's own VHACD decomposes it at the usual parameters, with no note.
        assert!(
            decompose(Path::new("l.obj"), &v, &i, VhacdSpec::default(), &MeshStore::disabled())
                .unwrap()
                .fallback
                .is_none()
        );
    }

    /// The OBJ text of `boxes` (size, centre), each its own `o` object when `objects`, else all
    /// in one.
    fn boxes_obj(boxes: &[([f32; 3], [f32; 3])], objects: bool) -> String {
        let mut out = String::new();
        for (k, (size, centre)) in boxes.iter().enumerate() {
            if objects {
                out += &format!("o part_{k}\n");
            }
            for line in box_obj(*size, *centre).lines() {
                out += &match line.strip_prefix("f ") {
                    Some(rest) => {
                        let idx: Vec<usize> = rest.split(' ').map(|i| i.parse::<usize>().unwrap() + 8 * k).collect();
                        format!("f {} {} {}\n", idx[0], idx[1], idx[2])
                    }
                    None => format!("{line}\n"),
                };
            }
        }
        out
    }

    fn stored(dir: &Path) -> usize {
        std::fs::read_dir(dir.join("decompositions")).map_or(0, |d| d.count())
    }

    #[test]
    fn an_obj_of_convex_objects_is_its_own_decomposition_and_skips_vhacd() {
        let d = tempfile::tempdir().unwrap();
        let apart = [([0.03; 3], [-0.04, 0.0, 0.0]), ([0.03; 3], [0.04, 0.0, 0.0])];
        let path = d.path().join("parts.obj");
        std::fs::write(&path, boxes_obj(&apart, true)).unwrap();
        let raw = read_mesh(&path).unwrap();
        assert_eq!(raw.parts, vec![0..12, 12..24]);
        let store = MeshStore::at(d.path().join("store"));
        let (_, dec) =
            scaled_decomposition(&path, &raw, Vector3::repeat(1.0), VhacdSpec::default(), Some(&store)).unwrap();
        let pieces = crate::catalog::shapes::convex_pieces(&dec.shape);
        assert_eq!(pieces.len(), 2, "one hull per object of the file");
        assert!(dec.fallback.is_none());
        assert_eq!(stored(&d.path().join("store")), 0, "VHACD never ran");
        let v = dec.shape.mass_properties(1.0).mass();
        assert!((v - 2.0 * 0.03f32.powi(3)).abs() < 1e-7, "the parts' own volume, {v}");
        // The same boxes as one object: its hull is mostly air, so VHACD decomposes it.
        let whole = d.path().join("whole.obj");
        std::fs::write(&whole, boxes_obj(&apart, false)).unwrap();
        let raw = read_mesh(&whole).unwrap();
        assert!(raw.parts.is_empty());
        scaled_decomposition(&whole, &raw, Vector3::repeat(1.0), VhacdSpec::default(), Some(&store)).unwrap();
        assert_eq!(stored(&d.path().join("store")), 1);
    }

    #[test]
    fn an_obj_with_one_non_convex_object_is_decomposed_whole() {
        let d = tempfile::tempdir().unwrap();
        // The second object is itself two boxes apart: not convex, so the file is not a
        // decomposition, and VHACD gets the whole mesh.
        let text = boxes_obj(&[([0.03; 3], [-0.06, 0.0, 0.0])], true)
            + &boxes_obj(&[([0.02; 3], [0.0, 0.0, 0.0]), ([0.02; 3], [0.05, 0.0, 0.0])], false)
                .lines()
                .map(|l| match l.strip_prefix("f ") {
                    Some(rest) => {
                        let idx: Vec<usize> = rest.split(' ').map(|i| i.parse::<usize>().unwrap() + 8).collect();
                        format!("f {} {} {}\n", idx[0], idx[1], idx[2])
                    }
                    None => format!("{l}\n"),
                })
                .fold("o dumbbell\n".to_string(), |a, l| a + &l);
        let path = d.path().join("mixed.obj");
        std::fs::write(&path, text).unwrap();
        let raw = read_mesh(&path).unwrap();
        assert_eq!(raw.parts.len(), 2);
        let store = MeshStore::at(d.path().join("store"));
        let (_, dec) =
            scaled_decomposition(&path, &raw, Vector3::repeat(1.0), VhacdSpec::default(), Some(&store)).unwrap();
        assert_eq!(stored(&d.path().join("store")), 1, "VHACD ran on the whole mesh");
        assert!(crate::catalog::shapes::convex_pieces(&dec.shape).len() >= 3);
    }

    #[test]
    fn millimetre_meshes_are_caught() {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("mm.obj"), box_obj([50.0, 40.0, 30.0], [0.0; 3])).unwrap();
        let err = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled())
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("mm.obj") && err.contains("millimetres"), "{err}");
    }
}
