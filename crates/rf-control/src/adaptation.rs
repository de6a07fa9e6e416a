//! Online estimate of the cage mass m_K (cage plus payload) from the bending
//! response of the beam, for updating the controller's design model.
//!
//! The second row of the design model (3)-(7), with q = (y_S, v_1):
//!
//! M21(κ) ÿ_S + m22(κ) v̈_1 + D22 v̇_1 + K22(κ) v_1 = 0,
//!
//! holds whatever drives the carriage, and m_K enters it linearly:
//! M21 = c_M + m_K v̄₁(κl) (eq. 5), m22 = c_m + m_K g_m(κ) (the cage term of
//! [`CageInertia`]), K22 = c_K − m_K g_K(κ) (eq. 7). With both measured
//! signals (carriage position y_S, deflection v_1 from the gauge) passed
//! through the same low-pass filter F (corner ω_f, against the noise) and
//! differentiated by central differences of its output, the row becomes the
//! scalar regression b_k + m_K φ_k = 0 with
//!
//! b = c_M ÿ_S^F + c_m v̈_1^F + D22 v̇_1^F + c_K v_1^F,
//! φ = v̄₁ ÿ_S^F + g_m v̈_1^F − g_K v_1^F.
//!
//! The estimate is the least-squares solution with the prior m_prior (the
//! nominal m_K, or an announced payload) weighted by `prior_weight` (an
//! announced payload's `announced_weight_factor` times more; E's prior has
//! its own weight, `stiffness_prior_factor` times m_K's unannounced one):
//! m̂ = (w m_prior − Σ φ b) / (w + Σ φ²). It is *valid* only if the data
//! excited the regression (enough carriage acceleration, a standard error
//! below `max_rel_std_error` of the prior) and m̂ lies within the plausible range;
//! otherwise [`CageMassEstimator::estimate`] falls back to the prior.
//!
//! Everything is allocated at construction; [`CageMassEstimator::update`]
//! does a fixed number of flops and allocates nothing (a counting-allocator
//! test proves it).

use crate::error::ControlError;
pub use crate::settings::AdaptationSettings;
use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};
use rf_model::coefficients::{d22, k22, m12, m22, ritz_at_cage};
use rf_model::{CageInertia, Params};

/// The estimator's present answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CageMassEstimate {
    /// The cage mass to use \[kg\]: the estimate if valid, else the prior.
    pub m_K: f64,
    /// The least-squares value, valid or not \[kg\] (NaN before any data).
    pub raw: f64,
    /// Standard error of `raw` \[kg\] (∞ while unexcited).
    pub std_error: f64,
    /// Young's modulus to use \[Pa\]: the estimate if valid and estimated
    /// (`stiffness` on), else the prior.
    pub E: f64,
    /// The least-squares value of E, valid or not \[Pa\] (the prior with
    /// `stiffness` off, NaN before any data).
    pub raw_E: f64,
    /// Standard error of `raw_E` \[Pa\] (0 with `stiffness` off, ∞ while unexcited).
    pub std_error_E: f64,
    /// Samples since the last reset.
    pub samples: usize,
    /// ∫ ÿ_S² dt of the filtered carriage acceleration since the last reset \[m²/s³\].
    pub excitation: f64,
    /// Whether `m_K` (and `E`) are the estimate (true) or the fallback prior (false).
    pub valid: bool,
}

/// Critically damped second-order low-pass ω²/(s + ω)² (Tustin), followed
/// by central differences over its last three outputs. Because the filter is
/// linear and time-invariant, it commutes with the differences: the filtered
/// signals satisfy the row of the model to the accuracy of the central
/// differences, O((ω₁ t_s)²) relative (≈ 0.03 % for the lab rig's first mode).
#[derive(Debug, Clone, Copy)]
struct Filtered {
    phi: Matrix2<f64>,
    gamma: Vector2<f64>,
    x: Vector2<f64>,
    /// The last three low-pass outputs, newest first.
    w: [f64; 3],
    ts: f64,
}

impl Filtered {
    fn new(omega: f64, ts: f64) -> Filtered {
        let a = Matrix2::new(0.0, 1.0, -omega * omega, -2.0 * omega);
        let b = Vector2::new(0.0, omega * omega);
        let i = Matrix2::identity();
        // (I − A h/2) is invertible for ω, h > 0 (its determinant is (1 + ω h/2)²).
        let inv = (i - a * (0.5 * ts)).try_inverse().unwrap_or(i);
        Filtered {
            phi: inv * (i + a * (0.5 * ts)),
            gamma: inv * b * ts,
            x: Vector2::zeros(),
            w: [0.0; 3],
            ts,
        }
    }

