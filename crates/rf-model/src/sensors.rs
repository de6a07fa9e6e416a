//! The sensor chain: noise, quantisation and a measurement delay, in one
//! implementation used by every simulation (`rf_control::simulate`, the
//! daemon's sim backend, [`SensedPlant`] behind `rf.Plant`).
//!
//! Two sets of channels share it:
//! - [`Sensors`], the rig's sensors:
//!
//! | channel | what | default noise σ | default quantum |
//! |---|---|---|---|
//! | `y_S` | carriage position (magnetostrictive transducer) | 5 µm | 10 µm |
//! | `x_K` | cage height (motor encoder) | 5 µm | 10 µm |
//! | `v_1_gauge` | strain gauges at the beam foot, as the equivalent tip deflection of φ₁: v″(0)/φ₁″(0) | 20 µm | none |
//!
//! - [`StateSensors`], the full state \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\] as
//!   six channels (a controller fed the measured state).
//!
//! A sample of a channel is `quantise(true + σ·n)`, n ~ N(0, 1) from a
//! seeded Pcg64 (deterministic for a seed; one draw per channel with σ > 0,
//! in channel order), quantise(u) = q·round(u/q) (q = 0: none). Switching
//! the rig's noise off leaves the quantisation (set the quanta to 0 for
//! ideal sensors). The quantisation adds q²/12 to the error variance
//! (10 µm: 2.9 µm rms), so the carriage channel's total error is
//! √(5² + 2.9²) ≈ 5.8 µm rms. The rig measures no velocities.
//!
//! Delay ([`DelayLine`]): the measurement returned at sample k was taken at
//! sample k − `delay_steps` (a ring buffer allocated once). Before
//! `delay_steps` samples exist the oldest one is returned: for [`Sensors`]
//! the sample taken at reset (`t` in the [`Measurement`] is the time it was
//! taken), for [`StateSensors`] the first sample.

use crate::error::ModelError;
use crate::plant::{Plant, PlantState};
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

/// The true values the rig's sensors look at.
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
    /// What the rig's sensors look at on a plant in state `s` whose strain
    /// gauge reads `v_1_gauge` (the design plant: its v_1; the truth plant:
    /// [`TruthPlant::gauge_deflection`]).
    pub fn new(s: &PlantState, v_1_gauge: f64) -> Self {
        SensorInput {
            y_S: s.y_S,
            x_K: s.x_K,
            v_1_gauge,
        }
    }

    /// What the sensors of the rig look at on a truth plant.
    pub fn from_truth(plant: &TruthPlant) -> Self {
        Self::new(&plant.state(), plant.gauge_deflection())
    }
}

/// One (noisy, quantised, delayed) measurement of the rig's sensors.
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

/// Seeded Gaussian noise and quantisation, channel by channel.
#[derive(Debug, Clone)]
struct Noise {
    rng: Pcg64,
    seed: u64,
    on: bool,
}

impl Noise {
    fn new(seed: u64, on: bool) -> Self {
        Noise {
            rng: Pcg64::seed_from_u64(seed),
            seed,
            on,
        }
    }

    fn reseed(&mut self) {
        self.rng = Pcg64::seed_from_u64(self.seed);
    }

    /// quantise(v + σ·n): one draw if the noise is on and σ > 0.
    fn channel(&mut self, v: f64, c: ChannelNoise) -> f64 {
        let mut u = v;
        if self.on && c.sigma > 0.0 {
            let n: f64 = StandardNormal.sample(&mut self.rng);
            u += c.sigma * n;
        }
        if c.quantum > 0.0 {
            (u / c.quantum).round() * c.quantum
        } else {
            u
        }
    }
}

/// A measurement delay of `delay_steps` samples: a ring of
/// `delay_steps + 1` slots, allocated once. Until it is filled (by
/// [`DelayLine::fill`], else by the first [`DelayLine::push`]) every slot
/// holds the same sample.
#[derive(Debug, Clone)]
pub struct DelayLine<T: Copy> {
    ring: Vec<T>,
    head: usize,
    filled: bool,
}

