//! The `sim` backend: the design plant or the truth plant stepped in
//! lockstep inside the daemon, seen through the same sensor path as
//! `rf_control::simulate` (same order of operations, same random streams),
//! so a run reproduces `simulate` bit for bit.
//!
//! Per cycle: [`SimPlant::read`] reads the plant's true state → the sensor
//! path → the controller's input; the controller runs; then
//! [`SimPlant::write`] holds (v_S, v_K) over t_s while the plant integrates.
//!
//! Sensor paths (as `rf_control::sim`):
//! - observer "state": the six channels \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\]
//!   with Gaussian noise from a seeded Pcg64, then quantisation, channel by
//!   channel, then a delay of `delay_steps` samples;
//! - the other observers: the rig's sensors of `rf_model::sensors` (y_S,
//!   x_K and the strain gauge: the truth plant's `gauge_deflection()`, the
//!   design plant's v_1), with their own noise, quantisation and delay.

use crate::engine::{flags, Reading};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use rf_control::{Input, ObserverKind, PlantKind, SensorConfig, SensorFrame, StateMeasurement};
use rf_model::plant::{DesignPlant, Plant, PlantState};
use rf_model::sensors::{SensorInput, Sensors as RigSensors};
use rf_model::truth::TruthPlant;
use rf_model::Params;

/// Sensor noise and quantisation, mirroring `rf_control::sim`'s sensors.
struct Sensors {
    cfg: SensorConfig,
    rng: Pcg64,
    normals: [Option<Normal<f64>>; 6],
}

impl Sensors {
    fn new(cfg: SensorConfig, seed: u64) -> Self {
        let normals = cfg.sigma.map(|s| {
            if s > 0.0 {
                Normal::new(0.0, s).ok()
            } else {
                None
            }
        });
        Sensors {
            cfg,
            rng: Pcg64::seed_from_u64(seed),
            normals,
        }
    }

    fn measure(&mut self, truth: [f64; 6]) -> [f64; 6] {
        let mut out = truth;
        for (i, o) in out.iter_mut().enumerate() {
            if let Some(n) = &self.normals[i] {
                *o += n.sample(&mut self.rng);
            }
            let q = self.cfg.quantum[i];
            if q > 0.0 {
                *o = (*o / q).round() * q;
            }
        }
        out
    }
}

/// The simulated plant.
enum SimModel {
    Design(DesignPlant),
    Truth(Box<TruthPlant>),
}

impl SimModel {
    fn state(&self) -> PlantState {
        match self {
            SimModel::Design(p) => p.state(),
            SimModel::Truth(p) => p.state(),
        }
    }

    /// What the rig's sensors look at (the gauge: the truth plant's foot
    /// strain as an equivalent tip deflection, the design plant's v_1).
    fn rig_input(&self) -> SensorInput {
        let s = self.state();
        let gauge = match self {
            SimModel::Design(_) => s.v_1,
            SimModel::Truth(p) => p.gauge_deflection(),
        };
        SensorInput {
            y_S: s.y_S,
            x_K: s.x_K,
            v_1_gauge: gauge,
        }
    }

    fn step(&mut self, v_S: f64, v_K: f64, ts: f64) -> Result<(), rf_model::ModelError> {
        match self {
            SimModel::Design(p) => p.step(v_S, v_K, ts),
            SimModel::Truth(p) => p.step(v_S, v_K, ts),
        }
    }
}

/// The sensor path.
enum SensorPath {
    /// The full state with noise and a delay line: slot `k % (d + 1)` holds
    /// the sample taken at `k`.
    State {
        sensors: Box<Sensors>,
        ring: Vec<[f64; 6]>,
        first: [f64; 6],
        delay: usize,
    },
    /// The rig's sensors (their own delay ring).
    Rig(RigSensors),
}

/// The simulated plant with its sensors and measurement delay.
pub struct SimPlant {
    plant: SimModel,
    path: SensorPath,
    taken: usize,
    t0: f64,
    ts: f64,
    pending_error: bool,
    errors: u64,
}

