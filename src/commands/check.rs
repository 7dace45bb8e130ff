//! `pmsgp check`: reads scene and experiment files exactly as a run would (scenes resolved,
//! mesh folders loaded and decomposed, policies built with their model files) and writes
//! nothing, so a long job can be checked in CI before it starts. Exit 0 when every file is
//! usable, 2 with the first problem, as every other command.

use super::run::{check_requests, plan_experiment, ExperimentOptions};
use crate::catalog::source_for;
use crate::catalog::store::MeshStore;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::scene::Scene;
use std::path::{Path, PathBuf};

/// What a checked file holds.
#[derive(Debug, Clone, PartialEq)]
pub enum Checked {
    Scene {
        file: PathBuf,
        name: String,
        objects: u32,
        /// Notes on object files that needed a collision fallback.
        notes: Vec<String>,
    },
    Experiment {
        file: PathBuf,
        name: String,
        runs: usize,
        /// Rows skipped for want of their model files.
        skipped: Vec<String>,
    },
}

/// Checks one file; an experiment is told from a scene by its top-level `policies`.
pub fn check(path: &Path, store: &MeshStore) -> Result<Checked> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let is_experiment = toml::from_str::<toml::Table>(&text).is_ok_and(|t| t.contains_key("policies"));
    if !is_experiment {
        let scene = Scene::load(path)?;
        let source = source_for(&scene, store)?;
        source.load_all()?;
        scene.resolved_toml()?;
        return Ok(Checked::Scene {
            file: path.to_path_buf(),
            name: scene.name.clone(),
            objects: scene.spec.objects.count,
            notes: source.notes(),
        });
    }
    let exp = Experiment::load(path)?;
    let plan = plan_experiment(
        &exp,
        Path::new("."),
        &ExperimentOptions {
            cache: store.clone(),
            ..ExperimentOptions::default()
        },
    )?;
    let requests: Vec<_> = plan.runs.iter().map(|r| r.request.clone()).collect();
    check_requests(&requests)?;
    Ok(Checked::Experiment {
        file: path.to_path_buf(),
        name: exp.name.clone(),
        runs: plan.runs.len(),
        skipped: plan.skipped.iter().map(|(id, _)| id.clone()).collect(),
    })
}
