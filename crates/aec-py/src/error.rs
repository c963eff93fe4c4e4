//! Rust errors as Python exceptions.

use pyo3::PyErr;
use pyo3::exceptions::PyValueError;

/// `error` and its causes, `: `-joined (the Rust error types keep the specific cause as their
/// source, as the CLI prints them).
pub fn describe(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        if !text.contains(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    text
}

/// A `ValueError` with the whole message of a Rust error: what the caller passed was wrong.
pub fn value_error<E: std::error::Error>(error: E) -> PyErr {
    PyValueError::new_err(describe(&error))
}
