//! Validation of every configuration rule and the error cases of a step:
//! non-finite inputs, wrong lengths, a singular S. Nothing panics.

mod common;

use common::*;
use mpc_core::{
    ArmijoConfig, BoundTreatment, LtvModel, MpcConfig, MpcError, PredictionModel, TerminalMpc,
};
use nalgebra::{Matrix2, Matrix4, Vector2, Vector4};

fn invalid_field(cfg: MpcConfig) -> &'static str {
    match TerminalMpc::<4>::new(10, cfg) {
        Err(MpcError::InvalidConfig { field, .. }) => field,
        other => panic!("expected InvalidConfig, got {other:?}"),
    }
}

#[test]
fn every_config_rule_is_checked() {
    let ok = MpcConfig::default();
    let arm = ArmijoConfig::default();
    assert!(TerminalMpc::<4>::new(10, ok).is_ok());
    assert!(TerminalMpc::<4>::new(10, MpcConfig { mu: 0.0, ..ok }).is_ok());
    assert!(TerminalMpc::<4>::new(10, MpcConfig { eta: 1.0, ..ok }).is_ok());

    for mu in [-1e-12, f64::NAN, f64::INFINITY] {
        assert_eq!(invalid_field(MpcConfig { mu, ..ok }), "mu");
    }
    for eta in [0.0, -0.5, 1.0 + 1e-12, f64::NAN] {
        assert_eq!(invalid_field(MpcConfig { eta, ..ok }), "eta");
    }
    assert_eq!(
        invalid_field(MpcConfig {
            iterations: 0,
            ..ok
        }),
        "iterations"
    );
    let with = |a: ArmijoConfig| MpcConfig {
        armijo: Some(a),
        ..ok
    };
    assert_eq!(
        invalid_field(with(ArmijoConfig {
            max_trials: 0,
            ..arm
        })),
        "armijo.max_trials"
    );
    for c1 in [0.0, 1.0, f64::NAN] {
        assert_eq!(invalid_field(with(ArmijoConfig { c1, ..arm })), "armijo.c1");
    }
    for rho in [0.0, 1.0, -0.1, f64::NAN] {
        assert_eq!(
            invalid_field(with(ArmijoConfig { rho, ..arm })),
            "armijo.rho"
        );
    }
    assert_eq!(
        invalid_field(MpcConfig {
            u_min: Some(f64::NEG_INFINITY),
            ..ok
        }),
        "u_min"
    );
    assert_eq!(
        invalid_field(MpcConfig {
            u_max: Some(f64::NAN),
            ..ok
        }),
        "u_max"
    );
    for w in [0.0, -1.0, f64::INFINITY] {
        assert_eq!(
            invalid_field(MpcConfig {
                penalty_weight: w,
                ..ok
            }),
            "penalty_weight"
        );
    }
    assert_eq!(
        invalid_field(MpcConfig {
            active_set_passes: 0,
            ..ok
        }),
        "active_set_passes"
    );
    // Hard bounds need μ > 0 (S_F may be singular); without bounds μ = 0 stays valid.
    let hard = MpcConfig {
        u_max: Some(1.0),
        bounds: BoundTreatment::ActiveSet,
        ..ok
    };
    assert_eq!(invalid_field(MpcConfig { mu: 0.0, ..hard }), "mu");
    assert!(TerminalMpc::<4>::new(
        10,
        MpcConfig {
            mu: 0.0,
            bounds: BoundTreatment::ActiveSet,
            ..ok
        }
    )
    .is_ok());
    for (lo, hi) in [(1.0, 1.0), (2.0, -2.0)] {
        let e = TerminalMpc::<4>::new(
            10,
            MpcConfig {
                u_min: Some(lo),
                u_max: Some(hi),
                ..ok
            },
        )
        .unwrap_err();
        assert_eq!(
            e,
            MpcError::InvalidBounds {
                u_min: lo,
                u_max: hi
            }
        );
    }
    assert!(matches!(
        TerminalMpc::<4>::new(0, ok),
        Err(MpcError::InvalidConfig {
            field: "horizon",
            ..
        })
    ));
    assert!(matches!(
        TerminalMpc::<0>::new(3, ok),
        Err(MpcError::InvalidConfig { field: "n", .. })
    ));
    assert!(LtvModel::<4>::new(0).is_err());
}

#[test]
fn messages_name_the_field_and_value() {
    let e = TerminalMpc::<4>::new(
        10,
        MpcConfig {
            eta: 1.5,
            ..MpcConfig::default()
        },
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid MPC configuration: eta = 1.5 (must be finite and in (0, 1])"
    );
    let e = MpcError::LengthMismatch {
        what: "u_init",
        expected: 10,
        got: 9,
    };
    assert_eq!(e.to_string(), "u_init has length 9, expected 10");
}

fn setup() -> (LtvModel<4>, TerminalMpc<4>, Vector4<f64>, Vector4<f64>) {
    let (a, b) = two_mass(0.5, 0.01);
    (
        LtvModel::time_invariant(10, &a, &b).unwrap(),
        TerminalMpc::new(10, MpcConfig::default()).unwrap(),
        Vector4::zeros(),
        Vector4::new(0.1, 0.0, 0.0, 0.0),
    )
}

