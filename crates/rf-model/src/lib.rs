//! # rf-model: the physics of a high-speed rack feeder
//!
//! The κ-scheduled elastic multibody design model of "Model Predictive
//! Trajectory Control for High-Speed Rack Feeders" (section 2 and 4.4):
//! a carriage (m_S) driven along the rack, an elastic Bernoulli beam (ρ, A,
//! E, I_zB, l) with one Ritz function (2), a cage (m_K, θ_K) at the height
//! x_K = κ l and an end mass m_E at the tip. Both drives are
//! velocity-controlled (first-order lags T_1y, T_1x).
//!
//! - [`raw_params`]: [`RawParams`], the plain record of the parameters.
//! - [`coefficients`]: the closed forms M11, M12, m22, D22, K22 (5)-(7) and
//!   the Ritz function (2); [`CageInertia`], the choice of m22's cage term.
//! - [`params`]: [`Params`], a validated [`RawParams`], and TOML (strings
//!   only: this crate does no I/O).
//! - [`matrices`]: [`DesignModel`] (parameters and cage term) with M, D, K
//!   (5)-(7), M_y, D_y (10)-(11), A_y, b_y (13), c_y (43), A_x, b_x (15)
//!   and the first mode.
//! - [`discretize`]: Euler (42) and the exact zero-order hold.
//! - [`feedforward`]: [`DesignModel`]'s transfer function (44), feedforward
//!   gains (45)-(47), desired state and input (48)-(53).
//! - [`plant`]: the design model as a simulated plant (RK4 between samples).
//! - [`truth`]: the truth plant (N Ritz functions, moving-cage terms kept).
//! - [`sensors`]: the rig's sensors (noise, quantisation, delay) and
//!   [`SensedPlant`].
//!
//! SI units throughout. Nothing here allocates after construction.

// The physics follows the paper's symbols (m_S, T_1y, I_zB, A, E ...).
#![allow(non_snake_case)]

pub mod coefficients;
pub mod discretize;
pub mod error;
pub mod feedforward;
pub mod matrices;
pub mod params;
pub mod plant;
pub mod raw_params;
pub mod sensors;
pub mod truth;

pub use coefficients::CageInertia;
pub use discretize::Discretization;
pub use error::ModelError;
pub use feedforward::{DesiredState, DesiredStateMap, TransferFunction};
pub use matrices::{DesignModel, HorizontalModel};
pub use params::Params;
pub use raw_params::{RawParams, PARAM_NAMES};
pub use sensors::{ChannelNoise, Measurement, SensedPlant, SensorConfig, SensorInput, Sensors};
pub use truth::{
    BeamMatrices, DeflectionShape, Drive, RitzBasis, TruthConfig, TruthPlant, TruthState, MAX_MODES,
};

/// The default sampling time of the control loop, t_s = 3 ms \[s\].
pub const TS_DEFAULT: f64 = 0.003;
