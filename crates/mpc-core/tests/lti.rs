//! Linear time-invariant prediction models (the paper's frozen κ).

mod common;

use common::*;
use faer::prelude::Solve;
use mpc_core::PredictionModel;
use mpc_core::{shift, steady_state_input, LtvModel, MpcConfig, Structure, TerminalMpc};
use nalgebra::{Matrix4, Vector4};

/// The two-mass plant at κ = 0.5 as an LTI model of horizon m, its (A, b),
/// and a controller with `cfg`.
fn setup(
    m: usize,
    ts: f64,
    cfg: MpcConfig,
) -> (LtvModel<4>, Matrix4<f64>, Vector4<f64>, TerminalMpc<4>) {
    let (a, b) = two_mass(0.5, ts);
    let model = LtvModel::time_invariant(m, &a, &b).unwrap();
    (model, a, b, TerminalMpc::new(m, cfg).unwrap())
}

/// Test 1: η = 1, μ = 0 — one step makes the predicted terminal error zero
/// (relative 1e-9), checked by an independent forward simulation.
#[test]
fn one_step_zeroes_the_terminal_error() {
    for &(m, ts) in &[
        (10, 0.02),
        (25, 0.01),
        (50, 0.005),
        (100, 0.003),
        (200, 0.003),
    ] {
        let (model, a, b, mut mpc) = setup(m, ts, exact());
        assert_eq!(model.structure(), Structure::TimeInvariant);
        let mut rng = Lcg(7 + m as u64);
        let x0 = Vector4::from_fn(|_, _| 0.1 * rng.next_f64());
        let x_d = Vector4::new(0.2, 0.0, 0.0, 0.0);
        let u_init: Vec<f64> = (0..m).map(|_| 0.1 * rng.next_f64()).collect();
        let mut v = vec![0.0; m];
        let info = mpc.step(&model, &x0, &u_init, &x_d, &mut v).unwrap();

        let aa = vec![a; m];
        let bb = vec![b; m];
        let e0 = (simulate_ltv(&aa, &bb, &x0, &u_init) - x_d).norm();
        let e1 = (simulate_ltv(&aa, &bb, &x0, &v) - x_d).norm();
        assert!(e1 <= 1e-9 * e0, "M = {m}: |e| {e0:e} -> {e1:e}");
        assert!((info.cost_before - 0.5 * e0 * e0).abs() <= 1e-12 * info.cost_before);
        assert!(info.terminal_error_norm <= 1e-9 * e0);
        assert_eq!(info.eta, 1.0);
        assert_eq!(info.trials, 0);
        assert_eq!(info.iterations, 1);
        assert!(!info.penalty_active);
    }
}

/// Test 2 (LTI): the Jacobian of (39) against central differences of φ_M.
#[test]
fn jacobian_matches_central_differences() {
    let m = 40;
    let (model, a, b, _) = setup(m, 0.005, MpcConfig::default());
    let x0 = Vector4::new(0.01, -0.02, 0.3, 0.0);
    let u: Vec<f64> = (0..m).map(|i| (i as f64 * 0.3).sin()).collect();
    let (aa, bb) = (vec![a; m], vec![b; m]);
    let phi = |w: &[f64]| simulate_ltv(&aa, &bb, &x0, w);
    let (mpc, _) = step_once(MpcConfig::default(), &model, &x0, &u, &Vector4::zeros());
    assert_jacobian_matches_fd(&mpc, &u, phi, 1e-4, 1e-9);
}

/// Test 3 (LTI): Δu is the minimum-norm solution −J⁺e (faer SVD pseudo-inverse).
#[test]
fn delta_u_is_the_minimum_norm_solution() {
    for &m in &[8, 30, 60] {
        let (model, _, _, _) = setup(m, 0.01, exact());
        let x0 = Vector4::new(0.0, 0.01, 0.1, -0.2);
        let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
        let u = vec![0.05; m];
        let phi = |w: &[f64]| common::simulate(&model, &x0, w);
        let (mpc, v) = step_once(exact(), &model, &x0, &u, &x_d);
        let reference = assert_min_norm_step(&mpc, &u, &x_d, phi);
        // v = u + Δu with η = 1.
        let dv: Vec<f64> = v.iter().zip(&u).map(|(a, b)| a - b).collect();
        assert!(rel_err(&dv, &reference) < 1e-9);
    }
}

