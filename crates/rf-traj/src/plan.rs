//! Synchronous two-axis rest-to-rest moves through waypoints, with dwells:
//! the analytic plan.

use crate::limits::{axis_min_time, Axis, Binding, Limits};
use crate::shape;
use crate::{Shaper, TrajError, Trajectory, MAX_SAMPLES};

/// Dwell times of a waypoint sequence, seconds.
#[derive(Debug, Clone, PartialEq)]
pub enum Dwell {
    /// The same dwell before the first move, between moves and after the last.
    Uniform(f64),
    /// One dwell per gap: `waypoints.len()` entries — before move 1, between
    /// move `i` and `i + 1`, and after the last move. (For a single waypoint,
    /// one entry: the whole duration of the resulting pure dwell.)
    Each(Vec<f64>),
}

impl From<f64> for Dwell {
    fn from(d: f64) -> Self {
        Dwell::Uniform(d)
    }
}

impl From<Vec<f64>> for Dwell {
    fn from(d: Vec<f64>) -> Self {
        Dwell::Each(d)
    }
}

impl From<&[f64]> for Dwell {
    fn from(d: &[f64]) -> Self {
        Dwell::Each(d.to_vec())
    }
}

/// One synchronous rest-to-rest move of both axes.
///
/// Over `[t_start, t_end)` each axis follows
/// `p(t) = from + (to − from)·s((t − t_start)/T)`, `T = t_end − t_start`
/// (for a shaped move `y` is the shaped sum, see [`Move::shaper`]);
/// outside it the axes rest. A move between equal waypoints has `T = 0` and
/// `binding = None` (a pure dwell; it is kept so that `moves[i]` always joins
/// `waypoints[i]` to `waypoints[i + 1]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Start time, s.
    pub t_start: f64,
    /// End time, s (`t_start + T`).
    pub t_end: f64,
    /// Start position `[y_K, x_K]`, m.
    pub from: [f64; 2],
    /// End position `[y_K, x_K]`, m.
    pub to: [f64; 2],
    /// The limit that determined the duration (`None` for a zero move or
    /// when unknown, e.g. read from a CSV file without limits).
    pub binding: Option<Binding>,
    /// The input shaper `y` is convolved with, `None` if unshaped. A shaped
    /// move's `y_K(t) = Σ_i A_i p(t − τ_i)` with `p` the unshaped polynomial
    /// of duration [`Move::base_duration`] from `t_start`; `x_K` follows the
    /// unshaped polynomial; the move arrives at `t_end`, the shaper's
    /// duration after the unshaped polynomial would (see [`Plan::shaped`]).
    pub shaper: Option<Shaper>,
}

impl Move {
    /// `T = t_end − t_start`, s: the move time from start to arrival,
    /// including a shaper's added time.
    pub fn duration(&self) -> f64 {
        self.t_end - self.t_start
    }

    /// The duration of the unshaped polynomial, s: [`Move::duration`] less
    /// the shaper's [`Shaper::duration`] (equal to it if unshaped).
    pub fn base_duration(&self) -> f64 {
        match &self.shaper {
            None => self.duration(),
            Some(s) => self.duration() - s.duration(),
        }
    }

    /// The time the shaper adds to the move, s (0 if unshaped).
    pub fn added_time(&self) -> f64 {
        self.shaper.map_or(0.0, |s| s.duration())
    }

    /// Whether the move is active at `t`, i.e. `t_start ≤ t < t_end`.
    pub fn is_active(&self, t: f64) -> bool {
        self.t_start <= t && t < self.t_end
    }

