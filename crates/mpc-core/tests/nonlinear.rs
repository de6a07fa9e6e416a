//! A nonlinear prediction model (a damped pendulum): linearised along the
//! predicted trajectory, with Armijo backtracking on J_MPC (22).

mod common;

use common::*;
use mpc_core::{ArmijoConfig, MpcConfig, TerminalMpc};
use nalgebra::Vector2;

const M: usize = 40;

/// The pendulum hanging at rest, to be swung up to θ = π.
fn swing_up() -> (Pendulum, Vector2<f64>, Vector2<f64>) {
    let x_d = Vector2::new(std::f64::consts::PI, 0.0);
    (Pendulum::new(M), Vector2::zeros(), x_d)
}

fn armijo(max_trials: u32) -> MpcConfig {
    MpcConfig {
        armijo: Some(ArmijoConfig {
            max_trials,
            c1: 1e-4,
            rho: 0.5,
        }),
        ..MpcConfig::default()
    }
}

/// Test 2 (nonlinear): the chain rule along the trajectory against central
/// differences of φ_M.
#[test]
fn jacobian_matches_central_differences() {
    let model = Pendulum::new(M);
    let x0 = Vector2::new(0.3, 0.0);
    let u: Vec<f64> = (0..M).map(|i| 2.0 * (0.2 * i as f64).sin()).collect();
    let phi = |w: &[f64]| simulate(&model, &x0, w);
    let (mpc, _) = step_once(
        MpcConfig::default(),
        &model,
        &x0,
        &u,
        &Vector2::new(3.0, 0.0),
    );
    assert_jacobian_matches_fd(&mpc, &u, phi, 1e-5, 1e-8);
}

/// Test 5: on a swing-up (far from linear), the full Gauss-Newton step
/// increases the cost; Armijo backtracking decreases it, satisfies the
/// sufficient-decrease condition and stays within its trial bound.
#[test]
fn armijo_decreases_the_cost_within_the_trial_bound() {
    let (model, x0, x_d) = swing_up();
    let u = vec![0.0; M];
    let mut v = vec![0.0; M];

    // Plain η = 1: the cost goes up (this is what makes the test meaningful).
    let mut plain = TerminalMpc::<2>::new(M, MpcConfig::default()).unwrap();
    let p = plain.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    assert!(p.cost_after > p.cost_before, "{p:?}");

    let max_trials = 8;
    let mut mpc = TerminalMpc::<2>::new(M, armijo(max_trials)).unwrap();
    let info = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    assert!(info.cost_after < info.cost_before, "{info:?}");
    assert!(info.trials >= 2 && info.trials <= max_trials, "{info:?}");
    assert!(!info.line_search_failed);
    assert_eq!(info.eta, 0.5_f64.powi(info.trials as i32 - 1));
    // The reported cost is the cost of v (independent simulation).
    let e = simulate(&model, &x0, &v) - x_d;
    assert!((0.5 * e.norm_squared() - info.cost_after).abs() <= 1e-12 * info.cost_before);
}

/// Repeated samples with Armijo decrease the cost monotonically and converge;
/// every step respects the trial bound.
#[test]
fn armijo_iterations_converge_monotonically() {
    let (model, x0, x_d) = swing_up();
    let max_trials = 10;
    let mut mpc = TerminalMpc::<2>::new(
        M,
        MpcConfig {
            iterations: 3,
            ..armijo(max_trials)
        },
    )
    .unwrap();
    let mut u = vec![0.0; M];
    let mut last = f64::INFINITY;
    for _ in 0..30 {
        let info = mpc.step_in_place(&model, &x0, &mut u, &x_d).unwrap();
        assert!(info.cost_after <= info.cost_before);
        assert!(info.cost_after <= last);
        assert!(info.trials <= info.iterations * max_trials);
        last = info.cost_after;
    }
    assert!(last < 1e-16, "final cost {last:e}");
}

/// A single allowed trial that fails is not applied when it would increase
/// the cost: v = u_init, η = 0.
#[test]
fn failed_line_search_leaves_the_input_unchanged() {
    let (model, x0, x_d) = swing_up();
    let u = vec![0.0; M];
    let mut v = vec![1.0; M];
    let mut mpc = TerminalMpc::<2>::new(M, armijo(1)).unwrap();
    let info = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
    assert!(info.line_search_failed);
    assert_eq!(info.trials, 1);
    assert_eq!(info.eta, 0.0);
    assert_eq!(info.cost_after, info.cost_before);
    assert_eq!(v, u);
}