    /// Starts at rest at the input `u`.
    fn reset(&mut self, u: f64) {
        self.x = Vector2::new(u, 0.0);
        self.w = [u; 3];
    }

    /// Advances by one sample with input `u`; returns the filtered value, its
    /// first and its second derivative, all one sample back (centred).
    fn step(&mut self, u: f64) -> (f64, f64, f64) {
        self.x = self.phi * self.x + self.gamma * u;
        self.w = [self.x[0], self.w[0], self.w[1]];
        let h = self.ts;
        (
            self.w[1],
            (self.w[0] - self.w[2]) / (2.0 * h),
            (self.w[0] - 2.0 * self.w[1] + self.w[2]) / (h * h),
        )
    }
}

/// Least-squares estimator of m_K from y_S, v_1 and κ, sample by sample.
#[derive(Debug, Clone)]
pub struct CageMassEstimator {
    nominal: Params,
    cage: CageInertia,
    ts: f64,
    settings: AdaptationSettings,
    f_y: Filtered,
    f_v: Filtered,
    /// κ through the same filter, so that the row's coefficients are taken
    /// at the height the filtered signals lag to (the filter delays by about
    /// 2/ω_f, which biases the joint fit of m_K and E on a moving cage).
    f_k: Filtered,
    /// Prior of θ = (m_K / m_K,nom, E / E_nom).
    prior: Vector2<f64>,
    /// Weights of the prior on θ (m_K's for a prior that is not told).
    weight: Vector2<f64>,
    /// Whether the m_K prior is a told payload (weighted
    /// `announced_weight_factor` times more).
    told: bool,
    /// Σ r rᵀ of r = (φ̃, ψ̃, b₀): the normalised regressors of θ and the
    /// part of the row free of m_K and E.
    gram: Matrix3<f64>,
    s_aa: f64,
    n: usize,
    started: bool,
}

impl CageMassEstimator {
    /// An estimator for the design parameters `nominal` (their m_K is the
    /// first prior) and the cage term `cage`, sampled every `ts` seconds.
    pub fn new(
        nominal: Params,
        cage: CageInertia,
        ts: f64,
        settings: AdaptationSettings,
    ) -> Result<Self, ControlError> {
        settings.validate()?;
        if !(ts.is_finite() && ts > 0.0) {
            return Err(ControlError::InvalidConfig {
                field: "ts",
                value: ts,
                rule: "finite and > 0 s",
            });
        }
        let (f1, _) = rf_model::DesignModel::new(nominal, cage)
            .first_mode(0.5)
            .map_err(ControlError::Model)?;
        let omega = 2.0 * std::f64::consts::PI * f1 * settings.filter_factor;
        // The prior counts as `prior_weight` samples of the regressor of a
        // 1 m/s² filtered carriage acceleration at κ = 0.5 (φ = v̄₁(κl) ÿ_S).
        // E's prior counts as many samples of its regressor at the quasi-static
        // deflection M21/K22 of a 1 m/s² carriage acceleration at κ = 0.5,
        // times `stiffness_prior_factor`.
        let raw = nominal.raw();
        let k_e = 3.0 * raw.E * raw.I_zB / raw.l.powi(3);
        let quasi_static = k_e * m12(&raw, 0.5) / k22(&raw, 0.5);
        let weight = settings.prior_weight
            * Vector2::new(
                (nominal.m_K * ritz_at_cage(0.5)).powi(2),
                settings.stiffness_prior_factor * quasi_static.powi(2),
            );
        let mut e = CageMassEstimator {
            nominal,
            cage,
            ts,
            settings,
            f_y: Filtered::new(omega, ts),
            f_v: Filtered::new(omega, ts),
            f_k: Filtered::new(omega, ts),
            prior: Vector2::new(1.0, 1.0),
            weight,
            told: false,
            gram: Matrix3::zeros(),
            s_aa: 0.0,
            n: 0,
            started: false,
        };
        e.reset(None);
        Ok(e)
    }