    /// The normalised shape and `1/T` at `t` of the unshaped polynomial,
    /// clamped to it.
    fn shape_at(&self, t: f64) -> ([f64; 6], f64) {
        let dur = self.base_duration();
        if dur <= 0.0 {
            return ([1.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.0);
        }
        (shape::eval((t - self.t_start) / dur), 1.0 / dur)
    }

    /// `y_K` and its derivatives 1..=5 at `t` according to this move's
    /// polynomial (`t` is clamped to `[t_start, t_end]`), shaped if the
    /// move has a shaper.
    pub fn eval_y(&self, t: f64) -> [f64; 6] {
        match &self.shaper {
            None => self.eval_y_unshaped(t),
            Some(sh) => {
                if t >= self.t_end {
                    return [self.to[0], 0.0, 0.0, 0.0, 0.0, 0.0];
                }
                let t = t.max(self.t_start);
                let end = self.t_start + self.base_duration();
                let mut out = [0.0; 6];
                for (a, tau) in sh.impulses() {
                    let ti = t - tau;
                    // Each delayed copy rests outside [t_start, end).
                    let v = if ti < self.t_start {
                        [self.from[0], 0.0, 0.0, 0.0, 0.0, 0.0]
                    } else if ti >= end {
                        [self.to[0], 0.0, 0.0, 0.0, 0.0, 0.0]
                    } else {
                        self.eval_y_unshaped(ti)
                    };
                    for (o, vi) in out.iter_mut().zip(v) {
                        *o += a * vi;
                    }
                }
                out
            }
        }
    }

    fn eval_y_unshaped(&self, t: f64) -> [f64; 6] {
        let (s, r) = self.shape_at(t);
        let d = self.to[0] - self.from[0];
        let mut out = [0.0; 6];
        out[0] = if s[0] == 1.0 {
            self.to[0]
        } else {
            self.from[0] + d * s[0]
        };
        let mut rk = 1.0;
        for k in 1..6 {
            rk *= r;
            out[k] = d * s[k] * rk;
        }
        out
    }

    /// `x_K` and its derivatives 1..=2 at `t` according to this move's
    /// polynomial (`t` is clamped to `[t_start, t_end]`).
    pub fn eval_x(&self, t: f64) -> [f64; 3] {
        let (s, r) = self.shape_at(t);
        let d = self.to[1] - self.from[1];
        [
            if s[0] == 1.0 {
                self.to[1]
            } else {
                self.from[1] + d * s[0]
            },
            d * s[1] * r,
            d * s[2] * r * r,
        ]
    }

    /// The analytic peak magnitudes of `[y1, y2, y3, x1, x2, x3]` over the move
    /// (`c_k·|Δ|/T^k` with `T` the [`Move::base_duration`]; for a shaped
    /// move an upper bound of `y`'s, which are convex combinations); zero
    /// for a zero move.
    pub fn peaks(&self) -> [f64; 6] {
        let dur = self.base_duration();
        if dur <= 0.0 {
            return [0.0; 6];
        }
        let dy = (self.to[0] - self.from[0]).abs();
        let dx = (self.to[1] - self.from[1]).abs();
        let c = shape::PEAKS;
        [
            c[0] * dy / dur,
            c[1] * dy / (dur * dur),
            c[2] * dy / (dur * dur * dur),
            c[0] * dx / dur,
            c[1] * dx / (dur * dur),
            c[2] * dx / (dur * dur * dur),
        ]
    }

    /// The analytic peak TCP speed `c1·√(Δy² + Δx²)/T` (both axes share the
    /// time scaling, so their velocities peak together at `τ = 1/2`; for a
    /// shaped move an upper bound).
    pub fn peak_speed(&self) -> f64 {
        let dur = self.base_duration();
        if dur <= 0.0 {
            return 0.0;
        }
        shape::C1 * (self.to[0] - self.from[0]).hypot(self.to[1] - self.from[1]) / dur
    }
}

/// The shortest synchronous move between two positions and its binding limit.
///
/// Each axis gets `T_axis = max(c1|Δ|/v, √(c2|Δ|/a), ∛(c3|Δ|/j))`; the move
/// lasts the larger of the two (ties go to `y`).
pub fn min_move_time(from: [f64; 2], to: [f64; 2], limits: &Limits) -> (f64, Option<Binding>) {
    let (vy, ay, jy) = limits.axis(Axis::Y);
    let (vx, ax, jx) = limits.axis(Axis::X);
    let (ty, ky) = axis_min_time(to[0] - from[0], vy, ay, jy);
    let (tx, kx) = axis_min_time(to[1] - from[1], vx, ax, jx);
    if tx > ty {
        (
            tx,
            kx.map(|kind| Binding {
                axis: Axis::X,
                kind,
            }),
        )
    } else {
        (
            ty,
            ky.map(|kind| Binding {
                axis: Axis::Y,
                kind,
            }),
        )
    }
}

/// The analytic description of a planned trajectory: start position, moves
/// and total duration (from `t = 0`, the end of the last dwell). Evaluable at
/// any `t`: before 0 it holds the start, after the last move the final
/// waypoint (at rest).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    start: [f64; 2],
    moves: Vec<Move>,
    duration: f64,
    limits: Option<Limits>,
}

