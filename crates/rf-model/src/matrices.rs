//! The κ-scheduled design model of section 2: eq. (5)-(15) and (43).
//!
//! Generalised coordinates q = \[y_S, v_1\] (carriage position \[m\], tip
//! deflection amplitude of the Ritz function (2) \[m\]); horizontal state
//! x_y = \[y_S, v_1, ẏ_S, v̇_1\]; vertical state x_x = \[x_K, ẋ_K\].
//! Everything here is closed-form on fixed-size nalgebra types and allocates
//! nothing.

use crate::error::ModelError;
use crate::params::Params;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

/// Checks that κ is finite and in \[0, 1\] (eq. 1).
pub fn check_kappa(kappa: f64) -> Result<(), ModelError> {
    if kappa.is_finite() && (0.0..=1.0).contains(&kappa) {
        Ok(())
    } else {
        Err(ModelError::InvalidKappa(kappa))
    }
}

/// The Ritz function (2) at the cage height, v̄_1(κ l) = κ²(3 − κ)/2 \[-\]:
/// the cage's share of the tip deflection, and the second entry of c_y (43).
pub fn ritz_at_cage(kappa: f64) -> f64 {
    0.5 * kappa * kappa * (3.0 - kappa)
}

/// The coupling mass M12 = M21 of eq. (5) \[kg\].
pub fn m12(p: &Params, kappa: f64) -> f64 {
    0.375 * p.rho * p.A * p.l + p.m_K * ritz_at_cage(kappa) + p.m_E
}

/// Which cage term the generalised beam mass m22 uses.
///
/// The paper prints m22 of eq. (5) with m_K κ²(3 − κ)²/4. The kinetic
/// energy of the cage, ½ m_K (ẏ_S + v̄₁(κl) v̇₁)², with the Ritz function (2)
/// gives m_K v̄₁(κl)² = m_K κ⁴(3 − κ)²/4 instead (as M12 and c_y (43) do).
/// Both agree at κ = 0 and κ = 1; at κ = 0.5 the first mode differs by
/// ~19 % (2.98 Hz printed, 3.54 Hz from the energy). `AsPrinted` is the
/// default: the project's reference figures are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum CageInertia {
    /// m_K κ²(3 − κ)²/4, eq. (5) as printed. Spelled `"paper"` in settings.
    #[default]
    #[serde(rename = "paper")]
    AsPrinted,
    /// m_K κ⁴(3 − κ)²/4, consistent with the energies (and the truth plant).
    /// Spelled `"energy"` in settings.
    #[serde(rename = "energy")]
    FromEnergy,
}

/// The generalised beam mass m22 of eq. (5) \[kg\] (as printed).
pub fn m22(p: &Params, kappa: f64) -> f64 {
    m22_with(p, kappa, CageInertia::AsPrinted)
}

/// m22 with the chosen cage term, see [`CageInertia`] \[kg\].
pub fn m22_with(p: &Params, kappa: f64, cage: CageInertia) -> f64 {
    let k2 = kappa * kappa;
    let cage_k = match cage {
        CageInertia::AsPrinted => k2,
        CageInertia::FromEnergy => k2 * k2,
    };
    33.0 / 140.0 * p.rho * p.A * p.l
        + 6.0 * p.rho * p.I_zB / (5.0 * p.l)
        + 0.25 * p.m_K * cage_k * (3.0 - kappa).powi(2)
        + 9.0 * p.theta_K * k2 / (p.l * p.l) * (1.0 - kappa + 0.25 * k2)
        + p.m_E
}

/// The generalised damping D22 = 3 k_d E I_zB / l³ of eq. (6) \[N s/m\].
pub fn d22(p: &Params) -> f64 {
    3.0 * p.k_d * p.E * p.I_zB / p.l.powi(3)
}

/// The generalised stiffness K22(κ) of eq. (7) \[N/m\]: bending stiffness
/// reduced by the geometric stiffness of the beam's weight, the cage and the
/// end mass. Monotonically decreasing in κ (see [`Params::validate`]).
pub fn k22(p: &Params, kappa: f64) -> f64 {
    3.0 * p.E * p.I_zB / p.l.powi(3)
        - 0.375 * p.rho * p.A * p.g
        - 3.0 * p.m_K * p.g * kappa.powi(3) / p.l * (1.0 + 0.15 * kappa * kappa - 0.75 * kappa)
        - 6.0 * p.m_E * p.g / (5.0 * p.l)
}

/// (M, D, K) of eq. (5)-(7).
pub type Mdk = (Matrix2<f64>, Matrix2<f64>, Matrix2<f64>);

