//! A control cycle allocates nothing and is deterministic.

mod common;

use alloc_counter::{count_allocations, CountingAlloc};
use common::config;
use rf_control::{
    simulate, Controller, ControllerConfig, HorizontalLaw, ReferenceMethod, Scheduling, SimConfig,
    StateMeasurement, WarmStart,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::Params;

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn closed_loop_cycles(cfg: ControllerConfig) -> (Vec<f64>, u64) {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let mut ctrl = Controller::new(p, cfg, &traj).unwrap();
    let mut plant = DesignPlant::new(p, 0.0, traj.x[0][0], 4).unwrap();
    let mut out = vec![0.0; 2 * traj.len()];
    let (_, n) = count_allocations(|| {
        for k in 0..traj.len() {
            let s = plant.state();
            let m = StateMeasurement::from_plant(&s);
            let c = ctrl.cycle(k, &m).unwrap();
            out[2 * k] = c.v_S;
            out[2 * k + 1] = c.v_K;
            plant.step(c.v_S, c.v_K, 0.003).unwrap();
        }
    });
    (out, n)
}

#[test]
fn control_cycles_allocate_nothing() {
    for cfg in [
        ControllerConfig::default(),
        config(|c| c.scheduling = Scheduling::Planned),
        config(|c| c.warm_start = WarmStart::Shift),
        config(|c| c.law = HorizontalLaw::FeedforwardOnly),
        config(|c| c.reference = ReferenceMethod::Blended),
        config(|c| (c.reference, c.scheduling) = (ReferenceMethod::Blended, Scheduling::Planned)),
        config(|c| c.law = HorizontalLaw::LqrPreview),
        config(|c| (c.law, c.reference) = (HorizontalLaw::LqrPreview, ReferenceMethod::Blended)),
        config(|c| c.law = HorizontalLaw::Flatness2Dof),
        config(|c| c.rest_horizon = 20),
        config(|c| (c.rest_horizon, c.rest_deflection) = (20, 1e-4)),
    ] {
        let (_, n) = closed_loop_cycles(cfg);
        assert_eq!(n, 0, "{cfg:?}: {n} allocations in the control loop");
    }
}

/// The QP-MPC law is the exception: Clarabel's interior-point solve
/// allocates once per call (its timers rebuild a map of sub-timers), and
/// once more on its first call; everything else of the cycle allocates
/// nothing, so the count is exactly one per cycle plus one.
#[test]
fn qp_mpc_cycles_allocate_once_each_inside_the_solver() {
    let p = Params::lab_rig();
    let cycles = rf_traj::paper_scenario(p.l, 0.003).unwrap().len() as u64;
    for scheduling in [Scheduling::Frozen, Scheduling::Planned] {
        let cfg = ControllerConfig {
            law: HorizontalLaw::QpMpc,
            scheduling,
            reference: ReferenceMethod::Blended,
            horizon: 20, // the count does not depend on it; the solves do
            ..ControllerConfig::default()
        };
        let (_, n) = closed_loop_cycles(cfg);
        assert_eq!(
            n,
            cycles + 1,
            "{scheduling:?}: {n} allocations in {cycles} cycles"
        );
    }
}

/// A controller with `cfg` on the paper scenario after a payload update to
/// m_K = 12 kg between moves, which must allocate nothing.
fn after_payload_update(cfg: ControllerConfig) -> Controller {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let mut ctrl = Controller::new(p, cfg, &traj).unwrap();
    let heavier = p.with("m_K", 12.0).unwrap();
    let (r, n) = count_allocations(|| ctrl.set_params(heavier));
    r.unwrap();
    assert_eq!(n, 0);
    assert_eq!(ctrl.params().m_K, 12.0);
    ctrl
}

#[test]
fn payload_update_between_moves_allocates_nothing() {
    let p = Params::lab_rig();
    let ctrl = after_payload_update(ControllerConfig::default());
    // An invalid parameter set cannot be built, so it cannot reach the controller.
    assert!(p.with("m_K", -1.0).is_err());
    assert_eq!(ctrl.params().m_K, 12.0);
}

#[test]
fn lqr_grid_update_between_moves_allocates_nothing() {
    after_payload_update(ControllerConfig {
        law: HorizontalLaw::LqrPreview,
        ..ControllerConfig::robust()
    });
}

#[test]
fn closed_loop_is_bit_identical_across_runs() {
    let (a, _) = closed_loop_cycles(ControllerConfig::default());
    let (b, _) = closed_loop_cycles(ControllerConfig::default());
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
    // The same holds for a noisy simulation with a fixed seed.
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let sim = SimConfig {
        sensors: rf_control::SensorConfig::RIG,
        delay_steps: 1,
        seed: 42,
        ..SimConfig::default()
    };
    let r1 = simulate(&traj, &p, &ControllerConfig::default(), &sim).unwrap();
    let r2 = simulate(&traj, &p, &ControllerConfig::default(), &sim).unwrap();
    assert!(r1
        .y_K
        .iter()
        .zip(&r2.y_K)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    assert!(r1
        .u_y
        .iter()
        .zip(&r2.u_y)
        .all(|(x, y)| x.to_bits() == y.to_bits()));
    let r3 = simulate(
        &traj,
        &p,
        &ControllerConfig::default(),
        &SimConfig { seed: 43, ..sim },
    )
    .unwrap();
    assert!(
        r1.y_K != r3.y_K,
        "a different seed must give different noise"
    );
}

#[test]
fn bad_measurements_and_configs_are_errors() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let mut ctrl = Controller::new(p, ControllerConfig::default(), &traj).unwrap();
    let m = StateMeasurement {
        x_K: 0.45,
        v_1: f64::NAN,
        ..StateMeasurement::default()
    };
    let e = ctrl.cycle(0, &m).unwrap_err();
    assert!(e.to_string().contains("v_1"), "{e}");
    let m = StateMeasurement {
        x_K: 2.5,
        ..StateMeasurement::default()
    };
    assert!(ctrl.cycle(0, &m).unwrap_err().to_string().contains("kappa"));
    for cfg in [
        ControllerConfig {
            horizon: 0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            K_R: -1.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            v_S_max: 0.0,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            ts: 0.004,
            ..ControllerConfig::default()
        },
    ] {
        assert!(Controller::new(p, cfg, &traj).is_err(), "{cfg:?}");
    }
}

/// The timed cycle of the loop (estimator + controller, as `simulate` runs
/// it) on a ZVD-shaped plan with the modal Kalman observer: no allocation,
/// and the same commands as the untimed cycle.
#[test]
fn timed_cycles_on_a_shaped_plan_allocate_nothing() {
    use rf_control::settings::ShaperKind;
    use rf_control::{ControlLoop, Input, Measurement};
    let p = Params::lab_rig();
    let cfg = ControllerConfig {
        law: HorizontalLaw::Flatness2Dof,
        shaper: ShaperKind::Zvd,
        ..ControllerConfig::robust()
    };
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let shaped = rf_control::shaping::shape_trajectory(&traj, &p, &cfg)
        .unwrap()
        .into_owned();
    let run = |timed: bool| {
        let mut ctrl = ControlLoop::new(p, cfg, &shaped, 0).unwrap();
        let mut plant = DesignPlant::new(p, 0.0, shaped.x[0][0], 4).unwrap();
        let mut out = vec![0u64; 2 * shaped.len()];
        let (_, n) = count_allocations(|| {
            for k in 0..shaped.len() {
                let s = plant.state();
                let m = Measurement {
                    y_S: s.y_S,
                    x_K: s.x_K,
                    v_1_gauge: s.v_1,
                    t: shaped.t[k],
                };
                let c = if timed {
                    ctrl.cycle_timed(k, &Input::Sensors(m)).unwrap().0
                } else {
                    ctrl.cycle(k, &Input::Sensors(m)).unwrap()
                };
                out[2 * k] = c.v_S.to_bits();
                out[2 * k + 1] = c.v_K.to_bits();
                plant.step(c.v_S, c.v_K, 0.003).unwrap();
            }
        });
        (out, n)
    };
    let (timed, n) = run(true);
    assert_eq!(n, 0, "{n} allocations in the timed loop");
    assert_eq!(timed, run(false).0);
}

/// A change of the model: (t, m_K, E, whether the plan moves).
type Change = (f64, f64, f64, bool);

/// The loop with the in-motion joint adaptation of m_K and E (cage below
/// 0.9 l) and the modal Kalman observer on the truth plant (m_K × 1.5,
/// E × 0.9) with rig noise: the commands' bits, the model's changes and
/// the allocations of all cycles.
fn adaptive_truth_cycles() -> (Vec<u64>, Vec<Change>, u64) {
    use rf_control::{AdaptationSettings, ControlLoop, Input};
    use rf_model::sensors::{SensorConfig, SensorInput, Sensors};
    use rf_model::{TruthConfig, TruthPlant};
    let p = Params::lab_rig();
    let truth = p
        .with("m_K", 1.5 * p.m_K)
        .and_then(|q| q.with("E", 0.9 * p.E))
        .unwrap();
    let cfg = ControllerConfig {
        adaptation: AdaptationSettings {
            enabled: true,
            in_motion: 2,
            stiffness: true,
            max_kappa: 0.9,
            ..AdaptationSettings::default()
        },
        ..ControllerConfig::robust()
    };
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let mut lp = ControlLoop::new(p, cfg, &traj, 1).unwrap();
    let mut plant =
        TruthPlant::new(truth, TruthConfig::default(), traj.y[0][0], traj.x[0][0]).unwrap();
    let input = |pl: &TruthPlant| SensorInput::new(&pl.state(), pl.gauge_deflection());
    let sensor_cfg = SensorConfig {
        delay_steps: 1,
        seed: 3,
        ..SensorConfig::default()
    };
    let mut sensors = Sensors::new(sensor_cfg, &input(&plant), 0.0).unwrap();
    let mut out = Vec::with_capacity(2 * traj.len());
    let mut changes = Vec::new();
    let mut model = (p.m_K, p.E);
    let mut n = 0;
    for k in 0..traj.len() {
        let m = sensors.sample(&input(&plant), traj.t[k]);
        let (c, a) = count_allocations(|| lp.cycle(k, &Input::Sensors(m)));
        n += a;
        let c = c.unwrap();
        out.push(c.v_S.to_bits());
        out.push(c.v_K.to_bits());
        let q = lp.controller().params();
        if (q.m_K, q.E) != model {
            model = (q.m_K, q.E);
            let moving = !lp.controller().reference().rests(k);
            changes.push((traj.t[k], q.m_K, q.E, moving));
        }
        plant.step(c.v_S, c.v_K, 0.003).unwrap();
    }
    (out, changes, n)
}

#[test]
fn in_motion_joint_adaptation_on_the_truth_plant_allocates_nothing_and_is_bit_identical() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, 0.003).unwrap();
    let (a, changes, n) = adaptive_truth_cycles();
    assert_eq!(
        n, 0,
        "{n} allocations in the cycles, estimates applied included"
    );
    // Per move at most `in_motion` updates before arrival, and at least one in all,
    // with both m_K and E estimated.
    let moves = traj.moves();
    let during = |i: usize| {
        let (t0, t1) = (moves[i].t_start, moves[i].t_end);
        changes.iter().filter(move |c| c.0 >= t0 && c.0 < t1)
    };
    assert!(
        (0..moves.len()).all(|i| during(i).count() <= 2),
        "{changes:?}"
    );
    let mid: Vec<_> = (0..moves.len()).flat_map(during).collect();
    assert!(!mid.is_empty(), "no update during a move: {changes:?}");
    for &&(t, m, e, moving) in &mid {
        assert!(moving, "{t}");
        assert!(m != p.m_K && e != p.E, "{changes:?}");
    }
    // Both end closer to the plant's (m_K × 1.5, E × 0.9) than the nominal ones.
    let &(_, m, e, _) = changes.last().unwrap();
    assert!((m - 1.5 * p.m_K).abs() < 0.5 * p.m_K, "{changes:?}");
    assert!((e - 0.9 * p.E).abs() < 0.1 * p.E, "{changes:?}");
    let (b, changes_b, _) = adaptive_truth_cycles();
    assert_eq!(a, b, "the commands of two runs differ");
    let bits = |c: &[Change]| {
        c.iter()
            .map(|&(t, m, e, _)| (t.to_bits(), m.to_bits(), e.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&changes), bits(&changes_b));
}
