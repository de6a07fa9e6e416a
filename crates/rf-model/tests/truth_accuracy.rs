//! The truth plant (stages from polynomial coefficients; RK4 for N <= 4,
//! the Rosenbrock-W method ROS34PW2 for N = 5, 6) against today's
//! integrator (RK4 with at least 10 sub-steps and the stability guard's,
//! beam matrices by quadrature at every stage, kept as the reference):
//! matrix entries over κ ∈ [0, 1], a fast move, free decay of the stiff
//! beams, the stability of both integrators and bit-identical
//! repeatability.
#![allow(non_snake_case)]

mod common;
use rf_model::plant::Plant;
use rf_model::truth::Integrator;
use rf_model::*;

/// Today's integrator: RK4 with 10 sub-steps per 3 ms (or the stability
/// guard's, if more) and the beam matrices by quadrature at every stage.
const TODAY_SUBSTEPS: usize = 10;

fn plant(p: Params, modes: usize, x_K: f64, reference: bool) -> TruthPlant {
    plant_with(p, modes, TruthConfig::default().substeps, x_K, reference)
}

fn plant_with(p: Params, modes: usize, substeps: usize, x_K: f64, reference: bool) -> TruthPlant {
    let cfg = TruthConfig {
        modes,
        substeps,
        ..TruthConfig::default()
    };
    let mut tp = TruthPlant::new(p, cfg, 0.0, x_K).unwrap();
    tp.set_reference_evaluation(reference);
    tp
}

/// max |a − b| over the entries, relative to max |b|.
fn rel_entries(a: &[f64], b: &[f64]) -> f64 {
    let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let diff = a
        .iter()
        .zip(b)
        .fold(0.0_f64, |m, (x, y)| m.max((x - y).abs()));
    diff / scale
}

/// `lab_rig`, and with a heavy rotating cage (the θ_K terms matter).
fn cages() -> [Params; 2] {
    let base = Params::lab_rig();
    let heavy = base.with("m_K", 14.0).and_then(|p| p.with("theta_K", 0.4));
    [base, heavy.unwrap()]
}

#[test]
fn coefficient_matrices_match_quadrature_over_kappa() {
    for p in cages() {
        for modes in 1..=MAX_MODES {
            let fast = plant(p, modes, 0.0, false);
            let quad = plant(p, modes, 0.0, true);
            let mut worst = 0.0_f64;
            for i in 0..=200 {
                let kappa = i as f64 / 200.0;
                let (a, b) = (fast.matrices(kappa).unwrap(), quad.matrices(kappa).unwrap());
                for (x, y) in [
                    (a.m_qq.as_slice(), b.m_qq.as_slice()),
                    (a.m_qy.as_slice(), b.m_qy.as_slice()),
                    (a.k.as_slice(), b.k.as_slice()),
                    (a.d.as_slice(), b.d.as_slice()),
                ] {
                    worst = worst.max(rel_entries(x, y));
                }
                assert_eq!(a.m_yy, b.m_yy);
            }
            // Measured worst: 1.2e-12 (N = 6, heavy cage). The N = 6 basis has
            // monomial coefficients of order 1e2..1e3 that cancel in K(κ).
            assert!(
                worst < 5e-12,
                "N = {modes}, m_K = {}: matrices differ by {worst:e} (relative)",
                p.m_K
            );
        }
    }
}

#[test]
fn payload_change_reaches_the_coefficients() {
    let p = Params::lab_rig();
    let mut fast = plant(p, 3, 0.5 * p.l, false);
    let mut quad = plant(p, 3, 0.5 * p.l, true);
    let before = fast.matrices(0.7).unwrap();
    fast.set_payload(11.0).unwrap();
    quad.set_payload(11.0).unwrap();
    let (a, b) = (fast.matrices(0.7).unwrap(), quad.matrices(0.7).unwrap());
    assert!(rel_entries(a.m_qq.as_slice(), before.m_qq.as_slice()) > 1e-3);
    assert!(rel_entries(a.m_qq.as_slice(), b.m_qq.as_slice()) < 1e-12);
    assert!(rel_entries(a.k.as_slice(), b.k.as_slice()) < 1e-12);
    assert!(rel_entries(a.m_qy.as_slice(), b.m_qy.as_slice()) < 1e-12);
}

