//! Ready-made scenarios.

use crate::{Dwell, Limits, Plan, TrajError, Trajectory};

/// The lab rig's beam length `l`, m.
pub const LAB_BEAM_LENGTH: f64 = 1.8;

/// The dwell of the paper scenario before, between and after the moves, s.
pub const PAPER_DWELL: f64 = 1.0;

/// The waypoints `[y_K, x_K]` of the paper scenario (Fig. 4) for beam length
/// `l`: y_K 0 → 1.5 → 0 → 1.5 → 0 m, x_K 0.25 l → 0.85 l → 0.25 l → 0.85 l → 0.25 l.
pub fn paper_waypoints(l: f64) -> Result<[[f64; 2]; 5], TrajError> {
    there_and_back_twice(l, 1.5, 0.25, 0.85)
}

/// `[0, lo·l] → [y_far, hi·l] → [0, lo·l] → [y_far, hi·l] → [0, lo·l]`.
fn there_and_back_twice(l: f64, y_far: f64, lo: f64, hi: f64) -> Result<[[f64; 2]; 5], TrajError> {
    if !(l.is_finite() && l > 0.0) {
        return Err(TrajError::InvalidBeamLength(l));
    }
    let (lo, hi) = (lo * l, hi * l);
    Ok([[0.0, lo], [y_far, hi], [0.0, lo], [y_far, hi], [0.0, lo]])
}

/// Synchronous moves through `waypoints` under `limits` with the same
/// `dwell` \[s\] before, between and after the moves.
fn synchronous(waypoints: [[f64; 2]; 5], limits: &Limits, dwell: f64) -> Result<Plan, TrajError> {
    Plan::new(&waypoints, limits, &Dwell::Uniform(dwell))
}

/// A plan sampled at `ts`, `ts` checked first.
fn sampled(
    plan: impl FnOnce() -> Result<Plan, TrajError>,
    ts: f64,
) -> Result<Trajectory, TrajError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(TrajError::InvalidTs(ts));
    }
    plan()?.sample(ts)
}

/// The analytic plan of the paper scenario: [`paper_waypoints`],
/// [`Limits::PAPER`], synchronous moves, [`PAPER_DWELL`] before, between
/// and after the moves.
pub fn paper_plan(l: f64) -> Result<Plan, TrajError> {
    synchronous(paper_waypoints(l)?, &Limits::PAPER, PAPER_DWELL)
}

/// [`paper_plan`] sampled at `ts`.
pub fn paper_scenario(l: f64, ts: f64) -> Result<Trajectory, TrajError> {
    sampled(|| paper_plan(l), ts)
}

/// The dwell of the industrial scenario before, between and after the moves, s
/// (two periods of a 1 Hz first mode).
pub const INDUSTRIAL_DWELL: f64 = 2.0;

/// The waypoints `[y_K, x_K]` of the industrial scenario for mast length `l`:
/// the paper scenario's pattern on an aisle scale, y_K 0 → 15 → 0 → 15 → 0 m,
/// x_K 0.25 l → 0.45 l → 0.25 l → 0.45 l → 0.25 l (for l = 30 m the two axes'
/// move times under [`Limits::INDUSTRIAL`] are within a second of each other).
pub fn industrial_waypoints(l: f64) -> Result<[[f64; 2]; 5], TrajError> {
    there_and_back_twice(l, 15.0, 0.25, 0.45)
}

/// The analytic plan of the industrial scenario: [`industrial_waypoints`],
/// [`Limits::INDUSTRIAL`], synchronous moves, [`INDUSTRIAL_DWELL`] before,
/// between and after the moves.
pub fn industrial_plan(l: f64) -> Result<Plan, TrajError> {
    synchronous(
        industrial_waypoints(l)?,
        &Limits::INDUSTRIAL,
        INDUSTRIAL_DWELL,
    )
}

/// [`industrial_plan`] sampled at `ts`.
pub fn industrial_scenario(l: f64, ts: f64) -> Result<Trajectory, TrajError> {
    sampled(|| industrial_plan(l), ts)
}
