//! Bindings of rf-model: `Params` and the model functions of `rackfeeder.model`.

use crate::convert::{
    add_functions, finite, getters, matrix_to_py, named_dict, named_repr, read_matrix, read_vector,
    shape_str, slice_to_py, AnyArray, Arr1, Arr2,
};
use crate::errors::{model_err, value_error, ParameterError};
use numpy::PyUntypedArrayMethods;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rf_model::{CageInertia, DesignModel, Discretization, Params, RawParams, PARAM_NAMES};

/// Physical parameters of the rack feeder (SI units, the paper's symbols).
/// Immutable: use `replace(**changes)` for a validated copy.
#[pyclass(
    name = "Params",
    module = "rackfeeder._rackfeeder",
    frozen,
    eq,
    from_py_object
)]
#[derive(Clone, PartialEq)]
pub struct PyParams {
    pub inner: Params,
}

getters!(PyParams, inner: f64 => m_S, m_K, theta_K, m_E, rho, A, E, I_zB, l, k_d, T_1y, T_1x, g);

#[pymethods]
impl PyParams {
    /// Builds a validated parameter set; every field is required (keyword-only).
    #[new]
    #[pyo3(signature = (*, m_S, m_K, theta_K, m_E, rho, A, E, I_zB, l, k_d, T_1y, T_1x, g))]
    #[allow(non_snake_case)]
    fn new(
        m_S: f64,
        m_K: f64,
        theta_K: f64,
        m_E: f64,
        rho: f64,
        A: f64,
        E: f64,
        I_zB: f64,
        l: f64,
        k_d: f64,
        T_1y: f64,
        T_1x: f64,
        g: f64,
    ) -> PyResult<Self> {
        Params::try_from(RawParams {
            m_S,
            m_K,
            theta_K,
            m_E,
            rho,
            A,
            E,
            I_zB,
            l,
            k_d,
            T_1y,
            T_1x,
            g,
        })
        .map(|inner| PyParams { inner })
        .map_err(model_err)
    }

    /// The representative laboratory rig (not measured: see the docs).
    #[staticmethod]
    fn lab_rig() -> Self {
        PyParams {
            inner: Params::lab_rig(),
        }
    }

    /// A representative industrial stacker crane with a 30 m mast (not measured: see the docs).
    #[staticmethod]
    fn industrial_mast() -> Self {
        PyParams {
            inner: Params::industrial_mast(),
        }
    }

    /// A validated copy with some fields changed, e.g. `p.replace(m_K=8.0)`.
    #[pyo3(signature = (**changes))]
    fn replace(&self, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        // All changes are applied first and validated once, so that a set of
        // changes that is valid together is accepted whatever the order.
        let mut v = self.inner.to_array();
        if let Some(changes) = changes {
            for (k, value) in changes.iter() {
                let name: String = k.extract()?;
                let Some(i) = PARAM_NAMES.iter().position(|n| *n == name) else {
                    return Err(ParameterError::new_err(format!(
                        "unknown parameter {name:?}; expected one of {}",
                        PARAM_NAMES.join(", ")
                    )));
                };
                v[i] = value.extract().map_err(|_| {
                    ParameterError::new_err(format!(
                        "parameter {name} must be a number, got {value}"
                    ))
                })?;
            }
        }
        let p = Params::from_array(v).map_err(model_err)?;
        Ok(PyParams { inner: p })
    }

    /// Reads and validates a TOML parameter file (all 13 keys, no others).
    #[staticmethod]
    fn from_toml(path: std::path::PathBuf) -> PyResult<Self> {
        let text = std::fs::read_to_string(&path).map_err(|e| {
            ParameterError::new_err(format!(
                "cannot read parameter file {}: {e}",
                path.display()
            ))
        })?;
        Params::from_toml_str(&text)
            .map(|inner| PyParams { inner })
            .map_err(|e| ParameterError::new_err(format!("{}: {e}", path.display())))
    }

    /// Parses and validates a TOML document.
    #[staticmethod]
    fn from_toml_str(text: &str) -> PyResult<Self> {
        Params::from_toml_str(text)
            .map(|inner| PyParams { inner })
            .map_err(model_err)
    }

    /// Writes the parameters as TOML.
    fn to_toml(&self, path: std::path::PathBuf) -> PyResult<()> {
        std::fs::write(&path, self.inner.to_toml_string()).map_err(|e| {
            pyo3::exceptions::PyOSError::new_err(format!("cannot write {}: {e}", path.display()))
        })
    }

    /// The parameters as a TOML document.
    fn to_toml_str(&self) -> String {
        self.inner.to_toml_string()
    }

    /// The parameters as a dict {name: value}.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        named_dict(py, &PARAM_NAMES, self.inner.to_array())
    }

    /// The field names in order.
    #[staticmethod]
    fn names() -> Vec<&'static str> {
        PARAM_NAMES.to_vec()
    }

    fn __repr__(&self) -> String {
        named_repr("Params", &PARAM_NAMES, &self.inner.to_array())
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let f = slf.get_type().getattr("from_toml_str")?;
        Ok((f, (slf.get().inner.to_toml_string(),)))
    }
}

/// The design model of `p` with the cage term called `cage_inertia`.
fn design(p: &PyParams, cage_inertia: &str) -> PyResult<DesignModel> {
    let cage = CageInertia::from_name(cage_inertia).ok_or_else(|| {
        value_error(format!(
            "unknown cage_inertia {cage_inertia:?}: expected one of {:?}",
            CageInertia::NAMES
        ))
    })?;
    Ok(DesignModel::new(p.inner, cage))
}

