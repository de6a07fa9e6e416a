//! `SimIo` is the whole plant side of `simulate` (payload change, sensor
//! chain, delay, sample and hold): a loop of `SimIo::read` →
//! `ControlLoop::cycle` → `SimIo::write`, as the daemon's sim backend runs
//! it, reproduces `simulate` bit for bit.
#![allow(non_snake_case)]

use rf_control::{
    simulate, ControlLoop, ControllerConfig, Disturbance, ObserverKind, PayloadChange,
    PayloadSchedule, PlantKind, SensorConfig, SimConfig, SimIo, SimModel,
};
use rf_model::truth::TruthConfig;
use rf_model::Params;
use rf_traj::paper_scenario;

fn by_hand_equals_simulate(cfg: ControllerConfig, sim: SimConfig) -> usize {
    let params = Params::lab_rig();
    let traj = paper_scenario(params.l, cfg.ts).unwrap();
    let r = simulate(&traj, &params, &cfg, &sim).unwrap();

    let mut plant = SimModel::new(&params, &sim, traj.y[0][0], traj.x[0][0]).unwrap();
    let payload = PayloadSchedule::new(&params, &sim, &traj).unwrap();
    let mut io = SimIo::new(
        &plant,
        SimModel::gauge,
        cfg.observer,
        &sim,
        traj.t[0],
        cfg.ts,
    )
    .unwrap()
    .with_payload(payload);
    assert_eq!(io.full_state(), cfg.observer == ObserverKind::State);
    let mut ctrl = ControlLoop::new(params, cfg, &traj, sim.delay_steps).unwrap();
    let t_on = sim.disturbance.map_or(f64::NEG_INFINITY, |d| d.t_on);
    let mut rescheduled = 0;
    for k in 0..traj.len() {
        let t = traj.t[k];
        let s = io.read(&mut plant, t).unwrap();
        if let Some(p) = s.rescheduled {
            ctrl.set_params(p).unwrap();
            rescheduled += 1;
        }
        let (v_S, v_K) = if t >= t_on {
            let c = ctrl.cycle(k, &s.input).unwrap();
            (c.v_S, c.v_K)
        } else {
            (0.0, 0.0)
        };
        for (name, a, b) in [
            ("y_K", s.truth.y_K, r.y_K[k]),
            ("v_1", s.truth.v_1, r.v_1[k]),
            ("x_K", s.truth.x_K, r.x_K[k]),
            ("v_S", v_S, r.u_y[k]),
            ("v_K", v_K, r.u_x[k]),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "{name} at k = {k}: {a} vs {b}");
        }
        io.write(&mut plant, v_S, v_K).unwrap();
    }
    rescheduled
}

#[test]
fn truth_plant_rig_sensors_modal_kalman_and_a_scheduled_payload() {
    let cfg = ControllerConfig {
        observer: ObserverKind::KalmanModal,
        horizon: 36,
        ..ControllerConfig::default()
    };
    let sim = SimConfig {
        plant: PlantKind::Truth(TruthConfig::default()),
        rig_noise: true,
        delay_steps: 1,
        seed: 3,
        payload: Some(PayloadChange {
            waypoint: 1,
            m_K: Params::lab_rig().m_K * 1.5,
            scheduled: true,
        }),
        ..SimConfig::default()
    };
    assert_eq!(by_hand_equals_simulate(cfg, sim), 1);
}

#[test]
fn design_plant_noisy_full_state_delay_and_disturbance() {
    let sim = SimConfig {
        sensors: SensorConfig::RIG,
        delay_steps: 2,
        seed: 11,
        disturbance: Some(Disturbance {
            v_1: 5e-3,
            t_on: 0.3,
        }),
        ..SimConfig::default()
    };
    assert_eq!(by_hand_equals_simulate(ControllerConfig::default(), sim), 0);
}
