//! Python binding of mpc-core: `TerminalMpc` and `MpcInfo`.
//!
//! Thin: conversion of numpy arrays into the preallocated buffers of the
//! core, error mapping, and the dispatch of the state dimension n (a const
//! generic in Rust) over the compiled sizes [`SIZES`]. The step itself runs
//! with the GIL released.

use mpc_core::{ArmijoConfig, BoundTreatment, LtvModel, MpcConfig, MpcError, StepInfo};
use nalgebra::{SMatrix, SVector};
use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::convert::{dims_str, getters, AnyArray, Arr1, Arr2};
use crate::errors::{mpc_err as to_py, value_error};

/// The state dimensions n compiled into the extension.
const SIZES: &str = "2, 4, 6, 8";

/// The data of `a` in row-major (C) order, checked finite; `what` names the
/// argument in errors.
fn data<'a>(what: &str, a: &'a AnyArray<'_>, buf: &'a mut Vec<f64>) -> PyResult<&'a [f64]> {
    // `as_slice` also succeeds for Fortran-ordered arrays: take it only for
    // C order, else copy in logical (row-major) order.
    let s: &[f64] = match a.as_slice() {
        Ok(s) if a.is_c_contiguous() => s,
        _ => {
            buf.clear();
            buf.extend(a.as_array().iter().copied());
            buf
        }
    };
    // Branch-free scan of the exponent bits (vectorises); locate on failure.
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    if s.iter()
        .fold(0u64, |bad, x| bad | u64::from(x.to_bits() & EXP == EXP))
        == 0
    {
        return Ok(s);
    }
    if let Some(i) = s.iter().position(|x| !x.is_finite()) {
        return Err(value_error(format!(
            "{what} must be finite; entry {i} (flat index) is {}",
            s[i]
        )));
    }
    Ok(s)
}

fn bad_shape(what: &str, expected: &str, got: &[usize]) -> PyErr {
    value_error(format!(
        "{what} must have shape {expected}, got {}",
        dims_str(got)
    ))
}

/// One compiled size: the controller, its LTV model and input buffers.
struct Inner<const N: usize> {
    mpc: mpc_core::TerminalMpc<N>,
    model: LtvModel<N>,
    u: Vec<f64>,
    v: Vec<f64>,
    scratch: Vec<f64>,
}

impl<const N: usize> Inner<N> {
    fn new(horizon: usize, config: MpcConfig) -> Result<Self, MpcError> {
        Ok(Self {
            mpc: mpc_core::TerminalMpc::new(horizon, config)?,
            model: LtvModel::new(horizon)?,
            u: vec![0.0; horizon],
            v: vec![0.0; horizon],
            scratch: Vec::new(),
        })
    }

    fn vector(what: &str, a: &AnyArray<'_>, buf: &mut Vec<f64>) -> PyResult<SVector<f64, N>> {
        if a.shape() != [N] {
            return Err(bad_shape(what, &format!("({N},)"), a.shape()));
        }
        Ok(SVector::from_column_slice(data(what, a, buf)?))
    }

    /// Writes A and b into the model: (n, n) and (n,) → `set_all` (LTI);
    /// (M, n, n) and/or (M, n) → `set_stage` for every stage (LPV).
    fn load_model(&mut self, a: &AnyArray<'_>, b: &AnyArray<'_>) -> PyResult<()> {
        let m = self.u.len();
        let lti_a = a.shape() == [N, N];
        let lti_b = b.shape() == [N];
        if !lti_a && a.shape() != [m, N, N] {
            return Err(bad_shape(
                "A",
                &format!("({N}, {N}) or ({m}, {N}, {N})"),
                a.shape(),
            ));
        }
        if !lti_b && b.shape() != [m, N] {
            return Err(bad_shape("b", &format!("({N},) or ({m}, {N})"), b.shape()));
        }
        let mut buf_b = Vec::new();
        let ad = data("A", a, &mut self.scratch)?;
        let bd = data("b", b, &mut buf_b)?;
        let stage_a = |i: usize| {
            let off = if lti_a { 0 } else { i * N * N };
            SMatrix::<f64, N, N>::from_row_slice(&ad[off..off + N * N])
        };
        let stage_b = |i: usize| {
            let off = if lti_b { 0 } else { i * N };
            SVector::<f64, N>::from_column_slice(&bd[off..off + N])
        };
        if lti_a && lti_b {
            self.model.set_all(&stage_a(0), &stage_b(0));
        } else {
            for i in 0..m {
                self.model
                    .set_stage(i, &stage_a(i), &stage_b(i))
                    .map_err(to_py)?;
            }
        }
        Ok(())
    }

    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x0: &AnyArray<'py>,
        a: &AnyArray<'py>,
        b: &AnyArray<'py>,
        u_init: &AnyArray<'py>,
        x_d: &AnyArray<'py>,
    ) -> PyResult<(Arr1<'py>, StepInfo)> {
        let m = self.u.len();
        let x0 = Self::vector("x0", x0, &mut self.scratch)?;
        let x_d = Self::vector("x_d", x_d, &mut self.scratch)?;
        if u_init.shape() != [m] {
            return Err(bad_shape("u_init", &format!("({m},)"), u_init.shape()));
        }
        let u = data("u_init", u_init, &mut self.scratch)?;
        self.u.copy_from_slice(u);
        self.load_model(a, b)?;
        let Self {
            mpc, model, u, v, ..
        } = self;
        let info = py
            .detach(|| mpc.step(model, &x0, u, &x_d, v))
            .map_err(to_py)?;
        Ok((PyArray1::from_slice(py, v), info))
    }

    fn jacobian<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        let cols = self.mpc.jacobian();
        let rows: Vec<Vec<f64>> = (0..N)
            .map(|r| cols.iter().map(|c| c[r]).collect())
            .collect();
        PyArray2::from_vec2(py, &rows).expect("rectangular by construction")
    }
}

