//! Diagnostics of one step.

use nalgebra::SVector;

use super::norm_sq;

/// Diagnostics of one [`TerminalMpc::step`](crate::TerminalMpc::step) (a plain `Copy` value).
///
/// "Cost" is J_MPC = ½|e|² of (22), or ½(|e|² + z²) with the input penalty
/// (40)-(41) configured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Cost at the initial input vector (`u_init`; with
    /// [`BoundTreatment::ActiveSet`](crate::BoundTreatment) `u_init`
    /// projected onto the bounds).
    pub cost_before: f64,
    /// Cost at the returned input vector `v`. For [`Structure::Linear`](crate::Structure) and
    /// [`Structure::TimeInvariant`](crate::Structure) models the terminal error is updated as
    /// `e + η J Δu` (exact for linear models, up to rounding) instead of a
    /// new forward prediction.
    pub cost_after: f64,
    /// Step width η of the last iteration (0 if its line search left the
    /// input unchanged).
    pub eta: f64,
    /// Armijo cost evaluations, summed over the iterations (0 without
    /// Armijo; at most `iterations · max_trials`).
    pub trials: u32,
    /// Gauss-Newton iterations performed (fewer than configured only when a
    /// line search left the input unchanged, after which nothing would change).
    pub iterations: u32,
    /// |[e; z]| at `v` (|e| without bounds).
    pub residual_norm: f64,
    /// |e| = |φ_M(x_0, v) − x_d| at `v` (21).
    pub terminal_error_norm: f64,
    /// z(v) of (41) (0 without bounds or with hard bounds).
    pub penalty: f64,
    /// |Δu| of (30) in the last iteration (before scaling by η); for the
    /// penalty treatment computed as (λᵀ S λ)^½.
    pub delta_u_norm: f64,
    /// `true` if the last iteration used the penalty row (S of size (N+1)×(N+1)).
    pub penalty_active: bool,
    /// `true` if in some iteration no Armijo trial met the sufficient-decrease
    /// condition (the smallest trial was then taken if it decreased the cost,
    /// else the input was left unchanged).
    pub line_search_failed: bool,
    /// Active-set passes (N × N solves) of the last iteration (0 unless
    /// bounds are set with [`BoundTreatment::ActiveSet`](crate::BoundTreatment)).
    pub bound_passes: u32,
    /// Inputs held at a bound by the direction of the last iteration
    /// (active set only).
    pub active_bounds: u32,
    /// `false` if in some iteration the active set did not settle within
    /// `active_set_passes` (the direction is then feasible but not the exact
    /// optimum of the linearised box problem). `true` without hard bounds.
    pub bounds_converged: bool,
}

impl StepInfo {
    /// Diagnostics before the first iteration, at cost `cost` and penalty `z`.
    #[inline(always)]
    pub(super) fn at(cost: f64, z: f64) -> Self {
        Self {
            cost_before: cost,
            cost_after: cost,
            eta: 0.0,
            trials: 0,
            iterations: 0,
            residual_norm: 0.0,
            terminal_error_norm: 0.0,
            penalty: z,
            delta_u_norm: 0.0,
            penalty_active: false,
            line_search_failed: false,
            bound_passes: 0,
            active_bounds: 0,
            bounds_converged: true,
        }
    }

    /// Records the final iterate (terminal error `e`, penalty `z`, cost).
    #[inline(always)]
    pub(super) fn finish<const N: usize>(&mut self, e: &SVector<f64, N>, z: f64, cost: f64) {
        let en = norm_sq(e);
        self.cost_after = cost;
        self.terminal_error_norm = en.sqrt();
        self.residual_norm = (en + z * z).sqrt();
        self.penalty = z;
    }
}
