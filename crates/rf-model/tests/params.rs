//! Parameter validation (one failing case per rule) and the TOML round trip.

use rf_model::{ModelError, Params, RawParams, PARAM_NAMES};

#[test]
fn lab_rig_is_valid() {
    Params::lab_rig().validate().unwrap();
    assert_eq!(Params::default(), Params::lab_rig());
}

#[test]
fn every_field_rejects_non_finite_values() {
    let p = Params::lab_rig();
    for name in PARAM_NAMES {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = p.with(name, bad).unwrap_err();
            match &e {
                ModelError::InvalidParameter { name: n, rule, .. } => {
                    assert_eq!(*n, name);
                    assert_eq!(*rule, "finite");
                }
                other => panic!("{name}: unexpected {other:?}"),
            }
            assert!(e.to_string().contains(name), "{e}");
        }
    }
}

#[test]
fn positive_fields_reject_zero_and_negative() {
    let p = Params::lab_rig();
    for name in [
        "m_S", "m_K", "rho", "A", "E", "I_zB", "l", "T_1y", "T_1x", "g",
    ] {
        for bad in [0.0, -1.0] {
            let e = p.with(name, bad).unwrap_err();
            assert!(
                matches!(e, ModelError::InvalidParameter { name: n, rule: "> 0", .. } if n == name),
                "{name} = {bad}: {e:?}"
            );
            assert!(e.to_string().contains(&format!("{bad}")), "{e}");
        }
    }
}

#[test]
fn non_negative_fields_accept_zero_reject_negative() {
    let p = Params::lab_rig();
    for name in ["theta_K", "m_E", "k_d"] {
        p.with(name, 0.0).unwrap();
        let e = p.with(name, -1e-9).unwrap_err();
        assert!(
            matches!(e, ModelError::InvalidParameter { name: n, rule: ">= 0", .. } if n == name),
            "{e:?}"
        );
    }
}

#[test]
fn a_beam_that_buckles_is_rejected() {
    // A heavy cage on a slender beam: K22(1) < 0 although K22(0) > 0.
    let p = Params::lab_rig();
    let e = p.with("m_K", 400.0).unwrap_err();
    assert!(matches!(e, ModelError::Buckling { kappa, k22 } if kappa == 1.0 && k22 < 0.0));
    assert!(e.to_string().contains("buckles"));
    // ... and K22(0) alone would still have been positive: the check is over all kappa.
    let p_heavy = RawParams {
        m_K: 400.0,
        ..p.raw()
    };
    assert!(rf_model::matrices::k22(&p_heavy, 0.0) > 0.0);
    // A soft beam buckles everywhere.
    assert!(matches!(p.with("E", 1e6), Err(ModelError::Buckling { .. })));
}

#[test]
fn set_leaves_value_unchanged_on_error() {
    let mut p = Params::lab_rig();
    assert!(p.set("m_K", -3.0).is_err());
    assert_eq!(p, Params::lab_rig());
    p.set("m_K", 8.0).unwrap();
    assert_eq!(p.m_K, 8.0);
    assert!(p.set("mass", 1.0).is_err());
}

#[test]
fn toml_round_trip_is_exact() {
    let p = Params::lab_rig().with("m_K", 6.123456789012345).unwrap();
    let s = p.to_toml_string();
    let q = Params::from_toml_str(&s).unwrap();
    assert_eq!(p, q);
    for name in PARAM_NAMES {
        assert!(s.contains(&format!("{name} = ")), "{s}");
    }
}

#[test]
fn toml_rejects_unknown_missing_and_invalid() {
    let good = Params::lab_rig().to_toml_string();
    let unknown = format!("{good}m_X = 1.0\n");
    let e = Params::from_toml_str(&unknown).unwrap_err();
    assert!(
        matches!(&e, ModelError::Toml(m) if m.contains("m_X")),
        "{e}"
    );

    let missing: String = good
        .lines()
        .filter(|l| !l.starts_with("k_d"))
        .collect::<Vec<_>>()
        .join("\n");
    let e = Params::from_toml_str(&missing).unwrap_err();
    assert!(
        matches!(&e, ModelError::Toml(m) if m.contains("k_d")),
        "{e}"
    );

    let wrong_type = good.replace("m_K = 6.0", "m_K = \"six\"");
    assert!(matches!(
        Params::from_toml_str(&wrong_type),
        Err(ModelError::Toml(_))
    ));

    let negative = good.replace("m_K = 6.0", "m_K = -6.0");
    assert!(matches!(
        Params::from_toml_str(&negative),
        Err(ModelError::InvalidParameter { name: "m_K", .. })
    ));
}

