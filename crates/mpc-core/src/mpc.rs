//! The Gauss-Newton step of the terminal-state-error MPC (eq. 20-31, 38-41).

use nalgebra::{SMatrix, SVector};

use crate::cholesky::factor_solve;
use crate::kernels::{add_outer, axpy, col, dot, matmul, matvec, matvec_seq, vector};
use crate::{MpcConfig, MpcError, PredictionModel, Structure};

/// Diagnostics of one [`TerminalMpc::step`] (a plain `Copy` value).
///
/// "Cost" is J_MPC = ½|e|² of (22), or ½(|e|² + z²) with the input penalty
/// (40)-(41) configured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepInfo {
    /// Cost at the initial input vector (`u_init`).
    pub cost_before: f64,
    /// Cost at the returned input vector `v`. For [`Structure::Linear`] and
    /// [`Structure::TimeInvariant`] models the terminal error is updated as
    /// `e + η J Δu` (exact for linear models, up to rounding) instead of a
    /// new forward prediction.
    pub cost_after: f64,
    /// Step width η of the last iteration (0 if its line search left the
    /// input unchanged).
    pub eta: f64,
    /// Armijo cost evaluations, summed over the iterations (0 without
    /// Armijo; at most `iterations · max_trials`).
    pub trials: u32,
    /// Gauss-Newton iterations performed (fewer than configured only when a
    /// line search left the input unchanged, after which nothing would change).
    pub iterations: u32,
    /// |[e; z]| at `v` (|e| without bounds).
    pub residual_norm: f64,
    /// |e| = |φ_M(x_0, v) − x_d| at `v` (21).
    pub terminal_error_norm: f64,
    /// z(v) of (41) (0 without bounds).
    pub penalty: f64,
    /// |Δu| of (30) in the last iteration (before scaling by η), computed
    /// as (λᵀ S λ)^½.
    pub delta_u_norm: f64,
    /// `true` if the last iteration used the penalty row (S of size (N+1)×(N+1)).
    pub penalty_active: bool,
    /// `true` if in some iteration no Armijo trial met the sufficient-decrease
    /// condition (the smallest trial was then taken if it decreased the cost,
    /// else the input was left unchanged).
    pub line_search_failed: bool,
}

/// The terminal-state-error MPC of section 4 for a state of dimension `N` and
/// one scalar input per stage. See the [crate documentation](crate) for the
/// problem, the algorithm and the memory model.
#[derive(Debug, Clone)]
pub struct TerminalMpc<const N: usize> {
    config: MpcConfig,
    horizon: usize,
    /// x_0 … x_M of the current iterate (nonlinear models only), M + 1.
    traj: Vec<SVector<f64, N>>,
    /// x_0 … x_M of a line-search candidate (nonlinear models only), M + 1.
    traj_cand: Vec<SVector<f64, N>>,
    /// The N × M Jacobian ∂φ_M/∂u (38, 39), one column per stage.
    jac: Vec<SVector<f64, N>>,
    /// ∂z/∂u, the penalty row of the extended Jacobian, M.
    grad_z: Vec<f64>,
    /// Δu of (30), M.
    du: Vec<f64>,
    /// Row-major (N+1)² workspace: μI + S, then its Cholesky factor.
    chol: Vec<f64>,
    /// Right-hand side r = [e; z], then λ of (29), N + 1.
    lambda: Vec<f64>,
    /// J Jᵀ (column-major N × N).
    s_ee: [[f64; N]; N],
    /// J ∂z/∂uᵀ.
    s_ez: [f64; N],
    /// |∂z/∂u|².
    s_zz: f64,
    /// Rows of the last solved system (N or N + 1).
    rows: usize,
    /// Use the AVX2 copy of the step where available (see [`Self::run`]).
    simd: bool,
}

