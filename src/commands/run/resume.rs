//! What a run is, for carrying it on: `trials/run.json` records everything that decides its
//! results (the resolved scene, the policy and its configuration, gripper and protocol, and a
//! SHA-256 of every model and object file) with a hash of all of it, and the build that made
//! it. `--resume` keeps an interrupted run's finished trials only when all of that matches, so
//! one table never mixes two experiments; a run carried on by another build is refused unless
//! `--resume-any-build` is given, and then the builds are recorded.

use crate::error::{Error, Result};
use crate::provenance::{sha256, Build};
use crate::trial::TrialResult;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Everything that decides a run's results.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// The resolved scene, as scene.toml has it.
    pub scene: String,
    pub policy: String,
    /// Segmenter, detector, model paths, crop; then the gripper and the protocol: each as its
    /// JSON text, not a JSON value, so that floats compare exactly after a round trip (serde's
    /// default float parsing can be one ULP off).
    pub config: String,
    pub gripper: String,
    pub protocol: String,
    /// SHA-256 of every model file, by path.
    pub models: BTreeMap<String, String>,
    /// SHA-256 of every object file (a mesh folder's URDFs and meshes), by path.
    pub objects: BTreeMap<String, String>,
}

impl RunIdentity {
    /// SHA-256 of the identity's canonical JSON: one value that names the results' inputs.
    pub fn hash(&self) -> String {
        sha256(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }
}

/// `trials/run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunJson {
    pub identity: RunIdentity,
    /// [`RunIdentity::hash`].
    pub results_hash: String,
    /// The build that runs it now.
    pub build: Build,
    /// Builds that made earlier trials of this run, when it was resumed with
    /// `--resume-any-build` by another build; empty otherwise.
    pub earlier_builds: Vec<Build>,
}

impl RunJson {
    pub fn new(identity: RunIdentity) -> RunJson {
        RunJson {
            results_hash: identity.hash(),
            identity,
            build: Build::current(),
            earlier_builds: Vec::new(),
        }
    }
}

/// How to treat an interrupted run found in the output folder.
#[derive(Debug, Clone, Copy)]
pub struct ResumeRules<'a> {
    /// The trials the folder holds when finished, in order: all of the run's, or a shard's.
    pub trials: &'a [u32],
    /// Carry on a run made by another build (recorded in run.json and summary.json).
    pub any_build: bool,
    /// The folder is a shard's, read by `pmsgp merge` (the errors say so).
    pub merging: bool,
}

/// The finished trials of an interrupted run in `state` (a prefix of `rules.trials`, as trials
/// are written in order), after checking that the run there is this one; `run` gets the builds
/// of the earlier trials when they differ from this one.
pub fn resumed(state: &Path, run: &mut RunJson, rules: ResumeRules) -> Result<Vec<TrialResult>> {
    let mismatch = |why: String| {
        if rules.merging {
            Error::Shard {
                dir: state.to_path_buf(),
                message: format!("{why}; it does not belong to this request"),
            }
        } else {
            Error::Argument {
                name: "resume".into(),
                message: format!(
                    "{}: {why}; run without `resume=` or use another `out=`",
                    state.display()
                ),
            }
        }
    };
    let previous = match earlier(state) {
        Earlier::Nothing => return Ok(Vec::new()),
        Earlier::Unreadable => return Err(mismatch(UNREADABLE.into())),
        Earlier::Run(previous) => previous,
    };
    if let Some(why) = difference(&previous.identity, &run.identity) {
        return Err(mismatch(format!("this folder holds a run of {why}")));
    }
    let mut builds = previous.earlier_builds.clone();
    if previous.build != run.build {
        if !rules.any_build {
            let (flag, doing) = if rules.merging {
                ("`any_build=`", "merge")
            } else {
                ("`resume_any_build=`", "carry on")
            };
            return Err(Error::Argument {
                name: if rules.merging { "merge" } else { "resume" }.into(),
                message: format!(
                    "{}: its trials were made by {}, this is {}; pass {flag} to {doing} anyway (recorded)",
                    state.display(),
                    previous.build,
                    run.build
                ),
            });
        }
        builds.push(previous.build.clone());
    }
    builds.dedup();
    run.earlier_builds = builds;
    let mut done = Vec::new();
    for &t in rules.trials {
        let path = state.join(format!("trial-{t:03}.json"));
        let Ok(text) = std::fs::read_to_string(&path) else {
            break;
        };
        // Written atomically, so an unreadable one is from a crash (or another version): that
        // trial and the rest run again.
        let Ok(result) = serde_json::from_str::<TrialResult>(&text) else {
            break;
        };
        if result.trial != t {
            return Err(mismatch(format!("{}: holds trial {}", path.display(), result.trial)));
        }
        done.push(result);
    }
    Ok(done)
}

