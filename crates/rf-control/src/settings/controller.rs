//! The controller's settings (section 3 and 4.4) and its two presets.

use super::law::{FlatnessTuning, HorizontalLaw, LqrTuning};
use super::observer::{KalmanTuning, ObserverKind};
use crate::error::ControlError;
use mpc_core::{ArmijoConfig, BoundTreatment, MpcConfig};
use rf_model::CageInertia;
use serde::{Deserialize, Serialize};

/// How the horizontal prediction model is scheduled over the horizon.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheduling {
    /// The model at the current measured κ for the whole horizon (the paper).
    #[default]
    Frozen,
    /// Each stage at the planned κ of its sample (κ along the trajectory).
    Planned,
}

/// How the continuous design model is discretised for the prediction.
pub use rf_model::Discretization;

/// The initial input vector of each MPC sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WarmStart {
    /// (b) the reference input vector u^(d) from the feedforward (35)-(37).
    #[default]
    Reference,
    /// (a) the previous solution shifted by one sample with u_d appended (32).
    Shift,
}

/// The MPC's terminal target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceMethod {
    /// The paper: u_d from the feedforward gains (45)-(48), target x_d(t_k + T_P) (49)-(53).
    #[default]
    Paper,
    /// Beyond the paper: u_d as in the paper; while the plan rests the
    /// target is the prediction model's own response to u^(d) from the
    /// desired state x_d(t_k) at the start of the horizon (so the MPC
    /// corrects only the measured deviation and rests exactly when the plan
    /// rests), in motion the paper's x_d(t_k + T_P), blended linearly over
    /// the first horizon of each move: x_T = x_d(t_k + T_P) + w_k (x_a − x_d(t_k + T_P)),
    /// w_k = max(0, 1 − s_k / M), s_k the samples since the plan last rested.
    Blended,
}

super::choices!(Scheduling: Frozen, Planned);
super::choices!(Discretization: Euler, Zoh);
super::choices!(WarmStart: Reference, Shift);
super::choices!(ReferenceMethod: Paper, Blended);
super::choices!(CageInertia: AsPrinted, FromEnergy);
super::choices!(BoundTreatment: Penalty, ActiveSet);

/// A named set of tuned settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// [`ControllerConfig::paper`].
    Paper,
    /// [`ControllerConfig::robust`].
    Robust,
}

super::choices!(Preset: Paper, Robust);

impl Preset {
    /// The preset's settings.
    pub fn config(self) -> ControllerConfig {
        match self {
            Preset::Paper => ControllerConfig::paper(),
            Preset::Robust => ControllerConfig::robust(),
        }
    }
}

