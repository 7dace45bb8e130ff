//! A folder of user objects as an [`ObjectSource`]: which files are objects, checking them all
//! up front, and decomposing only what piles draw.

use super::cache::{Imported, MeshCache, MeshUse};
use super::decompose::{scaled_decomposition, VhacdSpec};
use super::mesh::{check_min_extent, extent, RawMesh};
use super::urdf::load_urdf;
use super::{single_part, stem};
use crate::catalog::store::MeshStore;
use crate::catalog::{ObjectModel, ObjectSource};
use crate::error::{Error, Result};
use crate::rng::{rng_for, Stream};
use crate::scene::ObjectsSpec;
use nalgebra::Vector3;
use rand::Rng as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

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
    let color = crate::catalog::hsv((h % 360) as f32 / 360.0, 0.5, 0.8);
    Ok(single_part(
        stem(path),
        imported,
        spec.mesh_mass,
        spec.mesh_friction,
        color,
    ))
}
