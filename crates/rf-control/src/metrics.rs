//! Closed-loop performance figures (all in metres, or m/s for inputs).
//!
//! With e_y = y_Kd − y_K (55) and e_x = x_Kd − x_K (56):
//! - *rest*: from [`SETTLE`] = 0.5 s after a move ends until the next move
//!   starts (and before the first move); *motion*: every other sample.
//! - `max_abs_e_y_motion`, `max_abs_e_y_rest`: max |e_y| over motion / rest;
//! - `max_abs_e_y_arrived`: max |e_y| at rest excluding the last
//!   `lookahead` seconds before the next move (the prediction horizon
//!   M t_s, in which a predictive controller already acts on the next move);
//! - `max_abs_e_x`: max |e_x| over the whole run;
//! - `rms_e_y`: RMS of e_y over motion (over all samples if there is no motion);
//! - `residual_v_1`: max |v_1| at rest (oscillation left after arrival);
//! - `max_abs_u_y`, `max_abs_u_x`: largest velocity commands.
//!
//! A quantity over an empty set of samples is 0. [`per_move`] gives the
//! same kind of figures for each move of the plan ([`MoveMetrics`]).

use rf_traj::Trajectory;

/// The settling time after a move before "rest" begins \[s\].
pub const SETTLE: f64 = 0.5;

/// A `Copy` struct of `f64` figures (after optional other leading fields)
/// and its `entries()`, the names and values of the figures in field order:
/// each figure is named once.
macro_rules! figures {
    (
        $(#[$meta:meta])*
        pub struct $name:ident { $($pre:ident: $pty:ty,)* ; $($f:ident),+ $(,)? }
        $entries_doc:literal
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Default)]
        pub struct $name {
            $(pub $pre: $pty,)*
            $(pub $f: f64,)+
        }

        impl $name {
            #[doc = $entries_doc]
            pub fn entries(&self) -> [(&'static str, f64); [$(stringify!($f)),+].len()] {
                [$((stringify!($f), self.$f)),+]
            }
        }
    };
}

figures! {
    /// The closed-loop figures defined in the module docs.
    pub struct Metrics {
        ;
        max_abs_e_y_motion,
        max_abs_e_y_rest,
        max_abs_e_y_arrived,
        max_abs_e_x,
        rms_e_y,
        residual_v_1,
        max_abs_u_y,
        max_abs_u_x,
    }
    "Names and values, in a fixed order (for tables and Python dicts)."
}

/// Computes the [`Metrics`] of the signals `s` of a run on `traj`'s grid;
/// `lookahead` \[s\] is the prediction horizon M t_s.
pub fn compute(traj: &Trajectory, s: &Signals<'_>, lookahead: f64) -> Metrics {
    let t = s.t;
    let [y_K, y_Kd, x_K, x_Kd, v_1, u_y, u_x] = s.columns();
    let mut m = Metrics::default();
    let (mut sum_sq, mut n_motion, mut sum_sq_all) = (0.0, 0usize, 0.0);
    for k in 0..t.len() {
        let e_y = y_Kd[k] - y_K[k];
        let rest = traj.is_at_rest(t[k], SETTLE);
        if rest {
            m.max_abs_e_y_rest = m.max_abs_e_y_rest.max(e_y.abs());
            if traj.is_at_rest(t[k] + lookahead, 0.0) {
                m.max_abs_e_y_arrived = m.max_abs_e_y_arrived.max(e_y.abs());
            }
            m.residual_v_1 = m.residual_v_1.max(v_1[k].abs());
        } else {
            m.max_abs_e_y_motion = m.max_abs_e_y_motion.max(e_y.abs());
            sum_sq += e_y * e_y;
            n_motion += 1;
        }
        sum_sq_all += e_y * e_y;
        m.max_abs_e_x = m.max_abs_e_x.max((x_Kd[k] - x_K[k]).abs());
        m.max_abs_u_y = m.max_abs_u_y.max(u_y[k].abs());
        m.max_abs_u_x = m.max_abs_u_x.max(u_x[k].abs());
    }
    m.rms_e_y = if n_motion > 0 {
        (sum_sq / n_motion as f64).sqrt()
    } else if !t.is_empty() {
        (sum_sq_all / t.len() as f64).sqrt()
    } else {
        0.0
    };
    m
}

