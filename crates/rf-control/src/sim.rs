//! Closed-loop simulation: the controller against a simulated plant, one
//! call per run, no per-sample callbacks.
//!
//! Per sample k: payload change if due → read the plant's true state →
//! sensor chain (Gaussian noise, quantisation, delay of `delay_steps`
//! samples) → control cycle (after the switch-on time) → hold both commands
//! over t_s while the plant integrates (RK4 sub-steps). The plant side is
//! [`SimIo`], which the daemon's sim backend runs too.

use crate::config::ControllerConfig;
use crate::control_loop::{ControlLoop, Input};
use crate::error::ControlError;
use crate::metrics::{self, Metrics, MoveMetrics};
use crate::sim_io::{PayloadSchedule, SimIo, SimModel};
use rf_model::plant::Plant;
use rf_model::sensors::SensorConfig as RigSensorConfig;
use rf_model::truth::TruthConfig;
use rf_model::Params;
use rf_traj::Trajectory;
use std::time::Instant;

/// Noise and quantisation of the six measured channels
/// \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\] (SI units; 0 = off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorConfig {
    /// Standard deviation of the additive Gaussian noise per channel.
    pub sigma: [f64; 6],
    /// Quantisation step per channel (0 = none).
    pub quantum: [f64; 6],
}

impl SensorConfig {
    /// No noise, no quantisation.
    pub const IDEAL: SensorConfig = SensorConfig {
        sigma: [0.0; 6],
        quantum: [0.0; 6],
    };

    /// Representative rig sensors for a fully measured design-model plant:
    /// positions σ 5 µm with 10 µm quantisation, the strain-gauge deflection
    /// σ 20 µm; the velocities (not measured on the rig, here taken as
    /// if differentiated and filtered) σ 1 mm/s.
    pub const RIG: SensorConfig = SensorConfig {
        sigma: [5e-6, 20e-6, 1e-3, 1e-3, 5e-6, 1e-3],
        quantum: [10e-6, 0.0, 0.0, 0.0, 10e-6, 0.0],
    };

    pub(crate) fn validate(&self) -> Result<(), ControlError> {
        for (s, q) in self.sigma.iter().zip(&self.quantum) {
            if !(s.is_finite() && *s >= 0.0) {
                return Err(ControlError::InvalidConfig {
                    field: "sensor.sigma",
                    value: *s,
                    rule: "finite and >= 0",
                });
            }
            if !(q.is_finite() && *q >= 0.0) {
                return Err(ControlError::InvalidConfig {
                    field: "sensor.quantum",
                    value: *q,
                    rule: "finite and >= 0",
                });
            }
        }
        Ok(())
    }
}

/// The paper's Fig. 8: the beam deflected at rest, control switched on later.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance {
    /// Initial tip deflection v_1(0) \[m\].
    pub v_1: f64,
    /// Time the controller is switched on \[s\] (before: zero commands;
    /// `f64::INFINITY` = never).
    pub t_on: f64,
}

/// Which plant is simulated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantKind {
    /// The design model (one Ritz function, A_y(κ(t))), [`DesignPlant`](rf_model::plant::DesignPlant).
    Design,
    /// The truth plant with N Ritz functions and the cage-motion coupling, [`TruthPlant`](rf_model::truth::TruthPlant).
    Truth(TruthConfig),
}

/// A payload change: the cage mass jumps when the plan reaches a waypoint.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadChange {
    /// Index of the waypoint (1 = the end of the first move) at which it happens.
    pub waypoint: usize,
    /// The plant's new cage mass m_K \[kg\].
    pub m_K: f64,
    /// Whether the controller's model is updated too (payload scheduling).
    pub scheduled: bool,
}

/// Options of a closed-loop simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The simulated plant.
    pub plant: PlantKind,
    /// The plant's own parameters (model mismatch); `None` = the controller's.
    pub plant_params: Option<Params>,
    /// RK4 sub-steps per sample.
    pub substeps: usize,
    /// Sensor model of the full-state path ([`ObserverKind::State`](crate::ObserverKind::State)).
    pub sensors: SensorConfig,
    /// Rig sensors (positions, gauge) with noise on/off for the other observers.
    pub rig_noise: bool,
    /// Measurement delay in whole samples.
    pub delay_steps: usize,
    /// Fig. 8 disturbance, if any.
    pub disturbance: Option<Disturbance>,
    /// Seed of the noise generator.
    pub seed: u64,
    /// An optional payload change at a waypoint.
    pub payload: Option<PayloadChange>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            plant: PlantKind::Design,
            plant_params: None,
            substeps: 4,
            sensors: SensorConfig::IDEAL,
            delay_steps: 0,
            disturbance: None,
            seed: 0,
            rig_noise: false,
            payload: None,
        }
    }
}

