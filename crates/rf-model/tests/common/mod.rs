//! Settings shared by the integration tests.
#![allow(dead_code)]
use rf_model::truth::{Drive, TruthConfig};

/// An underdamped second-order carriage drive: ω = 2π · 15 rad/s, ζ = 0.4.
pub const DRIVE_15_HZ: Drive = Drive::SecondOrder {
    omega: 2.0 * std::f64::consts::PI * 15.0,
    zeta: 0.4,
};

/// The truth plant of `modes` Ritz functions on [`DRIVE_15_HZ`], otherwise
/// the defaults.
pub fn with_drive_15_hz(modes: usize) -> TruthConfig {
    TruthConfig {
        modes,
        drive: DRIVE_15_HZ,
        ..TruthConfig::default()
    }
}