/// |e_y| below which a move counts as settled \[m\] (0.1 mm).
pub const SETTLE_BAND: f64 = 1e-4;

/// The recorded signals the metrics read, one entry per sample (SI units).
#[derive(Debug, Clone, Copy)]
pub struct Signals<'a> {
    pub t: &'a [f64],
    pub y_K: &'a [f64],
    pub y_Kd: &'a [f64],
    pub x_K: &'a [f64],
    pub x_Kd: &'a [f64],
    pub v_1: &'a [f64],
    pub u_y: &'a [f64],
    pub u_x: &'a [f64],
}

/// A recorded signal whose length differs from the time grid's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{name} has {len} samples, t has {expected}")]
pub struct SignalLengthError {
    pub name: &'static str,
    pub len: usize,
    pub expected: usize,
}

impl<'a> Signals<'a> {
    /// The names of the signals after `t`, in the order [`Signals::from_columns`] takes them.
    pub const NAMES: [&'static str; 7] = ["y_K", "y_Kd", "x_K", "x_Kd", "v_1", "u_y", "u_x"];

    /// The signals on the time grid `t` from `columns` in [`Signals::NAMES`]
    /// order; the first column of another length than `t` is the error.
    pub fn from_columns(t: &'a [f64], columns: [&'a [f64]; 7]) -> Result<Self, SignalLengthError> {
        for (name, c) in Self::NAMES.into_iter().zip(columns) {
            if c.len() != t.len() {
                let (len, expected) = (c.len(), t.len());
                return Err(SignalLengthError {
                    name,
                    len,
                    expected,
                });
            }
        }
        let [y_K, y_Kd, x_K, x_Kd, v_1, u_y, u_x] = columns;
        Ok(Signals {
            t,
            y_K,
            y_Kd,
            x_K,
            x_Kd,
            v_1,
            u_y,
            u_x,
        })
    }

    /// The signals after `t`, in [`Signals::NAMES`] order.
    pub fn columns(&self) -> [&'a [f64]; 7] {
        [
            self.y_K, self.y_Kd, self.x_K, self.x_Kd, self.v_1, self.u_y, self.u_x,
        ]
    }
}

figures! {
    /// The figures of one move of the plan (metres, m/s, seconds).
    ///
    /// The move's *segment* runs from its start to the start of the next move
    /// (or the end of the run); zero moves (equal waypoints) are skipped.
    /// - `index`: position of the move in the plan's list of moves;
    /// - `t_start`, `t_end`, `duration`: the planned move \[s\] (`duration` is
    ///   the move time from start to arrival, a shaper's added time included);
    /// - `added_time`: the time an input shaper added to the move \[s\] (0 unshaped);
    /// - `max_abs_e_y`, `rms_e_y`: max and RMS of |e_y| in the move
    ///   (`t_start ≤ t < t_end`);
    /// - `max_abs_e_y_rest`: max |e_y| at rest after it, from [`SETTLE`] after
    ///   arrival until the next move starts;
    /// - `residual_v_1`: max |v_1| over the same rest window;
    /// - `max_abs_e_x`, `max_abs_u_y`, `max_abs_u_x`: over the whole segment;
    /// - `settling_time`: time after arrival from which |e_y| < [`SETTLE_BAND`]
    ///   until the next move starts less `lookahead` (where a predictive
    ///   controller already acts on the next move) or the run ends; 0 if it is
    ///   settled on arrival, `f64::INFINITY` if it never settles in that window.
    ///
    /// A quantity over an empty set of samples is 0.
    pub struct MoveMetrics {
        index: usize,
        ;
        t_start,
        t_end,
        duration,
        added_time,
        max_abs_e_y,
        rms_e_y,
        max_abs_e_y_rest,
        residual_v_1,
        max_abs_e_x,
        max_abs_u_y,
        max_abs_u_x,
        settling_time,
    }
    "Names and values of the figures (all but `index`), in a fixed order."
}

