//! A request for a pile, as every command that builds one takes it: the scene file, its
//! overrides and the folder to write into.

use crate::catalog::store::MeshStore;
use crate::error::Result;
use crate::scene::Scene;
use std::path::PathBuf;

/// What the user asked for.
#[derive(Debug, Clone)]
pub struct PileRequest {
    pub scene: PathBuf,
    pub seed: Option<u64>,
    pub objects: Option<u32>,
    pub mesh_dir: Option<PathBuf>,
    pub out: PathBuf,
    /// Where imported meshes' decompositions are kept (not part of what decides results).
    pub cache: MeshStore,
}

impl PileRequest {
    /// The scene it asks for: the file, then the overrides.
    pub fn resolve(&self) -> Result<Scene> {
        Scene::load(&self.scene)?.with_overrides(self.seed, self.objects, self.mesh_dir.clone())
    }
}
