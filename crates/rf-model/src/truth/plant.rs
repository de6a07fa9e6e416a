//! The [`TruthPlant`]: construction, the RK4 stability guard, the beam's
//! matrices and frequencies, and stepping.

use super::basis::RitzBasis;
use super::coeffs::{with_coeffs, Fast};
use super::eigen::{gen_eig_hz, max_gen_eig};
use super::reference::Quadrature;
use super::rosenbrock::{cage_motion, Solver, Tableau, STAGES};
use super::{
    BeamMatrices, BeamModel, Drive, Integrator, Mat, StateVec, TruthConfig, TruthState, Vec6, IQ,
    IQD, IX, IXD, IY, IYD, IYDD, MAX_MODES,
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

/// h λ_slow of the Rosenbrock-W method's sub-step (see
/// [`TruthPlant::integrator_for`]): its local error on a rate λ is of order
/// (hλ)⁴, 6e-6 relative per sub-step at 0.05. For `lab_rig` (λ_slow =
/// 1/T_1y = 50 1/s) that is 3 sub-steps per 3 ms; with 2 the fast move of
/// `tests/truth_accuracy.rs` ended 1.4e-6 m from RK4 in v(l), with 3
/// 3.6e-7 m (third order: ×8 per halving).
pub(super) const W_RATE_STEP: f64 = 0.05;

/// The cost of a Rosenbrock-W stage (the RK4 stage plus the solve and its
/// share of the per-sample Jacobian) in RK4 stages, roughly, from a profile
/// of N = 6 in closed loop. The choice it makes for `lab_rig` holds for any
/// value between 4/3 and 16/3 (N = 4: 4 RK4 sub-steps against 3 W; N = 5:
/// 16 against 3).
pub(super) const W_STAGE_COST: f64 = 1.5;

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
    /// The largest sub-step of the Rosenbrock-W method (accuracy rule).
    h_w: f64,
    /// The integrator chosen by the caller (`None`: the cheaper one).
    integrator: Option<Integrator>,
    tab: Tableau,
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
            h_w: f64::INFINITY,
            integrator: None,
            tab: Tableau::ros34pw2(),
            x: StateVec::zeros(),
            last_v_S: 0.0,
            t: 0.0,
        };
        plant.h_max = plant.compute_h_max()?;
        plant.h_w = plant.compute_h_w()?;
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

    /// The Rosenbrock-W method's sub-step rule: [`W_RATE_STEP`] / λ_slow,
    /// with λ_slow the fastest rate the motion is made of rather than the
    /// fastest rate of the system: the drives' lags 1/T_1y, 1/T_1x (or the
    /// second-order drive's ω (ζ + √(ζ² + 1)), integrated explicitly by the
    /// method) and the first bending frequency ω₁ over 21 κ. The stiff
    /// higher modes are in the method's Jacobian and do not limit it.
    fn compute_h_w(&self) -> Result<f64, ModelError> {
        let mut lam: f64 = (1.0 / self.p.T_1y).max(1.0 / self.p.T_1x);
        if let Drive::SecondOrder { omega, zeta } = self.cfg.drive {
            lam = lam.max(omega * (zeta + (zeta * zeta + 1.0).sqrt()));
        }
        for i in 0..=GUARD_KAPPAS {
            let w1 = self.frequencies(i as f64 / GUARD_KAPPAS as f64)?[0];
            lam = lam.max(2.0 * std::f64::consts::PI * w1);
        }
        Ok(W_RATE_STEP / lam)
    }

    /// The integrator and number of sub-steps a step of `dt` seconds uses.
    ///
    /// RK4 takes [`Self::substeps_for`]`(dt)` sub-steps (the stability guard);
    /// the Rosenbrock-W method (ROS34PW2, linearly implicit, L-stable) takes
    /// max(config.substeps, ⌈dt / h_w⌉) with the accuracy rule h_w of the
    /// slow rates, independent of the stiff modes. Unless fixed by
    /// [`Self::set_integrator`] the plant takes the cheaper one (a W stage
    /// costs about 1.5 RK4 stages): RK4 for `lab_rig` with
    /// N = 1..4, ROS34PW2 with N = 5, 6, where RK4 needs 16 and 48
    /// sub-steps per 3 ms for stability alone.
    pub fn integrator_for(&self, dt: f64) -> (Integrator, usize) {
        let rk4 = self.substeps_for(dt);
        let guard = (dt / self.h_w).ceil();
        let w = if guard.is_finite() && guard > self.cfg.substeps as f64 {
            guard as usize
        } else {
            self.cfg.substeps
        };
        match self.integrator {
            Some(Integrator::Rk4) => (Integrator::Rk4, rk4),
            Some(Integrator::RosenbrockW) => (Integrator::RosenbrockW, w),
            None if (w as f64) * W_STAGE_COST < rk4 as f64 => (Integrator::RosenbrockW, w),
            None => (Integrator::Rk4, rk4),
        }
    }

    /// Fixes the integrator (`None`: the cheaper one, the default; see
    /// [`Self::integrator_for`]).
    pub fn set_integrator(&mut self, integrator: Option<Integrator>) {
        self.integrator = integrator;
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

    /// The number of RK4 sub-steps a step of `dt` seconds needs:
    /// max(config.substeps, ⌈dt / max_substep⌉) (used when the plant
    /// integrates with RK4, see [`Self::integrator_for`]).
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

    /// `n` ROS34PW2 steps of `h` from `x` with q̈ from `beam`, the
    /// Jacobian frozen at `x` (see [`super::rosenbrock`]).
    #[allow(clippy::too_many_arguments)]
    fn rosenbrock<B: BeamModel>(
        &self,
        beam: &B,
        tab: &Tableau,
        mut x: StateVec,
        v_S: f64,
        v_K: f64,
        h: f64,
        n: usize,
    ) -> Result<StateVec, ModelError> {
        let p = &self.p;
        let xk = x[IX].clamp(0.0, p.l);
        let (m, _, k) = beam.kappa_matrices(p, xk);
        let shapes = [0, 1, 2, 3].map(|i| self.quad.basis.vec(i, xk));
        let (xkd, xkdd) = (x[IXD], (v_K - x[IXD]) / p.T_1x);
        let cage = cage_motion(&shapes, xkd, xkdd, p.m_K, p.theta_K);
        let solver = Solver::new(
            tab,
            h,
            m,
            &self.quad.d,
            k,
            cage,
            self.cfg.drive,
            p.T_1y,
            p.T_1x,
        )?;
        for _ in 0..n {
            let mut u = [StateVec::zeros(); STAGES];
            for i in 0..STAGES {
                let mut y = x;
                let mut r = StateVec::zeros();
                for (j, uj) in u[..i].iter().enumerate() {
                    y += uj * tab.a[i][j];
                    r += uj * (tab.c[i][j] / h);
                }
                r += self.deriv(beam, &y, v_S, v_K);
                u[i] = solver.solve(&r);
            }
            for (ui, mi) in u.iter().zip(&tab.m) {
                x += ui * *mi;
            }
        }
        Ok(x)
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
    /// Advances by `dt` with the integrator and sub-steps of
    /// [`TruthPlant::integrator_for`]`(dt)`. On error (bad input, the cage
    /// leaves the beam, a non-finite state) the plant is unchanged.
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
        check_step_inputs(v_S, v_K, dt)?;
        let (integrator, n) = if self.reference {
            // The original integrator: RK4 with the guard's sub-steps.
            (Integrator::Rk4, self.substeps_for(dt))
        } else {
            self.integrator_for(dt)
        };
        let h = dt / n as f64;
        let x = match (self.reference, integrator) {
            (true, _) => self.rk4(&self.quad, self.x, v_S, v_K, h, n),
            (false, Integrator::Rk4) => {
                with_coeffs!(&self.fast, c => self.rk4(c, self.x, v_S, v_K, h, n))
            }
            (false, Integrator::RosenbrockW) => with_coeffs!(&self.fast, c => {
                self.rosenbrock(c, &self.tab, self.x, v_S, v_K, h, n)
            })?,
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