/// Settings of the decentralised controller (section 3 and 4.4).
///
/// One flat set of keys, spelled the same in Rust, in the daemon's
/// `[controller]` table and in Python's `rackfeeder.ControllerConfig`. The
/// MPC's numerical settings (`mu` … `active_set_passes`) become an
/// [`MpcConfig`] through [`ControllerConfig::mpc_config`].
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Sampling time t_s \[s\].
    pub ts: f64,
    /// Prediction horizon M \[samples\] (T_P = M t_s).
    pub horizon: usize,
    /// The MPC's horizon while the plan rests over the whole horizon M
    /// (disturbance rejection at rest, Fig. 8) \[samples\]; 0: M always. In
    /// 1..=M with `warm_start = "reference"`.
    pub rest_horizon: usize,
    /// The rest horizon is used only while the beam is deflected: from a
    /// cycle whose estimated |v_1| reaches this, for one horizon M
    /// \[m\] (≥ 0; 0: whenever the plan rests). A quiet beam at rest is
    /// held by the full horizon, whose position loop is the more tolerant
    /// of model error.
    pub rest_deflection: f64,
    /// Regularisation μ of (29).
    pub mu: f64,
    /// Step width η of (31), in (0, 1].
    pub eta: f64,
    /// Armijo backtracking on (22) with mpc-core's default constants.
    pub armijo: bool,
    /// Gauss-Newton iterations per sample (paper: 1).
    pub iterations: u32,
    /// Lower bound of the penalty (40) on v_S \[m/s\], or none.
    pub u_min: Option<f64>,
    /// Upper bound of the penalty (40) on v_S \[m/s\], or none.
    pub u_max: Option<f64>,
    /// Weight w of the penalties g1, g2 (40).
    pub penalty_weight: f64,
    /// How `u_min`/`u_max` act: the penalty (40)-(41) (the paper, soft) or
    /// hard bounds by active-set passes in the N × N system.
    pub bounds: BoundTreatment,
    /// The most active-set passes per Gauss-Newton step (`bounds = "active_set"`).
    pub active_set_passes: u32,
    /// The horizontal control law (the MPC, or a peer for comparison).
    pub law: HorizontalLaw,
    /// Weights of the LQR with preview (`law = "lqr_preview"`).
    pub lqr: LqrTuning,
    /// Gains of the flatness-based 2-DOF law (`law = "flatness"`).
    pub flatness: FlatnessTuning,
    /// The QP solver's tolerances and iteration cap (`law = "qp_mpc"`,
    /// whose cost weights are `lqr`'s and horizon is `horizon`).
    pub qp_mpc: qp_mpc::QpSettings,
    /// Scheduling of the prediction model.
    pub scheduling: Scheduling,
    /// Discretisation of the prediction model.
    pub discretization: Discretization,
    /// Warm start of the MPC.
    pub warm_start: WarmStart,
    /// The MPC's terminal target.
    pub reference: ReferenceMethod,
    /// The cage term of m22 in the design model (eq. 5 as printed, or from the energy).
    pub cage_inertia: CageInertia,
    /// What the controller is fed with (full state, finite differences, Kalman).
    pub observer: ObserverKind,
    /// The measurement delay the Kalman observers compensate \[samples\];
    /// none = the simulated plant's delay (0 on the daemon's UDP backend).
    pub delay_steps: Option<usize>,
    /// Noise levels of the Kalman observers.
    pub kalman: KalmanTuning,
    /// Online adaptation of the design model's cage mass (off by default).
    pub adaptation: super::AdaptationSettings,
    /// Online estimation of the drive lags T_1y, T_1x (off by default).
    pub drive_lag: super::DriveLagSettings,
    /// Input shaping of the planned horizontal moves (none: the paper's reference).
    pub shaper: super::ShaperKind,
    /// The κ of a move whose first mode the shaper is tuned to.
    pub shaper_kappa: super::ShaperKappa,
    /// Proportional gain K_R of the vertical axis (16) \[1/s\].
    pub K_R: f64,
    /// Limit of the carriage's velocity command |v_S| \[m/s\].
    pub v_S_max: f64,
    /// Limit of the cage's velocity command |v_K| \[m/s\].
    pub v_K_max: f64,
}

impl Default for ControllerConfig {
    /// The paper's controller, [`ControllerConfig::paper`].
    fn default() -> Self {
        let mpc = MpcConfig::default();
        ControllerConfig {
            ts: rf_model::TS_DEFAULT,
            horizon: 35,
            rest_horizon: 0,
            rest_deflection: 0.0,
            mu: 1e-9,
            eta: mpc.eta,
            armijo: false,
            iterations: mpc.iterations,
            u_min: None,
            u_max: None,
            penalty_weight: mpc.penalty_weight,
            bounds: mpc.bounds,
            active_set_passes: mpc.active_set_passes,
            law: HorizontalLaw::Mpc,
            lqr: LqrTuning::default(),
            flatness: FlatnessTuning::default(),
            qp_mpc: qp_mpc::QpSettings::default(),
            scheduling: Scheduling::Frozen,
            discretization: Discretization::Euler,
            warm_start: WarmStart::Reference,
            reference: ReferenceMethod::Paper,
            cage_inertia: CageInertia::AsPrinted,
            observer: ObserverKind::State,
            delay_steps: None,
            kalman: KalmanTuning::default(),
            adaptation: super::AdaptationSettings::default(),
            drive_lag: super::DriveLagSettings::default(),
            shaper: super::ShaperKind::None,
            shaper_kappa: super::ShaperKappa::End,
            K_R: 20.0,
            v_S_max: 3.0,
            v_K_max: 2.5,
        }
    }
}

