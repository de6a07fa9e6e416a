//! The design-model matrices (5)-(15), (43) against values evaluated by hand
//! for `lab_rig`, and their structural invariants.

use rf_model::matrices;
use rf_model::{DesignModel, ModelError, Params};

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-300)
}

// (kappa, M11, M12, m22, D22, K22), evaluated by hand from (5)-(7) with
// rho*A*l = 2.916 kg, E*I_zB = 4200 N m^2, l^3 = 5.832 m^3.
const HAND: [(f64, f64, f64, f64, f64, f64); 3] = [
    (
        0.0,
        36.916,
        4.0935,
        3.6874508571428573,
        0.8641975308641975,
        2134.9142521604936,
    ),
    (
        0.5,
        36.916,
        5.9685,
        6.062450857142857,
        0.8641975308641975,
        2126.7903459104937,
    ),
    (
        1.0,
        36.916,
        10.0935,
        9.743006412698413,
        0.8641975308641975,
        2095.674252160494,
    ),
];

#[test]
fn mdk_match_hand_values() {
    let p = Params::lab_rig();
    for (kappa, m11, m12, m22, d22, k22) in HAND {
        let (m, d, k) = DesignModel::paper(p).mass_damping_stiffness(kappa).unwrap();
        assert!(close(m[(0, 0)], m11, 1e-14));
        assert!(close(m[(0, 1)], m12, 1e-14) && m[(0, 1)] == m[(1, 0)]);
        assert!(
            close(m[(1, 1)], m22, 1e-14),
            "m22 at {kappa}: {}",
            m[(1, 1)]
        );
        assert!(close(d[(1, 1)], d22, 1e-14));
        assert_eq!((d[(0, 0)], d[(0, 1)], d[(1, 0)]), (0.0, 0.0, 0.0));
        assert!(
            close(k[(1, 1)], k22, 1e-13),
            "K22 at {kappa}: {}",
            k[(1, 1)]
        );
        assert_eq!((k[(0, 0)], k[(0, 1)], k[(1, 0)]), (0.0, 0.0, 0.0));
    }
}

#[test]
fn velocity_controlled_matrices_eq_10_11() {
    let p = Params::lab_rig();
    for (kappa, _, m12, m22, d22, _) in HAND {
        let (my, dy) = DesignModel::paper(p)
            .velocity_controlled_matrices(kappa)
            .unwrap();
        assert_eq!(my[(0, 0)], p.T_1y);
        assert_eq!(my[(0, 1)], 0.0);
        assert!(close(my[(1, 0)], m12, 1e-14) && close(my[(1, 1)], m22, 1e-14));
        assert_eq!((dy[(0, 0)], dy[(0, 1)], dy[(1, 0)]), (1.0, 0.0, 0.0));
        assert!(close(dy[(1, 1)], d22, 1e-14));
    }
}

#[test]
fn state_space_is_eq_13_with_my_inverse() {
    let p = Params::lab_rig();
    for (kappa, _, m12, m22, d22, k22) in HAND {
        let s = DesignModel::paper(p).state_space(kappa).unwrap();
        let t = p.T_1y;
        // Hand-inverted M_y: [[1/T, 0], [-M21/(T m22), 1/m22]].
        assert_eq!(s.a[(0, 2)], 1.0);
        assert_eq!(s.a[(1, 3)], 1.0);
        assert!(close(s.a[(2, 2)], -1.0 / t, 1e-15));
        assert!(close(s.a[(3, 1)], -k22 / m22, 1e-13));
        assert!(close(s.a[(3, 2)], m12 / (t * m22), 1e-13));
        assert!(close(s.a[(3, 3)], -d22 / m22, 1e-13));
        assert!(close(s.b[2], 1.0 / t, 1e-15));
        assert!(close(s.b[3], -m12 / (t * m22), 1e-13));
        assert_eq!((s.b[0], s.b[1]), (0.0, 0.0));
        assert_eq!(s.c[0], 1.0);
        assert!(close(s.c[1], kappa * kappa * (3.0 - kappa) / 2.0, 1e-15) || kappa == 0.0);
        assert_eq!((s.c[2], s.c[3]), (0.0, 0.0));
    }
}

#[test]
fn vertical_axis_eq_15() {
    let p = Params::lab_rig();
    let (a, b) = DesignModel::paper(p).vertical_state_space();
    assert_eq!((a[(0, 0)], a[(0, 1)], a[(1, 0)]), (0.0, 1.0, 0.0));
    assert_eq!(a[(1, 1)], -1.0 / 0.025);
    assert_eq!((b[0], b[1]), (0.0, 1.0 / 0.025));
}

#[test]
fn first_bending_mode_of_lab_rig() {
    // The reference figures: 3.83, 2.98, 2.33 Hz; damping 0.3-0.5 %.
    let p = Params::lab_rig();
    for (kappa, f_ref) in [(0.0, 3.83), (0.5, 2.98), (1.0, 2.33)] {
        let (f, zeta) = DesignModel::paper(p).first_mode(kappa).unwrap();
        assert!((f - f_ref).abs() < 0.006, "f({kappa}) = {f}");
        assert!((0.003..=0.005).contains(&zeta), "zeta({kappa}) = {zeta}");
    }
}

#[test]
fn k22_minimum_over_kappa_is_at_the_top() {
    let p = Params::lab_rig();
    let mut prev = f64::INFINITY;
    for i in 0..=1000 {
        let k = matrices::k22(&p, i as f64 / 1000.0);
        assert!(k <= prev, "K22 must decrease monotonically in kappa");
        prev = k;
    }
}

#[test]
fn kappa_outside_unit_interval_is_an_error() {
    let p = Params::lab_rig();
    for kappa in [-1e-12, 1.0 + 1e-12, f64::NAN, f64::INFINITY] {
        let e = DesignModel::paper(p).state_space(kappa).unwrap_err();
        assert!(matches!(e, ModelError::InvalidKappa(_)));
        assert!(e.to_string().contains("kappa"));
        assert!(DesignModel::paper(p).mass_damping_stiffness(kappa).is_err());
        assert!(DesignModel::paper(p).transfer_function(kappa).is_err());
    }
}
