//! Linear parameter-varying prediction models: a different (A_i, b_i) per stage
//! (κ scheduled along the planned trajectory).

mod common;

use common::*;
use mpc_core::{LtvModel, MpcConfig, PredictionModel, Structure, TerminalMpc};
use nalgebra::{Matrix4, Vector4};

/// κ_i rising along the horizon, plus a small per-stage perturbation so that
/// no two stages are equal.
fn schedule(m: usize, ts: f64, seed: u64) -> (Vec<Matrix4<f64>>, Vec<Vector4<f64>>) {
    let mut rng = Lcg(seed);
    (0..m)
        .map(|i| {
            let kappa = i as f64 / (m - 1).max(1) as f64;
            let (a, b) = two_mass(kappa, ts);
            (
                a + Matrix4::from_fn(|_, _| 1e-3 * rng.next_f64()),
                b + Vector4::from_fn(|_, _| 1e-4 * rng.next_f64()),
            )
        })
        .unzip()
}

fn model_of(a: &[Matrix4<f64>], b: &[Vector4<f64>]) -> LtvModel<4> {
    let mut model = LtvModel::<4>::new(a.len()).unwrap();
    for i in 0..a.len() {
        model.set_stage(i, &a[i], &b[i]).unwrap();
    }
    assert_eq!(model.structure(), Structure::Linear);
    model
}

/// Test 2 (LPV): the backward chain rule (38) against central differences.
#[test]
fn jacobian_matches_central_differences() {
    let m = 40;
    let (a, b) = schedule(m, 0.005, 1);
    let model = model_of(&a, &b);
    let x0 = Vector4::new(0.01, -0.02, 0.3, 0.0);
    let u: Vec<f64> = (0..m).map(|i| (i as f64 * 0.3).sin()).collect();
    let phi = |w: &[f64]| simulate_ltv(&a, &b, &x0, w);
    let (mpc, _) = step_once(MpcConfig::default(), &model, &x0, &u, &Vector4::zeros());
    assert_jacobian_matches_fd(&mpc, &u, phi, 1e-4, 1e-9);
}

/// Test 4: LPV horizons — one exact step (η = 1, μ = 0) zeroes the terminal
/// error of the time-varying prediction, for several horizons.
#[test]
fn lpv_step_zeroes_the_terminal_error() {
    for &(m, ts) in &[(5, 0.02), (25, 0.01), (100, 0.003), (200, 0.003)] {
        let (a, b) = schedule(m, ts, 2 + m as u64);
        let model = model_of(&a, &b);
        let mut mpc = TerminalMpc::<4>::new(m, exact()).unwrap();
        let x0 = Vector4::new(0.0, 0.001, 0.05, 0.0);
        let x_d = Vector4::new(0.1, 0.0, 0.0, 0.0);
        let u = vec![0.0; m];
        let mut v = vec![0.0; m];
        let info = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
        let e0 = (simulate_ltv(&a, &b, &x0, &u) - x_d).norm();
        let e1 = (simulate_ltv(&a, &b, &x0, &v) - x_d).norm();
        assert!(e1 <= 1e-9 * e0, "M = {m}: {e0:e} -> {e1:e}");
        // The O(N) update of the terminal error used for linear models agrees
        // with the independent simulation.
        assert!((info.terminal_error_norm - e1).abs() <= 1e-9 * e0);
    }
}

/// Test 3 (LPV): Δu against the faer pseudo-inverse of the time-varying J.
#[test]
fn delta_u_is_the_minimum_norm_solution() {
    let m = 30;
    let (a, b) = schedule(m, 0.01, 3);
    let model = model_of(&a, &b);
    let x0 = Vector4::new(0.0, 0.01, 0.1, -0.2);
    let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
    let phi = |w: &[f64]| simulate_ltv(&a, &b, &x0, w);
    let u = vec![0.02; m];
    let (mpc, _) = step_once(exact(), &model, &x0, &u, &x_d);
    assert_min_norm_step(&mpc, &u, &x_d, phi);
}

/// The stage matrices really matter: the LPV step differs from the frozen-κ
/// step, and stage i's (A_i, b_i) enter column i as A_{M−1}⋯A_{i+1} b_i.
#[test]
fn stages_enter_in_the_right_order() {
    let m = 6;
    let (a, b) = schedule(m, 0.02, 4);
    let model = model_of(&a, &b);
    let mut mpc = TerminalMpc::<4>::new(m, MpcConfig::default()).unwrap();
    let mut v = vec![0.0; m];
    mpc.step(&model, &Vector4::zeros(), &[0.0; 6], &Vector4::x(), &mut v)
        .unwrap();
    for (i, col) in mpc.jacobian().iter().enumerate() {
        let c = a[i + 1..].iter().fold(b[i], |c, ak| ak * c);
        assert!((col - c).norm() <= 1e-14 * c.norm(), "column {i}");
    }
}

/// The frozen-κ (Krylov) recursion and the time-varying recursion agree when
/// every stage is the same, and `set_all` returns the model to LTI.
#[test]
fn lti_and_ltv_paths_agree() {
    let m = 50;
    let (a, b) = two_mass(0.3, 0.005);
    let mut model = LtvModel::<4>::time_invariant(m, &a, &b).unwrap();
    let mut mpc = TerminalMpc::<4>::new(m, MpcConfig::default()).unwrap();
    let x0 = Vector4::new(0.0, 0.01, 0.1, -0.2);
    let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
    let u: Vec<f64> = (0..m).map(|i| 0.1 * (i as f64).sin()).collect();
    let mut v_lti = vec![0.0; m];
    let i_lti = mpc.step(&model, &x0, &u, &x_d, &mut v_lti).unwrap();
    model.set_stage(0, &a, &b).unwrap(); // now LPV with equal stages
    assert_eq!(model.structure(), Structure::Linear);
    let mut v_ltv = vec![0.0; m];
    let i_ltv = mpc.step(&model, &x0, &u, &x_d, &mut v_ltv).unwrap();
    assert!(rel_err(&v_ltv, &v_lti) < 1e-10);
    assert!((i_ltv.cost_before - i_lti.cost_before).abs() <= 1e-12 * i_lti.cost_before);
    model.set_all(&a, &b);
    assert_eq!(model.structure(), Structure::TimeInvariant);
    assert_eq!(model.stage(m - 1), Some((&a, &b)));
}

/// More Gauss-Newton iterations on a linear model change nothing after the
/// first (μ = 0, η = 1 solves it exactly).
#[test]
fn extra_iterations_are_harmless_on_linear_models() {
    let m = 30;
    let (a, b) = schedule(m, 0.01, 5);
    let model = model_of(&a, &b);
    let cfg = MpcConfig {
        mu: 0.0,
        ..MpcConfig::default()
    };
    let mut one = TerminalMpc::<4>::new(m, cfg).unwrap();
    let mut three = TerminalMpc::<4>::new(
        m,
        MpcConfig {
            iterations: 3,
            ..cfg
        },
    )
    .unwrap();
    let x0 = Vector4::new(0.0, 0.01, 0.1, -0.2);
    let x_d = Vector4::new(0.3, 0.0, 0.0, 0.0);
    let u = vec![0.0; m];
    let (mut v1, mut v3) = (vec![0.0; m], vec![0.0; m]);
    one.step(&model, &x0, &u, &x_d, &mut v1).unwrap();
    let info = three.step(&model, &x0, &u, &x_d, &mut v3).unwrap();
    assert_eq!(info.iterations, 3);
    assert!(rel_err(&v3, &v1) < 1e-9);
}
