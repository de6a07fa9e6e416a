//! The reference computed ahead for a known trajectory (paper, after eq. 37):
//! per sample k the planned κ, the feedforward input u_d (48), the desired
//! state x_d (53) and, for planned scheduling, the discretised model. With
//! an input shaper (`ControllerConfig::shaper`) the trajectory is the shaped
//! plan and u_d, x_d are the carriage's ([`Reference::new`] checks it is shaped).
//!
//! Everything is allocated in [`Reference::new`] for the trajectory plus one
//! horizon past its end (the plan holds its final rest value there), and can
//! be recomputed in place for new parameters ([`Reference::recompute`]).

use crate::error::ControlError;
use crate::settings::{ControllerConfig, Discretization, Scheduling, ShaperKind};
use nalgebra::{Matrix4, Vector4};
use rf_model::feedforward::DesiredStateMap;
use rf_model::{CageInertia, DesignModel, Params};
use rf_traj::Trajectory;

/// Precomputed per-sample reference; index k is the sample at t_k = t_0 + k t_s.
#[derive(Debug, Clone)]
pub struct Reference {
    /// y_Kd and derivatives 1..5 per sample.
    pub y: Vec<[f64; 6]>,
    /// x_Kd and derivatives 1..2 per sample.
    pub x: Vec<[f64; 3]>,
    /// Planned κ = x_Kd / l.
    pub kappa: Vec<f64>,
    /// Feedforward input u_d (48) at the planned κ \[m/s\].
    pub u_d: Vec<f64>,
    /// Desired state x_d (53) at the planned κ.
    pub x_d: Vec<Vector4<f64>>,
    /// Discretised A_y at the planned κ (planned scheduling only, else empty).
    pub a_d: Vec<Matrix4<f64>>,
    /// Discretised b_y at the planned κ (planned scheduling only, else empty).
    pub b_d: Vec<Vector4<f64>>,
    /// Weight w_k of the anchored target of
    /// [`ReferenceMethod::Blended`](crate::settings::ReferenceMethod::Blended)
    /// (1 while the plan rests, falling linearly to 0 over the first horizon
    /// of a move).
    pub anchor_weight: Vec<f64>,
    /// The number of consecutive samples up to and including k at which
    /// the plan rests (for [`Reference::rests_over`]).
    rested: Vec<usize>,
    /// Samples of the trajectory itself (the rest is the horizon's tail).
    pub samples: usize,
    t0: f64,
    ts: f64,
}

/// A discretised prediction model (A_d, b_d).
type PlannedModel = (Matrix4<f64>, Vector4<f64>);

/// The discretised prediction model at κ.
pub fn discrete_model(
    p: &Params,
    kappa: f64,
    ts: f64,
    method: Discretization,
    cage: CageInertia,
) -> Result<(Matrix4<f64>, Vector4<f64>), ControlError> {
    let m = DesignModel::new(*p, cage).state_space(kappa)?;
    Ok(method.apply(&m.a, &m.b, ts)?)
}

/// The reference of a shaped plan taken as the carriage's: the drive lag
/// (9) inverted, u_d = ẏ_d + T_1y ÿ_d \[m/s\], and x_d = (y_d, 0, ẏ_d, 0)
/// (the beam is left to the shaper).
fn carriage_reference(y: &[f64; 6], T_1y: f64) -> (f64, Vector4<f64>) {
    (y[1] + T_1y * y[2], Vector4::new(y[0], 0.0, y[1], 0.0))
}

impl Reference {
    /// Computes the reference of `traj` for the parameters `p`.
    pub fn new(
        traj: &Trajectory,
        p: &Params,
        cfg: &ControllerConfig,
    ) -> Result<Self, ControlError> {
        cfg.validate()?;
        traj.validate()?;
        if (traj.ts - cfg.ts).abs() > 1e-9 * cfg.ts {
            return Err(ControlError::InvalidConfig {
                field: "ts",
                value: cfg.ts,
                rule: "equal to the trajectory's sampling time",
            });
        }
        if cfg.shaper != ShaperKind::None
            && traj.moves().iter().any(|m| m.duration() > 0.0)
            && !crate::shaping::is_shaped(traj)
        {
            return Err(ControlError::InvalidConfig {
                field: "shaper",
                value: f64::NAN,
                rule: "used with a shaped plan (rf_control::shaping::shape_trajectory)",
            });
        }
        let samples = traj.len();
        let n = samples + cfg.horizon + 1;
        let planned = cfg.scheduling == Scheduling::Planned;
        let mut r = Reference {
            y: (0..n).map(|k| traj.y_at_index(k)).collect(),
            x: (0..n).map(|k| traj.x_at_index(k)).collect(),
            kappa: vec![0.0; n],
            u_d: vec![0.0; n],
            x_d: vec![Vector4::zeros(); n],
            a_d: if planned {
                vec![Matrix4::zeros(); n]
            } else {
                Vec::new()
            },
            b_d: if planned {
                vec![Vector4::zeros(); n]
            } else {
                Vec::new()
            },
            anchor_weight: vec![0.0; n],
            rested: vec![0; n],
            samples,
            t0: traj.t[0],
            ts: traj.ts,
        };
        r.recompute(p, cfg)?;
        let mut run = 0;
        for k in 0..n {
            run = if r.rests(k) { run + 1 } else { 0 };
            r.rested[k] = run;
        }
        Ok(r)
    }

