//! Online estimation of the drive lags T_1y (9) and T_1x (14): the estimator's settings.

use crate::error::ControlError;
use serde::{Deserialize, Serialize};

/// Settings of the online estimate of the drive lags
/// ([`DriveLagEstimator`](crate::drive_lag::DriveLagEstimator), applied while
/// the plan rests by [`DriveLagAdapter`](crate::drive_lag::DriveLagAdapter)).
/// The same settings serve both axes; ranges and thresholds are relative to
/// each axis' nominal lag.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriveLagSettings {
    /// Estimation on (off: the controller keeps its design lags).
    pub enabled: bool,
    /// Apply the carriage's lag T_1y (off: estimated, T_1y stays nominal).
    pub carriage: bool,
    /// Apply the cage's lag T_1x (off: estimated, T_1x stays nominal).
    pub cage: bool,
    /// Lower end of the plausible lag, a factor of the nominal value \[-\] (in (0, 1)).
    pub min_factor: f64,
    /// Upper end of the plausible lag, a factor of the nominal value \[-\] (> 1).
    pub max_factor: f64,
    /// Forgetting factor λ per sample of the recursive sums \[-\] (in (0, 1];
    /// 1 = no forgetting; memory ≈ t_s / (1 − λ)).
    pub forgetting: f64,
    /// Weight of the prior (the nominal lag), as an excitation
    /// ∫ (ẏ − mean ẏ)² dt \[m²/s\] (≥ 0).
    pub prior_weight: f64,
    /// The estimate is valid only if the measured velocity varied enough:
    /// ∫ (ẏ − mean ẏ)² dt over the (forgetting) window at least this
    /// \[m²/s\] (0.05 = half a second at ±0.3 m/s; ≥ 0).
    pub min_excitation: f64,
    /// The estimate is valid only after this many samples since the start.
    pub min_samples: usize,
    /// The estimate is valid only if its standard error is below this share
    /// of the nominal lag \[-\] (> 0).
    pub max_rel_std_error: f64,
    /// A new estimate is applied once the plan has rested this long \[s\] (≥ 0).
    pub settle: f64,
    /// A new estimate is applied only if it differs from the lag in use by
    /// more than this share of the nominal lag \[-\] (≥ 0).
    pub min_change: f64,
}

impl Default for DriveLagSettings {
    fn default() -> Self {
        DriveLagSettings {
            enabled: false,
            carriage: true,
            cage: true,
            min_factor: 0.5,
            max_factor: 2.0,
            forgetting: 1.0,
            prior_weight: 1e-3,
            min_excitation: 0.05,
            min_samples: 300,
            max_rel_std_error: 0.02,
            settle: 0.5,
            min_change: 0.01,
        }
    }
}

/// Ok if `ok`, else the error naming `field` with its `value` and `rule`.
fn check(
    ok: bool,
    field: &'static str,
    value: f64,
    rule: &'static str,
) -> Result<(), ControlError> {
    match ok {
        true => Ok(()),
        false => Err(ControlError::InvalidConfig { field, value, rule }),
    }
}

impl DriveLagSettings {
    /// Checks every rule; the error names the field and the value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let (lo, hi, l) = (self.min_factor, self.max_factor, self.forgetting);
        check(
            lo > 0.0 && lo < 1.0,
            "drive_lag.min_factor",
            lo,
            "in (0, 1)",
        )?;
        check(
            hi.is_finite() && hi > 1.0,
            "drive_lag.max_factor",
            hi,
            "finite and > 1",
        )?;
        check(l > 0.0 && l <= 1.0, "drive_lag.forgetting", l, "in (0, 1]")?;
        let non_negative = [
            ("drive_lag.prior_weight", self.prior_weight),
            ("drive_lag.min_excitation", self.min_excitation),
            ("drive_lag.settle", self.settle),
            ("drive_lag.min_change", self.min_change),
        ];
        for (field, v) in non_negative {
            check(v.is_finite() && v >= 0.0, field, v, "finite and >= 0")?;
        }
        let e = self.max_rel_std_error;
        check(
            e.is_finite() && e > 0.0,
            "drive_lag.max_rel_std_error",
            e,
            "finite and > 0",
        )
    }
}
