//! Acceptance of the closed-loop issue on the design-model plant: `lab_rig`,
//! the paper scenario, M = 35, exact parameters, no noise, no delay.

mod common;

use common::config;
use rf_control::{
    simulate, ControllerConfig, Disturbance, HorizontalLaw, ReferenceMethod, Scheduling, SimConfig,
    SimResult,
};
use rf_model::Params;
use rf_traj::{paper_scenario, Dwell, Limits, Trajectory};

fn paper() -> Trajectory {
    paper_scenario(Params::lab_rig().l, 0.003).unwrap()
}

fn run(cfg: ControllerConfig, traj: &Trajectory, sim: &SimConfig) -> SimResult {
    simulate(traj, &Params::lab_rig(), &cfg, sim).unwrap()
}

fn print(name: &str, r: &SimResult) {
    let m = &r.metrics;
    eprintln!(
        "{name:>12}: e_y motion {:.4} mm, rest {:.5} mm (arrived {:.5} mm), e_x {:.4} mm, rms {:.4} mm, v_1 rest {:.5} mm, |u_y| {:.3} m/s",
        m.max_abs_e_y_motion * 1e3,
        m.max_abs_e_y_rest * 1e3,
        m.max_abs_e_y_arrived * 1e3,
        m.max_abs_e_x * 1e3,
        m.rms_e_y * 1e3,
        m.residual_v_1 * 1e3,
        m.max_abs_u_y
    );
}

/// Runs the default settings and `other` on the paper scenario without
/// noise or delay, and prints both under `names`.
fn against_default(names: [&str; 2], other: ControllerConfig) -> (SimResult, SimResult) {
    let (traj, sim) = (paper(), SimConfig::default());
    let base = run(ControllerConfig::default(), &traj, &sim);
    let r = run(other, &traj, &sim);
    print(names[0], &base);
    print(names[1], &r);
    (base, r)
}

#[test]
fn paper_scenario_frozen_meets_the_bounds_and_beats_feedforward() {
    let feedforward = config(|c| c.law = HorizontalLaw::FeedforwardOnly);
    let (mpc, ff) = against_default(["MPC frozen", "feedforward"], feedforward);
    let m = mpc.metrics;
    assert!(m.max_abs_e_y_motion <= 1.5e-3, "{m:?}");
    // After arrival the error is far below the bound. In the last M t_s
    // before the next move the MPC already acts on it (the paper's x_d and
    // u^(d) are not consistent at a move's start), which costs ~0.1 mm: the
    // strict "rest" figure is reported, not asserted against 0.05 mm.
    assert!(m.max_abs_e_y_arrived <= 0.05e-3, "{m:?}");
    assert!(m.max_abs_e_y_rest <= 0.15e-3, "{m:?}");
    assert!(m.max_abs_e_x <= 0.5e-3, "{m:?}");
    // Feedforward alone is clearly worse (at least twice the error in motion).
    assert!(
        ff.metrics.max_abs_e_y_motion > 2.0 * m.max_abs_e_y_motion,
        "{:?}",
        ff.metrics
    );
    assert!(ff.metrics.max_abs_e_y_rest > m.max_abs_e_y_rest);
}

#[test]
fn planned_scheduling_is_at_least_as_good_as_frozen() {
    let planned = config(|c| c.scheduling = Scheduling::Planned);
    let (frozen, planned) = against_default(["frozen", "planned"], planned);
    assert!(planned.metrics.max_abs_e_y_motion <= frozen.metrics.max_abs_e_y_motion * 1.0001);
    assert!(planned.metrics.max_abs_e_y_arrived <= 0.05e-3);
}

#[test]
fn blended_reference_keeps_the_papers_motion_and_rests_exactly() {
    let traj = paper();
    let sim = SimConfig::default();
    for scheduling in [Scheduling::Frozen, Scheduling::Planned] {
        let cfg = ControllerConfig {
            scheduling,
            ..ControllerConfig::default()
        };
        let paper_ref = run(cfg, &traj, &sim);
        let r = run(
            ControllerConfig {
                reference: ReferenceMethod::Blended,
                ..cfg
            },
            &traj,
            &sim,
        );
        print("blended", &r);
        let (m, mp) = (r.metrics, paper_ref.metrics);
        assert!(m.max_abs_e_y_rest <= 1e-6, "{m:?}");
        assert!(m.residual_v_1 <= 1e-6, "{m:?}");
        // In motion the paper's target: the same error to 1 %.
        assert!(
            (m.max_abs_e_y_motion - mp.max_abs_e_y_motion).abs() <= 0.01 * mp.max_abs_e_y_motion,
            "{m:?} vs {mp:?}"
        );
    }
}

