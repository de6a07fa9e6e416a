//! The Python exception types and the mapping of every Rust error enum to them.
//!
//! - `ParameterError(ValueError)`: invalid physical parameters or files.
//! - `SolverError(RuntimeError)`: a numerical failure at run time (e.g. a
//!   singular Cholesky factor in an MPC step).
//! - `MpcError` (one mapping, [`mpc_err`], for `TerminalMpc.step` and
//!   `rf.simulate`): a failed factorisation or a non-finite computed value
//!   is a `SolverError`; invalid settings, lengths or stage indices a
//!   `ValueError`.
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

/// Maps a physics error: invalid parameters and files become
/// `ParameterError`, a singular matrix `SolverError`, bad arguments `ValueError`.
pub fn model_err(e: rf_model::ModelError) -> PyErr {
    use rf_model::ModelError as E;
    let msg = e.to_string();
    match e {
        E::InvalidParameter { .. } | E::Buckling { .. } | E::NonFiniteModel { .. } | E::Toml(_) => {
            ParameterError::new_err(msg)
        }
        E::Singular(_) => SolverError::new_err(msg),
        E::InvalidKappa(_) | E::InvalidArgument { .. } => PyValueError::new_err(msg),
    }
}

/// Maps a trajectory error: invalid limits or beam length become
/// `ParameterError`, I/O failures `OSError`, everything else (waypoints,
/// dwell, ts, malformed CSV naming line and column) `ValueError`.
pub fn traj_err(e: rf_traj::TrajError) -> PyErr {
    use rf_traj::TrajError as E;
    let msg = e.to_string();
    match e {
        E::InvalidLimit { .. } | E::InvalidBeamLength(_) => ParameterError::new_err(msg),
        E::Io(_) => pyo3::exceptions::PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// Maps an MPC error, for every caller (`TerminalMpc` and the closed loop):
/// `NotPositiveDefinite` (μI + S singular) and `NonFinite` become
/// `SolverError` — the binding checks every argument finite before the
/// core sees it, so a non-finite value there is computed (a model that
/// overflows or returns NaN), a failure at run time; invalid settings,
/// bounds, lengths and stage indices become `ValueError`.
pub fn mpc_err(e: mpc_core::MpcError) -> PyErr {
    use mpc_core::MpcError as E;
    let msg = e.to_string();
    match e {
        E::NotPositiveDefinite { .. } | E::NonFinite { .. } => SolverError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}
