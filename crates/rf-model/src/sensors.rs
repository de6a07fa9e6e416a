//! The rig's sensors, with documented, configurable noise and delay, and
//! [`SensedPlant`]: a [`TruthPlant`] sampled by them at a fixed t_s.
//!
//! | channel | what | default noise σ | default quantum |
//! |---|---|---|---|
//! | `y_S` | carriage position (magnetostrictive transducer) | 5 µm | 10 µm |
//! | `x_K` | cage height (motor encoder) | 5 µm | 10 µm |
//! | `v_1_gauge` | strain gauges at the beam foot, as the equivalent tip deflection of φ₁: v″(0)/φ₁″(0) | 20 µm | none |
//!
//! A sample is `quantise(true + σ·n)`, n ~ N(0, 1) from a seeded Pcg64
//! (deterministic for a seed), quantise(u) = q·round(u/q) (q = 0: none).
//! Switching the noise off leaves the quantisation (set the quanta to 0 for
//! ideal sensors). The quantisation adds q²/12 to the error variance
//! (10 µm: 2.9 µm rms), so the carriage channel's total error is
//! √(5² + 2.9²) ≈ 5.8 µm rms. Velocities are not measured.
//!
//! Delay: the measurement returned at sample k was taken at sample
//! k − `delay_steps` (a preallocated ring buffer; `t` in the
//! [`Measurement`] is the time it was taken). Before `delay_steps` samples
//! exist the oldest sample (the one taken at reset) is returned.

use crate::error::ModelError;
use crate::plant::Plant;
use crate::truth::TruthPlant;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

/// One sensor channel's noise: standard deviation and quantum, both \[m\], >= 0.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChannelNoise {
    /// Standard deviation σ of the additive white Gaussian noise \[m\].
    pub sigma: f64,
    /// Quantisation step \[m\] (0: no quantisation).
    pub quantum: f64,
}

/// Configuration of the [`Sensors`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Carriage position y_S (default σ 5 µm, quantum 10 µm).
    pub carriage: ChannelNoise,
    /// Cage height x_K (default σ 5 µm, quantum 10 µm).
    pub cage: ChannelNoise,
    /// Strain-gauge bending channel (default σ 20 µm, no quantisation).
    pub gauge: ChannelNoise,
    /// Measurement delay in samples (default 1).
    pub delay_steps: usize,
    /// Random noise on (default) or off (quantisation stays).
    pub noise: bool,
    /// Seed of the Pcg64 noise generator (default 0).
    pub seed: u64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            carriage: ChannelNoise {
                sigma: 5e-6,
                quantum: 10e-6,
            },
            cage: ChannelNoise {
                sigma: 5e-6,
                quantum: 10e-6,
            },
            gauge: ChannelNoise {
                sigma: 20e-6,
                quantum: 0.0,
            },
            delay_steps: 1,
            noise: true,
            seed: 0,
        }
    }
}

impl SensorConfig {
    /// Ideal sensors: no noise, no quantisation, with the given delay.
    pub fn ideal(delay_steps: usize) -> Self {
        let none = ChannelNoise {
            sigma: 0.0,
            quantum: 0.0,
        };
        SensorConfig {
            carriage: none,
            cage: none,
            gauge: none,
            delay_steps,
            noise: false,
            seed: 0,
        }
    }

    /// Checks every σ and quantum finite and >= 0, and delay_steps <= 10 000.
    pub fn validate(&self) -> Result<(), ModelError> {
        let channels = [
            ("carriage sigma", self.carriage.sigma),
            ("carriage quantum", self.carriage.quantum),
            ("cage sigma", self.cage.sigma),
            ("cage quantum", self.cage.quantum),
            ("gauge sigma", self.gauge.sigma),
            ("gauge quantum", self.gauge.quantum),
        ];
        for (name, v) in channels {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ModelError::InvalidArgument {
                    name,
                    value: v,
                    reason: "sensor noise and quantum must be finite and >= 0 m",
                });
            }
        }
        if self.delay_steps > 10_000 {
            return Err(ModelError::InvalidArgument {
                name: "delay_steps",
                value: self.delay_steps as f64,
                reason: "the measurement delay must be <= 10000 samples",
            });
        }
        Ok(())
    }
}

/// The true values the sensors look at.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorInput {
    /// Carriage position y_S \[m\].
    pub y_S: f64,
    /// Cage height x_K \[m\].
    pub x_K: f64,
    /// Foot-strain equivalent tip deflection v″(0)/φ₁″(0) \[m\].
    pub v_1_gauge: f64,
}

impl SensorInput {
    /// What the sensors of the rig look at on a truth plant.
    pub fn from_truth(plant: &TruthPlant) -> Self {
        SensorInput {
            y_S: plant.state().y_S,
            x_K: plant.state().x_K,
            v_1_gauge: plant.gauge_deflection(),
        }
    }
}