fn check_len(what: &'static str, got: usize, expected: usize) -> Result<(), MpcError> {
    if got == expected {
        Ok(())
    } else {
        Err(MpcError::LengthMismatch {
            what,
            expected,
            got,
        })
    }
}

fn check_finite(what: &'static str, x: &[f64]) -> Result<(), MpcError> {
    // Branch-free scan of the exponent bits first (vectorises); locate the
    // entry only on failure.
    const EXP: u64 = 0x7ff0_0000_0000_0000;
    if x.iter()
        .fold(0u64, |bad, v| bad | u64::from(v.to_bits() & EXP == EXP))
        == 0
    {
        return Ok(());
    }
    let index = x.iter().position(|v| !v.is_finite()).unwrap_or(0);
    Err(MpcError::NonFinite { what, index })
}

/// The bounds and weight of the penalty (40).
#[derive(Clone, Copy)]
struct Penalty {
    on: bool,
    lo: f64,
    hi: f64,
    w: f64,
}

impl Penalty {
    /// h(u) of (40): w (u − u_max)² above, w (u_min − u)² below, 0 inside.
    #[inline(always)]
    fn h(&self, u: f64) -> f64 {
        if u > self.hi {
            let d = u - self.hi;
            self.w * d * d
        } else if u < self.lo {
            let d = self.lo - u;
            self.w * d * d
        } else {
            0.0
        }
    }

    /// dh/du.
    #[inline(always)]
    fn dh(&self, u: f64) -> f64 {
        if u > self.hi {
            2.0 * self.w * (u - self.hi)
        } else if u < self.lo {
            -2.0 * self.w * (self.lo - u)
        } else {
            0.0
        }
    }
}

#[inline(always)]
fn norm_sq<const N: usize>(e: &SVector<f64, N>) -> f64 {
    dot(e, col(e))
}

#[inline(always)]
fn cost<const N: usize>(e: &SVector<f64, N>, z: f64) -> f64 {
    0.5 * (norm_sq(e) + z * z)
}

/// Predicts φ_M(x_0, u) of (20) by `u.len()` applications of
/// [`PredictionModel::predict`].
///
/// Errors: `u.len() != model.stages()`.
pub fn predict_terminal<const N: usize, P: PredictionModel<N> + ?Sized>(
    model: &P,
    x0: &SVector<f64, N>,
    u: &[f64],
) -> Result<SVector<f64, N>, MpcError> {
    check_len("u", u.len(), model.stages())?;
    let mut x = *x0;
    for (i, &ui) in u.iter().enumerate() {
        x = model.predict(i, &x, ui);
    }
    Ok(x)
}

impl<const N: usize> TerminalMpc<N> {
    /// Validates `config` and allocates every buffer of the step for the
    /// horizon `horizon = M >= 1` (see the crate docs, "Memory").
    pub fn new(horizon: usize, config: MpcConfig) -> Result<Self, MpcError> {
        if N == 0 {
            return Err(MpcError::InvalidConfig {
                field: "n",
                value: 0.0,
                rule: ">= 1",
            });
        }
        if horizon == 0 {
            return Err(MpcError::InvalidConfig {
                field: "horizon",
                value: 0.0,
                rule: ">= 1",
            });
        }
        config.validate()?;
        let zero = SVector::<f64, N>::zeros();
        Ok(Self {
            config,
            horizon,
            traj: vec![zero; horizon + 1],
            traj_cand: vec![zero; horizon + 1],
            jac: vec![zero; horizon],
            grad_z: vec![0.0; horizon],
            du: vec![0.0; horizon],
            chol: vec![0.0; (N + 1) * (N + 1)],
            lambda: vec![0.0; N + 1],
            s_ee: [[0.0; N]; N],
            s_ez: [0.0; N],
            s_zz: 0.0,
            rows: N,
            simd: true,
        })
    }