/// `#[pyfunction] NAME(p, kappa, *, cage_inertia = "paper")`: the design
/// model's method NAME at `kappa`; its value, bound to the pattern, is handed
/// to Python as the expression after it (`$py` names the GIL token there).
macro_rules! design_fn {
    ($(#[$m:meta])* $name:ident($py:ident) -> $t:ty = |$v:pat_param| $out:expr) => {
        $(#[$m])*
        #[pyfunction]
        #[pyo3(signature = (p, kappa, *, cage_inertia = "paper"))]
        fn $name<'py>(
            $py: Python<'py>,
            p: &PyParams,
            kappa: f64,
            cage_inertia: &str,
        ) -> PyResult<$t> {
            let $v = design(p, cage_inertia)?.$name(kappa).map_err(model_err)?;
            Ok($out)
        }
    };
}

design_fn!(mass_damping_stiffness(py) -> (Arr2<'py>, Arr2<'py>, Arr2<'py>) = |(m, d, k)| (
    matrix_to_py(py, &m),
    matrix_to_py(py, &d),
    matrix_to_py(py, &k),
));

design_fn!(velocity_controlled_matrices(py) -> (Arr2<'py>, Arr2<'py>) = |(m, d)| (
    matrix_to_py(py, &m),
    matrix_to_py(py, &d),
));

design_fn!(
    /// (A (4, 4), B (4, 1), C (1, 4), D (1, 1)) of eq. (13) and (43).
    state_space(py) -> (Arr2<'py>, Arr2<'py>, Arr2<'py>, Arr2<'py>) = |s| (
        matrix_to_py(py, &s.a),
        matrix_to_py(py, &s.b),
        matrix_to_py(py, &s.c.transpose()),
        matrix_to_py(py, &nalgebra::Matrix1::<f64>::zeros()),
    )
);

design_fn!(first_mode(_py) -> (f64, f64) = |mode| mode);

design_fn!(transfer_function(py) -> (Arr1<'py>, Arr1<'py>) = |tf| (
    slice_to_py(py, &tf.num),
    slice_to_py(py, &tf.den),
));

design_fn!(feedforward_gains(py) -> Arr1<'py> = |k| slice_to_py(py, &k));

#[pyfunction]
fn vertical_state_space<'py>(py: Python<'py>, p: &PyParams) -> (Arr2<'py>, Arr1<'py>) {
    let (a, b) = DesignModel::paper(p.inner).vertical_state_space();
    (matrix_to_py(py, &a), slice_to_py(py, b.as_slice()))
}

fn discretize_n<'py, const N: usize>(
    py: Python<'py>,
    a: &AnyArray<'py>,
    b: &AnyArray<'py>,
    ts: f64,
    method: &str,
) -> PyResult<(Arr2<'py>, Arr1<'py>)> {
    let a = read_matrix::<N, N>("A", a)?;
    let b = read_vector::<N>("b", b)?;
    let method = match method {
        "euler" => Discretization::Euler,
        "zoh" => Discretization::Zoh,
        other => {
            return Err(value_error(format!(
                "unknown method {other:?}: expected \"euler\" or \"zoh\""
            )))
        }
    };
    let (ad, bd) = method.apply(&a, &b, ts).map_err(model_err)?;
    Ok((matrix_to_py(py, &ad), slice_to_py(py, bd.as_slice())))
}

#[pyfunction]
#[pyo3(signature = (A, b, ts, method = "euler"))]
#[allow(non_snake_case)]
fn discretize<'py>(
    py: Python<'py>,
    A: AnyArray<'py>,
    b: AnyArray<'py>,
    ts: f64,
    method: &str,
) -> PyResult<(Arr2<'py>, Arr1<'py>)> {
    let s = A.shape();
    if s.len() != 2 || s[0] != s[1] {
        return Err(value_error(format!(
            "A must be a square (n, n) matrix, got shape {}",
            shape_str(&A)
        )));
    }
    match s[0] {
        1 => discretize_n::<1>(py, &A, &b, ts, method),
        2 => discretize_n::<2>(py, &A, &b, ts, method),
        3 => discretize_n::<3>(py, &A, &b, ts, method),
        4 => discretize_n::<4>(py, &A, &b, ts, method),
        5 => discretize_n::<5>(py, &A, &b, ts, method),
        6 => discretize_n::<6>(py, &A, &b, ts, method),
        7 => discretize_n::<7>(py, &A, &b, ts, method),
        8 => discretize_n::<8>(py, &A, &b, ts, method),
        n => Err(value_error(format!(
            "discretize supports state dimensions 1..=8, got A of shape ({n}, {n})"
        ))),
    }
}

#[pyfunction]
#[pyo3(signature = (p, kappa, y_derivs, *, cage_inertia = "paper"))]
fn desired_state<'py>(
    py: Python<'py>,
    p: &PyParams,
    kappa: f64,
    y_derivs: AnyArray<'py>,
    cage_inertia: &str,
) -> PyResult<(Arr1<'py>, f64, f64)> {
    let y = read_vector::<6>("y_derivs", &y_derivs)?;
    let y: [f64; 6] = y.into();
    let d = design(p, cage_inertia)?
        .desired_state(finite("kappa", kappa)?, &y)
        .map_err(model_err)?;
    Ok((slice_to_py(py, d.x_d.as_slice()), d.u_d, d.u_d_dot))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyParams>()?;
    m.add("TS_DEFAULT", rf_model::TS_DEFAULT)?;
    add_functions!(
        m,
        mass_damping_stiffness,
        velocity_controlled_matrices,
        state_space,
        vertical_state_space,
        first_mode,
        discretize,
        transfer_function,
        feedforward_gains,
        desired_state
    );
    Ok(())
}