    /// Forgets the data; `prior` (e.g. the payload announced with the next
    /// move, cage included) \[kg\] replaces the nominal m_K as prior if given.
    /// An invalid prior (not finite, outside the plausible range) is an error
    /// and leaves the estimator unchanged.
    pub fn reset_with_prior(&mut self, prior: f64) -> Result<(), ControlError> {
        let (lo, hi) = self.range();
        if !(prior.is_finite() && prior >= lo && prior <= hi) {
            return Err(ControlError::InvalidConfig {
                field: "adaptation.prior",
                value: prior,
                rule: "within the plausible range of m_K",
            });
        }
        self.reset(Some(prior));
        Ok(())
    }

    /// Forgets the data (the filters keep running: no start-up transient on
    /// a moving signal); the prior of m_K becomes `prior` or the nominal m_K
    /// times `prior_factor` (E's prior is always the nominal E).
    pub fn reset(&mut self, prior: Option<f64>) {
        self.prior[0] = prior.map_or(self.settings.prior_factor, |m| m / self.nominal.m_K);
        self.gram = Matrix3::zeros();
        self.s_aa = 0.0;
        self.n = 0;
    }

    /// Whether the m_K prior is a told payload (from the next estimate on it
    /// weighs `announced_weight_factor` times `prior_weight`).
    pub fn set_told(&mut self, told: bool) {
        self.told = told;
    }

    /// The prior's weights on θ now.
    fn weights(&self) -> Vector2<f64> {
        match self.told {
            true => Vector2::new(
                self.weight[0] * self.settings.announced_weight_factor,
                self.weight[1],
            ),
            false => self.weight,
        }
    }

    /// The plausible range of E \[Pa\].
    pub fn stiffness_range(&self) -> (f64, f64) {
        let e = self.nominal.E;
        let s = &self.settings;
        (s.min_stiffness_factor * e, s.max_stiffness_factor * e)
    }

    /// The plausible range of m_K \[kg\].
    pub fn range(&self) -> (f64, f64) {
        let m = self.nominal.m_K;
        (self.settings.min_factor * m, self.settings.max_factor * m)
    }

    /// One sample: measured carriage position `y_S` \[m\], deflection `v_1`
    /// \[m\] and cage height ratio `kappa` \[-\]. Non-finite inputs are skipped.
    pub fn update(&mut self, y_S: f64, v_1: f64, kappa: f64) {
        self.observe(y_S, v_1, kappa, true);
    }

    /// One sample through the filters; its data enter the estimate only if
    /// `accumulate` (between moves the filters run on, the sums do not).
    pub fn observe(&mut self, y_S: f64, v_1: f64, kappa: f64, accumulate: bool) {
        if !(y_S.is_finite() && v_1.is_finite() && kappa.is_finite()) {
            return;
        }
        let kappa = kappa.clamp(0.0, 1.0);
        if !self.started {
            self.f_y.reset(y_S);
            self.f_v.reset(v_1);
            self.f_k.reset(kappa);
            self.started = true;
        }
        let (_, _, y_dd) = self.f_y.step(y_S);
        let (v, v_d, v_dd) = self.f_v.step(v_1);
        // Centred like the differences: one sample back.
        let (kappa, _, _) = self.f_k.step(kappa);
        let kappa = kappa.clamp(0.0, 1.0);
        if !accumulate {
            return;
        }
        if kappa > self.settings.max_kappa {
            return;
        }
        let p = self.nominal.raw();
        let without = rf_model::RawParams {
            m_K: 0.0,
            E: 0.0,
            ..p
        };
        let one = rf_model::RawParams {
            m_K: 1.0,
            ..without
        };
        let (c_m, c_M, c_K) = (
            m22(&without, kappa, self.cage),
            m12(&without, kappa),
            k22(&without, kappa),
        );
        let g_m = m22(&one, kappa, self.cage) - c_m;
        let g_M = m12(&one, kappa) - c_M;
        let g_K = c_K - k22(&one, kappa);
        // D22 and K22's bending term per unit E (eqs. 6, 7).
        let e_one = rf_model::RawParams { E: 1.0, ..without };
        let (h_D, h_K) = (d22(&e_one), k22(&e_one, kappa) - c_K);
        let b = c_M * y_dd + c_m * v_dd + c_K * v;
        let phi = g_M * y_dd + g_m * v_dd - g_K * v;
        let psi = h_D * v_d + h_K * v;
        let r = Vector3::new(phi * p.m_K, psi * p.E, b);
        self.gram += r * r.transpose();
        self.s_aa += y_dd * y_dd * self.ts;
        self.n += 1;
    }

