//! The committed grasp networks of Table I (assets/models/, issue 15). Each file is the one its
//! card describes (models.json: file, sha256, and its Acc on the committed split), it still
//! scores that Acc through the harness (so a broken export, a changed pre-processing or a
//! changed metric cannot land unnoticed), and Table I as committed runs every row with them.

mod common;
use common::*;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// Table I's five networks, by the file names experiments/table-1.toml gives them, and their
/// rows' ids there.
const NETWORKS: [(&str, &str); 5] = [
    ("ggcnn", "ggcnn"),
    ("ggcnn2", "ggcnn2"),
    ("grconvnet", "gr-convnet"),
    ("se-resunet", "se-resunet"),
    ("fcgnet", "fcgnet"),
];

/// The networks committed so far (SE-ResUNet's training did not fit the session that trained
/// the others; its row says "not run" until it is): those with a file in assets/models/.
fn committed() -> Vec<(&'static str, &'static str)> {
    NETWORKS
        .into_iter()
        .filter(|(arch, _)| models_dir().join(format!("{arch}.onnx")).is_file())
        .collect()
}

fn models_dir() -> PathBuf {
    repo().join("assets").join("models")
}

fn small_split() -> PathBuf {
    repo().join("assets").join("datasets").join("table-1-test")
}

fn records() -> serde_json::Value {
    serde_json::from_str(&read(&models_dir().join("models.json"))).expect("models.json parses")
}

fn sha256(path: &Path) -> String {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    Sha256::digest(&bytes).iter().map(|b| format!("{b:02x}")).collect()
}

#[test]
fn every_table_one_network_is_committed_as_its_card_records_it() {
    let records = records();
    let committed = committed();
    assert!(
        committed.iter().any(|(a, _)| *a == "grconvnet"),
        "PMSGP's GR-ConvNet is committed"
    );
    // No model file without its card record, and no record without its file.
    let files: Vec<String> = std::fs::read_dir(models_dir())
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".onnx"))
        .collect();
    assert_eq!(files.len(), committed.len(), "{files:?}: a model that is not Table I's");
    assert_eq!(records.as_object().unwrap().len(), committed.len(), "{records}");
    for (arch, _) in committed.iter().copied() {
        let r = &records[arch];
        assert!(r.is_object(), "models.json has no record of {arch}");
        let file = models_dir().join(r["file"].as_str().unwrap());
        assert_eq!(
            file,
            models_dir().join(format!("{arch}.onnx")),
            "{arch}: the file Table I names"
        );
        assert!(file.is_file(), "{} is missing", file.display());
        assert_eq!(
            sha256(&file),
            r["sha256"].as_str().unwrap(),
            "{}: not the file its card describes (rerun scripts/models.sh)",
            file.display()
        );
        assert!(
            r["small"]["n"].as_u64().unwrap() > 0,
            "{arch}: no Acc on the committed split"
        );
    }
    // The cards name every network.
    let cards = read(&models_dir().join("README.md"));
    for (arch, _) in committed {
        assert!(
            cards.contains(&format!("(`{arch}.onnx`)")),
            "README.md has no card for {arch}"
        );
    }
}

#[test]
fn each_committed_network_scores_its_recorded_acc_on_the_committed_split() {
    let records = records();
    let tmp = tempfile::tempdir().unwrap();
    for (arch, _) in committed() {
        let json = tmp.path().join(format!("{arch}.json"));
        let model = models_dir().join(format!("{arch}.onnx"));
        let o = pmsgp(
            &[
                "accuracy",
                "--model",
                model.to_str().unwrap(),
                "--dataset",
                small_split().to_str().unwrap(),
                "--split",
                "test",
                "--json",
                json.to_str().unwrap(),
            ],
            &[],
        );
        assert!(o.status.success(), "{arch}: {}", stderr(&o));
        let got: serde_json::Value = serde_json::from_str(&read(&json)).unwrap();
        let (k, n) = (got["acc"]["k"].as_u64().unwrap(), got["acc"]["n"].as_u64().unwrap());
        let want = &records[arch]["small"];
        let (k0, n0) = (want["k"].as_u64().unwrap(), want["n"].as_u64().unwrap());
        assert_eq!(n, n0, "{arch}: scored {n} images, the card {n0}");
        let points = 100.0 * (k as f64 / n as f64 - k0 as f64 / n0 as f64).abs();
        assert!(
            points <= 1.0,
            "{arch}: Acc {k}/{n} on the committed split, the card says {k0}/{n0}"
        );
    }
}

