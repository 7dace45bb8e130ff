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
use super::store::{MeshStore, VhacdOutput};
use super::{Appearance, Category, ObjectModel, ObjectSource, Part, Texture, VisualMesh};
use crate::error::{Error, Result};
use crate::rng::{rng_for, Stream};
use crate::scene::ObjectsSpec;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use parry3d::bounding_volume::BoundingVolume as _;
use parry3d::shape::SharedShape;
use parry3d::transformation::vhacd::VHACDParameters;
use rand::Rng as _;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A mesh as read from its file, unscaled.
#[derive(Debug, Clone)]
pub struct RawMesh {
    pub vertices: Vec<Point3<f32>>,
    pub indices: Vec<[u32; 3]>,
    /// The triangles of each object of an OBJ file with several (`o`/`g`), in order; empty for
    /// a mesh of one part.
    pub parts: Vec<std::ops::Range<usize>>,
}

/// Largest object extent accepted after scaling; a larger one is almost always a mesh in
/// millimetres, and would make nonsense physics.
const MAX_EXTENT: f32 = 0.6;

/// Smallest object extent accepted after scaling: 5 mm, below anything a parallel-jaw gripper
/// picks from clutter. A smaller one is almost always a unit slip (a mesh in metres given a
/// millimetre scale, or a file in kilometres), and its physics would be a speck.
const MIN_EXTENT: f32 = 0.005;

/// A collision shape and, when the usual way of making it failed, what was used instead.
#[derive(Debug, Clone)]
pub struct Decomposition {
    pub shape: SharedShape,
    /// One line: what was used and why (`convex hull (VHACD panicked: ...)`); None when the
    /// mesh got its convex hull or VHACD decomposition at the usual parameters.
    pub fallback: Option<String>,
}

/// What an imported object or mesh is made of: one collision shape, what is drawn, and how the
/// shape was made when a fallback was needed. The cache keeps one per mesh file and scale.
#[derive(Clone)]
pub struct Imported {
    pub shape: SharedShape,
    pub visual: Arc<VisualMesh>,
    pub fallback: Option<String>,
}

impl Imported {
    fn of(visual: VisualMesh, d: Decomposition) -> Imported {
        Imported {
            shape: d.shape,
            visual: Arc::new(visual),
            fallback: d.fallback,
        }
    }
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

/// A mesh file at a scale: its canonical path and the scale's bits.
type MeshKey = (PathBuf, [u32; 3]);

/// A mesh an object file uses: its key, the path as the file gives it (for notes) and the scale.
#[derive(Debug, Clone)]
struct MeshUse {
    key: MeshKey,
    path: PathBuf,
    scale: Vector3<f32>,
}

/// Meshes loaded so far, keyed by canonical path (raw) and by path and scale (shapes).
#[derive(Default)]
pub struct MeshCache {
    /// How non-convex meshes are decomposed.
    pub vhacd: VhacdSpec,
    /// Where VHACD's answers are kept between runs.
    pub store: MeshStore,
    /// Check meshes without decomposing them: [`MeshCache::scaled`] gives the mesh's hull (after
    /// every check a decomposition makes) and records the use, for [`MeshCache::fill`] later.
    defer: bool,
    raw: HashMap<PathBuf, Arc<RawMesh>>,
    shapes: HashMap<MeshKey, Imported>,
    /// The uses [`MeshCache::scaled`] was asked for while deferring, in order.
    deferred: Vec<MeshUse>,
    /// Number of mesh files read from disk.
    pub files_read: usize,
}

impl MeshCache {
    /// The raw mesh of a file and its canonical path, reading it only the first time.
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

    /// Collision shape and visual mesh of a file at a scale, computed once; a fallback it
    /// needed is in [`Imported::fallback`] (a folder's notes are made from those).
    pub fn scaled(&mut self, path: &Path, scale: Vector3<f32>) -> Result<Imported> {
        let (raw, canonical) = self.raw_keyed(path)?;
        let key = (canonical, scale.map(f32::to_bits).into());
        if let Some(v) = self.shapes.get(&key) {
            return Ok(v.clone());
        }
        if self.defer {
            let (visual, d) = scaled_decomposition(path, &raw, scale, self.vhacd, None)?;
            self.deferred.push(MeshUse {
                key,
                path: path.to_path_buf(),
                scale,
            });
            return Ok(Imported::of(visual, d));
        }
        let (visual, d) = scaled_decomposition(path, &raw, scale, self.vhacd, Some(&self.store))?;
        let v = Imported::of(visual, d);
        self.shapes.insert(key, v.clone());
        Ok(v)
    }

