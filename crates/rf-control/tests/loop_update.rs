//! A control loop that takes in a new trajectory and parameters
//! (`LoopUpdate`) controls exactly like a loop built for them, and a
//! malformed or mismatched update changes nothing.

use rf_control::{
    ControlLoop, ControllerConfig, Input, LoopUpdate, ObserverKind, Scheduling, StateMeasurement,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Params;

/// Closed-loop commands of `ctrl` on the design plant over `traj`.
fn commands(ctrl: &mut ControlLoop, p: Params, traj: &rf_traj::Trajectory) -> Vec<(u64, u64)> {
    let mut plant = DesignPlant::new(p, traj.y[0][0], traj.x[0][0], 4).unwrap();
    (0..traj.len())
        .map(|k| {
            let m = StateMeasurement::from_plant(&plant.state());
            let c = ctrl.cycle(k, &Input::State(m)).unwrap();
            plant.step(c.v_S, c.v_K, 0.003).unwrap();
            (c.v_S.to_bits(), c.v_K.to_bits())
        })
        .collect()
}

fn first_move() -> rf_traj::Trajectory {
    rf_traj::plan_moves(
        &[[0.2, 0.5], [0.8, 1.0]],
        &rf_traj::Limits::PAPER,
        0.2,
        0.003,
    )
    .unwrap()
}

#[test]
fn an_applied_update_controls_bit_for_bit_like_a_fresh_loop() {
    for scheduling in [Scheduling::Frozen, Scheduling::Planned] {
        let cfg = ControllerConfig {
            observer: ObserverKind::State,
            scheduling,
            ..ControllerConfig::default()
        };
        let p = Params::lab_rig();
        let first = first_move();
        let next = rf_traj::plan_moves(
            &[[0.8, 1.0], [0.3, 0.6]],
            &rf_traj::Limits::PAPER,
            vec![0.0, 0.5],
            0.003,
        )
        .unwrap();
        let heavier = p.with("m_K", p.m_K + 4.0).unwrap();
        let mut ctrl = ControlLoop::new(p, cfg, &first, 0).unwrap();
        let mut u = LoopUpdate::new(&next, heavier, &cfg, 0).unwrap();
        ctrl.apply_update(&mut u).unwrap();
        ctrl.restart_controller();
        // `u` now holds what it replaced.
        assert_eq!(u.samples(), first.len());
        assert_eq!(u.params, p);
        assert_eq!(ctrl.controller().params().m_K, p.m_K + 4.0);
        let mut fresh = ControlLoop::new(heavier, cfg, &next, 0).unwrap();
        assert_eq!(
            commands(&mut ctrl, heavier, &next),
            commands(&mut fresh, heavier, &next)
        );
    }
}

#[test]
fn a_mismatched_update_is_refused_and_changes_nothing() {
    let p = Params::lab_rig();
    let traj = rf_traj::plan_moves(
        &[[0.2, 0.5], [0.8, 1.0]],
        &rf_traj::Limits::PAPER,
        0.2,
        0.003,
    )
    .unwrap();
    let kalman = ControllerConfig {
        observer: ObserverKind::Kalman,
        ..ControllerConfig::default()
    };
    let modal = ControllerConfig {
        observer: ObserverKind::KalmanModal,
        ..ControllerConfig::default()
    };
    let mut ctrl = ControlLoop::new(p, kalman, &traj, 0).unwrap();
    let heavier = p.with("m_K", p.m_K + 4.0).unwrap();
    // Prepared for the modal observer: refused by a loop with the Kalman filter.
    let mut u = LoopUpdate::new(&traj, heavier, &modal, 0).unwrap();
    assert!(ctrl.apply_update(&mut u).is_err());
    assert_eq!(ctrl.controller().params(), &p);
    assert_eq!(u.params, heavier);
    // A reference without its horizon tail.
    let mut u = LoopUpdate::new(&traj, heavier, &kalman, 0).unwrap();
    u.reference.y.truncate(u.reference.samples);
    assert!(ctrl.apply_update(&mut u).is_err());
    assert_eq!(ctrl.controller().params(), &p);
    assert_eq!(ctrl.controller().samples(), traj.len());
}
