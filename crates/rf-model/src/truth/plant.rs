//! The [`TruthPlant`]: construction, the RK4 stability guard, the beam's
//! matrices and frequencies, and stepping.

use super::basis::RitzBasis;
use super::coeffs::{with_coeffs, Fast};
use super::eigen::{gen_eig_hz, max_gen_eig};
use super::reference::Quadrature;
use super::{
    BeamMatrices, BeamModel, Drive, Mat, StateVec, TruthConfig, TruthState, Vec6, IQ, IQD, IX, IXD,
    IY, IYD, IYDD, MAX_MODES,
};
use crate::error::ModelError;
use crate::params::Params;
use crate::plant::{check_height, check_step_inputs, Plant, PlantState};
use nalgebra::{DMatrix, DVector};

/// The radius of the closed left half-disk inside RK4's stability region
/// |1 + z + z²/2 + z³/6 + z⁴/24| <= 1 is 2.6156 (on the imaginary axis the
/// region reaches 2√2, on the real axis 2.785); the guard keeps h|λ| below
/// 2.6.
pub(super) const RK4_RADIUS: f64 = 2.6;

/// Intervals of the κ grid the stability guard bounds |λ| on.
const GUARD_KAPPAS: usize = 20;

/// The truth plant (see the module docs). Implements [`Plant`].
#[derive(Debug, Clone)]
pub struct TruthPlant {
    pub(super) p: Params,
    pub(super) cfg: TruthConfig,
    /// The basis and the κ-independent matrices (quadrature).
    pub(super) quad: Quadrature,
    /// The polynomial coefficients the stages evaluate.
    fast: Fast,
    /// Step with the quadrature evaluation instead (the reference).
    reference: bool,
    h_max: f64,
    pub(super) x: StateVec,
    pub(super) last_v_S: f64,
    t: f64,
}

impl TruthPlant {
    /// A plant at rest at carriage position `y_S` and cage height `x_K`
    /// (0 <= x_K <= l), with its own parameters `p`.
    pub fn new(p: Params, cfg: TruthConfig, y_S: f64, x_K: f64) -> Result<Self, ModelError> {
        p.validate()?;
        cfg.validate()?;
        let quad = Quadrature::new(&p, RitzBasis::new(cfg.modes, p.l)?);
        let fast = Fast::new(&quad)?;
        let mut plant = TruthPlant {
            p,
            cfg,
            quad,
            fast,
            reference: false,
            h_max: f64::INFINITY,
            x: StateVec::zeros(),
            last_v_S: 0.0,
            t: 0.0,
        };
        plant.h_max = plant.compute_h_max()?;
        plant.set_state(&TruthState {
            y_S,
            x_K,
            ..TruthState::default()
        })?;
        Ok(plant)
    }

    /// Evaluates the beam matrices by quadrature at every RK4 stage (`true`)
    /// instead of from their polynomial coefficients (`false`, the
    /// default): the original evaluation, several times slower per stage,
    /// kept as the reference of the accuracy tests and of the closed-loop
    /// benchmark.
    /// Also switches [`Self::matrices`] and everything derived from it.
    #[doc(hidden)]
    pub fn set_reference_evaluation(&mut self, on: bool) {
        self.reference = on;
    }

    /// The RK4 stability guard: r / |λ|max, with |λ|max bounding the
    /// fastest eigenvalue of the clamped beam (max(ω, k_d ω_el²)-style bound
    /// over 21 κ in \[0, 1\]) and of the drives, and r = [`RK4_RADIUS`].
    fn compute_h_max(&self) -> Result<f64, ModelError> {
        let mut lam: f64 = 1.0 / self.p.T_1y;
        lam = lam.max(1.0 / self.p.T_1x);
        if let Drive::SecondOrder { omega, zeta } = self.cfg.drive {
            lam = lam.max(omega * (zeta + (zeta * zeta + 1.0).sqrt()) * 2.0);
        }
        for i in 0..=GUARD_KAPPAS {
            let bm = self.matrices(i as f64 / GUARD_KAPPAS as f64)?;
            let w2_max = max_gen_eig(&bm.k, &bm.m_qq)?;
            let d_max = max_gen_eig(&bm.d, &bm.m_qq)?;
            lam = lam.max(w2_max.max(0.0).sqrt()).max(d_max);
        }
        Ok(RK4_RADIUS / lam)
    }