#[test]
fn wrong_lengths_are_errors_and_leave_v_untouched() {
    let (model, mut mpc, x0, x_d) = setup();
    let mut v = vec![7.0; 10];
    let e = mpc.step(&model, &x0, &[0.0; 9], &x_d, &mut v).unwrap_err();
    assert_eq!(
        e,
        MpcError::LengthMismatch {
            what: "u_init",
            expected: 10,
            got: 9
        }
    );
    let mut short = vec![0.0; 11];
    let e = mpc
        .step(&model, &x0, &[0.0; 10], &x_d, &mut short)
        .unwrap_err();
    assert_eq!(
        e,
        MpcError::LengthMismatch {
            what: "v",
            expected: 10,
            got: 11
        }
    );
    let other = LtvModel::<4>::new(12).unwrap();
    let e = mpc.step(&other, &x0, &[0.0; 10], &x_d, &mut v).unwrap_err();
    assert_eq!(
        e,
        MpcError::LengthMismatch {
            what: "model stages",
            expected: 10,
            got: 12
        }
    );
    let e = mpc
        .step_in_place(&model, &x0, &mut [0.0; 3], &x_d)
        .unwrap_err();
    assert!(matches!(e, MpcError::LengthMismatch { what: "u", .. }));
    assert_eq!(v, vec![7.0; 10]);
    assert!(mpc_core::predict_terminal(&model, &x0, &[0.0; 3]).is_err());
}

#[test]
fn non_finite_inputs_are_errors() {
    let (model, mut mpc, x0, x_d) = setup();
    let mut v = vec![0.0; 10];
    let mut u_nan = vec![0.0; 10];
    u_nan[3] = f64::NAN;
    let mut x0_inf = x0;
    x0_inf[2] = f64::INFINITY;
    let zeros = vec![0.0; 10];
    let x_d_nan = Vector4::from_element(f64::NAN);
    // (u_init, x0, x_d, the entry the error must name)
    for (u, x0, x_d, what, index) in [
        (&u_nan, &x0, &x_d, "u_init", 3),
        (&zeros, &x0_inf, &x_d, "x0", 2),
        (&zeros, &x0, &x_d_nan, "x_d", 0),
    ] {
        let e = mpc.step(&model, x0, u, x_d, &mut v).unwrap_err();
        assert_eq!(e, MpcError::NonFinite { what, index });
    }
}

#[test]
fn a_model_that_returns_nan_is_an_error() {
    for lti in [true, false] {
        let (mut model, mut mpc, x0, x_d) = setup();
        let (a, b) = two_mass(0.5, 0.01);
        let mut a_bad = a;
        a_bad[(1, 2)] = f64::NAN;
        if lti {
            model.set_all(&a_bad, &b);
        } else {
            model.set_stage(4, &a_bad, &b).unwrap();
        }
        let mut v = vec![0.0; 10];
        let e = mpc.step(
            &model,
            &Vector4::from_element(0.1),
            &[0.0; 10],
            &x_d,
            &mut v,
        );
        assert!(matches!(e, Err(MpcError::NonFinite { .. })), "{e:?}");
        let _ = x0;
    }
}

/// μ = 0 with an unreachable direction: A = I, b = e₁ gives S = diag(M, 0, 0, 0).
#[test]
fn singular_s_with_mu_zero_is_an_error_not_a_panic() {
    let model = LtvModel::<4>::time_invariant(10, &Matrix4::identity(), &Vector4::x()).unwrap();
    let mut mpc = TerminalMpc::<4>::new(
        10,
        MpcConfig {
            mu: 0.0,
            ..MpcConfig::default()
        },
    )
    .unwrap();
    let u_init = [0.5; 10];
    let mut v = vec![0.0; 10];
    let e = mpc
        .step(&model, &Vector4::zeros(), &u_init, &Vector4::x(), &mut v)
        .unwrap_err();
    assert!(
        matches!(e, MpcError::NotPositiveDefinite { pivot: 1, .. }),
        "{e:?}"
    );
    assert!(e.to_string().contains("use mu > 0"));
    // v holds the last accepted iterate: u_init.
    assert_eq!(v, u_init);
    // μ > 0 regularises it: the reachable component is solved.
    let mut reg = TerminalMpc::<4>::new(
        10,
        MpcConfig {
            mu: 1e-9,
            ..MpcConfig::default()
        },
    )
    .unwrap();
    let info = reg
        .step(&model, &Vector4::zeros(), &[0.0; 10], &Vector4::x(), &mut v)
        .unwrap();
    assert!(info.cost_after < 1e-12, "{info:?}");
    // b = 0: S = 0.
    let zero = LtvModel::<4>::time_invariant(10, &Matrix4::identity(), &Vector4::zeros()).unwrap();
    let e = mpc
        .step(&zero, &Vector4::zeros(), &[0.0; 10], &Vector4::x(), &mut v)
        .unwrap_err();
    assert!(matches!(e, MpcError::NotPositiveDefinite { pivot: 0, .. }));
}

#[test]
fn stage_index_out_of_range() {
    let mut model = LtvModel::<2>::new(5).unwrap();
    let e = model
        .set_stage(5, &Matrix2::identity(), &Vector2::x())
        .unwrap_err();
    assert_eq!(
        e,
        MpcError::StageOutOfRange {
            index: 5,
            stages: 5
        }
    );
    assert!(model.stage(5).is_none());
    assert_eq!(model.stages(), 5);
    assert_eq!(PredictionModel::stages(&model), 5);
}

#[test]
fn bound_treatment_names_parse_and_match_serde() {
    for b in BoundTreatment::ALL {
        assert_eq!(b.name().parse::<BoundTreatment>(), Ok(b));
        let json = format!("\"{}\"", b.name());
        assert_eq!(serde_json::to_string(&b).unwrap(), json);
        assert_eq!(serde_json::from_str::<BoundTreatment>(&json).unwrap(), b);
    }
    let err = "hard".parse::<BoundTreatment>().unwrap_err();
    assert!(
        err.contains("\"hard\"") && err.contains("active_set"),
        "{err}"
    );
}
