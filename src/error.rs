//! Typed errors of the library.
//!
//! Every variant names the file it concerns and, where there is one, the key, line or element,
//! so that the binary can print exactly one line and exit 2 on bad input.

use std::path::{Path, PathBuf};

/// Result alias used across the library.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything that can go wrong in the library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A scene file that cannot be read as a scene: bad TOML, an unknown key, a value out of range.
    /// `location` is `line N` or the dotted key, whichever pins it down best.
    #[error("{}: {location}: {message}", file.display())]
    Scene {
        file: PathBuf,
        location: String,
        message: String,
    },
    /// An experiment file that cannot be used: bad TOML, an unknown key, an unknown policy.
    #[error("{}: {location}: {message}", file.display())]
    Experiment {
        file: PathBuf,
        location: String,
        message: String,
    },
    /// A mesh file (OBJ, STL) that cannot be used: unreadable, NaN vertices, no triangles.
    #[error("{}: {location}: {message}", file.display())]
    Mesh {
        file: PathBuf,
        location: String,
        message: String,
    },
    /// A URDF file that cannot be used: malformed XML, no geometry, a missing mesh.
    #[error("{}: {location}: {message}", file.display())]
    Urdf {
        file: PathBuf,
        location: String,
        message: String,
    },
    /// A folder of user objects that is missing or holds no usable file.
    #[error("{}: {message}", dir.display())]
    MeshDir { dir: PathBuf, message: String },
    /// An invalid value of a request (it overrides a scene key): `name` is the value's name as
    /// the library knows it (`objects`, `trials`, `detector`, `image_size`), which the CLI
    /// shows as its flag (`--objects`, `--image-size`) and Python as its keyword. Messages of any
    /// variant name such values in backticks (`` `detector_model=` ``), which the CLI rewrites
    /// the same way, so no library message names a command-line flag.
    #[error("{name}: {message}")]
    Argument { name: String, message: String },
    /// Reading or writing a file failed at the operating-system level. The cause is part of
    /// the message, not a chained source, so that the message stays one line.
    #[error("{}: {cause}", path.display())]
    Io { path: PathBuf, cause: std::io::Error },
    /// No GPU adapter could be opened; the message names the fix.
    #[error(
        "{0}; install a Vulkan driver (scripts/setup.sh installs mesa-vulkan-drivers and libvulkan1) or use the cpu renderer (`renderer=` cpu)"
    )]
    NoAdapter(String),
    /// A model file (ONNX) that cannot be used: missing, not a model, the wrong inputs.
    #[error("{}: {message}", file.display())]
    Model { file: PathBuf, message: String },

    /// A dataset folder that does not hold what its request says (`pmsgp dataset --resume`,
    /// `pmsgp accuracy`): the file and what is wrong with it.
    #[error("{}: {message}", file.display())]
    Dataset { file: PathBuf, message: String },
    /// A shard folder (`--shard K/N`, `pmsgp merge`) that does not belong with the others or
    /// with this request: the folder and what is wrong, naming the shard or (run, trial).
    #[error("{}: {message}", dir.display())]
    Shard { dir: PathBuf, message: String },
    /// The ONNX Runtime library is missing or cannot be loaded; the message names the fix.
    #[error("{0}")]
    Runtime(String),
    /// The simulation failed where no retry helps: a scene whose pile blows up (non-finite or
    /// impossibly fast bodies) on every build. The scene's values are the input at fault.
    #[error("{}: seed {seed}: {message}", file.display())]
    Physics { file: PathBuf, seed: u64, message: String },
    /// A trial unit panicked (the physics engine, a policy, ONNX Runtime): a bug, not the
    /// user's input. The trials finished before it are written; `--resume` re-runs this one.
    #[error(
        "internal error: run {run}: trial {trial} (seed {seed}) panicked: {message}; the trials before it are written, `resume=` re-runs it"
    )]
    TrialPanicked {
        run: String,
        trial: u32,
        seed: u64,
        message: String,
    },
    /// A policy from outside the harness (a Python callable) failed while it planned: its own
    /// error, with the traceback it gave. A failed grasp is an outcome; this is the policy's code
    /// raising, which ends the trial.
    #[error("policy {policy} raised: {message}")]
    PolicyRaised { policy: String, message: String },
    /// A trial ended by [`Error::PolicyRaised`]: the trials finished before it are written, and a
    /// resumed run re-runs this one.
    #[error(
        "run {run}: trial {trial} (seed {seed}): the policy raised: {message}; the trials before it are written, `resume=` re-runs it"
    )]
    TrialRaised {
        run: String,
        trial: u32,
        seed: u64,
        message: String,
    },
    /// The user interrupted a run (Ctrl-C in Python): the trials finished are written.
    #[error("interrupted: the trials finished are written; resuming runs the rest")]
    Interrupted,
    /// A bug or an impossible state inside the harness, not the user's input.
    #[error("internal error: {0}")]
    Internal(String),
}

/// A message from a parser (toml's, an XML reader's) as one line of readable length: its
/// whitespace collapsed, and a value quoted from a huge input cut to its first 160 characters.
pub fn one_line(message: impl std::fmt::Display) -> String {
    shorten(message, 240)
}

/// `message` on one line of at most about `max` characters: the first two thirds and the last
/// quarter of it are kept, what lies between is counted.
pub fn shorten(message: impl std::fmt::Display, max: usize) -> String {
    let line = message.to_string().split_whitespace().collect::<Vec<_>>().join(" ");
    let chars = line.chars().count();
    if chars <= max {
        return line;
    }
    let (head, tail) = (max * 2 / 3, max / 4);
    let first: String = line.chars().take(head).collect();
    let last: String = line.chars().skip(chars - tail).collect();
    format!("{first} ... ({} characters left out) ... {last}", chars - head - tail)
}

impl Error {
    /// True when the error is the user's input (exit code 2) rather than the harness (exit 1).
    pub fn is_input_error(&self) -> bool {
        !matches!(self, Error::Internal(_) | Error::TrialPanicked { .. })
    }

    pub(crate) fn io(path: impl AsRef<Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().to_path_buf(),
            cause: source,
        }
    }

    pub(crate) fn scene(file: impl AsRef<Path>, location: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Scene {
            file: file.as_ref().to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn mesh(file: impl AsRef<Path>, location: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Mesh {
            file: file.as_ref().to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }

    pub(crate) fn model(file: impl AsRef<Path>, message: impl Into<String>) -> Self {
        Error::Model {
            file: file.as_ref().to_path_buf(),
            message: message.into(),
        }
    }

    pub(crate) fn urdf(file: impl AsRef<Path>, location: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Urdf {
            file: file.as_ref().to_path_buf(),
            location: location.into(),
            message: message.into(),
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_huge_message_is_one_short_line() {
        let long = format!(
            "invalid type: string \"{}\", expected u64\n at line 3",
            "x".repeat(100_000)
        );
        let line = super::one_line(&long);
        assert!(line.chars().count() < 300 && !line.contains('\n'), "{line}");
        assert!(
            line.starts_with("invalid type") && line.ends_with("at line 3"),
            "{line}"
        );
        assert_eq!(super::one_line("a\n  b"), "a b");
    }
}
