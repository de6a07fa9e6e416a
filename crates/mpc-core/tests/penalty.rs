//! Input bounds by the quadratic penalty of (40)-(41).
//!
//! Stated tolerance (also in the crate docs): on this problem a step whose
//! unconstrained Gauss-Newton solution overshoots the bounds (by 5 % of the
//! peak) is pulled back to a largest violation ≤ 1e-5 · (u_max − u_min) — and
//! ≥ 1000× smaller than the unconstrained overshoot — within 30 iterations
//! (or 30 samples of one iteration), while the terminal error stays ≤ 1e-8
//! (target 0.5). The quadratic penalty converges only linearly (a bound
//! violation at best halves per iteration, since z has a double root), and it
//! stalls near 1e-7 where |∂z/∂u|² ≈ μ; bounds far below the unconstrained
//! peak (here < ~0.9 of it) can make it cycle without converging.

mod common;

use common::*;
use mpc_core::{ArmijoConfig, LtvModel, MpcConfig, TerminalMpc};
use nalgebra::Vector4;

const M: usize = 50;

fn violation(v: &[f64], lo: f64, hi: f64) -> f64 {
    v.iter().fold(0.0_f64, |m, &u| m.max(u - hi).max(lo - u))
}

fn problem() -> (LtvModel<4>, Vector4<f64>, Vector4<f64>) {
    let (a, b) = two_mass(0.5, 0.01);
    (
        LtvModel::time_invariant(M, &a, &b).unwrap(),
        Vector4::zeros(),
        Vector4::new(0.5, 0.0, 0.0, 0.0),
    )
}

/// The unconstrained minimum-norm input vector of the test problem.
fn unconstrained() -> Vec<f64> {
    let (model, x0, x_d) = problem();
    let mut mpc = TerminalMpc::<4>::new(M, MpcConfig::default()).unwrap();
    let mut v = vec![0.0; M];
    mpc.step(&model, &x0, &[0.0; M], &x_d, &mut v).unwrap();
    v
}

/// Test 6: the unconstrained step exceeds the bounds; with the penalty it is
/// pulled back inside them (to the stated tolerance) and still reaches x_d.
#[test]
fn penalty_pulls_an_overshooting_step_back_inside_the_bounds() {
    let free = unconstrained();
    let peak = max_abs(&free);
    let (lo, hi) = (-0.95 * peak, 0.95 * peak);
    let overshoot = violation(&free, lo, hi);
    assert!(overshoot > 0.04 * peak, "the test must overshoot");

    for armijo in [None, Some(ArmijoConfig::default())] {
        let (model, x0, x_d) = problem();
        let cfg = MpcConfig {
            iterations: 30,
            u_min: Some(lo),
            u_max: Some(hi),
            penalty_weight: 10.0,
            armijo,
            ..MpcConfig::default()
        };
        let mut mpc = TerminalMpc::<4>::new(M, cfg).unwrap();
        let mut v = vec![0.0; M];
        let info = mpc.step(&model, &x0, &[0.0; M], &x_d, &mut v).unwrap();
        let viol = violation(&v, lo, hi);
        let e = (simulate(&model, &x0, &v) - x_d).norm();
        eprintln!(
            "armijo {:?}: violation {viol:e}, |e| {e:e}, {info:?}",
            armijo.is_some()
        );
        assert!(viol <= 1e-5 * (hi - lo), "violation {viol:e}");
        assert!(viol <= 1e-3 * overshoot, "violation {viol:e}");
        assert!(e <= 1e-8, "terminal error {e:e}");
        assert!(info.penalty_active && info.cost_after < 1e-12, "{info:?}");
    }
}

/// The same over samples with one iteration each (the paper's setting):
/// the shifted solution converges inside the bounds.
#[test]
fn penalty_over_samples_with_one_iteration_each() {
    let free = unconstrained();
    let peak = max_abs(&free);
    let (lo, hi) = (-0.95 * peak, 0.95 * peak);
    let (model, x0, x_d) = problem();
    let cfg = MpcConfig {
        u_min: Some(lo),
        u_max: Some(hi),
        penalty_weight: 10.0,
        ..MpcConfig::default()
    };
    let mut mpc = TerminalMpc::<4>::new(M, cfg).unwrap();
    let mut u = vec![0.0; M];
    let mut first = None;
    for k in 0..30 {
        let info = mpc.step_in_place(&model, &x0, &mut u, &x_d).unwrap();
        if k == 0 {
            first = Some(violation(&u, lo, hi));
        } else {
            assert!(info.penalty_active, "k = {k}: {info:?}");
        }
    }
    assert!(first.unwrap() > 0.04 * peak);
    let viol = violation(&u, lo, hi);
    assert!(viol <= 1e-5 * (hi - lo), "violation {viol:e}");
    assert!((simulate(&model, &x0, &u) - x_d).norm() <= 1e-8);
}

/// Inside the bounds the penalty row is dropped (N rows; μ = 0 still works)
/// and the step equals the unconstrained one bit for bit.
#[test]
fn inactive_penalty_changes_nothing() {
    let (model, x0, _) = problem();
    let x_d = Vector4::new(0.01, 0.0, 0.0, 0.0);
    let base = MpcConfig {
        mu: 0.0,
        ..MpcConfig::default()
    };
    let bounded = MpcConfig {
        u_min: Some(-100.0),
        u_max: Some(100.0),
        ..base
    };
    let mut a = TerminalMpc::<4>::new(M, base).unwrap();
    let mut b = TerminalMpc::<4>::new(M, bounded).unwrap();
    let (mut va, mut vb) = (vec![0.0; M], vec![0.0; M]);
    let ia = a.step(&model, &x0, &[0.0; M], &x_d, &mut va).unwrap();
    let ib = b.step(&model, &x0, &[0.0; M], &x_d, &mut vb).unwrap();
    assert!(!ib.penalty_active);
    assert_eq!(ib.penalty, 0.0);
    assert_eq!(ia.cost_after, ib.cost_after);
    assert!(va.iter().zip(&vb).all(|(x, y)| x.to_bits() == y.to_bits()));
    assert_eq!(b.lambda().len(), 4);
}

/// Only one bound set: the other side is unbounded. The extended system has
/// N + 1 rows while the bound is violated, and z(v) is reported.
#[test]
fn one_sided_bound() {
    let free = unconstrained();
    let hi = 0.95 * free.iter().cloned().fold(f64::MIN, f64::max);
    let (model, x0, x_d) = problem();
    let cfg = MpcConfig {
        iterations: 40,
        u_max: Some(hi),
        penalty_weight: 10.0,
        ..MpcConfig::default()
    };
    let mut mpc = TerminalMpc::<4>::new(M, cfg).unwrap();
    let mut u = free.clone(); // starts outside: the first iteration already uses the row
    let info = mpc.step_in_place(&model, &x0, &mut u, &x_d).unwrap();
    assert!(info.cost_before > 0.0 && info.cost_after < info.cost_before);
    let over = u.iter().fold(0.0_f64, |m, &x| m.max(x - hi));
    assert!(over <= 1e-5 * hi.abs(), "{over:e}");
    assert!(info.penalty <= 1e-8, "{info:?}");
    assert!((simulate(&model, &x0, &u) - x_d).norm() <= 1e-8);
}
