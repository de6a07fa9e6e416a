//! Configuration of the MPC step, validated once at construction.

use crate::MpcError;

/// Armijo backtracking on J_MPC (22) (with the penalty: on ½(|e|² + z²)).
///
/// Trial `k = 0, 1, ...` uses η_k = η · ρᵏ and is accepted when
/// `J(u + η_k Δu) <= J(u) + c1 · η_k · ∇J(u)ᵀΔu`; at most `max_trials`
/// trials are made per Gauss-Newton iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmijoConfig {
    /// Maximum number of cost evaluations per iteration, `>= 1`.
    pub max_trials: u32,
    /// Sufficient-decrease constant, in (0, 1). Default 1e-4.
    pub c1: f64,
    /// Backtracking factor, in (0, 1). Default 0.5.
    pub rho: f64,
}

impl Default for ArmijoConfig {
    fn default() -> Self {
        Self {
            max_trials: 10,
            c1: 1e-4,
            rho: 0.5,
        }
    }
}

/// How the input bounds `u_min ≤ u_j ≤ u_max` are treated (see the
/// [crate documentation](crate), "Bounds").
///
/// Serialised as `"penalty"` or `"active_set"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BoundTreatment {
    /// The quadratic penalty (40)-(41) as an extra residual row (the paper's
    /// treatment; bounds are soft and may be violated).
    #[default]
    Penalty,
    /// The box-constrained Gauss-Newton step: the linearised problem with
    /// hard bounds, solved by at most `active_set_passes` active-set passes
    /// in the N × N system. The returned inputs never violate the bounds.
    ActiveSet,
}

impl BoundTreatment {
    /// Every treatment, in declaration order.
    pub const ALL: [BoundTreatment; 2] = [BoundTreatment::Penalty, BoundTreatment::ActiveSet];

    /// The name used by serde and [`FromStr`](std::str::FromStr): `"penalty"`, `"active_set"`.
    pub fn name(self) -> &'static str {
        match self {
            BoundTreatment::Penalty => "penalty",
            BoundTreatment::ActiveSet => "active_set",
        }
    }
}

impl std::str::FromStr for BoundTreatment {
    type Err = String;

    /// Parses [`BoundTreatment::name`]; the error lists the valid names.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::ALL
            .into_iter()
            .find(|b| b.name() == s)
            .ok_or_else(|| format!("bounds = {s:?} is not one of \"penalty\", \"active_set\""))
    }
}

/// Parameters of [`TerminalMpc`](crate::TerminalMpc).
///
/// | field | rule | meaning |
/// |---|---|---|
/// | `mu` | finite, `>= 0` | regularisation μ of (29) |
/// | `eta` | finite, in (0, 1] | step width η of (31) (first Armijo trial) |
/// | `armijo` | see [`ArmijoConfig`] | `None`: fixed η |
/// | `iterations` | `>= 1` | Gauss-Newton iterations per sample (paper: 1) |
/// | `u_min`, `u_max` | finite, `u_min < u_max` | input bounds of (40) |
/// | `penalty_weight` | finite, `> 0` | weight w of g1, g2 in (40) |
/// | `bounds` | `ActiveSet` needs `mu > 0` | [`BoundTreatment`] of the bounds |
/// | `active_set_passes` | `>= 1` | budget of active-set passes per iteration |
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcConfig {
    /// Regularisation μ of (29). `0` gives the exact pseudo-inverse (30)
    /// but fails with [`MpcError::NotPositiveDefinite`] when S is singular.
    pub mu: f64,
    /// Step width η of (31), in (0, 1].
    pub eta: f64,
    /// Armijo backtracking, or `None` for the fixed step width `eta`.
    pub armijo: Option<ArmijoConfig>,
    /// Gauss-Newton iterations per call of `step`, `>= 1`.
    pub iterations: u32,
    /// Lower input bound of (40), or `None`.
    pub u_min: Option<f64>,
    /// Upper input bound of (40), or `None`.
    pub u_max: Option<f64>,
    /// Weight w of the quadratic penalties g1 = w (u − u_max)², g2 = w (u_min − u)².
    pub penalty_weight: f64,
    /// Penalty (40)-(41) or hard bounds by an active-set solve.
    pub bounds: BoundTreatment,
    /// Maximum active-set passes (N × N solves) per Gauss-Newton iteration
    /// with [`BoundTreatment::ActiveSet`], `>= 1`.
    pub active_set_passes: u32,
}

impl Default for MpcConfig {
    /// μ = 1e-9, η = 1, no Armijo, one iteration, no bounds, w = 1, penalty
    /// treatment of bounds, 64 active-set passes.
    fn default() -> Self {
        Self {
            mu: 1e-9,
            eta: 1.0,
            armijo: None,
            iterations: 1,
            u_min: None,
            u_max: None,
            penalty_weight: 1.0,
            bounds: BoundTreatment::Penalty,
            active_set_passes: 64,
        }
    }
}

fn invalid(field: &'static str, value: f64, rule: &'static str) -> MpcError {
    MpcError::InvalidConfig { field, value, rule }
}

impl MpcConfig {
    /// Checks every rule of the table above.
    pub fn validate(&self) -> Result<(), MpcError> {
        if !(self.mu.is_finite() && self.mu >= 0.0) {
            return Err(invalid("mu", self.mu, "finite and >= 0"));
        }
        if !(self.eta.is_finite() && self.eta > 0.0 && self.eta <= 1.0) {
            return Err(invalid("eta", self.eta, "finite and in (0, 1]"));
        }
        if self.iterations == 0 {
            return Err(invalid("iterations", 0.0, ">= 1"));
        }
        if let Some(a) = self.armijo {
            if a.max_trials == 0 {
                return Err(invalid("armijo.max_trials", 0.0, ">= 1"));
            }
            if !(a.c1 > 0.0 && a.c1 < 1.0) {
                return Err(invalid("armijo.c1", a.c1, "in (0, 1)"));
            }
            if !(a.rho > 0.0 && a.rho < 1.0) {
                return Err(invalid("armijo.rho", a.rho, "in (0, 1)"));
            }
        }
        if let Some(lo) = self.u_min {
            if !lo.is_finite() {
                return Err(invalid("u_min", lo, "finite"));
            }
        }
        if let Some(hi) = self.u_max {
            if !hi.is_finite() {
                return Err(invalid("u_max", hi, "finite"));
            }
        }
        if let (Some(u_min), Some(u_max)) = (self.u_min, self.u_max) {
            if u_min >= u_max {
                return Err(MpcError::InvalidBounds { u_min, u_max });
            }
        }
        if !(self.penalty_weight.is_finite() && self.penalty_weight > 0.0) {
            return Err(invalid(
                "penalty_weight",
                self.penalty_weight,
                "finite and > 0",
            ));
        }
        if self.active_set_passes == 0 {
            return Err(invalid("active_set_passes", 0.0, ">= 1"));
        }
        if self.uses_active_set() && self.mu <= 0.0 {
            return Err(invalid("mu", self.mu, "> 0 with bounds = active_set"));
        }
        Ok(())
    }

    /// `true` when at least one input bound is set.
    pub fn has_bounds(&self) -> bool {
        self.u_min.is_some() || self.u_max.is_some()
    }

    /// `true` when bounds are set and treated by the penalty (40)-(41).
    pub fn uses_penalty(&self) -> bool {
        self.has_bounds() && self.bounds == BoundTreatment::Penalty
    }

    /// `true` when bounds are set and treated as hard bounds (active set).
    pub fn uses_active_set(&self) -> bool {
        self.has_bounds() && self.bounds == BoundTreatment::ActiveSet
    }
}