/// A fast move: the carriage to 2.5 m/s and back (sin² ramps of 0.3 s)
/// while the cage climbs at 1.5 m/s and comes down again at −1.5 m/s.
fn fast_move(k: usize) -> (f64, f64) {
    let t = k as f64 * TS_DEFAULT;
    let ramp = |s: f64| {
        (std::f64::consts::FRAC_PI_2 * s.clamp(0.0, 1.0))
            .sin()
            .powi(2)
    };
    let v_S = 2.5 * (ramp(t / 0.3) - ramp((t - 0.6) / 0.3));
    let v_K = if t < 0.6 {
        1.5
    } else if t < 1.2 {
        -1.5
    } else {
        0.0
    };
    (v_S, v_K)
}

/// The largest |Δy_K| and |Δv(l)| over a fast move of 2 s between the
/// default plant and `reference` (quadrature, `substeps`), and max |v(l)|.
fn fast_move_difference(p: Params, modes: usize, substeps: usize) -> (f64, f64, f64) {
    let mut fast = plant(p, modes, 0.1 * p.l, false);
    let mut quad = plant_with(p, modes, substeps, 0.1 * p.l, true);
    fast_move_between(&mut fast, &mut quad)
}

/// The largest |Δy_K| and |Δv(l)| between `fast` and `quad` over the fast
/// move, and max |v(l)| of `quad`.
fn fast_move_between(fast: &mut TruthPlant, quad: &mut TruthPlant) -> (f64, f64, f64) {
    let (mut dy, mut dtip, mut tip_max) = (0.0_f64, 0.0_f64, 0.0_f64);
    for k in 0..667 {
        let (v_S, v_K) = fast_move(k);
        fast.step(v_S, v_K, TS_DEFAULT).unwrap();
        quad.step(v_S, v_K, TS_DEFAULT).unwrap();
        dy = dy.max((fast.state().y_K - quad.state().y_K).abs());
        dtip = dtip.max((fast.tip_deflection() - quad.tip_deflection()).abs());
        tip_max = tip_max.max(quad.tip_deflection().abs());
    }
    (dy, dtip, tip_max)
}

#[test]
fn fast_move_matches_the_quadrature_integrator() {
    for p in cages() {
        for modes in [1, 3, 5, 6] {
            let (dy, dtip, tip_max) = fast_move_difference(p, modes, TODAY_SUBSTEPS);
            // The move deflects the beam visibly, so the check is not vacuous.
            assert!(tip_max > 1e-3, "N = {modes}: max |v(l)| {tip_max}");
            assert!(dy <= 1e-6, "N = {modes}: max |Δy_K| = {dy:e} m");
            assert!(dtip <= 1e-6, "N = {modes}: max |Δv(l)| = {dtip:e} m");
        }
    }
}

#[test]
#[ignore = "prints the differences of the fast move"]
fn print_fast_move_differences() {
    let p = Params::lab_rig();
    println!("| N | integrator, sub-steps | today's sub-steps | max |Δy_K| vs today | vs RK4 400 sub-steps | max |Δv(l)| vs today | max |v(l)| |");
    println!("|---|---|---|---|---|---|---|");
    for modes in 1..=MAX_MODES {
        let tp = plant(p, modes, 0.0, false);
        let (integrator, used) = tp.integrator_for(TS_DEFAULT);
        let today = plant_with(p, modes, TODAY_SUBSTEPS, 0.0, true).substeps_for(TS_DEFAULT);
        let (dy, dtip, tip_max) = fast_move_difference(p, modes, TODAY_SUBSTEPS);
        let (dy_fine, _, _) = fast_move_difference(p, modes, 400);
        println!(
            "| {modes} | {integrator:?}, {used} | {today} | {dy:.1e} m | {dy_fine:.1e} m | {dtip:.1e} m | {tip_max:.3} m |"
        );
    }
}

