//! The `sim` backend: the design plant stepped in lockstep inside the
//! daemon, seen through the same sensor model and delay as
//! `rf_control::simulate` (same order of operations, same random stream),
//! so a run reproduces `simulate` bit for bit.
//!
//! Per cycle: [`SimPlant::read`] reads the plant's true state → sensors
//! (Gaussian noise from a seeded Pcg64, then quantisation, channel by
//! channel) → delay of `delay_steps` samples; the controller runs; then
//! [`SimPlant::write`] holds (v_S, v_K) over t_s while the plant integrates.

use crate::engine::{flags, Reading};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use rf_control::{SensorConfig, StateMeasurement};
use rf_model::plant::{DesignPlant, Plant};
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

/// The simulated plant with its sensors and measurement delay.
pub struct SimPlant {
    plant: DesignPlant,
    sensors: Sensors,
    /// Delay line: slot `k % (d + 1)` holds the sample taken at `k`.
    ring: Vec<[f64; 6]>,
    first: [f64; 6],
    delay: usize,
    taken: usize,
    ts: f64,
    pending_error: bool,
    errors: u64,
}

impl SimPlant {
    /// A plant at rest at carriage position `y0` and cage height `x0`.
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
        let plant = DesignPlant::new(params, y0, x0, substeps).map_err(|e| e.to_string())?;
        Ok(SimPlant {
            plant,
            sensors: Sensors::new(sensors, seed),
            ring: vec![[0.0; 6]; delay_steps + 1],
            first: [0.0; 6],
            delay: delay_steps,
            taken: 0,
            ts,
            pending_error: false,
            errors: 0,
        })
    }

    /// The plant.
    pub fn plant(&self) -> &DesignPlant {
        &self.plant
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

    /// Samples the sensors and returns the delayed measurement. Allocation-free.
    pub fn read(&mut self) -> Reading {
        let s = self.plant.state();
        let measured = self
            .sensors
            .measure([s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot]);
        let n = self.ring.len();
        let k = self.taken;
        self.ring[k % n] = measured;
        if k == 0 {
            self.first = measured;
        }
        self.taken += 1;
        let seen = if k >= self.delay {
            self.ring[(k - self.delay) % n]
        } else {
            self.first
        };
        let mut fl = 0;
        if self.pending_error {
            fl |= flags::BACKEND;
            self.pending_error = false;
        }
        Reading {
            meas: Some(StateMeasurement::from_array(seen)),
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
