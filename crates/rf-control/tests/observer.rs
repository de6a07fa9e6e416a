//! The observers: convergence to the true state, delay compensation,
//! allocation-free cycles.
#![allow(non_snake_case)] // the paper's symbols (v_S, v_K)

mod common;

use alloc_counter::{count_allocations, CountingAlloc};
use common::config;
use rf_control::modal_observer::ModalKalmanObserver;
use rf_control::settings::Choices;
use rf_control::{
    ControlLoop, ControllerConfig, Discretization, Input, KalmanObserver, KalmanTuning,
    Measurement, ObserverKind,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::truth::{TruthConfig, TruthPlant};
use rf_model::{CageInertia, Params};
use std::collections::VecDeque;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const TS: f64 = 0.003;

fn command(k: usize) -> (f64, f64) {
    let t = k as f64 * TS;
    (
        0.4 * (2.0 * t).sin() + 0.2 * (7.0 * t).sin(),
        0.1 * (1.3 * t).sin(),
    )
}

#[test]
fn kalman_tracks_the_present_state_through_a_delay() {
    let p = Params::lab_rig();
    for delay in [0usize, 1, 3] {
        let mut plant = DesignPlant::new(p, 0.0, 0.8, 4).unwrap();
        let cfg = config(|c| {
            (c.ts, c.discretization, c.cage_inertia) =
                (TS, Discretization::Zoh, CageInertia::AsPrinted)
        });
        let mut kf = KalmanObserver::new(p, &cfg, delay).unwrap();
        let mut line: VecDeque<Measurement> = VecDeque::new();
        let mut worst = [0.0f64; 4];
        for k in 0..2000 {
            let s = plant.state();
            line.push_back(Measurement {
                y_S: s.y_S,
                x_K: s.x_K,
                v_1_gauge: s.v_1,
                t: 0.0,
            });
            let seen = if line.len() > delay {
                line.pop_front().unwrap()
            } else {
                line[0]
            };
            let est = kf.update(&seen).unwrap();
            if k > 500 {
                for (w, e) in worst.iter_mut().zip([
                    est.y_S - s.y_S,
                    est.v_1 - s.v_1,
                    est.y_S_dot - s.y_S_dot,
                    est.v_1_dot - s.v_1_dot,
                ]) {
                    *w = w.max(e.abs());
                }
                assert!((est.x_K - s.x_K).abs() < 1e-5, "x_K at {k}");
            }
            let (v_S, v_K) = command(k);
            kf.record_input(v_S, v_K);
            plant.step(v_S, v_K, TS).unwrap();
        }
        // The observer's Euler-free ZOH model equals the plant's at frozen
        // kappa; kappa drifts slowly, so the estimate is close but not exact.
        assert!(worst[0] < 2e-5, "delay {delay}: y_S error {}", worst[0]);
        assert!(worst[1] < 2e-5, "delay {delay}: v_1 error {}", worst[1]);
        assert!(worst[2] < 2e-3, "delay {delay}: y_S_dot error {}", worst[2]);
        assert!(worst[3] < 2e-3, "delay {delay}: v_1_dot error {}", worst[3]);
    }
}

#[test]
fn modal_kalman_separates_the_first_mode_on_the_truth_plant() {
    // Free decay of a statically deflected three-function beam: the gauge
    // sees modes 2 and 3 as well; the modal observer's v_1 must follow the
    // first-mode content (its projection of the true coordinates).
    let p = Params::lab_rig();
    let mut plant = TruthPlant::new(p, TruthConfig::default(), 0.0, 0.9).unwrap();
    plant
        .set_tip_deflection(0.01, rf_model::truth::DeflectionShape::StaticTipLoad)
        .unwrap();
    let mut obs = ModalKalmanObserver::new(p, TS, KalmanTuning::default(), 0).unwrap();
    let mut max_gauge_err = 0.0f64;
    let mut max_obs_err = 0.0f64;
    for k in 0..1500 {
        let gauge = plant.gauge_deflection();
        let s = plant.state();
        let est = obs
            .update(&Measurement {
                y_S: s.y_S,
                x_K: s.x_K,
                v_1_gauge: gauge,
                t: 0.0,
            })
            .unwrap();
        if k > 300 {
            // The tip deflection of mode 1 at this height is ~q1 (it dominates);
            // compare the observer and the raw gauge against q1's oscillation.
            max_gauge_err = max_gauge_err.max((gauge - s.v_1).abs());
            max_obs_err = max_obs_err.max((est.v_1 - s.v_1).abs());
        }
        obs.record_input(0.0, 0.0);
        plant.step(0.0, 0.0, TS).unwrap();
    }
    assert!(
        max_obs_err < 0.5 * max_gauge_err,
        "observer error {max_obs_err} vs raw gauge {max_gauge_err}"
    );
}

#[test]
fn control_loop_cycles_allocate_nothing_with_every_observer() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, TS).unwrap();
    for &observer in ObserverKind::ALL {
        let cfg = config(|c| c.observer = observer);
        let mut lp = ControlLoop::new(p, cfg, &traj, 1).unwrap();
        let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).unwrap();
        let (_, n) = count_allocations(|| {
            for k in 0..1500 {
                let s = plant.state();
                let input = if observer == ObserverKind::State {
                    Input::State(rf_control::StateMeasurement::from_plant(&s))
                } else {
                    Input::Sensors(Measurement {
                        y_S: s.y_S,
                        x_K: s.x_K,
                        v_1_gauge: s.v_1,
                        t: 0.0,
                    })
                };
                let c = lp.cycle(k, &input).unwrap();
                plant.step(c.v_S, c.v_K, TS).unwrap();
            }
        });
        assert_eq!(n, 0, "{observer:?}: {n} allocations");
    }
}