#[test]
fn table_one_as_committed_runs_every_committed_network_and_scores_it() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("report");
    let o = reproduce(&repo().join("experiments"), &out, &["--only", "I"], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let md = read(&out.join("tables.md"));
    let committed = committed();
    let not_run = md
        .lines()
        .filter(|l| l.starts_with("| ") && l.contains("not run:"))
        .count();
    assert_eq!(
        not_run,
        NETWORKS.len() - committed.len(),
        "a committed network's row did not run:\n{md}"
    );
    // Every row is tested against the paper's PMSGP, not the extra PMSGP on antipodal.
    assert!(md.contains("| Fisher p vs PMSGP |"), "{md}");
    // Every committed network's row says how far it was trained (its models.json record), and
    // only those rows do.
    if !committed.is_empty() {
        let cells = |l: &str| l.split('|').map(|c| c.trim().to_string()).collect::<Vec<_>>();
        let header = md.lines().find(|l| l.starts_with("| policy |")).unwrap();
        let col = cells(header).iter().position(|c| c == "network trained");
        let col = col.unwrap_or_else(|| panic!("no training column:\n{md}"));
        // Table I's rows: the lines after its header and separator, up to the blank line.
        let rows = md.lines().skip_while(|l| !l.starts_with("| policy |")).skip(2);
        for l in rows
            .take_while(|l| l.starts_with("| "))
            .filter(|l| !l.contains("not run:"))
        {
            let cell = &cells(l)[col];
            if l.contains("antipodal") {
                assert_eq!(cell, "-", "a model-free row: {l}");
            } else {
                assert!(cell.contains(" samples, ") && cell.contains("converged"), "{l}");
            }
        }
    }
    let acc: serde_json::Value = serde_json::from_str(&read(&out.join("table-1").join("accuracy.json"))).unwrap();
    for (_, id) in committed {
        let n = acc["rows"][id]["acc"]["n"].as_u64();
        assert!(n.is_some_and(|n| n > 0), "no Acc for {id}: {acc}");
    }
    // Where the networks ran is recorded beside each row that ran one (CI has no GPU, so the
    // default `auto` is the CPU), and absent from the model-free rows.
    let table = out.join("table-1");
    let summaries: Vec<(String, serde_json::Value)> = std::fs::read_dir(&table)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_dir())
        .flat_map(|scene| std::fs::read_dir(scene.path()).unwrap().filter_map(|e| e.ok()))
        .filter(|run| run.path().join("summary.json").is_file())
        .map(|run| {
            let id = run.file_name().into_string().unwrap();
            (
                id,
                serde_json::from_str(&read(&run.path().join("summary.json"))).unwrap(),
            )
        })
        .collect();
    for (_, id) in crate::committed() {
        let (_, s) = summaries
            .iter()
            .find(|(r, _)| r == id)
            .unwrap_or_else(|| panic!("no summary.json for {id}"));
        assert_eq!(s["inference"]["provider"], "cpu", "{id}: {}", s["inference"]);
        assert_eq!(s["inference"]["runtime"], "onnxruntime 1.32.0", "{id}");
    }
    // A run's summary says where its networks ran exactly when it ran one (its run.json names
    // model files).
    for (id, s) in &summaries {
        let scene = s["scene_name"].as_str().unwrap();
        let run: serde_json::Value =
            serde_json::from_str(&read(&table.join(scene).join(id).join("trials").join("run.json"))).unwrap();
        let has_models = run["identity"]["models"].as_object().is_some_and(|m| !m.is_empty());
        assert_eq!(s.get("inference").is_some(), has_models, "{id}: {}", s["inference"]);
    }
}
