//! What made a result: the build of pmsgp, and content hashes of the inputs that decide it.
//!
//! Every run records both in `trials/run.json` and `summary.json`; `--resume` refuses to mix
//! trials of two builds or two sets of model files in one table unless told to.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::Path;

/// The build of pmsgp that made a result.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Build {
    /// The crate version.
    pub version: String,
    /// `git describe --always --dirty` of the checkout it was built from, `unknown` outside one
    /// (set PMSGP_REVISION at build time to name it otherwise).
    pub revision: String,
}

impl Build {
    /// This binary's build.
    pub fn current() -> Build {
        Build {
            version: env!("CARGO_PKG_VERSION").to_string(),
            revision: env!("PMSGP_REVISION").to_string(),
        }
    }
}

impl std::fmt::Display for Build {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pmsgp {} ({})", self.version, self.revision)
    }
}

/// Lower-case hex SHA-256 of `bytes`.
pub fn sha256(bytes: &[u8]) -> String {
    hex(&Sha256::digest(bytes))
}

/// Lower-case hex SHA-256 of a file's contents, read in pieces (model files can be large).
pub fn sha256_file(path: &Path) -> Result<String> {
    let mut file = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut hasher = Sha256::new();
    std::io::copy(&mut file, &mut hasher).map_err(|e| Error::io(path, e))?;
    Ok(hex(&hasher.finalize()))
}

/// SHA-256 of files, each read once however many runs name it: a reproduction's runs share
/// model files of hundreds of megabytes.
#[derive(Debug, Default)]
pub struct FileHashes(std::collections::HashMap<std::path::PathBuf, String>);

impl FileHashes {
    pub fn sha256(&mut self, path: &Path) -> Result<String> {
        if let Some(h) = self.0.get(path) {
            return Ok(h.clone());
        }
        let h = sha256_file(path)?;
        self.0.insert(path.to_path_buf(), h.clone());
        Ok(h)
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_matches_the_published_test_vector() {
        // FIPS 180-2, appendix B.1.
        assert_eq!(
            sha256(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("m.onnx");
        std::fs::write(&f, b"abc").unwrap();
        assert_eq!(sha256_file(&f).unwrap(), sha256(b"abc"));
    }

    #[test]
    fn the_build_names_a_revision() {
        assert!(!Build::current().revision.is_empty());
    }
}
