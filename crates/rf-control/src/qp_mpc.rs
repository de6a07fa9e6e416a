//! QP-MPC for the horizontal axis: the tracking cost of the LQR with
//! preview ([`crate::lqr_preview`]: stage weights `lqr.q_*`, `lqr.r`, the
//! terminal weight P of the discrete algebraic Riccati equation on the κ
//! grid, interpolated) over the whole horizon, with the hard bounds
//! |v_S| ≤ v_S_max on every input of the horizon, solved as a QP by the
//! `qp-mpc` crate (Clarabel) on the design model: at the measured κ
//! (`scheduling = "frozen"`) or stage by stage at the planned κ
//! (`"planned"`, the terminal weight at the planned κ of the horizon's end).
//!
//! With no bound active the first input equals the LQR with preview's (the
//! same finite-horizon problem); with active bounds the whole plan respects
//! them.
//!
//! # Memory
//! [`QpMpcLaw::new`] solves the Riccati equation on the κ grid and builds
//! the QP and its solver (all buffers). [`QpMpcLaw::input`] allocates
//! nothing itself; the interior-point solve allocates once per call inside
//! Clarabel (see the `qp-mpc` crate, "Memory"), so this law is the one the
//! control cycle's counting-allocator test leaves out.

use crate::error::ControlError;
use crate::lqr_preview::LqrPreview;
use crate::reference::discrete_model;
use crate::settings::ControllerConfig;
use nalgebra::{Matrix4, Vector4};
use qp_mpc::{QpInfo, TrackingQp};
use rf_model::Params;

/// κ of the model the solver is set up (scaled) with.
const SETUP_KAPPA: f64 = 0.5;

/// The QP-MPC law of one controller.
#[derive(Debug, Clone)]
pub struct QpMpcLaw {
    /// The Riccati grid and the reference window.
    lqr: LqrPreview,
    qp: TrackingQp<4>,
    w: Vec<Vector4<f64>>,
    lo: Vec<f64>,
    hi: Vec<f64>,
    du: Vec<f64>,
}

impl QpMpcLaw {
    /// Solves the Riccati equation on the κ grid of `cfg.lqr` and sets up
    /// the QP of horizon `cfg.horizon` for the design parameters `p`.
    pub fn new(p: &Params, cfg: &ControllerConfig) -> Result<Self, ControlError> {
        let lqr = LqrPreview::new(p, cfg)?;
        let (a, b) = discrete_model(p, SETUP_KAPPA, cfg.ts, cfg.discretization, cfg.cage_inertia)?;
        let m = cfg.horizon;
        let qp = TrackingQp::new(
            m,
            &lqr.weight(),
            cfg.lqr.r,
            &lqr.riccati(SETUP_KAPPA),
            &a,
            &b,
            cfg.qp_mpc,
        )?;
        Ok(QpMpcLaw {
            lqr,
            qp,
            w: vec![Vector4::zeros(); m],
            lo: vec![0.0; m],
            hi: vec![0.0; m],
            du: vec![0.0; m],
        })
    }

    /// Recomputes the Riccati grid for new parameters (between moves).
    /// Allocates nothing.
    pub fn recompute(&mut self, p: &Params, cfg: &ControllerConfig) -> Result<(), ControlError> {
        self.lqr.recompute(p, cfg)
    }

    /// The reference state buffer x_r,0 … x_r,M, filled by the caller.
    pub fn reference_mut(&mut self) -> &mut [Vector4<f64>] {
        self.lqr.reference_mut()
    }

    /// Every stage at the model (a, b) (frozen scheduling).
    pub fn set_all(&mut self, a: &Matrix4<f64>, b: &Vector4<f64>) -> Result<(), ControlError> {
        Ok(self.qp.set_all(a, b)?)
    }

    /// Stage `i` at the model (a, b) (planned scheduling).
    pub fn set_stage(
        &mut self,
        i: usize,
        a: &Matrix4<f64>,
        b: &Vector4<f64>,
    ) -> Result<(), ControlError> {
        Ok(self.qp.set_stage(i, a, b)?)
    }

    /// The command v_S for the state `x`, the feedforward `u_d` (M values),
    /// the reference in [`Self::reference_mut`], the stage models set, the
    /// terminal weight at `kappa_end` and |v_S| ≤ `v_max` on every stage.
    pub fn input(
        &mut self,
        kappa_end: f64,
        x: &Vector4<f64>,
        u_d: &[f64],
        v_max: f64,
    ) -> Result<(f64, QpInfo), ControlError> {
        let m = self.qp.horizon();
        if u_d.len() != m {
            return Err(ControlError::InvalidConfig {
                field: "qp_mpc u_d",
                value: u_d.len() as f64,
                rule: "one feedforward input per stage of the horizon",
            });
        }
        self.qp.set_terminal_weight(&self.lqr.riccati(kappa_end))?;
        let x_r = self.lqr.reference_mut();
        for i in 0..m {
            let (a, b) = self.qp.stage(i).ok_or(ControlError::InvalidConfig {
                field: "qp_mpc stage",
                value: i as f64,
                rule: "a stage of the horizon",
            })?;
            self.w[i] = a * x_r[i] + b * u_d[i] - x_r[i + 1];
            self.lo[i] = -v_max - u_d[i];
            self.hi[i] = v_max - u_d[i];
        }
        let e0 = x - x_r[0];
        let info = self
            .qp
            .solve(&e0, &self.w, &self.lo, &self.hi, &mut self.du)?;
        // δu_0 lies in [−v_max − u_d, v_max − u_d]; the clamp only removes the
        // rounding of the sum, so a limited command means the QP asked for it.
        Ok(((u_d[0] + self.du[0]).clamp(-v_max, v_max), info))
    }
}