/// The next representable `f64` above a finite, non-negative `v`.
fn next_up(v: f64) -> f64 {
    debug_assert!(v.is_finite() && v >= 0.0);
    f64::from_bits(v.to_bits() + 1)
}

/// `t + dur` rounded up so that the stored duration `t_end − t` is never
/// below `dur` (which would overshoot the binding limit by an ulp).
fn end_after(t: f64, dur: f64) -> f64 {
    let mut t_end = t + dur;
    while t_end - t < dur {
        t_end = next_up(t_end);
    }
    t_end
}

fn check_waypoints(waypoints: &[[f64; 2]]) -> Result<(), TrajError> {
    if waypoints.is_empty() {
        return Err(TrajError::NoWaypoints);
    }
    for (index, w) in waypoints.iter().enumerate() {
        for (axis, value) in [("y", w[0]), ("x", w[1])] {
            if !value.is_finite() {
                return Err(TrajError::NonFiniteWaypoint { index, axis, value });
            }
        }
    }
    Ok(())
}

fn dwell_list(dwell: &Dwell, n_waypoints: usize) -> Result<Vec<f64>, TrajError> {
    let list = match dwell {
        Dwell::Uniform(d) => vec![*d; n_waypoints],
        Dwell::Each(v) => {
            if v.len() != n_waypoints {
                return Err(TrajError::DwellCount {
                    moves: n_waypoints - 1,
                    expected: n_waypoints,
                    got: v.len(),
                });
            }
            v.clone()
        }
    };
    for (index, &value) in list.iter().enumerate() {
        if !(value.is_finite() && value >= 0.0) {
            return Err(TrajError::InvalidDwell { index, value });
        }
    }
    Ok(list)
}

impl Plan {
    /// Plans the shortest synchronous moves through `waypoints` (`[y_K, x_K]`,
    /// m) under `limits`, with the dwells in between. The first waypoint is
    /// the start position.
    pub fn new(waypoints: &[[f64; 2]], limits: &Limits, dwell: &Dwell) -> Result<Plan, TrajError> {
        limits.validate()?;
        check_waypoints(waypoints)?;
        let dwells = dwell_list(dwell, waypoints.len())?;
        let mut t = dwells[0];
        let mut moves = Vec::with_capacity(waypoints.len() - 1);
        for (i, pair) in waypoints.windows(2).enumerate() {
            let (from, to) = (pair[0], pair[1]);
            let (dur, binding) = min_move_time(from, to, limits);
            let t_end = end_after(t, dur);
            moves.push(Move {
                t_start: t,
                t_end,
                from,
                to,
                binding,
                shaper: None,
            });
            t = t_end + dwells[i + 1];
        }
        Ok(Plan {
            start: waypoints[0],
            moves,
            duration: t,
            limits: Some(*limits),
        })
    }

