//! Experiments as files: scenes, policies (each with its segmenter, detector and model files),
//! trials and a seed, in TOML. The paper's five tables are committed in `experiments/`;
//! `pmsgp run --experiment FILE` runs any experiment.
//!
//! ```toml
//! name = "table-1"
//! title = "Table I: mid clutter, 10 snacks + 10 household"
//! scenes = ["../scenes/mid-clutter.toml"]   # relative to this file
//! trials = 5
//! seed = 0                                  # optional: each scene's own seed otherwise
//!
//! [[policies]]
//! id = "gr-convnet"                         # the run's folder; default: the policy name
//! label = "GR-ConvNet (quality-score sampling)"
//! policy = "quality-argmax"
//! detector = "grconvnet-onnx"
//! detector_model = "../assets/models/grconvnet.onnx"   # relative to this file
//! crop = 400                                # the baselines' home crop, px (default 720)
//! paper_gsr = { mid-clutter = 78.1 }        # the paper's figure per scene, percent
//! paper_acc = 52.0                          # the paper's detection accuracy, percent
//!
//! [accuracy]                                # optional: score every row's detector model
//! dataset = "../assets/datasets/table-1-test"   # a `pmsgp dataset` folder, relative to this file
//! split = "test"                            # default test
//!
//! note = "..."                              # optional, top level: Markdown printed under the
//!                                           # table in tables.md (what a reader must know)
//! ```

use crate::error::{Error, Result};
use crate::onnx::ModelFiles;
use crate::policy::{PolicyConfig, POLICIES};
use crate::scene::Scene;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// The splits a `pmsgp dataset` folder has.
pub const SPLITS: [&str; 3] = ["train", "test", "objects"];

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct ExperimentSpec {
    name: String,
    #[serde(default)]
    title: String,
    scenes: Vec<PathBuf>,
    #[serde(default = "five")]
    trials: u32,
    #[serde(default)]
    seed: Option<u64>,
    /// Overrides every scene's object count (quick runs).
    #[serde(default)]
    objects: Option<u32>,
    policies: Vec<PolicySpec>,
    #[serde(default)]
    accuracy: Option<AccuracySpec>,
    #[serde(default)]
    note: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct AccuracySpec {
    dataset: PathBuf,
    #[serde(default = "test_split")]
    split: String,
}

fn test_split() -> String {
    "test".into()
}

fn five() -> u32 {
    5
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
struct PolicySpec {
    #[serde(default)]
    id: Option<String>,
    #[serde(default)]
    label: Option<String>,
    policy: String,
    #[serde(default)]
    segmenter: Option<String>,
    #[serde(default)]
    detector: Option<String>,
    #[serde(default)]
    sam_encoder: Option<PathBuf>,
    #[serde(default)]
    sam_decoder: Option<PathBuf>,
    #[serde(default)]
    detector_model: Option<PathBuf>,
    /// The side of the baselines' home-view crops, pixels ([`crate::policy::baselines::CropSpec`]).
    #[serde(default)]
    crop: Option<u32>,
    #[serde(default)]
    paper_gsr: BTreeMap<String, f64>,
    #[serde(default)]
    paper_acc: Option<f64>,
}

/// One row of an experiment: a policy as configured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Entry {
    pub id: String,
    pub label: String,
    pub policy: String,
    pub config: PolicyConfig,
    /// The paper's GSR in percent, by scene name.
    pub paper_gsr: BTreeMap<String, f64>,
    /// The paper's detection accuracy (Acc) of the row's network, percent.
    pub paper_acc: Option<f64>,
}

/// Where an experiment measures its networks' detection accuracy: a split of a dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AccuracySource {
    pub dataset: PathBuf,
    pub split: String,
}

/// A validated experiment; scene and model paths resolved against the file's folder.
#[derive(Debug, Clone)]
pub struct Experiment {
    pub file: PathBuf,
    pub name: String,
    pub title: String,
    pub scenes: Vec<Scene>,
    pub trials: u32,
    pub seed: Option<u64>,
    pub objects: Option<u32>,
    pub entries: Vec<Entry>,
    /// Where the rows' detector models are scored (the paper's Acc column), if anywhere.
    pub accuracy: Option<AccuracySource>,
    /// Markdown for tables.md, under the table: what a reader of the figures must know (which
    /// models the rows ran, how they were trained).
    pub note: Option<String>,
}