    /// Selects the portable (`false`) or, where the CPU has AVX2, the AVX2
    /// (`true`, the default) copy of the step. Both are bit-identical; this
    /// exists for the test that proves it and for profiling.
    #[doc(hidden)]
    pub fn set_simd(&mut self, enabled: bool) {
        self.simd = enabled;
    }

    /// The validated configuration.
    pub fn config(&self) -> &MpcConfig {
        &self.config
    }

    /// The horizon M.
    pub fn horizon(&self) -> usize {
        self.horizon
    }

    /// The columns of J = ∂φ_M/∂u (38, 39) at the input of the last
    /// iteration of the last successful step (column i belongs to u_i).
    pub fn jacobian(&self) -> &[SVector<f64, N>] {
        &self.jac
    }

    /// Δu of (30) of the last iteration of the last successful step.
    pub fn delta_u(&self) -> &[f64] {
        &self.du
    }

    /// λ of (29) of the last iteration of the last successful step
    /// (N entries, N + 1 when the penalty row was active).
    pub fn lambda(&self) -> &[f64] {
        &self.lambda[..self.rows]
    }

    /// One MPC sample: starting from `u_init` (the shifted previous solution
    /// (32), or a reference input vector u^(d) (35)), performs the configured
    /// Gauss-Newton iterations (29)-(31) and writes the improved input vector
    /// v_{k,M} into `v`; `v[0]` is the input to apply (34, 37).
    ///
    /// `model.stages()`, `u_init.len()` and `v.len()` must equal the horizon.
    /// Allocates nothing. On `Err`, `v` is either untouched (invalid
    /// arguments) or holds the last accepted iterate (`u_init` if the first
    /// iteration failed).
    pub fn step<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        u_init: &[f64],
        x_d: &SVector<f64, N>,
        v: &mut [f64],
    ) -> Result<StepInfo, MpcError> {
        check_len("u_init", u_init.len(), self.horizon)?;
        check_len("v", v.len(), self.horizon)?;
        self.check_common(model, x0, x_d)?;
        check_finite("u_init", u_init)?;
        v.copy_from_slice(u_init);
        self.run(model, x0, x_d, v)
    }

    /// [`step`](Self::step) with `u` as both the initial and the improved
    /// input vector.
    pub fn step_in_place<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        u: &mut [f64],
        x_d: &SVector<f64, N>,
    ) -> Result<StepInfo, MpcError> {
        check_len("u", u.len(), self.horizon)?;
        self.check_common(model, x0, x_d)?;
        check_finite("u", u)?;
        self.run(model, x0, x_d, u)
    }

    fn check_common<P: PredictionModel<N> + ?Sized>(
        &self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
    ) -> Result<(), MpcError> {
        check_len("model stages", model.stages(), self.horizon)?;
        check_finite("x0", x0.as_slice())?;
        check_finite("x_d", x_d.as_slice())
    }

    fn penalty(&self) -> Penalty {
        Penalty {
            on: self.config.has_bounds(),
            lo: self.config.u_min.unwrap_or(f64::NEG_INFINITY),
            hi: self.config.u_max.unwrap_or(f64::INFINITY),
            w: self.config.penalty_weight,
        }
    }

    /// Prediction (20) and Jacobian (39) of a time-invariant model in one loop
    /// of two independent Krylov recursions: c ← A c gives the columns
    /// J_{M−1−k} = Aᵏ b, d ← A d gives A^M x_0, and φ_M = A^M x_0 + J u.
    #[inline(always)]
    fn pass_time_invariant<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
    ) -> SVector<f64, N> {
        let (a, b) = model.jacobians(0, x0, v[0]);
        let mut d = *x0;
        let mut c = b;
        let mut s = [[0.0; N]; N];
        let mut ju = [0.0; N];
        for (slot, &u) in self.jac.iter_mut().rev().zip(v.iter().rev()) {
            *slot = c;
            add_outer(&mut s, &c);
            axpy(&mut ju, &c, u);
            c = matvec(&a, &c);
            d = matvec(&a, &d);
        }
        self.s_ee = s;
        d + vector(ju)
    }

    /// Prediction (20) and the backward chain rule (38) of a linear
    /// time-varying model in one backward loop: for i = M−1, …, 0 the column
    /// J_i = P b_i with P = A_{M−1} ⋯ A_{i+1}, then P ← P A_i. At the end
    /// P = A_{M−1} ⋯ A_0 and φ_M = P x_0 + J u, so no separate forward pass.
    #[inline(always)]
    fn pass_linear<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
    ) -> SVector<f64, N> {
        let mut p = SMatrix::<f64, N, N>::identity();
        let mut s = [[0.0; N]; N];
        let mut ju = [0.0; N];
        for (i, (slot, &u)) in self.jac.iter_mut().zip(v.iter()).enumerate().rev() {
            let (a_i, b_i) = model.jacobians(i, x0, u);
            let c = matvec_seq(&p, &b_i);
            *slot = c;
            add_outer(&mut s, &c);
            axpy(&mut ju, &c, u);
            p = matmul(&p, &a_i);
        }
        self.s_ee = s;
        matvec(&p, x0) + vector(ju)
    }

    /// The backward chain rule (38) along the stored trajectory of a
    /// nonlinear model: A_i, b_i at (x_i, u_i); P ← P A_i; J_i = P b_i.
    #[inline(always)]
    fn backward_nonlinear<P: PredictionModel<N> + ?Sized>(&mut self, model: &P, v: &[f64]) {
        let mut p = SMatrix::<f64, N, N>::identity();
        let mut s = [[0.0; N]; N];
        for i in (0..self.horizon).rev() {
            let (a_i, b_i) = model.jacobians(i, &self.traj[i], v[i]);
            let c = matvec(&p, &b_i);
            self.jac[i] = c;
            add_outer(&mut s, &c);
            if i > 0 {
                p = matmul(&p, &a_i);
            }
        }
        self.s_ee = s;
    }

    /// Forward prediction (20) of `v + η Δu` (η = 0: of `v`) into `traj`
    /// (`traj_cand` if `cand`), returning φ_M and z of (41).
    #[inline(always)]
    fn forward_nonlinear<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        v: &[f64],
        eta: f64,
        cand: bool,
        pen: Penalty,
    ) -> (SVector<f64, N>, f64) {
        let traj = if cand {
            &mut self.traj_cand
        } else {
            &mut self.traj
        };
        let mut x = *x0;
        traj[0] = x;
        let mut z = 0.0;
        for (k, (&vk, &dk)) in v.iter().zip(self.du.iter()).enumerate() {
            let u = if cand { vk + eta * dk } else { vk };
            if pen.on {
                z += pen.h(u);
            }
            x = model.predict(k, &x, u);
            traj[k + 1] = x;
        }
        (x, z)
    }

    /// Dispatches to a copy of [`Self::run_portable`] compiled for AVX2 when
    /// the CPU has it. The arithmetic is the same sequence of IEEE-754
    /// additions and multiplications in either copy (no FMA is enabled and
    /// Rust never contracts `a * b + c`), so both give bit-identical results;
    /// only the vector width of the fixed-size kernels differs.
    fn run<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
        v: &mut [f64],
    ) -> Result<StepInfo, MpcError> {
        #[cfg(target_arch = "x86_64")]
        {
            if self.simd && std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: the running CPU supports AVX2 (detected above), the
                // only requirement of a `#[target_feature(enable = "avx2")]` fn.
                return unsafe { self.run_avx2(model, x0, x_d, v) };
            }
        }
        self.run_portable(model, x0, x_d, v)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_avx2<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
        v: &mut [f64],
    ) -> Result<StepInfo, MpcError> {
        self.run_portable(model, x0, x_d, v)
    }

    #[inline(always)]
    #[allow(clippy::needless_range_loop)] // fixed-size index loops over N, as in the kernels
    fn run_portable<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
        v: &mut [f64],
    ) -> Result<StepInfo, MpcError> {
        let structure = model.structure();
        let linear = structure != Structure::Nonlinear;
        let pen = self.penalty();
        let mu = self.config.mu;

        // (20), (21); for linear models also (38), (39).
        let (x_m, mut z) = match structure {
            Structure::TimeInvariant => (self.pass_time_invariant(model, x0, v), 0.0),
            Structure::Linear => (self.pass_linear(model, x0, v), 0.0),
            Structure::Nonlinear => self.forward_nonlinear(model, x0, v, 0.0, false, pen),
        };
        if linear && pen.on {
            z = v.iter().map(|&u| pen.h(u)).sum();
        }
        check_finite("predicted terminal state phi_M", x_m.as_slice())?;
        let mut e = x_m - x_d;
        let cost_before = cost(&e, z);
        if !cost_before.is_finite() {
            return Err(MpcError::NonFinite {
                what: "cost of u_init",
                index: 0,
            });
        }
        let mut cur = cost_before;
        let mut info = StepInfo {
            cost_before,
            cost_after: cost_before,
            eta: 0.0,
            trials: 0,
            iterations: 0,
            residual_norm: 0.0,
            terminal_error_norm: 0.0,
            penalty: z,
            delta_u_norm: 0.0,
            penalty_active: false,
            line_search_failed: false,
        };

        for _ in 0..self.config.iterations {
            if !linear {
                self.backward_nonlinear(model, v);
            }
            info.iterations += 1;

            // The penalty row (40), (41): only when some input violates a bound
            // (inside the bounds z = 0 and ∂z/∂u = 0, the row would be zero).
            let use_z = pen.on && z > 0.0;
            self.s_ez = [0.0; N];
            self.s_zz = 0.0;
            if use_z {
                let mut s_ez = [0.0; N];
                let mut s_zz = 0.0;
                for ((g, &u), c) in self.grad_z.iter_mut().zip(v.iter()).zip(self.jac.iter()) {
                    let gj = pen.dh(u);
                    *g = gj;
                    if gj != 0.0 {
                        let c = col(c);
                        for r in 0..N {
                            s_ez[r] += c[r] * gj;
                        }
                        s_zz += gj * gj;
                    }
                }
                self.s_ez = s_ez;
                self.s_zz = s_zz;
            }
            let d = if use_z { N + 1 } else { N };
            self.rows = d;

            // λ = (μI + S)⁻¹ r (29) by Cholesky.
            for r in 0..N {
                for c in 0..=r {
                    self.chol[r * d + c] = self.s_ee[c][r];
                }
                self.chol[r * d + r] += mu;
                self.lambda[r] = e[r];
            }
            if use_z {
                for c in 0..N {
                    self.chol[N * d + c] = self.s_ez[c];
                }
                self.chol[N * d + N] = self.s_zz + mu;
                self.lambda[N] = z;
            }
            factor_solve(&mut self.chol, d, &mut self.lambda).map_err(|f| {
                MpcError::NotPositiveDefinite {
                    pivot: f.pivot,
                    value: f.value,
                    tolerance: f.tolerance,
                }
            })?;
            let mut lam_e = [0.0; N];
            lam_e.copy_from_slice(&self.lambda[..N]);
            let lam_z = if use_z { self.lambda[N] } else { 0.0 };

            // S λ (without μ): J Δu = −(S λ)_e, and the slope ∇Jᵀ Δu = −rᵀ S λ.
            let mut sl_e = [0.0; N];
            for r in 0..N {
                let mut t = 0.0;
                for c in 0..N {
                    t += self.s_ee[c][r] * lam_e[c];
                }
                sl_e[r] = t + self.s_ez[r] * lam_z;
            }
            let mut sl_z = self.s_zz * lam_z;
            for c in 0..N {
                sl_z += self.s_ez[c] * lam_e[c];
            }
            let slope = -(dot(&e, &sl_e) + z * sl_z);

            // Δu = −Jᵀ λ (30) (extended by the penalty row).
            let mut finite = true;
            for ((dj, c), &g) in self
                .du
                .iter_mut()
                .zip(self.jac.iter())
                .zip(self.grad_z.iter())
            {
                let mut t = dot(c, &lam_e);
                if use_z {
                    t += g * lam_z;
                }
                *dj = -t;
                finite &= t.is_finite();
            }
            if !finite {
                return Err(MpcError::NonFinite {
                    what: "delta_u",
                    index: self.du.iter().position(|d| !d.is_finite()).unwrap_or(0),
                });
            }
            // |Δu|² = λᵀ S λ (no O(M) reduction chain).
            let du_sq = dot(&vector(lam_e), &sl_e) + lam_z * sl_z;
            info.delta_u_norm = du_sq.max(0.0).sqrt();
            info.penalty_active = use_z;

            // Step width: fixed, or Armijo backtracking on J_MPC (22).
            let mut eta = self.config.eta;
            let (mut e_new, mut z_new, mut c_new);
            match self.config.armijo {
                None => {
                    (e_new, z_new, c_new) =
                        self.trial(model, x0, x_d, v, eta, &e, &sl_e, linear, pen);
                    if !c_new.is_finite() {
                        return Err(MpcError::NonFinite {
                            what: "cost after the step",
                            index: 0,
                        });
                    }
                }
                Some(arm) => {
                    let mut accepted = false;
                    let mut k = 0;
                    loop {
                        k += 1;
                        info.trials += 1;
                        (e_new, z_new, c_new) =
                            self.trial(model, x0, x_d, v, eta, &e, &sl_e, linear, pen);
                        if c_new <= cur + arm.c1 * eta * slope {
                            accepted = true;
                            break;
                        }
                        // The last trial (smallest η) is kept for the fallback.
                        if k == arm.max_trials {
                            break;
                        }
                        eta *= arm.rho;
                    }
                    if !accepted {
                        info.line_search_failed = true;
                        // (NaN counts as no decrease.)
                        if c_new.is_nan() || c_new >= cur {
                            // Leave v unchanged: nothing further can change.
                            info.eta = 0.0;
                            break;
                        }
                    }
                }
            }

            // Accept: v ← v + η Δu (31), with the same expression as the trial.
            for (vj, &dj) in v.iter_mut().zip(self.du.iter()) {
                *vj += eta * dj;
            }
            if !linear {
                std::mem::swap(&mut self.traj, &mut self.traj_cand);
            }
            e = e_new;
            z = z_new;
            cur = c_new;
            info.eta = eta;
        }

        let en = norm_sq(&e);
        info.cost_after = cur;
        info.terminal_error_norm = en.sqrt();
        info.residual_norm = (en + z * z).sqrt();
        info.penalty = z;
        Ok(info)
    }

    /// Terminal error, penalty and cost at `v + η Δu`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn trial<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
        v: &[f64],
        eta: f64,
        e: &SVector<f64, N>,
        sl_e: &[f64; N],
        linear: bool,
        pen: Penalty,
    ) -> (SVector<f64, N>, f64, f64) {
        let (e_new, z_new) = if linear {
            let e = col(e);
            let mut y = [0.0; N];
            for r in 0..N {
                y[r] = e[r] - eta * sl_e[r];
            }
            let mut z = 0.0;
            if pen.on {
                for (&vj, &dj) in v.iter().zip(self.du.iter()) {
                    z += pen.h(vj + eta * dj);
                }
            }
            (vector(y), z)
        } else {
            let (x_m, z) = self.forward_nonlinear(model, x0, v, eta, true, pen);
            (x_m - x_d, z)
        };
        let c = cost(&e_new, z_new);
        (e_new, z_new, c)
    }
}
