//! Hard input bounds (`BoundTreatment::ActiveSet`): the direction is the
//! exact optimum of the linearised box problem
//!
//! ```text
//!     min ½|e + J Δu|² + ½μ|Δu|²   s.t.  u_min ≤ v + Δu ≤ u_max,
//! ```
//!
//! checked against an independent reference (cyclic coordinate descent on the
//! same convex QP, run to its own KKT tolerance), and the invariants: bounds
//! never violated, cost never increased with Armijo, the pass budget respected.

mod common;

use common::*;
use mpc_core::{shift, ArmijoConfig, BoundTreatment, LtvModel, MpcConfig, TerminalMpc};
use nalgebra::{SVector, Vector4};

fn hard(lo: f64, hi: f64, mu: f64) -> MpcConfig {
    MpcConfig {
        mu,
        u_min: Some(lo),
        u_max: Some(hi),
        bounds: BoundTreatment::ActiveSet,
        ..MpcConfig::default()
    }
}

/// The box QP by cyclic coordinate descent (strictly convex for μ > 0, so it
/// converges to the unique optimum); stops when the projected gradient is
/// below `tol` · |Jᵀ e|.
fn reference<const N: usize>(
    jac: &[SVector<f64, N>],
    e: &SVector<f64, N>,
    v: &[f64],
    lo: f64,
    hi: f64,
    mu: f64,
    tol: f64,
) -> Vec<f64> {
    let m = jac.len();
    let mut du = vec![0.0; m];
    let mut r = *e;
    let scale = jac.iter().fold(0.0_f64, |s, c| s.max(c.dot(e).abs()));
    for _sweep in 0..2_000_000 {
        let mut worst = 0.0_f64;
        for j in 0..m {
            let c = &jac[j];
            let g = c.dot(&r) + mu * du[j];
            let h = c.norm_squared() + mu;
            let new = (du[j] - g / h).clamp(lo - v[j], hi - v[j]);
            // Projected gradient: zero at the optimum.
            let pg = if (du[j] <= lo - v[j] && g > 0.0) || (du[j] >= hi - v[j] && g < 0.0) {
                0.0
            } else {
                g
            };
            worst = worst.max(pg.abs());
            r += c * (new - du[j]);
            du[j] = new;
        }
        if worst <= tol * scale {
            return du;
        }
    }
    panic!("reference did not converge");
}

fn lti(kappa: f64, m: usize) -> LtvModel<4> {
    let (a, b) = two_mass(kappa, 0.01);
    LtvModel::time_invariant(m, &a, &b).unwrap()
}

fn lpv(m: usize) -> LtvModel<4> {
    let mut model = LtvModel::<4>::new(m).unwrap();
    for i in 0..m {
        let (a, b) = two_mass(i as f64 / m as f64, 0.01);
        model.set_stage(i, &a, &b).unwrap();
    }
    model
}

/// Peak of the unconstrained step from `u`.
fn unconstrained_peak(
    model: &LtvModel<4>,
    x0: &Vector4<f64>,
    u: &[f64],
    x_d: &Vector4<f64>,
) -> f64 {
    let m = u.len();
    let mut mpc = TerminalMpc::<4>::new(m, MpcConfig::default()).unwrap();
    let mut v = vec![0.0; m];
    mpc.step(model, x0, u, x_d, &mut v).unwrap();
    max_abs(&v)
}

#[test]
fn the_direction_is_the_optimum_of_the_box_qp() {
    let mut rng = Lcg(7);
    let mut checked = 0;
    let mut max_passes = 0;
    for case in 0..24 {
        let m = [20, 35, 50][case % 3];
        let model = if case % 2 == 0 {
            lti(0.3 + 0.02 * case as f64, m)
        } else {
            lpv(m)
        };
        let x0 = Vector4::new(0.0, 0.01 * rng.next_f64(), 0.1 * rng.next_f64(), 0.0);
        let x_d = Vector4::new(0.5 + rng.next_f64(), 0.0, 0.0, 0.0);
        let u: Vec<f64> = (0..m).map(|_| 0.2 * rng.next_f64()).collect();
        let peak = unconstrained_peak(&model, &x0, &u, &x_d);
        // From loose (few active) to far inside the peak (infeasible: many active).
        let frac = [0.9, 0.6, 0.35, 0.15][case % 4];
        let (lo, hi) = (-frac * peak, frac * peak);
        // A moderate μ keeps the reference's conditioning bounded.
        let mu = 1e-4;
        let mut mpc = TerminalMpc::<4>::new(
            m,
            MpcConfig {
                active_set_passes: 200,
                ..hard(lo, hi, mu)
            },
        )
        .unwrap();
        let mut v = vec![0.0; m];
        let info = mpc.step(&model, &x0, &u, &x_d, &mut v).unwrap();
        assert!(info.bounds_converged, "case {case}: {info:?}");
        let mut u_in = u.clone();
        for x in &mut u_in {
            *x = x.clamp(lo, hi);
        }
        let e = predict(&model, &x0, &u_in) - x_d;
        let du_ref = reference(mpc.jacobian(), &e, &u_in, lo, hi, mu, 1e-13);
        let du: Vec<f64> = v.iter().zip(&u_in).map(|(a, b)| a - b).collect();
        let err = rel_err(&du, &du_ref);
        assert!(
            err < 1e-7,
            "case {case} (frac {frac}): rel. error {err:e}, {info:?}"
        );
        assert!(
            v.iter().all(|&x| (lo..=hi).contains(&x)),
            "case {case}: bounds violated"
        );
        if info.active_bounds > 0 {
            checked += 1;
        }
        max_passes = max_passes.max(info.bound_passes);
    }
    eprintln!("{checked} of 24 cases with active bounds, at most {max_passes} passes");
    assert!(checked >= 16, "only {checked} cases had active bounds");
}

