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
//! A quantity over an empty set of samples is 0.

use rf_traj::Trajectory;

/// The settling time after a move before "rest" begins \[s\].
pub const SETTLE: f64 = 0.5;

/// The closed-loop figures defined in the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Metrics {
    pub max_abs_e_y_motion: f64,
    pub max_abs_e_y_rest: f64,
    pub max_abs_e_y_arrived: f64,
    pub max_abs_e_x: f64,
    pub rms_e_y: f64,
    pub residual_v_1: f64,
    pub max_abs_u_y: f64,
    pub max_abs_u_x: f64,
}

impl Metrics {
    /// Names and values, in a fixed order (for tables and Python dicts).
    pub fn entries(&self) -> [(&'static str, f64); 8] {
        [
            ("max_abs_e_y_motion", self.max_abs_e_y_motion),
            ("max_abs_e_y_rest", self.max_abs_e_y_rest),
            ("max_abs_e_y_arrived", self.max_abs_e_y_arrived),
            ("max_abs_e_x", self.max_abs_e_x),
            ("rms_e_y", self.rms_e_y),
            ("residual_v_1", self.residual_v_1),
            ("max_abs_u_y", self.max_abs_u_y),
            ("max_abs_u_x", self.max_abs_u_x),
        ]
    }
}

/// Computes the [`Metrics`] of a run sampled at the times `t` of `traj`'s grid.
#[allow(non_snake_case)]
pub fn compute(
    traj: &Trajectory,
    t: &[f64],
    y_K: &[f64],
    y_Kd: &[f64],
    x_K: &[f64],
    x_Kd: &[f64],
    v_1: &[f64],
    u_y: &[f64],
    u_x: &[f64],
    lookahead: f64,
) -> Metrics {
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
