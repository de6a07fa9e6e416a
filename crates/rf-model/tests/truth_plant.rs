//! The truth plant: N = 1 against eq. (5)-(7) and `DesignPlant`, convergence
//! in N, the frozen-κ limit, energy conservation, an independent
//! Euler-Lagrange check of the moving-cage terms, sub-step convergence,
//! state setting, errors, and allocation-free stepping.
#![allow(non_snake_case)]

mod common;
use alloc_counter::{count_allocations, CountingAlloc};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::*;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const KAPPAS: [f64; 7] = [0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0];

fn truth(p: Params, modes: usize, substeps: usize, x_K: f64) -> TruthPlant {
    let cfg = TruthConfig {
        modes,
        substeps,
        ..TruthConfig::default()
    };
    TruthPlant::new(p, cfg, 0.0, x_K).unwrap()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

/// m22 of eq. (5) from the energy T: the cage term is m_K φ₁(x_K)² =
/// m_K κ⁴ (3 − κ)² / 4. Eq. (5) as printed (and `matrices::m22`) has
/// m_K κ² (3 − κ)² / 4, inconsistent with its own M12 = … + m_K φ₁(x_K) and
/// with T (see docs/truth-plant.md); both agree at κ = 0 and κ = 1.
fn m22_from_energy(p: &Params, kappa: f64) -> f64 {
    let k2 = kappa * kappa;
    33.0 / 140.0 * p.rho * p.A * p.l
        + 6.0 * p.rho * p.I_zB / (5.0 * p.l)
        + 0.25 * p.m_K * k2 * k2 * (3.0 - kappa).powi(2)
        + 9.0 * p.theta_K * k2 / (p.l * p.l) * (1.0 - kappa + 0.25 * k2)
        + p.m_E
}

#[test]
fn n1_reproduces_eq_5_to_7() {
    for p in [
        Params::lab_rig(),
        Params::lab_rig()
            .with("theta_K", 0.3)
            .unwrap()
            .with("m_E", 0.0)
            .unwrap(),
    ] {
        let tp = truth(p, 1, 10, 0.0);
        for kappa in KAPPAS {
            let bm = tp.matrices(kappa).unwrap();
            let (m, d, k) = DesignModel::paper(p).mass_damping_stiffness(kappa).unwrap();
            assert!(rel(bm.m_yy, m[(0, 0)]) < 1e-12);
            assert!(rel(bm.m_qy[0], m[(0, 1)]) < 1e-12, "M12 at {kappa}");
            assert!(rel(bm.d[(0, 0)], d[(1, 1)]) < 1e-12, "D22");
            assert!(
                rel(bm.k[(0, 0)], k[(1, 1)]) < 1e-12,
                "K22 at {kappa}: {} vs {}",
                bm.k[(0, 0)],
                k[(1, 1)]
            );
            // m22: the closed form from the energy, exactly.
            let m22 = m22_from_energy(&p, kappa);
            assert!(rel(bm.m_qq[(0, 0)], m22) < 1e-12, "m22 at {kappa}");
            // Against `matrices::m22` (eq. 5 as printed): equal, or different
            // by exactly the κ² vs κ⁴ term of the cage.
            let typo = 0.25 * p.m_K * (kappa.powi(2) - kappa.powi(4)) * (3.0 - kappa).powi(2);
            let diff = m[(1, 1)] - bm.m_qq[(0, 0)];
            assert!(
                diff.abs() < 1e-12 * m22 || (diff - typo).abs() < 1e-12 * m22,
                "m22 at {kappa}: matrices {} truth {}",
                m[(1, 1)],
                bm.m_qq[(0, 0)]
            );
            // Clamped frequency = sqrt(K22/m22); free: ω² = K22 M11 / det M.
            let w = (k[(1, 1)] / m22).sqrt() / (2.0 * std::f64::consts::PI);
            assert!(rel(tp.frequencies(kappa).unwrap()[0], w) < 1e-12);
            let det = m[(0, 0)] * m22 - m[(0, 1)] * m[(0, 1)];
            let f_free = (k[(1, 1)] * m[(0, 0)] / det).sqrt() / (2.0 * std::f64::consts::PI);
            assert!(rel(tp.frequencies_free(kappa).unwrap()[0], f_free) < 1e-10);
            if kappa == 0.0 || kappa == 1.0 {
                let (f, _) = DesignModel::paper(p).first_mode(kappa).unwrap();
                assert!(rel(tp.frequencies(kappa).unwrap()[0], f) < 1e-12);
            }
        }
    }
}

#[test]
fn basis_is_admissible_and_bending_orthogonal() {
    let p = Params::lab_rig();
    let tp = truth(p, 6, 10, 0.0);
    let b = tp.basis();
    // φ₁ is the paper's ansatz (2).
    for xi in [0.0, 0.2, 0.5, 0.9, 1.0] {
        let x = xi * p.l;
        let want = 1.5 * xi * xi - 0.5 * xi * xi * xi;
        assert!((b.eval(0, x)[0] - want).abs() < 1e-15);
    }
    for i in 0..6 {
        assert_eq!(b.eval(0, 0.0)[i], 0.0, "v(0) = 0");
        assert_eq!(b.eval(1, 0.0)[i], 0.0, "v'(0) = 0");
    }
    let k_el = tp.matrices(0.5).unwrap().k_elastic;
    let k0 = 3.0 * p.E * p.I_zB / p.l.powi(3);
    for i in 0..6 {
        for j in 0..6 {
            let want = if i == j { k0 } else { 0.0 };
            assert!((k_el[(i, j)] - want).abs() < 1e-10 * k0, "K_el[{i},{j}]");
        }
    }
}

#[test]
fn frequencies_converge_with_n() {
    for p in [
        Params::lab_rig(),
        Params::lab_rig().with("m_K", 7.5).unwrap(),
    ] {
        for kappa in KAPPAS {
            let f5 = truth(p, 5, 10, 0.0);
            let f6 = truth(p, 6, 10, 0.0);
            for (a, b) in [
                (
                    f5.frequencies(kappa).unwrap(),
                    f6.frequencies(kappa).unwrap(),
                ),
                (
                    f5.frequencies_free(kappa).unwrap(),
                    f6.frequencies_free(kappa).unwrap(),
                ),
            ] {
                assert!(
                    rel(a[0], b[0]) < 1e-3,
                    "mode 1 at {kappa}: {} vs {}",
                    a[0],
                    b[0]
                );
                assert!(
                    rel(a[1], b[1]) < 1e-2,
                    "mode 2 at {kappa}: {} vs {}",
                    a[1],
                    b[1]
                );
                // Ritz: more functions never raise a frequency.
                assert!(b[0] <= a[0] * (1.0 + 1e-12) && b[1] <= a[1] * (1.0 + 1e-12));
            }
        }
    }
}

#[test]
fn bare_cantilever_limit() {
    // m_K and g must be > 0 for `Params`: make them negligible instead.
    let p = Params::lab_rig()
        .with("m_K", 1e-12)
        .unwrap()
        .with("theta_K", 0.0)
        .unwrap()
        .with("m_E", 0.0)
        .unwrap()
        .with("g", 1e-12)
        .unwrap();
    let c = (p.E * p.I_zB / (p.rho * p.A)).sqrt() / (2.0 * std::f64::consts::PI * p.l * p.l);
    let beta = [1.875104069, 4.694091133, 7.854757438];
    for (n, tol) in [(3, [5e-3, 2e-2, f64::INFINITY]), (6, [5e-3, 5e-3, 2e-2])] {
        let f = truth(p, n, 10, 0.3).frequencies(0.3).unwrap();
        for i in 0..3 {
            let want = beta[i] * beta[i] * c;
            // Rotatory inertia (ρ I_zB) lowers the Ritz value slightly.
            assert!(
                rel(f[i], want) < tol[i],
                "N={n} mode {}: {} vs {want}",
                i + 1,
                f[i]
            );
        }
    }
}

/// The frozen-κ linear model of `BeamMatrices`, integrated by the test's own
/// RK4: state [y_S, ẏ_S, q, q̇], first-order drive.
fn frozen_rk4(p: &Params, bm: &BeamMatrices, x: &mut [f64], v_S: f64, dt: f64, substeps: usize) {
    let n = bm.m_qq.nrows();
    let minv = bm.m_qq.clone().try_inverse().unwrap();
    let f = |x: &[f64]| -> Vec<f64> {
        let ydd = (v_S - x[1]) / p.T_1y;
        let q = nalgebra::DVector::from_column_slice(&x[2..2 + n]);
        let qd = nalgebra::DVector::from_column_slice(&x[2 + n..]);
        let rhs = -&bm.m_qy * ydd - &bm.d * &qd - &bm.k * &q;
        let qdd = &minv * rhs;
        let mut d = vec![x[1], ydd];
        d.extend(qd.iter());
        d.extend(qdd.iter());
        d
    };
    let h = dt / substeps as f64;
    for _ in 0..substeps {
        let add = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(a, b)| a + s * b).collect()
        };
        let k1 = f(x);
        let k2 = f(&add(x, &k1, 0.5 * h));
        let k3 = f(&add(x, &k2, 0.5 * h));
        let k4 = f(&add(x, &k3, h));
        for i in 0..x.len() {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}

fn v_profile(k: usize) -> f64 {
    // A fast smooth move: sin² ramp to 2.5 m/s in 0.3 s, cruise, down again.
    let t = k as f64 * TS_DEFAULT;
    let ramp = |s: f64| {
        (std::f64::consts::FRAC_PI_2 * s.clamp(0.0, 1.0))
            .sin()
            .powi(2)
    };
    2.5 * (ramp(t / 0.3) - ramp((t - 0.6) / 0.3))
}

#[test]
fn cage_still_matches_frozen_kappa_model() {
    let p = Params::lab_rig();
    for (modes, kappa) in [(3, 0.6), (6, 0.25)] {
        let mut tp = truth(p, modes, 10, kappa * p.l);
        // The reference below is RK4 with the same sub-steps.
        tp.set_integrator(Some(truth::Integrator::Rk4));
        let sub = tp.substeps_for(TS_DEFAULT);
        let bm = tp.matrices(kappa).unwrap();
        let mut x = vec![0.0; 2 + 2 * modes];
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for k in 0..400 {
            let v = v_profile(k);
            tp.step(v, 0.0, TS_DEFAULT).unwrap();
            frozen_rk4(&p, &bm, &mut x, v, TS_DEFAULT, sub);
            let q = tp.modal_coordinates();
            for i in 0..modes {
                worst = worst.max((q[i] - x[2 + i]).abs());
                scale = scale.max(x[2 + i].abs());
            }
            assert!((tp.state().y_S - x[0]).abs() < 1e-12);
        }
        assert!(scale > 1e-4, "the move must bend the beam ({scale})");
        assert!(worst < 1e-9 * scale, "N={modes}: {worst} vs {scale}");
    }
}

#[test]
fn n1_with_cage_still_matches_design_plant() {
    // κ = 0 and 1 only: there eq. (5) as printed (`DesignPlant`) and the
    // energy agree; in between they differ by the m22 term (see above).
    let p = Params::lab_rig();
    for kappa in [0.0, 1.0] {
        let mut tp = truth(p, 1, 10, kappa * p.l);
        let mut dp = DesignPlant::new(p, 0.0, kappa * p.l, 10).unwrap();
        let mut worst: f64 = 0.0;
        for k in 0..600 {
            let v = v_profile(k);
            tp.step(v, 0.0, TS_DEFAULT).unwrap();
            dp.step(v, 0.0, TS_DEFAULT).unwrap();
            let (a, b) = (tp.state(), dp.state());
            for (x, y) in [
                (a.y_S, b.y_S),
                (a.v_1, b.v_1),
                (a.y_S_dot, b.y_S_dot),
                (a.v_1_dot, b.v_1_dot),
                (a.y_K, b.y_K),
                (a.x_K, b.x_K),
            ] {
                worst = worst.max((x - y).abs());
            }
        }
        assert!(worst < 1e-9, "kappa {kappa}: {worst}");
    }
}

#[test]
fn energy_is_conserved_without_damping_and_inputs() {
    let p = Params::lab_rig().with("k_d", 0.0).unwrap();
    // Enough sub-steps for RK4 to resolve the highest (stiff) Ritz mode; the
    // stability guard alone keeps N = 6 stable, not energy-accurate to 1e-7.
    for (modes, substeps) in [(1, 10), (3, 40), (6, 400)] {
        let mut tp = truth(p, modes, substeps, 0.4 * p.l);
        tp.set_tip_deflection(0.01, DeflectionShape::StaticTipLoad)
            .unwrap();
        // Give the higher modes energy too.
        let mut s = tp.truth_state();
        for i in 0..modes {
            s.q_dot[i] = 0.02 / (i + 1) as f64;
        }
        tp.set_state(&s).unwrap();
        let e0 = tp.energy();
        let mut worst: f64 = 0.0;
        for _ in 0..1000 {
            tp.step(0.0, 0.0, TS_DEFAULT).unwrap();
            worst = worst.max((tp.energy() - e0).abs());
        }
        assert!(worst < 1e-7 * e0, "N={modes}: drift {worst} of {e0}");
    }
}

/// Simpson's rule with `n` (even) intervals on [a, b].
fn simpson(a: f64, b: f64, n: usize, f: impl Fn(f64) -> f64) -> f64 {
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

/// The Lagrangian L = T − V of issue 5, evaluated directly (own quadrature,
/// indicator split at x_K), as a function of q, q̇ and the inputs.
struct Lagrangian<'a> {
    p: Params,
    b: &'a RitzBasis,
    n: usize,
}

impl Lagrangian<'_> {
    fn v(&self, k: usize, x: f64, q: &[f64]) -> f64 {
        self.b.eval(k, x).iter().zip(q).map(|(f, q)| f * q).sum()
    }
    fn value(&self, q: &[f64], qd: &[f64], yd: f64, xk: f64, xkd: f64) -> f64 {
        let p = &self.p;
        let l = p.l;
        let ni = 400;
        let t_beam = simpson(0.0, l, ni, |x| {
            let w = yd + self.v(0, x, qd);
            let r = self.v(1, x, qd);
            0.5 * p.rho * p.A * w * w + 0.5 * p.rho * p.I_zB * r * r
        });
        let uk = yd + self.v(0, xk, qd) + self.v(1, xk, q) * xkd;
        let wk = self.v(1, xk, qd) + self.v(2, xk, q) * xkd;
        let ue = yd + self.v(0, l, qd);
        let t = 0.5 * p.m_S * yd * yd
            + t_beam
            + 0.5 * p.m_K * uk * uk
            + 0.5 * p.theta_K * wk * wk
            + 0.5 * p.m_E * ue * ue;
        let bend = simpson(0.0, l, ni, |x| {
            let c = self.v(2, x, q);
            0.5 * p.E * p.I_zB * c * c
        });
        let axial = |x: f64, cage: bool| {
            let s = self.v(1, x, q);
            let load =
                p.rho * p.A * p.g * (l - x) + p.m_E * p.g + if cage { p.m_K * p.g } else { 0.0 };
            0.5 * load * s * s
        };
        let geo =
            simpson(0.0, xk, ni, |x| axial(x, true)) + simpson(xk, l, ni, |x| axial(x, false));
        t - (bend - geo)
    }
    /// ∂L/∂q̇ and ∂L/∂q by central differences (exact for a quadratic L).
    fn grads(&self, s: &TruthState) -> (Vec<f64>, Vec<f64>) {
        let n = self.n;
        let mut gqd = vec![0.0; n];
        let mut gq = vec![0.0; n];
        for i in 0..n {
            let (e, f) = (1e-3, 1e-4);
            let (mut qd_p, mut qd_m) = (s.q_dot, s.q_dot);
            qd_p[i] += e;
            qd_m[i] -= e;
            gqd[i] = (self.value(&s.q[..n], &qd_p[..n], s.y_S_dot, s.x_K, s.x_K_dot)
                - self.value(&s.q[..n], &qd_m[..n], s.y_S_dot, s.x_K, s.x_K_dot))
                / (2.0 * e);
            let (mut q_p, mut q_m) = (s.q, s.q);
            q_p[i] += f;
            q_m[i] -= f;
            gq[i] = (self.value(&q_p[..n], &s.q_dot[..n], s.y_S_dot, s.x_K, s.x_K_dot)
                - self.value(&q_m[..n], &s.q_dot[..n], s.y_S_dot, s.x_K, s.x_K_dot))
                / (2.0 * f);
        }
        (gqd, gq)
    }
}