fn bad(field: &'static str, value: f64, rule: &'static str) -> ControlError {
    ControlError::InvalidConfig { field, value, rule }
}

/// The longest horizon accepted \[samples\].
pub const MAX_HORIZON: usize = 1000;

impl ControllerConfig {
    /// The paper's controller (section 4.4): M = 35, μ = 1e-9, η = 1, one
    /// Gauss-Newton step, frozen κ, Euler, the paper's reference, m22 as
    /// printed, the full state measured. The reproduction of the paper's
    /// figures, on the design plant with a measured state.
    pub fn paper() -> Self {
        ControllerConfig::default()
    }

    /// Today's best setting for the rig's sensors on the truth plant: the
    /// three-mode Kalman observer with delay compensation, the
    /// energy-consistent design model, the blended target, M = 50, η = 0.5,
    /// μ = 1e-5; it stays bounded over the mismatch box m_K ±25 %, E ±5 %,
    /// T_1y ±10 % (docs/realistic-case-table.md, row 3d of docs/comparison.md).
    pub fn robust() -> Self {
        ControllerConfig {
            horizon: 50,
            mu: 1e-5,
            eta: 0.5,
            reference: ReferenceMethod::Blended,
            cage_inertia: CageInertia::FromEnergy,
            observer: ObserverKind::KalmanModal,
            ..ControllerConfig::default()
        }
    }

    /// The MPC's numerical settings.
    pub fn mpc_config(&self) -> MpcConfig {
        MpcConfig {
            mu: self.mu,
            eta: self.eta,
            armijo: self.armijo.then(ArmijoConfig::default),
            iterations: self.iterations,
            u_min: self.u_min,
            u_max: self.u_max,
            penalty_weight: self.penalty_weight,
            bounds: self.bounds,
            active_set_passes: self.active_set_passes,
        }
    }

    /// Checks every rule; the error names the field and the value.
    pub fn validate(&self) -> Result<(), ControlError> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(bad("ts", self.ts, "finite and > 0 s"));
        }
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(bad("horizon", self.horizon as f64, "in 1..=1000 samples"));
        }
        if self.rest_horizon > self.horizon {
            return Err(bad(
                "rest_horizon",
                self.rest_horizon as f64,
                "0 or in 1..=horizon samples",
            ));
        }
        if !(self.rest_deflection.is_finite() && self.rest_deflection >= 0.0) {
            return Err(bad(
                "rest_deflection",
                self.rest_deflection,
                "finite and >= 0 m",
            ));
        }
        if self.rest_horizon > 0 && self.warm_start == WarmStart::Shift {
            return Err(bad(
                "rest_horizon",
                self.rest_horizon as f64,
                "0 with warm_start = \"shift\"",
            ));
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
        if let Some(d) = self.delay_steps {
            if d > super::observer::MAX_DELAY {
                return Err(bad(
                    "delay_steps",
                    d as f64,
                    "<= 16 samples for the observer's delay compensation",
                ));
            }
        }
        self.kalman.validate()?;
        self.lqr.validate()?;
        self.flatness.validate()?;
        self.qp_mpc.validate().map_err(|e| match e {
            qp_mpc::QpError::InvalidSetting { field, value, rule } => bad(field, value, rule),
            other => other.into(),
        })?;
        self.adaptation.validate()?;
        self.drive_lag.validate()?;
        self.mpc_config().validate()?;
        Ok(())
    }
}
