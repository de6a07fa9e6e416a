//! A linearly implicit step for the stiff beams: the Rosenbrock-W method
//! ROS34PW2 (Rang & Angermann 2005: 4 stages, order 3 for any
//! approximation W of the Jacobian, L-stable, stiffly accurate).
//!
//! # Why
//!
//! With N ≥ 5 the highest Ritz mode is overdamped and stiff: the
//! stiffness-proportional damping D = k_d K_el puts a real eigenvalue near
//! −k_d ω_el² (≈ −3.8e4 1/s for `lab_rig`, N = 6), so RK4 needs 48 sub-steps
//! per 3 ms sample for stability alone, while the modes that carry the
//! motion need a few. The beam's equations are linear in (q, q̇) for a given
//! cage and carriage motion, so a linearly implicit method needs no Newton
//! iteration, only the solve of one fixed-size system per stage.
//!
//! # Method
//!
//! In the transformed variables of Hairer & Wanner (IV.7.25), with
//! g = γ h, every stage solves
//!
//! (I/g − J) u_i = f(y_n + Σ_{j<i} a_ij u_j) + Σ_{j<i} (c_ij / h) u_j,
//! y_{n+1} = y_n + Σ m_i u_i.
//!
//! The commands are constant over a sample, so f is autonomous there. J is
//! the Jacobian of the frozen linear parts at the start of the sample: the
//! first-order drives (−1/T_1y, −1/T_1x) and the beam
//! \[\[0, I\], \[−M⁻¹K, −M⁻¹D\]\] at the cage height of the step's start;
//! including the cage-motion coupling, which is linear in (q, q̇) too: with
//! a, b, c, d = φ, φ′, φ″, φ‴ at the cage, the moving cage adds
//! G = 2ẋ_K (m_K a bᵀ + θ_K b cᵀ) to the damping and
//! H = m_K a (ẋ_K² c + ẍ_K b)ᵀ + θ_K b (ẋ_K² d + ẍ_K c)ᵀ to the stiffness
//! (both large in the directions of small modal mass, so they belong in J
//! as much as D and K). The change of κ, ẋ_K, ẍ_K within the sample is left
//! out of J, which a W-method allows without losing its order. The beam
//! block of the solve is
//!
//! S u_v = g (M r_v − g (K + H) r_q), u_q = g (r_q + u_v),
//! S = M + g (D + G) + g² (K + H),
//!
//! with r_v = M⁻¹ × force (the stage's q̈). J is frozen over the sample
//! (its sub-steps share it): once per sample the fixed 6×6 matrices
//! P = g S⁻¹ M and Q = −g² S⁻¹ (K + H) (padded: unused modes have S = I,
//! P = g I, Q = 0), then u_v = P r_v + Q r_q, two matrix-vector products
//! per stage. Nothing is allocated.

use super::{Drive, Mat, StateVec, Vec6, IQ, IQD, IX, IXD, IY, IYD, IYDD, MAX_MODES};
use crate::error::ModelError;

/// Number of stages.
pub(super) const STAGES: usize = 4;

/// ROS34PW2 in the standard form (α_ij, γ_ij, b_i), from Rang &
/// Angermann, BIT 45 (2005) 761-787, Table 3.
const GAMMA: f64 = 4.358_665_215_084_590e-1;
const ALPHA: [[f64; STAGES]; STAGES] = [
    [0.0, 0.0, 0.0, 0.0],
    [8.717_330_430_169_180e-1, 0.0, 0.0, 0.0],
    [
        8.445_706_001_536_942e-1,
        -1.129_906_423_648_418_5e-1,
        0.0,
        0.0,
    ],
    [0.0, 0.0, 1.0, 0.0],
];
const GAMMA_OFF: [[f64; STAGES]; STAGES] = [
    [0.0, 0.0, 0.0, 0.0],
    [-8.717_330_430_169_180e-1, 0.0, 0.0, 0.0],
    [
        -9.033_805_701_304_408e-1,
        5.418_067_238_809_533e-2,
        0.0,
        0.0,
    ],
    [
        2.421_238_070_609_535e-1,
        -1.223_250_583_904_514_7,
        5.452_602_553_351_021e-1,
        0.0,
    ],
];
const B: [f64; STAGES] = [
    2.421_238_070_609_535e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102,
    4.358_665_215_084_590e-1,
];

/// The method's coefficients in the transformed variables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Tableau {
    /// γ (the diagonal of Γ).
    pub(super) gamma: f64,
    /// a = α Γ⁻¹ (strictly lower).
    pub(super) a: [[f64; STAGES]; STAGES],
    /// c = diag(1/γ) − Γ⁻¹ (strictly lower).
    pub(super) c: [[f64; STAGES]; STAGES],
    /// m = bᵀ Γ⁻¹.
    pub(super) m: [f64; STAGES],
}

impl Tableau {
    /// ROS34PW2, transformed.
    #[allow(clippy::needless_range_loop)] // triangular index arithmetic
    pub(super) fn ros34pw2() -> Self {
        // Γ⁻¹ of the lower-triangular Γ by forward substitution.
        let mut g = GAMMA_OFF;
        for (i, row) in g.iter_mut().enumerate() {
            row[i] = GAMMA;
        }
        let mut gi = [[0.0; STAGES]; STAGES];
        for j in 0..STAGES {
            for i in j..STAGES {
                let mut s = if i == j { 1.0 } else { 0.0 };
                for k in j..i {
                    s -= g[i][k] * gi[k][j];
                }
                gi[i][j] = s / g[i][i];
            }
        }
        let mut a = [[0.0; STAGES]; STAGES];
        let mut c = [[0.0; STAGES]; STAGES];
        let mut m = [0.0; STAGES];
        for i in 0..STAGES {
            for j in 0..i {
                a[i][j] = (j..i).map(|k| ALPHA[i][k] * gi[k][j]).sum();
                c[i][j] = -gi[i][j];
            }
            m[i] = (i..STAGES).map(|k| B[k] * gi[k][i]).sum();
        }
        Tableau {
            gamma: GAMMA,
            a,
            c,
            m,
        }
    }
}