impl SimConfig {
    /// The rig sensors of this run (the Kalman and finite-difference
    /// observers): the documented noise with `rig_noise`, else ideal, with
    /// this run's delay and seed.
    pub fn rig_sensor_config(&self) -> RigSensorConfig {
        let mut cfg = if self.rig_noise {
            RigSensorConfig::default()
        } else {
            RigSensorConfig::ideal(self.delay_steps)
        };
        cfg.delay_steps = self.delay_steps;
        cfg.seed = self.seed;
        cfg
    }
}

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
    /// Wall-clock compute time of each control cycle \[ns\] (0 while off).
    pub cycle_ns: Vec<u64>,
    /// Cycles whose command was limited.
    pub saturated: usize,
    pub metrics: Metrics,
    /// The figures of each move of the plan.
    pub moves: Vec<MoveMetrics>,
    /// The cage mass of the controller's design model at each sample \[kg\]
    /// (changes with payload scheduling and online adaptation).
    pub m_K_model: Vec<f64>,
}

/// Runs the closed loop over the whole trajectory against the configured
/// plant with the configured mismatch, sensors, delay, disturbance and
/// payload change. The plant starts at rest at the trajectory's first sample
/// (deflected by the disturbance, if any).
pub fn simulate(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
) -> Result<SimResult, ControlError> {
    simulate_adaptive(traj, params, ctrl_cfg, sim, None)
}

/// [`simulate`] with online adaptation of the cage mass if `adaptation` is
/// given: a [`MoveAdapter`](crate::adaptation::MoveAdapter) with these
/// settings fed by the measurements of each move, applied 0.5 s after arrival.
pub fn simulate_adaptive(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    adaptation: Option<&crate::adaptation::CageMassSettings>,
) -> Result<SimResult, ControlError> {
    let mut plant = SimModel::new(params, sim, traj.y_at_index(0)[0], traj.x_at_index(0)[0])?;
    let adapter = match adaptation {
        Some(settings) => {
            let est = crate::adaptation::CageMassEstimator::new(
                *params,
                ctrl_cfg.cage_inertia,
                ctrl_cfg.ts,
                *settings,
            )?;
            let moves = traj
                .plan
                .iter()
                .flat_map(|p| p.moves().iter().map(|m| (m.t_start, m.t_end)));
            Some(crate::adaptation::MoveAdapter::new(est, moves, 0.5)?)
        }
        None => None,
    };
    run(
        traj,
        params,
        ctrl_cfg,
        sim,
        &mut plant,
        SimModel::gauge,
        adapter,
    )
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
    run(traj, params, ctrl_cfg, sim, plant, |p| p.state().v_1, None)
}

fn run<P: Plant>(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    plant: &mut P,
    gauge: fn(&P) -> f64,
    mut adapter: Option<crate::adaptation::MoveAdapter>,
) -> Result<SimResult, ControlError> {
    let mut ctrl = ControlLoop::new(*params, *ctrl_cfg, traj, sim.delay_steps)?;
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
    r.m_K_model.reserve_exact(n);
    let mut m_K_model = params.m_K;

    for k in 0..n {
        let t = traj.t[k];
        let sample = io.read(plant, t)?;
        if let Some(p) = sample.rescheduled {
            ctrl.set_params(p)?;
            m_K_model = p.m_K;
        }
        if let Some(a) = adapter.as_mut() {
            let (y_S, v_1, x_K) = match &sample.input {
                Input::Sensors(m) => (m.y_S, m.v_1_gauge, m.x_K),
                Input::State(m) => (m.y_S, m.v_1, m.x_K),
            };
            if let Some(p) = a.sample(t, y_S, v_1, x_K / params.l) {
                ctrl.set_params(p)?;
                m_K_model = p.m_K;
            }
        }
        r.m_K_model.push(m_K_model);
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

        let (v_S, v_K, u_d, ns) = if t >= t_on {
            let start = Instant::now();
            let cmd = ctrl.cycle(k, &sample.input)?;
            let ns = start.elapsed().as_nanos() as u64;
            r.saturated += usize::from(cmd.saturated);
            (cmd.v_S, cmd.v_K, cmd.u_d, ns)
        } else {
            (0.0, 0.0, 0.0, 0)
        };
        r.u_y.push(v_S);
        r.u_x.push(v_K);
        r.u_d.push(u_d);
        r.cycle_ns.push(ns);
        io.write(plant, v_S, v_K)?;
    }
    let lookahead = ctrl_cfg.horizon as f64 * ts;
    r.metrics = metrics::compute(traj, &r.signals(), lookahead);
    r.moves = metrics::per_move(traj, &r.signals(), lookahead);
    Ok(r)
}
