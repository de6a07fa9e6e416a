//! LQR with preview for the horizontal axis: the discrete design model at
//! the measured κ, the deviation e = x − x_r from the reference state and
//! the input deviation δu = v_S − u_d, with the cost
//!
//! J = Σ_{i<M} (e_i' Q e_i + r δu_i²) + e_M' P e_M,
//!
//! P the infinite-horizon Riccati solution (so the gain is the stationary
//! LQR gain K = (r + b'Pb)⁻¹ b'PA) and the preview the exact affine term of
//! the finite window: with w_i = A x_r,i + b u_d,i − x_r,i+1 (what the
//! reference does not explain through the discrete model),
//!
//! z_i = P w_i + s_{i+1},  s_i = (A − bK)' z_i,  s_M = 0,
//! δu_0 = −K e_0 − (r + b'Pb)⁻¹ b' z_0.
//!
//! # Memory
//! [`LqrPreview::new`] solves the discrete algebraic Riccati equation on a
//! uniform κ grid (structured doubling) and allocates the grid and the
//! horizon's reference buffer; [`LqrPreview::input`] and
//! [`LqrPreview::recompute`] allocate nothing.

use crate::error::ControlError;
use crate::reference::discrete_model;
use crate::settings::{ControllerConfig, LqrTuning};
use nalgebra::{Matrix4, Vector4};
use rf_model::Params;

/// The κ-scheduled LQR with preview of one controller.
#[derive(Debug, Clone)]
pub struct LqrPreview {
    tuning: LqrTuning,
    /// P at κ_g = g / (points − 1).
    p: Vec<Matrix4<f64>>,
    /// The reference state x_r over the horizon (M + 1 values).
    x_r: Vec<Vector4<f64>>,
}

/// The stabilising solution P of P = A'PA − A'Pb (r + b'Pb)⁻¹ b'PA + Q by the
/// structured doubling algorithm (quadratic convergence).
pub fn solve_dare(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    q: &Matrix4<f64>,
    r: f64,
) -> Result<Matrix4<f64>, ControlError> {
    let mut ak = *a;
    let mut gk = b * b.transpose() / r;
    let mut hk = *q;
    for _ in 0..100 {
        let w =
            (Matrix4::identity() + gk * hk)
                .try_inverse()
                .ok_or(ControlError::InvalidConfig {
                    field: "lqr",
                    value: f64::NAN,
                    rule: "weights with a stabilising Riccati solution (singular doubling step)",
                })?;
        let a_next = ak * w * ak;
        let g_next = gk + ak * w * gk * ak.transpose();
        let h_next = hk + ak.transpose() * hk * w * ak;
        let change = (h_next - hk).norm();
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if !hk.iter().all(|v| v.is_finite()) {
            break;
        }
        if change <= 1e-13 * hk.norm() {
            return Ok((hk + hk.transpose()) * 0.5);
        }
    }
    Err(ControlError::InvalidConfig {
        field: "lqr",
        value: f64::NAN,
        rule: "weights with a stabilising Riccati solution (doubling did not converge)",
    })
}

impl LqrPreview {
    /// Solves the Riccati equation on the κ grid of `cfg.lqr` for the
    /// design parameters `p`.
    pub fn new(p: &Params, cfg: &ControllerConfig) -> Result<Self, ControlError> {
        cfg.lqr.validate()?;
        let mut l = LqrPreview {
            tuning: cfg.lqr,
            p: vec![Matrix4::zeros(); cfg.lqr.kappa_points],
            x_r: vec![Vector4::zeros(); cfg.horizon + 1],
        };
        l.recompute(p, cfg)?;
        Ok(l)
    }

    /// Recomputes the grid for new parameters (between moves). Allocates nothing.
    pub fn recompute(&mut self, p: &Params, cfg: &ControllerConfig) -> Result<(), ControlError> {
        let q = self.weight();
        let n = self.p.len();
        for g in 0..n {
            let kappa = g as f64 / (n - 1) as f64;
            let (a, b) = discrete_model(p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia)?;
            self.p[g] = solve_dare(&a, &b, &q, self.tuning.r)?;
        }
        Ok(())
    }

    /// Q = diag(q_y_S, q_v_1, q_y_S_dot, q_v_1_dot).
    pub fn weight(&self) -> Matrix4<f64> {
        let t = &self.tuning;
        Matrix4::from_diagonal(&Vector4::new(t.q_y_S, t.q_v_1, t.q_y_S_dot, t.q_v_1_dot))
    }

    /// The Riccati solution at κ, interpolated linearly on the grid.
    pub fn riccati(&self, kappa: f64) -> Matrix4<f64> {
        let n = self.p.len();
        let s = kappa.clamp(0.0, 1.0) * (n - 1) as f64;
        let g = (s.floor() as usize).min(n - 2);
        let f = s - g as f64;
        self.p[g] * (1.0 - f) + self.p[g + 1] * f
    }

    /// The reference state buffer x_r,0 … x_r,M, filled by the caller.
    pub fn reference_mut(&mut self) -> &mut [Vector4<f64>] {
        &mut self.x_r
    }

    /// The command v_S for the state `x` with the discrete model (a, b) at
    /// the measured `kappa`, the feedforward `u_d` (M values) and the
    /// reference state in [`Self::reference_mut`]. Allocates nothing.
    pub fn input(
        &self,
        kappa: f64,
        a: &Matrix4<f64>,
        b: &Vector4<f64>,
        x: &Vector4<f64>,
        u_d: &[f64],
    ) -> f64 {
        let p = self.riccati(kappa);
        let pb = p * b;
        let g = self.tuning.r + b.dot(&pb);
        let k = (a.transpose() * pb) / g;
        let a_cl = a - b * k.transpose();
        let m = u_d.len();
        let mut s = Vector4::zeros();
        let mut z = Vector4::zeros();
        for i in (0..m).rev() {
            let w = a * self.x_r[i] + b * u_d[i] - self.x_r[i + 1];
            z = p * w + s;
            s = a_cl.transpose() * z;
        }
        let e = x - self.x_r[0];
        u_d[0] - k.dot(&e) - b.dot(&z) / g
    }
}