    /// Decomposes the meshes of `uses` not decomposed yet, on every core (each mesh is
    /// independent of the others, so the shapes do not depend on the number of threads).
    fn fill(&mut self, uses: &[MeshUse]) -> Result<()> {
        let mut todo: Vec<&MeshUse> = Vec::new();
        for u in uses {
            if !self.shapes.contains_key(&u.key) && !todo.iter().any(|t| t.key == u.key) {
                todo.push(u);
            }
        }
        let raws: Vec<Arc<RawMesh>> = todo
            .iter()
            .map(|u| {
                self.raw
                    .get(&u.key.0)
                    .cloned()
                    .ok_or_else(|| Error::Internal(format!("{} was not read", u.path.display())))
            })
            .collect::<Result<_>>()?;
        let threads = std::thread::available_parallelism()
            .map_or(1, |n| n.get())
            .min(todo.len().max(1));
        let (vhacd, store) = (self.vhacd, &self.store);
        let mut done: Vec<Option<Result<(VisualMesh, Decomposition)>>> = (0..todo.len()).map(|_| None).collect();
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..threads)
                .map(|t| {
                    let (todo, raws) = (&todo, &raws);
                    scope.spawn(move || {
                        (t..todo.len())
                            .step_by(threads)
                            .map(|k| {
                                (
                                    k,
                                    scaled_decomposition(&todo[k].path, &raws[k], todo[k].scale, vhacd, Some(store)),
                                )
                            })
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for w in workers {
                // A panic here is a bug of ours (decompositions run behind guard::catch).
                if let Ok(results) = w.join() {
                    for (k, r) in results {
                        done[k] = Some(r);
                    }
                }
            }
        });
        for (u, r) in todo.iter().zip(done) {
            let (visual, d) =
                r.ok_or_else(|| Error::Internal(format!("decomposing {} panicked", u.path.display())))??;
            self.shapes.insert(u.key.clone(), Imported::of(visual, d));
        }
        Ok(())
    }
}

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

/// An object under [`MIN_EXTENT`] across is refused with the `scale` hint. Checked on whole
/// objects: one mesh of a URDF may be a small detail of a large object.
fn check_min_extent(path: &Path, ext: f32) -> Result<()> {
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
fn compact(raw: &RawMesh) -> RawMesh {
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

fn first_non_finite(v: &[Point3<f32>]) -> Option<usize> {
    v.iter().position(|p| !p.coords.iter().all(|c| c.is_finite()))
}

/// A mesh has triangles, finite vertices, and indices that name vertices.
fn check_mesh(path: &Path, raw: &RawMesh) -> Result<()> {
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
    super::shapes::convex_pieces(shape)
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
    let pieces = super::shapes::convex_pieces(shape);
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

/// A folder of user objects. Every file is read and checked when the folder is loaded, so a bad
/// one is reported before any simulation starts; the costly part, decomposing non-convex
/// meshes, waits until a pile draws the object, and then runs for all the objects a draw needs
/// at once, on every core. A pile of 10 from a folder of 100 decomposes at most 10 files.
pub struct MeshDirSource {
    /// The object files in drawing order: URDFs by name, then bare meshes by name.
    files: Vec<ObjectFile>,
    spec: ObjectsSpec,
    loaded: Mutex<Loaded>,
    /// Mesh files read from disk (each once).
    pub mesh_files_read: usize,
    /// SHA-256 of every URDF and mesh file read, by path.
    pub inputs: std::collections::BTreeMap<String, String>,
}

struct ObjectFile {
    path: PathBuf,
    urdf: bool,
    /// The meshes it uses, in the order it uses them.
    meshes: Vec<MeshUse>,
}

struct Loaded {
    cache: MeshCache,
    /// Each file's object, once drawn.
    templates: Vec<Option<ObjectModel>>,
}

impl MeshDirSource {
    /// Scans `dir` for `.urdf`, `.obj` and `.stl` files and checks them all. Bare meshes that a
    /// URDF of the folder references are that URDF's parts, not objects of their own. VHACD's
    /// decompositions are read from and kept in `store`.
    pub fn load(dir: &Path, spec: &ObjectsSpec, store: &MeshStore) -> Result<MeshDirSource> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::MeshDir {
            dir: dir.to_path_buf(),
            message: format!("cannot read the mesh folder: {e}"),
        })?;
        let mut paths: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        paths.sort();
        let ext = |p: &Path| {
            p.extension()
                .and_then(|e| e.to_str())
                .map(str::to_ascii_lowercase)
                .unwrap_or_default()
        };
        let urdfs: Vec<&PathBuf> = paths.iter().filter(|p| ext(p) == "urdf").collect();
        let mut cache = MeshCache {
            vhacd: VhacdSpec::of(spec),
            store: store.clone(),
            defer: true,
            ..MeshCache::default()
        };
        let mut files = Vec::new();
        for path in &urdfs {
            load_urdf(path, spec, &mut cache)?;
            files.push(ObjectFile {
                path: path.to_path_buf(),
                urdf: true,
                meshes: std::mem::take(&mut cache.deferred),
            });
        }
        let referenced: Vec<PathBuf> = cache.raw.keys().cloned().collect();
        for path in paths.iter().filter(|p| matches!(ext(p).as_str(), "obj" | "stl")) {
            let canon = std::fs::canonicalize(path).map_err(|e| Error::io(path, e))?;
            if referenced.contains(&canon) {
                continue;
            }
            load_bare_mesh(path, spec, &mut cache)?;
            files.push(ObjectFile {
                path: path.clone(),
                urdf: false,
                meshes: std::mem::take(&mut cache.deferred),
            });
        }
        if files.is_empty() {
            return Err(Error::MeshDir {
                dir: dir.to_path_buf(),
                message: "holds no .urdf, .obj or .stl file".into(),
            });
        }
        // Keyed relative to the folder, so the same folder elsewhere is the same input.
        let canonical_dir = std::fs::canonicalize(dir).unwrap_or_else(|_| dir.to_path_buf());
        let mut inputs = std::collections::BTreeMap::new();
        for path in urdfs.iter().copied().chain(cache.raw.keys()) {
            let key = path
                .strip_prefix(dir)
                .or_else(|_| path.strip_prefix(&canonical_dir))
                .unwrap_or(path);
            inputs.insert(key.display().to_string(), crate::provenance::sha256_file(path)?);
        }
        cache.defer = false;
        Ok(MeshDirSource {
            mesh_files_read: cache.files_read,
            inputs,
            spec: spec.clone(),
            loaded: Mutex::new(Loaded {
                cache,
                templates: files.iter().map(|_| None).collect(),
            }),
            files,
        })
    }

    /// How many objects the folder holds.
    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }

    fn lock(&self) -> Result<std::sync::MutexGuard<'_, Loaded>> {
        self.loaded
            .lock()
            .map_err(|_| Error::Internal("a thread panicked while loading a mesh folder".into()))
    }

