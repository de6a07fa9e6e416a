//! The simulated plant as the user sets it ([`PlantSettings`]: one flat
//! table, the daemon's `[plant]` and Python's `rackfeeder.PlantConfig`) and
//! the resolved description of a run that [`crate::simulate`] takes
//! ([`SimConfig`]).

use crate::error::ControlError;
use rf_model::sensors::SensorConfig as RigSensorConfig;
use rf_model::truth::TruthConfig;
use rf_model::Params;
use serde::{Deserialize, Serialize};

/// Which plant is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PlantModel {
    /// The design model (one Ritz function, A_y(κ(t))).
    #[default]
    Design,
    /// The truth plant with `modes` Ritz functions and the cage-motion
    /// coupling, sampled by the rig's sensors (positions, foot strain gauge).
    Truth,
}

super::choices!(PlantModel: Design, Truth);

/// The simulated plant, its sensors, delay, disturbance and payload change.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSettings {
    /// The plant model.
    pub kind: PlantModel,
    /// Ritz functions N of the truth plant (1..=6).
    pub modes: usize,
    /// RK4 sub-steps per sample of the design plant. The truth plant picks
    /// its own from its stability guard (see `rf_model::truth`), which keeps
    /// it within 1e-6 m of a ten-times finer integration.
    pub substeps: usize,
    /// The rig's sensor noise and quantisation on (the documented levels of
    /// [`SensorConfig::RIG`] and of the rig sensors).
    pub noise: bool,
    /// Standard deviations of the six full-state channels
    /// \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\] (SI units), replacing the preset's.
    pub sigma: Option<[f64; 6]>,
    /// Quantisation steps of the six full-state channels, replacing the preset's.
    pub quantum: Option<[f64; 6]>,
    /// Measurement delay \[samples\].
    pub delay_steps: usize,
    /// Seed of the noise generator.
    pub seed: u64,
    /// Fig. 8: the beam deflected at rest by this tip deflection at t = 0 \[m\].
    pub disturbance_v_1: Option<f64>,
    /// Fig. 8: the controller is switched on at this time \[s\] (infinity =
    /// never; default 0 with `disturbance_v_1`).
    pub disturbance_t_on: Option<f64>,
    /// The plan's waypoint (1 = the end of the first move) at which the
    /// plant's cage mass changes.
    pub payload_waypoint: Option<usize>,
    /// The plant's new cage mass m_K \[kg\] at `payload_waypoint`.
    pub payload_m_K: Option<f64>,
    /// Whether the controller's model is updated with the payload change.
    pub payload_scheduled: bool,
}

impl Default for PlantSettings {
    fn default() -> Self {
        PlantSettings {
            kind: PlantModel::Design,
            modes: 3,
            substeps: 4,
            noise: false,
            sigma: None,
            quantum: None,
            delay_steps: 0,
            seed: 0,
            disturbance_v_1: None,
            disturbance_t_on: None,
            payload_waypoint: None,
            payload_m_K: None,
            payload_scheduled: true,
        }
    }
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ControlError {
    ControlError::InvalidConfig { field, value, rule }
}

/// An error (`rule`) if `field` is given (`value`) and its partner (`other`) not.
fn needs(
    field: &'static str,
    value: Option<f64>,
    other: Option<f64>,
    rule: &'static str,
) -> Result<(), ControlError> {
    match (value, other) {
        (Some(v), None) => Err(bad(field, v, rule)),
        _ => Ok(()),
    }
}

/// The longest measurement delay a simulation accepts \[samples\].
pub const MAX_SIM_DELAY: usize = 10_000;

impl PlantSettings {
    /// Checks every rule; the error names the field and the value.
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.kind == PlantModel::Truth && !(1..=6).contains(&self.modes) {
            return Err(bad("modes", self.modes as f64, "in 1..=6 Ritz functions"));
        }
        if !(1..=1000).contains(&self.substeps) {
            return Err(bad("substeps", self.substeps as f64, "in 1..=1000"));
        }
        if self.delay_steps > MAX_SIM_DELAY {
            return Err(bad(
                "delay_steps",
                self.delay_steps as f64,
                "<= 10000 samples",
            ));
        }
        self.sensors().validate()?;
        if let Some(v) = self.disturbance_v_1.filter(|v| !v.is_finite()) {
            return Err(bad("disturbance_v_1", v, "finite, in m"));
        }
        if let Some(t) = self.disturbance_t_on.filter(|t| t.is_nan()) {
            return Err(bad(
                "disturbance_t_on",
                t,
                "a time in s (or infinity for never)",
            ));
        }
        if self.payload_waypoint == Some(0) {
            return Err(bad("payload_waypoint", 0.0, ">= 1"));
        }
        let waypoint = self.payload_waypoint.map(|w| w as f64);
        let (t_on, v_1, m_K) = (
            self.disturbance_t_on,
            self.disturbance_v_1,
            self.payload_m_K,
        );
        needs(
            "disturbance_t_on",
            t_on,
            v_1,
            "given together with disturbance_v_1",
        )?;
        needs(
            "payload_waypoint",
            waypoint,
            m_K,
            "given together with payload_m_K",
        )?;
        needs(
            "payload_m_K",
            m_K,
            waypoint,
            "given together with payload_waypoint",
        )?;
        Ok(())
    }

    /// The full-state sensor model: the rig's or ideal, with `sigma` and
    /// `quantum` replacing the preset's.
    pub fn sensors(&self) -> SensorConfig {
        let mut s = if self.noise {
            SensorConfig::RIG
        } else {
            SensorConfig::IDEAL
        };
        if let Some(sigma) = self.sigma {
            s.sigma = sigma;
        }
        if let Some(q) = self.quantum {
            s.quantum = q;
        }
        s
    }

    /// The simulated plant.
    pub fn plant_kind(&self) -> PlantKind {
        match self.kind {
            PlantModel::Design => PlantKind::Design,
            PlantModel::Truth => PlantKind::Truth(TruthConfig {
                modes: self.modes,
                ..TruthConfig::default()
            }),
        }
    }

    /// The run's description for [`crate::simulate`], after [`Self::validate`];
    /// `plant_params` are the plant's own parameters (model mismatch).
    pub fn sim_config(&self, plant_params: Option<Params>) -> Result<SimConfig, ControlError> {
        self.validate()?;
        Ok(SimConfig {
            plant: self.plant_kind(),
            plant_params,
            substeps: self.substeps,
            sensors: self.sensors(),
            rig_noise: self.noise,
            delay_steps: self.delay_steps,
            disturbance: self.disturbance_v_1.map(|v_1| Disturbance {
                v_1,
                t_on: self.disturbance_t_on.unwrap_or(0.0),
            }),
            seed: self.seed,
            payload: match (self.payload_waypoint, self.payload_m_K) {
                (Some(waypoint), Some(m_K)) => Some(PayloadChange {
                    waypoint,
                    m_K,
                    scheduled: self.payload_scheduled,
                }),
                _ => None,
            },
        })
    }
}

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

    /// Checks that every σ and quantum is finite and >= 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (s, q) in self.sigma.iter().zip(&self.quantum) {
            if !(s.is_finite() && *s >= 0.0) {
                return Err(ControlError::InvalidConfig {
                    field: "sigma",
                    value: *s,
                    rule: "finite and >= 0",
                });
            }
            if !(q.is_finite() && *q >= 0.0) {
                return Err(ControlError::InvalidConfig {
                    field: "quantum",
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
    /// Sensor model of the full-state path ([`ObserverKind::State`](super::ObserverKind::State)).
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