/// The [`MoveMetrics`] of every non-zero move of `traj`'s plan (none without
/// a plan); `lookahead` \[s\] as in [`compute`].
pub fn per_move(traj: &Trajectory, s: &Signals<'_>, lookahead: f64) -> Vec<MoveMetrics> {
    let moves: Vec<(usize, f64, f64, f64)> = traj
        .moves()
        .iter()
        .enumerate()
        .filter(|(_, m)| m.duration() > 0.0)
        .map(|(i, m)| (i, m.t_start, m.t_end, m.added_time()))
        .collect();
    let n = s.t.len();
    let mut out = Vec::with_capacity(moves.len());
    for (j, &(index, t_start, t_end, added_time)) in moves.iter().enumerate() {
        let next = moves.get(j + 1).map_or(f64::INFINITY, |m| m.1);
        let mut m = MoveMetrics {
            index,
            t_start,
            t_end,
            duration: t_end - t_start,
            added_time,
            ..MoveMetrics::default()
        };
        let (mut sum_sq, mut n_in) = (0.0, 0usize);
        // The last sample of the settling window, and the last one in it outside the band.
        let (mut last_in_window, mut last_outside) = (None, None);
        for k in (0..n).filter(|&k| s.t[k] >= t_start && s.t[k] < next) {
            let t = s.t[k];
            let e_y = (s.y_Kd[k] - s.y_K[k]).abs();
            if t < t_end {
                m.max_abs_e_y = m.max_abs_e_y.max(e_y);
                sum_sq += e_y * e_y;
                n_in += 1;
            } else {
                if t >= t_end + SETTLE {
                    m.max_abs_e_y_rest = m.max_abs_e_y_rest.max(e_y);
                    m.residual_v_1 = m.residual_v_1.max(s.v_1[k].abs());
                }
                if t < next - lookahead {
                    last_in_window = Some(k);
                    if e_y >= SETTLE_BAND {
                        last_outside = Some(k);
                    }
                }
            }
            m.max_abs_e_x = m.max_abs_e_x.max((s.x_Kd[k] - s.x_K[k]).abs());
            m.max_abs_u_y = m.max_abs_u_y.max(s.u_y[k].abs());
            m.max_abs_u_x = m.max_abs_u_x.max(s.u_x[k].abs());
        }
        if n_in > 0 {
            m.rms_e_y = (sum_sq / n_in as f64).sqrt();
        }
        m.settling_time = match (last_outside, last_in_window) {
            (None, _) => 0.0,
            (Some(k), Some(last)) if k < last => s.t[k + 1] - t_end,
            _ => f64::INFINITY,
        };
        out.push(m);
    }
    out
}

