//! Online adaptation of the cage mass in the closed loop: truth plant N = 3,
//! rig noise, one-sample delay, T_1x + 10 %, the controller given the nominal
//! lab rig and not told the payload (row 3d's tuning).

use rf_control::{simulate, AdaptationSettings, ControllerConfig, PlantKind, SimConfig};
use rf_model::{Params, TruthConfig};

/// Row 3d: the `robust` preset (M = 50, η = 0.5, μ = 1e-5, modal Kalman).
fn controller() -> ControllerConfig {
    ControllerConfig::robust()
}

fn sim(plant: Params, seed: u64) -> SimConfig {
    SimConfig {
        plant: PlantKind::Truth(TruthConfig::default()),
        plant_params: Some(plant),
        rig_noise: true,
        delay_steps: 1,
        seed,
        ..SimConfig::default()
    }
}

#[test]
#[allow(non_snake_case)]
fn adaptation_learns_the_payload_in_the_first_move_and_tracks_better_after_it() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    for (m_K, E, T_1y, seed) in [
        (2.0, 0.9, 1.2, 11),
        (1.5, 1.0, 1.0, 12),
        (0.75, 1.1, 0.8, 13),
    ] {
        let plant = p
            .with("m_K", m_K * p.m_K)
            .and_then(|q| q.with("E", E * p.E))
            .and_then(|q| q.with("T_1y", T_1y * p.T_1y))
            .and_then(|q| q.with("T_1x", 1.1 * p.T_1x))
            .unwrap();
        let base = simulate(&traj, &p, &controller(), &sim(plant, seed)).unwrap();
        let adaptive = ControllerConfig {
            adaptation: AdaptationSettings {
                enabled: true,
                ..AdaptationSettings::default()
            },
            ..controller()
        };
        let adapt = simulate(&traj, &p, &adaptive, &sim(plant, seed)).unwrap();
        let later = |r: &rf_control::SimResult| {
            r.moves[1..]
                .iter()
                .map(|m| m.max_abs_e_y)
                .fold(0.0, f64::max)
        };
        let m_final = *adapt.m_K_model.last().unwrap();
        println!(
            "m_K x {m_K}, E x {E}, T_1y x {T_1y}: model m_K {m_final:.3} (true {:.3}); \
             later moves max|e_y| {:.3} mm -> {:.3} mm; first {:.3} -> {:.3} mm",
            plant.m_K,
            1e3 * later(&base),
            1e3 * later(&adapt),
            1e3 * base.moves[0].max_abs_e_y,
            1e3 * adapt.moves[0].max_abs_e_y
        );
        // The model starts nominal; the first move is the same as without adaptation.
        assert_eq!(adapt.m_K_model[0], p.m_K);
        assert_eq!(adapt.moves[0].max_abs_e_y, base.moves[0].max_abs_e_y);
        // The estimate moves towards the plant's cage mass (it also absorbs the
        // E and T_1y mismatch: an effective m_K, not the true one).
        assert!((m_final - p.m_K).signum() == (plant.m_K - p.m_K).signum());
        // Later moves track at least as well (within the noise) as without.
        assert!(later(&adapt) <= later(&base) + 0.1e-3);
    }
}

#[test]
fn adaptive_runs_are_bit_identical() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let plant = p.with("m_K", 1.5 * p.m_K).unwrap();
    let cfg = ControllerConfig {
        adaptation: AdaptationSettings {
            enabled: true,
            ..AdaptationSettings::default()
        },
        ..controller()
    };
    let a = simulate(&traj, &p, &cfg, &sim(plant, 5)).unwrap();
    let b = simulate(&traj, &p, &cfg, &sim(plant, 5)).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.u_y), bits(&b.u_y));
    assert_eq!(bits(&a.m_K_model), bits(&b.m_K_model));
    assert!(
        a.m_K_model.iter().any(|m| *m != p.m_K),
        "the model was updated"
    );
}
