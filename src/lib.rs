//! # pmsgp
//!
//! A simulation-backed evaluation harness for top-down parallel-jaw grasping in dense clutter,
//! reproducing "Pyramid-Monozone Synergistic Grasping Policy in Dense Clutter".
//!
//! The modules follow the data flow of one experiment (see ARCHITECTURE.md):
//! [`scene`] (TOML spec) -> [`catalog`] (object models) -> [`pile`] (drop and settle in the
//! [`physics`] world) -> camera, policy, execution and trials (later stages).
//!
//! ```no_run
//! use pmsgp::scene::Scene;
//! let scene = Scene::load("scenes/high-clutter-household.toml")?.with_seed(7);
//! let (pile, _source) = pmsgp::pile::build_from_scene(&scene)?;
//! println!("{} objects on the table, settled: {}", pile.objects.len(), pile.settled);
//! # Ok::<(), pmsgp::Error>(())
//! ```

pub mod camera;
pub mod catalog;
pub mod category;
pub mod commands;
pub mod dataset;
pub mod detect;
pub mod error;
pub mod execution;
pub mod experiment;
pub mod grasp;
pub mod guard;
pub mod msp;
pub mod onnx;
pub mod output;
pub mod physics;
pub mod pile;
pub mod policy;
pub mod provenance;
#[cfg(feature = "python")]
pub mod python;
pub mod render;
pub mod report;
pub mod rng;
pub mod scene;
pub mod segment;
pub mod trial;

pub use error::{Error, Result};
