//! # rf-control: the rack feeder's controller, control cycle and closed loop
//!
//! Decentralised control (paper section 3, 4.4): P + feedforward for the
//! vertical axis (16), the terminal-state MPC of `mpc-core` for the
//! horizontal axis on the κ-scheduled design model of `rf-model`, with the
//! reference (u_d, x_d, κ) computed ahead from an `rf-traj` trajectory.
//!
//! - [`settings`]: [`ControllerConfig`] (horizon, μ, η, scheduling,
//!   observer, limits …, presets), [`PlantSettings`] (the simulated plant),
//!   serde types with one `validate()` each.
//! - [`reference`]: the precomputed per-sample reference.
//! - [`controller`]: [`Controller::cycle`], allocation-free.
//! - [`observer`]: Kalman filter with disturbance state and delay
//!   compensation; finite differences.
//! - [`control_loop`]: estimator + controller, the cycle the daemon runs.
//! - [`sim`]: closed-loop simulation against a plant, with sensors, delay
//!   and the Fig. 8 disturbance.
//! - [`sim_io`]: the plant side of a simulated loop (plant, sensor chain,
//!   payload change, sample and hold), shared with the daemon's sim backend.
//! - [`metrics`]: the figures of a run and of each of its moves.
//! - [`shaping`]: ZV/ZVD input shaping of a planned trajectory.

#![allow(non_snake_case)]

pub mod adaptation;
pub mod control_loop;
pub mod controller;
pub mod error;
pub mod lqr_preview;
pub mod metrics;
pub mod modal_observer;
pub mod observer;
pub mod qp_mpc;
pub mod reference;
pub mod settings;
pub mod shaping;
pub mod sim;
pub mod sim_io;

pub use control_loop::{ControlLoop, CycleTimes, Input, LoopUpdate};
pub use controller::{Command, Controller, StateMeasurement};
pub use error::ControlError;
pub use metrics::{Metrics, MoveMetrics};
pub use observer::{KalmanObserver, Measurement};
pub use settings::{
    AdaptationSettings, ControllerConfig, Discretization, Disturbance, FlatnessTuning,
    HorizontalLaw, KalmanTuning, LqrTuning, ObserverKind, PayloadChange, PlantKind, PlantModel,
    PlantSettings, Preset, ReferenceMethod, Scheduling, SensorConfig, SimConfig, WarmStart,
};
pub use sim::{simulate, simulate_with_plant, SimResult};
pub use sim_io::{PayloadSchedule, Sample, SimIo, SimModel};
