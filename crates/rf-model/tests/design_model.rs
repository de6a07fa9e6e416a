//! `DesignModel` with the energy-consistent cage term against independent
//! references: a hand formula of eq. (5) and the truth plant with N = 1.

use rf_model::{CageInertia, DesignModel, Params, TruthConfig, TruthPlant};

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-300)
}

const KAPPAS: [f64; 7] = [0.0, 0.1, 0.3, 0.5, 0.7, 0.9, 1.0];

#[test]
fn m22_at_half_height_by_hand() {
    // κ = 0.5: κ² = 1/4, κ⁴ = 1/16, (3 − κ)² = 25/4, 1 − κ + κ²/4 = 9/16.
    let p = Params::lab_rig();
    let beam = 33.0 / 140.0 * p.rho * p.A * p.l + 6.0 * p.rho * p.I_zB / (5.0 * p.l);
    let rot = 9.0 * p.theta_K * 0.25 / (p.l * p.l) * (9.0 / 16.0);
    let printed = beam + 0.25 * p.m_K * 0.25 * 6.25 + rot + p.m_E;
    let energy = beam + 0.25 * p.m_K * 0.0625 * 6.25 + rot + p.m_E;
    let paper = DesignModel::paper(p);
    let model = DesignModel::new(p, CageInertia::FromEnergy);
    assert!(rel(paper.m22(0.5).unwrap(), printed) < 1e-14);
    assert!(rel(model.m22(0.5).unwrap(), energy) < 1e-14);
    // First mode sqrt(K22/m22)/2π with K22 of eq. (7) at κ = 0.5 by hand.
    let k22 = 3.0 * p.E * p.I_zB / p.l.powi(3)
        - 0.375 * p.rho * p.A * p.g
        - 3.0 * p.m_K * p.g * 0.125 / p.l * (1.0 + 0.15 * 0.25 - 0.375)
        - 6.0 * p.m_E * p.g / (5.0 * p.l);
    let (f, _) = model.first_mode(0.5).unwrap();
    assert!(rel(f, (k22 / energy).sqrt() / (2.0 * std::f64::consts::PI)) < 1e-14);
    // The figures of the `CageInertia` docs: 2.98 Hz printed, 3.54 Hz from the energy.
    assert!((paper.first_mode(0.5).unwrap().0 - 2.98).abs() < 0.005);
    assert!((f - 3.54).abs() < 0.005);
}

#[test]
fn energy_model_equals_the_truth_plant_with_one_ritz_function() {
    for p in [
        Params::lab_rig(),
        Params::lab_rig().with("theta_K", 0.3).unwrap(),
    ] {
        let cfg = TruthConfig {
            modes: 1,
            ..TruthConfig::default()
        };
        let tp = TruthPlant::new(p, cfg, 0.0, 0.0).unwrap();
        let model = DesignModel::new(p, CageInertia::FromEnergy);
        for kappa in KAPPAS {
            let bm = tp.matrices(kappa).unwrap();
            let (m, d, k) = model.mass_damping_stiffness(kappa).unwrap();
            assert!(rel(bm.m_yy, m[(0, 0)]) < 1e-12, "M11 at {kappa}");
            assert!(rel(bm.m_qy[0], m[(0, 1)]) < 1e-12, "M12 at {kappa}");
            assert!(rel(bm.m_qq[(0, 0)], m[(1, 1)]) < 1e-12, "m22 at {kappa}");
            assert!(rel(bm.d[(0, 0)], d[(1, 1)]) < 1e-12, "D22 at {kappa}");
            assert!(rel(bm.k[(0, 0)], k[(1, 1)]) < 1e-12, "K22 at {kappa}");
            let (f, _) = model.first_mode(kappa).unwrap();
            assert!(
                rel(tp.frequencies(kappa).unwrap()[0], f) < 1e-12,
                "first mode at {kappa}"
            );
        }
    }
}

#[test]
fn the_two_cage_terms_agree_only_at_the_beam_ends() {
    let p = Params::lab_rig();
    let (paper, energy) = (
        DesignModel::paper(p),
        DesignModel::new(p, CageInertia::FromEnergy),
    );
    assert_eq!(paper, DesignModel::new(p, CageInertia::AsPrinted));
    assert_eq!(energy.cage_inertia(), CageInertia::FromEnergy);
    assert_eq!(energy.params(), &p);
    for kappa in [0.0, 1.0] {
        assert_eq!(
            paper.state_space(kappa).unwrap(),
            energy.state_space(kappa).unwrap()
        );
    }
    for kappa in [0.3, 0.5, 0.9] {
        assert!(energy.m22(kappa).unwrap() < paper.m22(kappa).unwrap());
        assert!(energy.first_mode(kappa).unwrap().0 > paper.first_mode(kappa).unwrap().0);
    }
    assert!(energy.state_space(1.5).is_err());
    assert!(energy.desired_state_map(f64::NAN).is_err());
}

#[test]
fn cage_inertia_names_round_trip() {
    for c in [CageInertia::AsPrinted, CageInertia::FromEnergy] {
        assert_eq!(CageInertia::from_name(c.name()), Some(c));
    }
    assert_eq!(CageInertia::NAMES, ["paper", "energy"]);
    assert_eq!(CageInertia::from_name("Energy"), None);
}