    /// This plan with move `i`'s `y` convolved with `shapers[i]` (one entry
    /// per move; `None` and zero moves stay unshaped). A shaped move keeps
    /// its start and its unshaped polynomial and arrives the shaper's
    /// duration later; every later move and the end of the plan are
    /// delayed by the time added so far, so each dwell keeps its length
    /// (the shaper's cost is move time). Errors if a move is already shaped
    /// or the count differs.
    pub fn shaped(&self, shapers: &[Option<Shaper>]) -> Result<Plan, TrajError> {
        if shapers.len() != self.moves.len() {
            return Err(TrajError::InvalidShaper(format!(
                "{} shapers given for {} moves",
                shapers.len(),
                self.moves.len()
            )));
        }
        let mut shift = 0.0;
        let mut moves = Vec::with_capacity(self.moves.len());
        for (i, (m, sh)) in self.moves.iter().zip(shapers).enumerate() {
            if m.shaper.is_some() {
                return Err(TrajError::InvalidShaper(format!(
                    "move {i} is already shaped"
                )));
            }
            let base = m.duration();
            let shaper = sh.filter(|_| base > 0.0);
            let t_start = m.t_start + shift;
            let t_end = match &shaper {
                None => end_after(t_start, base),
                Some(s) => {
                    let mut t_end = end_after(t_start, base + s.duration());
                    while (t_end - t_start) - s.duration() < base {
                        t_end = next_up(t_end);
                    }
                    t_end
                }
            };
            shift = t_end - m.t_end;
            moves.push(Move {
                t_start,
                t_end,
                shaper,
                ..*m
            });
        }
        let last_end = moves.last().map_or(0.0, |m: &Move| m.t_end);
        Ok(Plan {
            start: self.start,
            moves,
            duration: (self.duration + shift).max(last_end),
            limits: self.limits,
        })
    }

