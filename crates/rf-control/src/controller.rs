//! The decentralised controller of section 3 and 4.4 and its control cycle.
//!
//! - Vertical axis, eq. (16): v_K = K_R (x_Kd − x_K) + ẋ_Kd + T_1x ẍ_Kd.
//! - Horizontal axis: the terminal-state MPC of mpc-core on the Euler-
//!   discretised design model (42), started from the reference input vector
//!   u^(d) (warm start (b), eq. 35-37) with the desired state x_d (53) at
//!   the end of the horizon; v_S = v\[0\] (37).
//!   With [`ReferenceMethod::Blended`] (beyond the paper) the terminal target
//!   while the plan rests is instead the prediction model's response to
//!   u^(d) from x_d at the horizon's start, so only the deviation from the
//!   desired state is corrected (no action ahead of a move).
//! - The horizontal law is a setting ([`HorizontalLaw`]): besides the MPC,
//!   the peers of a comparison run on the same estimate, design model,
//!   reference and vertical channel: an LQR with preview
//!   ([`crate::lqr_preview`]), the flatness-based 2-DOF law (u_d plus a PI
//!   on the carriage position and optional gauge damping) and the
//!   feedforward u_d alone, and a QP-MPC with hard input bounds
//!   ([`crate::qp_mpc`]).
//!
//! # Memory
//! [`Controller::new`] allocates the reference (trajectory length plus one
//! horizon), the MPC's workspace, two input vectors of length M and, for
//! the LQR with preview and the QP-MPC, its κ grid and a horizon of
//! reference states, for the QP-MPC also its QP and solver.
//! [`Controller::cycle`] allocates nothing (a test proves it with a counting
//! allocator) and is deterministic, except that with `law = "qp_mpc"` the
//! solver (Clarabel) allocates once per solve.

use crate::error::ControlError;
use crate::lqr_preview::LqrPreview;
use crate::qp_mpc::QpMpcLaw;
use crate::reference::{discrete_model, Reference};
use crate::settings::{ControllerConfig, HorizontalLaw, ReferenceMethod, Scheduling, WarmStart};
use mpc_core::{LtvModel, StepInfo, TerminalMpc};
use nalgebra::{Matrix4, Vector4};
use rf_model::Params;
use rf_traj::Trajectory;

/// The state the controller acts on (measured, or estimated by an observer):
/// the six values in the order of `rf_model::sensors::StateSensors`. The
/// plant's true state is `rf_model::plant::PlantState` (with y_K (43)).
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StateMeasurement {
    /// Carriage position y_S \[m\].
    pub y_S: f64,
    /// Tip deflection v_1 \[m\].
    pub v_1: f64,
    /// Carriage velocity ẏ_S \[m/s\].
    pub y_S_dot: f64,
    /// Deflection rate v̇_1 \[m/s\].
    pub v_1_dot: f64,
    /// Cage height x_K \[m\].
    pub x_K: f64,
    /// Cage vertical velocity ẋ_K \[m/s\] (not used by (16); kept for observers).
    pub x_K_dot: f64,
}

