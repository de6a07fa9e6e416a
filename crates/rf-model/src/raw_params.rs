//! The plain record of the thirteen physical parameters, before validation.
//!
//! [`RawParams`] is what a parameter file or a caller supplies; only
//! `Params` (the `params` module, which validates on construction) is
//! accepted by the model. The model's closed-form coefficients read the fields of
//! this record, so they live apart from the validation that uses them.

use serde::{Deserialize, Serialize};

/// The physical parameters of the elastic multibody model as plain values,
/// SI units, named after the paper's symbols. Not validated: turn it into a
/// `Params` with `Params::try_from`.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawParams {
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

impl RawParams {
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

    /// The record with values in [`PARAM_NAMES`] order (not validated).
    pub fn from_array(v: [f64; 13]) -> Self {
        RawParams {
            m_S: v[0],
            m_K: v[1],
            theta_K: v[2],
            m_E: v[3],
            rho: v[4],
            A: v[5],
            E: v[6],
            I_zB: v[7],
            l: v[8],
            k_d: v[9],
            T_1y: v[10],
            T_1x: v[11],
            g: v[12],
        }
    }
}