#[test]
fn overflowing_combinations_are_rejected() {
    // Each value is positive and finite, but 1/l^3 overflows.
    let e = Params::lab_rig().with("l", 1e-120).unwrap_err();
    assert!(matches!(e, ModelError::NonFiniteModel { .. }), "{e:?}");
    assert!(e.to_string().contains("non-finite"));
}

#[test]
fn serde_deserialisation_validates() {
    // Deserialising a `Params` directly (as a field of a larger config does)
    // goes through the same rules as `Params::new`.
    let good = Params::lab_rig().to_toml_string();
    let p: Params = toml::from_str(&good).unwrap();
    assert_eq!(p, Params::lab_rig());
    let negative = good.replace("m_K = 6.0", "m_K = -6.0");
    let e = toml::from_str::<Params>(&negative).unwrap_err().to_string();
    assert!(e.contains("m_K") && e.contains("> 0"), "{e}");
    let buckling = good.replace("E = 70000000000.0", "E = 1000000.0");
    assert_ne!(buckling, good);
    let e = toml::from_str::<Params>(&buckling).unwrap_err().to_string();
    assert!(e.contains("buckles"), "{e}");
    // Serialisation writes the plain record, which reads back exactly.
    let s = toml::to_string(&Params::lab_rig()).unwrap();
    assert_eq!(toml::from_str::<Params>(&s).unwrap(), Params::lab_rig());
}

#[test]
fn a_raw_record_becomes_params_only_if_valid() {
    let raw = Params::lab_rig().raw();
    assert_eq!(Params::try_from(raw).unwrap(), Params::lab_rig());
    let bad = RawParams { T_1y: 0.0, ..raw };
    assert!(matches!(
        Params::try_from(bad),
        Err(ModelError::InvalidParameter {
            name: "T_1y",
            rule: "> 0",
            ..
        })
    ));
    assert_eq!(RawParams::from_array(raw.to_array()), raw);
}

#[test]
fn industrial_mast_is_valid_and_has_its_documented_first_mode() {
    use rf_model::DesignModel;
    let p = Params::industrial_mast();
    assert!(p.validate().is_ok());
    let model = DesignModel::paper(p);
    // κ = 0: the cage sits at the foot and drops out of m22 and K22, leaving a
    // cantilever with its Rayleigh mass (33/140 of the beam) and the top mass m_E;
    // the stiffness is 3 E I / l³ minus the gravity terms of eq. (7).
    let m22_0 = 33.0 / 140.0 * p.rho * p.A * p.l + 6.0 * p.rho * p.I_zB / (5.0 * p.l) + p.m_E;
    let k22_0 = 3.0 * p.E * p.I_zB / p.l.powi(3)
        - 0.375 * p.rho * p.A * p.g
        - 6.0 * p.m_E * p.g / (5.0 * p.l);
    let f0 = (k22_0 / m22_0).sqrt() / (2.0 * std::f64::consts::PI);
    let (f, zeta) = model.first_mode(0.0).unwrap();
    assert!((f - f0).abs() / f0 < 1e-12, "{f} vs {f0}");
    // The figures of the doc comment: 1.14 / 1.02 / 0.88 Hz, ζ ≈ 0.8-1.1 %.
    for (kappa, expected) in [(0.0, 1.14), (0.5, 1.02), (1.0, 0.88)] {
        let (f, z) = model.first_mode(kappa).unwrap();
        assert!((f - expected).abs() < 0.005, "f1({kappa}) = {f}");
        assert!((0.008..0.0115).contains(&z), "zeta({kappa}) = {z}");
    }
    assert!((0.0108..0.0110).contains(&zeta));
    // A different machine from the lab rig: about three times slower.
    let lab = DesignModel::paper(Params::lab_rig())
        .first_mode(0.0)
        .unwrap()
        .0;
    assert!(lab / f > 3.0 && lab / f < 3.6);
}