#[test]
fn same_inputs_give_bit_identical_states() {
    let p = Params::lab_rig();
    for modes in [1, 3, 6] {
        let mut a = plant(p, modes, 0.1 * p.l, false);
        let mut b = plant(p, modes, 0.1 * p.l, false);
        let mut c = None;
        for k in 0..400 {
            let (v_S, v_K) = fast_move(k);
            a.step(v_S, v_K, TS_DEFAULT).unwrap();
            b.step(v_S, v_K, TS_DEFAULT).unwrap();
            if k == 150 {
                c = Some(a.clone());
            }
            if let Some(c) = c.as_mut().filter(|_| k > 150) {
                c.step(v_S, v_K, TS_DEFAULT).unwrap();
            }
        }
        let bits = |s: TruthState| {
            let mut v = vec![s.y_S, s.y_S_dot, s.y_S_ddot, s.x_K, s.x_K_dot];
            v.extend(s.q);
            v.extend(s.q_dot);
            v.into_iter().map(f64::to_bits).collect::<Vec<_>>()
        };
        let (sa, sb, sc) = (a.truth_state(), b.truth_state(), c.unwrap().truth_state());
        assert_ne!(sa.q[0], 0.0);
        assert_eq!(bits(sa), bits(sb), "N = {modes}: two plants");
        assert_eq!(bits(sa), bits(sc), "N = {modes}: a clone continued");
    }
}

/// The RK4 amplification factor R(z) = 1 + z + z²/2 + z³/6 + z⁴/24.
fn rk4_amplification(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z * (one + z * (one / 2.0 + z * (one / 6.0 + z / 24.0)))).norm()
}

#[test]
fn the_stability_guard_keeps_every_beam_eigenvalue_in_the_rk4_region() {
    // Frozen κ, cage still: ż = A z with A = [[0, I], [−M⁻¹K, −M⁻¹D]]; its
    // eigenvalues times the sub-step the plant uses must lie in
    // |R(hλ)| <= 1, on a κ grid 10× finer than the guard's.
    for p in cages() {
        for modes in 1..=MAX_MODES {
            let mut tp = plant(p, modes, 0.0, false);
            tp.set_integrator(Some(Integrator::Rk4));
            let (integrator, n) = tp.integrator_for(TS_DEFAULT);
            assert_eq!(
                (integrator, n),
                (Integrator::Rk4, tp.substeps_for(TS_DEFAULT))
            );
            let h = TS_DEFAULT / n as f64;
            let mut worst = 0.0_f64;
            for i in 0..=200 {
                let bm = tp.matrices(i as f64 / 200.0).unwrap();
                let minv = bm.m_qq.clone().try_inverse().unwrap();
                let n = modes;
                let mut a = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
                a.view_mut((0, n), (n, n))
                    .copy_from(&nalgebra::DMatrix::identity(n, n));
                a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &bm.k));
                a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &bm.d));
                for lam in a.complex_eigenvalues().iter() {
                    worst = worst.max(rk4_amplification(lam * h));
                }
            }
            assert!(
                worst <= 1.0,
                "N = {modes}, m_K = {}: |R(hλ)| = {worst} at h = {h:e} s",
                p.m_K
            );
        }
    }
}

/// The eigenvalues of the frozen-κ beam (cage still) at `kappa`:
/// ż = A z, A = [[0, I], [−M⁻¹K, −M⁻¹D]].
fn beam_eigenvalues(tp: &TruthPlant, kappa: f64) -> Vec<nalgebra::Complex<f64>> {
    let bm = tp.matrices(kappa).unwrap();
    let n = tp.modes();
    let minv = bm.m_qq.clone().try_inverse().unwrap();
    let mut a = nalgebra::DMatrix::<f64>::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n))
        .copy_from(&nalgebra::DMatrix::identity(n, n));
    a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * &bm.k));
    a.view_mut((n, n), (n, n)).copy_from(&(-&minv * &bm.d));
    a.complex_eigenvalues().iter().copied().collect()
}

