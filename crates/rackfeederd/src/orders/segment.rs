//! One planned transport order as the cycle drives it, and its planning
//! (off the real-time thread).

use rf_control::shaping::shape_trajectory;
use rf_control::{ControllerConfig, LoopUpdate, SimConfig, SimResult};
use rf_model::Params;
use rf_traj::{plan_moves, Dwell, Limits, Trajectory};

/// A planned order: the reference of its move plus the dwell after it,
/// computed for the design parameters with its payload. Built on the
/// control thread, handed to the cycle through a ring, handed back (holding
/// the reference it replaced) to be dropped off the real-time thread.
#[derive(Debug)]
pub struct Segment {
    /// The daemon's sequence number of this plan (> 0).
    pub seq: u64,
    /// The plan this one starts from: the sequence number of the order whose
    /// target is this move's start, 0 for the position the daemon holds
    /// (home, or where a controlled stop left it).
    pub after: u64,
    /// The reference (u_d, x_d, κ, the planned models) along the move and
    /// the dwell, and the design parameters with the payload in m_K (and
    /// the modal observer's models for them).
    pub update: LoopUpdate,
    /// The payload \[kg\] (the sim backend's plant takes it too).
    pub payload_kg: f64,
    /// The start and the target \[y_K, x_K\] \[m\].
    pub from: [f64; 2],
    pub to: [f64; 2],
    /// The sample at which the move arrives (the dwell follows).
    pub arrival: usize,
    /// Samples of the segment (move and dwell).
    pub samples: usize,
    /// Wall time it took to plan \[ns\].
    pub plan_ns: u64,
}

/// What an order asks for (validated by the order book).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveRequest {
    pub from: [f64; 2],
    pub to: [f64; 2],
    pub payload_kg: f64,
    pub limits: Limits,
    pub dwell_s: f64,
}

/// Plans the synchronous two-axis C4 move of `req` (rf-traj's planner) with
/// the dwell after it, shaped if `cfg.shaper` asks (on the first mode of the
/// design model with the payload; the shaper's added time is part of the
/// move, so of `arrival` and `samples`), and the control loop's update for
/// it with the design parameters `base` plus the payload (`delay_steps` as
/// the observer's). Allocates; never call it on the real-time thread.
pub fn plan(
    seq: u64,
    after: u64,
    req: &MoveRequest,
    base: &Params,
    cfg: &ControllerConfig,
    delay_steps: usize,
) -> Result<Box<Segment>, String> {
    let t0 = crate::rt::now_ns();
    let (traj, params) = planned(
        req.from,
        req.to,
        &req.limits,
        req.dwell_s,
        base,
        req.payload_kg,
        cfg,
    )?;
    let update = LoopUpdate::new(&traj, params, cfg, delay_steps).map_err(|e| e.to_string())?;
    let samples = traj.len();
    let arrival = arrival_sample(&traj, cfg.ts);
    Ok(Box::new(Segment {
        seq,
        after,
        update,
        payload_kg: req.payload_kg,
        from: req.from,
        to: req.to,
        arrival,
        samples,
        plan_ns: crate::rt::now_ns().saturating_sub(t0),
    }))
}

/// The move `from` → `to` with `limits` and `dwell_s` after it, shaped as
/// `cfg` asks for the design parameters `base` with `payload_kg` added to
/// m_K, and those parameters.
fn planned(
    from: [f64; 2],
    to: [f64; 2],
    limits: &Limits,
    dwell_s: f64,
    base: &Params,
    payload_kg: f64,
    cfg: &ControllerConfig,
) -> Result<(Trajectory, Params), String> {
    let traj = plan_moves(&[from, to], limits, Dwell::Each(vec![0.0, dwell_s]), cfg.ts)
        .map_err(|e| e.to_string())?;
    let params = base
        .with("m_K", base.m_K + payload_kg)
        .map_err(|e| format!("payload_kg: {e}"))?;
    let traj = shape_trajectory(&traj, &params, cfg)
        .map_err(|e| e.to_string())?
        .into_owned();
    Ok((traj, params))
}

/// The sample at which the first move of `traj` arrives (the last sample if
/// it has none).
fn arrival_sample(traj: &Trajectory, ts: f64) -> usize {
    let t_end = traj.moves().first().map_or(0.0, |m| m.t_end);
    ((t_end / ts - 1e-9).ceil().max(0.0) as usize).min(traj.len() - 1)
}

/// An order's move from rest in the closed-loop simulation
/// (`rf_control::simulate` on the plant and sensors of `sim`): planned (and
/// shaped) as the daemon plans it (`p`'s order limits, `dwell_s` after it),
/// the design parameters with `payload_kg` added to m_K for the controller
/// and the plant. The reference the daemon's orders are measured against; returns
/// the run and the arrival sample. Allocates.
pub fn simulate_from_rest(
    p: &crate::config::Prepared,
    sim: &SimConfig,
    from: [f64; 2],
    to: [f64; 2],
    payload_kg: f64,
    dwell_s: f64,
) -> Result<(SimResult, usize), String> {
    let limits = p.order_limits();
    let (traj, params) = planned(from, to, &limits, dwell_s, &p.params, payload_kg, &p.ctrl)?;
    let r = rf_control::simulate(&traj, &params, &p.ctrl, sim).map_err(|e| e.to_string())?;
    Ok((r, arrival_sample(&traj, p.ctrl.ts)))
}