enum Core {
    N2(Box<Inner<2>>),
    N4(Box<Inner<4>>),
    N6(Box<Inner<6>>),
    N8(Box<Inner<8>>),
}

macro_rules! dispatch {
    ($core:expr, $inner:ident => $body:expr) => {
        match $core {
            Core::N2($inner) => $body,
            Core::N4($inner) => $body,
            Core::N6($inner) => $body,
            Core::N8($inner) => $body,
        }
    };
}

/// Diagnostics of one `TerminalMpc.step` (see mpc_core::StepInfo).
#[pyclass(name = "MpcInfo", module = "rackfeeder._rackfeeder", frozen)]
#[derive(Clone, Copy)]
pub struct PyMpcInfo {
    /// J_MPC (22) at u_init (with bounds: ½(|e|² + z²)).
    #[pyo3(get)]
    cost_before: f64,
    /// J_MPC at the returned v.
    #[pyo3(get)]
    cost_after: f64,
    /// Step width η of the last iteration (0: line search left u unchanged).
    #[pyo3(get)]
    eta: f64,
    /// Armijo cost evaluations (0 without Armijo).
    #[pyo3(get)]
    trials: u32,
    /// Gauss-Newton iterations performed.
    #[pyo3(get)]
    iterations: u32,
    /// |[e; z]| at v.
    #[pyo3(get)]
    residual_norm: f64,
    /// |e| = |phi_M(x0, v) - x_d| at v.
    #[pyo3(get)]
    terminal_error_norm: f64,
    /// The penalty z(v) of (41).
    #[pyo3(get)]
    penalty: f64,
    /// |Δu| of the last iteration.
    #[pyo3(get)]
    delta_u_norm: f64,
    /// The penalty row was used in the last iteration.
    #[pyo3(get)]
    penalty_active: bool,
    /// Some iteration found no Armijo-acceptable step.
    #[pyo3(get)]
    line_search_failed: bool,
    /// Active-set passes of the last iteration (0 unless bounds="active_set").
    #[pyo3(get)]
    bound_passes: u32,
    /// Inputs held at a bound by the last direction (active set only).
    #[pyo3(get)]
    active_bounds: u32,
    /// False if some iteration's active set did not settle within the pass budget.
    #[pyo3(get)]
    bounds_converged: bool,
}

impl From<StepInfo> for PyMpcInfo {
    fn from(i: StepInfo) -> Self {
        Self {
            cost_before: i.cost_before,
            cost_after: i.cost_after,
            eta: i.eta,
            trials: i.trials,
            iterations: i.iterations,
            residual_norm: i.residual_norm,
            terminal_error_norm: i.terminal_error_norm,
            penalty: i.penalty,
            delta_u_norm: i.delta_u_norm,
            penalty_active: i.penalty_active,
            line_search_failed: i.line_search_failed,
            bound_passes: i.bound_passes,
            active_bounds: i.active_bounds,
            bounds_converged: i.bounds_converged,
        }
    }
}

fn py_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

#[pymethods]
impl PyMpcInfo {
    fn __repr__(&self) -> String {
        format!(
            "MpcInfo(cost_before={:e}, cost_after={:e}, eta={}, trials={}, iterations={}, \
             residual_norm={:e}, terminal_error_norm={:e}, penalty={:e}, delta_u_norm={:e}, \
             penalty_active={}, line_search_failed={}, bound_passes={}, active_bounds={}, \
             bounds_converged={})",
            self.cost_before,
            self.cost_after,
            self.eta,
            self.trials,
            self.iterations,
            self.residual_norm,
            self.terminal_error_norm,
            self.penalty,
            self.delta_u_norm,
            py_bool(self.penalty_active),
            py_bool(self.line_search_failed),
            self.bound_passes,
            self.active_bounds,
            py_bool(self.bounds_converged),
        )
    }
}

/// Terminal-state-error MPC, one Gauss-Newton step per sample (paper section 4).
#[pyclass(name = "TerminalMpc", module = "rackfeeder._rackfeeder")]
pub struct PyTerminalMpc {
    core: Core,
    n: usize,
    horizon: usize,
    config: MpcConfig,
}