    /// The configuration.
    pub fn config(&self) -> &TruthConfig {
        &self.cfg
    }

    /// The plant's own parameters.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// The Ritz basis.
    pub fn basis(&self) -> &RitzBasis {
        &self.quad.basis
    }

    /// Number of Ritz functions N.
    pub fn modes(&self) -> usize {
        self.cfg.modes
    }

    /// Simulated time \[s\] (sum of the `dt` of all steps since construction).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The largest RK4 sub-step the plant accepts \[s\] (stability guard).
    pub fn max_substep(&self) -> f64 {
        self.h_max
    }

    /// The number of RK4 sub-steps a step of `dt` seconds uses:
    /// max(config.substeps, ⌈dt / max_substep⌉).
    pub fn substeps_for(&self, dt: f64) -> usize {
        let guard = (dt / self.h_max).ceil();
        if guard.is_finite() && guard > self.cfg.substeps as f64 {
            guard as usize
        } else {
            self.cfg.substeps
        }
    }

    /// Sets the minimum number of RK4 sub-steps per step (>= 1).
    pub fn set_substeps(&mut self, substeps: usize) -> Result<(), ModelError> {
        let cfg = TruthConfig {
            substeps,
            ..self.cfg
        };
        cfg.validate()?;
        self.cfg = cfg;
        Ok(())
    }

    /// M, D, K of the beam at κ, N×N (allocates; not for hot paths).
    pub fn matrices(&self, kappa: f64) -> Result<BeamMatrices, ModelError> {
        crate::matrices::check_kappa(kappa)?;
        let n = self.cfg.modes;
        let (m, my, k) = self.kappa_matrices(kappa * self.p.l);
        let p = &self.p;
        Ok(BeamMatrices {
            m_yy: p.m_S + p.rho * p.A * p.l + p.m_K + p.m_E,
            m_qy: DVector::from_iterator(n, my.iter().take(n).copied()),
            m_qq: DMatrix::from_fn(n, n, |i, j| m[(i, j)]),
            d: DMatrix::from_fn(n, n, |i, j| self.quad.d[(i, j)]),
            k: DMatrix::from_fn(n, n, |i, j| k[(i, j)]),
            k_elastic: DMatrix::from_fn(n, n, |i, j| self.quad.k_el[(i, j)]),
        })
    }

    /// The first N bending frequencies \[Hz\] with the carriage clamped
    /// (velocity-controlled, y_S prescribed): the pencil (K(κ), M_qq(κ)).
    pub fn frequencies(&self, kappa: f64) -> Result<Vec<f64>, ModelError> {
        let bm = self.matrices(kappa)?;
        gen_eig_hz(&bm.k, &bm.m_qq, 0)
    }

    /// The first N bending frequencies \[Hz\] with a free carriage
    /// (force-driven model (4) without force): the (N+1)×(N+1) pencil with
    /// q = \[y_S, q₁..q_N\]; its rigid-body zero is dropped.
    pub fn frequencies_free(&self, kappa: f64) -> Result<Vec<f64>, ModelError> {
        let bm = self.matrices(kappa)?;
        let n = self.cfg.modes;
        let m = DMatrix::from_fn(n + 1, n + 1, |i, j| match (i, j) {
            (0, 0) => bm.m_yy,
            (0, j) => bm.m_qy[j - 1],
            (i, 0) => bm.m_qy[i - 1],
            (i, j) => bm.m_qq[(i - 1, j - 1)],
        });
        let k = DMatrix::from_fn(n + 1, n + 1, |i, j| {
            if i == 0 || j == 0 {
                0.0
            } else {
                bm.k[(i - 1, j - 1)]
            }
        });
        gen_eig_hz(&k, &m, 1)
    }