impl<T: Copy + Default> DelayLine<T> {
    /// An empty line delaying by `delay_steps` samples.
    pub fn new(delay_steps: usize) -> Self {
        DelayLine {
            ring: vec![T::default(); delay_steps + 1],
            head: 0,
            filled: false,
        }
    }
}

impl<T: Copy> DelayLine<T> {
    /// The delay in samples.
    pub fn delay_steps(&self) -> usize {
        self.ring.len() - 1
    }

    /// Every slot holds `m` (the oldest sample is `m`).
    pub fn fill(&mut self, m: T) {
        for slot in self.ring.iter_mut() {
            *slot = m;
        }
        self.head = 0;
        self.filled = true;
    }

    /// Stores `m` (taken now) and returns the sample taken `delay_steps`
    /// pushes ago (the oldest one while fewer exist). Allocation-free.
    pub fn push(&mut self, m: T) -> T {
        if !self.filled {
            self.fill(m);
        }
        let cap = self.ring.len();
        self.head = (self.head + 1) % cap;
        self.ring[self.head] = m;
        self.oldest()
    }

    /// The sample due now (without storing a new one).
    pub fn oldest(&self) -> T {
        self.ring[(self.head + 1) % self.ring.len()]
    }
}

/// The rig's sensors: noise, quantisation and a delay line.
#[derive(Debug, Clone)]
pub struct Sensors {
    cfg: SensorConfig,
    noise: Noise,
    line: DelayLine<Measurement>,
}

impl Sensors {
    /// Sensors whose buffer holds `first` (taken at time `t`).
    pub fn new(cfg: SensorConfig, first: &SensorInput, t: f64) -> Result<Self, ModelError> {
        cfg.validate()?;
        let mut s = Sensors {
            cfg,
            noise: Noise::new(cfg.seed, cfg.noise),
            line: DelayLine::new(cfg.delay_steps),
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
        self.noise.reseed();
        let m = self.take(input, t);
        self.line.fill(m);
    }

    fn take(&mut self, input: &SensorInput, t: f64) -> Measurement {
        Measurement {
            y_S: self.noise.channel(input.y_S, self.cfg.carriage),
            x_K: self.noise.channel(input.x_K, self.cfg.cage),
            v_1_gauge: self.noise.channel(input.v_1_gauge, self.cfg.gauge),
            t,
        }
    }

    /// Takes a sample of `input` at time `t` and returns the measurement
    /// available now: the one taken `delay_steps` samples ago.
    pub fn sample(&mut self, input: &SensorInput, t: f64) -> Measurement {
        let m = self.take(input, t);
        self.line.push(m)
    }

    /// The measurement available now (without taking a new sample).
    pub fn latest(&self) -> Measurement {
        self.line.oldest()
    }
}

/// The full state measured as six channels \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\]
/// (the field order of [`PlantState`] without y_K), each with its own noise
/// and quantum, then delayed. The noise is always on (σ = 0 switches a
/// channel's off).
#[derive(Debug, Clone)]
pub struct StateSensors {
    channels: [ChannelNoise; 6],
    noise: Noise,
    line: DelayLine<[f64; 6]>,
}

impl StateSensors {
    /// Six channels with the given noise (validated by the caller's
    /// settings), a delay of `delay_steps` samples and the noise seed.
    pub fn new(channels: [ChannelNoise; 6], delay_steps: usize, seed: u64) -> Self {
        StateSensors {
            channels,
            noise: Noise::new(seed, true),
            line: DelayLine::new(delay_steps),
        }
    }

    /// Samples the state `s` and returns the values due now, in channel
    /// order. Allocation-free.
    pub fn sample(&mut self, s: &PlantState) -> [f64; 6] {
        let truth = [s.y_S, s.v_1, s.y_S_dot, s.v_1_dot, s.x_K, s.x_K_dot];
        let mut m = [0.0; 6];
        for ((o, v), c) in m.iter_mut().zip(truth).zip(self.channels) {
            *o = self.noise.channel(v, c);
        }
        self.line.push(m)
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