impl SimPlant {
    /// The design plant at rest at carriage position `y0` and cage height
    /// `x0`, measured in full (observer "state") through `sensors` with a
    /// delay of `delay_steps` samples.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        params: Params,
        y0: f64,
        x0: f64,
        substeps: usize,
        sensors: SensorConfig,
        delay_steps: usize,
        seed: u64,
        ts: f64,
    ) -> Result<Self, String> {
        let sim = rf_control::SimConfig {
            substeps,
            sensors,
            delay_steps,
            seed,
            ..rf_control::SimConfig::default()
        };
        Self::from_sim_config(&params, &sim, ObserverKind::State, y0, x0, 0.0, ts)
    }

    /// The plant, sensors and delay of `sim` (as `rf_control::simulate`
    /// builds them for the controller parameters `params` and `observer`),
    /// at rest at (`y0`, `x0`) at time `t0`.
    pub fn from_sim_config(
        params: &Params,
        sim: &rf_control::SimConfig,
        observer: ObserverKind,
        y0: f64,
        x0: f64,
        t0: f64,
        ts: f64,
    ) -> Result<Self, String> {
        let pp = sim.plant_params.unwrap_or(*params);
        let plant = match sim.plant {
            PlantKind::Design => SimModel::Design(
                DesignPlant::new(pp, y0, x0, sim.substeps).map_err(|e| e.to_string())?,
            ),
            PlantKind::Truth(cfg) => SimModel::Truth(Box::new(
                TruthPlant::new(pp, cfg, y0, x0).map_err(|e| e.to_string())?,
            )),
        };
        let path = if observer == ObserverKind::State {
            SensorPath::State {
                sensors: Box::new(Sensors::new(sim.sensors, sim.seed)),
                ring: vec![[0.0; 6]; sim.delay_steps + 1],
                first: [0.0; 6],
                delay: sim.delay_steps,
            }
        } else {
            SensorPath::Rig(
                RigSensors::new(sim.rig_sensor_config(), &plant.rig_input(), t0)
                    .map_err(|e| e.to_string())?,
            )
        };
        Ok(SimPlant {
            plant,
            path,
            taken: 0,
            t0,
            ts,
            pending_error: false,
            errors: 0,
        })
    }

    /// The plant's true state.
    pub fn state(&self) -> PlantState {
        self.plant.state()
    }

    /// Whether the sensors measure the full state (observer "state").
    pub fn full_state(&self) -> bool {
        matches!(self.path, SensorPath::State { .. })
    }

    /// Plant step errors so far.
    pub fn errors(&self) -> u64 {
        self.errors
    }

    /// The true state now as \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\].
    pub fn truth(&self) -> [f64; 6] {
        let s = self.plant.state();
        [s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]
    }

    /// The noise-free sensor values now in the layout of a UDP sensor frame
    /// (the full state, or the rig's y_S, gauge and x_K with NaN velocities).
    pub fn ideal_frame_values(&self) -> [f64; 6] {
        if self.full_state() {
            self.truth()
        } else {
            let r = self.plant.rig_input();
            [r.y_S, r.v_1_gauge, f64::NAN, f64::NAN, r.x_K, f64::NAN]
        }
    }

    /// Samples the sensors and returns the delayed measurement. Allocation-free.
    pub fn read(&mut self) -> Reading {
        let s = self.plant.state();
        let k = self.taken;
        self.taken += 1;
        let meas = match &mut self.path {
            SensorPath::State {
                sensors,
                ring,
                first,
                delay,
            } => {
                let measured =
                    sensors.measure([s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]);
                let n = ring.len();
                ring[k % n] = measured;
                if k == 0 {
                    *first = measured;
                }
                let seen = if k >= *delay {
                    ring[(k - *delay) % n]
                } else {
                    *first
                };
                Input::State(StateMeasurement::from_array(seen))
            }
            SensorPath::Rig(rig) => {
                let t = self.t0 + k as f64 * self.ts;
                let m = rig.sample(&self.plant.rig_input(), t);
                Input::Sensors(SensorFrame {
                    y_S: m.y_S,
                    x_K: m.x_K,
                    v_1: m.v_1_gauge,
                })
            }
        };
        let mut fl = 0;
        if self.pending_error {
            fl |= flags::BACKEND;
            self.pending_error = false;
        }
        Reading {
            meas: Some(meas),
            actual: [s.y_S, s.v_1, s.y_K, s.x_K],
            flags: fl,
        }
    }

    /// Holds the commands over t_s (a failed step leaves the plant as it
    /// was and is reported by the next read).
    #[allow(non_snake_case)]
    pub fn write(&mut self, v_S: f64, v_K: f64) {
        if self.plant.step(v_S, v_K, self.ts).is_err() {
            self.pending_error = true;
            self.errors += 1;
        }
    }
}