/// M, D, K of the force-driven model (4), eq. (5)-(7).
pub fn mass_damping_stiffness(p: &Params, kappa: f64) -> Result<Mdk, ModelError> {
    check_kappa(kappa)?;
    let m11 = p.m_S + p.rho * p.A * p.l + p.m_K + p.m_E;
    let m12 = m12(p, kappa);
    let m = Matrix2::new(m11, m12, m12, m22(p, kappa));
    let d = Matrix2::new(0.0, 0.0, 0.0, d22(p));
    let k = Matrix2::new(0.0, 0.0, 0.0, k22(p, kappa));
    Ok((m, d, k))
}

/// M_y and D_y of the velocity-controlled model, eq. (10)-(11): the
/// carriage's equation of motion replaced by the drive's lag (9).
pub fn velocity_controlled_matrices(
    p: &Params,
    kappa: f64,
) -> Result<(Matrix2<f64>, Matrix2<f64>), ModelError> {
    check_kappa(kappa)?;
    let m_y = Matrix2::new(p.T_1y, 0.0, m12(p, kappa), m22(p, kappa));
    let d_y = Matrix2::new(1.0, 0.0, 0.0, d22(p));
    Ok((m_y, d_y))
}

/// The horizontal axis at one κ: A_y, b_y of eq. (13) and c_y of eq. (43).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HorizontalModel {
    /// System matrix A_y \[1/s, 1/s²\].
    pub a: Matrix4<f64>,
    /// Input vector b_y (input v_S \[m/s\]).
    pub b: Vector4<f64>,
    /// Output vector c_y: y_K = c_yᵀ x_y (43).
    pub c: Vector4<f64>,
}

/// A_y, b_y (13) and c_y (43) at κ, written out from the closed-form inverse
/// of M_y: ÿ_S = (v_S − ẏ_S)/T_1y and
/// v̈_1 = −(M21 ÿ_S + D22 v̇_1 + K22 v_1)/m22.
pub fn state_space(p: &Params, kappa: f64) -> Result<HorizontalModel, ModelError> {
    check_kappa(kappa)?;
    Ok(state_space_unchecked(p, kappa))
}

/// [`state_space`] without the κ check, for hot paths whose κ is known valid.
pub fn state_space_unchecked(p: &Params, kappa: f64) -> HorizontalModel {
    state_space_with(p, kappa, CageInertia::AsPrinted)
}

/// A_y, b_y, c_y with the chosen cage term of m22 (no κ check).
pub fn state_space_with(p: &Params, kappa: f64, cage: CageInertia) -> HorizontalModel {
    let t = p.T_1y;
    let m21 = m12(p, kappa);
    let m22 = m22_with(p, kappa, cage);
    let d22 = d22(p);
    let k22 = k22(p, kappa);
    #[rustfmt::skip]
    let a = Matrix4::new(
        0.0, 0.0, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0,
        0.0, 0.0, -1.0 / t, 0.0,
        0.0, -k22 / m22, m21 / (t * m22), -d22 / m22,
    );
    let b = Vector4::new(0.0, 0.0, 1.0 / t, -m21 / (t * m22));
    let c = Vector4::new(1.0, ritz_at_cage(kappa), 0.0, 0.0);
    HorizontalModel { a, b, c }
}

/// The vertical axis, eq. (15): A_x, b_x with state \[x_K, ẋ_K\] and input v_K \[m/s\].
pub fn vertical_state_space(p: &Params) -> (Matrix2<f64>, Vector2<f64>) {
    (
        Matrix2::new(0.0, 1.0, 0.0, -1.0 / p.T_1x),
        Vector2::new(0.0, 1.0 / p.T_1x),
    )
}

/// First bending mode of the velocity-controlled horizontal model A_y:
/// (natural frequency \[Hz\], damping ratio \[-\]). With the carriage's
/// position driven through the lag, the beam's mode is that of
/// m22 s² + D22 s + K22 (the two other eigenvalues are 0 and −1/T_1y).
pub fn first_mode(p: &Params, kappa: f64) -> Result<(f64, f64), ModelError> {
    first_mode_with(p, kappa, CageInertia::AsPrinted)
}

/// [`first_mode`] with the chosen cage term of m22.
pub fn first_mode_with(
    p: &Params,
    kappa: f64,
    cage: CageInertia,
) -> Result<(f64, f64), ModelError> {
    check_kappa(kappa)?;
    let (m, d, k) = (m22_with(p, kappa, cage), d22(p), k22(p, kappa));
    let omega = (k / m).sqrt();
    Ok((
        omega / (2.0 * std::f64::consts::PI),
        d / (2.0 * (k * m).sqrt()),
    ))
}
