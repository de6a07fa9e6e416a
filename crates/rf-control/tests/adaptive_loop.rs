//! Online adaptation of the cage mass in the closed loop: truth plant N = 3,
//! rig noise, one-sample delay, T_1x + 10 %, the controller given the nominal
//! lab rig and not told the payload (row 3d's tuning).

use mpc_core::MpcConfig;
use rf_control::adaptation::CageMassSettings;
use rf_control::{
    simulate, simulate_adaptive, ControllerConfig, ObserverKind, PlantKind, ReferenceMethod,
    SimConfig,
};
use rf_model::{CageInertia, Params, TruthConfig};

fn controller() -> ControllerConfig {
    ControllerConfig {
        observer: ObserverKind::ModalKalman,
        cage_inertia: CageInertia::FromEnergy,
        reference: ReferenceMethod::Blended,
        horizon: 50,
        mpc: MpcConfig {
            mu: 1e-5,
            eta: 0.5,
            ..MpcConfig::default()
        },
        ..ControllerConfig::default()
    }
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
        let adapt = simulate_adaptive(
            &traj,
            &p,
            &controller(),
            &sim(plant, seed),
            Some(&CageMassSettings::default()),
        )
        .unwrap();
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
