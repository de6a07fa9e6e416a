//! The Gauss-Newton direction of (27)-(30), with the penalty row (40), (41)
//! while some input violates a bound: form μI + S, factor, λ, Δu = −Jᵀ λ.

#![allow(clippy::needless_range_loop)] // fixed-size index loops over N, as in the kernels

use super::{Direction, Iterate, Penalty, StepInfo, TerminalMpc};
use crate::cholesky::factor_solve;
use crate::kernels::{col, dot, vector};
use crate::MpcError;

impl<const N: usize> TerminalMpc<N> {
    /// Δu of (30) into `self.du` and its [`Direction`]: the penalty row,
    /// then μI + S, its factor and λ (29), then S λ, the slope and Δu.
    #[inline(always)]
    pub(super) fn penalty_direction(
        &mut self,
        it: &Iterate<N>,
        v: &[f64],
        pen: Penalty,
        info: &mut StepInfo,
    ) -> Result<Direction<N>, MpcError> {
        let use_z = self.penalty_row(v, pen, it.z);
        let d = if use_z { N + 1 } else { N };
        self.form_system(&it.e, it.z, use_z);
        self.solve_system(d)?;
        self.min_norm_step(it, use_z, info)
    }

    /// The penalty row (40), (41) ∂z/∂u and its blocks J ∂z/∂uᵀ, |∂z/∂u|²:
    /// only when some input violates a bound (inside the bounds z = 0 and
    /// ∂z/∂u = 0, the row would be zero). Returns whether the row is used.
    #[inline(always)]
    fn penalty_row(&mut self, v: &[f64], pen: Penalty, z: f64) -> bool {
        let use_z = pen.on && z > 0.0;
        self.s_ez = [0.0; N];
        self.s_zz = 0.0;
        if use_z {
            let mut s_ez = [0.0; N];
            let mut s_zz = 0.0;
            for ((g, &u), c) in self.grad_z.iter_mut().zip(v.iter()).zip(self.jac.iter()) {
                let gj = pen.dh(u);
                *g = gj;
                if gj != 0.0 {
                    let c = col(c);
                    for r in 0..N {
                        s_ez[r] += c[r] * gj;
                    }
                    s_zz += gj * gj;
                }
            }
            self.s_ez = s_ez;
            self.s_zz = s_zz;
        }
        use_z
    }

    /// μI + S (lower triangle, row-major d × d) into `chol` and r = [e; z]
    /// into `lambda`.
    #[inline(always)]
    fn form_system(&mut self, e: &nalgebra::SVector<f64, N>, z: f64, use_z: bool) {
        let d = if use_z { N + 1 } else { N };
        let mu = self.config.mu;
        let s = self.s_ee;
        self.load_block(&s, col(e), d);
        if use_z {
            for c in 0..N {
                self.chol[N * d + c] = self.s_ez[c];
            }
            self.chol[N * d + N] = self.s_zz + mu;
            self.lambda[N] = z;
        }
    }

    /// The leading N × N block μI + `s` of the row-major d × d system in
    /// `chol` (lower triangle) and the first N entries `r` of its right-hand
    /// side in `lambda`.
    #[inline(always)]
    pub(super) fn load_block(&mut self, s: &[[f64; N]; N], r: &[f64; N], d: usize) {
        let mu = self.config.mu;
        for i in 0..N {
            for c in 0..=i {
                self.chol[i * d + c] = s[c][i];
            }
            self.chol[i * d + i] += mu;
            self.lambda[i] = r[i];
        }
    }

    /// λ = (μI + S)⁻¹ r (29) by Cholesky, in place (`chol`, `lambda`).
    #[inline(always)]
    pub(super) fn solve_system(&mut self, d: usize) -> Result<(), MpcError> {
        self.rows = d;
        factor_solve(&mut self.chol, d, &mut self.lambda).map_err(|f| {
            MpcError::NotPositiveDefinite {
                pivot: f.pivot,
                value: f.value,
                tolerance: f.tolerance,
            }
        })
    }

    /// From λ: S λ (without μ), so J Δu = −(S λ)_e and the slope
    /// ∇Jᵀ Δu = −rᵀ S λ; Δu = −Jᵀ λ (30) (extended by the penalty row);
    /// |Δu|² = λᵀ S λ (no O(M) reduction chain).
    #[inline(always)]
    fn min_norm_step(
        &mut self,
        it: &Iterate<N>,
        use_z: bool,
        info: &mut StepInfo,
    ) -> Result<Direction<N>, MpcError> {
        let mut lam_e = [0.0; N];
        lam_e.copy_from_slice(&self.lambda[..N]);
        let lam_z = if use_z { self.lambda[N] } else { 0.0 };

        let mut sl_e = [0.0; N];
        for r in 0..N {
            let mut t = 0.0;
            for c in 0..N {
                t += self.s_ee[c][r] * lam_e[c];
            }
            sl_e[r] = t + self.s_ez[r] * lam_z;
        }
        let mut sl_z = self.s_zz * lam_z;
        for c in 0..N {
            sl_z += self.s_ez[c] * lam_e[c];
        }
        let slope = -(dot(&it.e, &sl_e) + it.z * sl_z);

        let mut finite = true;
        for ((dj, c), &g) in self
            .du
            .iter_mut()
            .zip(self.jac.iter())
            .zip(self.grad_z.iter())
        {
            let mut t = dot(c, &lam_e);
            if use_z {
                t += g * lam_z;
            }
            *dj = -t;
            finite &= t.is_finite();
        }
        if !finite {
            return Err(non_finite_du(&self.du));
        }
        let du_sq = dot(&vector(lam_e), &sl_e) + lam_z * sl_z;
        info.delta_u_norm = du_sq.max(0.0).sqrt();
        info.penalty_active = use_z;
        Ok(Direction { sl_e, slope })
    }
}

/// The error of a non-finite Δu, naming its first bad entry.
pub(super) fn non_finite_du(du: &[f64]) -> MpcError {
    MpcError::NonFinite {
        what: "delta_u",
        index: du.iter().position(|d| !d.is_finite()).unwrap_or(0),
    }
}
