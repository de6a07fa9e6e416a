//! Transfer function (44), feedforward gains (45)-(47), desired state (48)-(53).

use nalgebra::{Matrix4, Vector4};
use rf_model::feedforward::{gains_from_tf, DesiredStateMap};
use rf_model::matrices::{d22, k22, m12, ritz_at_cage};
use rf_model::{CageInertia, DesignModel, Params};

const KAPPAS: [f64; 6] = [0.0, 0.1, 0.25, 0.5, 0.85, 1.0];

/// Σ c_i s^i (coefficients in ascending powers).
fn polyval(c: &[f64], s: f64) -> f64 {
    c.iter()
        .enumerate()
        .map(|(i, c)| c * s.powi(i as i32))
        .sum()
}

/// Every (cage term, κ) pair: the checks against the state space hold for both models.
fn cases() -> impl Iterator<Item = (DesignModel, f64)> {
    [CageInertia::AsPrinted, CageInertia::FromEnergy]
        .into_iter()
        .flat_map(|c| KAPPAS.map(move |k| (DesignModel::new(Params::lab_rig(), c), k)))
}

#[test]
fn transfer_function_matches_state_space_at_test_frequencies() {
    // c^T (sI - A)^{-1} b evaluated directly (real s, away from the poles)
    // against num(s)/den(s).
    for (model, kappa) in cases() {
        let s = model.state_space(kappa).unwrap();
        let tf = model.transfer_function(kappa).unwrap();
        assert_eq!(tf.den[4], 1.0);
        for sv in [0.7, 3.0, 11.0, 40.0] {
            let g_ss =
                s.c.dot(&((Matrix4::identity() * sv - s.a).try_inverse().unwrap() * s.b));
            let (num, den) = (polyval(&tf.num, sv), polyval(&tf.den, sv));
            assert!(
                (g_ss - num / den).abs() <= 1e-12 * g_ss.abs(),
                "{:?} kappa {kappa}, s {sv}",
                model.cage_inertia()
            );
        }
    }
}

#[test]
fn gains_satisfy_coefficient_comparison_and_closed_form() {
    let p = Params::lab_rig();
    for kappa in KAPPAS {
        let tf = DesignModel::paper(p).transfer_function(kappa).unwrap();
        let k = DesignModel::paper(p).feedforward_gains(kappa).unwrap();
        // (47): the product's coefficients s^0..s^4 equal the denominator's.
        for i in 0..5 {
            let bv: f64 = (0..=i.min(2)).map(|j| tf.num[j] * k[i - j]).sum();
            assert!(
                (bv - tf.den[i]).abs() <= 1e-12 * tf.den[i].abs().max(1.0),
                "i {i}"
            );
        }
        // Closed form of the module docs.
        let c2 = ritz_at_cage(kappa);
        let (m21, d, kk) = (m12(&p, kappa), d22(&p), k22(&p, kappa));
        let closed = [
            0.0,
            1.0,
            p.T_1y,
            c2 * m21 / kk,
            c2 * m21 * (p.T_1y - d / kk) / kk,
        ];
        for i in 0..5 {
            assert!(
                (k[i] - closed[i]).abs() <= 1e-12 * closed[i].abs().max(1e-6),
                "k_V{i}: {} vs {}",
                k[i],
                closed[i]
            );
        }
        assert_eq!(gains_from_tf(&tf), k);
    }
}

/// Output derivatives y, ẏ, ÿ, y⃛ of the state equations at (x, u, u̇):
/// c x, c A x + c b u, c A² x + c A b u + c b u̇, c A³ x + c A² b u + c A b u̇.
fn output_derivatives(
    a: &Matrix4<f64>,
    b: &Vector4<f64>,
    c: &Vector4<f64>,
    x: &Vector4<f64>,
    u: f64,
    ud: f64,
) -> [f64; 4] {
    let a2 = a * a;
    let a3 = a2 * a;
    [
        c.dot(x),
        c.dot(&(a * x)) + c.dot(b) * u,
        c.dot(&(a2 * x)) + c.dot(&(a * b)) * u + c.dot(b) * ud,
        c.dot(&(a3 * x)) + c.dot(&(a2 * b)) * u + c.dot(&(a * b)) * ud,
    ]
}

#[test]
fn desired_state_satisfies_eq_49_to_52() {
    let y = [0.73, 1.4, -3.2, 25.0, -180.0, 900.0];
    for (model, kappa) in cases() {
        let s = model.state_space(kappa).unwrap();
        let d = model.desired_state(kappa, &y).unwrap();
        let out = output_derivatives(&s.a, &s.b, &s.c, &d.x_d, d.u_d, d.u_d_dot);
        for i in 0..4 {
            assert!(
                (out[i] - y[i]).abs() <= 1e-9 * y[i].abs().max(1.0),
                "{:?} kappa {kappa}, y^({i}): {} vs {}",
                model.cage_inertia(),
                out[i],
                y[i]
            );
        }
        let k = model.feedforward_gains(kappa).unwrap();
        let u: f64 = (0..5).map(|i| k[i] * y[i]).sum();
        let ud: f64 = (0..5).map(|i| k[i] * y[i + 1]).sum();
        assert_eq!((d.u_d, d.u_d_dot), (u, ud));
    }
}

#[test]
fn desired_state_is_continuous_at_kappa_zero() {
    let p = Params::lab_rig();
    let y = [0.2, 1.0, 3.0, -20.0, 100.0, -500.0];
    let d0 = DesignModel::paper(p).desired_state(0.0, &y).unwrap();
    let d1 = DesignModel::paper(p).desired_state(1e-4, &y).unwrap();
    assert!((d0.x_d - d1.x_d).norm() < 1e-6);
    // At rest everything is at the position.
    let rest = DesignModel::paper(p)
        .desired_state(0.4, &[1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap();
    assert_eq!(rest.x_d, Vector4::new(1.5, 0.0, 0.0, 0.0));
    assert_eq!(rest.u_d, 0.0);
}

#[test]
fn desired_state_rejects_non_finite_derivatives() {
    let p = Params::lab_rig();
    let e = DesignModel::paper(p)
        .desired_state(0.5, &[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(e.to_string().contains("y_Kd''"), "{e}");
    assert!(DesiredStateMap::new(&DesignModel::paper(p), 2.0).is_err());
}
