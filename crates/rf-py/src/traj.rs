//! Bindings of rf-traj: `Limits`, `Move`, `Trajectory`, `plan_moves`, the
//! paper scenario and CSV import/export. Conversion and error mapping only.

use std::fs::File;
use std::path::PathBuf;
use std::sync::OnceLock;

use crate::convert::{
    add_functions, getters, named_dict, named_repr, shape_str, AnyArray, Arr1, Arr2,
};
use crate::errors::{traj_err, value_error};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rf_traj::{Dwell, Limits, Move, Trajectory, LIMIT_FIELDS};

/// Kinematic limits per axis (SI): |velocity| v, |acceleration| a, |jerk| j
/// of the horizontal axis y (y_K) and the vertical axis x (x_K). Every field
/// must be finite and > 0 (else `ParameterError` naming the field).
/// The defaults are the paper's limits.
#[pyclass(
    name = "Limits",
    module = "rackfeeder._rackfeeder",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, PartialEq)]
pub struct PyLimits {
    pub inner: Limits,
}

getters!(PyLimits, inner: f64 => v_y, a_y, j_y, v_x, a_x, j_x);

#[pymethods]
impl PyLimits {
    #[new]
    #[pyo3(signature = (*, v_y = 2.0, a_y = 6.0, j_y = 60.0, v_x = 1.5, a_x = 6.0, j_x = 60.0))]
    fn new(v_y: f64, a_y: f64, j_y: f64, v_x: f64, a_x: f64, j_x: f64) -> PyResult<Self> {
        Limits::new(v_y, a_y, j_y, v_x, a_x, j_x)
            .map(|inner| PyLimits { inner })
            .map_err(traj_err)
    }

    /// The paper's limits: v_y 2.0, v_x 1.5 m/s, 6 m/s², 60 m/s³ per axis.
    #[staticmethod]
    fn paper() -> Self {
        PyLimits {
            inner: Limits::PAPER,
        }
    }

    /// Representative limits of an industrial stacker crane (not measured):
    /// 4 m/s, 1.5 m/s², 3 m/s³ horizontally; 1.5 m/s, 1 m/s², 2 m/s³ vertically.
    #[staticmethod]
    fn industrial() -> Self {
        PyLimits {
            inner: Limits::INDUSTRIAL,
        }
    }

    /// The limits as a dict {field: value}.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        named_dict(py, &LIMIT_FIELDS, self.inner.as_array())
    }

    fn __repr__(&self) -> String {
        named_repr("Limits", &LIMIT_FIELDS, &self.inner.as_array())
    }

    fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<((), Bound<'py, PyDict>)> {
        Ok(((), self.to_dict(py)?))
    }
}

/// One synchronous move: `t_start, t_end = move` unpacks like a tuple; the
/// attributes give the positions (m), the duration and the binding limit
/// (a field name of `Limits`, or None for a zero move / unknown limits).
#[pyclass(name = "Move", module = "rackfeeder._rackfeeder", frozen, eq)]
#[derive(Clone, PartialEq)]
pub struct PyMove {
    pub inner: Move,
}

getters!(PyMove, |m| {
    t_start: f64 = m.inner.t_start;
    t_end: f64 = m.inner.t_end;
    duration: f64 = m.inner.duration();
    /// Start position (y_K, x_K).
    start: (f64, f64) = (m.inner.from[0], m.inner.from[1]);
    /// End position (y_K, x_K).
    end: (f64, f64) = (m.inner.to[0], m.inner.to[1]);
    binding: Option<&'static str> = m.inner.binding.map(|b| b.field());
    /// The input shaper's (amplitude, delay [s]) impulses, or None if unshaped.
    shaper: Option<Vec<(f64, f64)>> = m.inner.shaper.map(|s| s.impulses().collect());
    /// The time an input shaper added to the move, s (0 if unshaped; the
    /// unshaped polynomial lasts `duration - added_time`).
    added_time: f64 = m.inner.added_time();
    /// Analytic peak TCP speed sqrt(ẏ² + ẋ²) over the move, m/s.
    peak_speed: f64 = m.inner.peak_speed();
});

