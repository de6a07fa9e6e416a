//! Closed-loop simulation: the controller against a simulated plant, one
//! call per run, no per-sample callbacks.
//!
//! Per sample k: read the plant's true state → sensor model (Gaussian noise,
//! quantisation) → measurement delay of `delay_steps` samples → control
//! cycle → hold both commands over t_s while the plant integrates (RK4
//! sub-steps).

use crate::control_loop::{ControlLoop, Input};
use crate::controller::StateMeasurement;
use crate::error::ControlError;
use crate::metrics::{self, Metrics};
use crate::observer::SensorFrame;
use crate::settings::{ControllerConfig, ObserverKind, PlantKind, SensorConfig, SimConfig};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use rf_model::plant::{DesignPlant, Plant};
use rf_model::sensors::{SensorInput, Sensors as RigSensors};
use rf_model::truth::{DeflectionShape, TruthPlant};
use rf_model::Params;
use rf_traj::Trajectory;
use std::collections::VecDeque;
use std::time::Instant;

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
        for ((o, normal), &q) in out.iter_mut().zip(&self.normals).zip(&self.cfg.quantum) {
            if let Some(n) = normal {
                *o += n.sample(&mut self.rng);
            }
            if q > 0.0 {
                *o = (*o / q).round() * q;
            }
        }
        out
    }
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
    let plant_params = sim.plant_params.unwrap_or(*params);
    let y0 = traj.y_at_index(0);
    let x0 = traj.x_at_index(0);
    match sim.plant {
        PlantKind::Design => {
            let mut plant = DesignPlant::new(plant_params, y0[0], x0[0], sim.substeps)?;
            if let Some(d) = sim.disturbance {
                // A static tip deflection with the cage at its planned place.
                let c2 = rf_model::matrices::ritz_at_cage(x0[0] / plant_params.l);
                plant.set_state(&[y0[0] - c2 * d.v_1, d.v_1, 0.0, 0.0, x0[0], 0.0])?;
            }
            run(traj, params, ctrl_cfg, sim, &mut plant, |p| p.state().v_1)
        }
        PlantKind::Truth(cfg) => {
            let mut plant = TruthPlant::new(plant_params, cfg, y0[0], x0[0])?;
            if let Some(d) = sim.disturbance {
                plant.set_tip_deflection(d.v_1, DeflectionShape::StaticTipLoad)?;
            }
            run(traj, params, ctrl_cfg, sim, &mut plant, |p| {
                p.gauge_deflection()
            })
        }
    }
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
    run(traj, params, ctrl_cfg, sim, plant, |p| p.state().v_1)
}

/// The sensor path of a run: the full state (noise, delay line) or the rig's
/// sensors (positions and gauge, with their own delay ring).
enum SensorPath {
    State {
        sensors: Sensors,
        delay: VecDeque<[f64; 6]>,
        delay_steps: usize,
    },
    Rig(RigSensors),
}

fn run<P: Plant>(
    traj: &Trajectory,
    params: &Params,
    ctrl_cfg: &ControllerConfig,
    sim: &SimConfig,
    plant: &mut P,
    gauge: impl Fn(&P) -> f64,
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
    let payload_time = match sim.payload {
        None => f64::INFINITY,
        Some(pc) => {
            let moves = traj.moves();
            if pc.waypoint == 0 || pc.waypoint > moves.len() {
                return Err(ControlError::InvalidConfig {
                    field: "payload.waypoint",
                    value: pc.waypoint as f64,
                    rule: "between 1 and the number of moves",
                });
            }
            params.with("m_K", pc.m_K)?;
            moves[pc.waypoint - 1].t_end
        }
    };
    let mut payload_done = false;
    let rig_input = |pl: &P| {
        let s = pl.state();
        SensorInput {
            y_S: s.y_S,
            x_K: s.x_K,
            v_1_gauge: gauge(pl),
        }
    };
    let mut path = if ctrl_cfg.observer == ObserverKind::State {
        SensorPath::State {
            sensors: Sensors::new(sim.sensors, sim.seed)?,
            delay: VecDeque::with_capacity(sim.delay_steps + 1),
            delay_steps: sim.delay_steps,
        }
    } else {
        SensorPath::Rig(RigSensors::new(
            sim.rig_sensor_config(),
            &rig_input(plant),
            traj.t[0],
        )?)
    };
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

    for k in 0..n {
        let t = traj.t[k];
        if !payload_done && t >= payload_time {
            if let Some(pc) = sim.payload {
                plant.set_payload(pc.m_K)?;
                if pc.scheduled {
                    ctrl.set_params(params.with("m_K", pc.m_K)?)?;
                }
            }
            payload_done = true;
        }
        let s = plant.state();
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

        let input = match &mut path {
            SensorPath::State {
                sensors,
                delay,
                delay_steps,
            } => {
                let measured =
                    sensors.measure([s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]);
                delay.push_back(measured);
                let seen = if delay.len() > *delay_steps {
                    delay.pop_front().unwrap_or(measured)
                } else {
                    delay[0]
                };
                Input::State(StateMeasurement::from_array(seen))
            }
            SensorPath::Rig(rig) => {
                let m = rig.sample(&rig_input(plant), t);
                Input::Sensors(SensorFrame {
                    y_S: m.y_S,
                    x_K: m.x_K,
                    v_1: m.v_1_gauge,
                })
            }
        };

        let (v_S, v_K, u_d, ns) = if t >= t_on {
            let start = Instant::now();
            let cmd = ctrl.cycle(k, &input)?;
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
