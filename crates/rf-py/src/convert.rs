//! Conversions between Python array-likes / numpy arrays and nalgebra types.
//!
//! Inputs are taken as array-likes of any dimension so that a wrong shape is
//! reported as a `ValueError` naming the argument and both shapes (a typed
//! extraction would give a `TypeError` instead). Non-finite entries are
//! rejected here too.

use crate::errors::value_error;
use nalgebra::{SMatrix, SVector};
use numpy::ndarray::{Array2, Dimension};
use numpy::{
    AllowTypeChange, IntoPyArray, PyArray1, PyArray2, PyArrayLikeDyn, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict};

/// Any array-like convertible to a float64 array.
pub type AnyArray<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;
/// A float64 numpy vector handed to Python.
pub type Arr1<'py> = Bound<'py, PyArray1<f64>>;
/// A float64 numpy matrix handed to Python.
pub type Arr2<'py> = Bound<'py, PyArray2<f64>>;

/// A `#[pymethods]` block of read-only properties on the pyclass `$ty`, each
/// named like the Rust field or method it reads (pyo3's `multiple-pymethods`
/// lets it stand beside the class's main block):
/// - `getters!(PyLimits, inner: f64 => v_y, a_y)`: `Limits.v_y` is `self.inner.v_y`;
/// - `getters!(PyMove, |m| { duration: f64 = m.inner.duration(); })`: a property
///   computed from `m = &self`, with its doc comment.
macro_rules! getters {
    ($ty:ty, $inner:ident: $t:ty => $($field:ident),+ $(,)?) => {
        #[pyo3::pymethods]
        impl $ty {
            $(
                #[getter]
                #[allow(non_snake_case)]
                fn $field(&self) -> $t {
                    self.$inner.$field
                }
            )+
        }
    };
    ($ty:ty, |$s:ident| { $($(#[$m:meta])* $name:ident: $t:ty = $e:expr;)+ }) => {
        #[pyo3::pymethods]
        impl $ty {
            $(
                $(#[$m])*
                #[getter]
                #[allow(non_snake_case)]
                fn $name(&self) -> $t {
                    let $s = self;
                    $e
                }
            )+
        }
    };
}
pub(crate) use getters;

/// Adds the `#[pyfunction]`s named to the module `m`.
macro_rules! add_functions {
    ($m:expr, $($f:ident),+ $(,)?) => {{
        $($m.add_function(pyo3::wrap_pyfunction!($f, $m)?)?;)+
    }};
}
pub(crate) use add_functions;

/// `Name(k=v, ...)` of `names` and `values` paired in order (values as `repr`).
pub fn named_repr(class: &str, names: &[&str], values: &[f64]) -> String {
    let fields: Vec<String> = names
        .iter()
        .zip(values)
        .map(|(k, v)| format!("{k}={v:?}"))
        .collect();
    format!("{class}({})", fields.join(", "))
}

/// A dict {name: value} of `names` and `values` paired in order.
pub fn named_dict<'py, const N: usize>(
    py: Python<'py>,
    names: &[&'static str; N],
    values: [f64; N],
) -> PyResult<Bound<'py, PyDict>> {
    names.iter().copied().zip(values).into_py_dict(py)
}

/// The shape of `a` as a tuple-like string, e.g. `(4, 4)`.
pub fn shape_str(a: &AnyArray<'_>) -> String {
    dims_str(a.shape())
}

/// A shape as a Python tuple, e.g. `(4, 4)` or `(3,)`.
pub fn dims_str(s: &[usize]) -> String {
    match s {
        [d] => format!("({d},)"),
        _ => format!(
            "({})",
            s.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

/// Checks that every entry of `a` is finite.
pub fn check_finite(name: &str, a: &AnyArray<'_>) -> PyResult<()> {
    let view = a.as_array();
    if let Some((idx, v)) = view.indexed_iter().find(|(_, v)| !v.is_finite()) {
        return Err(value_error(format!(
            "{name} must be finite, but {name}{:?} = {v}",
            idx.slice()
        )));
    }
    Ok(())
}

/// Reads an `R`×`C` matrix.
pub fn read_matrix<const R: usize, const C: usize>(
    name: &str,
    a: &AnyArray<'_>,
) -> PyResult<SMatrix<f64, R, C>> {
    if a.shape() != [R, C] {
        return Err(value_error(format!(
            "{name} must have shape ({R}, {C}), got {}",
            shape_str(a)
        )));
    }
    check_finite(name, a)?;
    let v = a.as_array();
    Ok(SMatrix::from_fn(|i, j| v[[i, j]]))
}

/// Reads a length-`N` vector.
pub fn read_vector<const N: usize>(name: &str, a: &AnyArray<'_>) -> PyResult<SVector<f64, N>> {
    if a.shape() != [N] {
        return Err(value_error(format!(
            "{name} must have shape ({N},), got {}",
            shape_str(a)
        )));
    }
    check_finite(name, a)?;
    let v = a.as_array();
    Ok(SVector::from_fn(|i, _| v[[i]]))
}

/// A numpy (R, C) array from a matrix.
pub fn matrix_to_py<'py, const R: usize, const C: usize>(
    py: Python<'py>,
    m: &SMatrix<f64, R, C>,
) -> Arr2<'py> {
    Array2::from_shape_fn((R, C), |(i, j)| m[(i, j)]).into_pyarray(py)
}

/// A numpy (N,) array from a slice.
pub fn slice_to_py<'py>(py: Python<'py>, v: &[f64]) -> Arr1<'py> {
    PyArray1::from_slice(py, v)
}

/// A finite float argument.
pub fn finite(name: &str, v: f64) -> PyResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(value_error(format!("{name} must be finite, got {v}")))
    }
}
