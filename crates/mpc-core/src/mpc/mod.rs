//! The Gauss-Newton step of the terminal-state-error MPC (eq. 20-31, 38-41).
//!
//! [`TerminalMpc::step`] runs a short loop of named sub-steps (one file per
//! concern):
//!
//! | sub-step | file | equations |
//! |---|---|---|
//! | project `u` onto the box (hard bounds only) | `active_set.rs` | |
//! | roll out: φ_M, e, cost; for linear models also J and S | `passes.rs` | (20), (21), (38), (39) |
//! | backward Jacobian J and S (nonlinear models) | `passes.rs` | (38) |
//! | direction: penalty row, form μI + S, factor, λ, Δu | `direction.rs` | (27)-(30), (40), (41) |
//! | or the box-constrained direction (active-set passes) | `active_set.rs` | crate docs, "Bounds" |
//! | line search (fixed η or Armijo) | `line_search.rs` | (22), (31) |
//! | apply v ← v + η Δu | `line_search.rs` | (31) |

use nalgebra::SVector;

use crate::kernels::col;
use crate::{MpcConfig, MpcError, PredictionModel, Structure};

/// Defines `$name`, which runs `$portable` through `$avx2`, a copy of it
/// compiled for AVX2, when `self.simd` is set and the CPU has AVX2, else
/// `$portable` itself. The arithmetic is the same sequence of IEEE-754
/// additions and multiplications in either copy (no FMA is enabled and Rust
/// never contracts `a * b + c`), so both give bit-identical results; only the
/// vector width of the fixed-size kernels differs.
macro_rules! avx2_dispatch {
    (
        $(#[$attr:meta])*
        $vis:vis fn $name:ident / $avx2:ident => $portable:ident
        [$($gen:tt)*] (&mut self, $($arg:ident: $ty:ty),* $(,)?) -> $ret:ty
    ) => {
        $(#[$attr])*
        $vis fn $name<$($gen)*>(&mut self, $($arg: $ty),*) -> $ret {
            #[cfg(target_arch = "x86_64")]
            {
                if self.simd && std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: the running CPU supports AVX2 (detected above), the
                    // only requirement of a `#[target_feature(enable = "avx2")]` fn.
                    return unsafe { self.$avx2($($arg),*) };
                }
            }
            self.$portable($($arg),*)
        }

        #[cfg(target_arch = "x86_64")]
        #[target_feature(enable = "avx2")]
        fn $avx2<$($gen)*>(&mut self, $($arg: $ty),*) -> $ret {
            self.$portable($($arg),*)
        }
    };
}

mod active_set;
mod direction;
mod info;
mod line_search;
mod passes;

pub use info::StepInfo;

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
    /// Active set of the box-constrained direction: free, at the lower or
    /// at the upper bound, M.
    bound_state: Vec<active_set::Side>,
    /// −J_Fᵀ λ of the free inputs in an active-set pass, M.
    free_value: Vec<f64>,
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

/// The state of the current iterate v: terminal error, penalty and cost.
#[derive(Debug, Clone, Copy)]
struct Iterate<const N: usize> {
    /// e = φ_M(x_0, v) − x_d (21).
    e: SVector<f64, N>,
    /// z(v) of (41) (0 without the penalty).
    z: f64,
    /// J_MPC of (22) (with the penalty ½(|e|² + z²)).
    cost: f64,
}

/// A search direction Δu (stored in `TerminalMpc::du`) and what the line
/// search needs of it.
#[derive(Debug, Clone, Copy)]
struct Direction<const N: usize> {
    /// −J Δu: the terminal error of v + η Δu is e − η `sl_e` for linear models.
    sl_e: [f64; N],
    /// ∇J_MPCᵀ Δu, the slope of the Armijo condition.
    slope: f64,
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

/// What a step solves for: the prediction model, the present state x_0 and
/// the terminal target x_d, borrowed for the step.
struct Problem<'a, P: ?Sized, const N: usize> {
    model: &'a P,
    x0: &'a SVector<f64, N>,
    x_d: &'a SVector<f64, N>,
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
    crate::kernels::dot(e, col(e))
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
            bound_state: vec![active_set::Side::Free; horizon],
            free_value: vec![0.0; horizon],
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
    /// iteration failed; with [`BoundTreatment::ActiveSet`](crate::BoundTreatment)
    /// `u_init` projected onto the bounds).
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
            on: self.config.uses_penalty(),
            lo: self.config.u_min.unwrap_or(f64::NEG_INFINITY),
            hi: self.config.u_max.unwrap_or(f64::INFINITY),
            w: self.config.penalty_weight,
        }
    }

    avx2_dispatch! {
        /// Dispatches to a copy of [`Self::run_portable`] compiled for AVX2
        /// when the CPU has it (bit-identical, see `avx2_dispatch`).
        fn run / run_avx2 => run_portable [P: PredictionModel<N> + ?Sized] (
            &mut self,
            model: &P,
            x0: &SVector<f64, N>,
            x_d: &SVector<f64, N>,
            v: &mut [f64],
        ) -> Result<StepInfo, MpcError>
    }

    /// The step as a loop of named sub-steps (each `inline(always)`, so that
    /// the AVX2 copy compiles them for AVX2 — except the hard-bounds
    /// direction, kept out of line so that the other paths compile as
    /// compactly as a single body did; without FMA its result is the same
    /// bits either way).
    #[inline(always)]
    fn run_portable<P: PredictionModel<N> + ?Sized>(
        &mut self,
        model: &P,
        x0: &SVector<f64, N>,
        x_d: &SVector<f64, N>,
        v: &mut [f64],
    ) -> Result<StepInfo, MpcError> {
        let pb = Problem { model, x0, x_d };
        let linear = model.structure() != Structure::Nonlinear;
        let pen = self.penalty();
        let hard = self.config.uses_active_set();
        if hard {
            self.project(v);
        }
        let mut it = self.rollout(&pb, v, pen)?;
        let mut info = StepInfo::at(it.cost, it.z);
        for _ in 0..self.config.iterations {
            if !linear {
                self.backward_nonlinear(model, v);
            }
            info.iterations += 1;
            let dir = if hard {
                self.box_direction(&it.e, v, &mut info)?
            } else {
                self.penalty_direction(&it, v, pen, &mut info)?
            };
            let Some((eta, next)) = self.line_search(&pb, v, &it, &dir, linear, pen, &mut info)?
            else {
                break;
            };
            self.apply(v, eta, linear, hard);
            it = next;
            info.eta = eta;
        }
        info.finish(&it.e, it.z, it.cost);
        Ok(info)
    }
}
