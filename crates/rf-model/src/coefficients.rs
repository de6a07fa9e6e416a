//! The closed-form coefficients of the κ-scheduled design model, eq. (1),
//! (2) and (5)-(7), on the plain parameter record. Everything else in the
//! crate (validation, matrices, feedforward) is built from these.

use crate::error::ModelError;
use crate::raw_params::RawParams;

/// Checks that κ is finite and in \[0, 1\] (eq. 1).
pub fn check_kappa(kappa: f64) -> Result<(), ModelError> {
    if kappa.is_finite() && (0.0..=1.0).contains(&kappa) {
        Ok(())
    } else {
        Err(ModelError::InvalidKappa(kappa))
    }
}

/// The Ritz function (2) at the cage height, v̄_1(κ l) = κ²(3 − κ)/2 \[-\]:
/// the cage's share of the tip deflection, and the second entry of c_y (43).
pub fn ritz_at_cage(kappa: f64) -> f64 {
    0.5 * kappa * kappa * (3.0 - kappa)
}

/// Which cage term the generalised beam mass m22 uses.
///
/// The paper prints m22 of eq. (5) with m_K κ²(3 − κ)²/4. The kinetic
/// energy of the cage, ½ m_K (ẏ_S + v̄₁(κl) v̇₁)², with the Ritz function (2)
/// gives m_K v̄₁(κl)² = m_K κ⁴(3 − κ)²/4 instead (as M12 and c_y (43) do).
/// Both agree at κ = 0 and κ = 1; at κ = 0.5 the first mode differs by
/// ~19 % (2.98 Hz printed, 3.54 Hz from the energy). `AsPrinted` is the
/// default: the project's reference figures are the paper's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum CageInertia {
    /// m_K κ²(3 − κ)²/4, eq. (5) as printed. Spelled `"paper"` in settings.
    #[default]
    #[serde(rename = "paper")]
    AsPrinted,
    /// m_K κ⁴(3 − κ)²/4, consistent with the energies (and the truth plant).
    /// Spelled `"energy"` in settings.
    #[serde(rename = "energy")]
    FromEnergy,
}

/// The carriage-row mass M11 = m_S + ρ A l + m_K + m_E of eq. (5) \[kg\].
pub fn m11(p: &RawParams) -> f64 {
    p.m_S + p.rho * p.A * p.l + p.m_K + p.m_E
}

/// The coupling mass M12 = M21 of eq. (5) \[kg\].
pub fn m12(p: &RawParams, kappa: f64) -> f64 {
    0.375 * p.rho * p.A * p.l + p.m_K * ritz_at_cage(kappa) + p.m_E
}

/// The generalised beam mass m22 of eq. (5) with the chosen cage term, see
/// [`CageInertia`] \[kg\].
pub fn m22(p: &RawParams, kappa: f64, cage: CageInertia) -> f64 {
    let k2 = kappa * kappa;
    let cage_k = match cage {
        CageInertia::AsPrinted => k2,
        CageInertia::FromEnergy => k2 * k2,
    };
    33.0 / 140.0 * p.rho * p.A * p.l
        + 6.0 * p.rho * p.I_zB / (5.0 * p.l)
        + 0.25 * p.m_K * cage_k * (3.0 - kappa).powi(2)
        + 9.0 * p.theta_K * k2 / (p.l * p.l) * (1.0 - kappa + 0.25 * k2)
        + p.m_E
}

/// The generalised damping D22 = 3 k_d E I_zB / l³ of eq. (6) \[N s/m\].
pub fn d22(p: &RawParams) -> f64 {
    3.0 * p.k_d * p.E * p.I_zB / p.l.powi(3)
}

/// The generalised stiffness K22(κ) of eq. (7) \[N/m\]: bending stiffness
/// reduced by the geometric stiffness of the beam's weight, the cage and the
/// end mass. Monotonically decreasing in κ (shown with `Params::validate`,
/// which checks K22(1) > 0).
pub fn k22(p: &RawParams, kappa: f64) -> f64 {
    3.0 * p.E * p.I_zB / p.l.powi(3)
        - 0.375 * p.rho * p.A * p.g
        - 3.0 * p.m_K * p.g * kappa.powi(3) / p.l * (1.0 + 0.15 * kappa * kappa - 0.75 * kappa)
        - 6.0 * p.m_E * p.g / (5.0 * p.l)
}

impl CageInertia {
    /// The names of the variants on the settings surfaces (Python, TOML),
    /// in variant order: `"paper"` is [`AsPrinted`](Self::AsPrinted),
    /// `"energy"` is [`FromEnergy`](Self::FromEnergy).
    pub const NAMES: [&'static str; 2] = ["paper", "energy"];

    /// The name of this variant, see [`NAMES`](Self::NAMES).
    pub fn name(self) -> &'static str {
        match self {
            CageInertia::AsPrinted => Self::NAMES[0],
            CageInertia::FromEnergy => Self::NAMES[1],
        }
    }

    /// The variant called `name` (see [`NAMES`](Self::NAMES)), if any.
    pub fn from_name(name: &str) -> Option<Self> {
        [CageInertia::AsPrinted, CageInertia::FromEnergy]
            .into_iter()
            .find(|c| c.name() == name)
    }
}
