//! The cautious step width of the first move (`adaptation.cautious_eta`):
//! used until the adaptation accepts its first estimate, then the configured
//! η; switched without allocating; without it the loop is unchanged.

use alloc_counter::{count_allocations, CountingAlloc};
use rf_control::{
    simulate, AdaptationSettings, ControlError, ControlLoop, ControllerConfig, Input, ObserverKind,
    PlantKind, SimConfig, StateMeasurement,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::{Params, TruthConfig};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn adaptive(cautious_eta: Option<f64>) -> ControllerConfig {
    ControllerConfig {
        adaptation: AdaptationSettings {
            enabled: true,
            cautious_eta,
            ..AdaptationSettings::default()
        },
        ..ControllerConfig::robust()
    }
}

#[test]
fn the_cautious_eta_runs_until_the_first_accepted_estimate_without_allocating() {
    let p = Params::lab_rig();
    let plant_params = p.with("m_K", 1.5 * p.m_K).unwrap();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let cfg = ControllerConfig {
        observer: ObserverKind::State,
        ..adaptive(Some(0.2))
    };
    let mut lp = ControlLoop::new(p, cfg, &traj, 0).unwrap();
    let mut plant = DesignPlant::new(plant_params, 0.0, traj.x[0][0], 4).unwrap();
    // The step width each cycle ran with, and whether an estimate had been
    // accepted before it.
    let mut log = vec![(0.0, false); traj.len()];
    let (r, n) = count_allocations(|| -> Result<(), ControlError> {
        for (k, entry) in log.iter_mut().enumerate() {
            let accepted = lp.adapter().is_some_and(|a| a.counts().0 > 0);
            *entry = (lp.controller().eta(), accepted);
            let m = StateMeasurement::from_plant(&plant.state());
            let c = lp.cycle(k, &Input::State(m))?;
            plant
                .step(c.v_S, c.v_K, 0.003)
                .map_err(ControlError::Model)?;
        }
        Ok(())
    });
    r.unwrap();
    assert_eq!(n, 0, "{n} allocations in the loop");
    let first = log
        .iter()
        .position(|(_, a)| *a)
        .expect("an estimate was accepted");
    assert!(first > 0);
    assert!(log[..first].iter().all(|(eta, _)| *eta == 0.2));
    assert!(log[first..].iter().all(|(eta, _)| *eta == cfg.eta));
    assert_eq!(lp.controller().config().eta, cfg.eta);
    // The first acceptance closes the first move's window.
    let t_first = traj.t[first];
    let m0 = traj.moves()[0];
    assert!(t_first > m0.t_end && t_first <= m0.t_end + 0.5 + 0.01);
}

#[test]
fn without_a_cautious_eta_the_run_is_unchanged_bit_for_bit() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let sim = SimConfig {
        plant: PlantKind::Truth(TruthConfig::default()),
        plant_params: Some(p.with("m_K", 2.0 * p.m_K).unwrap()),
        rig_noise: true,
        delay_steps: 1,
        seed: 7,
        ..SimConfig::default()
    };
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let off = simulate(&traj, &p, &adaptive(None), &sim).unwrap();
    let same = simulate(&traj, &p, &adaptive(Some(adaptive(None).eta)), &sim).unwrap();
    assert_eq!(bits(&off.u_y), bits(&same.u_y));
    assert_eq!(bits(&off.m_K_model), bits(&same.m_K_model));
    let cautious = simulate(&traj, &p, &adaptive(Some(0.2)), &sim).unwrap();
    assert_ne!(bits(&off.u_y), bits(&cautious.u_y));
}

#[test]
fn a_cautious_eta_outside_0_1_is_an_error_naming_the_field() {
    for bad in [0.0, -0.1, 1.5, f64::NAN] {
        let e = adaptive(Some(bad)).validate().unwrap_err().to_string();
        assert!(e.contains("adaptation.cautious_eta"), "{e}");
    }
    assert!(adaptive(Some(1.0)).validate().is_ok());
}
