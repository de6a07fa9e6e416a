//! Online estimate of the drive lags T_1y (eq. 9) and T_1x (eq. 14) from the
//! commanded velocity and the measured position, for updating the
//! controller's design model.
//!
//! Both drives follow T_1 ÿ + ẏ = v (v the commanded velocity, held over
//! each sample). Integrated, with Y(t) = ∫ v dt the commanded position,
//!
//! Y(t) − y(t) = T_1 ẏ(t) + c,
//!
//! exactly and for every t (the constant c holds the initial conditions),
//! whatever the command. Y is known without noise from the commands sent;
//! y is measured with a known delay of d samples. Averaged over the sample
//! interval \[t_j, t_j+1\] (trapezoid, error O(t_s² ÿ)) it becomes the
//! linear regression
//!
//! z_j = T_1 φ_j + c,  z_j = (e_j + e_j+1)/2,  e_j = Y_j − y_j,
//! φ_j = (y_j+1 − y_j)/t_s,
//!
//! solved by recursive least squares with the intercept c and an optional
//! forgetting factor λ. The measurement noise n enters z as −(n_j + n_j+1)/2
//! and φ as (n_j+1 − n_j)/t_s, which are uncorrelated: the only noise bias
//! is the attenuation by var(φ noise)/var(φ), 2σ²/t_s² ≈ 7.5e-6 m²/s² for
//! the rig's carriage channel against the ≈ 0.1-1 m²/s² of a move (< 0.01 %).
//!
//! The lag is identified from the change of the following error Y − y with
//! the velocity (the intercept takes the offset), so the excitation is the
//! variance of the measured velocity, ∫ (φ − mean φ)² dt. A delay that is
//! not the known d shifts the estimate by the difference times t_s (a delay
//! and a lag look alike at low frequency). The estimate is *valid* only if
//! excited, its standard error small and its value plausible; otherwise
//! the nominal lag is the fallback.
//!
//! Everything is allocated at construction (fixed-size arrays); an update
//! does a fixed number of flops and allocates nothing.

use crate::error::ControlError;
pub use crate::settings::DriveLagSettings;
use crate::settings::MAX_DELAY;
use rf_model::Params;

/// Commanded positions kept: the present one and `MAX_DELAY` back.
const RING: usize = MAX_DELAY + 1;

/// One axis' estimate.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagEstimate {
    /// The lag to use \[s\]: the estimate if valid, else the nominal lag.
    pub T_1: f64,
    /// The regularised least-squares value, valid or not \[s\] (NaN before any data).
    pub raw: f64,
    /// Standard error of the least-squares value \[s\] (∞ while unexcited).
    pub std_error: f64,
    /// Samples since the start.
    pub samples: usize,
    /// ∫ (ẏ − mean ẏ)² dt of the measured velocity over the window \[m²/s\].
    pub excitation: f64,
    /// Whether enough samples and excitation were seen to judge the estimate.
    pub excited: bool,
    /// Whether `T_1` is the estimate (true) or the nominal lag (false).
    pub valid: bool,
}

/// Recursive least-squares estimator of one drive lag from the commands
/// sent and the positions measured, sample by sample.
#[derive(Debug, Clone)]
pub struct LagEstimator {
    nominal: f64,
    ts: f64,
    delay: usize,
    settings: DriveLagSettings,
    /// Y_j (commanded position, from the first measured one) at j mod RING.
    y_cmd: [f64; RING],
    /// Commands recorded since the start.
    k: usize,
    started: bool,
    /// (e_j, y_j) of the previous measurement (none after a gap).
    prev: Option<(f64, f64)>,
    sums: Sums,
    n: usize,
}

/// The (forgetting) sums of the regression z = T_1 φ + c.
#[derive(Debug, Clone, Copy, Default)]
struct Sums {
    s_1: f64,
    s_p: f64,
    s_z: f64,
    s_pp: f64,
    s_pz: f64,
    s_zz: f64,
}