    /// The objects of files `ks` (indices into the folder's drawing order), decomposing those
    /// not decomposed yet, all together.
    pub fn templates(&self, ks: &[usize]) -> Result<Vec<ObjectModel>> {
        let mut loaded = self.lock()?;
        let missing: std::collections::BTreeSet<usize> =
            ks.iter().copied().filter(|&k| loaded.templates[k].is_none()).collect();
        let uses: Vec<MeshUse> = missing.iter().flat_map(|&k| self.files[k].meshes.clone()).collect();
        loaded.cache.fill(&uses)?;
        for &k in &missing {
            let file = &self.files[k];
            // Every mesh is in the cache now: this only assembles the object.
            let model = if file.urdf {
                load_urdf(&file.path, &self.spec, &mut loaded.cache)?
            } else {
                load_bare_mesh(&file.path, &self.spec, &mut loaded.cache)?
            };
            loaded.templates[k] = Some(model);
        }
        ks.iter()
            .map(|&k| {
                loaded.templates[k]
                    .clone()
                    .ok_or_else(|| Error::Internal(format!("{} was not loaded", self.files[k].path.display())))
            })
            .collect()
    }

    /// Every object of the folder, decomposed.
    pub fn all(&self) -> Result<Vec<ObjectModel>> {
        self.templates(&(0..self.files.len()).collect::<Vec<_>>())
    }
}

impl ObjectSource for MeshDirSource {
    fn name(&self) -> &'static str {
        "mesh-dir"
    }

