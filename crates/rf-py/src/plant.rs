//! Bindings of the truth plant and the rig's sensors (`rf_model::truth`,
//! `rf_model::sensors`): `Plant` (a `SensedPlant`) and `Measurement`.
//! Conversion and error mapping only.

use crate::convert::{getters, Arr1, Arr2};
use crate::errors::{model_err, value_error};
use crate::model::PyParams;
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rf_model::plant::Plant;
use rf_model::{
    DeflectionShape, Drive, Measurement, Params, SensedPlant, TruthConfig, TruthPlant, MAX_MODES,
};

/// One measurement of the rig's sensors (noisy, quantised, delayed).
#[pyclass(name = "Measurement", module = "rackfeeder._rackfeeder", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyMeasurement {
    inner: Measurement,
}

getters!(PyMeasurement, |m| {
    /// Carriage position [m].
    y_S: f64 = m.inner.y_S;
    /// Cage height [m].
    x_K: f64 = m.inner.x_K;
    /// Strain-gauge bending as the equivalent tip deflection of φ₁ [m].
    v_1_gauge: f64 = m.inner.v_1_gauge;
    /// Alias of `v_1_gauge` (the measured v_1) [m].
    v_1: f64 = m.inner.v_1_gauge;
    /// The time the sample was taken [s] (lags the present by the delay).
    t: f64 = m.inner.t;
});

#[pymethods]
impl PyMeasurement {
    /// `{"y_S", "x_K", "v_1", "v_1_gauge", "t"}`.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("y_S", self.inner.y_S)?;
        d.set_item("x_K", self.inner.x_K)?;
        d.set_item("v_1", self.inner.v_1_gauge)?;
        d.set_item("v_1_gauge", self.inner.v_1_gauge)?;
        d.set_item("t", self.inner.t)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let m = &self.inner;
        format!(
            "Measurement(y_S={:?}, x_K={:?}, v_1_gauge={:?}, t={:?})",
            m.y_S, m.x_K, m.v_1_gauge, m.t
        )
    }
}

/// The truth plant (N Ritz functions, moving-cage terms kept) sampled by the
/// rig's sensors every `ts`: `meas = plant.step(v_S, v_K)`.
#[pyclass(name = "Plant", module = "rackfeeder._rackfeeder")]
pub struct PyPlant {
    inner: SensedPlant,
}

fn drive_from(name: &str, omega: Option<f64>, zeta: Option<f64>) -> PyResult<Drive> {
    match name {
        "first_order" => {
            if omega.is_some() || zeta.is_some() {
                return Err(value_error(
                    "drive_omega / drive_zeta are only for drive=\"second_order\"",
                ));
            }
            Ok(Drive::FirstOrder)
        }
        "second_order" => {
            let omega = omega.ok_or_else(|| {
                value_error("drive=\"second_order\" needs drive_omega [rad/s] (> 0)")
            })?;
            Ok(Drive::SecondOrder {
                omega,
                zeta: zeta.unwrap_or(0.7),
            })
        }
        other => Err(value_error(format!(
            "drive must be \"first_order\" or \"second_order\", got {other:?}"
        ))),
    }
}

fn shape_from(name: &str) -> PyResult<DeflectionShape> {
    match name {
        "static_tip_load" => Ok(DeflectionShape::StaticTipLoad),
        "first_ritz_only" => Ok(DeflectionShape::FirstRitzOnly),
        other => Err(value_error(format!(
            "shape must be \"static_tip_load\" or \"first_ritz_only\", got {other:?}"
        ))),
    }
}

fn dmatrix_to_py<'py>(py: Python<'py>, m: &nalgebra::DMatrix<f64>) -> Arr2<'py> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// Reads an optional length-N coordinate vector into a padded array.
fn read_modal(
    name: &str,
    v: Option<Vec<f64>>,
    n: usize,
    current: [f64; MAX_MODES],
) -> PyResult<[f64; MAX_MODES]> {
    let Some(v) = v else {
        return Ok(current);
    };
    if v.len() != n {
        return Err(value_error(format!(
            "{name} must have length modes = {n}, got {}",
            v.len()
        )));
    }
    let mut out = [0.0; MAX_MODES];
    out[..n].copy_from_slice(&v);
    Ok(out)
}

impl PyPlant {
    fn truth(&self) -> &TruthPlant {
        self.inner.truth()
    }

    fn kappa_or_present(&self, kappa: Option<f64>) -> f64 {
        kappa.unwrap_or_else(|| self.truth().state().x_K / self.truth().length())
    }