    /// A plan from its parts (used by the CSV reader). Checks that the moves
    /// are ordered, do not overlap, join up (`moves[i].to == moves[i+1].from`
    /// within 1e-9 m, the first starting at `start`), lie within
    /// `[0, duration]`, and that all numbers are finite.
    pub fn from_parts(
        start: [f64; 2],
        moves: Vec<Move>,
        duration: f64,
        limits: Option<Limits>,
    ) -> Result<Plan, TrajError> {
        let bad = |m: String| Err(TrajError::InvalidSamples(m));
        if let Some(l) = &limits {
            l.validate()?;
        }
        if !(duration.is_finite() && duration >= 0.0) {
            return bad(format!("duration {duration} must be finite and >= 0"));
        }
        check_waypoints(&[start])?;
        let mut pos = start;
        let mut t = 0.0;
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs().max(b.abs()));
        for (i, m) in moves.iter().enumerate() {
            let nums = [m.t_start, m.t_end, m.from[0], m.from[1], m.to[0], m.to[1]];
            if nums.iter().any(|v| !v.is_finite()) {
                return bad(format!("move {i} has non-finite entries"));
            }
            if m.t_start < t || m.t_end < m.t_start {
                return bad(format!(
                    "move {i} [{}, {}] overlaps the previous move or is reversed",
                    m.t_start, m.t_end
                ));
            }
            if !(close(m.from[0], pos[0]) && close(m.from[1], pos[1])) {
                return bad(format!(
                    "move {i} starts at {:?} but the previous position is {:?}",
                    m.from, pos
                ));
            }
            if m.base_duration() < 0.0 {
                return bad(format!(
                    "move {i} lasts {} s, less than its shaper's {} s",
                    m.duration(),
                    m.added_time()
                ));
            }
            if m.t_end == m.t_start && !(close(m.from[0], m.to[0]) && close(m.from[1], m.to[1])) {
                return bad(format!("move {i} has zero duration but moves"));
            }
            pos = m.to;
            t = m.t_end;
        }
        if t > duration {
            return bad(format!(
                "the last move ends at {t} s, after the duration {duration} s"
            ));
        }
        Ok(Plan {
            start,
            moves,
            duration,
            limits,
        })
    }

    /// Start position `[y_K, x_K]`.
    pub fn start(&self) -> [f64; 2] {
        self.start
    }

    /// Final position `[y_K, x_K]` (where the last move ends).
    pub fn end_position(&self) -> [f64; 2] {
        self.moves.last().map_or(self.start, |m| m.to)
    }

    /// The moves, in time order.
    pub fn moves(&self) -> &[Move] {
        &self.moves
    }

    /// Total duration, s: initial dwell + moves + dwells + final dwell.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The limits the plan was made with, if known.
    pub fn limits(&self) -> Option<&Limits> {
        self.limits.as_ref()
    }

    /// The move whose interval `[t_start, t_end)` contains `t`, if any.
    pub fn active_move(&self, t: f64) -> Option<&Move> {
        let i = self.moves.partition_point(|m| m.t_start <= t);
        let m = self.moves.get(i.checked_sub(1)?)?;
        m.is_active(t).then_some(m)
    }

    /// The position held at rest at `t` (no move active), or where the last
    /// started move ends.
    fn rest_position(&self, t: f64) -> [f64; 2] {
        let i = self.moves.partition_point(|m| m.t_start <= t);
        match i.checked_sub(1) {
            None => self.start,
            Some(j) => self.moves[j].to,
        }
    }

    /// `y_K` and its derivatives 1..=5 at any `t` (right-continuous: at a
    /// move's start the move's values, at its end the rest values — which
    /// only differ in the 5th derivative).
    pub fn eval_y(&self, t: f64) -> [f64; 6] {
        match self.active_move(t) {
            Some(m) => m.eval_y(t),
            None => [self.rest_position(t)[0], 0.0, 0.0, 0.0, 0.0, 0.0],
        }
    }

    /// `x_K` and its derivatives 1..=2 at any `t`.
    pub fn eval_x(&self, t: f64) -> [f64; 3] {
        match self.active_move(t) {
            Some(m) => m.eval_x(t),
            None => [self.rest_position(t)[1], 0.0, 0.0],
        }
    }

    /// The number of samples `t_k = k·ts` covering `[0, duration]`:
    /// `ceil(duration/ts) + 1` (the last sample is at or just after the end).
    pub fn sample_count(&self, ts: f64) -> Result<usize, TrajError> {
        if !(ts.is_finite() && ts > 0.0) {
            return Err(TrajError::InvalidTs(ts));
        }
        let steps = (self.duration / ts - 1e-9).ceil().max(0.0);
        if steps.is_nan() || steps >= MAX_SAMPLES as f64 {
            return Err(TrajError::TooManySamples {
                duration: self.duration,
                ts,
                max: MAX_SAMPLES,
            });
        }
        Ok(steps as usize + 1)
    }

    /// Samples the plan at `t_k = k·ts`, `k = 0..sample_count(ts)`.
    pub fn sample(&self, ts: f64) -> Result<Trajectory, TrajError> {
        let n = self.sample_count(ts)?;
        let mut t = Vec::with_capacity(n);
        let mut y = Vec::with_capacity(n);
        let mut x = Vec::with_capacity(n);
        for k in 0..n {
            let tk = k as f64 * ts;
            t.push(tk);
            y.push(self.eval_y(tk));
            x.push(self.eval_x(tk));
        }
        Ok(Trajectory {
            ts,
            t,
            y,
            x,
            plan: Some(self.clone()),
        })
    }
}

/// Plans and samples in one call: see [`Plan::new`] and [`Plan::sample`].
pub fn plan_moves(
    waypoints: &[[f64; 2]],
    limits: &Limits,
    dwell: impl Into<Dwell>,
    ts: f64,
) -> Result<Trajectory, TrajError> {
    if !(ts.is_finite() && ts > 0.0) {
        return Err(TrajError::InvalidTs(ts));
    }
    Plan::new(waypoints, limits, &dwell.into())?.sample(ts)
}