    fn inputs(&self) -> std::collections::BTreeMap<String, String> {
        self.inputs.clone()
    }

    /// The fallbacks of the objects decomposed so far, in the folder's order (so the same
    /// objects give the same lines whatever order they were drawn in).
    fn notes(&self) -> Vec<String> {
        let Ok(loaded) = self.lock() else { return Vec::new() };
        let mut seen = std::collections::HashSet::new();
        let mut notes = Vec::new();
        for (file, template) in self.files.iter().zip(&loaded.templates) {
            if template.is_none() {
                continue;
            }
            for u in &file.meshes {
                if !seen.insert(u.key.clone()) {
                    continue;
                }
                if let Some(f) = loaded.cache.shapes.get(&u.key).and_then(|i| i.fallback.as_ref()) {
                    notes.push(format!("{}: {f}", u.path.display()));
                }
            }
        }
        notes
    }

    fn load_all(&self) -> Result<()> {
        self.all().map(|_| ())
    }

    /// Draws each object uniformly from the folder's files; instances share shapes and meshes.
    fn objects(&self, count: u32, seed: u64) -> Result<Vec<ObjectModel>> {
        let ks: Vec<usize> = (0..count)
            .map(|i| rng_for(seed, Stream::Mix, i as u64).random_range(0..self.files.len()))
            .collect();
        self.templates(&ks)
    }
}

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

fn load_bare_mesh(path: &Path, spec: &ObjectsSpec, cache: &mut MeshCache) -> Result<ObjectModel> {
    let imported = cache.scaled(path, Vector3::repeat(spec.mesh_scale))?;
    bare_object(path, imported, spec)
}

/// A bare mesh (the contents of `path`) as an object, as a mesh folder loads it: scaled by
/// `mesh_scale`, checked for size, decomposed. Never panics: a mesh ends as an object (perhaps
/// with a [`ObjectModel::collision_fallback`]) or a typed error.
pub fn mesh_object(path: &Path, raw: &RawMesh, spec: &ObjectsSpec) -> Result<ObjectModel> {
    let (visual, d) = scaled_decomposition(
        path,
        raw,
        Vector3::repeat(spec.mesh_scale),
        VhacdSpec::of(spec),
        Some(&MeshStore::disabled()),
    )?;
    bare_object(path, Imported::of(visual, d), spec)
}

/// A decomposed bare mesh as an object of its own: the size check, the scene's mass and
/// friction, and a stable colour from its name (the same file looks the same in every run).
fn bare_object(path: &Path, imported: Imported, spec: &ObjectsSpec) -> Result<ObjectModel> {
    check_min_extent(path, extent(&imported.visual.vertices))?;
    let h = stem(path)
        .bytes()
        .fold(0u32, |h, b| h.wrapping_mul(31).wrapping_add(b as u32));
    let color = super::hsv((h % 360) as f32 / 360.0, 0.5, 0.8);
    Ok(single_part(
        stem(path),
        imported,
        spec.mesh_mass,
        spec.mesh_friction,
        color,
    ))
}

use crate::error::one_line;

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
            let pieces = super::shapes::convex_pieces(&shape)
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
    let pieces = super::shapes::convex_pieces(&shape)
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
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        assert_eq!(src.mesh_files_read, 1);
        assert_eq!(templates.len(), 2, "the referenced OBJ is not an object of its own");
        // Same file and scale: the very same collision shape.
        let (a, b) = (&templates[0].parts[0].shape, &templates[1].parts[0].shape);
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
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        let m = &templates[0];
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
        let src = MeshDirSource::load(d.path(), &ObjectsSpec::default(), &MeshStore::disabled()).unwrap();
        let templates = src.all().unwrap();
        let pieces = |name: &str| {
            let m = templates.iter().find(|m| m.name == name).unwrap();
            super::super::shapes::convex_pieces(&m.parts[0].shape).len()
        };
        assert_eq!(pieces("box"), 1);
        assert!(pieces("dumbbell") >= 2);
        let m = templates.iter().find(|m| m.name == "dumbbell").unwrap();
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
        assert!(super::super::shapes::convex_pieces(&d.shape).len() >= 2);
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
        let pieces = super::super::shapes::convex_pieces(&dec.shape);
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
        assert!(super::super::shapes::convex_pieces(&dec.shape).len() >= 3);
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