#[test]
fn observer_rejects_bad_input() {
    let p = Params::lab_rig();
    let euler = config(|c| {
        (c.ts, c.discretization, c.cage_inertia) =
            (TS, Discretization::Euler, CageInertia::AsPrinted)
    });
    let e = KalmanObserver::new(p, &euler, 17).unwrap_err();
    assert!(e.to_string().contains("delay_steps"));
    let bad = KalmanTuning {
        r_v_1: 0.0,
        ..KalmanTuning::default()
    };
    assert!(KalmanObserver::new(
        p,
        &ControllerConfig {
            kalman: bad,
            ..euler
        },
        0
    )
    .is_err());
    let bad_modal = KalmanTuning {
        q_higher_modes: f64::NAN,
        ..KalmanTuning::default()
    };
    let e = ModalKalmanObserver::new(p, TS, bad_modal, 0).unwrap_err();
    assert!(e.to_string().contains("kalman.q_higher_modes"), "{e}");
    let mut kf = KalmanObserver::new(p, &euler, 0).unwrap();
    let e = kf
        .update(&Measurement {
            y_S: f64::NAN,
            x_K: 0.5,
            v_1_gauge: 0.0,
            t: 0.0,
        })
        .unwrap_err();
    assert!(e.to_string().contains("y_S"));
}

#[test]
fn reset_makes_a_restarted_loop_behave_like_a_new_one() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, TS).unwrap();
    let cfg = ControllerConfig {
        observer: ObserverKind::Kalman,
        warm_start: rf_control::WarmStart::Shift,
        ..ControllerConfig::default()
    };
    let run = |lp: &mut ControlLoop| -> Vec<f64> {
        let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).unwrap();
        (0..600)
            .map(|k| {
                let s = plant.state();
                let c = lp
                    .cycle(
                        k,
                        &Input::Sensors(Measurement {
                            y_S: s.y_S,
                            x_K: s.x_K,
                            v_1_gauge: s.v_1,
                            t: 0.0,
                        }),
                    )
                    .unwrap();
                plant.step(c.v_S, c.v_K, TS).unwrap();
                c.v_S
            })
            .collect()
    };
    let mut used = ControlLoop::new(p, cfg, &traj, 1).unwrap();
    let first = run(&mut used);
    let (_, n) = count_allocations(|| used.reset());
    assert_eq!(n, 0);
    let again = run(&mut used);
    let fresh = run(&mut ControlLoop::new(p, cfg, &traj, 1).unwrap());
    assert_eq!(again, fresh);
    assert_eq!(first, fresh);
}
