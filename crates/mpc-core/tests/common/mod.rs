//! Test helpers shared by the integration tests: deterministic pseudo-random
//! numbers, a κ-scheduled two-mass test plant, a pendulum, and independent
//! references (forward simulation, central finite differences, faer's SVD
//! pseudo-inverse) that do not use the code under test.
#![allow(dead_code)]

use mpc_core::{ArmijoConfig, BoundTreatment, MpcConfig, PredictionModel, TerminalMpc};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};

/// A 64-bit LCG (Knuth's MMIX constants): reproducible, no dependency.
pub struct Lcg(pub u64);

impl Lcg {
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        // 53 random bits to [-1, 1).
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

mod two_mass;
#[allow(unused_imports)] // not every test binary uses it
pub use two_mass::two_mass;

/// A damped pendulum driven by a torque, explicit Euler with step h:
/// θ⁺ = θ + h ω, ω⁺ = ω + h (−(g/l) sin θ − d ω + u).
#[derive(Clone, Debug)]
pub struct Pendulum {
    pub stages: usize,
    pub h: f64,
    pub g_over_l: f64,
    pub damping: f64,
}

impl Pendulum {
    pub fn new(stages: usize) -> Self {
        Self {
            stages,
            h: 0.05,
            g_over_l: 9.81,
            damping: 0.1,
        }
    }
}

impl PredictionModel<2> for Pendulum {
    fn stages(&self) -> usize {
        self.stages
    }
    fn predict(&self, _i: usize, x: &Vector2<f64>, u: f64) -> Vector2<f64> {
        Vector2::new(
            x[0] + self.h * x[1],
            x[1] + self.h * (-self.g_over_l * x[0].sin() - self.damping * x[1] + u),
        )
    }
    fn jacobians(&self, _i: usize, x: &Vector2<f64>, _u: f64) -> (Matrix2<f64>, Vector2<f64>) {
        (
            Matrix2::new(
                1.0,
                self.h,
                -self.h * self.g_over_l * x[0].cos(),
                1.0 - self.h * self.damping,
            ),
            Vector2::new(0.0, self.h),
        )
    }
}

/// φ_M by an independent loop over explicit per-stage matrices.
pub fn simulate_ltv<const N: usize>(
    a: &[SMatrix<f64, N, N>],
    b: &[SVector<f64, N>],
    x0: &SVector<f64, N>,
    u: &[f64],
) -> SVector<f64, N> {
    let mut x = *x0;
    for i in 0..u.len() {
        x = a[i] * x + b[i] * u[i];
    }
    x
}

/// φ_M by an independent loop over `predict` (for nonlinear models).
pub fn simulate<const N: usize, P: PredictionModel<N>>(
    model: &P,
    x0: &SVector<f64, N>,
    u: &[f64],
) -> SVector<f64, N> {
    let mut x = *x0;
    for (i, &ui) in u.iter().enumerate() {
        x = model.predict(i, &x, ui);
    }
    x
}

/// ∂φ_M/∂u by central differences, column per stage.
pub fn jacobian_fd<const N: usize>(
    phi: impl Fn(&[f64]) -> SVector<f64, N>,
    u: &[f64],
    h: f64,
) -> Vec<SVector<f64, N>> {
    let mut up = u.to_vec();
    (0..u.len())
        .map(|i| {
            up[i] = u[i] + h;
            let fp = phi(&up);
            up[i] = u[i] - h;
            let fm = phi(&up);
            up[i] = u[i];
            (fp - fm) / (2.0 * h)
        })
        .collect()
}

/// −J⁺ e with J⁺ from faer's thin SVD (an independent reference for (30)).
pub fn min_norm_step<const N: usize>(jac: &[SVector<f64, N>], e: &SVector<f64, N>) -> Vec<f64> {
    let m = jac.len();
    let j = faer::Mat::<f64>::from_fn(N, m, |r, c| jac[c][r]);
    let pinv = j.thin_svd().expect("svd").pseudoinverse();
    (0..m)
        .map(|i| -(0..N).map(|r| pinv[(i, r)] * e[r]).sum::<f64>())
        .collect()
}

pub fn max_abs(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |m, x| m.max(x.abs()))
}

/// max_i |a_i − b_i| / max_i |b_i|.
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    let d: Vec<f64> = a.iter().zip(b).map(|(x, y)| x - y).collect();
    max_abs(&d) / max_abs(b)
}

/// Columns to a flat column-major vector.
pub fn flat<const N: usize>(cols: &[SVector<f64, N>]) -> Vec<f64> {
    cols.iter().flat_map(|c| c.iter().copied()).collect()
}

/// One exact Gauss-Newton step: η = 1, μ = 0.
pub fn exact() -> MpcConfig {
    MpcConfig {
        mu: 0.0,
        eta: 1.0,
        ..MpcConfig::default()
    }
}

/// `base` with Armijo, `iterations` steps and the box |u| ≤ `bound`, once
/// with the penalty and once with hard (active-set) bounds.
pub fn armijo_in_box(base: MpcConfig, iterations: u32, bound: f64) -> [MpcConfig; 2] {
    let soft = MpcConfig {
        armijo: Some(ArmijoConfig::default()),
        iterations,
        u_min: Some(-bound),
        u_max: Some(bound),
        ..base
    };
    let hard = MpcConfig {
        bounds: BoundTreatment::ActiveSet,
        ..soft
    };
    [soft, hard]
}

/// A controller with `cfg` after one step from `u` towards `x_d`, and the v
/// it returned.
pub fn step_once<const N: usize, P: PredictionModel<N>>(
    cfg: MpcConfig,
    model: &P,
    x0: &SVector<f64, N>,
    u: &[f64],
    x_d: &SVector<f64, N>,
) -> (TerminalMpc<N>, Vec<f64>) {
    let mut mpc = TerminalMpc::<N>::new(u.len(), cfg).unwrap();
    let mut v = vec![0.0; u.len()];
    mpc.step(model, x0, u, x_d, &mut v).unwrap();
    (mpc, v)
}

/// The Jacobian `mpc` reports for its last step from `u` against central
/// differences (step `h`) of the independent prediction `phi`: the relative
/// error must stay below `tol`.
pub fn assert_jacobian_matches_fd<const N: usize>(
    mpc: &TerminalMpc<N>,
    u: &[f64],
    phi: impl Fn(&[f64]) -> SVector<f64, N>,
    h: f64,
    tol: f64,
) {
    let fd = jacobian_fd(phi, u, h);
    let err = rel_err(&flat(mpc.jacobian()), &flat(&fd));
    assert!(err < tol, "relative error {err:e}");
}

/// The Δu of `mpc`'s last step (exact: η = 1, μ = 0) from `u` towards `x_d`
/// must be the minimum-norm solution −J⁺e (relative 1e-9), with e from the
/// independent prediction `phi`. Returns the reference −J⁺e.
pub fn assert_min_norm_step<const N: usize>(
    mpc: &TerminalMpc<N>,
    u: &[f64],
    x_d: &SVector<f64, N>,
    phi: impl Fn(&[f64]) -> SVector<f64, N>,
) -> Vec<f64> {
    let reference = min_norm_step(mpc.jacobian(), &(phi(u) - x_d));
    let err = rel_err(mpc.delta_u(), &reference);
    assert!(err < 1e-9, "M = {}: relative error {err:e}", u.len());
    reference
}