    /// `which` frequencies of the truth plant at `kappa` as a numpy array.
    fn frequency_array<'py>(
        &self,
        py: Python<'py>,
        kappa: Option<f64>,
        which: fn(&TruthPlant, f64) -> Result<Vec<f64>, rf_model::ModelError>,
    ) -> PyResult<Arr1<'py>> {
        let f = which(self.truth(), self.kappa_or_present(kappa)).map_err(model_err)?;
        Ok(PyArray1::from_vec(py, f))
    }
}

getters!(PyPlant, |p| {
    /// Present time [s].
    t: f64 = p.inner.time();
    /// Sampling time [s].
    ts: f64 = p.inner.ts();
    /// Number of Ritz functions N.
    modes: usize = p.truth().modes();
    /// Sub-steps per sample actually used (>= the configured minimum), of
    /// RK4 or, for the stiff N = 5, 6 beams, the Rosenbrock-W method
    /// (docs/truth-plant.md, section 6).
    substeps: usize = p.truth().integrator_for(p.inner.ts()).1;
    /// The measurement delay in samples.
    delay_steps: usize = p.inner.sensors().config().delay_steps;
    /// The plant's own parameters.
    params: PyParams = PyParams {
        inner: *p.truth().params(),
    };
});

#[pymethods]
impl PyPlant {
    /// A plant at rest at (y_S, x_K). `params`: the plant's own `Params`
    /// (default `Params.lab_rig()`), possibly mismatched against the
    /// controller's. `sensors`: a `rackfeeder.SensorConfig` (noise σ and
    /// quanta in metres, delay, seed; default the rig's, see docs/truth-plant.md).
    #[new]
    #[pyo3(signature = (
        params=None, *, sensors=None, modes=3, ts=0.003, y_S=0.0, x_K=0.45,
        drive="first_order", drive_omega=None, drive_zeta=None, substeps=10
    ))]
    #[allow(non_snake_case)]
    fn new(
        params: Option<PyParams>,
        sensors: Option<Bound<'_, PyAny>>,
        modes: usize,
        ts: f64,
        y_S: f64,
        x_K: f64,
        drive: &str,
        drive_omega: Option<f64>,
        drive_zeta: Option<f64>,
        substeps: usize,
    ) -> PyResult<Self> {
        let p = params.map(|p| p.inner).unwrap_or_else(Params::lab_rig);
        let cfg = TruthConfig {
            modes,
            drive: drive_from(drive, drive_omega, drive_zeta)?,
            substeps,
        };
        let sensors = crate::settings::sensor_config(sensors.as_ref())?;
        let plant = TruthPlant::new(p, cfg, y_S, x_K).map_err(model_err)?;
        let inner = SensedPlant::new(plant, sensors, ts).map_err(model_err)?;
        Ok(PyPlant { inner })
    }

    /// Holds the velocity commands (v_S, v_K) [m/s] for one `ts`, then returns
    /// the measurement available at the new time (taken `delay_steps` ago).
    /// On error the plant is unchanged.
    #[allow(non_snake_case)]
    fn step(&mut self, v_S: f64, v_K: f64) -> PyResult<PyMeasurement> {
        self.inner
            .step(v_S, v_K)
            .map(|inner| PyMeasurement { inner })
            .map_err(model_err)
    }

    /// The measurement available now (without stepping).
    #[getter]
    fn measurement(&self) -> PyMeasurement {
        PyMeasurement {
            inner: self.inner.measurement(),
        }
    }

    /// The true state: a dict with t, y_S, y_S_dot, y_S_ddot, x_K, x_K_dot,
    /// v_1 (= q₁), v_1_dot, y_K (all modes), tip, v_1_gauge (noise-free),
    /// energy, q and q_dot (numpy, length `modes`).
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let tp = self.truth();
        let s = tp.truth_state();
        let ps = tp.state();
        let d = PyDict::new(py);
        d.set_item("t", self.inner.time())?;
        d.set_item("y_S", s.y_S)?;
        d.set_item("y_S_dot", s.y_S_dot)?;
        d.set_item("y_S_ddot", s.y_S_ddot)?;
        d.set_item("x_K", s.x_K)?;
        d.set_item("x_K_dot", s.x_K_dot)?;
        d.set_item("v_1", ps.v_1)?;
        d.set_item("v_1_dot", ps.v_1_dot)?;
        d.set_item("y_K", ps.y_K)?;
        d.set_item("tip", tp.tip_deflection())?;
        d.set_item("v_1_gauge", tp.gauge_deflection())?;
        d.set_item("energy", tp.energy())?;
        d.set_item("q", PyArray1::from_slice(py, tp.modal_coordinates()))?;
        d.set_item("q_dot", PyArray1::from_slice(py, tp.modal_velocities()))?;
        Ok(d)
    }

    /// Sets parts of the true state (keywords left out keep their value);
    /// `q`, `q_dot` have length `modes`. The change reaches the measurements
    /// after the delay. `y_S_ddot` is used by the second-order drive only.
    #[pyo3(signature = (*, y_S=None, y_S_dot=None, y_S_ddot=None, x_K=None, x_K_dot=None, q=None, q_dot=None))]
    #[allow(non_snake_case)]
    fn set_state(
        &mut self,
        y_S: Option<f64>,
        y_S_dot: Option<f64>,
        y_S_ddot: Option<f64>,
        x_K: Option<f64>,
        x_K_dot: Option<f64>,
        q: Option<Vec<f64>>,
        q_dot: Option<Vec<f64>>,
    ) -> PyResult<()> {
        let n = self.truth().modes();
        let mut s = self.truth().truth_state();
        s.y_S = y_S.unwrap_or(s.y_S);
        s.y_S_dot = y_S_dot.unwrap_or(s.y_S_dot);
        s.y_S_ddot = y_S_ddot.unwrap_or(s.y_S_ddot);
        s.x_K = x_K.unwrap_or(s.x_K);
        s.x_K_dot = x_K_dot.unwrap_or(s.x_K_dot);
        s.q = read_modal("q", q, n, s.q)?;
        s.q_dot = read_modal("q_dot", q_dot, n, s.q_dot)?;
        self.inner.truth_mut().set_state(&s).map_err(model_err)
    }

    /// Deflects the beam at rest: tip deflection v(l) = `delta` [m], q̇ = 0.
    /// `shape`: "static_tip_load" (K(κ) q ∝ φ(l), default) or "first_ritz_only".
    #[pyo3(signature = (delta, shape="static_tip_load"))]
    fn set_tip_deflection(&mut self, delta: f64, shape: &str) -> PyResult<()> {
        let shape = shape_from(shape)?;
        self.inner
            .truth_mut()
            .set_tip_deflection(delta, shape)
            .map_err(model_err)
    }

    /// The first `modes` bending frequencies [Hz] with the carriage clamped
    /// (velocity-controlled), at `kappa` (default: the present cage height).
    #[pyo3(signature = (kappa=None))]
    fn frequencies<'py>(&self, py: Python<'py>, kappa: Option<f64>) -> PyResult<Arr1<'py>> {
        self.frequency_array(py, kappa, TruthPlant::frequencies)
    }

    /// The first `modes` bending frequencies [Hz] with a free carriage.
    #[pyo3(signature = (kappa=None))]
    fn frequencies_free<'py>(&self, py: Python<'py>, kappa: Option<f64>) -> PyResult<Arr1<'py>> {
        self.frequency_array(py, kappa, TruthPlant::frequencies_free)
    }

    /// The assembled beam matrices at `kappa`: a dict with M_yy (float),
    /// M_qy (N,), M_qq, D, K, K_elastic (N, N).
    #[pyo3(signature = (kappa=None))]
    fn matrices<'py>(&self, py: Python<'py>, kappa: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let bm = self
            .truth()
            .matrices(self.kappa_or_present(kappa))
            .map_err(model_err)?;
        let d = PyDict::new(py);
        d.set_item("M_yy", bm.m_yy)?;
        d.set_item("M_qy", PyArray1::from_slice(py, bm.m_qy.as_slice()))?;
        d.set_item("M_qq", dmatrix_to_py(py, &bm.m_qq))?;
        d.set_item("D", dmatrix_to_py(py, &bm.d))?;
        d.set_item("K", dmatrix_to_py(py, &bm.k))?;
        d.set_item("K_elastic", dmatrix_to_py(py, &bm.k_elastic))?;
        Ok(d)
    }

    /// The Ritz functions' k-th x-derivative (k = 0..3) at heights `x` [m]:
    /// an array (len(x), modes).
    fn ritz<'py>(&self, py: Python<'py>, k: usize, x: Vec<f64>) -> PyResult<Arr2<'py>> {
        if k > 3 {
            return Err(value_error(format!(
                "derivative order k must be 0..3, got {k}"
            )));
        }
        let n = self.truth().modes();
        let b = self.truth().basis();
        let rows: Vec<[f64; MAX_MODES]> = x.iter().map(|x| b.eval(k, *x)).collect();
        Ok(Array2::from_shape_fn((x.len(), n), |(i, j)| rows[i][j]).into_pyarray(py))
    }

    fn __repr__(&self) -> String {
        let c = self.truth().config();
        format!(
            "Plant(modes={}, drive={:?}, ts={}, delay_steps={}, t={})",
            c.modes,
            c.drive,
            self.inner.ts(),
            self.inner.sensors().config().delay_steps,
            self.inner.time()
        )
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyPlant>()?;
    m.add_class::<PyMeasurement>()?;
    Ok(())
}