/// Why the folder `state` (a run's `trials/`) holds another run than `run`, in words naming
/// the file, key or build; None when it holds this run or none yet. "Another run" is what
/// [`resumed`] refuses: another identity, an unreadable run.json, or another build unless
/// `any_build`. `--rerun-changed` runs such a folder again from its first trial instead.
pub fn changed(state: &Path, run: &RunJson, any_build: bool) -> Option<String> {
    let previous = match earlier(state) {
        Earlier::Nothing => return None,
        Earlier::Unreadable => return Some(format!("its {UNREADABLE}")),
        Earlier::Run(previous) => previous,
    };
    if let Some(why) = difference(&previous.identity, &run.identity) {
        return Some(format!("it held a run of {why}"));
    }
    if previous.build != run.build && !any_build {
        return Some(format!(
            "its trials were made by {}, this is {}",
            previous.build, run.build
        ));
    }
    None
}

/// What a run's folder holds, as its `trials/run.json` says.
enum Earlier {
    /// No run.json: nothing run there yet.
    Nothing,
    Unreadable,
    Run(Box<RunJson>),
}

const UNREADABLE: &str = "run.json was written by an older pmsgp or is damaged";

fn earlier(state: &Path) -> Earlier {
    let Ok(text) = std::fs::read_to_string(state.join("run.json")) else {
        return Earlier::Nothing;
    };
    serde_json::from_str(&text).map_or(Earlier::Unreadable, |run| Earlier::Run(Box::new(run)))
}

