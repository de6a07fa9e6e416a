//! Hard input bounds: the box-constrained Gauss-Newton direction by
//! active-set passes in the N × N system (crate docs, "Bounds").

#![allow(clippy::needless_range_loop)] // fixed-size index loops over N, as in the kernels

use nalgebra::SVector;

use super::direction::non_finite_du;
use super::{Direction, StepInfo, TerminalMpc};
use crate::kernels::{add_outer, axpy, col, dot};
use crate::MpcError;

/// Where an input stands in the active set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    /// Free: Δu_j moves toward −c_jᵀ λ.
    Free,
    /// Held at u_min: Δu_j = u_min − v_j.
    Lower,
    /// Held at u_max: Δu_j = u_max − v_j.
    Upper,
}

impl<const N: usize> TerminalMpc<N> {
    /// (u_min, u_max), ±∞ where unset.
    #[inline(always)]
    fn box_bounds(&self) -> (f64, f64) {
        (
            self.config.u_min.unwrap_or(f64::NEG_INFINITY),
            self.config.u_max.unwrap_or(f64::INFINITY),
        )
    }

    /// v ← clamp(v, u_min, u_max).
    #[inline(always)]
    pub(super) fn project(&self, v: &mut [f64]) {
        let (lo, hi) = self.box_bounds();
        for vj in v.iter_mut() {
            *vj = vj.max(lo).min(hi);
        }
    }

    avx2_dispatch! {
        /// The minimiser Δu of P(Δu) = ½|e + J Δu|² + ½μ|Δu|² subject to
        /// u_min ≤ v + Δu ≤ u_max into `self.du`, by at most
        /// `active_set_passes` primal active-set passes (bounded-variable
        /// least squares, crate docs "Bounds"); `v` must lie in the box. Out
        /// of line (see `run_portable`), with its own AVX2 copy
        /// (bit-identical, no FMA).
        #[inline(never)]
        pub(super) fn box_direction / box_direction_avx2 => box_direction_portable [] (
            &mut self,
            e: &SVector<f64, N>,
            v: &[f64],
            info: &mut StepInfo,
        ) -> Result<Direction<N>, MpcError>
    }

    #[inline(always)]
    fn box_direction_portable(
        &mut self,
        e: &SVector<f64, N>,
        v: &[f64],
        info: &mut StepInfo,
    ) -> Result<Direction<N>, MpcError> {
        let (lo, hi) = self.box_bounds();
        let tol = self.release_tolerance();
        let e = col(e);
        // Start at Δu = 0; inputs on a bound are held there.
        let mut s_free = [[0.0; N]; N];
        let mut j_active = [0.0; N];
        for ((c, side), (du, &vj)) in self
            .jac
            .iter()
            .zip(self.bound_state.iter_mut())
            .zip(self.du.iter_mut().zip(v.iter()))
        {
            *du = 0.0;
            *side = if vj >= hi {
                Side::Upper
            } else if vj <= lo {
                Side::Lower
            } else {
                add_outer(&mut s_free, c);
                Side::Free
            };
        }
        let mut passes = 0;
        let mut converged = false;
        while passes < self.config.active_set_passes {
            // The optimum over the free inputs: (μI + S_F) λ = e + J_A Δu_A,
            // Δu_F = −J_Fᵀ λ.
            let mut rhs = *e;
            for (r, a) in rhs.iter_mut().zip(j_active.iter()) {
                *r += a;
            }
            self.load_block(&s_free, &rhs, N);
            self.solve_system(N)?;
            passes += 1;
            let mut lam = [0.0; N];
            lam.copy_from_slice(&self.lambda[..N]);
            match self.ratio_test(&lam, v, lo, hi) {
                Some((j, alpha)) => {
                    // Move toward it as far as the box allows and hold the
                    // input that reaches its bound.
                    self.move_free(alpha, lo, hi, v);
                    let (side, bound) = if self.free_value[j] > hi - v[j] {
                        (Side::Upper, hi - v[j])
                    } else {
                        (Side::Lower, lo - v[j])
                    };
                    self.du[j] = bound;
                    self.bound_state[j] = side;
                    let c = self.jac[j];
                    outer_update(&mut s_free, &c, -1.0);
                    axpy(&mut j_active, &c, bound);
                }
                None => {
                    // Feasible: take it; release the held input whose
                    // multiplier has the wrong sign the most, if any.
                    self.move_free(1.0, lo, hi, v);
                    let Some(j) = self.most_violated(&lam, v, lo, hi, tol) else {
                        converged = true;
                        break;
                    };
                    self.bound_state[j] = Side::Free;
                    let c = self.jac[j];
                    outer_update(&mut s_free, &c, 1.0);
                    axpy(&mut j_active, &c, -self.du[j]);
                }
            }
        }

        // J Δu and |Δu| of the result.
        let mut jdu = [0.0; N];
        let mut du_sq = 0.0;
        let mut finite = true;
        for (c, &d) in self.jac.iter().zip(self.du.iter()) {
            axpy(&mut jdu, c, d);
            du_sq += d * d;
            finite &= d.is_finite();
        }
        if !finite {
            return Err(non_finite_du(&self.du));
        }
        info.delta_u_norm = du_sq.sqrt();
        info.penalty_active = false;
        info.bound_passes = passes;
        info.bounds_converged &= converged;
        info.active_bounds = self
            .bound_state
            .iter()
            .filter(|&&s| s != Side::Free)
            .count() as u32;
        let mut sl_e = [0.0; N];
        let mut slope = 0.0;
        for r in 0..N {
            sl_e[r] = -jdu[r];
            slope += e[r] * jdu[r];
        }
        Ok(Direction { sl_e, slope })
    }

