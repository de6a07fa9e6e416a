//! Inverse dynamics of the horizontal axis: transfer function (44),
//! feedforward gains by coefficient comparison (45)-(47), and the desired
//! state and input (48)-(53), all at frozen κ.
//!
//! With p(s) = m22 s² + D22 s + K22 (the beam), c₂ = κ²(3 − κ)/2 and
//! M21 = M12 of (5), the transfer function (44) is
//!
//! ```text
//!  Y_K(s)     (m22 − c₂ M21) s² + D22 s + K22
//!  ------  =  -------------------------------- ,
//!  V_S(s)        s (T_1y s + 1) p(s)
//! ```
//!
//! normalised to a monic denominator (a₀ = 0: the carriage integrates).
//! Coefficient comparison of (b₀ + b₁s + b₂s²)(k_V0 + … + k_V4 s⁴) with
//! a₀ + … + a₄s⁴ gives the gains; in closed form k_V0 = 0, k_V1 = 1,
//! k_V2 = T_1y, k_V3 = c₂ δ₃, k_V4 = c₂ δ₄ with δ₃ = M21/K22 and
//! δ₄ = M21 (T_1y − D22/K22)/K22 (a test checks both agree).
//!
//! The desired state solves (49)-(52) for x_d with u = u_d and u̇ = u̇_d.
//! Both of (51) and (52) carry the factor c₂, which vanishes at κ = 0 (the
//! cage at the beam foot does not see the bending); they are solved here in
//! the form divided by c₂, which is exact for κ > 0 and the continuous limit
//! at κ = 0.

use crate::coefficients::{check_kappa, d22, k22, m12, m22, ritz_at_cage};
use crate::error::ModelError;
use crate::matrices::DesignModel;
use nalgebra::{Matrix2, Vector2, Vector4};

/// The transfer function (44): numerator b₀..b₂ and denominator a₀..a₄ in
/// ascending powers of s, normalised so that a₄ = 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TransferFunction {
    pub num: [f64; 3],
    pub den: [f64; 5],
}

impl DesignModel {
    /// The transfer function (44) of the horizontal axis at κ.
    pub fn transfer_function(&self, kappa: f64) -> Result<TransferFunction, ModelError> {
        check_kappa(kappa)?;
        let p = self.params();
        let m = m22(p, kappa, self.cage_inertia());
        let (t, m21, d, k) = (p.T_1y, m12(p, kappa), d22(p), k22(p, kappa));
        let c2 = ritz_at_cage(kappa);
        let tau = 1.0 / t;
        let (al1, al0) = (d / m, k / m);
        let num = [k / (t * m), d / (t * m), (m - c2 * m21) / (t * m)];
        let den = [0.0, tau * al0, al0 + tau * al1, al1 + tau, 1.0];
        Ok(TransferFunction { num, den })
    }

    /// Feedforward gains k_V0..k_V4 by the coefficient comparison (45)-(47):
    /// Σ_j b_j k_V(i−j) = a_i for i = 0..4, solved forward (b₀ = K22/(T_1y m22) > 0
    /// for a valid, non-buckling parameter set).
    pub fn feedforward_gains(&self, kappa: f64) -> Result<[f64; 5], ModelError> {
        Ok(gains_from_tf(&self.transfer_function(kappa)?))
    }

    /// The precomputed desired-state map at κ, see [`DesiredStateMap`].
    pub fn desired_state_map(&self, kappa: f64) -> Result<DesiredStateMap, ModelError> {
        DesiredStateMap::new(self, kappa)
    }

    /// x_d (53) and u_d (48) at frozen κ from y_Kd and its derivatives 1..5.
    pub fn desired_state(&self, kappa: f64, y: &[f64; 6]) -> Result<DesiredState, ModelError> {
        if let Some((i, v)) = y.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(ModelError::InvalidArgument {
                name: DERIV_NAMES[i],
                value: *v,
                reason: "the desired output and its derivatives must be finite",
            });
        }
        Ok(DesiredStateMap::new(self, kappa)?.eval(y))
    }
}

/// The coefficient comparison (47) for a given transfer function.
pub fn gains_from_tf(tf: &TransferFunction) -> [f64; 5] {
    let b = tf.num;
    let mut k = [0.0; 5];
    for i in 0..5 {
        let mut r = tf.den[i];
        for j in 1..=i.min(2) {
            r -= b[j] * k[i - j];
        }
        k[i] = r / b[0];
    }
    k
}

/// The desired state and input of the horizontal axis at frozen κ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredState {
    /// x_d = \[y_Sd, v_1d, ẏ_Sd, v̇_1d\] of eq. (53).
    pub x_d: Vector4<f64>,
    /// u_d of eq. (48) \[m/s\].
    pub u_d: f64,
    /// u̇_d = Σ k_Vi y_Kd^(i+1) \[m/s²\].
    pub u_d_dot: f64,
}

/// Precomputed κ-dependent coefficients for [`DesiredStateMap::eval`]: the
/// gains and the 2×2 system of (51)-(52). Evaluating it allocates nothing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesiredStateMap {
    /// k_V0..k_V4 (45)-(47).
    pub k_v: [f64; 5],
    c2: f64,
    t: f64,
    m21_over_m: f64,
    d_over_m: f64,
    delta3: f64,
    delta4: f64,
    lhs_inv: Matrix2<f64>,
    /// Series coefficients of −M21/q(s), q(s) = (m22 − c₂M21)s² + D22 s + K22.
    series: [f64; 4],
}