    /// κ-dependent padded matrices at cage height `xk`: (M_qq, M_qy, K).
    pub(super) fn kappa_matrices(&self, xk: f64) -> (Mat, Vec6, Mat) {
        if self.reference {
            self.quad.kappa_matrices(&self.p, xk)
        } else {
            with_coeffs!(&self.fast, c => c.kappa_matrices(&self.p, xk))
        }
    }

    /// The state derivative for commands (v_S, v_K), q̈ from `beam`.
    #[inline(always)]
    fn deriv<B: BeamModel>(&self, beam: &B, x: &StateVec, v_S: f64, v_K: f64) -> StateVec {
        let p = &self.p;
        let yd = x[IYD];
        let (ydd, y3) = match self.cfg.drive {
            Drive::FirstOrder => ((v_S - yd) / p.T_1y, 0.0),
            Drive::SecondOrder { omega, zeta } => (
                x[IYDD],
                omega * omega * (v_S - yd) - 2.0 * zeta * omega * x[IYDD],
            ),
        };
        let xk = x[IX].clamp(0.0, p.l);
        let xkd = x[IXD];
        let xkdd = (v_K - xkd) / p.T_1x;
        let mut dx = StateVec::zeros();
        dx[IY] = yd;
        dx[IYD] = ydd;
        dx[IYDD] = y3;
        dx[IX] = xkd;
        dx[IXD] = xkdd;
        dx.fixed_rows_mut::<MAX_MODES>(IQ)
            .copy_from(&x.fixed_rows::<MAX_MODES>(IQD));
        beam.accelerate(p, [xk, xkd, xkdd, ydd], x, &mut dx);
        dx
    }

    /// `n` RK4 steps of `h` from `x` with q̈ from `beam`.
    fn rk4<B: BeamModel>(
        &self,
        beam: &B,
        mut x: StateVec,
        v_S: f64,
        v_K: f64,
        h: f64,
        n: usize,
    ) -> StateVec {
        for _ in 0..n {
            let k1 = self.deriv(beam, &x, v_S, v_K);
            let k2 = self.deriv(beam, &(x + k1 * (0.5 * h)), v_S, v_K);
            let k3 = self.deriv(beam, &(x + k2 * (0.5 * h)), v_S, v_K);
            let k4 = self.deriv(beam, &(x + k3 * h), v_S, v_K);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        x
    }
}

impl Plant for TruthPlant {
    /// Advances by `dt` with RK4, [`TruthPlant::substeps_for`]`(dt)` sub-steps.
    /// On error (bad input, the cage leaves the beam, a non-finite state) the
    /// plant is unchanged.
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
        check_step_inputs(v_S, v_K, dt)?;
        let n = self.substeps_for(dt);
        let h = dt / n as f64;
        let x = if self.reference {
            self.rk4(&self.quad, self.x, v_S, v_K, h, n)
        } else {
            with_coeffs!(&self.fast, c => self.rk4(c, self.x, v_S, v_K, h, n))
        };
        check_height(x[IX], self.p.l)?;
        if let Some(bad) = x.iter().find(|v| !v.is_finite()) {
            return Err(ModelError::InvalidArgument {
                name: "truth plant state",
                value: *bad,
                reason: "the integration diverged",
            });
        }
        self.x = x;
        self.last_v_S = v_S;
        self.t += dt;
        Ok(())
    }

    fn state(&self) -> PlantState {
        PlantState {
            y_S: self.x[IY],
            v_1: self.x[IQ],
            y_S_dot: self.x[IYD],
            v_1_dot: self.x[IQD],
            x_K: self.x[IX],
            x_K_dot: self.x[IXD],
            y_K: self.cage_position(),
        }
    }

    fn length(&self) -> f64 {
        self.p.l
    }

    fn set_payload(&mut self, m_K: f64) -> Result<(), ModelError> {
        // The cage terms are evaluated from `p` at every stage; neither the
        // κ-independent beam matrices nor the polynomial coefficients
        // contain m_K.
        self.p = self.p.with("m_K", m_K)?;
        Ok(())
    }
}