#[test]
fn moving_cage_satisfies_euler_lagrange_independently() {
    // A heavy, rotating cage moving fast while the carriage accelerates.
    let p = Params::lab_rig()
        .with("theta_K", 0.4)
        .unwrap()
        .with("m_K", 8.0)
        .unwrap();
    let n = 3;
    let mut tp = truth(p, n, 4, 0.3 * p.l);
    tp.set_tip_deflection(0.01, DeflectionShape::StaticTipLoad)
        .unwrap();
    let mut s = tp.truth_state();
    s.x_K_dot = 1.5;
    s.q_dot = [0.05, -0.01, 0.002, 0.0, 0.0, 0.0];
    tp.set_state(&s).unwrap();
    let lag = Lagrangian {
        p,
        b: tp.basis(),
        n,
    }
    .b
    .clone();
    let lag = Lagrangian { p, b: &lag, n };
    let dt = 2e-5;
    let (v_S, v_K) = (1.0, 2.0);
    for _ in 0..2000 {
        tp.step(v_S, v_K, dt).unwrap();
    }
    let d = tp.matrices(0.5).unwrap().d;
    let s0 = tp.truth_state();
    tp.step(v_S, v_K, dt).unwrap();
    let s1 = tp.truth_state();
    tp.step(v_S, v_K, dt).unwrap();
    let s2 = tp.truth_state();
    assert!(s1.x_K_dot > 1.0, "the cage moves ({})", s1.x_K_dot);
    let (p0, _) = lag.grads(&s0);
    let (_, gq1) = lag.grads(&s1);
    let (p2, _) = lag.grads(&s2);
    // The moving-cage terms alone (a, b, c, d at x_K), for scale.
    let b = lag.b;
    let xk = s1.x_K;
    let (a, bb, c, dd) = (b.eval(0, xk), b.eval(1, xk), b.eval(2, xk), b.eval(3, xk));
    let dotn =
        |u: &[f64; 6], v: &[f64; 6]| u.iter().zip(v).take(n).map(|(u, v)| u * v).sum::<f64>();
    let xkd = s1.x_K_dot;
    let xkdd = (v_K - xkd) / p.T_1x;
    let s_k =
        2.0 * xkd * dotn(&bb, &s1.q_dot) + xkd * xkd * dotn(&c, &s1.q) + xkdd * dotn(&bb, &s1.q);
    let s_t =
        2.0 * xkd * dotn(&c, &s1.q_dot) + xkd * xkd * dotn(&dd, &s1.q) + xkdd * dotn(&c, &s1.q);
    for i in 0..n {
        let dp = (p2[i] - p0[i]) / (2.0 * dt);
        let damp: f64 = (0..n).map(|j| d[(i, j)] * s1.q_dot[j]).sum();
        let residual = dp - gq1[i] + damp;
        let moving = (p.m_K * a[i] * s_k + p.theta_K * bb[i] * s_t).abs();
        assert!(
            moving > 1e-2,
            "mode {i}: the moving-cage terms are not negligible ({moving})"
        );
        assert!(
            residual.abs() < 1e-4 * dp.abs().max(moving),
            "mode {i}: residual {residual}, d/dt p = {dp}, moving-cage terms {moving}"
        );
    }
}