impl LagEstimator {
    /// An estimator of a lag with nominal value `nominal` \[s\] (the prior
    /// and fallback), sampled every `ts` seconds, whose measurements arrive
    /// `delay` samples late (≤ [`MAX_DELAY`]).
    pub fn new(
        nominal: f64,
        ts: f64,
        delay: usize,
        settings: DriveLagSettings,
    ) -> Result<Self, ControlError> {
        settings.validate()?;
        let bad = |field, value, rule| Err(ControlError::InvalidConfig { field, value, rule });
        if !(ts.is_finite() && ts > 0.0) {
            return bad("ts", ts, "finite and > 0 s");
        }
        if !(nominal.is_finite() && nominal > 0.0) {
            return bad("drive_lag.nominal", nominal, "finite and > 0 s");
        }
        if delay > MAX_DELAY {
            return bad("delay_steps", delay as f64, "<= 16 samples");
        }
        Ok(LagEstimator {
            nominal,
            ts,
            delay,
            settings,
            y_cmd: [0.0; RING],
            k: 0,
            started: false,
            prev: None,
            sums: Sums::default(),
            n: 0,
        })
    }

    /// Forgets everything: the next measurement starts the commanded position anew.
    pub fn reset(&mut self) {
        self.y_cmd = [0.0; RING];
        self.k = 0;
        self.started = false;
        self.prev = None;
        self.sums = Sums::default();
        self.n = 0;
    }

    /// The nominal lag \[s\].
    pub fn nominal(&self) -> f64 {
        self.nominal
    }

    /// The plausible range of the lag \[s\].
    pub fn range(&self) -> (f64, f64) {
        let t = self.nominal;
        (self.settings.min_factor * t, self.settings.max_factor * t)
    }

    /// The position measured this cycle \[m\] (taken `delay` samples ago).
    /// A non-finite value counts as a missing measurement.
    pub fn measure(&mut self, y: f64) {
        if !y.is_finite() {
            self.prev = None;
            return;
        }
        if !self.started {
            self.y_cmd = [y; RING];
            self.k = 0;
            self.started = true;
        }
        // The commanded position at the sample the measurement was taken.
        let Some(j) = self.k.checked_sub(self.delay) else {
            return;
        };
        let e = self.y_cmd[j % RING] - y;
        if let Some((e0, y0)) = self.prev {
            self.accumulate(0.5 * (e0 + e), (y - y0) / self.ts);
        }
        self.prev = Some((e, y));
    }

    /// A cycle without a measurement (the pair it would have closed is lost).
    pub fn skip(&mut self) {
        self.prev = None;
    }

    /// The velocity command sent this cycle \[m/s\], held until the next.
    pub fn record(&mut self, v: f64) {
        if !self.started {
            return;
        }
        let v = if v.is_finite() { v } else { 0.0 };
        let next = self.y_cmd[self.k % RING] + self.ts * v;
        self.k += 1;
        self.y_cmd[self.k % RING] = next;
    }

    fn accumulate(&mut self, z: f64, phi: f64) {
        let l = self.settings.forgetting;
        let s = &mut self.sums;
        s.s_1 = l * s.s_1 + 1.0;
        s.s_p = l * s.s_p + phi;
        s.s_z = l * s.s_z + z;
        s.s_pp = l * s.s_pp + phi * phi;
        s.s_pz = l * s.s_pz + phi * z;
        s.s_zz = l * s.s_zz + z * z;
        self.n += 1;
    }

    /// The estimate, or the nominal lag if unexcited or implausible.
    pub fn estimate(&self) -> LagEstimate {
        // Centred sums: the intercept eliminated.
        let s = &self.sums;
        let (v, c, zz) = if s.s_1 > 0.0 {
            (
                (s.s_pp - s.s_p * s.s_p / s.s_1).max(0.0),
                s.s_pz - s.s_p * s.s_z / s.s_1,
                (s.s_zz - s.s_z * s.s_z / s.s_1).max(0.0),
            )
        } else {
            (0.0, 0.0, 0.0)
        };
        let w = self.settings.prior_weight / self.ts;
        let raw = if v + w > 0.0 {
            (c + w * self.nominal) / (v + w)
        } else {
            f64::NAN
        };
        let std_error = if s.s_1 > 3.0 && v > 0.0 {
            let ls = c / v;
            let sse = (zz - ls * c).max(0.0);
            (sse / (s.s_1 - 2.0) / v).sqrt()
        } else {
            f64::INFINITY
        };
        let excitation = v * self.ts;
        let set = &self.settings;
        let excited =
            self.n >= set.min_samples && excitation >= set.min_excitation && excitation > 0.0;
        let (lo, hi) = self.range();
        let plausible = (lo..=hi).contains(&raw);
        let precise = std_error <= set.max_rel_std_error * self.nominal;
        let valid = excited && plausible && precise;
        LagEstimate {
            T_1: if valid { raw } else { self.nominal },
            raw,
            std_error,
            samples: self.n,
            excitation,
            excited,
            valid,
        }
    }
}

