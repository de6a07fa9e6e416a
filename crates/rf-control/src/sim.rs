//! Closed-loop simulation: the controller against a simulated plant, one
//! call per run, no per-sample callbacks.
//!
//! Per sample k: payload change if due → read the plant's true state →
//! sensor chain (Gaussian noise, quantisation, delay of `delay_steps`
//! samples) → control cycle (after the switch-on time) → hold both commands
//! over t_s while the plant integrates (RK4 sub-steps). The plant side is
//! [`SimIo`], which the daemon's sim backend runs too.

use crate::control_loop::{ControlLoop, CycleTimes};
use crate::error::ControlError;
use crate::metrics::{self, Metrics, MoveMetrics};
use crate::settings::{ControllerConfig, SimConfig};
use crate::shaping::shape_trajectory;
use crate::sim_io::{PayloadSchedule, SimIo, SimModel};
use rf_model::plant::Plant;
use rf_model::Params;
use rf_traj::Trajectory;

/// Recorded signals of a run (one entry per sample) and its metrics.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Default)]
pub struct SimResult {
    pub t: Vec<f64>,
    pub y_K: Vec<f64>,
    pub y_Kd: Vec<f64>,
    pub x_K: Vec<f64>,
    pub x_Kd: Vec<f64>,
    pub y_S: Vec<f64>,
    pub v_1: Vec<f64>,
    pub v_1d: Vec<f64>,
    pub y_K_dot: Vec<f64>,
    pub x_K_dot: Vec<f64>,
    pub u_y: Vec<f64>,
    pub u_x: Vec<f64>,
    pub u_d: Vec<f64>,
    /// Wall-clock compute time of each control cycle \[ns\] (0 while off):
    /// `estimator_ns + controller_ns`.
    pub cycle_ns: Vec<u64>,
    /// The estimator's part of each cycle \[ns\] ([`CycleTimes`]).
    pub estimator_ns: Vec<u64>,
    /// The controller's part (horizontal law, vertical channel) \[ns\].
    pub controller_ns: Vec<u64>,
    /// Cycles whose command was limited.
    pub saturated: usize,
    pub metrics: Metrics,
    /// The figures of each move of the plan.
    pub moves: Vec<MoveMetrics>,
    /// The cage mass of the controller's design model at each sample \[kg\]
    /// (changes with payload scheduling and online adaptation).
    pub m_K_model: Vec<f64>,
    /// The carriage's drive lag T_1y of the design model at each sample \[s\]
    /// (changes with the online drive-lag estimate).
    pub T_1y_model: Vec<f64>,
    /// The cage's drive lag T_1x of the design model at each sample \[s\].
    pub T_1x_model: Vec<f64>,
    /// The beam's Young's modulus of the design model at each sample \[Pa\]
    /// (changes with the online stiffness estimate).
    pub E_model: Vec<f64>,
}

/// Runs the closed loop over the whole trajectory against the configured
/// plant with the configured mismatch, sensors, delay, disturbance and
/// payload change. The plant starts at rest at the trajectory's first sample
/// (deflected by the disturbance, if any). With `ctrl_cfg.shaper` the run
/// follows the shaped plan ([`shape_trajectory`]; longer by the shapers'
/// added time), which is also what the metrics score against.
pub fn simulate(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
) -> Result<SimResult, ControlError> {
    let traj = &*shape_trajectory(traj, params, ctrl_cfg)?;
    let mut plant = SimModel::new(params, sim, traj.y_at_index(0)[0], traj.x_at_index(0)[0])?;
    run(traj, params, ctrl_cfg, sim, &mut plant, SimModel::gauge)
}

/// [`simulate`] against any [`Plant`] (the caller sets its initial state);
/// the strain gauge reads the plant's v_1.
pub fn simulate_with_plant<P: Plant>(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    plant: &mut P,
) -> Result<SimResult, ControlError> {
    let traj = &*shape_trajectory(traj, params, ctrl_cfg)?;
    run(traj, params, ctrl_cfg, sim, plant, |p| p.state().v_1)
}

