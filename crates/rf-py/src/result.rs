//! Conversion of a closed-loop run's result to Python: a dict of numpy
//! signals, the run's metrics and the per-move metrics, from which
//! `rackfeeder.results.SimResult` is built.

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict, PyList};
use rf_control::metrics::{self, Metrics, MoveMetrics, Signals};
use rf_control::SimResult;

/// `[("a", &r.a), ("b", &r.b), …]` for the named fields of `r`: each name
/// written once.
macro_rules! named {
    ($r:ident . { $($f:ident),* $(,)? }) => {
        [$((stringify!($f), &$r.$f)),*]
    };
}

/// `SimResult` as a dict: one numpy array per signal, `cycle_time`,
/// `estimator_time`, `controller_time` \[s\],
/// `saturated` (int), `metrics` (dict name → value) and `moves` (a list of
/// dicts, one per move, with `index` and the move's figures).
pub fn sim_result_dict<'py>(py: Python<'py>, r: &SimResult) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let signals = named!(r.{
        t, y_K, y_Kd, x_K, x_Kd, y_S, v_1, v_1d, y_K_dot, x_K_dot, u_y, u_x, u_d, m_K_model,
        T_1y_model, T_1x_model, E_model
    });
    for (name, v) in signals {
        out.set_item(name, PyArray1::from_slice(py, v))?;
    }
    for (name, ns) in [
        ("cycle_time", &r.cycle_ns),
        ("estimator_time", &r.estimator_ns),
        ("controller_time", &r.controller_ns),
    ] {
        let s: Vec<f64> = ns.iter().map(|&n| n as f64 * 1e-9).collect();
        out.set_item(name, PyArray1::from_vec(py, s))?;
    }
    out.set_item("saturated", r.saturated)?;
    out.set_item("metrics", metrics_dict(py, &r.metrics)?)?;
    out.set_item("moves", moves_list(py, &r.moves)?)?;
    Ok(out)
}

fn metrics_dict<'py>(py: Python<'py>, m: &Metrics) -> PyResult<Bound<'py, PyDict>> {
    m.entries().into_py_dict(py)
}

fn moves_list<'py>(py: Python<'py>, moves: &[MoveMetrics]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for mv in moves {
        let d = PyDict::new(py);
        d.set_item("index", mv.index)?;
        for (k, v) in mv.entries() {
            d.set_item(k, v)?;
        }
        out.append(d)?;
    }
    Ok(out)
}

/// The run metrics and the per-move metrics of recorded signals (for runs
/// stepped from Python), as `rf_control::metrics` defines them; `lookahead`
/// \[s\] is the prediction horizon M·t_s.
#[pyfunction]
#[pyo3(signature = (traj, t, y_K, y_Kd, x_K, x_Kd, v_1, u_y, u_x, lookahead))]
#[allow(non_snake_case, clippy::too_many_arguments)]
fn _metrics<'py>(
    py: Python<'py>,
    traj: &Bound<'py, crate::traj::PyTrajectory>,
    t: Vec<f64>,
    y_K: Vec<f64>,
    y_Kd: Vec<f64>,
    x_K: Vec<f64>,
    x_Kd: Vec<f64>,
    v_1: Vec<f64>,
    u_y: Vec<f64>,
    u_x: Vec<f64>,
    lookahead: f64,
) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyList>)> {
    let columns = [&y_K[..], &y_Kd, &x_K, &x_Kd, &v_1, &u_y, &u_x];
    let s = Signals::from_columns(&t, columns)
        .map_err(|e| crate::errors::value_error(e.to_string()))?;
    let tr = traj.get();
    let m = metrics::compute(&tr.inner, &s, lookahead);
    Ok((
        metrics_dict(py, &m)?,
        moves_list(py, &metrics::per_move(&tr.inner, &s, lookahead))?,
    ))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_metrics, m)?)?;
    Ok(())
}
