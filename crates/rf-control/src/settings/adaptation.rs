//! Online adaptation of the controller's model: the cage mass estimator's settings.

use crate::error::ControlError;
use serde::{Deserialize, Serialize};

/// Settings of the online adaptation of the cage mass
/// ([`CageMassEstimator`](crate::adaptation::CageMassEstimator), applied per
/// move by [`MoveAdapter`](crate::adaptation::MoveAdapter)).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptationSettings {
    /// Adaptation on (off: the controller keeps its design parameters).
    pub enabled: bool,
    /// Corner frequency of the state-variable filter, as a multiple of the
    /// nominal first-mode frequency at κ = 0.5 \[-\] (> 0).
    pub filter_factor: f64,
    /// Lower end of the plausible m_K, a factor of the nominal value \[-\] (in (0, 1)).
    pub min_factor: f64,
    /// Upper end of the plausible m_K, a factor of the nominal value \[-\] (> 1).
    pub max_factor: f64,
    /// The prior of m_K while the controller has neither learned nor been
    /// told one, a factor of the nominal value \[-\] (within
    /// `min_factor`..`max_factor`): the model the first move starts on. The
    /// nominal m_K is often the empty cage, at the light end of what the
    /// machine carries; a prior inside the range of loads halves the worst
    /// model error of the first move.
    pub prior_factor: f64,
    /// Weight of the prior: it counts as `prior_weight` samples of the
    /// regressor of a 1 m/s² carriage acceleration at κ = 0.5 \[-\] (≥ 0).
    pub prior_weight: f64,
    /// Weight of the m_K prior while the controller's m_K is a *told*
    /// payload (announced with a move, or `payload_known`), as a multiple of
    /// `prior_weight` \[-\] (≥ 1; E's prior weight is unchanged). A
    /// warehouse knows its payload far better than the data of one move
    /// estimate it next to an unknown E: a heavier prior leaves the
    /// adaptation mostly E to learn.
    pub announced_weight_factor: f64,
    /// The design m_K the controller is built with is the cage's known mass
    /// with its payload, as if announced: no `prior_factor` shift, and
    /// `announced_weight_factor` applies (off: it is the nominal guess).
    pub payload_known: bool,
    /// The estimate is valid only if its standard error is below this share
    /// of the prior \[-\] (> 0).
    pub max_rel_std_error: f64,
    /// The estimate is valid only after this many samples since the last reset.
    pub min_samples: usize,
    /// The estimate is valid only if the filtered carriage acceleration
    /// excited it: ∫ ÿ_S² dt since the last reset at least this \[m²/s³\]
    /// (0.5 = half a second at 1 m/s² RMS; ≥ 0).
    pub min_excitation: f64,
    /// How many times the estimate is also applied during a move: the first
    /// as soon as it becomes valid, each further one at least `min_samples`
    /// samples after the last (0: only when the move's window closes, after
    /// arrival).
    pub in_motion: usize,
    /// Also estimate the beam's Young's modulus E (jointly with m_K; off:
    /// E stays the design value).
    pub stiffness: bool,
    /// Lower end of the plausible E, a factor of the nominal value \[-\] (in (0, 1)).
    pub min_stiffness_factor: f64,
    /// Upper end of the plausible E, a factor of the nominal value \[-\] (> 1).
    pub max_stiffness_factor: f64,
    /// Weight of E's prior (the nominal E, every move) as a multiple of
    /// `prior_weight` \[-\] (≥ 0). A beam's E is known far better than the
    /// payload, and m_K and E trade off in the one-mode row: on a beam with
    /// higher modes the joint fit leans along that direction, and a heavier
    /// prior keeps E near the nominal value unless the data insist.
    pub stiffness_prior_factor: f64,
    /// Samples with the cage above this height ratio κ are not used \[-\]
    /// (in (0, 1]; 1 uses all). Near the tip the one-mode row fits the
    /// multi-mode beam worst, and estimates from there bias the model at
    /// the other heights.
    pub max_kappa: f64,
}

impl Default for AdaptationSettings {
    fn default() -> Self {
        AdaptationSettings {
            enabled: false,
            filter_factor: 3.0,
            min_factor: 0.5,
            max_factor: 3.0,
            prior_factor: 1.0,
            prior_weight: 10.0,
            announced_weight_factor: 1.0,
            payload_known: false,
            max_rel_std_error: 0.05,
            min_samples: 100,
            min_excitation: 0.5,
            in_motion: 0,
            stiffness: false,
            min_stiffness_factor: 0.7,
            max_stiffness_factor: 1.4,
            stiffness_prior_factor: 1.0,
            max_kappa: 1.0,
        }
    }
}

impl AdaptationSettings {
    /// Checks every rule; the error names the field and the value.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |field: &'static str, value: f64, rule: &'static str| {
            Err(ControlError::InvalidConfig { field, value, rule })
        };
        if !(self.filter_factor.is_finite() && self.filter_factor > 0.0) {
            return bad(
                "adaptation.filter_factor",
                self.filter_factor,
                "finite and > 0",
            );
        }
        let (lo, hi) = (self.min_factor, self.max_factor);
        if !(lo.is_finite() && lo > 0.0 && lo < 1.0) {
            return bad("adaptation.min_factor", lo, "in (0, 1)");
        }
        if !(hi.is_finite() && hi > 1.0) {
            return bad("adaptation.max_factor", hi, "finite and > 1");
        }
        if !(self.prior_factor >= lo && self.prior_factor <= hi) {
            return bad(
                "adaptation.prior_factor",
                self.prior_factor,
                "within min_factor..max_factor",
            );
        }
        let (lo, hi) = (self.min_stiffness_factor, self.max_stiffness_factor);
        if !(lo.is_finite() && lo > 0.0 && lo < 1.0) {
            return bad("adaptation.min_stiffness_factor", lo, "in (0, 1)");
        }
        if !(hi.is_finite() && hi > 1.0) {
            return bad("adaptation.max_stiffness_factor", hi, "finite and > 1");
        }
        if !(self.max_kappa > 0.0 && self.max_kappa <= 1.0) {
            return bad("adaptation.max_kappa", self.max_kappa, "in (0, 1]");
        }
        if !(self.prior_weight.is_finite() && self.prior_weight >= 0.0) {
            return bad(
                "adaptation.prior_weight",
                self.prior_weight,
                "finite and >= 0",
            );
        }
        if !(self.announced_weight_factor.is_finite() && self.announced_weight_factor >= 1.0) {
            return bad(
                "adaptation.announced_weight_factor",
                self.announced_weight_factor,
                "finite and >= 1",
            );
        }
        if !(self.stiffness_prior_factor.is_finite() && self.stiffness_prior_factor >= 0.0) {
            return bad(
                "adaptation.stiffness_prior_factor",
                self.stiffness_prior_factor,
                "finite and >= 0",
            );
        }
        if !(self.max_rel_std_error.is_finite() && self.max_rel_std_error > 0.0) {
            return bad(
                "adaptation.max_rel_std_error",
                self.max_rel_std_error,
                "finite and > 0",
            );
        }
        if !(self.min_excitation.is_finite() && self.min_excitation >= 0.0) {
            return bad(
                "adaptation.min_excitation",
                self.min_excitation,
                "finite and >= 0",
            );
        }
        Ok(())
    }
}
