//! Generalised symmetric eigenvalues of the beam's pencils.

use crate::error::ModelError;
use nalgebra::DMatrix;

/// Largest eigenvalue of the symmetric pencil (a, m), m positive definite.
pub(super) fn max_gen_eig(a: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<f64, ModelError> {
    let ev = gen_eig(a, m)?;
    Ok(ev.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

/// Eigenvalues of the symmetric pencil (a, m), ascending.
pub(super) fn gen_eig(a: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<Vec<f64>, ModelError> {
    let ch = m
        .clone()
        .cholesky()
        .ok_or(ModelError::Singular("mass matrix of the truth plant"))?;
    let l = ch.l();
    let li = l
        .clone()
        .try_inverse()
        .ok_or(ModelError::Singular("Cholesky factor of the mass matrix"))?;
    let s = &li * a * li.transpose();
    let s = (&s + s.transpose()) * 0.5;
    let mut ev: Vec<f64> = s.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(f64::total_cmp);
    Ok(ev)
}

/// Frequencies \[Hz\] of the pencil (k, m), ascending, the first `skip` dropped.
pub(super) fn gen_eig_hz(
    k: &DMatrix<f64>,
    m: &DMatrix<f64>,
    skip: usize,
) -> Result<Vec<f64>, ModelError> {
    let ev = gen_eig(k, m)?;
    Ok(ev
        .iter()
        .skip(skip)
        .map(|w2| w2.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
        .collect())
}
