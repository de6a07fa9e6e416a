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
use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rf_control::ControlError;

/// Maps a controller error: configuration and input problems are
/// `ValueError`s, numerical failures `SolverError`s.
pub fn control_err(e: ControlError) -> PyErr {
    match e {
        ControlError::Model(m) => crate::errors::model_err(m),
        ControlError::Mpc(m @ mpc_core::MpcError::NotPositiveDefinite { .. })
        | ControlError::Mpc(m @ mpc_core::MpcError::NonFinite { .. }) => {
            SolverError::new_err(m.to_string())
        }
        ControlError::Mpc(m) => value_error(m.to_string()),
        ControlError::Trajectory(t) => value_error(t.to_string()),
        other @ (ControlError::NonFiniteMeasurement { .. }
        | ControlError::MeasuredKappaOutOfRange { .. }) => SolverError::new_err(other.to_string()),
        other => value_error(other.to_string()),
    }
}

/// Runs one closed-loop simulation; returns a dict of numpy arrays plus
/// `metrics` (dict) and `saturated` (int).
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
    let out = PyDict::new(py);
    for (name, v) in [
        ("t", &r.t),
        ("y_K", &r.y_K),
        ("y_Kd", &r.y_Kd),
        ("x_K", &r.x_K),
        ("x_Kd", &r.x_Kd),
        ("y_S", &r.y_S),
        ("v_1", &r.v_1),
        ("v_1d", &r.v_1d),
        ("y_K_dot", &r.y_K_dot),
        ("x_K_dot", &r.x_K_dot),
        ("u_y", &r.u_y),
        ("u_x", &r.u_x),
        ("u_d", &r.u_d),
    ] {
        out.set_item(name, PyArray1::from_slice(py, v))?;
    }
    let ns: Vec<f64> = r.cycle_ns.iter().map(|&n| n as f64 * 1e-9).collect();
    out.set_item("cycle_time", PyArray1::from_vec(py, ns))?;
    out.set_item("saturated", r.saturated)?;
    let m = PyDict::new(py);
    for (k, v) in r.metrics.entries() {
        m.set_item(k, v)?;
    }
    out.set_item("metrics", m)?;
    Ok(out)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_simulate, m)?)?;
    Ok(())
}