    /// Recomputes κ, u_d, x_d (and the planned models) in place for new
    /// parameters, e.g. a payload change between moves. Allocates nothing.
    /// The maps of κ are reused while κ stays the same (dwells, y-only moves:
    /// the same values as computing them afresh, in a fraction of the time).
    pub fn recompute(&mut self, p: &Params, cfg: &ControllerConfig) -> Result<(), ControlError> {
        let model = DesignModel::new(*p, cfg.cage_inertia);
        // The map of (48)-(53) is needed only for an unshaped plan.
        let unshaped = cfg.shaper == ShaperKind::None;
        let mut last: Option<(f64, Option<DesiredStateMap>, Option<PlannedModel>)> = None;
        for k in 0..self.y.len() {
            let x_K = self.x[k][0];
            let kappa = x_K / p.l;
            if !(0.0..=1.0).contains(&kappa) {
                return Err(ControlError::PlannedHeightOutsideBeam {
                    t: self.time(k),
                    x_K,
                    l: p.l,
                });
            }
            let (map, ab) = match last {
                Some((kl, map, ab)) if kl.to_bits() == kappa.to_bits() => (map, ab),
                _ => {
                    let map = if unshaped {
                        Some(model.desired_state_map(kappa)?)
                    } else {
                        None
                    };
                    let ab = if self.a_d.is_empty() {
                        None
                    } else {
                        Some(discrete_model(
                            p,
                            kappa,
                            cfg.ts,
                            cfg.discretization,
                            cfg.cage_inertia,
                        )?)
                    };
                    last = Some((kappa, map, ab));
                    (map, ab)
                }
            };
            let (u_d, x_d) = match &map {
                Some(map) => {
                    let d = map.eval(&self.y[k]);
                    (d.u_d, d.x_d)
                }
                None => carriage_reference(&self.y[k], p.T_1y),
            };
            self.kappa[k] = kappa;
            self.u_d[k] = u_d;
            self.x_d[k] = x_d;
            if let Some((a, b)) = ab {
                self.a_d[k] = a;
                self.b_d[k] = b;
            }
        }
        self.anchor_weights(cfg.horizon);
        Ok(())
    }

    /// w_k = max(0, 1 − s_k / M) with s_k the samples since the plan last
    /// rested (every derivative of y_Kd and x_Kd exactly zero).
    fn anchor_weights(&mut self, horizon: usize) {
        let mut since = usize::MAX / 2;
        for k in 0..self.y.len() {
            since = if self.rests(k) {
                0
            } else {
                since.saturating_add(1)
            };
            self.anchor_weight[k] = (1.0 - since as f64 / horizon as f64).max(0.0);
        }
    }

    /// Whether the plan rests at sample k (every derivative of y_Kd and x_Kd
    /// exactly zero; past the stored samples: at the last one).
    pub fn rests(&self, k: usize) -> bool {
        let k = k.min(self.y.len().saturating_sub(1));
        self.y[k][1..].iter().all(|&d| d == 0.0) && self.x[k][1..].iter().all(|&d| d == 0.0)
    }

    /// Whether the plan rests at every sample of `from..=to` (past the
    /// stored samples: at the last one), as [`Reference::rests`] for each,
    /// in constant time.
    pub fn rests_over(&self, from: usize, to: usize) -> bool {
        if from > to {
            return true;
        }
        let last = self.y.len().saturating_sub(1);
        let (a, b) = (from.min(last), to.min(last));
        self.rested.get(b).is_some_and(|&run| run > b - a)
    }

    /// The time of sample k \[s\].
    pub fn time(&self, k: usize) -> f64 {
        self.t0 + k as f64 * self.ts
    }

    /// The number of stored samples (trajectory + one horizon).
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether no samples are stored (never, for a valid trajectory).
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }
}