/// The solve (I/g − J) u = r of one sample: the beam block as two fixed
/// matrices, u_v = P r_v + Q r_q with P = g S⁻¹ M and Q = −g² S⁻¹ (K + H).
pub(super) struct Solver {
    g: f64,
    p: Mat,
    q: Mat,
    /// 1/(1/g + 1/T) of the first-order lags (carriage, cage).
    lag_y: Option<f64>,
    lag_x: f64,
}

impl Solver {
    /// The solver for the sub-step `h` from the beam at the sample's start:
    /// the padded M, D, K, the linear cage-motion terms (G, H) and the
    /// time constants of the lags.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(
        tab: &Tableau,
        h: f64,
        m: Mat,
        d: &Mat,
        k: Mat,
        (g_cage, h_cage): (Mat, Mat),
        drive: Drive,
        t_1y: f64,
        t_1x: f64,
    ) -> Result<Self, ModelError> {
        let g = tab.gamma * h;
        let k = k + h_cage;
        let s = m + (d + g_cage) * g + k * (g * g);
        let s_inv = s.lu().try_inverse().ok_or(ModelError::Singular(
            "M + g(D + G) + g²(K + H) of the truth plant's implicit step",
        ))?;
        let lag = |t: f64| 1.0 / (1.0 / g + 1.0 / t);
        Ok(Solver {
            g,
            p: s_inv * m * g,
            q: s_inv * k * (-g * g),
            lag_y: match drive {
                Drive::FirstOrder => Some(lag(t_1y)),
                Drive::SecondOrder { .. } => None,
            },
            lag_x: lag(t_1x),
        })
    }

    /// u = (I/g − J)⁻¹ r.
    #[inline]
    pub(super) fn solve(&self, r: &StateVec) -> StateVec {
        let g = self.g;
        let mut u = StateVec::zeros();
        match self.lag_y {
            Some(lag) => {
                u[IYD] = lag * r[IYD];
                u[IYDD] = g * r[IYDD];
            }
            None => {
                u[IYD] = g * r[IYD];
                u[IYDD] = g * r[IYDD];
            }
        }
        u[IY] = g * (r[IY] + u[IYD]);
        u[IXD] = self.lag_x * r[IXD];
        u[IX] = g * (r[IX] + u[IXD]);
        let rq: Vec6 = r.fixed_rows::<MAX_MODES>(IQ).into_owned();
        let rv: Vec6 = r.fixed_rows::<MAX_MODES>(IQD).into_owned();
        let uv = self.p * rv + self.q * rq;
        let uq = (rq + uv) * g;
        u.fixed_rows_mut::<MAX_MODES>(IQ).copy_from(&uq);
        u.fixed_rows_mut::<MAX_MODES>(IQD).copy_from(&uv);
        u
    }
}

/// The linear cage-motion terms (G, H) of the beam's equations at the cage
/// shapes `[a, b, c, d]` (φ, φ′, φ″, φ‴ at x_K) for ẋ_K = `xkd`, ẍ_K =
/// `xkdd`, cage mass `m_k` and rotational inertia `theta_k` (module docs).
pub(super) fn cage_motion(
    [a, b, c, d]: &[Vec6; 4],
    xkd: f64,
    xkdd: f64,
    m_k: f64,
    theta_k: f64,
) -> (Mat, Mat) {
    let g = (a * b.transpose() * m_k + b * c.transpose() * theta_k) * (2.0 * xkd);
    let v2 = xkd * xkd;
    let h =
        a * (c * v2 + b * xkdd).transpose() * m_k + b * (d * v2 + c * xkdd).transpose() * theta_k;
    (g, h)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One step of the transformed scheme on y' = λ y (y₀ = 1, h = 1) with
    /// the Jacobian approximation `j`.
    fn step(lambda: f64, j: f64) -> f64 {
        let t = Tableau::ros34pw2();
        let mut u = [0.0; STAGES];
        for i in 0..STAGES {
            let y: f64 = 1.0 + (0..i).map(|k| t.a[i][k] * u[k]).sum::<f64>();
            let r = lambda * y + (0..i).map(|k| t.c[i][k] * u[k]).sum::<f64>();
            u[i] = r / (1.0 / t.gamma - j);
        }
        1.0 + (0..STAGES).map(|i| t.m[i] * u[i]).sum::<f64>()
    }

    #[test]
    fn local_error_is_fourth_order_for_any_jacobian() {
        // Order 3: the local error e(z) = R(z) − exp(z) scales as z⁴,
        // with the exact Jacobian and with W = 0 or W = 2 f' alike.
        for w in [1.0, 0.0, 2.0] {
            let err = |z: f64| (step(z, w * z) - z.exp()).abs();
            for z in [-0.02, 0.02] {
                let ratio = err(z) / err(z / 2.0);
                assert!(
                    (ratio - 16.0).abs() < 1.0,
                    "W = {w} f': ratio {ratio} at {z}"
                );
            }
        }
    }

    #[test]
    fn stiff_decay_is_damped_out() {
        // L-stable with the exact Jacobian: R(z) → 0 as z → −∞, |R| <= 1 on
        // the negative real axis.
        assert!(step(-1e8, -1e8).abs() < 1e-6);
        for i in 1..=400 {
            let z = -(i as f64) * 0.5;
            assert!(step(z, z).abs() <= 1.0, "|R({z})| > 1");
        }
    }
}