#[pymethods]
impl PyMove {
    /// Analytic peaks {"v_y", "a_y", "j_y", "v_x", "a_x", "j_x"} over the move.
    fn peaks<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        named_dict(py, &LIMIT_FIELDS, self.inner.peaks())
    }
    fn __len__(&self) -> usize {
        2
    }
    fn __getitem__(&self, i: isize) -> PyResult<f64> {
        match i {
            0 | -2 => Ok(self.inner.t_start),
            1 | -1 => Ok(self.inner.t_end),
            _ => Err(pyo3::exceptions::PyIndexError::new_err(
                "Move index out of range (0..2)",
            )),
        }
    }
    fn __iter__<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        Ok(PyTuple::new(py, [self.inner.t_start, self.inner.t_end])?
            .as_any()
            .try_iter()?
            .into_any())
    }
    fn __repr__(&self) -> String {
        let Move {
            t_start: t0,
            t_end: t1,
            from: [y0, x0],
            to: [y1, x1],
            binding,
            ..
        } = self.inner;
        let binding = binding.map_or("None".to_owned(), |b| format!("'{}'", b.field()));
        format!(
            "Move(t_start={t0:?}, t_end={t1:?}, start=({y0:?}, {x0:?}), end=({y1:?}, {x1:?}), binding={binding})"
        )
    }
}

/// A sampled trajectory (immutable). `t` (N,), `y` (N, 6) = y_K and its
/// derivatives 1..5, `x` (N, 3) = x_K and derivatives 1..2; the arrays are
/// read-only numpy views cached on first access.
#[pyclass(name = "Trajectory", module = "rackfeeder._rackfeeder", frozen)]
pub struct PyTrajectory {
    pub inner: Trajectory,
    t: OnceLock<Py<PyArray1<f64>>>,
    y: OnceLock<Py<PyArray2<f64>>>,
    x: OnceLock<Py<PyArray2<f64>>>,
}

impl PyTrajectory {
    pub fn new(inner: Trajectory) -> Self {
        PyTrajectory {
            inner,
            t: OnceLock::new(),
            y: OnceLock::new(),
            x: OnceLock::new(),
        }
    }
}

/// A built trajectory as the Python object, or its error mapped.
fn traj_result(r: Result<Trajectory, rf_traj::TrajError>) -> PyResult<PyTrajectory> {
    r.map(PyTrajectory::new).map_err(traj_err)
}

/// The read-only array in `cell`, made by `make` on the first access (the
/// same object on every later one).
fn cached<'py, T>(
    py: Python<'py>,
    cell: &OnceLock<Py<T>>,
    make: impl FnOnce() -> PyResult<Bound<'py, T>>,
) -> PyResult<Bound<'py, T>> {
    if let Some(a) = cell.get() {
        return Ok(a.bind(py).clone());
    }
    let a = make()?;
    Ok(cell.get_or_init(|| a.clone().unbind()).bind(py).clone())
}

fn readonly<'py, T>(a: Bound<'py, T>) -> PyResult<Bound<'py, T>> {
    let kw = PyDict::new(a.py());
    kw.set_item("write", false)?;
    a.as_any().call_method("setflags", (), Some(&kw))?;
    Ok(a)
}

fn rows_to_py<'py, const N: usize>(py: Python<'py>, rows: &[[f64; N]]) -> Arr2<'py> {
    Array2::from_shape_fn((rows.len(), N), |(i, j)| rows[i][j]).into_pyarray(py)
}

