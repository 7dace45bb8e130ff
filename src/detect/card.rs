//! How far a committed network was trained, as its card's record says: `models.json` beside the
//! model file, written by scripts/train's `pmsgp_train.card` with every card. The report prints
//! it in each network row, so a row whose network has not converged says so where its GSR is
//! read, not only on a card in another folder (issue 28).
//!
//! A model without such a record (a user's own file, a folder without `models.json`) has no
//! training note; a record for another file of the same name (its sha256 differs) says so rather
//! than describe a file that is not there.

use crate::error::{Error, Result};
use crate::provenance::FileHashes;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The file beside a model that holds the records of that folder's models.
pub const RECORDS: &str = "models.json";

/// One network's training, as `pmsgp_train.card` records it.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Training {
    /// Epochs run.
    pub epochs: u32,
    /// The epoch whose weights the file holds (chosen on validation), if known.
    pub kept_epoch: Option<u32>,
    /// Training samples seen: epochs x batches per epoch x batch size.
    pub samples: u64,
    /// Training images.
    pub images: u64,
    /// The convergence rule's patience (`--patience`); None for a fixed count of epochs.
    pub patience: Option<u32>,
    /// Epochs since the last one with a gain (`train.stalled_for`).
    pub stalled: u32,
    /// A fine-tune's start: what the weights it began from had been trained on. Absent for a
    /// run from its seed (and in records written before fine-tunes were recorded).
    #[serde(default)]
    pub start: Option<Start>,
}

/// The earlier training a fine-tune's weights came from, up to the epoch it took them at.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// The earlier run's epoch whose weights the fine-tune started from.
    pub epoch: u32,
    /// Samples that run had seen by then.
    pub samples: u64,
    /// Its training images, when its record says.
    pub images: Option<u64>,
}

impl Training {
    /// Whether the training stopped because it stopped improving (not for a budget).
    pub fn converged(&self) -> bool {
        self.patience.is_some_and(|p| self.stalled >= p)
    }

    /// One table cell: "epoch 3 of 4, 16,000 samples, 4,297 images; not converged (1 of 5)";
    /// a fine-tune's opens with its start, "epoch 10 of an earlier run (40,000 samples, 4,297
    /// images), fine-tuned: ...", so the row does not read as a network trained on the
    /// fine-tune's samples alone. The convergence is the fine-tune's.
    pub fn summary(&self) -> String {
        let kept = match self.kept_epoch {
            Some(k) => format!("epoch {k} of {}", self.epochs),
            None if self.epochs == 1 => "1 epoch".to_string(),
            None => format!("{} epochs", self.epochs),
        };
        let state = match self.patience {
            _ if self.converged() => "converged".to_string(),
            Some(p) => format!("not converged ({} of {p})", self.stalled),
            None => "a fixed epoch count, not converged".to_string(),
        };
        let start = match &self.start {
            Some(s) => {
                let images = s.images.map_or(String::new(), |n| format!(", {} images", thousands(n)));
                format!(
                    "epoch {} of an earlier run ({} samples{images}), fine-tuned: ",
                    s.epoch,
                    thousands(s.samples)
                )
            }
            None => String::new(),
        };
        format!(
            "{start}{kept}, {} samples, {} images; {state}",
            thousands(self.samples),
            thousands(self.images)
        )
    }
}

/// The training note of the model at `model`: None when no record describes it (no
/// `models.json` beside it, or no record of its file name), else the note for its row.
/// A `models.json` that is not such a file is an error naming it and the key. `hashes` reads
/// each model file once however many rows name it.
pub fn training_note(model: &Path, hashes: &mut FileHashes) -> Result<Option<String>> {
    let (Some(dir), Some(name)) = (model.parent(), model.file_name().and_then(|n| n.to_str())) else {
        return Ok(None);
    };
    let records = dir.join(RECORDS);
    if !records.is_file() || !model.is_file() {
        return Ok(None);
    }
    let bad = |key: &str, message: String| Error::Model {
        file: records.clone(),
        message: format!("{key}: {message}"),
    };
    let text = std::fs::read_to_string(&records).map_err(|e| Error::io(&records, e))?;
    let parsed: BTreeMap<String, serde_json::Value> =
        serde_json::from_str(&text).map_err(|e| bad("(file)", format!("not a model record file: {e}")))?;
    // The records' other keys (the committed split's Acc) are tests/models.rs's, not the report's.
    let Some((arch, record)) = parsed
        .iter()
        .find(|(_, r)| r.get("file").and_then(|f| f.as_str()) == Some(name))
    else {
        return Ok(None);
    };
    if record.get("sha256").and_then(|s| s.as_str()) != Some(hashes.sha256(model)?.as_str()) {
        return Ok(Some(format!("unknown ({RECORDS} describes another {name})")));
    }
    Ok(Some(match record.get("training") {
        Some(t) if !t.is_null() => Training::deserialize(t)
            .map_err(|e| bad(&format!("`{arch}.training`"), e.to_string()))?
            .summary(),
        _ => "unknown (no training record)".to_string(),
    }))
}

fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::provenance::sha256;

    fn training(patience: Option<u32>, stalled: u32) -> Training {
        Training {
            epochs: 4,
            kept_epoch: Some(3),
            samples: 16_000,
            images: 4297,
            patience,
            stalled,
            start: None,
        }
    }

    #[test]
    fn the_summary_says_how_far_and_whether_the_run_converged() {
        assert_eq!(
            training(Some(5), 1).summary(),
            "epoch 3 of 4, 16,000 samples, 4,297 images; not converged (1 of 5)"
        );
        assert_eq!(
            training(Some(5), 5).summary(),
            "epoch 3 of 4, 16,000 samples, 4,297 images; converged"
        );
        assert!(training(None, 0)
            .summary()
            .ends_with("a fixed epoch count, not converged"));
        assert!(!training(None, 9).converged());
        let tuned = Training {
            start: Some(Start {
                epoch: 10,
                samples: 40_000,
                images: Some(4297),
            }),
            ..training(Some(5), 0)
        };
        assert_eq!(
            tuned.summary(),
            "epoch 10 of an earlier run (40,000 samples, 4,297 images), fine-tuned: epoch 3 of 4, \
             16,000 samples, 4,297 images; not converged (0 of 5)"
        );
        let unknown = Training {
            start: Some(Start {
                epoch: 2,
                samples: 8000,
                images: None,
            }),
            ..training(Some(5), 0)
        };
        assert!(unknown
            .summary()
            .starts_with("epoch 2 of an earlier run (8,000 samples), fine-tuned: epoch 3"));
        assert_eq!(thousands(400_000), "400,000");
        assert_eq!(thousands(317), "317");
        assert_eq!(thousands(1_000_000), "1,000,000");
    }

    #[test]
    fn a_note_comes_only_from_a_record_of_this_very_file() {
        let dir = tempfile::tempdir().unwrap();
        let model = dir.path().join("net.onnx");
        std::fs::write(&model, b"weights").unwrap();
        assert_eq!(
            training_note(&model, &mut FileHashes::default()).unwrap(),
            None,
            "no models.json: a user's own file"
        );
        let write = |sha: &str| {
            let json = format!(
                r#"{{"net": {{"file": "net.onnx", "sha256": "{sha}", "small": {{"k": 1, "n": 2}},
                "training": {{"epochs": 4, "kept_epoch": 3, "samples": 16000, "images": 4297,
                "patience": 5, "stalled": 1}}}}}}"#
            );
            std::fs::write(dir.path().join(RECORDS), json).unwrap();
        };
        write(&sha256(b"weights"));
        assert_eq!(
            training_note(&model, &mut FileHashes::default()).unwrap().as_deref(),
            Some("epoch 3 of 4, 16,000 samples, 4,297 images; not converged (1 of 5)")
        );
        assert_eq!(
            training_note(&dir.path().join("other.onnx"), &mut FileHashes::default()).unwrap(),
            None
        );
        let sha = sha256(b"weights");
        let tuned = format!(
            r#"{{"net": {{"file": "net.onnx", "sha256": "{sha}", "training": {{"epochs": 1, "kept_epoch": 1,
            "samples": 4000, "images": 4829, "patience": 5, "stalled": 0,
            "start": {{"epoch": 10, "samples": 40000, "images": 4297}}}}}}}}"#
        );
        std::fs::write(dir.path().join(RECORDS), tuned).unwrap();
        let note = training_note(&model, &mut FileHashes::default()).unwrap().unwrap();
        assert!(
            note.starts_with("epoch 10 of an earlier run (40,000 samples, 4,297 images), fine-tuned: epoch 1 of 1"),
            "{note}"
        );
        write(&sha256(b"older weights"));
        let stale = training_note(&model, &mut FileHashes::default()).unwrap().unwrap();
        assert!(stale.contains("describes another net.onnx"), "{stale}");
        let sha = sha256(b"weights");
        let bad = format!(r#"{{"net": {{"file": "net.onnx", "sha256": "{sha}", "training": {{"epochs": -1}}}}}}"#);
        std::fs::write(dir.path().join(RECORDS), bad).unwrap();
        let err = training_note(&model, &mut FileHashes::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("models.json: `net.training`:"), "{err}");
        std::fs::write(dir.path().join(RECORDS), "[1, 2]").unwrap();
        let err = training_note(&model, &mut FileHashes::default())
            .unwrap_err()
            .to_string();
        assert!(err.contains("models.json: (file): not a model record file"), "{err}");
    }
}
