//! Step width (fixed η or Armijo backtracking on J_MPC (22)) and the update
//! v ← v + η Δu (31).

#![allow(clippy::needless_range_loop)] // fixed-size index loops over N, as in the kernels

use super::{cost, Direction, Iterate, Penalty, Problem, StepInfo, TerminalMpc};
use crate::kernels::{col, vector};
use crate::{MpcError, PredictionModel};

impl<const N: usize> TerminalMpc<N> {
    /// The step width η for the direction in `self.du` and the iterate at
    /// v + η Δu, or `None` if the line search leaves v unchanged (no trial
    /// decreased the cost; nothing further can change).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn line_search<P: PredictionModel<N> + ?Sized>(
        &mut self,
        pb: &Problem<'_, P, N>,
        v: &[f64],
        it: &Iterate<N>,
        dir: &Direction<N>,
        linear: bool,
        pen: Penalty,
        info: &mut StepInfo,
    ) -> Result<Option<(f64, Iterate<N>)>, MpcError> {
        let mut eta = self.config.eta;
        let Some(arm) = self.config.armijo else {
            let next = self.trial(pb, v, eta, it, dir, linear, pen);
            if !next.cost.is_finite() {
                return Err(MpcError::NonFinite {
                    what: "cost after the step",
                    index: 0,
                });
            }
            return Ok(Some((eta, next)));
        };
        let mut k = 0;
        loop {
            k += 1;
            info.trials += 1;
            let next = self.trial(pb, v, eta, it, dir, linear, pen);
            if next.cost <= it.cost + arm.c1 * eta * dir.slope {
                return Ok(Some((eta, next)));
            }
            // The last trial (smallest η) is kept for the fallback.
            if k == arm.max_trials {
                info.line_search_failed = true;
                // (NaN counts as no decrease.)
                if next.cost.is_nan() || next.cost >= it.cost {
                    info.eta = 0.0;
                    return Ok(None);
                }
                return Ok(Some((eta, next)));
            }
            eta *= arm.rho;
        }
    }

    /// Terminal error, penalty and cost at `v + η Δu`: for linear models
    /// e − η (S λ)_e (= e + η J Δu), else a forward prediction.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn trial<P: PredictionModel<N> + ?Sized>(
        &mut self,
        pb: &Problem<'_, P, N>,
        v: &[f64],
        eta: f64,
        it: &Iterate<N>,
        dir: &Direction<N>,
        linear: bool,
        pen: Penalty,
    ) -> Iterate<N> {
        let (e, z) = if linear {
            let e = col(&it.e);
            let mut y = [0.0; N];
            for r in 0..N {
                y[r] = e[r] - eta * dir.sl_e[r];
            }
            let mut z = 0.0;
            if pen.on {
                for (&vj, &dj) in v.iter().zip(self.du.iter()) {
                    z += pen.h(vj + eta * dj);
                }
            }
            (vector(y), z)
        } else {
            let (x_m, z) = self.forward_nonlinear(pb.model, pb.x0, v, eta, true, pen);
            (x_m - pb.x_d, z)
        };
        Iterate {
            e,
            z,
            cost: cost(&e, z),
        }
    }

    /// Accept: v ← v + η Δu (31), with the same expression as the trial
    /// (hard bounds: clamped to the box against rounding); the trial's
    /// trajectory becomes the current one.
    #[inline(always)]
    pub(super) fn apply(&mut self, v: &mut [f64], eta: f64, linear: bool, hard: bool) {
        for (vj, &dj) in v.iter_mut().zip(self.du.iter()) {
            *vj += eta * dj;
        }
        if hard {
            self.project(v);
        }
        if !linear {
            std::mem::swap(&mut self.traj, &mut self.traj_cand);
        }
    }
}