#[test]
fn halving_the_substep_changes_a_fast_move_by_less_than_1_percent() {
    let p = Params::lab_rig();
    let run = |modes: usize, substeps: usize| -> (f64, f64) {
        let mut tp = truth(p, modes, substeps, 0.1 * p.l);
        let (mut y_ideal, mut e_max, mut v_max) = (0.0, 0.0_f64, 0.0_f64);
        for k in 0..500 {
            let v = v_profile(k);
            // The cage climbs while the carriage moves.
            let v_K = if k < 300 { 1.0 } else { 0.0 };
            tp.step(v, v_K, TS_DEFAULT).unwrap();
            y_ideal += v * TS_DEFAULT;
            let s = tp.state();
            e_max = e_max.max((s.y_K - y_ideal).abs());
            v_max = v_max.max((s.y_K - s.y_S).abs());
        }
        (e_max, v_max)
    };
    for modes in [1, 3, 6] {
        // The sub-steps the default plant uses (the stability guard's), and 10.
        let used =
            truth(p, modes, TruthConfig::default().substeps, 0.1 * p.l).substeps_for(TS_DEFAULT);
        for base in [used, 10] {
            let (e1, v1) = run(modes, base);
            let (e2, v2) = run(modes, 2 * base);
            assert!(
                rel(e1, e2) < 1e-2,
                "N={modes}, {base} sub-steps: max |y_K err| {e1} vs {e2}"
            );
            assert!(
                rel(v1, v2) < 1e-2,
                "N={modes}, {base} sub-steps: max |v(x_K)| {v1} vs {v2}"
            );
        }
    }
}

