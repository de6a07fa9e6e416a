//! Bindings of rf-control: the closed-loop simulation.
//!
//! The Python side (`rackfeeder.simulation`) passes the controller and plant
//! settings as dicts, read through serde by [`crate::settings`] (unknown
//! keys are errors); this file maps errors and runs. The run itself releases
//! the GIL.

use crate::errors::{value_error, SolverError};
use crate::model::PyParams;
use crate::settings::{controller_config, plant_settings};
use crate::traj::PyTrajectory;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rf_control::ControlError;

/// Maps a controller error: configuration and input problems are
/// `ValueError`s, numerical failures `SolverError`s.
pub fn control_err(e: ControlError) -> PyErr {
    match e {
        ControlError::Model(m) => crate::errors::model_err(m),
        ControlError::Mpc(m) => crate::errors::mpc_err(m),
        ControlError::Trajectory(t) => value_error(t.to_string()),
        ControlError::Qp(q) if q.is_solver_failure() => {
            SolverError::new_err(format!("QP-MPC: {q}"))
        }
        other @ (ControlError::NonFiniteMeasurement { .. }
        | ControlError::MeasuredKappaOutOfRange { .. }) => SolverError::new_err(other.to_string()),
        other => value_error(other.to_string()),
    }
}

/// Runs one closed-loop simulation; returns the dict of
/// [`crate::result::sim_result_dict`].
#[pyfunction]
#[pyo3(signature = (traj, params, plant_params, controller, plant))]
fn _simulate<'py>(
    py: Python<'py>,
    traj: &Bound<'py, PyTrajectory>,
    params: &PyParams,
    plant_params: Option<PyParams>,
    controller: &Bound<'py, PyDict>,
    plant: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyDict>> {
    let ctrl = controller_config(controller)?;
    let sim = plant_settings(plant)?
        .sim_config(plant_params.map(|p| p.inner))
        .map_err(control_err)?;
    let p = params.inner;
    let t = traj.get();
    let r = py
        .detach(|| rf_control::simulate(&t.inner, &p, &ctrl, &sim))
        .map_err(control_err)?;
    crate::result::sim_result_dict(py, &r)
}

/// The trajectory a run with these controller settings follows: `traj`
/// itself, or its plan input-shaped (`rf_control::shaping::shape_trajectory`).
#[pyfunction]
fn _shape_trajectory(
    traj: &Bound<'_, PyTrajectory>,
    params: &PyParams,
    controller: &Bound<'_, PyDict>,
) -> PyResult<PyTrajectory> {
    let ctrl = controller_config(controller)?;
    let t = traj.get();
    rf_control::shaping::shape_trajectory(&t.inner, &params.inner, &ctrl)
        .map(|s| PyTrajectory::new(s.into_owned()))
        .map_err(control_err)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(_shape_trajectory, m)?)?;
    Ok(())
}