impl Entry {
    /// The model files this row names that do not exist.
    pub fn missing_models(&self) -> Vec<&Path> {
        let m = &self.config.models;
        [&m.sam_encoder, &m.sam_decoder, &m.detector_model]
            .into_iter()
            .flatten()
            .filter(|p| !p.is_file())
            .map(PathBuf::as_path)
            .collect()
    }
}

impl Experiment {
    pub fn load(path: impl AsRef<Path>) -> Result<Experiment> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_toml(path, &text)
    }

    pub fn from_toml(path: &Path, text: &str) -> Result<Experiment> {
        let bad = |location: String, message: String| Error::Experiment {
            file: path.to_path_buf(),
            location,
            message,
        };
        let spec: ExperimentSpec = toml::from_str(text).map_err(|e| {
            let location = match e.span() {
                Some(span) => format!("line {}", crate::scene::line_of(text, span.start)),
                None => "experiment".to_string(),
            };
            bad(location, crate::error::one_line(e.message()))
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        if spec.trials == 0 {
            return Err(bad("trials".into(), "0 trials: give at least 1".into()));
        }
        if spec.scenes.is_empty() {
            return Err(bad("scenes".into(), "no scene".into()));
        }
        if spec.policies.is_empty() {
            return Err(bad("policies".into(), "no policy ([[policies]])".into()));
        }
        let scenes = spec
            .scenes
            .iter()
            .map(|s| {
                let scene = Scene::load(base.join(s))?;
                match spec.objects {
                    Some(n) => scene.with_object_count(n),
                    None => Ok(scene),
                }
            })
            .collect::<Result<Vec<_>>>()?;
        // A scene's name names its runs' folders and its table.
        for (i, scene) in scenes.iter().enumerate() {
            if scenes[..i].iter().any(|s| s.name == scene.name) {
                return Err(bad(
                    format!("scenes[{i}]"),
                    format!("a second scene named `{}`; each scene needs its own name", scene.name),
                ));
            }
        }
        let mut entries: Vec<Entry> = Vec::new();
        for (i, p) in spec.policies.iter().enumerate() {
            let key = |k: &str| format!("policies[{i}].{k}");
            if !POLICIES.contains(&p.policy.as_str()) {
                return Err(bad(
                    key("policy"),
                    format!("unknown policy `{}`; known: {}", p.policy, POLICIES.join(", ")),
                ));
            }
            if let Some(s) = &p.segmenter {
                if !crate::segment::SEGMENTERS.contains(&s.as_str()) {
                    return Err(bad(
                        key("segmenter"),
                        format!(
                            "unknown segmenter `{s}`; known: {}",
                            crate::segment::SEGMENTERS.join(", ")
                        ),
                    ));
                }
            }
            if let Some(d) = &p.detector {
                if !crate::detect::DETECTORS.contains(&d.as_str()) {
                    return Err(bad(
                        key("detector"),
                        format!("unknown detector `{d}`; known: {}", crate::detect::DETECTORS.join(", ")),
                    ));
                }
            }
            for scene in p.paper_gsr.keys() {
                if !scenes.iter().any(|s| &s.name == scene) {
                    return Err(bad(
                        key("paper_gsr"),
                        format!("`{scene}` is not one of the experiment's scenes"),
                    ));
                }
            }
            let id = p.id.clone().unwrap_or_else(|| p.policy.clone());
            if id.is_empty() || !id.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
                return Err(bad(
                    key("id"),
                    format!("`{id}`: use letters, digits, - and _ (it names a folder)"),
                ));
            }
            if entries.iter().any(|e| e.id == id) {
                return Err(bad(
                    key("id"),
                    format!("`{id}` is used twice; give each row its own id"),
                ));
            }
            let models = ModelFiles {
                sam_encoder: p.sam_encoder.as_ref().map(|f| base.join(f)),
                sam_decoder: p.sam_decoder.as_ref().map(|f| base.join(f)),
                detector_model: p.detector_model.as_ref().map(|f| base.join(f)),
            };
            let config = PolicyConfig::resolve(p.segmenter.clone(), p.detector.clone(), models, p.crop);
            entries.push(Entry {
                label: p.label.clone().unwrap_or_else(|| id.clone()),
                id,
                policy: p.policy.clone(),
                config,
                paper_gsr: p.paper_gsr.clone(),
                paper_acc: p.paper_acc,
            });
            if let Some(acc) = p.paper_acc {
                if !(0.0..=100.0).contains(&acc) {
                    return Err(bad(key("paper_acc"), format!("{acc} is not a percentage")));
                }
            }
        }
        let accuracy = match spec.accuracy {
            None => None,
            Some(a) => {
                if !SPLITS.contains(&a.split.as_str()) {
                    return Err(bad(
                        "accuracy.split".into(),
                        format!("`{}` is not a split ({})", a.split, SPLITS.join(", ")),
                    ));
                }
                Some(AccuracySource {
                    dataset: base.join(a.dataset),
                    split: a.split,
                })
            }
        };
        Ok(Experiment {
            file: path.to_path_buf(),
            name: spec.name,
            title: spec.title,
            scenes,
            trials: spec.trials,
            seed: spec.seed,
            objects: spec.objects,
            entries,
            accuracy,
            note: spec.note.map(|n| n.trim().to_string()).filter(|n| !n.is_empty()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Experiment> {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
        Experiment::from_toml(&dir.join("test.toml"), text)
    }

    const OK: &str = r#"
name = "t"
scenes = ["../scenes/mid-clutter.toml"]
[[policies]]
policy = "pmsgp"
paper_gsr = { mid-clutter = 93.5 }
[[policies]]
id = "gr"
policy = "quality-argmax"
detector_model = "m.onnx"
"#;

    #[test]
    fn an_experiment_resolves_scenes_ids_and_model_files_against_its_folder() {
        let e = parse(OK).unwrap();
        assert_eq!(e.trials, 5);
        assert_eq!(e.scenes[0].name, "mid-clutter");
        assert_eq!(e.entries[0].id, "pmsgp");
        assert_eq!(e.entries[0].config.detector, "antipodal");
        assert_eq!(e.entries[0].paper_gsr["mid-clutter"], 93.5);
        let gr = &e.entries[1];
        assert_eq!(gr.config.detector, "grconvnet-onnx", "a model file picks its detector");
        assert!(gr
            .config
            .models
            .detector_model
            .as_ref()
            .unwrap()
            .ends_with("experiments/m.onnx"));
    }

    #[test]
    fn the_committed_tables_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments");
        for k in 1..=5 {
            let e = Experiment::load(dir.join(format!("table-{k}.toml"))).unwrap();
            assert_eq!(e.name, format!("table-{k}"));
            assert!(e.entries.iter().any(|r| r.policy == "pmsgp"), "table {k} has PMSGP");
            assert!(e.entries.iter().all(|r| r.label != r.id || r.policy == r.id));
            // PMSGP and its ablations run the trained GR-ConvNet, as the paper's do; a row on
            // another detector says so in its label.
            for r in e.entries.iter().filter(|r| r.policy.starts_with("pmsgp")) {
                let model = r.config.models.detector_model.as_deref();
                if r.config.detector == "antipodal" {
                    assert!(r.label.contains("antipodal") && model.is_none(), "table {k}: {}", r.id);
                } else {
                    assert_eq!(r.config.detector, "grconvnet-onnx", "table {k}: {}", r.id);
                    assert!(
                        model.is_some_and(|m| m.ends_with("assets/models/grconvnet.onnx")),
                        "table {k}: {} runs {model:?}",
                        r.id
                    );
                }
            }
        }
    }

    #[test]
    fn bad_experiments_name_the_key() {
        for (text, key) in [
            (
                OK.replace("policy = \"pmsgp\"", "policy = \"gqcnn\""),
                "policies[0].policy",
            ),
            (OK.replace("id = \"gr\"", "id = \"pmsgp\""), "policies[1].id"),
            (
                OK.replace("mid-clutter = 93.5", "extreme = 1.0"),
                "policies[0].paper_gsr",
            ),
            (OK.replace("name = \"t\"", "name = \"t\"\ntrials = 0"), "trials"),
            (
                OK.replace("id = \"gr\"", "id = \"gr\"\npaper_acc = 152.0"),
                "policies[1].paper_acc",
            ),
            (
                format!("{OK}[accuracy]\ndataset = \"d\"\nsplit = \"validation\"\n"),
                "accuracy.split",
            ),
            (
                OK.replace(
                    "scenes = [\"../scenes/mid-clutter.toml\"]",
                    "scenes = [\"../scenes/mid-clutter.toml\", \"../scenes/mid-clutter.toml\"]",
                ),
                "scenes[1]",
            ),
            (
                OK.replace("name = \"t\"", "name = \"t\"\ncolour = 1"),
                "line 3: unknown field `colour`",
            ),
        ] {
            let e = parse(&text).unwrap_err().to_string();
            assert!(e.contains("test.toml") && e.contains(key), "{e}");
        }
    }
}
