//! The meshes of a folder, each file read once and decomposed once per scale, however many
//! URDFs use it: object files share meshes, and decomposing is the costly part of a load.
//!
//! The cache can also defer: record which meshes an object uses and decompose them later, all
//! together on every core, when a pile first draws the object ([`super::MeshDirSource`]).

use super::decompose::{scaled_decomposition, Decomposition, VhacdSpec};
use super::mesh::{read_mesh, RawMesh};
use crate::catalog::store::MeshStore;
use crate::catalog::VisualMesh;
use crate::error::{Error, Result};
use nalgebra::Vector3;
use parry3d::shape::SharedShape;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What an imported object or mesh is made of: one collision shape, what is drawn, and how the
/// shape was made when a fallback was needed. The cache keeps one per mesh file and scale.
#[derive(Clone)]
pub struct Imported {
    pub shape: SharedShape,
    pub visual: Arc<VisualMesh>,
    pub fallback: Option<String>,
}

impl Imported {
    pub(super) fn of(visual: VisualMesh, d: Decomposition) -> Imported {
        Imported {
            shape: d.shape,
            visual: Arc::new(visual),
            fallback: d.fallback,
        }
    }
}

/// A mesh file at a scale: its canonical path and the scale's bits.
type MeshKey = (PathBuf, [u32; 3]);

/// A mesh an object file uses: its key, the path as the file gives it (for notes) and the scale.
#[derive(Debug, Clone)]
pub(super) struct MeshUse {
    pub(super) key: MeshKey,
    pub(super) path: PathBuf,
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
    pub(super) defer: bool,
    pub(super) raw: HashMap<PathBuf, Arc<RawMesh>>,
    pub(super) shapes: HashMap<MeshKey, Imported>,
    /// The uses [`MeshCache::scaled`] was asked for while deferring, in order.
    pub(super) deferred: Vec<MeshUse>,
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
    pub(super) fn fill(&mut self, uses: &[MeshUse]) -> Result<()> {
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

#[cfg(test)]
mod tests {
    use super::super::test_support::{box_obj, urdf};
    use super::super::MeshDirSource;
    use crate::catalog::store::MeshStore;
    use crate::scene::ObjectsSpec;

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
}