#[test]
fn state_reporting_and_tip_deflection() {
    let p = Params::lab_rig();
    let mut tp = truth(p, 4, 10, 0.5 * p.l);
    tp.set_tip_deflection(0.01, DeflectionShape::StaticTipLoad)
        .unwrap();
    assert!((tp.tip_deflection() - 0.01).abs() < 1e-15);
    let q = tp.modal_coordinates().to_vec();
    assert_eq!(q.len(), 4);
    assert!(
        q[1..].iter().any(|v| v.abs() > 1e-7),
        "a tip load bends the higher functions"
    );
    assert!(tp.modal_velocities().iter().all(|v| *v == 0.0));
    let s = tp.state();
    assert_eq!(s.v_1, q[0]);
    let a = tp.basis().eval(0, 0.5 * p.l);
    let v_cage: f64 = a.iter().zip(&q).map(|(a, q)| a * q).sum();
    assert!((s.y_K - s.y_S - v_cage).abs() < 1e-15);
    // The gauge sees every mode through v''(0).
    let c = tp.basis().eval(2, 0.0);
    let g: f64 = c.iter().zip(&q).map(|(c, q)| c * q).sum::<f64>() / c[0];
    assert!((tp.gauge_deflection() - g).abs() < 1e-15);
    // The static tip-load shape is nearly φ₁ itself; put in a higher mode.
    let mut s2 = tp.truth_state();
    s2.q[1] += 1e-3;
    tp.set_state(&s2).unwrap();
    let g2: f64 = c.iter().zip(&s2.q).map(|(c, q)| c * q).sum::<f64>() / c[0];
    assert!((tp.gauge_deflection() - g2).abs() < 1e-15);
    assert!(
        (tp.gauge_deflection() - s2.q[0]).abs() > 1e-4,
        "higher modes visible"
    );
    // q₁ only.
    tp.set_tip_deflection(0.01, DeflectionShape::FirstRitzOnly)
        .unwrap();
    assert_eq!(tp.modal_coordinates(), &[0.01, 0.0, 0.0, 0.0]);
    assert!((tp.gauge_deflection() - 0.01).abs() < 1e-15);
    // N = 1: both shapes agree.
    let mut t1 = truth(p, 1, 10, 0.0);
    t1.set_tip_deflection(0.01, DeflectionShape::StaticTipLoad)
        .unwrap();
    assert!((t1.modal_coordinates()[0] - 0.01).abs() < 1e-15);
}

