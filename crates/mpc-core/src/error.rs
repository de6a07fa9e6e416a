//! The error type of the MPC core.

use thiserror::Error;

/// Everything that can go wrong when configuring or running a [`TerminalMpc`](crate::TerminalMpc).
///
/// No function of this crate panics on bad input: every failure is one of
/// these values. Each variant names the offending field or argument.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
#[non_exhaustive]
pub enum MpcError {
    /// A configuration value violates its rule (checked in
    /// [`TerminalMpc::new`](crate::TerminalMpc::new)).
    #[error("invalid MPC configuration: {field} = {value} (must be {rule})")]
    InvalidConfig {
        /// The field of [`MpcConfig`](crate::MpcConfig) (or `horizon`, `n`).
        field: &'static str,
        /// The offending value (integers converted to `f64`).
        value: f64,
        /// The rule it violates.
        rule: &'static str,
    },
    /// Both input bounds are set but `u_min >= u_max`.
    #[error("invalid input bounds: u_min = {u_min} must be < u_max = {u_max}")]
    InvalidBounds {
        /// The lower bound.
        u_min: f64,
        /// The upper bound.
        u_max: f64,
    },
    /// An input slice or the model has the wrong length.
    #[error("{what} has length {got}, expected {expected}")]
    LengthMismatch {
        /// The argument (`u_init`, `v`, `model stages`, ...).
        what: &'static str,
        /// The horizon M of the controller.
        expected: usize,
        /// The length that was given.
        got: usize,
    },
    /// An input, or a value computed from the inputs (e.g. the predicted
    /// terminal state of a model that returned NaN), is NaN or infinite.
    #[error("{what} is not finite (first bad entry at index {index})")]
    NonFinite {
        /// The argument or quantity.
        what: &'static str,
        /// The first non-finite entry.
        index: usize,
    },
    /// A stage index `>= stages` was given to [`LtvModel`](crate::LtvModel).
    #[error("stage index {index} out of range for a model with {stages} stages")]
    StageOutOfRange {
        /// The index given.
        index: usize,
        /// The number of stages M.
        stages: usize,
    },
    /// The Cholesky factorisation of μI + S (eq. 29) failed: the matrix is
    /// not (numerically) positive definite, e.g. μ = 0 and S = J Jᵀ singular
    /// because the terminal state is not reachable in some direction.
    #[error(
        "mu*I + S is not positive definite (eq. 29): pivot {pivot} = {value:e} <= tolerance \
         {tolerance:e}; S = J J^T is singular (terminal state not controllable in M steps?) \
         - use mu > 0"
    )]
    NotPositiveDefinite {
        /// Row of the failing pivot (0-based; `n` is the penalty row).
        pivot: usize,
        /// The pivot value (may be NaN).
        value: f64,
        /// The threshold `d · ε · max diag(μI + S)` it had to exceed.
        tolerance: f64,
    },
}
