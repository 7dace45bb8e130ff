//! Convex decompositions kept on disk between runs.
//!
//! VHACD is nearly all the cost of importing a mesh (seconds a file; reading, checking and
//! hulling it take milliseconds), and its result depends only on what goes in. So the store
//! keeps VHACD's raw output, one file per input, keyed by the SHA-256 of everything VHACD sees:
//! the scaled vertices and triangles as bytes, its parameters, [`ALGORITHM`] (the version of
//! our own steps around it) and the parry version that computed it. What is stored is VHACD's
//! answer before any of our post-processing (each piece's corners, or the panic it raised), and
//! everything after it (rebuilding the pieces' hulls, the usability checks, the fallbacks) runs
//! again on every load, so a stored decomposition gives the same shapes, bit for bit, as a
//! fresh one (tests/mesh_cache.rs checks whole runs).
//!
//! An entry carries a SHA-256 of its own contents; one that is truncated, corrupt or in another
//! format is never trusted: it is computed again and overwritten. Entries are written to a
//! temporary file and renamed, so processes sharing a store (shards on one machine) never read
//! half an entry. A store that cannot be written to slows a run down and says nothing else: the
//! decomposition is the same either way.
//!
//! ```
//! use pmsgp::catalog::store::MeshStore;
//! # fn main() -> std::io::Result<()> {
//! let dir = tempfile::tempdir()?;
//! let store = MeshStore::at(dir.path());
//! assert!(store.dir().is_some());
//! assert!(MeshStore::disabled().dir().is_none());
//! # Ok(())
//! # }
//! ```

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion};
use parry3d::transformation::vhacd::VHACDParameters;
use parry3d::transformation::voxelization::FillMode;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The version of what the store's key does not see: how VHACD's output is taken apart into
/// pieces here. Bump it when that changes, and every entry is computed again.
pub const ALGORITHM: u32 = 1;

/// The parry version whose VHACD made an entry (Cargo.toml pins it exactly).
const PARRY: &str = "parry3d 0.25.3";

const MAGIC: &[u8; 8] = b"PMSGPVH1";

/// Where imported meshes' decompositions are kept: a folder, or nowhere.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct MeshStore {
    dir: Option<PathBuf>,
}

/// The default folder, relative to the working directory (ignored by git in this repository).
pub const DEFAULT_DIR: &str = ".cache/pmsgp";

impl MeshStore {
    /// No store: every decomposition is computed.
    pub fn disabled() -> MeshStore {
        MeshStore { dir: None }
    }

    /// A store in `dir` (created when first written to).
    pub fn at(dir: impl Into<PathBuf>) -> MeshStore {
        MeshStore { dir: Some(dir.into()) }
    }

    /// The store a command line asks for: `--no-cache` (or `PMSGP_NO_CACHE` set to anything
    /// but empty or `0`) turns it off, else `--cache-dir`, else `PMSGP_CACHE_DIR`, else
    /// [`DEFAULT_DIR`].
    pub fn resolve(cache_dir: Option<PathBuf>, no_cache: bool, env: impl Fn(&str) -> Option<String>) -> MeshStore {
        let env_off = env("PMSGP_NO_CACHE").is_some_and(|v| !v.is_empty() && v != "0");
        if no_cache || env_off {
            return MeshStore::disabled();
        }
        let dir = cache_dir
            .or_else(|| env("PMSGP_CACHE_DIR").filter(|v| !v.is_empty()).map(PathBuf::from))
            .unwrap_or_else(|| PathBuf::from(DEFAULT_DIR));
        MeshStore::at(dir)
    }

    pub fn dir(&self) -> Option<&Path> {
        self.dir.as_deref()
    }

    fn entry(&self, key: &str) -> Option<PathBuf> {
        self.dir
            .as_ref()
            .map(|d| d.join("decompositions").join(format!("{key}.bin")))
    }

    /// VHACD's answer for these inputs: from the store when it holds a sound entry, else from
    /// `compute`, which is then stored (unless it returned [`VhacdOutput::Uncacheable`]).
    pub fn vhacd(
        &self,
        vertices: &[Point3<f32>],
        indices: &[[u32; 3]],
        params: &VHACDParameters,
        compute: impl FnOnce() -> VhacdOutput,
    ) -> VhacdOutput {
        let Some(path) = self.entry(&key(vertices, indices, params)) else {
            return compute();
        };
        if let Some(found) = std::fs::read(&path).ok().and_then(|b| decode(&b)) {
            return found;
        }
        let out = compute();
        if let Some(bytes) = encode(&out) {
            // A store that cannot be written to costs time, never a result.
            let _ = write_atomic(&path, &bytes);
        }
        out
    }
}

/// What one call of VHACD gave.
#[derive(Debug, Clone, PartialEq)]
pub enum VhacdOutput {
    /// Each piece's pose and its corners (a convex polyhedron's points), in VHACD's order.
    Pieces(Vec<(Isometry3<f32>, Vec<Point3<f32>>)>),
    /// It panicked, with this message.
    Panicked(String),
    /// A piece that is not a polyhedron: kept in memory, never stored.
    Uncacheable,
}