/// What differs between the run in a folder and this one, in words naming the file or key.
fn difference(was: &RunIdentity, now: &RunIdentity) -> Option<String> {
    if was.scene != now.scene {
        return Some("another scene (its scene.toml differs)".into());
    }
    if was.policy != now.policy || was.config != now.config {
        return Some(format!(
            "another policy configuration ({} then, {} now)",
            was.policy, now.policy
        ));
    }
    if was.gripper != now.gripper || was.protocol != now.protocol {
        return Some("another gripper or protocol".into());
    }
    for (what, a, b) in [
        ("model", &was.models, &now.models),
        ("object", &was.objects, &now.objects),
    ] {
        for (path, hash) in b {
            match a.get(path) {
                Some(h) if h == hash => {}
                Some(h) => {
                    return Some(format!(
                        "other contents of {what} file {path} (sha256 {} then, {} now)",
                        &h[..12.min(h.len())],
                        &hash[..12.min(hash.len())]
                    ))
                }
                None => return Some(format!("other {what} files ({path} is new)")),
            }
        }
        if let Some(path) = a.keys().find(|p| !b.contains_key(*p)) {
            return Some(format!("other {what} files ({path} is no longer used)"));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(t: u32) -> TrialResult {
        TrialResult {
            trial: t,
            seed: t as u64,
            objects: 1,
            rows: Vec::new(),
            end: crate::trial::TrialEnd::Cleared,
            pile_settled: true,
            put_back_at_start: 0,
            pile_rebuilds: 0,
        }
    }

    fn identity(model_hash: &str) -> RunIdentity {
        RunIdentity {
            scene: "seed = 1".into(),
            policy: "pmsgp".into(),
            config: "{}".into(),
            gripper: "{\"stroke\":0.086}".into(),
            protocol: "{}".into(),
            models: BTreeMap::from([("m.onnx".into(), model_hash.into())]),
            objects: BTreeMap::new(),
        }
    }

    fn write_run(state: &Path, run: &RunJson, trials: u32) {
        std::fs::write(state.join("run.json"), serde_json::to_string(run).unwrap()).unwrap();
        for t in 0..trials {
            std::fs::write(
                state.join(format!("trial-{t:03}.json")),
                serde_json::to_string(&trial(t)).unwrap(),
            )
            .unwrap();
        }
    }

    const RULES: ResumeRules = ResumeRules {
        trials: &[0, 1, 2, 3],
        any_build: false,
        merging: false,
    };

    #[test]
    fn resuming_keeps_the_readable_prefix_and_reruns_from_a_torn_trial_file() {
        let d = tempfile::tempdir().unwrap();
        let state = d.path();
        let run = RunJson::new(identity("aa"));
        write_run(state, &run, 4);
        assert_eq!(resumed(state, &mut run.clone(), RULES).unwrap().len(), 4);
        let three = ResumeRules {
            trials: &[0, 1, 2],
            ..RULES
        };
        assert_eq!(
            resumed(state, &mut run.clone(), three).unwrap().len(),
            3,
            "only the run's own trials"
        );
        // A crash mid-write (or another version) leaves trial 2 unreadable: 0 and 1 are kept.
        std::fs::write(state.join("trial-002.json"), "{\"trial\": 2, \"se").unwrap();
        assert_eq!(resumed(state, &mut run.clone(), RULES).unwrap().len(), 2);
        std::fs::write(state.join("trial-001.json"), serde_json::to_string(&trial(3)).unwrap()).unwrap();
        let e = resumed(state, &mut run.clone(), RULES).unwrap_err().to_string();
        assert!(e.contains("holds trial 3"), "{e}");
    }

    #[test]
    fn a_shard_resumes_its_own_trials_only_up_to_the_first_missing_one() {
        let d = tempfile::tempdir().unwrap();
        let run = RunJson::new(identity("aa"));
        write_run(d.path(), &run, 4);
        let shard = ResumeRules {
            trials: &[1, 3],
            ..RULES
        };
        let got: Vec<u32> = resumed(d.path(), &mut run.clone(), shard)
            .unwrap()
            .iter()
            .map(|t| t.trial)
            .collect();
        assert_eq!(got, vec![1, 3]);
        std::fs::remove_file(d.path().join("trial-001.json")).unwrap();
        assert!(resumed(d.path(), &mut run.clone(), shard).unwrap().is_empty());
    }

    #[test]
    fn another_model_file_is_refused_naming_the_file() {
        let d = tempfile::tempdir().unwrap();
        write_run(d.path(), &RunJson::new(identity("aa")), 2);
        let e = resumed(d.path(), &mut RunJson::new(identity("bb")), RULES)
            .unwrap_err()
            .to_string();
        assert!(e.contains("model file m.onnx") && e.contains("`resume=`"), "{e}");
    }

    #[test]
    fn another_build_is_refused_unless_any_build_is_given_and_then_recorded() {
        let d = tempfile::tempdir().unwrap();
        let mut old = RunJson::new(identity("aa"));
        old.build.revision = "v0-old".into();
        write_run(d.path(), &old, 2);
        let mut now = RunJson::new(identity("aa"));
        let e = resumed(d.path(), &mut now, RULES).unwrap_err().to_string();
        assert!(e.contains("v0-old") && e.contains("`resume_any_build=`"), "{e}");
        let any = ResumeRules {
            any_build: true,
            ..RULES
        };
        assert_eq!(resumed(d.path(), &mut now, any).unwrap().len(), 2);
        assert_eq!(now.earlier_builds, vec![old.build]);
    }

    #[test]
    fn changed_names_what_a_resume_would_refuse_and_nothing_else() {
        let d = tempfile::tempdir().unwrap();
        let run = RunJson::new(identity("aa"));
        // No run there yet: nothing to run again.
        assert_eq!(changed(d.path(), &run, false), None);
        write_run(d.path(), &run, 2);
        assert_eq!(changed(d.path(), &run, false), None);
        let why = changed(d.path(), &RunJson::new(identity("ab")), false).unwrap();
        assert!(
            why.contains("m.onnx") && why.contains("sha256 aa then, ab now"),
            "{why}"
        );
        let mut other_build = RunJson::new(identity("aa"));
        other_build.build.revision = "v0-new".into();
        let why = changed(d.path(), &other_build, false).unwrap();
        assert!(why.contains("v0-new"), "{why}");
        assert_eq!(changed(d.path(), &other_build, true), None, "any build: the same run");
        // Each is exactly what resumed() refuses.
        assert!(resumed(d.path(), &mut RunJson::new(identity("ab")), RULES).is_err());
        assert!(resumed(d.path(), &mut other_build.clone(), RULES).is_err());
        std::fs::write(d.path().join("run.json"), "{").unwrap();
        assert!(changed(d.path(), &run, true).unwrap().contains("damaged"));
    }

    #[test]
    fn an_identity_with_floats_matches_itself_after_a_round_trip_through_run_json() {
        let d = tempfile::tempdir().unwrap();
        let mut id = identity("aa");
        id.gripper = serde_json::to_string(&crate::execution::GripperSpec::default()).unwrap();
        write_run(d.path(), &RunJson::new(id.clone()), 2);
        assert_eq!(resumed(d.path(), &mut RunJson::new(id), RULES).unwrap().len(), 2);
    }

    #[test]
    fn the_results_hash_changes_with_any_input() {
        assert_eq!(identity("aa").hash(), identity("aa").hash());
        assert_ne!(identity("aa").hash(), identity("ab").hash());
    }
}