/// Evaluates `f` at a float (→ (C,)) or an array of times (→ (n, C)).
fn eval_many<'py, const C: usize>(
    py: Python<'py>,
    t: AnyArray<'py>,
    f: impl Fn(f64) -> [f64; C],
) -> PyResult<Bound<'py, PyAny>> {
    let view = t.as_array();
    if let Some(v) = view.iter().find(|v| !v.is_finite()) {
        return Err(value_error(format!("t must be finite, got {v}")));
    }
    match t.ndim() {
        0 => {
            let tk = *view.iter().next().expect("0-d array has one element");
            Ok(PyArray1::from_slice(py, &f(tk)).into_any())
        }
        1 => {
            let rows: Vec<[f64; C]> = view.iter().map(|&tk| f(tk)).collect();
            Ok(rows_to_py(py, &rows).into_any())
        }
        _ => Err(value_error(format!(
            "t must be a float or a 1-D array, got shape {}",
            shape_str(&t)
        ))),
    }
}

fn open_err(what: &str, path: &std::path::Path, e: std::io::Error) -> PyErr {
    pyo3::exceptions::PyOSError::new_err(format!("cannot {what} {}: {e}", path.display()))
}

#[pymethods]
impl PyTrajectory {
    /// A trajectory from raw samples (no plan: `eval_*` interpolate linearly,
    /// `moves` is empty). `ts` defaults to `t[1] - t[0]`.
    #[staticmethod]
    #[pyo3(signature = (t, y, x, ts = None))]
    fn from_arrays(
        t: AnyArray<'_>,
        y: AnyArray<'_>,
        x: AnyArray<'_>,
        ts: Option<f64>,
    ) -> PyResult<Self> {
        let n = t.len();
        if t.ndim() != 1 || n == 0 {
            return Err(value_error(format!(
                "t must have shape (N,) with N >= 1, got {}",
                shape_str(&t)
            )));
        }
        if y.shape() != [n, 6] {
            return Err(value_error(format!(
                "y must have shape ({n}, 6), got {}",
                shape_str(&y)
            )));
        }
        if x.shape() != [n, 3] {
            return Err(value_error(format!(
                "x must have shape ({n}, 3), got {}",
                shape_str(&x)
            )));
        }
        let tv: Vec<f64> = t.as_array().iter().copied().collect();
        let yv = y.as_array();
        let xv = x.as_array();
        let ys: Vec<[f64; 6]> = (0..n)
            .map(|i| std::array::from_fn(|j| yv[[i, j]]))
            .collect();
        let xs: Vec<[f64; 3]> = (0..n)
            .map(|i| std::array::from_fn(|j| xv[[i, j]]))
            .collect();
        let ts = match ts {
            Some(ts) => ts,
            None if n >= 2 => tv[1] - tv[0],
            None => return Err(value_error("a single sample needs an explicit ts")),
        };
        traj_result(Trajectory::from_samples(ts, tv, ys, xs))
    }

    /// Sampling time, s.
    #[getter]
    fn ts(&self) -> f64 {
        self.inner.ts
    }

