//! The sampled trajectory handed to the controller and the simulator.

use crate::plan::{Move, Plan};
use crate::TrajError;

/// A trajectory sampled at a uniform `ts`, with its analytic plan when known.
///
/// * `t[k] = t[0] + k·ts` (planned trajectories start at `t[0] = 0`);
/// * `y[k] = [y_K, ẏ_K, ÿ_K, y_K⁽³⁾, y_K⁽⁴⁾, y_K⁽⁵⁾]` (m, m/s, …, m/s⁵);
/// * `x[k] = [x_K, ẋ_K, ẍ_K]` (m, m/s, m/s²).
///
/// `plan` is `Some` for planned trajectories and for CSV files that carry the
/// move metadata; then [`Trajectory::eval_y`]/[`Trajectory::eval_x`] are
/// exact at any `t`. Without a plan they interpolate the samples linearly and
/// hold the first/last sample outside the sampled range.
///
/// The fields are public for zero-copy reads; code that mutates them is
/// responsible for keeping them consistent ([`Trajectory::validate`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    /// Sampling time, s.
    pub ts: f64,
    /// Sample times, s.
    pub t: Vec<f64>,
    /// Horizontal position and derivatives 1..=5.
    pub y: Vec<[f64; 6]>,
    /// Vertical position and derivatives 1..=2.
    pub x: Vec<[f64; 3]>,
    /// The analytic plan, if known.
    pub plan: Option<Plan>,
}

/// Tolerance of the uniform-grid check, as a fraction of `ts`.
pub const GRID_TOLERANCE: f64 = 1e-6;

impl Trajectory {
    /// A trajectory from raw samples, without a plan. Checks: `ts` finite
    /// and > 0, at least one sample, equal lengths, all values finite,
    /// `t[k] = t[0] + k·ts` within [`GRID_TOLERANCE`]`·ts`.
    pub fn from_samples(
        ts: f64,
        t: Vec<f64>,
        y: Vec<[f64; 6]>,
        x: Vec<[f64; 3]>,
    ) -> Result<Self, TrajError> {
        let traj = Trajectory {
            ts,
            t,
            y,
            x,
            plan: None,
        };
        traj.validate()?;
        Ok(traj)
    }

    /// Checks the invariants listed at [`Trajectory::from_samples`].
    pub fn validate(&self) -> Result<(), TrajError> {
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(TrajError::InvalidTs(self.ts));
        }
        let n = self.t.len();
        if n == 0 {
            return Err(TrajError::InvalidSamples("no samples".into()));
        }
        if self.y.len() != n || self.x.len() != n {
            return Err(TrajError::InvalidSamples(format!(
                "lengths differ: t {}, y {}, x {}",
                n,
                self.y.len(),
                self.x.len()
            )));
        }
        let t0 = self.t[0];
        for k in 0..n {
            let bad = !self.t[k].is_finite()
                || self.y[k].iter().any(|v| !v.is_finite())
                || self.x[k].iter().any(|v| !v.is_finite());
            if bad {
                return Err(TrajError::InvalidSamples(format!(
                    "sample {k} is not finite"
                )));
            }
            let expected = t0 + k as f64 * self.ts;
            if (self.t[k] - expected).abs() > GRID_TOLERANCE * self.ts {
                return Err(TrajError::InvalidSamples(format!(
                    "non-uniform time at sample {k}: t = {}, expected {expected} (ts = {})",
                    self.t[k], self.ts
                )));
            }
        }
        Ok(())
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// Whether there are no samples (never true for a validated trajectory).
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// The planned duration (end of the final dwell) if known, else the time
    /// of the last sample relative to the first.
    pub fn duration(&self) -> f64 {
        match &self.plan {
            Some(p) => p.duration(),
            None => self.t.last().map_or(0.0, |l| l - self.t[0]),
        }
    }

    /// The moves (empty without a plan).
    pub fn moves(&self) -> &[Move] {
        self.plan.as_ref().map_or(&[], |p| p.moves())
    }

    /// `y_K` and derivatives 1..=5 at any `t`: exact with a plan, else linear
    /// interpolation between samples (held constant outside the samples).
    pub fn eval_y(&self, t: f64) -> [f64; 6] {
        match &self.plan {
            Some(p) => p.eval_y(t),
            None => self.interpolate(&self.y, t),
        }
    }