    /// Multiplier-sign tolerance on w − bound: 1e-12 · (1 + |u_min| + |u_max|)
    /// over the bounds that are set.
    #[inline(always)]
    fn release_tolerance(&self) -> f64 {
        1e-12
            * (1.0
                + self.config.u_min.map_or(0.0, f64::abs)
                + self.config.u_max.map_or(0.0, f64::abs))
    }

    /// z_j = −c_jᵀ λ for the free inputs into `free_value`, and the first
    /// free input (smallest step α ∈ [0, 1), lowest index on ties) that the
    /// segment Δu → z leaves the box at, or `None` if z is feasible.
    #[inline(always)]
    fn ratio_test(&mut self, lam: &[f64; N], v: &[f64], lo: f64, hi: f64) -> Option<(usize, f64)> {
        let mut alpha = 1.0;
        let mut hit = None;
        for (j, ((c, &side), (z, (&x, &vj)))) in self
            .jac
            .iter()
            .zip(self.bound_state.iter())
            .zip(self.free_value.iter_mut().zip(self.du.iter().zip(v.iter())))
            .enumerate()
        {
            if side != Side::Free {
                continue;
            }
            let w = -dot(c, lam);
            *z = w;
            let (l, h) = (lo - vj, hi - vj);
            let a = if w > h {
                (h - x) / (w - x)
            } else if w < l {
                (l - x) / (w - x)
            } else {
                continue;
            };
            if a < alpha {
                alpha = a;
                hit = Some(j);
            }
        }
        hit.map(|j| (j, alpha.max(0.0)))
    }

    /// Δu_F ← Δu_F + α (z_F − Δu_F), kept in the box against rounding.
    #[inline(always)]
    fn move_free(&mut self, alpha: f64, lo: f64, hi: f64, v: &[f64]) {
        for ((&side, &z), (x, &vj)) in self
            .bound_state
            .iter()
            .zip(self.free_value.iter())
            .zip(self.du.iter_mut().zip(v.iter()))
        {
            if side == Side::Free {
                let moved = if alpha == 1.0 {
                    z
                } else {
                    *x + alpha * (z - *x)
                };
                *x = moved.max(lo - vj).min(hi - vj);
            }
        }
    }

    /// The held input whose KKT condition fails the most (by more than
    /// `tol`): at u_max it needs w_j = −c_jᵀ λ ≥ Δu_j, at u_min w_j ≤ Δu_j
    /// (the gradient of P is μ (Δu_j − w_j)).
    #[inline(always)]
    fn most_violated(
        &self,
        lam: &[f64; N],
        v: &[f64],
        lo: f64,
        hi: f64,
        tol: f64,
    ) -> Option<usize> {
        let mut worst = tol;
        let mut pick = None;
        for (j, ((c, &side), &vj)) in self
            .jac
            .iter()
            .zip(self.bound_state.iter())
            .zip(v.iter())
            .enumerate()
        {
            let viol = match side {
                Side::Free => continue,
                Side::Upper => (hi - vj) + dot(c, lam),
                Side::Lower => -dot(c, lam) - (lo - vj),
            };
            if viol > worst {
                worst = viol;
                pick = Some(j);
            }
        }
        pick
    }
}

/// `S += sign · c cᵀ` (sign = ±1: hold or release an input).
#[inline(always)]
fn outer_update<const N: usize>(s: &mut [[f64; N]; N], c: &SVector<f64, N>, sign: f64) {
    let c = col(c);
    for j in 0..N {
        let cj = sign * c[j];
        for r in 0..N {
            s[j][r] += c[r] * cj;
        }
    }
}