#[test]
fn undamped_free_decay_has_the_clamped_frequency() {
    // A check of the dynamics against the eigenvalue problem: with q₁ only
    // and N = 1, a zero-crossing count over 2 s gives f₁.
    let p = Params::lab_rig().with("k_d", 0.0).unwrap();
    let mut tp = truth(p, 1, 10, 0.5 * p.l);
    let f = tp.frequencies(0.5).unwrap()[0];
    tp.set_tip_deflection(0.01, DeflectionShape::FirstRitzOnly)
        .unwrap();
    let mut crossings = 0;
    let mut last = tp.state().v_1;
    let steps = 2000;
    for _ in 0..steps {
        tp.step(0.0, 0.0, TS_DEFAULT).unwrap();
        let v = tp.state().v_1;
        if v.signum() != last.signum() {
            crossings += 1;
        }
        last = v;
    }
    let f_est = crossings as f64 / 2.0 / (steps as f64 * TS_DEFAULT);
    assert!(rel(f_est, f) < 0.05, "{f_est} vs {f}");
}

#[test]
fn second_order_drive_tracks_velocity_with_overshoot() {
    let p = Params::lab_rig();
    let cfg = TruthConfig {
        substeps: 10,
        ..common::with_drive_15_hz(2)
    };
    let mut tp = TruthPlant::new(p, cfg, 0.0, 0.9).unwrap();
    let mut peak: f64 = 0.0;
    for _ in 0..400 {
        tp.step(1.0, 0.0, TS_DEFAULT).unwrap();
        peak = peak.max(tp.state().y_S_dot);
    }
    assert!((tp.state().y_S_dot - 1.0).abs() < 1e-3);
    // ζ = 0.4: overshoot exp(−πζ/√(1−ζ²)) ≈ 25 %.
    assert!(peak > 1.2 && peak < 1.3, "peak {peak}");
}