/// μ > 0 is Tikhonov regularisation: Δu = −(JᵀJ + μI)⁻¹ Jᵀ e (push-through identity).
#[test]
fn mu_gives_the_tikhonov_step() {
    let m = 20;
    let mu = 1e-3;
    let (model, _, _, mut mpc) = setup(m, 0.01, MpcConfig { mu, ..exact() });
    let x0 = Vector4::new(0.0, 0.01, 0.1, -0.2);
    let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
    let u = vec![0.0; m];
    let mut v = vec![0.0; m];
    mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    let e = common::simulate(&model, &x0, &u) - x_d;
    let jac = mpc.jacobian();
    let j = faer::Mat::<f64>::from_fn(4, m, |r, c| jac[c][r]);
    let mut h = j.transpose() * &j;
    for i in 0..m {
        h[(i, i)] += mu;
    }
    let ef = faer::Mat::<f64>::from_fn(4, 1, |r, _| e[r]);
    let rhs = j.transpose() * &ef;
    let sol = h.llt(faer::Side::Lower).unwrap().solve(&rhs);
    let reference: Vec<f64> = (0..m).map(|i| -sol[(i, 0)]).collect();
    assert!(rel_err(mpc.delta_u(), &reference) < 1e-9);
}

/// η scales the step: with η = ½ the terminal error of an LTI model halves.
#[test]
fn eta_scales_the_step() {
    let m = 30;
    let eta_half = MpcConfig {
        eta: 0.5,
        ..exact()
    };
    let (model, _, _, mut mpc) = setup(m, 0.01, eta_half);
    let x0 = Vector4::new(0.1, 0.0, 0.0, 0.0);
    let x_d = Vector4::new(-0.1, 0.0, 0.0, 0.0);
    let u = vec![0.0; m];
    let mut v = vec![0.0; m];
    let info = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    let e0 = common::simulate(&model, &x0, &u) - x_d;
    let e1 = common::simulate(&model, &x0, &v) - x_d;
    assert!((e1 - e0 * 0.5).norm() <= 1e-9 * e0.norm());
    assert!((info.cost_after - 0.25 * info.cost_before).abs() <= 1e-9 * info.cost_before);
}

/// Warm start (a), eq. (32)-(34), in closed loop: the plant settles at x_d.
#[test]
fn closed_loop_with_shift_warm_start_reaches_the_target() {
    let m = 50;
    let (model, a, b, mut mpc) = setup(m, 0.01, MpcConfig::default());
    // x_d = position 0.2 at rest is an equilibrium with u_d = 0 (33).
    let x_d = Vector4::new(0.2, 0.0, 0.0, 0.0);
    let u_d = steady_state_input(&a, &b, &x_d).unwrap();
    assert!(u_d.abs() < 1e-12);
    let mut x = Vector4::zeros();
    let mut u = vec![0.0; m];
    let mut v = vec![0.0; m];
    for _ in 0..300 {
        mpc.step(&model, &x, &u, &x_d, &mut v).unwrap();
        x = a * x + b * v[0];
        u.copy_from_slice(&v);
        shift(&mut u, u_d);
    }
    assert!((x - x_d).norm() < 1e-6, "{x}");
}

/// Warm start (b), eq. (35)-(37): an exact reference input vector gives Δu ≈ 0.
#[test]
fn reference_input_warm_start_needs_no_correction() {
    let m = 25;
    let (model, _, _, mut mpc) = setup(m, 0.01, exact());
    let x0 = Vector4::zeros();
    let u_ref: Vec<f64> = (0..m).map(|i| 0.01 * i as f64).collect();
    let x_d = common::simulate(&model, &x0, &u_ref);
    let mut v = vec![0.0; m];
    let info = mpc.step(&model, &x0, &u_ref, &x_d, &mut v).unwrap();
    assert!(info.delta_u_norm < 1e-12, "{info:?}");
    assert!(rel_err(&v, &u_ref) < 1e-12);
}

/// In-place variant equals the copying one bit for bit.
#[test]
fn step_in_place_equals_step() {
    let m = 30;
    let (model, _, _, mut mpc) = setup(m, 0.01, MpcConfig::default());
    let x0 = Vector4::new(0.1, 0.0, 0.0, 0.0);
    let x_d = Vector4::zeros();
    let u: Vec<f64> = (0..m).map(|i| (i as f64).cos()).collect();
    let mut v = vec![0.0; m];
    let i1 = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    let mut w = u.clone();
    let i2 = mpc.step_in_place(&model, &x0, &mut w, &x_d).unwrap();
    assert_eq!(i1, i2);
    assert!(v.iter().zip(&w).all(|(a, b)| a.to_bits() == b.to_bits()));
}