impl crate::sim::SimResult {
    /// The signals of this run that the metrics read.
    pub fn signals(&self) -> Signals<'_> {
        Signals {
            t: &self.t,
            y_K: &self.y_K,
            y_Kd: &self.y_Kd,
            x_K: &self.x_K,
            x_Kd: &self.x_Kd,
            v_1: &self.v_1,
            u_y: &self.u_y,
            u_x: &self.u_x,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rf_traj::{plan_moves, Limits};

    #[test]
    fn signals_from_columns_name_the_column_of_another_length() {
        let (t, a, short) = ([0.0, 1.0, 2.0], [1.0, 2.0, 3.0], [1.0, 2.0]);
        let s = Signals::from_columns(&t, [&a[..], &a, &a, &a, &a, &a, &a]).unwrap();
        assert_eq!(s.columns(), [&a[..]; 7]);
        for (i, name) in Signals::NAMES.into_iter().enumerate() {
            let mut columns = [&a[..]; 7];
            columns[i] = &short;
            let e = Signals::from_columns(&t, columns).unwrap_err();
            let (len, expected) = (2, 3);
            assert_eq!(
                e,
                SignalLengthError {
                    name,
                    len,
                    expected
                }
            );
        }
        assert_eq!(
            Signals::from_columns(&t, [&short[..]; 7])
                .unwrap_err()
                .to_string(),
            "y_K has 2 samples, t has 3"
        );
    }

    /// Two moves with a zero move between them; e_y is 2 mm inside the first
    /// move, one 0.5 mm spike 0.7 s after its arrival, 0 elsewhere.
    #[test]
    fn per_move_figures_of_a_known_error_signal() {
        let ts = 0.01;
        let traj = plan_moves(
            &[[0.0, 0.5], [1.0, 0.5], [1.0, 0.5], [0.0, 0.5]],
            &Limits::default(),
            1.0,
            ts,
        )
        .unwrap();
        let mv = traj.moves().to_vec();
        assert_eq!(mv.len(), 3);
        assert_eq!(mv[1].duration(), 0.0);
        let n = traj.len();
        let y_Kd: Vec<f64> = traj.y.iter().map(|y| y[0]).collect();
        let x_Kd: Vec<f64> = traj.x.iter().map(|x| x[0]).collect();
        let k_spike = traj.t.iter().position(|&t| t >= mv[0].t_end + 0.7).unwrap();
        let e: Vec<f64> = (0..n)
            .map(|k| {
                if mv[0].is_active(traj.t[k]) {
                    2e-3
                } else if k == k_spike {
                    5e-4
                } else {
                    0.0
                }
            })
            .collect();
        let y_K: Vec<f64> = y_Kd.iter().zip(&e).map(|(d, e)| d - e).collect();
        let x_K: Vec<f64> = x_Kd.iter().map(|x| x - 1e-5).collect();
        let v_1: Vec<f64> = (0..n)
            .map(|k| if k == n - 1 { -3e-6 } else { 0.0 })
            .collect();
        let u_y: Vec<f64> = traj.y.iter().map(|y| y[1]).collect();
        let u_x = vec![0.0; n];
        let columns = [&y_K[..], &y_Kd, &x_K, &x_Kd, &v_1, &u_y, &u_x];
        let s = Signals::from_columns(&traj.t, columns).unwrap();
        let m = per_move(&traj, &s, 0.1);
        assert_eq!(m.len(), 2);
        assert_eq!((m[0].index, m[1].index), (0, 2));
        assert_eq!(m[0].duration, mv[0].duration());
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        assert!(close(m[0].max_abs_e_y, 2e-3));
        assert!(close(m[0].rms_e_y, 2e-3));
        assert!(close(m[0].max_abs_e_y_rest, 5e-4));
        assert_eq!(m[0].settling_time, traj.t[k_spike + 1] - mv[0].t_end);
        assert!(close(m[0].max_abs_e_x, 1e-5));
        // The limits' v_y = 2 m/s is reached in a 1 m move.
        assert!(m[0].max_abs_u_y > 1.0 && m[0].max_abs_u_y <= 2.0 + 1e-12);
        assert_eq!(m[0].residual_v_1, 0.0);
        assert_eq!((m[1].max_abs_e_y, m[1].settling_time), (0.0, 0.0));
        assert_eq!(m[1].residual_v_1, 3e-6);
    }

    #[test]
    fn a_move_that_never_settles_has_infinite_settling_time() {
        let ts = 0.01;
        let traj = plan_moves(&[[0.0, 0.5], [1.0, 0.5]], &Limits::default(), 1.0, ts).unwrap();
        let n = traj.len();
        let y_Kd: Vec<f64> = traj.y.iter().map(|y| y[0]).collect();
        let y_K: Vec<f64> = y_Kd.iter().map(|y| y - 2e-4).collect();
        let z = vec![0.0; n];
        let s = Signals::from_columns(&traj.t, [&y_K[..], &y_Kd, &z, &z, &z, &z, &z]).unwrap();
        let m = per_move(&traj, &s, 0.1);
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].settling_time, f64::INFINITY);
        assert!((m[0].max_abs_e_y_rest - 2e-4).abs() < 1e-15);
    }
}
