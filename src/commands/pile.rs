//! `pmsgp pile`: settle one pile and write `pile.json` beside the resolved scene.

use crate::catalog::source_for;
use crate::error::Result;
use crate::output::{ensure_dir, write_atomic};
use crate::pile::{build_with, PileReport, PileRequest};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;

/// What was done, for the printed summary.
#[derive(Debug, Clone)]
pub struct PileOutcome {
    pub report: PileReport,
    pub requested: u32,
    pub simulated_s: f32,
    pub wall_s: f32,
    pub by_category: BTreeMap<String, usize>,
    pub pile_json: PathBuf,
    /// One line per object file whose collision shape needed a fallback.
    pub notes: Vec<String>,
}

/// Runs the command. Everything that can be wrong with the input is found before the output
/// folder is touched.
pub fn run(req: &PileRequest) -> Result<PileOutcome> {
    let scene = req.resolve()?;
    let resolved = scene.resolved_toml()?;
    let start = Instant::now();
    let source = source_for(&scene, &req.cache)?;
    let pile = build_with(&scene, source.as_ref())?;
    let wall_s = start.elapsed().as_secs_f32();
    let report = PileReport::new(&pile, &scene.name, scene.spec.seed, source.name());
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| crate::error::Error::Internal(format!("serialising pile.json: {e}")))?;

    ensure_dir(&req.out)?;
    write_atomic(&req.out.join("scene.toml"), resolved.as_bytes())?;
    let pile_json = req.out.join("pile.json");
    write_atomic(&pile_json, format!("{json}\n").as_bytes())?;

    let mut by_category = BTreeMap::new();
    for o in &pile.objects {
        *by_category.entry(o.model.category.name().to_string()).or_insert(0) += 1;
    }
    Ok(PileOutcome {
        requested: scene.spec.objects.count,
        simulated_s: pile.settle_steps as f32 / scene.spec.physics.step_hz,
        wall_s,
        by_category,
        report,
        pile_json,
        notes: source.notes(),
    })
}