#[test]
fn invalid_inputs_are_errors_naming_the_field() {
    let p = Params::lab_rig();
    let d = TruthConfig::default();
    let second_order = Drive::SecondOrder {
        omega: -1.0,
        zeta: 0.7,
    };
    // (settings, initial x_K, the field the error must name)
    let bad_construction = [
        (TruthConfig { modes: 0, ..d }, 0.5, "modes"),
        (TruthConfig { modes: 7, ..d }, 0.5, "modes"),
        (TruthConfig { substeps: 0, ..d }, 0.5, "substeps"),
        (
            TruthConfig {
                drive: second_order,
                ..d
            },
            0.5,
            "omega",
        ),
        (d, 2.0, "x_K"),
    ];
    for (cfg, x_k, field) in bad_construction {
        let e = TruthPlant::new(p, cfg, 0.0, x_k).unwrap_err();
        assert!(e.to_string().contains(field), "{field}: {e}");
    }
    let mut tp = truth(p, 3, 10, 1.79);
    for (v_s, dt, field) in [(f64::NAN, TS_DEFAULT, "v_S"), (0.0, 0.0, "dt")] {
        let e = tp.step(v_s, 0.0, dt).unwrap_err();
        assert!(e.to_string().contains(field), "{field}: {e}");
    }
    assert!(tp.frequencies(1.5).is_err());
    // The cage leaves the beam: error, state unchanged.
    let before = tp.truth_state();
    let e = tp.step(0.0, 5.0, 0.1).unwrap_err();
    assert!(e.to_string().contains("x_K"), "{e}");
    assert_eq!(tp.truth_state(), before);
    let mut s = before;
    s.q[4] = 1e-3;
    assert!(tp.set_state(&s).is_err(), "q beyond N");
}