fn predict(model: &LtvModel<4>, x0: &Vector4<f64>, u: &[f64]) -> Vector4<f64> {
    mpc_core::predict_terminal(model, x0, u).unwrap()
}

#[test]
fn loose_bounds_give_the_unconstrained_step_in_one_pass() {
    let m = 40;
    let model = lti(0.5, m);
    let (x0, x_d) = (Vector4::zeros(), Vector4::new(0.2, 0.0, 0.0, 0.0));
    let peak = unconstrained_peak(&model, &x0, &[0.0; 40], &x_d);
    let mut free = TerminalMpc::<4>::new(m, MpcConfig::default()).unwrap();
    let mut boxed = TerminalMpc::<4>::new(m, hard(-2.0 * peak, 2.0 * peak, 1e-9)).unwrap();
    let (mut v1, mut v2) = (vec![0.0; m], vec![0.0; m]);
    free.step(&model, &x0, &[0.0; 40], &x_d, &mut v1).unwrap();
    let info = boxed.step(&model, &x0, &[0.0; 40], &x_d, &mut v2).unwrap();
    assert_eq!(info.bound_passes, 1);
    assert_eq!(info.active_bounds, 0);
    assert!(rel_err(&v1, &v2) < 1e-12);
}

/// A regulation loop in which the bounds bind for many samples, from initial
/// inputs outside the box, with Armijo: v stays in the box, the cost never
/// increases within a step, the pass budget holds, and the loop reaches the
/// target (the terminal error of the applied plan tends to zero).
#[test]
fn closed_loop_with_binding_bounds_keeps_the_invariants_and_settles() {
    let m = 25;
    let ts = 0.01;
    let (a, b) = two_mass(0.5, ts);
    let model = LtvModel::time_invariant(m, &a, &b).unwrap();
    for (passes, armijo) in [(64, true), (8, false), (64, false)] {
        let cfg = MpcConfig {
            armijo: armijo.then(ArmijoConfig::default),
            active_set_passes: passes,
            ..hard(-1.0, 1.0, 1e-9)
        };
        let mut mpc = TerminalMpc::<4>::new(m, cfg).unwrap();
        let mut x = Vector4::new(-1.0, 0.0, 0.0, 0.0);
        let x_d = Vector4::zeros();
        let mut u = vec![3.0; m]; // outside the box
        let mut v = vec![0.0; m];
        let mut saturated = 0;
        for k in 0..400 {
            let info = mpc.step(&model, &x, &u, &x_d, &mut v).unwrap();
            assert!(v.iter().all(|&x| (-1.0..=1.0).contains(&x)), "k = {k}");
            assert!(info.bound_passes >= 1 && info.bound_passes <= passes);
            if armijo {
                assert!(info.cost_after <= info.cost_before, "k = {k}: {info:?}");
            }
            saturated += usize::from(v[0].abs() == 1.0);
            x = a * x + b * v[0];
            u.copy_from_slice(&v);
            shift(&mut u, 0.0);
        }
        assert!(saturated > 10, "the bounds never bound ({saturated})");
        assert!(
            x.norm() < 1e-6,
            "passes {passes}: not settled, |x| = {:e}",
            x.norm()
        );
    }
}

/// A nonlinear model (pendulum swing-up towards θ = 2 rad with a torque
/// bound far below what one horizon needs): every iterate stays in the box,
/// Armijo never lets the cost rise, and the first iteration's direction is
/// the box-QP optimum of the model linearised along the predicted
/// trajectory (same reference as above, J from the step itself).
#[test]
fn nonlinear_model_keeps_bounds_and_descends() {
    let m = 40;
    let pend = Pendulum::new(m);
    let x_d = nalgebra::Vector2::new(2.0, 0.0);
    let (lo, hi) = (-1.5, 1.5);
    for iterations in [1, 4] {
        let cfg = MpcConfig {
            mu: 1e-4,
            iterations,
            armijo: Some(ArmijoConfig::default()),
            active_set_passes: 200,
            ..hard(lo, hi, 1e-4)
        };
        let mut mpc = TerminalMpc::<2>::new(m, cfg).unwrap();
        let u0 = vec![0.5; m];
        let mut v = vec![0.0; m];
        let info = mpc
            .step(&pend, &nalgebra::Vector2::zeros(), &u0, &x_d, &mut v)
            .unwrap();
        assert!(v.iter().all(|&x| (lo..=hi).contains(&x)));
        assert!(info.cost_after < info.cost_before, "{info:?}");
        assert!(info.bounds_converged && info.active_bounds > 0, "{info:?}");
        if iterations == 1 {
            // The direction before the step width: Δu of the last iteration.
            let x0 = nalgebra::Vector2::zeros();
            let e = mpc_core::predict_terminal(&pend, &x0, &u0).unwrap() - x_d;
            let du_ref = reference(mpc.jacobian(), &e, &u0, lo, hi, 1e-4, 1e-13);
            let err = rel_err(mpc.delta_u(), &du_ref);
            assert!(err < 1e-7, "{err:e}");
        }
    }
}
