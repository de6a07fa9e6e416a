//! The reference computed ahead for a known trajectory (paper, after eq. 37):
//! per sample k the planned κ, the feedforward input u_d (48), the desired
//! state x_d (53) and, for planned scheduling, the discretised model. With
//! an input shaper (`ControllerConfig::shaper`) the trajectory is the shaped
//! plan and u_d, x_d are the carriage's ([`Reference::new`] checks it is shaped).
//!
//! Everything is allocated in [`Reference::new`] for the trajectory plus one
//! horizon past its end (the plan holds its final rest value there), and can
//! be recomputed in place for new parameters: at once
//! ([`Reference::recompute`]), or lazily from a sample on
//! ([`Reference::retarget`]): one horizon at once, each later sample when a
//! cycle first needs it ([`Reference::prepare`]). A sample is a function of
//! the parameters and the plan alone, so both give the same values bit for
//! bit; the lazy one costs a parameter update O(M) instead of O(plan).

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
    /// Samples `fresh.0..fresh.1` hold the values for the present parameters;
    /// with `pending`, the others are computed when first needed.
    fresh: (usize, usize),
    /// The parameters of a lazy recompute ([`Reference::retarget`]) not yet
    /// computed for every sample.
    pending: Option<Pending>,
    /// The smallest and largest planned x_K \[m\] (the height check of a
    /// lazy recompute in constant time).
    x_K_range: (f64, f64),
    /// Samples of the trajectory itself (the rest is the horizon's tail).
    pub samples: usize,
    t0: f64,
    ts: f64,
}

/// A discretised prediction model (A_d, b_d).
type PlannedModel = (Matrix4<f64>, Vector4<f64>);

/// The maps of the last κ computed, reused while κ stays the same.
type Cached = Option<(f64, Option<DesiredStateMap>, Option<PlannedModel>)>;

/// What the samples still to be computed by [`Reference::prepare`] need.
#[derive(Debug, Clone, Copy)]
struct Pending {
    p: Params,
    cfg: ControllerConfig,
    model: DesignModel,
    /// The maps at the κ of sample `fresh.1 - 1`.
    cache: Cached,
}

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
            fresh: (0, 0),
            pending: None,
            x_K_range: (0.0, 0.0),
            samples,
            t0: traj.t[0],
            ts: traj.ts,
        };
        r.recompute(p, cfg)?;
        r.x_K_range =
            r.x.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(x[0]), hi.max(x[0]))
                });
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
        let mut cache = None;
        for k in 0..self.y.len() {
            self.compute(k, p, cfg, &model, &mut cache)?;
        }
        self.anchor_weights(cfg.horizon);
        self.fresh = (0, self.y.len());
        self.pending = None;
        Ok(())
    }

    /// Takes new parameters from sample `from` on, lazily: samples
    /// `from..=through` are computed now, the later ones by
    /// [`Reference::prepare`] when first needed; the values are those of
    /// [`Reference::recompute`] bit for bit. Samples before `from` keep
    /// the values of the parameters before (a cycle does not look back).
    /// `cfg` is the configuration the reference was built with. Allocates
    /// nothing. On error, the samples from `from` on are left partly
    /// recomputed: recompute them for the old parameters.
    pub fn retarget(
        &mut self,
        p: &Params,
        cfg: &ControllerConfig,
        from: usize,
        through: usize,
    ) -> Result<(), ControlError> {
        let (lo, hi) = self.x_K_range;
        if !(0.0..=1.0).contains(&(lo / p.l)) || !(0.0..=1.0).contains(&(hi / p.l)) {
            // The error of the first sample outside the beam, as recompute's.
            if let Some(e) = (0..self.x.len()).find_map(|k| self.kappa_at(k, p).err()) {
                return Err(e);
            }
        }
        let from = from.min(self.y.len() - 1);
        self.pending = Some(Pending {
            p: *p,
            cfg: *cfg,
            model: DesignModel::new(*p, cfg.cage_inertia),
            cache: None,
        });
        self.fresh = (from, from);
        self.prepare(from, through)
    }

    /// Computes the samples of `from..=to` (clipped to the stored ones) not
    /// yet computed for the parameters of the last [`Reference::retarget`];
    /// nothing after [`Reference::recompute`]. Allocates nothing.
    pub fn prepare(&mut self, from: usize, to: usize) -> Result<(), ControlError> {
        let Some(mut t) = self.pending.take() else {
            return Ok(());
        };
        let n = self.y.len();
        let result = self.fill(from, to.min(n - 1), &mut t);
        if self.fresh != (0, n) {
            self.pending = Some(t);
        }
        result
    }

    /// Extends `fresh` over `from..=to` with the samples for `t`'s parameters.
    fn fill(&mut self, from: usize, to: usize, t: &mut Pending) -> Result<(), ControlError> {
        if from < self.fresh.0 {
            let mut cache = None;
            for k in from..self.fresh.0 {
                self.compute(k, &t.p, &t.cfg, &t.model, &mut cache)?;
            }
            self.fresh.0 = from;
        }
        while self.fresh.1 <= to {
            self.compute(self.fresh.1, &t.p, &t.cfg, &t.model, &mut t.cache)?;
            self.fresh.1 += 1;
        }
        Ok(())
    }

    /// κ = x_Kd / l of sample k, or the error for a planned height outside
    /// the beam.
    fn kappa_at(&self, k: usize, p: &Params) -> Result<f64, ControlError> {
        let x_K = self.x[k][0];
        let kappa = x_K / p.l;
        if (0.0..=1.0).contains(&kappa) {
            Ok(kappa)
        } else {
            Err(ControlError::PlannedHeightOutsideBeam {
                t: self.time(k),
                x_K,
                l: p.l,
            })
        }
    }

    /// Computes sample k for the parameters `p` with the design model
    /// `model` of them, reusing the maps in `cache` while κ stays the same.
    fn compute(
        &mut self,
        k: usize,
        p: &Params,
        cfg: &ControllerConfig,
        model: &DesignModel,
        cache: &mut Cached,
    ) -> Result<(), ControlError> {
        let kappa = self.kappa_at(k, p)?;
        let (map, ab) = match *cache {
            Some((kl, map, ab)) if kl.to_bits() == kappa.to_bits() => (map, ab),
            _ => {
                // The map of (48)-(53) is needed only for an unshaped plan.
                let map = if cfg.shaper == ShaperKind::None {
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
                *cache = Some((kappa, map, ab));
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
