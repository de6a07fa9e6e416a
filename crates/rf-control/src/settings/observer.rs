//! What the controller is fed with, and the Kalman observers' noise levels.

use crate::error::ControlError;
use serde::{Deserialize, Serialize};

/// The largest measurement delay that can be compensated \[samples\].
pub const MAX_DELAY: usize = 16;

/// Which estimate the controller is fed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ObserverKind {
    /// The full state is measured (design-model plant with state sensors,
    /// or the truth plant's true state: an oracle for comparison).
    #[default]
    State,
    /// Measured positions and deflection; velocities by backward finite
    /// differences; no delay compensation (the paper's MPC as a user would
    /// first wire it up).
    FiniteDifference,
    /// [`KalmanObserver`](crate::observer::KalmanObserver): Kalman filter
    /// with disturbance state and delay compensation.
    Kalman,
    /// [`ModalKalmanObserver`](crate::modal_observer::ModalKalmanObserver):
    /// the same on a three-mode beam model; hands the MPC the first mode only.
    KalmanModal,
}

super::choices!(ObserverKind: State, FiniteDifference, Kalman, KalmanModal);

/// Noise levels of the Kalman filter (SI units, standard deviations).
///
/// The defaults suit the rig's sensors (σ 5 µm + 10 µm quantisation, gauge
/// σ 20 µm) and a model mismatch of the size of the comparison case; the
/// reasoning behind `q_higher_modes` is in docs/realistic-case-table.md.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanTuning {
    /// Carriage position measurement \[m\] (σ and quantisation combined).
    pub r_y_S: f64,
    /// Gauge deflection measurement \[m\].
    pub r_v_1: f64,
    /// Cage height measurement \[m\].
    pub r_x_K: f64,
    /// Process noise on the carriage acceleration \[m/s²\].
    pub q_y_S_ddot: f64,
    /// Process noise on the deflection acceleration \[m/s²\].
    pub q_v_1_ddot: f64,
    /// Random walk of the input disturbance \[m/s per √s\].
    pub q_d: f64,
    /// Process noise on the accelerations of the second and higher Ritz
    /// coordinates of the modal observer \[m/s²\]. Larger than
    /// `q_v_1_ddot` on purpose: the observer's model of the higher modes is
    /// the least certain part (their frequencies move most with m_K and E).
    pub q_higher_modes: f64,
    /// Process noise on the cage's vertical acceleration \[m/s²\].
    pub q_x_K_ddot: f64,
}

impl Default for KalmanTuning {
    fn default() -> Self {
        KalmanTuning {
            r_y_S: (5e-6f64.powi(2) + 1e-10 / 12.0).sqrt(),
            r_v_1: 20e-6,
            r_x_K: (5e-6f64.powi(2) + 1e-10 / 12.0).sqrt(),
            q_y_S_ddot: 2.0,
            q_v_1_ddot: 20.0,
            q_d: 0.05,
            q_higher_modes: 200.0,
            q_x_K_ddot: 2.0,
        }
    }
}

impl KalmanTuning {
    /// Checks that every noise level is finite and > 0.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (field, v) in super::dotted!(self, "kalman":
            r_y_S, r_v_1, r_x_K, q_y_S_ddot, q_v_1_ddot, q_d, q_higher_modes, q_x_K_ddot
        ) {
            if !(v.is_finite() && v > 0.0) {
                return Err(ControlError::InvalidConfig {
                    field,
                    value: v,
                    rule: "finite and > 0",
                });
            }
        }
        Ok(())
    }
}