getters!(PyTerminalMpc, config: f64 => mu, eta, penalty_weight);
getters!(PyTerminalMpc, config: u32 => iterations, active_set_passes);
getters!(PyTerminalMpc, config: Option<f64> => u_min, u_max);
getters!(PyTerminalMpc, |m| {
    /// State dimension n.
    n: usize = m.n;
    /// Horizon M.
    horizon: usize = m.horizon;
    armijo: bool = m.config.armijo.is_some();
    /// Treatment of the bounds: "penalty" or "active_set".
    bounds: &'static str = m.config.bounds.name();
});

#[pymethods]
impl PyTerminalMpc {
    #[new]
    #[pyo3(signature = (n, horizon, mu=1e-9, eta=1.0, armijo=false, iterations=1, u_min=None,
        u_max=None, penalty_weight=1.0, armijo_max_trials=10, armijo_c1=1e-4, armijo_rho=0.5,
        bounds="penalty", active_set_passes=64))]
    fn new(
        n: usize,
        horizon: usize,
        mu: f64,
        eta: f64,
        armijo: bool,
        iterations: u32,
        u_min: Option<f64>,
        u_max: Option<f64>,
        penalty_weight: f64,
        armijo_max_trials: u32,
        armijo_c1: f64,
        armijo_rho: f64,
        bounds: &str,
        active_set_passes: u32,
    ) -> PyResult<Self> {
        let bounds: BoundTreatment = bounds.parse().map_err(value_error)?;
        let config = MpcConfig {
            mu,
            eta,
            armijo: armijo.then_some(ArmijoConfig {
                max_trials: armijo_max_trials,
                c1: armijo_c1,
                rho: armijo_rho,
            }),
            iterations,
            u_min,
            u_max,
            penalty_weight,
            bounds,
            active_set_passes,
        };
        let core = match n {
            2 => Core::N2(Box::new(Inner::new(horizon, config).map_err(to_py)?)),
            4 => Core::N4(Box::new(Inner::new(horizon, config).map_err(to_py)?)),
            6 => Core::N6(Box::new(Inner::new(horizon, config).map_err(to_py)?)),
            8 => Core::N8(Box::new(Inner::new(horizon, config).map_err(to_py)?)),
            _ => {
                return Err(value_error(format!(
                    "n = {n} is not supported: TerminalMpc is compiled for n in {{{SIZES}}} \
                     (add a size to crates/rf-py/src/mpc.rs)"
                )))
            }
        };
        Ok(Self {
            core,
            n,
            horizon,
            config,
        })
    }

    /// One MPC sample (eq. 29-31): returns (v, info); v[0] is the input to apply.
    ///
    /// A: (n, n) for all stages (LTI) or (M, n, n) per stage (LPV);
    /// b: (n,) or (M, n). x0, x_d: (n,). u_init: (M,).
    #[allow(non_snake_case)]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        x0: AnyArray<'py>,
        A: AnyArray<'py>,
        b: AnyArray<'py>,
        u_init: AnyArray<'py>,
        x_d: AnyArray<'py>,
    ) -> PyResult<(Arr1<'py>, PyMpcInfo)> {
        let (v, info) =
            dispatch!(&mut self.core, inner => inner.step(py, &x0, &A, &b, &u_init, &x_d))?;
        Ok((v, info.into()))
    }

    /// J = dphi_M/du of the last successful step, shape (n, M).
    fn jacobian<'py>(&self, py: Python<'py>) -> Arr2<'py> {
        dispatch!(&self.core, inner => inner.jacobian(py))
    }

    /// Warm start (a), eq. (32): [v_1, ..., v_{M-1}, u_d] as a new array.
    #[staticmethod]
    fn shift<'py>(py: Python<'py>, v: AnyArray<'py>, u_d: f64) -> PyResult<Arr1<'py>> {
        if v.ndim() != 1 {
            return Err(bad_shape("v", "(M,)", v.shape()));
        }
        let mut out: Vec<f64> = v.as_array().iter().copied().collect();
        mpc_core::shift(&mut out, u_d);
        Ok(PyArray1::from_vec(py, out))
    }

    fn __repr__(&self) -> String {
        let opt = |x: Option<f64>| x.map_or("None".to_string(), |v| v.to_string());
        format!(
            "TerminalMpc(n={}, horizon={}, mu={}, eta={}, armijo={}, iterations={}, u_min={}, \
             u_max={}, penalty_weight={}, bounds=\"{}\", active_set_passes={})",
            self.n,
            self.horizon,
            self.config.mu,
            self.config.eta,
            py_bool(self.config.armijo.is_some()),
            self.config.iterations,
            opt(self.config.u_min),
            opt(self.config.u_max),
            self.config.penalty_weight,
            self.config.bounds.name(),
            self.config.active_set_passes
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyTerminalMpc>()?;
    m.add_class::<PyMpcInfo>()?;
    Ok(())
}
