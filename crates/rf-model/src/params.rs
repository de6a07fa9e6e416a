//! Physical parameters of the rack feeder (paper section 2), with validation.

use crate::coefficients::{d22, k22, m11, m12, m22, CageInertia};
use crate::error::ModelError;
use crate::raw_params::{RawParams, PARAM_NAMES};
use serde::{Deserialize, Serialize};
use std::ops::Deref;

/// The physical parameters of the elastic multibody model, SI units, named
/// after the paper's symbols: a [`RawParams`] record that passed
/// [`Params::validate`].
///
/// A `Params` value is always valid. Construct it with [`Params::lab_rig`],
/// [`Params::industrial_mast`],
/// [`Params::from_toml_str`], [`Params::from_array`] or `Params::try_from(raw)`
/// (a [`RawParams`] literal names every field),
/// and change it with [`Params::set`] / [`Params::with`], all of which
/// validate; deserialisation (serde) validates too. The fields are read
/// through [`Deref`] (`p.m_K`), they cannot be assigned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RawParams", into = "RawParams")]
pub struct Params(RawParams);

impl Deref for Params {
    type Target = RawParams;
    fn deref(&self) -> &RawParams {
        &self.0
    }
}

impl TryFrom<RawParams> for Params {
    type Error = ModelError;
    fn try_from(raw: RawParams) -> Result<Self, ModelError> {
        check(&raw)?;
        Ok(Params(raw))
    }
}

impl From<Params> for RawParams {
    fn from(p: Params) -> RawParams {
        p.0
    }
}

/// Which parameters must be strictly positive (the others must be >= 0).
const STRICTLY_POSITIVE: [bool; 13] = [
    true, true, false, false, true, true, true, true, true, false, true, true, true,
];

impl Params {
    /// A representative laboratory rack feeder. **Representative, not measured**:
    /// the paper publishes no numbers; this set is chosen so that the model
    /// shows the behaviour the paper describes (first bending mode of the
    /// velocity-controlled horizontal axis ≈ 3.83 Hz at κ = 0, 2.98 Hz at
    /// κ = 0.5, 2.33 Hz at κ = 1, damping ratio ≈ 0.3-0.5 %).
    pub const fn lab_rig() -> Self {
        Params(RawParams {
            m_S: 25.0,
            m_K: 6.0,
            theta_K: 0.08,
            m_E: 3.0,
            rho: 2700.0,
            A: 6.0e-4,
            E: 7.0e10,
            I_zB: 6.0e-8,
            l: 1.8,
            k_d: 4.0e-4,
            T_1y: 0.020,
            T_1x: 0.025,
            g: 9.81,
        })
    }

    /// A representative industrial stacker crane with a 30 m mast.
    /// **Representative, not measured**: chosen from the orders of magnitude
    /// of single-mast high-bay rack feeders (steel box-section mast, ≈ 196 kg/m;
    /// 6 t travelling unit; 1.2 t lifting carriage without payload, which may
    /// double it; drives with lags of tens of milliseconds) so that the design
    /// model's first bending mode (velocity-controlled horizontal axis) is
    /// ≈ 1.14 Hz at κ = 0, 1.02 Hz at κ = 0.5 and 0.88 Hz at κ = 1 with a
    /// damping ratio ≈ 0.8-1.1 %. Its kinematic limits are
    /// `rf_traj::Limits::INDUSTRIAL` (4 m/s horizontally).
    pub const fn industrial_mast() -> Self {
        Params(RawParams {
            m_S: 6000.0,
            m_K: 1200.0,
            theta_K: 400.0,
            m_E: 400.0,
            rho: 7850.0,
            A: 0.025,
            E: 2.1e11,
            I_zB: 4.0e-3,
            l: 30.0,
            k_d: 3.0e-3,
            T_1y: 0.080,
            T_1x: 0.060,
            g: 9.81,
        })
    }

    /// Builds and validates from values in [`PARAM_NAMES`] order.
    pub fn from_array(v: [f64; 13]) -> Result<Self, ModelError> {
        Params::try_from(RawParams::from_array(v))
    }

    /// The value of the parameter called `name` (a [`PARAM_NAMES`] entry).
    pub fn get(&self, name: &str) -> Option<f64> {
        PARAM_NAMES
            .iter()
            .position(|n| *n == name)
            .map(|i| self.to_array()[i])
    }