    /// The estimate, or the prior if unexcited or implausible.
    ///
    /// With `stiffness` off, θ₂ = E / E_nom is held at its prior and only m_K
    /// is fitted; on, both. The standard errors are those of the least
    /// squares without the prior (residual variance times (Σ r rᵀ)⁻¹).
    pub fn estimate(&self) -> CageMassEstimate {
        let g = &self.gram;
        let (m_nom, e_nom) = (self.nominal.m_K, self.nominal.E);
        let dof = self.n as f64 - if self.settings.stiffness { 2.0 } else { 1.0 };
        let (theta, std) = if self.settings.stiffness {
            let s = Matrix2::new(g[(0, 0)], g[(0, 1)], g[(1, 0)], g[(1, 1)]);
            let s_b = Vector2::new(g[(0, 2)], g[(1, 2)]);
            let weight = self.weights();
            let a = s + Matrix2::from_diagonal(&weight);
            let rhs = weight.component_mul(&self.prior) - s_b;
            let theta = a
                .try_inverse()
                .map_or(Vector2::repeat(f64::NAN), |ai| ai * rhs);
            let std = match s.try_inverse() {
                Some(si) if dof > 1.0 && s.determinant() > 0.0 => {
                    let sse = (g[(2, 2)] - s_b.dot(&(si * s_b))).max(0.0);
                    let var = sse / dof;
                    Vector2::new((var * si[(0, 0)]).sqrt(), (var * si[(1, 1)]).sqrt())
                }
                _ => Vector2::repeat(f64::INFINITY),
            };
            (theta, std)
        } else {
            // b + θ₂ ψ̃ with θ₂ at its prior; one regressor.
            let e = self.prior[1];
            let s_pb = g[(0, 2)] + e * g[(0, 1)];
            let s_bb = g[(2, 2)] + 2.0 * e * g[(1, 2)] + e * e * g[(1, 1)];
            let (w, s_pp) = (self.weights()[0], g[(0, 0)]);
            let denom = w + s_pp;
            let m = if denom > 0.0 {
                (w * self.prior[0] - s_pb) / denom
            } else {
                f64::NAN
            };
            let std = if dof > 1.0 && s_pp > 0.0 {
                let ls = -s_pb / s_pp;
                let sse = (s_bb + 2.0 * ls * s_pb + ls * ls * s_pp).max(0.0);
                (sse / dof / s_pp).sqrt()
            } else {
                f64::INFINITY
            };
            (Vector2::new(m, e), Vector2::new(std, 0.0))
        };
        let (raw, raw_E) = (theta[0] * m_nom, theta[1] * e_nom);
        let (lo, hi) = self.range();
        let (lo_e, hi_e) = self.stiffness_range();
        let rel = self.settings.max_rel_std_error;
        let valid = theta.iter().all(|x| x.is_finite())
            && self.n >= self.settings.min_samples
            && self.s_aa >= self.settings.min_excitation
            && std[0] <= rel * self.prior[0]
            && std[1] <= rel * self.prior[1]
            && raw >= lo
            && raw <= hi
            && (!self.settings.stiffness || (raw_E >= lo_e && raw_E <= hi_e));
        let prior = (self.prior[0] * m_nom, self.prior[1] * e_nom);
        CageMassEstimate {
            m_K: if valid { raw } else { prior.0 },
            raw,
            std_error: std[0] * m_nom,
            E: if valid { raw_E } else { prior.1 },
            raw_E,
            std_error_E: std[1] * e_nom,
            samples: self.n,
            excitation: self.s_aa,
            valid,
        }
    }

    /// The design parameters with the present estimate of m_K (the nominal
    /// ones with the prior while the estimate is not valid).
    pub fn params(&self) -> Params {
        let e = self.estimate();
        // Within the plausible ranges (checked in `estimate` or on the
        // priors), so the change validates; fall back to the nominal set otherwise.
        self.nominal
            .with("m_K", e.m_K)
            .and_then(|p| p.with("E", e.E))
            .unwrap_or(self.nominal)
    }
}

