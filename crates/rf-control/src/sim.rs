//! Closed-loop simulation: the controller against a simulated plant, one
//! call per run, no per-sample callbacks.
//!
//! Per sample k: read the plant's true state → sensor model (Gaussian noise,
//! quantisation) → measurement delay of `delay_steps` samples → control
//! cycle → hold both commands over t_s while the plant integrates (RK4
//! sub-steps).

use crate::config::ControllerConfig;
use crate::controller::{Controller, StateMeasurement};
use crate::error::ControlError;
use crate::metrics::{self, Metrics};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Params;
use rf_traj::Trajectory;
use std::collections::VecDeque;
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

    fn validate(&self) -> Result<(), ControlError> {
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

/// Options of a closed-loop simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The plant's own parameters (model mismatch); `None` = the controller's.
    pub plant_params: Option<Params>,
    /// RK4 sub-steps per sample.
    pub substeps: usize,
    /// Sensor model.
    pub sensors: SensorConfig,
    /// Measurement delay in whole samples.
    pub delay_steps: usize,
    /// Fig. 8 disturbance, if any.
    pub disturbance: Option<Disturbance>,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            plant_params: None,
            substeps: 4,
            sensors: SensorConfig::IDEAL,
            delay_steps: 0,
            disturbance: None,
            seed: 0,
        }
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
}

/// Applies noise and quantisation; allocation-free.
struct Sensors {
    cfg: SensorConfig,
    rng: Pcg64,
    normals: [Option<Normal<f64>>; 6],
}

impl Sensors {
    fn new(cfg: SensorConfig, seed: u64) -> Result<Self, ControlError> {
        cfg.validate()?;
        let normals = cfg.sigma.map(|s| {
            if s > 0.0 {
                Normal::new(0.0, s).ok()
            } else {
                None
            }
        });
        Ok(Sensors {
            cfg,
            rng: Pcg64::seed_from_u64(seed),
            normals,
        })
    }

    fn measure(&mut self, truth: [f64; 6]) -> [f64; 6] {
        let mut out = truth;
        for i in 0..6 {
            if let Some(n) = &self.normals[i] {
                out[i] += n.sample(&mut self.rng);
            }
            let q = self.cfg.quantum[i];
            if q > 0.0 {
                out[i] = (out[i] / q).round() * q;
            }
        }
        out
    }
}

/// Runs the closed loop over the whole trajectory against the design-model
/// plant ([`DesignPlant`]) with the configured mismatch, sensors, delay and
/// disturbance. The plant starts at rest at the trajectory's first sample
/// (deflected by the disturbance, if any).
pub fn simulate(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
) -> Result<SimResult, ControlError> {
    let plant_params = sim.plant_params.unwrap_or(*params);
    let y0 = traj.y_at_index(0);
    let x0 = traj.x_at_index(0);
    let mut plant = DesignPlant::new(plant_params, y0[0], x0[0], sim.substeps)?;
    if let Some(d) = sim.disturbance {
        // A static tip deflection with the cage at its planned height: the
        // carriage sits so that the cage is where the plan says.
        let c2 = rf_model::matrices::ritz_at_cage(x0[0] / plant_params.l);
        plant.set_state(&[y0[0] - c2 * d.v_1, d.v_1, 0.0, 0.0, x0[0], 0.0])?;
    }
    simulate_with_plant(traj, params, ctrl_cfg, sim, &mut plant)
}

/// [`simulate`] against any [`Plant`] (the caller sets its initial state).
pub fn simulate_with_plant<P: Plant>(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    plant: &mut P,
) -> Result<SimResult, ControlError> {
    let mut ctrl = Controller::new(*params, *ctrl_cfg, traj)?;
    let mut sensors = Sensors::new(sim.sensors, sim.seed)?;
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
    let mut delay: VecDeque<[f64; 6]> = VecDeque::with_capacity(sim.delay_steps + 1);
    let mut r = SimResult {
        t: Vec::with_capacity(n),
        ..SimResult::default()
    };
    let reserve = |v: &mut Vec<f64>| v.reserve_exact(n);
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
        reserve(v);
    }
    r.cycle_ns.reserve_exact(n);

    for k in 0..n {
        let t = traj.t[k];
        let s = plant.state();
        let reference = ctrl.reference();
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

        let measured = sensors.measure([s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]);
        delay.push_back(measured);
        let seen = if delay.len() > sim.delay_steps {
            delay.pop_front().unwrap_or(measured)
        } else {
            delay[0]
        };

        let (v_S, v_K, u_d, ns) = if t >= t_on {
            let start = Instant::now();
            let cmd = ctrl.cycle(k, &StateMeasurement::from_array(seen))?;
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
        plant.step(v_S, v_K, ts)?;
    }
    r.metrics = metrics::compute(
        traj,
        &r.t,
        &r.y_K,
        &r.y_Kd,
        &r.x_K,
        &r.x_Kd,
        &r.v_1,
        &r.u_y,
        &r.u_x,
        ctrl_cfg.horizon as f64 * ts,
    );
    Ok(r)
}
