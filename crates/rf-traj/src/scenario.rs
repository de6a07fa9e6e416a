//! Ready-made scenarios.

use crate::{Dwell, Limits, Plan, TrajError, Trajectory};

/// The lab rig's beam length `l`, m.
pub const LAB_BEAM_LENGTH: f64 = 1.8;

/// The dwell of the paper scenario before, between and after the moves, s.
pub const PAPER_DWELL: f64 = 1.0;

/// The waypoints `[y_K, x_K]` of the paper scenario (Fig. 4) for beam length
/// `l`: y_K 0 → 1.5 → 0 → 1.5 → 0 m, x_K 0.25 l → 0.85 l → 0.25 l → 0.85 l → 0.25 l.
pub fn paper_waypoints(l: f64) -> Result<[[f64; 2]; 5], TrajError> {
    if !(l.is_finite() && l > 0.0) {
        return Err(TrajError::InvalidBeamLength(l));
    }
    let (lo, hi) = (0.25 * l, 0.85 * l);
    Ok([[0.0, lo], [1.5, hi], [0.0, lo], [1.5, hi], [0.0, lo]])
}

/// The analytic plan of the paper scenario: [`paper_waypoints`],
/// [`Limits::PAPER`], synchronous moves, [`PAPER_DWELL`] before, between
/// and after the moves.
pub fn paper_plan(l: f64) -> Result<Plan, TrajError> {
    Plan::new(
        &paper_waypoints(l)?,
        &Limits::PAPER,
        &Dwell::Uniform(PAPER_DWELL),
    )
}

/// [`paper_plan`] sampled at `ts`.
pub fn paper_scenario(l: f64, ts: f64) -> Result<Trajectory, TrajError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(TrajError::InvalidTs(ts));
    }
    paper_plan(l)?.sample(ts)
}