    /// Sample times (N,), s.
    #[getter]
    fn t<'py>(&self, py: Python<'py>) -> PyResult<Arr1<'py>> {
        cached(py, &self.t, || {
            readonly(PyArray1::from_slice(py, &self.inner.t))
        })
    }

    /// y_K and derivatives 1..5 (N, 6): m, m/s, m/s², m/s³, m/s⁴, m/s⁵.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.y, || readonly(rows_to_py(py, &self.inner.y)))
    }

    /// x_K and derivatives 1..2 (N, 3): m, m/s, m/s².
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Arr2<'py>> {
        cached(py, &self.x, || readonly(rows_to_py(py, &self.inner.x)))
    }

    /// The moves in time order (empty without a plan).
    #[getter]
    fn moves(&self) -> Vec<PyMove> {
        self.inner
            .moves()
            .iter()
            .map(|&inner| PyMove { inner })
            .collect()
    }

    /// Planned duration (end of the final dwell), s.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration()
    }

    /// The limits of the plan, if known.
    #[getter]
    fn limits(&self) -> Option<PyLimits> {
        self.inner
            .plan
            .as_ref()
            .and_then(|p| p.limits())
            .map(|&inner| PyLimits { inner })
    }

    /// Whether the analytic plan is known (planned, or read from a CSV file
    /// with move metadata).
    #[getter]
    fn has_plan(&self) -> bool {
        self.inner.plan.is_some()
    }

    /// y_K and derivatives 1..5 at t (float → (6,), array (n,) → (n, 6));
    /// exact with a plan (the final rest value beyond the end).
    fn eval_y<'py>(&self, py: Python<'py>, t: AnyArray<'py>) -> PyResult<Bound<'py, PyAny>> {
        eval_many(py, t, |tk| self.inner.eval_y(tk))
    }

    /// x_K and derivatives 1..2 at t (float → (3,), array (n,) → (n, 3)).
    fn eval_x<'py>(&self, py: Python<'py>, t: AnyArray<'py>) -> PyResult<Bound<'py, PyAny>> {
        eval_many(py, t, |tk| self.inner.eval_x(tk))
    }

    /// Boolean (N,) mask of the samples "at rest": from `settle` s after a
    /// move ends until the next starts (and before the first move).
    #[pyo3(signature = (settle = 0.5))]
    fn rest_mask<'py>(&self, py: Python<'py>, settle: f64) -> PyResult<Bound<'py, PyArray1<bool>>> {
        if !(settle.is_finite() && settle >= 0.0) {
            return Err(value_error(format!(
                "settle must be finite and >= 0, got {settle}"
            )));
        }
        Ok(PyArray1::from_vec(py, self.inner.rest_mask(settle)))
    }

    /// Largest sampled TCP speed sqrt(ẏ_K² + ẋ_K²), m/s.
    fn peak_speed(&self) -> f64 {
        self.inner.peak_speed()
    }

    /// Writes the trajectory as CSV (see docs/trajectory.md).
    fn to_csv(&self, path: PathBuf) -> PyResult<()> {
        let f = File::create(&path).map_err(|e| open_err("create", &path, e))?;
        rf_traj::write_csv(&self.inner, f).map_err(traj_err)
    }

    /// The trajectory as a CSV string.
    fn to_csv_string(&self) -> String {
        rf_traj::to_csv_string(&self.inner)
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Trajectory(samples={}, ts={:?}, duration={:?}, moves={})",
            self.inner.len(),
            self.inner.ts,
            self.inner.duration(),
            self.inner.moves().len()
        )
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = slf
            .py()
            .import("rackfeeder._rackfeeder")?
            .getattr("trajectory_from_csv_string")?;
        Ok((f, (rf_traj::to_csv_string(&slf.get().inner),)))
    }
}

/// Extracts waypoints of shape (N, 2) (a list of (y_K, x_K) pairs).
fn waypoints(a: &AnyArray<'_>) -> PyResult<Vec<[f64; 2]>> {
    let s = a.shape();
    if a.len() == 0 {
        return Err(traj_err(rf_traj::TrajError::NoWaypoints));
    }
    if s.len() != 2 || s[1] != 2 {
        return Err(value_error(format!(
            "waypoints must have shape (N, 2) — a sequence of (y_K, x_K) pairs — got {}",
            shape_str(a)
        )));
    }
    let v = a.as_array();
    Ok((0..s[0]).map(|i| [v[[i, 0]], v[[i, 1]]]).collect())
}

fn dwell(d: &Bound<'_, PyAny>) -> PyResult<Dwell> {
    if let Ok(v) = d.extract::<f64>() {
        return Ok(Dwell::Uniform(v));
    }
    d.extract::<Vec<f64>>().map(Dwell::Each).map_err(|_| {
        value_error(format!(
            "dwell must be a number or a sequence of numbers (one per waypoint), got {}",
            d.repr().map_or_else(|_| "?".to_owned(), |r| r.to_string())
        ))
    })
}

