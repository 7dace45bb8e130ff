//! The Python bindings (`python` feature): what the `pmsgp._pmsgp` extension module holds.
//! maturin builds it from pyproject.toml as the cdylib python/Cargo.toml (a workspace member,
//! so the CLI's `cargo build` neither compiles nor links it), and the `pmsgp` package
//! (python/pmsgp) re-exports it.
//!
//! One file per concern: [`errors`] turns the library's errors into Python exceptions;
//! [`world`] the scene, its pile, views and single grasps; [`policy`] a Python callable as a
//! [`crate::policy::Policy`], the live observation it is handed and the built-in policies;
//! [`detect`] the built-in detectors on a crop; [`accuracy`] a detector's Acc on a dataset;
//! [`run`] whole experiments by the paper's protocol. The library does the work; these files
//! only convert, and release the GIL wherever the physics or the renderer runs long.

mod accuracy;
mod detect;
mod errors;
mod policy;
mod run;
mod world;

use pyo3::prelude::*;

/// Fills the extension module `pmsgp._pmsgp` (python/src/lib.rs, the cdylib maturin builds,
/// calls this from its `#[pymodule]`).
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // The software Vulkan driver wants a runtime folder, as in the CLI's main.
    crate::render::prepare_environment();
    let py = m.py();
    m.add("PmsgpError", py.get_type::<errors::PmsgpError>())?;
    m.add("InputError", py.get_type::<errors::InputError>())?;
    m.add("PolicyError", py.get_type::<errors::PolicyError>())?;
    m.add("InternalError", py.get_type::<errors::InternalError>())?;
    m.add("POLICIES", crate::policy::POLICIES.to_vec())?;
    m.add("DETECTORS", crate::detect::DETECTORS.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<world::Scene>()?;
    m.add_class::<world::Pile>()?;
    m.add_class::<world::View>()?;
    m.add_class::<world::Outcome>()?;
    m.add_class::<policy::ImageGrasp>()?;
    m.add_class::<policy::Observation>()?;
    m.add_class::<policy::Policy>()?;
    m.add_class::<policy::BuiltinPolicy>()?;
    m.add_class::<detect::Detector>()?;
    m.add_function(wrap_pyfunction!(world::trial_seed, m)?)?;
    m.add_function(wrap_pyfunction!(world::use_ort_provider, m)?)?;
    m.add_function(wrap_pyfunction!(world::ort_provider, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(accuracy::accuracy, m)?)?;
    Ok(())
}
