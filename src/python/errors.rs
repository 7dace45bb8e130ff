//! The library's errors as Python exceptions, each carrying the one line the CLI would print;
//! and panics kept on the Rust side of the boundary.

use crate::error::Error;
use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    pmsgp,
    PmsgpError,
    PyException,
    "Any error of the harness, with the one-line message the CLI prints."
);
create_exception!(
    pmsgp,
    InputError,
    PmsgpError,
    "Bad input: a file, a key or a value, named in the message (the CLI's exit code 2)."
);
create_exception!(
    pmsgp,
    PolicyError,
    PmsgpError,
    "A Python policy raised while it planned: the message names the run and trial and carries \
     the traceback; the trials before it are written, and run(..., resume=True) re-runs it."
);
create_exception!(
    pmsgp,
    InternalError,
    PmsgpError,
    "A bug in the harness (a panic included), not the input."
);

/// The exception for `e`.
pub(crate) fn to_py(e: Error) -> PyErr {
    let message = e.to_string();
    match e {
        Error::PolicyRaised { .. } | Error::TrialRaised { .. } => PolicyError::new_err(message),
        Error::Interrupted => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
        e if e.is_input_error() => InputError::new_err(message),
        _ => InternalError::new_err(message),
    }
}

/// Runs library code, its error an exception and a panic an [`InternalError`] instead of a
/// `PanicException` crossing into Python.
pub(crate) fn guarded<T>(f: impl FnOnce() -> crate::Result<T>) -> PyResult<T> {
    match crate::guard::catch(f) {
        Ok(r) => r.map_err(to_py),
        Err(p) => Err(InternalError::new_err(format!("internal error: {p}"))),
    }
}

/// The traceback of a Python exception as text, for the error a raising policy ends its trial
/// with.
pub(crate) fn traceback(py: Python<'_>, err: &PyErr) -> String {
    let formatted = py
        .import("traceback")
        .and_then(|tb| tb.call_method1("format_exception", (err.get_type(py), err.value(py), err.traceback(py))))
        .and_then(|lines| lines.extract::<Vec<String>>());
    match formatted {
        Ok(lines) => lines.concat().trim_end().to_string(),
        Err(_) => err.to_string(),
    }
}
