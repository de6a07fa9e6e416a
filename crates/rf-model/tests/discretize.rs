//! Euler (42) and the exact zero-order hold.

use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};
use rf_model::discretize::exp_and_integral;
use rf_model::Discretization::{Euler, Zoh};
use rf_model::{DesignModel, Params, TS_DEFAULT};

#[test]
fn euler_is_eq_42() {
    let s = DesignModel::paper(Params::lab_rig())
        .state_space(0.5)
        .unwrap();
    let (ad, bd) = Euler.apply(&s.a, &s.b, TS_DEFAULT).unwrap();
    assert_eq!(ad, Matrix4::identity() + s.a * TS_DEFAULT);
    assert_eq!(bd, s.b * TS_DEFAULT);
}

#[test]
fn zoh_of_the_vertical_lag_matches_closed_form() {
    // x' = [[0,1],[0,-1/T]] x + [0, 1/T] u: e^{At} = [[1, T(1-e)], [0, e]], e = exp(-t/T).
    let t1 = 0.025;
    let a = Matrix2::new(0.0, 1.0, 0.0, -1.0 / t1);
    let b = Vector2::new(0.0, 1.0 / t1);
    for ts in [1e-4, 3e-3, 0.1, 2.0] {
        let (ad, bd) = Zoh.apply(&a, &b, ts).unwrap();
        let e = (-ts / t1).exp();
        let ad_ref = Matrix2::new(1.0, t1 * (1.0 - e), 0.0, e);
        let bd_ref = Vector2::new(ts - t1 * (1.0 - e), 1.0 - e);
        assert!(
            (ad - ad_ref).abs().max() < 1e-13,
            "ts {ts}: {ad} vs {ad_ref}"
        );
        assert!((bd - bd_ref).abs().max() < 1e-13, "ts {ts}");
    }
}

#[test]
fn zoh_semigroup_and_euler_agree_to_first_order() {
    let s = DesignModel::paper(Params::lab_rig())
        .state_space(0.85)
        .unwrap();
    let (e1, g1) = exp_and_integral(&s.a, 0.003);
    let (e2, g2) = exp_and_integral(&s.a, 0.006);
    assert!((e1 * e1 - e2).abs().max() < 1e-13);
    assert!(((Matrix4::identity() + e1) * g1 - g2).abs().max() < 1e-15);
    let (ad, bd) = Zoh.apply(&s.a, &s.b, 1e-6).unwrap();
    let (ae, be) = Euler.apply(&s.a, &s.b, 1e-6).unwrap();
    // The difference is the second-order term, bounded by ||A h||^2 (and ||A h|| ||b h||).
    let ah = s.a.abs().row_sum().max() * 1e-6;
    assert!(
        (ad - ae).abs().max() <= ah * ah,
        "{}",
        (ad - ae).abs().max()
    );
    assert!((bd - be).abs().max() <= ah * be.abs().max());
    assert!((ad - ae).abs().max() > 0.0);
}

#[test]
fn discretize_rejects_bad_input() {
    let s = DesignModel::paper(Params::lab_rig())
        .state_space(0.5)
        .unwrap();
    for ts in [0.0, -1.0, f64::NAN] {
        assert!(Euler.apply(&s.a, &s.b, ts).is_err());
        assert!(Zoh.apply(&s.a, &s.b, ts).is_err());
    }
    let mut a = s.a;
    a[(1, 2)] = f64::NAN;
    let e = Zoh.apply(&a, &s.b, 0.003).unwrap_err();
    assert!(e.to_string().contains('A'));
    let b = Vector4::new(0.0, f64::INFINITY, 0.0, 0.0);
    assert!(Euler.apply(&s.a, &b, 0.003).is_err());
}
