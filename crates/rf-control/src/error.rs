//! The error type of the controller and the closed-loop simulation.

use thiserror::Error;

/// Everything that can go wrong when configuring or running the controller.
#[derive(Debug, Error)]
pub enum ControlError {
    /// A configuration value violates its rule.
    #[error("invalid controller configuration: {field} = {value} (must be {rule})")]
    InvalidConfig {
        field: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// The physics rejected a value (parameters, κ, a plant state).
    #[error(transparent)]
    Model(#[from] rf_model::ModelError),
    /// The MPC step failed.
    #[error("MPC step: {0}")]
    Mpc(#[from] mpc_core::MpcError),
    /// The QP-MPC's problem or solve failed (`law = "qp_mpc"`).
    #[error("QP-MPC: {0}")]
    Qp(#[from] qp_mpc::QpError),
    /// The trajectory is unusable.
    #[error("trajectory: {0}")]
    Trajectory(#[from] rf_traj::TrajError),
    /// The planned cage height leaves the beam.
    #[error(
        "the planned cage height x_Kd = {x_K} m at t = {t} s is outside the beam [0, l = {l}] m"
    )]
    PlannedHeightOutsideBeam { t: f64, x_K: f64, l: f64 },
    /// A measured value is NaN or infinite.
    #[error("measurement {field} = {value} is not finite")]
    NonFiniteMeasurement { field: &'static str, value: f64 },
    /// The measured cage height gives κ outside [0, 1].
    #[error("measured cage height x_K = {x_K} m gives kappa = {kappa} outside [0, 1]")]
    MeasuredKappaOutOfRange { x_K: f64, kappa: f64 },
}