fn run<P: Plant>(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    plant: &mut P,
    gauge: fn(&P) -> f64,
) -> Result<SimResult, ControlError> {
    let mut ctrl = ControlLoop::new(
        *params,
        *ctrl_cfg,
        traj,
        ctrl_cfg.delay_steps.unwrap_or(sim.delay_steps),
    )?;
    let n = traj.len();
    let ts = ctrl_cfg.ts;
    let t_on = sim.disturbance.map_or(f64::NEG_INFINITY, |d| d.t_on);
    if t_on.is_nan() {
        return Err(ControlError::InvalidConfig {
            field: "disturbance.t_on",
            value: t_on,
            rule: "a time in s (or infinity for never)",
        });
    }
    let payload = PayloadSchedule::new(params, sim, traj)?;
    let mut io =
        SimIo::new(plant, gauge, ctrl_cfg.observer, sim, traj.t[0], ts)?.with_payload(payload);
    let mut r = SimResult {
        t: Vec::with_capacity(n),
        ..SimResult::default()
    };
    for v in [
        &mut r.y_K,
        &mut r.y_Kd,
        &mut r.x_K,
        &mut r.x_Kd,
        &mut r.y_S,
        &mut r.v_1,
        &mut r.v_1d,
        &mut r.y_K_dot,
        &mut r.x_K_dot,
        &mut r.u_y,
        &mut r.u_x,
        &mut r.u_d,
    ] {
        v.reserve_exact(n);
    }
    r.cycle_ns.reserve_exact(n);
    r.estimator_ns.reserve_exact(n);
    r.controller_ns.reserve_exact(n);
    r.m_K_model.reserve_exact(n);
    r.T_1y_model.reserve_exact(n);
    r.T_1x_model.reserve_exact(n);
    r.E_model.reserve_exact(n);

    for k in 0..n {
        let t = traj.t[k];
        let sample = io.read(plant, t)?;
        if let Some(p) = sample.rescheduled {
            // The payload told to the controller (with adaptation: its prior).
            ctrl.set_params(p)?;
        }
        let model = ctrl.controller().params();
        r.m_K_model.push(model.m_K);
        r.T_1y_model.push(model.T_1y);
        r.T_1x_model.push(model.T_1x);
        r.E_model.push(model.E);
        let s = sample.truth;
        let reference = ctrl.controller().reference();
        let c2 = rf_model::matrices::ritz_at_cage((s.x_K / plant.length()).clamp(0.0, 1.0));
        r.t.push(t);
        r.y_K.push(s.y_K);
        r.y_Kd.push(reference.y[k][0]);
        r.x_K.push(s.x_K);
        r.x_Kd.push(reference.x[k][0]);
        r.y_S.push(s.y_S);
        r.v_1.push(s.v_1);
        r.v_1d.push(reference.x_d[k][1]);
        r.y_K_dot.push(s.y_S_dot + c2 * s.v_1_dot);
        r.x_K_dot.push(s.x_K_dot);

        let (v_S, v_K, u_d, times) = if t >= t_on {
            let (cmd, times) = ctrl.cycle_timed(k, &sample.input)?;
            r.saturated += usize::from(cmd.saturated);
            (cmd.v_S, cmd.v_K, cmd.u_d, times)
        } else {
            (0.0, 0.0, 0.0, CycleTimes::default())
        };
        r.u_y.push(v_S);
        r.u_x.push(v_K);
        r.u_d.push(u_d);
        r.cycle_ns.push(times.estimator_ns + times.controller_ns);
        r.estimator_ns.push(times.estimator_ns);
        r.controller_ns.push(times.controller_ns);
        io.write(plant, v_S, v_K)?;
    }
    let lookahead = ctrl_cfg.horizon as f64 * ts;
    r.metrics = metrics::compute(traj, &r.signals(), lookahead);
    r.moves = metrics::per_move(traj, &r.signals(), lookahead);
    Ok(r)
}