/// The entry's name: SHA-256 over everything that decides VHACD's output.
pub fn key(vertices: &[Point3<f32>], indices: &[[u32; 3]], p: &VHACDParameters) -> String {
    let mut h = Sha256::new();
    h.update(MAGIC);
    h.update(ALGORITHM.to_le_bytes());
    h.update(PARRY.as_bytes());
    // Every field of the parameters, so a change of any one is another entry.
    h.update(p.concavity.to_le_bytes());
    h.update(p.alpha.to_le_bytes());
    h.update(p.beta.to_le_bytes());
    h.update(p.resolution.to_le_bytes());
    h.update(p.plane_downsampling.to_le_bytes());
    h.update(p.convex_hull_downsampling.to_le_bytes());
    let fill = match p.fill_mode {
        FillMode::SurfaceOnly => [0u8, 0],
        FillMode::FloodFill { detect_cavities } => [1, detect_cavities as u8],
    };
    h.update(fill);
    h.update([p.convex_hull_approximation as u8]);
    h.update(p.max_convex_hulls.to_le_bytes());
    h.update((vertices.len() as u64).to_le_bytes());
    for v in vertices {
        for c in v.coords.iter() {
            h.update(c.to_le_bytes());
        }
    }
    h.update((indices.len() as u64).to_le_bytes());
    for t in indices {
        for i in t {
            h.update(i.to_le_bytes());
        }
    }
    hex(&h.finalize())
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `MAGIC`, the SHA-256 of the body, the body.
fn encode(out: &VhacdOutput) -> Option<Vec<u8>> {
    let mut body = Vec::new();
    match out {
        VhacdOutput::Pieces(pieces) => {
            body.push(0u8);
            body.extend((pieces.len() as u32).to_le_bytes());
            for (pose, points) in pieces {
                let t = pose.translation.vector;
                let q = pose.rotation.quaternion().coords; // i, j, k, w
                for c in t.iter().chain(q.iter()) {
                    body.extend(c.to_le_bytes());
                }
                body.extend((points.len() as u32).to_le_bytes());
                for p in points {
                    for c in p.coords.iter() {
                        body.extend(c.to_le_bytes());
                    }
                }
            }
        }
        VhacdOutput::Panicked(message) => {
            body.push(1u8);
            body.extend((message.len() as u32).to_le_bytes());
            body.extend(message.as_bytes());
        }
        VhacdOutput::Uncacheable => return None,
    }
    let mut bytes = MAGIC.to_vec();
    bytes.extend(Sha256::digest(&body));
    bytes.extend(body);
    Some(bytes)
}

/// The entry's contents, or None for anything but a sound entry of this format.
fn decode(bytes: &[u8]) -> Option<VhacdOutput> {
    let rest = bytes.strip_prefix(MAGIC.as_slice())?;
    let (sum, body) = (rest.get(..32)?, rest.get(32..)?);
    if Sha256::digest(body).as_slice() != sum {
        return None;
    }
    let mut r = Reader(body);
    let out = match r.u8()? {
        0 => {
            let n = r.u32()? as usize;
            let mut pieces = Vec::with_capacity(n.min(4096));
            for _ in 0..n {
                let f: Vec<f32> = (0..7).map(|_| r.f32()).collect::<Option<_>>()?;
                let pose = Isometry3::from_parts(
                    Translation3::new(f[0], f[1], f[2]),
                    UnitQuaternion::new_unchecked(Quaternion::new(f[6], f[3], f[4], f[5])),
                );
                let m = r.u32()? as usize;
                let mut points = Vec::with_capacity(m.min(1 << 20));
                for _ in 0..m {
                    points.push(Point3::new(r.f32()?, r.f32()?, r.f32()?));
                }
                pieces.push((pose, points));
            }
            VhacdOutput::Pieces(pieces)
        }
        1 => {
            let n = r.u32()? as usize;
            VhacdOutput::Panicked(String::from_utf8(r.take(n)?.to_vec()).ok()?)
        }
        _ => return None,
    };
    r.0.is_empty().then_some(out)
}

struct Reader<'a>(&'a [u8]);

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let (head, tail) = (self.0.get(..n)?, self.0.get(n..)?);
        self.0 = tail;
        Some(head)
    }
    fn u8(&mut self) -> Option<u8> {
        Some(self.take(1)?[0])
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn f32(&mut self) -> Option<f32> {
        Some(f32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
}

fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let dir = path.parent().unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let tmp = dir.join(format!(
        ".{}.{}.{}.tmp",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("entry"),
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::write(&tmp, bytes)?;
    std::fs::rename(&tmp, path).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::Cell;

    fn params() -> VHACDParameters {
        VHACDParameters {
            resolution: 32,
            ..VHACDParameters::default()
        }
    }

    fn pieces() -> VhacdOutput {
        let pose = Isometry3::from_parts(
            Translation3::new(0.1, -0.2, 0.3),
            UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1),
        );
        let corners = vec![
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 1e-7),
        ];
        VhacdOutput::Pieces(vec![(pose, corners.clone()), (Isometry3::identity(), corners)])
    }

    const V: [Point3<f32>; 3] = [
        Point3::new(0.0, 0.0, 0.0),
        Point3::new(1.0, 0.0, 0.0),
        Point3::new(0.0, 1.0, 0.0),
    ];

    #[test]
    fn an_entry_reads_back_bit_for_bit() {
        for out in [pieces(), VhacdOutput::Panicked("index out of bounds".into())] {
            assert_eq!(decode(&encode(&out).unwrap()), Some(out));
        }
        assert!(encode(&VhacdOutput::Uncacheable).is_none());
    }

    #[test]
    fn a_stored_decomposition_is_computed_once_then_read() {
        let dir = tempfile::tempdir().unwrap();
        let store = MeshStore::at(dir.path());
        let calls = Cell::new(0);
        let compute = || {
            calls.set(calls.get() + 1);
            pieces()
        };
        assert_eq!(store.vhacd(&V, &[[0, 1, 2]], &params(), compute), pieces());
        assert_eq!(store.vhacd(&V, &[[0, 1, 2]], &params(), compute), pieces());
        assert_eq!(calls.get(), 1);
        // Another scale, other triangles or other parameters are other entries.
        let scaled: Vec<_> = V.iter().map(|p| p * 2.0).collect();
        store.vhacd(&scaled, &[[0, 1, 2]], &params(), compute);
        store.vhacd(&V, &[[0, 2, 1]], &params(), compute);
        let finer = VHACDParameters {
            resolution: 64,
            ..params()
        };
        store.vhacd(&V, &[[0, 1, 2]], &finer, compute);
        assert_eq!(calls.get(), 4);
    }

    #[test]
    fn a_corrupt_or_truncated_entry_is_computed_again_and_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let store = MeshStore::at(dir.path());
        let path = store.entry(&key(&V, &[[0, 1, 2]], &params())).unwrap();
        let good = encode(&pieces()).unwrap();
        let mut flipped = good.clone();
        *flipped.last_mut().unwrap() ^= 1;
        let mut other_format = good.clone();
        other_format[7] = b'0';
        for bad in [flipped, good[..good.len() - 3].to_vec(), other_format, vec![]] {
            std::fs::create_dir_all(path.parent().unwrap()).unwrap();
            std::fs::write(&path, &bad).unwrap();
            let calls = Cell::new(0);
            let out = store.vhacd(&V, &[[0, 1, 2]], &params(), || {
                calls.set(1);
                pieces()
            });
            assert_eq!((out, calls.get()), (pieces(), 1), "a bad entry is never trusted");
            assert_eq!(std::fs::read(&path).unwrap(), good, "and is replaced");
        }
    }

    #[test]
    fn a_store_that_cannot_be_written_still_gives_the_answer() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("a-file");
        std::fs::write(&file, b"x").unwrap();
        let store = MeshStore::at(&file);
        assert_eq!(store.vhacd(&V, &[[0, 1, 2]], &params(), pieces), pieces());
    }

    #[test]
    fn the_recorded_parry_version_is_the_one_cargo_pins() {
        let pinned = PARRY.strip_prefix("parry3d ").unwrap();
        let manifest = include_str!("../../Cargo.toml");
        assert!(
            manifest.contains(&format!("parry3d = \"={pinned}\"")),
            "Cargo.toml pins another parry3d than {PARRY}: update PARRY, so entries of the old VHACD are not used"
        );
    }

    #[test]
    fn the_flags_beat_the_environment_and_no_cache_beats_everything() {
        let env = |k: &str| match k {
            "PMSGP_CACHE_DIR" => Some("/from/env".to_string()),
            _ => None,
        };
        assert_eq!(MeshStore::resolve(None, false, env), MeshStore::at("/from/env"));
        assert_eq!(
            MeshStore::resolve(Some("/flag".into()), false, env),
            MeshStore::at("/flag")
        );
        assert_eq!(
            MeshStore::resolve(Some("/flag".into()), true, env),
            MeshStore::disabled()
        );
        assert_eq!(MeshStore::resolve(None, false, |_| None), MeshStore::at(DEFAULT_DIR));
        let off = |k: &str| (k == "PMSGP_NO_CACHE").then(|| "1".to_string());
        assert_eq!(
            MeshStore::resolve(Some("/flag".into()), false, off),
            MeshStore::disabled()
        );
        let zero = |k: &str| (k == "PMSGP_NO_CACHE").then(|| "0".to_string());
        assert_eq!(MeshStore::resolve(None, false, zero), MeshStore::at(DEFAULT_DIR));
    }
}
