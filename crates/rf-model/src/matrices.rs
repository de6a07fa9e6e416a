//! The κ-scheduled design model of section 2 as one value, [`DesignModel`]:
//! the parameters and the choice of the cage term of m22, with the matrices
//! of eq. (5)-(15) and (43) as methods.
//!
//! Generalised coordinates q = \[y_S, v_1\] (carriage position \[m\], tip
//! deflection amplitude of the Ritz function (2) \[m\]); horizontal state
//! x_y = \[y_S, v_1, ẏ_S, v̇_1\]; vertical state x_x = \[x_K, ẋ_K\].
//! Everything here is closed-form on fixed-size nalgebra types and allocates
//! nothing. The feedforward of eq. (44)-(53) (transfer function, gains,
//! desired state) is implemented for `DesignModel` in the `feedforward` module.

pub use crate::coefficients::{check_kappa, d22, k22, m11, m12, m22, ritz_at_cage, CageInertia};
use crate::error::ModelError;
use crate::params::Params;
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

/// (M, D, K) of eq. (5)-(7).
pub type Mdk = (Matrix2<f64>, Matrix2<f64>, Matrix2<f64>);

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

/// The design model: validated parameters and the cage term of m22.
///
/// `DesignModel::paper(p)` is the model as the paper prints it (the
/// project's reference figures); `DesignModel::new(p, CageInertia::FromEnergy)`
/// the energy-consistent one the recommended controller uses. Every
/// κ-dependent method checks κ ∈ \[0, 1\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignModel {
    params: Params,
    cage_inertia: CageInertia,
}

impl DesignModel {
    /// The design model of `params` with the cage term `cage_inertia`.
    pub const fn new(params: Params, cage_inertia: CageInertia) -> Self {
        DesignModel {
            params,
            cage_inertia,
        }
    }

    /// The design model with eq. (5) as printed ([`CageInertia::AsPrinted`]).
    pub const fn paper(params: Params) -> Self {
        DesignModel::new(params, CageInertia::AsPrinted)
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The cage term of m22.
    pub fn cage_inertia(&self) -> CageInertia {
        self.cage_inertia
    }

    /// The coupling mass M12 = M21 of eq. (5) \[kg\].
    pub fn m12(&self, kappa: f64) -> Result<f64, ModelError> {
        check_kappa(kappa)?;
        Ok(m12(&self.params, kappa))
    }

    /// The generalised beam mass m22 of eq. (5) with this model's cage term \[kg\].
    pub fn m22(&self, kappa: f64) -> Result<f64, ModelError> {
        check_kappa(kappa)?;
        Ok(m22(&self.params, kappa, self.cage_inertia))
    }

    /// The generalised damping D22 of eq. (6) \[N s/m\].
    pub fn d22(&self) -> f64 {
        d22(&self.params)
    }

    /// The generalised stiffness K22(κ) of eq. (7) \[N/m\].
    pub fn k22(&self, kappa: f64) -> Result<f64, ModelError> {
        check_kappa(kappa)?;
        Ok(k22(&self.params, kappa))
    }

    /// M, D, K of the force-driven model (4), eq. (5)-(7).
    pub fn mass_damping_stiffness(&self, kappa: f64) -> Result<Mdk, ModelError> {
        check_kappa(kappa)?;
        let p = &self.params;
        let m12 = m12(p, kappa);
        let m = Matrix2::new(m11(p), m12, m12, m22(p, kappa, self.cage_inertia));
        let d = Matrix2::new(0.0, 0.0, 0.0, d22(p));
        let k = Matrix2::new(0.0, 0.0, 0.0, k22(p, kappa));
        Ok((m, d, k))
    }

    /// M_y and D_y of the velocity-controlled model, eq. (10)-(11): the
    /// carriage's equation of motion replaced by the drive's lag (9).
    pub fn velocity_controlled_matrices(
        &self,
        kappa: f64,
    ) -> Result<(Matrix2<f64>, Matrix2<f64>), ModelError> {
        check_kappa(kappa)?;
        let p = &self.params;
        let m_y = Matrix2::new(p.T_1y, 0.0, m12(p, kappa), m22(p, kappa, self.cage_inertia));
        let d_y = Matrix2::new(1.0, 0.0, 0.0, d22(p));
        Ok((m_y, d_y))
    }

    /// A_y, b_y (13) and c_y (43) at κ, written out from the closed-form
    /// inverse of M_y: ÿ_S = (v_S − ẏ_S)/T_1y and
    /// v̈_1 = −(M21 ÿ_S + D22 v̇_1 + K22 v_1)/m22.
    pub fn state_space(&self, kappa: f64) -> Result<HorizontalModel, ModelError> {
        check_kappa(kappa)?;
        Ok(self.horizontal(kappa))
    }

    /// [`state_space`](Self::state_space) without the κ check: the
    /// polynomial continuation outside \[0, 1\], for the design plant's RK4
    /// stages, which may step marginally past the beam's ends between checks.
    pub(crate) fn horizontal(&self, kappa: f64) -> HorizontalModel {
        let p = &self.params;
        let t = p.T_1y;
        let m21 = m12(p, kappa);
        let m22 = m22(p, kappa, self.cage_inertia);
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

    /// The vertical axis, eq. (15): A_x, b_x with state \[x_K, ẋ_K\] and
    /// input v_K \[m/s\] (independent of κ and of the cage term).
    pub fn vertical_state_space(&self) -> (Matrix2<f64>, Vector2<f64>) {
        let t = self.params.T_1x;
        (
            Matrix2::new(0.0, 1.0, 0.0, -1.0 / t),
            Vector2::new(0.0, 1.0 / t),
        )
    }

    /// First bending mode of the velocity-controlled horizontal model A_y:
    /// (natural frequency \[Hz\], damping ratio \[-\]). With the carriage's
    /// position driven through the lag, the beam's mode is that of
    /// m22 s² + D22 s + K22 (the two other eigenvalues are 0 and −1/T_1y).
    pub fn first_mode(&self, kappa: f64) -> Result<(f64, f64), ModelError> {
        check_kappa(kappa)?;
        let p = &self.params;
        let (m, d, k) = (m22(p, kappa, self.cage_inertia), d22(p), k22(p, kappa));
        let omega = (k / m).sqrt();
        Ok((
            omega / (2.0 * std::f64::consts::PI),
            d / (2.0 * (k * m).sqrt()),
        ))
    }
}
