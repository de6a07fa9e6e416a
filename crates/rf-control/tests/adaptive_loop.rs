//! Online adaptation of the cage mass in the closed loop: truth plant N = 3,
//! rig noise, one-sample delay, T_1x + 10 %, the controller given the nominal
//! lab rig and not told the payload (row 3d's tuning).

use rf_control::{
    simulate, AdaptationSettings, ControllerConfig, PayloadChange, PlantKind, SimConfig,
};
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

#[test]
#[allow(non_snake_case)]
fn a_scheduled_payload_is_the_adaptations_prior_for_the_next_moves() {
    // The plant's cage is 1.5 kg heavier than the nominal one (learned in
    // the first move); at the end of the second move it takes 4 kg of
    // payload, announced to the controller.
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let plant = p.with("m_K", p.m_K + 1.5).unwrap();
    let cfg = ControllerConfig {
        adaptation: AdaptationSettings {
            enabled: true,
            ..AdaptationSettings::default()
        },
        ..controller()
    };
    let announced = p.m_K + 4.0;
    let sim = SimConfig {
        payload: Some(PayloadChange {
            waypoint: 2,
            m_K: plant.m_K + 4.0,
            scheduled: false,
        }),
        ..sim(plant, 3)
    };
    let told = SimConfig {
        payload: Some(PayloadChange {
            m_K: announced,
            scheduled: true,
            ..sim.payload.unwrap()
        }),
        ..sim.clone()
    };
    // The plant takes plant.m_K + 4 at the waypoint; the controller is told
    // the nominal cage plus the payload.
    let r = simulate(&traj, &p, &cfg, &told).unwrap();
    let k_change =
        r.t.iter()
            .position(|t| *t >= traj.moves()[1].t_end)
            .unwrap();
    let before = r.m_K_model[k_change - 1];
    let after = r.m_K_model[k_change];
    assert!(before > p.m_K, "learned in the first move: {before}");
    // The prior: the announced m_K plus the correction learned so far.
    assert_eq!(after, announced + (before - p.m_K), "{before} -> {after}");
    // Later moves start from it and stay near the plant's new cage mass.
    let m_final = *r.m_K_model.last().unwrap();
    assert!(
        (m_final - (plant.m_K + 4.0)).abs() < (announced - (plant.m_K + 4.0)).abs(),
        "final model {m_final}, plant {}",
        plant.m_K + 4.0
    );
}