impl StateMeasurement {
    const NAMES: [&'static str; 6] = ["y_S", "v_1", "y_S_dot", "v_1_dot", "x_K", "x_K_dot"];

    /// The values in field order.
    pub fn to_array(&self) -> [f64; 6] {
        [
            self.y_S,
            self.v_1,
            self.y_S_dot,
            self.v_1_dot,
            self.x_K,
            self.x_K_dot,
        ]
    }

    /// From values in field order.
    pub fn from_array(a: [f64; 6]) -> Self {
        StateMeasurement {
            y_S: a[0],
            v_1: a[1],
            y_S_dot: a[2],
            v_1_dot: a[3],
            x_K: a[4],
            x_K_dot: a[5],
        }
    }

    /// The true state of a plant, as if every state were measured exactly.
    pub fn from_plant(s: &rf_model::plant::PlantState) -> Self {
        StateMeasurement {
            y_S: s.y_S,
            v_1: s.v_1,
            y_S_dot: s.y_S_dot,
            v_1_dot: s.v_1_dot,
            x_K: s.x_K,
            x_K_dot: s.x_K_dot,
        }
    }

    fn check(&self) -> Result<(), ControlError> {
        for (field, value) in Self::NAMES.iter().zip(self.to_array()) {
            if !value.is_finite() {
                return Err(ControlError::NonFiniteMeasurement { field, value });
            }
        }
        Ok(())
    }
}

/// κ = x_K / l of the measured cage height, in \[0, 1\].
fn measured_kappa(meas: &StateMeasurement, p: &Params) -> Result<f64, ControlError> {
    let kappa = meas.x_K / p.l;
    if !(0.0..=1.0).contains(&kappa) {
        return Err(ControlError::MeasuredKappaOutOfRange {
            x_K: meas.x_K,
            kappa,
        });
    }
    Ok(kappa)
}

/// The two velocity commands of one cycle and what produced them.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Carriage velocity command v_S \[m/s\] (within ±v_S_max).
    pub v_S: f64,
    /// Cage velocity command v_K \[m/s\] (within ±v_K_max).
    pub v_K: f64,
    /// The feedforward input u_d of this sample \[m/s\].
    pub u_d: f64,
    /// `true` if a command had to be limited.
    pub saturated: bool,
    /// The MPC step's diagnostics (`None` with another law).
    pub mpc: Option<StepInfo>,
    /// The QP solve's diagnostics (`law = "qp_mpc"` only).
    pub qp: Option<qp_mpc::QpInfo>,
}

/// The decentralised rack-feeder controller for one planned trajectory.
#[derive(Debug, Clone)]
pub struct Controller {
    params: Params,
    cfg: ControllerConfig,
    reference: Reference,
    mpc: TerminalMpc<4>,
    model: LtvModel<4>,
    /// The improved input vector v_{k,M} of the last step.
    v: Vec<f64>,
    /// The initial input vector for warm start (a).
    u_shift: Vec<f64>,
    started: bool,
    /// The LQR with preview (with `law = lqr_preview` only).
    lqr: Option<LqrPreview>,
    /// The QP-MPC (with `law = qp_mpc` only).
    qp: Option<QpMpcLaw>,
    /// The MPC on the rest horizon (`rest_horizon` in 1..M only).
    rest: Option<RestMpc>,
    /// The flatness law's integral of the carriage position error \[m s\].
    integral: f64,
    /// The sample after the last cycle's (none before the first cycle): a
    /// parameter update recomputes the reference lazily from there.
    next: Option<usize>,
}

/// The terminal-state MPC on the shorter horizon used while the plan rests.
#[derive(Debug, Clone)]
struct RestMpc {
    mpc: TerminalMpc<4>,
    model: LtvModel<4>,
    v: Vec<f64>,
    /// Cycles left in which a deflected beam selects the rest horizon.
    hold: usize,
}

