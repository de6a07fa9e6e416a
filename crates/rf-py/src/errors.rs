//! The Python exception types and the mapping of every Rust error enum to them.
//!
//! - `ParameterError(ValueError)`: invalid physical parameters or files.
//! - `SolverError(RuntimeError)`: a numerical failure at run time (e.g. a
//!   singular Cholesky factor in an MPC step).
//! - Other bad input (κ outside [0, 1], wrong shapes, non-finite arrays) is a
//!   plain `ValueError`.

use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

create_exception!(
    _rackfeeder,
    ParameterError,
    PyValueError,
    "Invalid physical parameters (names the field and the value)."
);
create_exception!(
    _rackfeeder,
    SolverError,
    PyRuntimeError,
    "A numerical failure while solving (e.g. a singular matrix)."
);

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ParameterError", py.get_type::<ParameterError>())?;
    m.add("SolverError", py.get_type::<SolverError>())?;
    Ok(())
}

/// A plain `ValueError` with the given message.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}