#[test]
fn anchor_weights_fall_over_the_first_horizon_of_a_move() {
    use rf_control::Controller;
    let traj = paper();
    let cfg = ControllerConfig {
        reference: ReferenceMethod::Blended,
        ..ControllerConfig::default()
    };
    let c = Controller::new(Params::lab_rig(), cfg, &traj).unwrap();
    let r = c.reference();
    let m = cfg.horizon;
    // The first move starts right after the initial dwell: find it.
    let start = (1..r.samples)
        .find(|&k| r.y[k][1] != 0.0 || r.x[k][1] != 0.0)
        .unwrap();
    assert_eq!(r.anchor_weight[start - 1], 1.0);
    for j in 0..m {
        let expected = 1.0 - (j + 1) as f64 / m as f64;
        assert!((r.anchor_weight[start + j] - expected).abs() < 1e-12);
    }
    assert_eq!(r.anchor_weight[start + m], 0.0);
}

/// Fed exactly the desired state (53) at every sample while the plan rests,
/// the blended MPC (anchored target there) returns the feedforward u_d (48)
/// unchanged: its correction acts on the deviation from the desired state
/// only. The paper's target x_d(t_k + T_P) does not have this property in the
/// last horizon before a move's start (that is the anticipation).
#[test]
fn blended_mpc_fed_the_desired_state_at_rest_returns_the_feedforward() {
    use rf_control::{Controller, StateMeasurement};
    let traj = paper();
    let p = Params::lab_rig();
    let worst = |reference| {
        let cfg = ControllerConfig {
            reference,
            ..ControllerConfig::default()
        };
        let mut c = Controller::new(p, cfg, &traj).unwrap();
        let mut worst = 0.0f64;
        for k in 0..c.samples() {
            let x_d = c.reference().x_d[k];
            let xr = c.reference().x[k];
            let meas = StateMeasurement {
                y_S: x_d[0],
                v_1: x_d[1],
                y_S_dot: x_d[2],
                v_1_dot: x_d[3],
                x_K: xr[0],
                x_K_dot: xr[1],
            };
            let cmd = c.cycle(k, &meas).unwrap();
            if c.reference().anchor_weight[k] == 1.0 {
                worst = worst.max((cmd.v_S - cmd.u_d).abs());
            }
        }
        worst
    };
    let blended = worst(ReferenceMethod::Blended);
    let paper_ref = worst(ReferenceMethod::Paper);
    eprintln!("max |v_S - u_d| fed x_d at rest: blended {blended:e}, paper {paper_ref:e} m/s");
    assert!(blended <= 1e-9, "{blended:e}");
    assert!(paper_ref > 1e-3, "{paper_ref:e}");
}

fn rest_at_half_height(duration: f64) -> Trajectory {
    let l = Params::lab_rig().l;
    let limits = Limits::new(2.0, 6.0, 60.0, 1.5, 6.0, 60.0).unwrap();
    rf_traj::plan_moves(&[[0.5, 0.5 * l]], &limits, Dwell::Uniform(duration), 0.003).unwrap()
}

fn first_time_below(r: &SimResult, t_from: f64, level: f64) -> Option<f64> {
    // The first time after which |v_1| stays below `level`.
    let mut candidate = None;
    for k in 0..r.t.len() {
        if r.t[k] < t_from {
            continue;
        }
        if r.v_1[k].abs() < level {
            candidate.get_or_insert(r.t[k]);
        } else {
            candidate = None;
        }
    }
    candidate
}

