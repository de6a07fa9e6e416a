//! Hard input bounds: the box-constrained Gauss-Newton direction by
//! active-set passes in the N × N system (crate docs, "Bounds").

use nalgebra::SVector;

use super::direction::non_finite_du;
use super::{Direction, StepInfo, TerminalMpc};
use crate::kernels::{add_outer, axpy, col, dot};
use crate::MpcError;

/// Where an input stands in the active set of a pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Side {
    /// Strictly inside its box: Δu_j = −c_jᵀ λ.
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

    /// The minimiser Δu of ½|e + J Δu|² + ½μ|Δu|² subject to
    /// u_min ≤ v + Δu ≤ u_max into `self.du`, by at most
    /// `active_set_passes` passes; `v` must lie in the box.
    ///
    /// Pass k solves (μI + S_F) λ = e + J_A Δu_A for the active set of pass
    /// k − 1 (pass 1: every input free), then classifies every input by its
    /// unconstrained value w_j = −c_jᵀ λ. An unchanged classification
    /// satisfies the KKT conditions: the optimum. Otherwise (budget spent)
    /// Δu = clamp(w) of the last pass: feasible, not optimal.
    #[inline(always)]
    pub(super) fn box_direction(
        &mut self,
        e: &SVector<f64, N>,
        v: &[f64],
        info: &mut StepInfo,
    ) -> Result<Direction<N>, MpcError> {
        let (lo, hi) = self.box_bounds();
        let mut s_free = self.s_ee;
        let mut rhs = *col(e);
        self.bound_state.fill(Side::Free);
        let mut passes = 0;
        let mut converged = false;
        let mut jdu;
        loop {
            self.load_block(&s_free, &rhs, N);
            self.solve_system(N)?;
            passes += 1;
            let mut lam = [0.0; N];
            lam.copy_from_slice(&self.lambda[..N]);
            let pass = self.classify(&lam, v, lo, hi);
            jdu = pass.jdu;
            if !pass.changed {
                converged = true;
                break;
            }
            if passes == self.config.active_set_passes {
                break;
            }
            s_free = pass.s_free;
            rhs = *col(e);
            for (r, a) in rhs.iter_mut().zip(pass.j_active.iter()) {
                *r += a;
            }
        }

        let mut du_sq = 0.0;
        let mut finite = true;
        for &d in &self.du {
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
        for (s, j) in sl_e.iter_mut().zip(jdu.iter()) {
            *s = -j;
        }
        Ok(Direction {
            sl_e,
            slope: -dot(e, &sl_e),
        })
    }

    /// One classification: Δu = clamp(−Jᵀ λ) into `du`, the sides into
    /// `bound_state`, and the next pass's S_F and J_A Δu_A.
    #[inline(always)]
    fn classify(&mut self, lam: &[f64; N], v: &[f64], lo: f64, hi: f64) -> Pass<N> {
        let mut pass = Pass {
            s_free: [[0.0; N]; N],
            j_active: [0.0; N],
            jdu: [0.0; N],
            changed: false,
        };
        let mut j_free = [0.0; N];
        for ((c, side), (du, &vj)) in self
            .jac
            .iter()
            .zip(self.bound_state.iter_mut())
            .zip(self.du.iter_mut().zip(v.iter()))
        {
            let w = -dot(c, lam);
            let (l, h) = (lo - vj, hi - vj);
            let new = if w >= h {
                Side::Upper
            } else if w <= l {
                Side::Lower
            } else {
                Side::Free
            };
            pass.changed |= new != *side;
            *side = new;
            match new {
                Side::Free => {
                    *du = w;
                    add_outer(&mut pass.s_free, c);
                    axpy(&mut j_free, c, w);
                }
                Side::Upper => {
                    *du = h;
                    axpy(&mut pass.j_active, c, h);
                }
                Side::Lower => {
                    *du = l;
                    axpy(&mut pass.j_active, c, l);
                }
            }
        }
        for ((j, f), a) in pass.jdu.iter_mut().zip(j_free).zip(pass.j_active) {
            *j = f + a;
        }
        pass
    }
}

/// The result of one classification.
struct Pass<const N: usize> {
    /// S_F = Σ_{j free} c_j c_jᵀ.
    s_free: [[f64; N]; N],
    /// J_A Δu_A = Σ_{j at a bound} c_j Δu_j.
    j_active: [f64; N],
    /// J Δu.
    jdu: [f64; N],
    /// Some input changed its side.
    changed: bool,
}