#[test]
fn stepping_allocates_nothing() {
    let p = Params::lab_rig();
    let mut tp = truth(p, 6, 10, 0.2);
    tp.step(1.0, 0.5, TS_DEFAULT).unwrap();
    let (_, n) = count_allocations(|| {
        for k in 0..50 {
            tp.step(v_profile(k), 0.5, TS_DEFAULT).unwrap();
            let _ = tp.state();
            let _ = tp.gauge_deflection();
            let _ = tp.energy();
        }
    });
    assert_eq!(n, 0);
}

#[test]
#[ignore = "prints the convergence table of docs/truth-plant.md"]
fn print_convergence_table() {
    let p = Params::lab_rig();
    for pencil in ["clamped", "free"] {
        println!("\n{pencil} carriage, f1 / f2 [Hz]\n");
        println!("| N | κ = 0 | κ = 0.5 | κ = 1 | substeps at 3 ms |");
        println!("|---|---|---|---|---|");
        for n in 1..=6 {
            let tp = truth(p, n, 10, 0.0);
            let mut row = format!("| {n} |");
            for kappa in [0.0, 0.5, 1.0] {
                let f = if pencil == "clamped" {
                    tp.frequencies(kappa).unwrap()
                } else {
                    tp.frequencies_free(kappa).unwrap()
                };
                if n == 1 {
                    row += &format!(" {:.6} / – |", f[0]);
                } else {
                    row += &format!(" {:.6} / {:.4} |", f[0], f[1]);
                }
            }
            row += &format!(" {} |", tp.substeps_for(TS_DEFAULT));
            println!("{row}");
        }
    }
}
