//! Physical parameters of the rack feeder (paper section 2), with validation.

use crate::error::ModelError;
use serde::{Deserialize, Serialize};

/// The physical parameters of the elastic multibody model, SI units, named
/// after the paper's symbols.
///
/// A `Params` value is always valid: construct it with [`Params::new`],
/// [`Params::lab_rig`] or [`Params::from_toml_str`], and change it with
/// [`Params::set`] / [`Params::with`], all of which validate (see
/// [`Params::validate`]).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Params {
    /// Carriage mass m_S \[kg\].
    pub m_S: f64,
    /// Cage mass m_K \[kg\] (including the payload).
    pub m_K: f64,
    /// Cage mass moment of inertia θ_K \[kg m²\].
    pub theta_K: f64,
    /// End mass at the beam tip m_E \[kg\].
    pub m_E: f64,
    /// Beam density ρ \[kg/m³\].
    pub rho: f64,
    /// Beam cross-sectional area A \[m²\].
    pub A: f64,
    /// Young's modulus E \[Pa\].
    pub E: f64,
    /// Second moment of area I_zB \[m⁴\].
    pub I_zB: f64,
    /// Beam length l \[m\].
    pub l: f64,
    /// Stiffness-proportional damping coefficient k_d \[s\] (eq. 6).
    pub k_d: f64,
    /// Time constant of the carriage's velocity loop T_1y \[s\] (eq. 9).
    pub T_1y: f64,
    /// Time constant of the cage's velocity loop T_1x \[s\] (eq. 14).
    pub T_1x: f64,
    /// Gravitational acceleration g \[m/s²\].
    pub g: f64,
}

/// Names of the parameters in declaration order (the TOML keys and the
/// Python attribute names).
pub const PARAM_NAMES: [&str; 13] = [
    "m_S", "m_K", "theta_K", "m_E", "rho", "A", "E", "I_zB", "l", "k_d", "T_1y", "T_1x", "g",
];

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
        Params {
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
        }
    }

    /// Builds and validates a parameter set (arguments in [`PARAM_NAMES`] order).
    #[allow(non_snake_case)]
    pub fn new(
        m_S: f64,
        m_K: f64,
        theta_K: f64,
        m_E: f64,
        rho: f64,
        A: f64,
        E: f64,
        I_zB: f64,
        l: f64,
        k_d: f64,
        T_1y: f64,
        T_1x: f64,
        g: f64,
    ) -> Result<Self, ModelError> {
        let p = Params {
            m_S,
            m_K,
            theta_K,
            m_E,
            rho,
            A,
            E,
            I_zB,
            l,
            k_d,
            T_1y,
            T_1x,
            g,
        };
        p.validate()?;
        Ok(p)
    }

    /// The values in [`PARAM_NAMES`] order.
    pub fn to_array(&self) -> [f64; 13] {
        [
            self.m_S,
            self.m_K,
            self.theta_K,
            self.m_E,
            self.rho,
            self.A,
            self.E,
            self.I_zB,
            self.l,
            self.k_d,
            self.T_1y,
            self.T_1x,
            self.g,
        ]
    }

    /// Builds and validates from values in [`PARAM_NAMES`] order.
    pub fn from_array(v: [f64; 13]) -> Result<Self, ModelError> {
        Params::new(
            v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8], v[9], v[10], v[11], v[12],
        )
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

    /// Checks every rule:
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
        for ((name, value), positive) in PARAM_NAMES
            .iter()
            .zip(self.to_array())
            .zip(STRICTLY_POSITIVE)
        {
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
                ("K22", crate::matrices::k22(self, kappa)),
                ("m22", crate::matrices::m22(self, kappa)),
                ("M12", crate::matrices::m12(self, kappa)),
                ("D22", crate::matrices::d22(self)),
                (
                    "M11",
                    self.m_S + self.rho * self.A * self.l + self.m_K + self.m_E,
                ),
            ];
            for (quantity, value) in checks {
                if !value.is_finite() {
                    return Err(ModelError::NonFiniteModel { quantity, value });
                }
            }
        }
        let k22_min = crate::matrices::k22(self, 1.0);
        if k22_min.is_nan() || k22_min <= 0.0 {
            return Err(ModelError::Buckling {
                kappa: 1.0,
                k22: k22_min,
            });
        }
        Ok(())
    }

    /// Parses and validates a TOML document with exactly the keys of
    /// [`PARAM_NAMES`] (unknown keys and missing fields are errors).
    pub fn from_toml_str(s: &str) -> Result<Self, ModelError> {
        let p: Params = toml::from_str(s).map_err(|e| ModelError::Toml(e.to_string()))?;
        p.validate()?;
        Ok(p)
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