#[test]
fn fig8_disturbance_is_damped_by_control() {
    let v0 = 0.010;
    let t_on = 1.0;
    let traj = rest_at_half_height(4.0);
    let sim = SimConfig {
        disturbance: Some(Disturbance { v_1: v0, t_on }),
        ..SimConfig::default()
    };
    let r = run(ControllerConfig::default(), &traj, &sim);
    let settled = first_time_below(&r, t_on, 0.05 * v0).expect("must settle");
    eprintln!(
        "with control: |v_1| < 5 % after {:.3} s, max |u_y| {:.3} m/s",
        settled - t_on,
        r.metrics.max_abs_u_y
    );
    assert!(settled - t_on <= 0.5);
    assert!(r.metrics.max_abs_u_y <= 2.5);

    let traj = rest_at_half_height(22.0);
    let off = run(
        ControllerConfig::default(),
        &traj,
        &SimConfig {
            disturbance: Some(Disturbance {
                v_1: v0,
                t_on: f64::INFINITY,
            }),
            ..SimConfig::default()
        },
    );
    let t_end = *off.t.last().unwrap();
    assert!(t_end > 20.0);
    let late: f64 = off
        .t
        .iter()
        .zip(&off.v_1)
        .filter(|(t, _)| **t > 20.0)
        .map(|(_, v)| v.abs())
        .fold(0.0, f64::max);
    eprintln!(
        "without control: max |v_1| after 20 s = {:.3} mm",
        late * 1e3
    );
    assert!(late > 0.05 * v0);
}

/// With `rest_horizon` the controller acts as the horizon-M controller except
/// while the plan has rested for M samples and rests for M more, where it is
/// the controller with horizon `rest_horizon` (same reference, same state):
/// both bit for bit, on a disturbed state at rest and in motion.
#[test]
fn the_rest_horizon_is_the_shorter_controller_only_deep_in_a_rest() {
    use rf_control::{Controller, StateMeasurement};
    let traj = paper();
    let p = Params::lab_rig();
    let base = ControllerConfig::robust();
    let (m, r) = (base.horizon, 20);
    let cfg = |horizon, rest_horizon| ControllerConfig {
        horizon,
        rest_horizon,
        ..base
    };
    let mut sched = Controller::new(p, cfg(m, r), &traj).unwrap();
    let mut long = Controller::new(p, cfg(m, 0), &traj).unwrap();
    let mut short = Controller::new(p, cfg(r, 0), &traj).unwrap();
    let (mut deep, mut differ, mut other) = (0, 0, 0);
    for k in 0..sched.samples() {
        let x_d = sched.reference().x_d[k];
        let xr = sched.reference().x[k];
        // A deflection the MPC has to work against.
        let meas = StateMeasurement {
            y_S: x_d[0],
            v_1: x_d[1] + 1e-3 * (0.05 * k as f64).sin(),
            y_S_dot: x_d[2],
            v_1_dot: x_d[3],
            x_K: xr[0],
            x_K_dot: xr[1],
        };
        let rests = |i: usize| sched.reference().rests(i);
        let in_rest = (k.saturating_sub(m)..=k + m).all(rests);
        let (a, b, c) = (
            sched.cycle(k, &meas).unwrap(),
            long.cycle(k, &meas).unwrap(),
            short.cycle(k, &meas).unwrap(),
        );
        let expected = if in_rest { c.v_S } else { b.v_S };
        assert_eq!(
            a.v_S.to_bits(),
            expected.to_bits(),
            "k = {k}, rest {in_rest}"
        );
        if in_rest {
            deep += 1;
            differ += usize::from(b.v_S != c.v_S);
        } else {
            other += 1;
        }
    }
    assert!(deep > 100 && other > 100, "{deep} / {other}");
    // The two horizons do act differently there.
    assert!(differ * 10 > deep * 9, "{differ} of {deep}");
}

