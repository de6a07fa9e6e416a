//! Which horizontal control law runs, and the tuning of the laws other than
//! the MPC. Every law shares the estimator, the design model, the reference
//! (u_d, x_d, target) and the vertical channel (16); only v_S differs.

use crate::error::ControlError;
use serde::{Deserialize, Serialize};

/// The horizontal control law: what turns the estimate and the reference
/// into the carriage command v_S. `scheduling`, `warm_start`, `bounds` and the
/// MPC's numerical settings (`mu` … `active_set_passes`) act on the MPC only;
/// the LQR uses the model at the measured κ with `discretization` and
/// `cage_inertia`; the QP-MPC the same model, at the measured κ or (with
/// `scheduling = "planned"`) at the planned κ of each stage; every law is
/// limited to `v_S_max`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HorizontalLaw {
    /// The terminal-state MPC of mpc-core (the paper, section 3.2).
    #[default]
    Mpc,
    /// Infinite-horizon LQR gain on the deviation from x_d plus a preview of
    /// the reference over the horizon, on the discrete model at the measured
    /// κ, the Riccati solution interpolated on a κ grid ([`LqrTuning`]).
    LqrPreview,
    /// Industrial practice: the energy-model feedforward u_d plus a PI on the
    /// carriage position and optional gauge damping ([`FlatnessTuning`]).
    #[serde(rename = "flatness")]
    Flatness2Dof,
    /// The feedforward u_d alone (no horizontal feedback).
    FeedforwardOnly,
    /// QP-MPC: the LQR with preview's tracking cost over the whole horizon
    /// (weights [`LqrTuning`], DARE terminal weight) with the hard bounds
    /// |v_S| ≤ v_S_max on every input of the horizon, solved by Clarabel
    /// ([`qp_mpc::QpSettings`] in `qp_mpc`; [`crate::qp_mpc`]).
    QpMpc,
}

super::choices!(HorizontalLaw: Mpc, LqrPreview, Flatness2Dof, FeedforwardOnly, QpMpc);

/// An error naming the first of `fields` that is not finite and ≥ 0.
fn nonnegative(fields: &[(&'static str, f64)]) -> Result<(), ControlError> {
    match fields.iter().find(|(_, v)| !(v.is_finite() && *v >= 0.0)) {
        Some(&(field, value)) => Err(ControlError::InvalidConfig {
            field,
            value,
            rule: "finite and >= 0",
        }),
        None => Ok(()),
    }
}

/// Weights of [`HorizontalLaw::LqrPreview`]: the stage cost
/// e' diag(q) e + r (v_S − u_d)², e = x − x_d with x = (y_S, v_1, ẏ_S, v̇_1).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LqrTuning {
    /// Weight on the carriage position error \[1/m²\].
    pub q_y_S: f64,
    /// Weight on the tip deflection error \[1/m²\].
    pub q_v_1: f64,
    /// Weight on the carriage velocity error \[s²/m²\].
    pub q_y_S_dot: f64,
    /// Weight on the deflection rate error \[s²/m²\].
    pub q_v_1_dot: f64,
    /// Weight on the input deviation v_S − u_d \[s²/m²\].
    pub r: f64,
    /// Points of the uniform κ grid on \[0, 1\] the Riccati solution is
    /// computed at (interpolated linearly in between).
    pub kappa_points: usize,
}

impl Default for LqrTuning {
    /// Bryson's rule: 1 mm position and deflection, 10 mm/s velocity
    /// errors against a 0.1 m/s input deviation.
    fn default() -> Self {
        LqrTuning {
            q_y_S: 1e6,
            q_v_1: 1e6,
            q_y_S_dot: 1e4,
            q_v_1_dot: 1e4,
            r: 100.0,
            kappa_points: 11,
        }
    }
}

impl LqrTuning {
    /// Checks every weight (finite, ≥ 0; r > 0) and the grid (2..=101 points).
    pub fn validate(&self) -> Result<(), ControlError> {
        nonnegative(&super::dotted!(self, "lqr": q_y_S, q_v_1, q_y_S_dot, q_v_1_dot))?;
        if !(self.r.is_finite() && self.r > 0.0) {
            return Err(ControlError::InvalidConfig {
                field: "lqr.r",
                value: self.r,
                rule: "finite and > 0",
            });
        }
        if !(2..=101).contains(&self.kappa_points) {
            return Err(ControlError::InvalidConfig {
                field: "lqr.kappa_points",
                value: self.kappa_points as f64,
                rule: "in 2..=101",
            });
        }
        Ok(())
    }
}

/// Gains of [`HorizontalLaw::Flatness2Dof`]:
/// v_S = u_d + k_p e + k_i ∫e dt − k_v1 (v̇_1 − v̇_1d), e = y_Sd − y_S.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlatnessTuning {
    /// Proportional gain on the carriage position error \[1/s\].
    pub k_p: f64,
    /// Integral gain \[1/s²\] (0 = P only).
    pub k_i: f64,
    /// Gauge damping: gain on the first mode's deflection-rate error \[-\] (0 = off).
    pub k_v1: f64,
}

impl Default for FlatnessTuning {
    fn default() -> Self {
        FlatnessTuning {
            k_p: 10.0,
            k_i: 20.0,
            k_v1: 0.0,
        }
    }
}

impl FlatnessTuning {
    /// Checks that every gain is finite and ≥ 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        nonnegative(&super::dotted!(self, "flatness": k_p, k_i, k_v1))
    }
}