    /// A validated copy with the parameter `name` set to `value`.
    pub fn with(&self, name: &str, value: f64) -> Result<Self, ModelError> {
        let i = PARAM_NAMES
            .iter()
            .position(|n| *n == name)
            .ok_or(ModelError::InvalidArgument {
                name: "parameter name",
                value: f64::NAN,
                reason: "unknown parameter (expected one of m_S, m_K, theta_K, m_E, rho, A, E, I_zB, l, k_d, T_1y, T_1x, g)",
            })?;
        let mut v = self.to_array();
        v[i] = value;
        Params::from_array(v)
    }

    /// Sets the parameter `name` to `value` in place; on error `self` is unchanged.
    pub fn set(&mut self, name: &str, value: f64) -> Result<(), ModelError> {
        *self = self.with(name, value)?;
        Ok(())
    }

    /// The plain record of the values.
    pub fn raw(&self) -> RawParams {
        self.0
    }

    /// Checks every rule (always `Ok` for a `Params`, which cannot be built
    /// otherwise; [`Params::try_from`] applies the same check to a [`RawParams`]):
    /// - all values finite;
    /// - m_S, m_K, ρ, A, E, I_zB, l, T_1y, T_1x, g > 0;
    /// - θ_K, m_E, k_d >= 0;
    /// - the model's matrices are finite (no overflow from extreme magnitudes);
    /// - the beam does not buckle: K22(κ) of eq. (7) > 0 for every κ in \[0, 1\].
    ///
    /// K22 is monotonically decreasing in κ: the κ-dependent term of (7) is
    /// (3 m_K g / l) f(κ) with f(κ) = κ³(1 + 3κ²/20 − 3κ/4) and
    /// f'(κ) = 3κ²(1 − κ/2)² >= 0, so its minimum over \[0, 1\] is K22(1).
    pub fn validate(&self) -> Result<(), ModelError> {
        check(&self.0)
    }

    /// Parses and validates a TOML document with exactly the keys of
    /// [`PARAM_NAMES`] (unknown keys and missing fields are errors).
    pub fn from_toml_str(s: &str) -> Result<Self, ModelError> {
        let raw: RawParams = toml::from_str(s).map_err(|e| ModelError::Toml(e.to_string()))?;
        Params::try_from(raw)
    }

    /// A TOML document with one key per parameter (SI units).
    pub fn to_toml_string(&self) -> String {
        let mut out = String::from("# rackfeeder parameters, SI units\n");
        for (name, value) in PARAM_NAMES.iter().zip(self.to_array()) {
            // `{:?}` prints the shortest representation that round-trips exactly.
            out.push_str(&format!("{name} = {value:?}\n"));
        }
        out
    }
}

impl Default for Params {
    fn default() -> Self {
        Params::lab_rig()
    }
}

/// The rules of [`Params::validate`] on a plain record.
fn check(p: &RawParams) -> Result<(), ModelError> {
    for ((name, value), positive) in PARAM_NAMES.iter().zip(p.to_array()).zip(STRICTLY_POSITIVE) {
        if !value.is_finite() {
            return Err(ModelError::InvalidParameter {
                name,
                value,
                rule: "finite",
            });
        }
        if positive && value <= 0.0 {
            return Err(ModelError::InvalidParameter {
                name,
                value,
                rule: "> 0",
            });
        }
        if !positive && value < 0.0 {
            return Err(ModelError::InvalidParameter {
                name,
                value,
                rule: ">= 0",
            });
        }
    }
    for kappa in [0.0, 1.0] {
        let checks = [
            ("K22", k22(p, kappa)),
            ("m22", m22(p, kappa, CageInertia::AsPrinted)),
            ("M12", m12(p, kappa)),
            ("D22", d22(p)),
            ("M11", m11(p)),
        ];
        for (quantity, value) in checks {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteModel { quantity, value });
            }
        }
    }
    let k22_min = k22(p, 1.0);
    if k22_min.is_nan() || k22_min <= 0.0 {
        return Err(ModelError::Buckling {
            kappa: 1.0,
            k22: k22_min,
        });
    }
    Ok(())
}