/// When the estimate is applied: the data of each move of a plan, from its
/// start until `settle` seconds after its arrival (or the next move's start),
/// give an estimate that updates the controller's model at the end of that
/// window; the estimator then restarts with the applied value as its prior.
///
/// An m_K *told* to the controller (the payload announced with a move, see
/// [`MoveAdapter::announce`]) becomes the prior plus the correction learned
/// so far (applied − told: what the estimate absorbs of the cage's own mass
/// and of the E and T_1y mismatch carries over from move to move, the
/// payload is the announced one).
///
/// Holds the plan's move times (allocated at construction; exchanged, not
/// reallocated, by [`MoveAdapter::swap_moves`]).
#[derive(Debug, Clone)]
pub struct MoveAdapter {
    est: CageMassEstimator,
    /// `(t_start, t_window_end)` of each move.
    windows: Vec<(f64, f64)>,
    next: usize,
    /// The m_K the controller was last told (the nominal one at first) \[kg\].
    told: f64,
    /// Whether an estimate has been applied since construction.
    learned: bool,
    applied: f64,
    /// The E the controller's model uses now \[Pa\].
    applied_E: f64,
    /// The estimate at the end of the last window (None before any).
    last: Option<CageMassEstimate>,
    accepted: u64,
    fallbacks: u64,
    /// Estimates the present window applied during the move.
    applied_in_window: usize,
    /// The estimator's sample count at the last in-move update.
    samples_at_update: usize,
}

impl MoveAdapter {
    /// For the moves `(t_start, t_end)` of a plan (in time order) and the
    /// estimator `est`; `settle` \[s\] (≥ 0) extends each window after arrival.
    pub fn new(
        mut est: CageMassEstimator,
        moves: impl IntoIterator<Item = (f64, f64)>,
        settle: f64,
    ) -> Result<Self, ControlError> {
        if !(settle.is_finite() && settle >= 0.0) {
            return Err(ControlError::InvalidConfig {
                field: "adaptation.settle",
                value: settle,
                rule: "finite and >= 0 s",
            });
        }
        let windows = MoveAdapter::windows(moves, settle);
        if est.settings.payload_known {
            // The design m_K is told: no prior shift.
            est.set_told(true);
            est.reset(Some(est.nominal.m_K));
        }
        let e = est.estimate();
        let (applied, m_nom) = (e.m_K, est.nominal.m_K);
        Ok(MoveAdapter {
            est,
            windows,
            next: 0,
            told: m_nom,
            learned: false,
            applied,
            applied_E: e.E,
            last: None,
            accepted: 0,
            fallbacks: 0,
            applied_in_window: 0,
            samples_at_update: 0,
        })
    }

    /// The adaptation windows of the moves `(t_start, t_end)` with `settle`
    /// \[s\] after each arrival, for [`MoveAdapter::swap_moves`] (allocates:
    /// call it off the real-time thread).
    pub fn windows(moves: impl IntoIterator<Item = (f64, f64)>, settle: f64) -> Vec<(f64, f64)> {
        let moves: Vec<(f64, f64)> = moves.into_iter().collect();
        let next_start = |i: usize| moves.get(i + 1).map_or(f64::INFINITY, |m| m.0);
        moves
            .iter()
            .enumerate()
            .map(|(i, &(t0, t1))| (t0, (t1 + settle).min(next_start(i))))
            .collect()
    }

    /// Takes the windows of a new plan (from [`MoveAdapter::windows`]) and
    /// starts at its first move; `windows` then holds the old ones (to be
    /// dropped off the real-time thread). The data of the unfinished window
    /// are forgotten. Allocation-free.
    pub fn swap_moves(&mut self, windows: &mut Vec<(f64, f64)>) {
        std::mem::swap(&mut self.windows, windows);
        self.rewind();
    }

    /// Back to the first move of the plan (the plan is run again from its
    /// start); the applied value stays the prior. Allocation-free.
    pub fn rewind(&mut self) {
        self.next = 0;
        self.applied_in_window = 0;
        self.est.reset(Some(self.applied));
    }