/// Both drive lags, estimated all along and applied to the controller's
/// model while the plan rests: once per rest, `settle` seconds after the
/// plan came to rest, a valid estimate that differs from the lag in use by
/// more than `min_change` is applied; an excited but invalid one (implausible,
/// or too uncertain) brings back the nominal lag; an unexcited one changes
/// nothing. `carriage` / `cage` off: that lag is estimated but stays
/// nominal in the model. Allocation-free.
#[allow(non_snake_case)]
#[derive(Debug, Clone)]
pub struct DriveLagAdapter {
    y: LagEstimator,
    x: LagEstimator,
    settle_samples: usize,
    min_change: f64,
    /// Which lags are applied (carriage T_1y, cage T_1x).
    apply: (bool, bool),
    rest: usize,
    applied: (f64, f64),
    /// Updates applied so far.
    applied_count: u64,
}

impl DriveLagAdapter {
    /// For the design parameters `nominal` (their T_1y, T_1x are prior and
    /// fallback), sampling time `ts`, measurement delay `delay` samples.
    pub fn new(
        nominal: &Params,
        ts: f64,
        delay: usize,
        settings: DriveLagSettings,
    ) -> Result<Self, ControlError> {
        let y = LagEstimator::new(nominal.T_1y, ts, delay, settings)?;
        let x = LagEstimator::new(nominal.T_1x, ts, delay, settings)?;
        Ok(DriveLagAdapter {
            y,
            x,
            // At least one sample of rest, so nothing changes in motion.
            settle_samples: ((settings.settle / ts).round() as usize).max(1),
            min_change: settings.min_change,
            apply: (settings.carriage, settings.cage),
            rest: 0,
            applied: (nominal.T_1y, nominal.T_1x),
            applied_count: 0,
        })
    }

    /// This cycle's measured positions (`None`: no frame this cycle).
    pub fn measure(&mut self, positions: Option<(f64, f64)>) {
        match positions {
            Some((y_S, x_K)) => {
                self.y.measure(y_S);
                self.x.measure(x_K);
            }
            None => {
                self.y.skip();
                self.x.skip();
            }
        }
    }

    /// The commands sent this cycle (v_S, v_K) \[m/s\].
    pub fn record(&mut self, (v_S, v_K): (f64, f64)) {
        self.y.record(v_S);
        self.x.record(v_K);
    }

    /// Whether the plan rests at this cycle; returns the lags (T_1y, T_1x)
    /// \[s\] for the model when they are to change now.
    pub fn at_rest(&mut self, rests: bool) -> Option<(f64, f64)> {
        self.rest = if rests {
            self.rest.saturating_add(1)
        } else {
            0
        };
        if self.rest != self.settle_samples {
            return None;
        }
        let pick = |on: bool, e: LagEstimate, est: &LagEstimator, now: f64| {
            let target = match on && (e.valid || e.excited) {
                true => e.T_1,
                false => now,
            };
            if (target - now).abs() > self.min_change * est.nominal() {
                target
            } else {
                now
            }
        };
        let (ty, tx) = self.applied;
        let next = (
            pick(self.apply.0, self.y.estimate(), &self.y, ty),
            pick(self.apply.1, self.x.estimate(), &self.x, tx),
        );
        if next == self.applied {
            return None;
        }
        self.applied = next;
        self.applied_count += 1;
        Some(next)
    }

    /// Forgets the data (e.g. when the loop restarts after a stop); the
    /// lags in use stay.
    pub fn reset(&mut self) {
        self.y.reset();
        self.x.reset();
        self.rest = 0;
    }

    /// The lags the controller's model uses now (T_1y, T_1x) \[s\].
    pub fn applied(&self) -> (f64, f64) {
        self.applied
    }

    /// The present estimates (T_1y, T_1x).
    pub fn estimates(&self) -> (LagEstimate, LagEstimate) {
        (self.y.estimate(), self.x.estimate())
    }

    /// How many times the lags were changed.
    pub fn updates(&self) -> u64 {
        self.applied_count
    }
}