/// One (noisy, quantised, delayed) measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Carriage position \[m\].
    pub y_S: f64,
    /// Cage height \[m\].
    pub x_K: f64,
    /// Strain-gauge bending as the equivalent tip deflection of φ₁ \[m\].
    pub v_1_gauge: f64,
    /// The time the sample was taken \[s\] (the delay makes it lag the present).
    pub t: f64,
}

/// The sensors: noise, quantisation and a delay ring buffer (allocated once).
#[derive(Debug, Clone)]
pub struct Sensors {
    cfg: SensorConfig,
    rng: Pcg64,
    ring: Vec<Measurement>,
    head: usize,
}

fn quantise(u: f64, q: f64) -> f64 {
    if q > 0.0 {
        (u / q).round() * q
    } else {
        u
    }
}

impl Sensors {
    /// Sensors whose buffer holds `first` (taken at time `t`).
    pub fn new(cfg: SensorConfig, first: &SensorInput, t: f64) -> Result<Self, ModelError> {
        cfg.validate()?;
        let mut s = Sensors {
            cfg,
            rng: Pcg64::seed_from_u64(cfg.seed),
            ring: vec![Measurement::default(); cfg.delay_steps + 1],
            head: 0,
        };
        s.reset(first, t);
        Ok(s)
    }

    /// The configuration.
    pub fn config(&self) -> &SensorConfig {
        &self.cfg
    }

    /// Re-seeds the noise and fills the whole delay line with one sample of
    /// `input` taken at `t`.
    pub fn reset(&mut self, input: &SensorInput, t: f64) {
        self.rng = Pcg64::seed_from_u64(self.cfg.seed);
        let m = self.take(input, t);
        for slot in self.ring.iter_mut() {
            *slot = m;
        }
        self.head = 0;
    }

    fn channel(&mut self, v: f64, c: ChannelNoise) -> f64 {
        let noise = if self.cfg.noise && c.sigma > 0.0 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            c.sigma * n
        } else {
            0.0
        };
        quantise(v + noise, c.quantum)
    }

    fn take(&mut self, input: &SensorInput, t: f64) -> Measurement {
        Measurement {
            y_S: self.channel(input.y_S, self.cfg.carriage),
            x_K: self.channel(input.x_K, self.cfg.cage),
            v_1_gauge: self.channel(input.v_1_gauge, self.cfg.gauge),
            t,
        }
    }

    /// Takes a sample of `input` at time `t` and returns the measurement
    /// available now: the one taken `delay_steps` samples ago.
    pub fn sample(&mut self, input: &SensorInput, t: f64) -> Measurement {
        let m = self.take(input, t);
        let cap = self.ring.len();
        self.head = (self.head + 1) % cap;
        self.ring[self.head] = m;
        self.latest()
    }

    /// The measurement available now (without taking a new sample).
    pub fn latest(&self) -> Measurement {
        let cap = self.ring.len();
        self.ring[(self.head + 1) % cap]
    }
}

/// A [`TruthPlant`] sampled by [`Sensors`] every `ts` seconds: the step-wise
/// plant a controller written by a user runs against.
#[derive(Debug, Clone)]
pub struct SensedPlant {
    plant: TruthPlant,
    sensors: Sensors,
    ts: f64,
    k: u64,
}

impl SensedPlant {
    /// Wraps `plant` (its present state is the first sample, at time 0).
    pub fn new(plant: TruthPlant, sensors: SensorConfig, ts: f64) -> Result<Self, ModelError> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(ModelError::InvalidArgument {
                name: "ts",
                value: ts,
                reason: "the sampling time must be finite and > 0 s",
            });
        }
        let first = SensorInput::from_truth(&plant);
        let sensors = Sensors::new(sensors, &first, 0.0)?;
        Ok(SensedPlant {
            plant,
            sensors,
            ts,
            k: 0,
        })
    }

    /// Holds (v_S, v_K) for one sample time, then samples the sensors at the
    /// new time and returns the (delayed) measurement. On error nothing changes.
    pub fn step(&mut self, v_S: f64, v_K: f64) -> Result<Measurement, ModelError> {
        self.plant.step(v_S, v_K, self.ts)?;
        self.k += 1;
        let input = SensorInput::from_truth(&self.plant);
        Ok(self.sensors.sample(&input, self.time()))
    }

    /// The measurement available now.
    pub fn measurement(&self) -> Measurement {
        self.sensors.latest()
    }

    /// Present time k·t_s \[s\].
    pub fn time(&self) -> f64 {
        self.k as f64 * self.ts
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.k
    }

    /// The sampling time t_s \[s\].
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// The truth plant (its true state).
    pub fn truth(&self) -> &TruthPlant {
        &self.plant
    }

    /// The truth plant, mutably (e.g. [`TruthPlant::set_tip_deflection`];
    /// the change shows in the measurements after the delay).
    pub fn truth_mut(&mut self) -> &mut TruthPlant {
        &mut self.plant
    }

    /// The sensors.
    pub fn sensors(&self) -> &Sensors {
        &self.sensors
    }
}