impl Controller {
    /// Prepares the controller for `traj` with the design parameters `params`.
    pub fn new(
        params: Params,
        cfg: ControllerConfig,
        traj: &Trajectory,
    ) -> Result<Self, ControlError> {
        let reference = Reference::new(traj, &params, &cfg)?;
        let m = cfg.horizon;
        Ok(Controller {
            params,
            cfg,
            reference,
            mpc: TerminalMpc::new(m, cfg.mpc_config())?,
            model: LtvModel::new(m)?,
            v: vec![0.0; m],
            u_shift: vec![0.0; m],
            started: false,
            lqr: match cfg.law {
                HorizontalLaw::LqrPreview => Some(LqrPreview::new(&params, &cfg)?),
                _ => None,
            },
            qp: match cfg.law {
                HorizontalLaw::QpMpc => Some(QpMpcLaw::new(&params, &cfg)?),
                _ => None,
            },
            rest: match cfg.rest_horizon {
                r if r > 0 && r < m && cfg.law == HorizontalLaw::Mpc => Some(RestMpc {
                    mpc: TerminalMpc::new(r, cfg.mpc_config())?,
                    model: LtvModel::new(r)?,
                    v: vec![0.0; r],
                    hold: 0,
                }),
                _ => None,
            },
            integral: 0.0,
            next: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The design parameters in use.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The precomputed reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The number of samples of the trajectory.
    pub fn samples(&self) -> usize {
        self.reference.samples
    }

    /// The last improved input vector v_{k,M}.
    pub fn input_vector(&self) -> &[f64] {
        &self.v
    }

    /// Swaps in new design parameters (e.g. a new m_K after a pick) and
    /// recomputes the reference in place: all of it before the first cycle;
    /// after one, the next cycle's horizon at once and each later sample
    /// when a cycle first needs it ([`Reference::retarget`]: the same
    /// values, in O(M)). Allocates nothing. On error the controller keeps
    /// its old parameters.
    pub fn set_params(&mut self, params: Params) -> Result<(), ControlError> {
        params.validate()?;
        let recomputed = match self.next {
            None => self.reference.recompute(&params, &self.cfg),
            Some(k) => self
                .reference
                .retarget(&params, &self.cfg, k, k + self.cfg.horizon),
        };
        if let Err(e) = recomputed {
            // Restore the consistent state with the old parameters.
            self.reference.recompute(&self.params, &self.cfg)?;
            return Err(e);
        }
        if let Some(lqr) = &mut self.lqr {
            if let Err(e) = lqr.recompute(&params, &self.cfg) {
                lqr.recompute(&self.params, &self.cfg)?;
                self.reference.recompute(&self.params, &self.cfg)?;
                return Err(e);
            }
        }
        if let Some(qp) = &mut self.qp {
            if let Err(e) = qp.recompute(&params, &self.cfg) {
                qp.recompute(&self.params, &self.cfg)?;
                self.reference.recompute(&self.params, &self.cfg)?;
                return Err(e);
            }
        }
        self.params = params;
        Ok(())
    }

    /// Exchanges the reference for `other` (computed off the real-time
    /// thread with [`Reference::new`] for `params`, e.g. the next move with
    /// its payload) and takes `params` as the design parameters. Nothing is
    /// allocated or freed: the vectors change hands, and `other` then holds
    /// the old reference (to be dropped off the real-time thread). Errors,
    /// and changes nothing, if `other` does not extend one horizon past its
    /// samples or lacks the planned models this configuration schedules on.
    pub fn swap_reference(
        &mut self,
        other: &mut Reference,
        params: Params,
    ) -> Result<(), ControlError> {
        let planned = self.cfg.scheduling == Scheduling::Planned;
        let n = other.samples + self.cfg.horizon + 1;
        if other.samples == 0
            || other.len() < n
            || (planned && (other.a_d.len() < n || other.b_d.len() < n))
        {
            return Err(ControlError::InvalidConfig {
                field: "reference",
                value: other.len() as f64,
                rule: "a reference of at least its samples plus one horizon (with the \
                       planned models when scheduling is 'planned')",
            });
        }
        std::mem::swap(&mut self.reference, other);
        self.params = params;
        Ok(())
    }

    /// Makes sure the reference holds the present parameters' values for
    /// the samples a cycle at `k` reads (k to k + M), e.g. before reading
    /// `reference().u_d[k]` without a cycle. Allocates nothing.
    pub fn prepare_reference(&mut self, k: usize) -> Result<(), ControlError> {
        self.reference.prepare(k, k + self.cfg.horizon)
    }

    /// Resets the warm start (e.g. when the controller is switched on).
    pub fn reset(&mut self) {
        self.started = false;
        self.integral = 0.0;
        if let Some(rest) = &mut self.rest {
            rest.hold = 0;
        }
    }

    /// One control cycle at sample `k` (clamped to the last sample past the
    /// end, where the plan rests) from the measured or estimated state.
    /// Allocates nothing.
    pub fn cycle(&mut self, k: usize, meas: &StateMeasurement) -> Result<Command, ControlError> {
        meas.check()?;
        let k = k.min(self.reference.samples.saturating_sub(1));
        self.prepare_reference(k)?;
        self.next = Some(k + 1);
        let r = &self.reference;
        let p = &self.params;
        let cfg = &self.cfg;
        let m = cfg.horizon;

        // Vertical axis, eq. (16).
        let xr = r.x[k];
        let v_K_raw = cfg.K_R * (xr[0] - meas.x_K) + xr[1] + p.T_1x * xr[2];

        // Horizontal axis: only the law differs between the rows of a comparison.
        let u_d = r.u_d[k];
        let mut info = None;
        let mut qp_info = None;
        let rest_window = match &mut self.rest {
            Some(rest) if r.rests_over(k.saturating_sub(m), k + m) => {
                if meas.v_1.abs() >= cfg.rest_deflection {
                    rest.hold = m;
                }
                let deflected = rest.hold > 0;
                rest.hold = rest.hold.saturating_sub(1);
                deflected
            }
            Some(rest) => {
                rest.hold = 0;
                false
            }
            None => false,
        };
        let v_S_raw = match cfg.law {
            HorizontalLaw::Mpc if rest_window => {
                // The plan rests over the whole horizon and the beam was
                // deflected within the last horizon: the shorter one.
                let rest = self.rest.as_mut().ok_or(ControlError::InvalidConfig {
                    field: "rest_horizon",
                    value: f64::NAN,
                    rule: "prepared at construction",
                })?;
                let n = cfg.rest_horizon;
                set_model(&mut rest.model, r, p, cfg, k, n, meas)?;
                let x0 = Vector4::new(meas.y_S, meas.v_1, meas.y_S_dot, meas.v_1_dot);
                // At rest x_d is constant, so the paper's and the blended target agree.
                let u_init = &r.u_d[k..k + n];
                let step = rest
                    .mpc
                    .step(&rest.model, &x0, u_init, &r.x_d[k + n], &mut rest.v)?;
                info = Some(step);
                rest.v[0]
            }
            HorizontalLaw::Mpc => {
                set_model(&mut self.model, r, p, cfg, k, m, meas)?;
                let x0 = Vector4::new(meas.y_S, meas.v_1, meas.y_S_dot, meas.v_1_dot);
                let x_d = match cfg.reference {
                    ReferenceMethod::Blended if r.anchor_weight[k] > 0.0 => {
                        let x_a =
                            mpc_core::predict_terminal(&self.model, &r.x_d[k], &r.u_d[k..k + m])?;
                        r.x_d[k + m] + (x_a - r.x_d[k + m]) * r.anchor_weight[k]
                    }
                    _ => r.x_d[k + m],
                };
                let u_init: &[f64] = match cfg.warm_start {
                    WarmStart::Reference => &r.u_d[k..k + m],
                    WarmStart::Shift => {
                        if self.started {
                            self.u_shift.copy_from_slice(&self.v);
                            mpc_core::shift(&mut self.u_shift, r.u_d[k + m - 1]);
                        } else {
                            self.u_shift.copy_from_slice(&r.u_d[k..k + m]);
                        }
                        &self.u_shift
                    }
                };
                let step = self.mpc.step(&self.model, &x0, u_init, &x_d, &mut self.v)?;
                self.started = true;
                info = Some(step);
                self.v[0]
            }
            HorizontalLaw::LqrPreview => {
                let kappa = measured_kappa(meas, p)?;
                let (a, b) =
                    discrete_model(p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia)?;
                let lqr = self.lqr.as_mut().ok_or(ControlError::InvalidConfig {
                    field: "law",
                    value: f64::NAN,
                    rule: "lqr_preview prepared at construction",
                })?;
                reference_window(lqr.reference_mut(), r, cfg, k, |_| (a, b));
                let x0 = Vector4::new(meas.y_S, meas.v_1, meas.y_S_dot, meas.v_1_dot);
                lqr.input(kappa, &a, &b, &x0, &r.u_d[k..k + m])
            }
            HorizontalLaw::Flatness2Dof => {
                let f = &cfg.flatness;
                let x_d = &r.x_d[k];
                let e = x_d[0] - meas.y_S;
                let v = u_d + f.k_p * e + f.k_i * self.integral - f.k_v1 * (meas.v_1_dot - x_d[3]);
                // Conditional integration: the integral holds while the
                // command is limited (anti-windup).
                if v.abs() < cfg.v_S_max {
                    self.integral += cfg.ts * e;
                }
                v
            }
            HorizontalLaw::FeedforwardOnly => u_d,
            HorizontalLaw::QpMpc => {
                let kappa = measured_kappa(meas, p)?;
                let qp = self.qp.as_mut().ok_or(ControlError::InvalidConfig {
                    field: "law",
                    value: f64::NAN,
                    rule: "qp_mpc prepared at construction",
                })?;
                let kappa_end = match cfg.scheduling {
                    Scheduling::Frozen => {
                        let (a, b) =
                            discrete_model(p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia)?;
                        qp.set_all(&a, &b)?;
                        reference_window(qp.reference_mut(), r, cfg, k, |_| (a, b));
                        kappa
                    }
                    Scheduling::Planned => {
                        for i in 0..m {
                            qp.set_stage(i, &r.a_d[k + i], &r.b_d[k + i])?;
                        }
                        reference_window(qp.reference_mut(), r, cfg, k, |i| {
                            (r.a_d[k + i], r.b_d[k + i])
                        });
                        r.kappa[k + m]
                    }
                };
                let x0 = Vector4::new(meas.y_S, meas.v_1, meas.y_S_dot, meas.v_1_dot);
                let (v, step) = qp.input(kappa_end, &x0, &r.u_d[k..k + m], cfg.v_S_max)?;
                qp_info = Some(step);
                v
            }
        };

        let v_S = v_S_raw.clamp(-cfg.v_S_max, cfg.v_S_max);
        let v_K = v_K_raw.clamp(-cfg.v_K_max, cfg.v_K_max);
        Ok(Command {
            v_S,
            v_K,
            u_d,
            saturated: v_S != v_S_raw || v_K != v_K_raw,
            mpc: info,
            qp: qp_info,
        })
    }
}

/// Sets the `n` stages of the prediction model from sample `k`: at the
/// measured κ (frozen) or along the plan (planned).
fn set_model(
    model: &mut LtvModel<4>,
    r: &Reference,
    p: &Params,
    cfg: &ControllerConfig,
    k: usize,
    n: usize,
    meas: &StateMeasurement,
) -> Result<(), ControlError> {
    let kappa = measured_kappa(meas, p)?;
    match cfg.scheduling {
        Scheduling::Frozen => {
            let (a, b) = discrete_model(p, kappa, cfg.ts, cfg.discretization, cfg.cage_inertia)?;
            model.set_all(&a, &b);
        }
        Scheduling::Planned => {
            for i in 0..n {
                model.set_stage(i, &r.a_d[k + i], &r.b_d[k + i])?;
            }
        }
    }
    Ok(())
}

/// The reference state x_r,0 … x_r,M over the window from sample `k`: x_d,
/// or with the blended target the same blend of x_d and the model's own
/// response to u^(d) from x_d(t_k) as the MPC's target, the response
/// through `model(i)` = (A_i, b_i) of stage i.
fn reference_window(
    x_r: &mut [Vector4<f64>],
    r: &Reference,
    cfg: &ControllerConfig,
    k: usize,
    model: impl Fn(usize) -> (Matrix4<f64>, Vector4<f64>),
) {
    let m = cfg.horizon;
    let w = match cfg.reference {
        ReferenceMethod::Blended => r.anchor_weight[k],
        ReferenceMethod::Paper => 0.0,
    };
    let mut x_a = r.x_d[k];
    for (i, xr) in x_r.iter_mut().enumerate() {
        *xr = r.x_d[k + i] + (x_a - r.x_d[k + i]) * w;
        if i < m {
            let (a, b) = model(i);
            x_a = a * x_a + b * r.u_d[k + i];
        }
    }
}
