//! The `pmsgp._pmsgp` extension module; everything in it comes from `pmsgp::python`.

use pyo3::prelude::*;

#[pymodule]
fn _pmsgp(m: &Bound<'_, PyModule>) -> PyResult<()> {
    pmsgp::python::register(m)
}