    /// The controller is told the cage mass `m_told` \[kg\] (e.g. the payload
    /// announced with the next move, cage included): the data so far are
    /// forgotten and the prior becomes `m_told` plus the correction learned
    /// so far (applied − told), or `m_told` alone if that sum lies outside
    /// the plausible range. A value other than the nominal m_K (or any, with
    /// `payload_known`) is a told payload: its prior weighs
    /// `announced_weight_factor` times more until the next call. The nominal
    /// m_K counts as no payload announced (an unknown one): before any
    /// estimate was applied it keeps the prior `prior_factor` times it.
    /// Returns the cage mass the controller's model should use now.
    /// Allocation-free.
    pub fn announce(&mut self, m_told: f64) -> f64 {
        let (lo, hi) = self.est.range();
        let m_nom = self.est.nominal.m_K;
        // Before any estimate, the prior (`prior_factor` times the nominal
        // m_K, the value the model started on) stands for an unknown
        // payload: a payload told replaces it, the nominal m_K (no payload,
        // or 0 kg) keeps it.
        let payload = self.est.settings.payload_known || m_told != m_nom;
        let corrected = if self.learned {
            m_told + (self.applied - self.told)
        } else if !payload {
            self.est.settings.prior_factor * m_nom
        } else {
            m_told
        };
        self.est.set_told(payload);
        self.told = m_told;
        self.applied = if corrected.is_finite() && corrected >= lo && corrected <= hi {
            corrected
        } else {
            m_told
        };
        self.est.reset(Some(self.applied));
        self.applied
    }

    /// One sample at time `t` with the measured carriage position `y_S`, the
    /// gauge deflection `v_1` and `kappa`; returns the (m_K \[kg\], E \[Pa\])
    /// to give the controller's model when a window closes (or, with
    /// `in_motion` > 0, during a move, see [`AdaptationSettings::in_motion`]) with a valid
    /// estimate that differs from the one applied. Allocates nothing.
    pub fn sample(&mut self, t: f64, y_S: f64, v_1: f64, kappa: f64) -> Option<(f64, f64)> {
        let &(t0, t1) = self.windows.get(self.next)?;
        if t < t1 {
            self.est.observe(y_S, v_1, kappa, t >= t0);
            let set = &self.est.settings;
            if t < t0 || self.applied_in_window >= set.in_motion {
                return None;
            }
            // Consecutive in-move updates at least `min_samples` apart (checked
            // before the estimate is solved for).
            if self.applied_in_window > 0 && self.est.n < self.samples_at_update + set.min_samples {
                return None;
            }
            let e = self.est.estimate();
            if !e.valid {
                return None;
            }
            // The data go on accumulating towards the window's estimate.
            self.applied_in_window += 1;
            self.samples_at_update = e.samples;
            return self.apply(&e);
        }
        self.next += 1;
        self.applied_in_window = 0;
        let e = self.est.estimate();
        self.last = Some(e);
        if e.valid {
            self.accepted += 1;
        } else {
            self.fallbacks += 1;
        }
        let out = if e.valid { self.apply(&e) } else { None };
        // The applied m_K is the prior of the next move (within range by
        // construction); E's prior stays the nominal value: E is the
        // machine's, and a prior carried from move to move would let a
        // biased joint fit drift.
        self.est.reset(Some(self.applied));
        out
    }

    /// Takes the valid estimate `e` as the applied values; returns them if they changed.
    fn apply(&mut self, e: &CageMassEstimate) -> Option<(f64, f64)> {
        self.learned = true;
        let changed = (e.m_K, e.E) != (self.applied, self.applied_E);
        (self.applied, self.applied_E) = (e.m_K, e.E);
        changed.then_some((e.m_K, e.E))
    }

    /// Whether E is estimated (`stiffness` on).
    pub fn learns_stiffness(&self) -> bool {
        self.est.settings.stiffness
    }

    /// The Young's modulus the controller's model uses now \[Pa\].
    pub fn applied_E(&self) -> f64 {
        self.applied_E
    }

    /// The cage mass the controller's model uses now \[kg\].
    pub fn applied_m_K(&self) -> f64 {
        self.applied
    }

    /// The estimate at the end of the last closed window: its `raw` value and
    /// whether it was accepted (`valid`) or the prior kept (None before the
    /// first window closed).
    pub fn last_estimate(&self) -> Option<CageMassEstimate> {
        self.last
    }

    /// Windows closed so far with an accepted estimate and with the prior kept.
    pub fn counts(&self) -> (u64, u64) {
        (self.accepted, self.fallbacks)
    }

    /// The estimator (its present estimate and state).
    pub fn estimator(&self) -> &CageMassEstimator {
        &self.est
    }
}