    /// `x_K` and derivatives 1..=2 at any `t` (see [`Trajectory::eval_y`]).
    pub fn eval_x(&self, t: f64) -> [f64; 3] {
        match &self.plan {
            Some(p) => p.eval_x(t),
            None => self.interpolate(&self.x, t),
        }
    }

    /// The sample `k` at `t[0] + k·ts`, or the analytic value for `k` beyond
    /// the samples (the controller's horizon reads past the end; the plan
    /// then holds the final rest value). Without a plan, indices beyond the
    /// end return the last sample.
    pub fn y_at_index(&self, k: usize) -> [f64; 6] {
        match (self.y.get(k), &self.plan) {
            (Some(v), _) => *v,
            (None, Some(p)) => p.eval_y(self.t[0] + k as f64 * self.ts),
            (None, None) => self.y[self.len() - 1],
        }
    }

    /// The vertical counterpart of [`Trajectory::y_at_index`].
    pub fn x_at_index(&self, k: usize) -> [f64; 3] {
        match (self.x.get(k), &self.plan) {
            (Some(v), _) => *v,
            (None, Some(p)) => p.eval_x(self.t[0] + k as f64 * self.ts),
            (None, None) => self.x[self.len() - 1],
        }
    }

    fn interpolate<const N: usize>(&self, v: &[[f64; N]], t: f64) -> [f64; N] {
        let n = v.len();
        let f = (t - self.t[0]) / self.ts;
        if n == 1 || f <= 0.0 || f.is_nan() {
            return v[0];
        }
        if f >= (n - 1) as f64 {
            return v[n - 1];
        }
        let k = (f.floor() as usize).min(n - 2);
        let a = f - k as f64;
        let mut out = [0.0; N];
        for (i, o) in out.iter_mut().enumerate() {
            *o = v[k][i] + a * (v[k + 1][i] - v[k][i]);
        }
        out
    }

    /// Whether `t` is "at rest" in the sense of the closed-loop metrics: at
    /// least `settle` seconds after the end of the last move that started at
    /// or before `t`, and not inside a move. Times before the first move are
    /// at rest; zero moves (equal waypoints) are ignored. Without a plan, a
    /// sample is at rest when every derivative channel is zero over the
    /// `settle` seconds before it.
    pub fn is_at_rest(&self, t: f64, settle: f64) -> bool {
        match &self.plan {
            Some(p) => {
                let mut last_end = f64::NEG_INFINITY;
                for m in p.moves().iter().filter(|m| m.duration() > 0.0) {
                    if m.t_start > t {
                        break;
                    }
                    if t < m.t_end {
                        return false;
                    }
                    last_end = m.t_end;
                }
                t >= last_end + settle
            }
            None => {
                let f = ((t - self.t[0]) / self.ts).floor();
                let k_hi = if f < 0.0 {
                    0
                } else {
                    (f as usize).min(self.len() - 1)
                };
                let back = (settle / self.ts).ceil() as usize;
                let k_lo = k_hi.saturating_sub(back);
                (k_lo..=k_hi).all(|k| {
                    self.y[k][1..].iter().all(|v| *v == 0.0)
                        && self.x[k][1..].iter().all(|v| *v == 0.0)
                })
            }
        }
    }

    /// [`Trajectory::is_at_rest`] at every sample.
    pub fn rest_mask(&self, settle: f64) -> Vec<bool> {
        self.t.iter().map(|&t| self.is_at_rest(t, settle)).collect()
    }

    /// The largest sampled TCP speed `√(ẏ_K² + ẋ_K²)`, m/s.
    pub fn peak_speed(&self) -> f64 {
        self.y
            .iter()
            .zip(&self.x)
            .map(|(y, x)| y[1].hypot(x[1]))
            .fold(0.0, f64::max)
    }

    /// The largest sampled magnitude of each channel:
    /// `([|y|, |y1|, …, |y5|], [|x|, |x1|, |x2|])`.
    pub fn peak_abs(&self) -> ([f64; 6], [f64; 3]) {
        let mut py = [0.0f64; 6];
        let mut px = [0.0f64; 3];
        for (y, x) in self.y.iter().zip(&self.x) {
            for i in 0..6 {
                py[i] = py[i].max(y[i].abs());
            }
            for i in 0..3 {
                px[i] = px[i].max(x[i].abs());
            }
        }
        (py, px)
    }
}
