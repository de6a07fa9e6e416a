//! Controller configuration.

use crate::error::ControlError;
use mpc_core::{ArmijoConfig, MpcConfig};

/// How the horizontal prediction model is scheduled over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Scheduling {
    /// The model at the current measured κ for the whole horizon (the paper).
    #[default]
    Frozen,
    /// Each stage at the planned κ of its sample (κ along the trajectory).
    Planned,
}

/// How the continuous design model is discretised for the prediction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Discretization {
    /// Euler, eq. (42) (the paper).
    #[default]
    Euler,
    /// Exact zero-order hold.
    Zoh,
}

/// The initial input vector of each MPC sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WarmStart {
    /// (b) the reference input vector u^(d) from the feedforward (35)-(37).
    #[default]
    Reference,
    /// (a) the previous solution shifted by one sample with u_d appended (32).
    Shift,
}

/// How the reference input vector u^(d) and the desired state x_d are formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReferenceMethod {
    /// The paper: u_d from the feedforward gains (45)-(48), x_d from (49)-(53).
    #[default]
    Paper,
    /// Beyond the paper: the causal exact inverse of the design model (the
    /// beam's zero dynamics integrated along the trajectory). Consistent u_d
    /// and x_d, so the MPC does not act ahead of a move; the zero dynamics
    /// may leave the beam (not the cage) oscillating slightly after a move.
    Inverse,
    /// Beyond the paper: u_d from (45)-(48) as in the paper, but the terminal
    /// target of each sample is the prediction model's own response to
    /// u^(d) from the desired state x_d(t_k) (53) at the start of the
    /// horizon, x_T = x_{M}(x_d(t_k), u^(d)), instead of x_d(t_k + T_P).
    /// The MPC then corrects only the measured deviation from the desired
    /// state, never the inconsistency between the discrete prediction and
    /// the continuous (frozen-κ) reference, so it does not act ahead of a
    /// move and rests exactly when the plan rests.
    Anchored,
    /// Beyond the paper: the anchored target while the plan rests, the
    /// paper's x_d(t_k + T_P) in motion (it also corrects the sampled
    /// input's lag against the continuous reference, which tracks better
    /// under model error), blended linearly over the first horizon of each
    /// move: x_T = x_d(t_k + T_P) + w_k (x_anchored − x_d(t_k + T_P)) with
    /// w_k = max(0, 1 − s_k / M), s_k the samples since the plan last rested.
    Blended,
}

/// Configuration of the decentralised controller (section 3 and 4.4).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// Sampling time t_s \[s\].
    pub ts: f64,
    /// Prediction horizon M \[samples\] (T_P = M t_s).
    pub horizon: usize,
    /// The MPC's numerical settings (μ, η, Armijo, iterations, penalty bounds).
    pub mpc: MpcConfig,
    /// MPC on; off = feedforward u_d only (for comparison).
    pub mpc_enabled: bool,
    /// Scheduling of the prediction model.
    pub scheduling: Scheduling,
    /// Discretisation of the prediction model.
    pub discretization: Discretization,
    /// Warm start of the MPC.
    pub warm_start: WarmStart,
    /// How u^(d) and x_d are formed.
    pub reference: ReferenceMethod,
    /// The cage term of m22 in the design model (eq. 5 as printed, or from the energy).
    pub cage_inertia: rf_model::CageInertia,
    /// What the controller is fed with (full state, finite differences, Kalman).
    pub observer: crate::observer::ObserverKind,
    /// Noise levels of the Kalman observers.
    pub kalman: crate::observer::KalmanTuning,
    /// Proportional gain K_R of the vertical axis (16) \[1/s\].
    pub K_R: f64,
    /// Limit of the carriage's velocity command |v_S| \[m/s\].
    pub v_S_max: f64,
    /// Limit of the cage's velocity command |v_K| \[m/s\].
    pub v_K_max: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            ts: rf_model::TS_DEFAULT,
            horizon: 35,
            mpc: MpcConfig {
                mu: 1e-9,
                ..MpcConfig::default()
            },
            mpc_enabled: true,
            scheduling: Scheduling::Frozen,
            discretization: Discretization::Euler,
            warm_start: WarmStart::Reference,
            reference: ReferenceMethod::Paper,
            cage_inertia: rf_model::CageInertia::AsPrinted,
            observer: crate::observer::ObserverKind::State,
            kalman: crate::observer::KalmanTuning::default(),
            K_R: 20.0,
            v_S_max: 3.0,
            v_K_max: 2.5,
        }
    }
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ControlError {
    ControlError::InvalidConfig { field, value, rule }
}

impl ControllerConfig {
    /// Checks every rule (the MPC's own settings are checked by mpc-core too).
    pub fn validate(&self) -> Result<(), ControlError> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(bad("ts", self.ts, "finite and > 0 s"));
        }
        if self.horizon == 0 {
            return Err(bad("horizon", 0.0, ">= 1 sample"));
        }
        if !(self.K_R.is_finite() && self.K_R >= 0.0) {
            return Err(bad("K_R", self.K_R, "finite and >= 0 1/s"));
        }
        if !(self.v_S_max.is_finite() && self.v_S_max > 0.0) {
            return Err(bad("v_S_max", self.v_S_max, "finite and > 0 m/s"));
        }
        if !(self.v_K_max.is_finite() && self.v_K_max > 0.0) {
            return Err(bad("v_K_max", self.v_K_max, "finite and > 0 m/s"));
        }
        self.mpc.validate()?;
        Ok(())
    }

    /// Armijo backtracking with the default constants.
    pub fn default_armijo() -> ArmijoConfig {
        ArmijoConfig::default()
    }
}