/// Plans synchronous minimum-time moves through `waypoints` and samples them.
#[pyfunction]
#[pyo3(signature = (waypoints, limits = None, dwell = None, ts = 0.003))]
fn plan_moves(
    waypoints: AnyArray<'_>,
    limits: Option<PyLimits>,
    dwell: Option<&Bound<'_, PyAny>>,
    ts: f64,
) -> PyResult<PyTrajectory> {
    let wp = self::waypoints(&waypoints)?;
    let limits = limits.map_or(Limits::PAPER, |l| l.inner);
    let dwell = match dwell {
        None => Dwell::Uniform(rf_traj::PAPER_DWELL),
        Some(d) => self::dwell(d)?,
    };
    traj_result(rf_traj::plan_moves(&wp, &limits, dwell, ts))
}

/// The paper scenario for beam length `l` (m), sampled at `ts`.
#[pyfunction]
#[pyo3(signature = (l, ts = 0.003))]
fn paper_scenario(l: f64, ts: f64) -> PyResult<PyTrajectory> {
    traj_result(rf_traj::paper_scenario(l, ts))
}

/// The industrial scenario for mast length `l` (m), sampled at `ts`.
#[pyfunction]
#[pyo3(signature = (l, ts = 0.003))]
fn industrial_scenario(l: f64, ts: f64) -> PyResult<PyTrajectory> {
    traj_result(rf_traj::industrial_scenario(l, ts))
}

/// Reads a trajectory CSV file (ValueError naming line and column if malformed).
#[pyfunction]
fn read_trajectory_csv(path: PathBuf) -> PyResult<PyTrajectory> {
    let f = File::open(&path).map_err(|e| open_err("open", &path, e))?;
    rf_traj::read_csv(f)
        .map(PyTrajectory::new)
        .map_err(|e| match e {
            rf_traj::TrajError::Csv { .. } => value_error(format!("{}: {e}", path.display())),
            other => traj_err(other),
        })
}

/// Parses a trajectory from a CSV string.
#[pyfunction]
fn trajectory_from_csv_string(text: &str) -> PyResult<PyTrajectory> {
    traj_result(rf_traj::from_csv_str(text))
}

/// The shortest synchronous move duration from `start` to `end` ((y_K, x_K)
/// pairs) and the binding limit's name (None if they coincide).
#[pyfunction]
#[pyo3(signature = (start, end, limits = None))]
fn min_move_time(
    start: (f64, f64),
    end: (f64, f64),
    limits: Option<PyLimits>,
) -> PyResult<(f64, Option<&'static str>)> {
    let limits = limits.map_or(Limits::PAPER, |l| l.inner);
    for (name, v) in [
        ("start", start.0),
        ("start", start.1),
        ("end", end.0),
        ("end", end.1),
    ] {
        if !v.is_finite() {
            return Err(value_error(format!("{name} must be finite, got {v}")));
        }
    }
    let (t, b) = rf_traj::min_move_time([start.0, start.1], [end.0, end.1], &limits);
    Ok((t, b.map(|b| b.field())))
}

/// The normalised shape s(τ) and its derivatives 1..5 at τ (clamped to [0, 1]).
#[pyfunction]
fn shape_eval(tau: f64) -> PyResult<[f64; 6]> {
    if !tau.is_finite() {
        return Err(value_error(format!("tau must be finite, got {tau}")));
    }
    Ok(rf_traj::shape::eval(tau))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyLimits>()?;
    m.add_class::<PyMove>()?;
    m.add_class::<PyTrajectory>()?;
    add_functions!(
        m,
        plan_moves,
        paper_scenario,
        industrial_scenario,
        read_trajectory_csv,
        trajectory_from_csv_string,
        min_move_time,
        shape_eval
    );
    let py = m.py();
    m.add("SHAPE_PEAKS", PyTuple::new(py, rf_traj::shape::PEAKS)?)?;
    m.add("SHAPE_COEFFS", PyTuple::new(py, rf_traj::shape::COEFFS)?)?;
    m.add("LAB_BEAM_LENGTH", rf_traj::LAB_BEAM_LENGTH)?;
    m.add(
        "TRAJECTORY_CSV_COLUMNS",
        PyTuple::new(py, rf_traj::CSV_COLUMNS)?,
    )?;
    Ok(())
}