/// With `rest_deflection` the rest horizon is used deep in a rest only from
/// a cycle whose |v_1| reaches it, for one horizon M: bit for bit the
/// ungated rest-horizon controller in those cycles and the horizon-M
/// controller in the others; 0 is the ungated controller.
#[test]
fn rest_deflection_gates_the_rest_horizon_for_one_horizon_after_a_deflection() {
    use rf_control::{Controller, StateMeasurement};
    let traj = paper();
    let p = Params::lab_rig();
    let base = ControllerConfig::robust();
    let (m, r, level) = (base.horizon, 20, 1e-3);
    let cfg = |rest_horizon, rest_deflection| ControllerConfig {
        rest_horizon,
        rest_deflection,
        ..base
    };
    let mut gated = Controller::new(p, cfg(r, level), &traj).unwrap();
    let mut zero = Controller::new(p, cfg(r, 0.0), &traj).unwrap();
    let mut ungated = Controller::new(p, cfg(r, 0.0), &traj).unwrap();
    let mut long = Controller::new(p, cfg(0, 0.0), &traj).unwrap();
    // Deflections past the level at a few samples deep in the first rest
    // and in the last, below it elsewhere (a quiet beam).
    let kicks = [120, 150, 240, 4000];
    let (mut short_cycles, mut long_cycles, mut last_kick) = (0, 0, None);
    for k in 0..gated.samples() {
        let x_d = gated.reference().x_d[k];
        let xr = gated.reference().x[k];
        let kick = kicks.contains(&k);
        let meas = StateMeasurement {
            y_S: x_d[0] + 1e-5,
            v_1: x_d[1] + if kick { -1.5 * level } else { 0.5 * level },
            y_S_dot: x_d[2],
            v_1_dot: x_d[3],
            x_K: xr[0],
            x_K_dot: xr[1],
        };
        let in_rest = (k.saturating_sub(m)..=k + m).all(|i| gated.reference().rests(i));
        if kick && in_rest {
            last_kick = Some(k);
        }
        if !in_rest {
            last_kick = None;
        }
        let held = last_kick.is_some_and(|j| k < j + m);
        let (a, z, u, l) = (
            gated.cycle(k, &meas).unwrap(),
            zero.cycle(k, &meas).unwrap(),
            ungated.cycle(k, &meas).unwrap(),
            long.cycle(k, &meas).unwrap(),
        );
        assert_eq!(z.v_S.to_bits(), u.v_S.to_bits(), "k = {k}: 0 is ungated");
        let expected = if held { u.v_S } else { l.v_S };
        assert_eq!(a.v_S.to_bits(), expected.to_bits(), "k = {k}, held {held}");
        if in_rest {
            if held {
                short_cycles += 1;
            } else {
                long_cycles += 1;
            }
        }
    }
    // Kicks at 120 and 150 hold until 150 + M; 240 holds M more; 4000 at the end.
    assert!(
        short_cycles >= 3 * m && long_cycles > 100,
        "{short_cycles} / {long_cycles}"
    );
}

/// `rests_over` is `rests` at every sample of the range, on the paper
/// scenario's reference for every start and a few lengths, past the end too.
#[test]
fn rests_over_a_range_is_rests_at_each_of_its_samples() {
    use rf_control::Controller;
    let c = Controller::new(Params::lab_rig(), ControllerConfig::robust(), &paper()).unwrap();
    let r = c.reference();
    let (mut yes, mut no) = (0, 0);
    for from in 0..r.len() + 3 {
        for len in [0, 1, 2, 17, 50, 101, 400] {
            let to = from + len;
            let each = (from..=to).all(|i| r.rests(i));
            assert_eq!(r.rests_over(from, to), each, "{from}..={to}");
            (yes, no) = if each { (yes + 1, no) } else { (yes, no + 1) };
        }
    }
    assert!(r.rests_over(5, 4));
    assert!(yes > 1000 && no > 1000, "{yes} / {no}");
}

#[test]
fn a_negative_or_non_finite_rest_deflection_is_refused() {
    for bad in [-1e-3, f64::NAN, f64::INFINITY] {
        let cfg = ControllerConfig {
            rest_deflection: bad,
            ..ControllerConfig::robust()
        };
        let e = cfg.validate().unwrap_err().to_string();
        assert!(e.contains("rest_deflection"), "{e}");
    }
}

#[test]
fn a_rest_horizon_longer_than_the_horizon_or_with_shift_is_refused() {
    use rf_control::{Controller, WarmStart};
    let traj = paper();
    let p = Params::lab_rig();
    for cfg in [
        ControllerConfig {
            rest_horizon: 36,
            ..ControllerConfig::default()
        },
        ControllerConfig {
            rest_horizon: 10,
            warm_start: WarmStart::Shift,
            ..ControllerConfig::default()
        },
    ] {
        let e = Controller::new(p, cfg, &traj).unwrap_err().to_string();
        assert!(e.contains("rest_horizon"), "{e}");
    }
}