impl DesiredStateMap {
    /// Prepares the map of the design model `model` at κ.
    pub fn new(model: &DesignModel, kappa: f64) -> Result<Self, ModelError> {
        let tf = model.transfer_function(kappa)?;
        let k_v = gains_from_tf(&tf);
        let p = model.params();
        let m = m22(p, kappa, model.cage_inertia());
        let (t, m21, d, k) = (p.T_1y, m12(p, kappa), d22(p), k22(p, kappa));
        let c2 = ritz_at_cage(kappa);
        let beta = 1.0 - c2 * m21 / m;
        // Rows: (51)/c₂ and (52)/c₂; columns: v_1, v̇_1.
        let lhs = Matrix2::new(
            -k / m,
            beta / t - d / m,
            -(d / m) * (k / m),
            1.0 / (t * t) - (m21 / m) * c2 / (t * t) - (d / m) * (m21 * c2 / (m * t) + d / m)
                + k / m,
        );
        let lhs_inv = lhs
            .try_inverse()
            .ok_or(ModelError::Singular("desired state (49)-(52)"))?;
        let delta3 = m21 / k;
        let delta4 = m21 * (t - d / k) / k;
        // 1/q(s) = (1/K)[1 − a s + (a² − b) s² + (2ab − a³) s³ + …],
        // a = D22/K22, b = (m22 − c₂ M21)/K22.
        let (a, b) = (d / k, (m - c2 * m21) / k);
        let g = -m21 / k;
        let series = [g, -g * a, g * (a * a - b), g * (2.0 * a * b - a * a * a)];
        Ok(DesiredStateMap {
            k_v,
            c2,
            t,
            m21_over_m: m21 / m,
            d_over_m: d / m,
            delta3,
            delta4,
            lhs_inv,
            series,
        })
    }

    /// u_d (48) from y_Kd^(0..4) (the k_V0 term is zero, kept for generality).
    pub fn input(&self, y: &[f64; 6]) -> f64 {
        let k = &self.k_v;
        k[0] * y[0] + k[1] * y[1] + k[2] * y[2] + k[3] * y[3] + k[4] * y[4]
    }

    /// x_d (53), u_d (48) and u̇_d from y_Kd and its derivatives 1..5
    /// (`y = [y_Kd, ẏ_Kd, ÿ_Kd, y⃛_Kd, y_Kd⁽⁴⁾, y_Kd⁽⁵⁾]`, SI units).
    pub fn eval(&self, y: &[f64; 6]) -> DesiredState {
        let k = &self.k_v;
        let u = self.input(y);
        let u_dot = k[0] * y[1] + k[1] * y[2] + k[2] * y[3] + k[3] * y[4] + k[4] * y[5];
        let (t, c2, mm, dm) = (self.t, self.c2, self.m21_over_m, self.d_over_m);
        // R = (u − ẏ − T ÿ)/c₂, R' = (u̇ − ÿ − T y⃛)/c₂, in closed form.
        let r = self.delta3 * y[3] + self.delta4 * y[4];
        let r_dot = self.delta3 * y[4] + self.delta4 * y[5];
        let w = u - y[1];
        let rhs_a = -r / t + mm * w / t;
        let rhs_b = r_dot / t - r / (t * t) - mm * (u_dot / t - w / (t * t)) + dm * mm * w / t;
        let v = self.lhs_inv * Vector2::new(rhs_a, rhs_b);
        let (v1, v1_dot) = (v[0], v[1]);
        DesiredState {
            x_d: Vector4::new(y[0] - c2 * v1, v1, y[1] - c2 * v1_dot, v1_dot),
            u_d: u,
            u_d_dot: u_dot,
        }
    }
}

impl DesiredStateMap {
    /// The desired state from the same truncated series as the feedforward
    /// gains (beyond the paper): the design model's exact inverse at frozen κ
    /// gives V_1/Y_Kd = −M21 s²/q(s) and Y_S/Y_Kd = 1 − c₂ V_1/Y_Kd, with
    /// q(s) = (m22 − c₂M21)s² + D22 s + K22; expanded at s = 0,
    /// v_1d = Σ_j g_j y_Kd^(j+2), j = 0..3 (needs y_Kd up to the 5th
    /// derivative), v̇_1d = Σ_j g_j y_Kd^(j+3), j = 0..2, y_Sd = y_Kd − c₂ v_1d,
    /// ẏ_Sd = ẏ_Kd − c₂ v̇_1d. Consistent with u_d (48), which is the same
    /// expansion of s(T_1y s + 1) Y_S/Y_Kd: unlike the algebraic solution of
    /// (49)-(52) it does not force the error of the truncated u_d into the
    /// state, which matters where the higher derivatives dominate (the start
    /// and end of a move). u_d and u̇_d are as in [`eval`](Self::eval).
    pub fn eval_series(&self, y: &[f64; 6]) -> DesiredState {
        let k = &self.k_v;
        let g = &self.series;
        let u = self.input(y);
        let u_dot = k[0] * y[1] + k[1] * y[2] + k[2] * y[3] + k[3] * y[4] + k[4] * y[5];
        let v1 = g[0] * y[2] + g[1] * y[3] + g[2] * y[4] + g[3] * y[5];
        let v1_dot = g[0] * y[3] + g[1] * y[4] + g[2] * y[5];
        let c2 = self.c2;
        DesiredState {
            x_d: Vector4::new(y[0] - c2 * v1, v1, y[1] - c2 * v1_dot, v1_dot),
            u_d: u,
            u_d_dot: u_dot,
        }
    }
}

const DERIV_NAMES: [&str; 6] = ["y_Kd", "y_Kd'", "y_Kd''", "y_Kd'''", "y_Kd^(4)", "y_Kd^(5)"];