#[test]
fn the_default_plant_takes_the_implicit_step_where_rk4_is_stiff() {
    let p = Params::lab_rig();
    for modes in 1..=MAX_MODES {
        let tp = plant(p, modes, 0.0, false);
        let (integrator, n) = tp.integrator_for(TS_DEFAULT);
        let rk4 = tp.substeps_for(TS_DEFAULT);
        if modes >= 5 {
            // The stiff overdamped mode: a real eigenvalue far beyond what
            // RK4 with the W-method's sub-step could take.
            let stiff = beam_eigenvalues(&tp, 0.0)
                .iter()
                .map(|l| l.re)
                .fold(0.0_f64, f64::min);
            assert!(
                stiff * TS_DEFAULT / (n as f64) < -5.0,
                "N = {modes}: {stiff}"
            );
            assert_eq!(integrator, Integrator::RosenbrockW, "N = {modes}");
            assert!(n < rk4, "N = {modes}: {n} vs {rk4} RK4 sub-steps");
        } else {
            assert_eq!((integrator, n), (Integrator::Rk4, rk4), "N = {modes}");
        }
    }
}

#[test]
fn stiff_beams_decay_freely_as_with_the_original_integrator() {
    // The deflected beam at rest (static tip load, every mode excited,
    // the stiff one included), carriage and cage still, released: the
    // Rosenbrock-W plant against today's integrator over 1 s at six κ.
    for p in cages() {
        for modes in [5, 6] {
            for kappa in [0.0, 0.2, 0.4, 0.6, 0.8, 1.0] {
                let mut fast = plant(p, modes, kappa * p.l, false);
                let mut quad = plant_with(p, modes, TODAY_SUBSTEPS, kappa * p.l, true);
                assert_eq!(fast.integrator_for(TS_DEFAULT).0, Integrator::RosenbrockW);
                let delta = 0.02;
                for tp in [&mut fast, &mut quad] {
                    tp.set_tip_deflection(delta, DeflectionShape::StaticTipLoad)
                        .unwrap();
                }
                let mut worst = 0.0_f64;
                for _ in 0..333 {
                    fast.step(0.0, 0.0, TS_DEFAULT).unwrap();
                    quad.step(0.0, 0.0, TS_DEFAULT).unwrap();
                    // The physical deflections (the Ritz coordinates of the
                    // higher functions partly cancel each other).
                    for x in [0.25, 0.5, 0.75, 1.0].map(|f| f * p.l) {
                        worst = worst.max((fast.deflection_at(x) - quad.deflection_at(x)).abs());
                    }
                    worst = worst.max((fast.state().y_K - quad.state().y_K).abs());
                }
                // Measured worst: 4.4e-7 m (N = 6, κ = 0.8, heavy cage).
                assert!(
                    worst <= 1e-6,
                    "N = {modes}, κ = {kappa}, m_K = {}: {worst:e} m",
                    p.m_K
                );
            }
        }
    }
}

#[test]
fn second_order_drive_on_the_stiff_beam_matches_the_original_integrator() {
    // The drive's states are outside the W-method's Jacobian: its rate
    // enters the sub-step rule instead.
    let p = Params::lab_rig();
    let cfg = common::with_drive_15_hz(6);
    let mut fast = TruthPlant::new(p, cfg, 0.0, 0.1 * p.l).unwrap();
    let mut quad = TruthPlant::new(
        p,
        TruthConfig {
            substeps: TODAY_SUBSTEPS,
            ..cfg
        },
        0.0,
        0.1 * p.l,
    )
    .unwrap();
    quad.set_reference_evaluation(true);
    let (integrator, n) = fast.integrator_for(TS_DEFAULT);
    assert_eq!(integrator, Integrator::RosenbrockW);
    let (dy, dtip, tip_max) = fast_move_between(&mut fast, &mut quad);
    let dy = dy.max(dtip);
    assert!(tip_max > 1e-3, "max |v(l)| {tip_max}");
    assert!(dy <= 1e-6, "{n} sub-steps: max |Δy_K|, |Δv(l)| = {dy:e} m");
}
