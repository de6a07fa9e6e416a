//! The drive-lag estimator: the exact lags recovered from the commands and
//! the rig's noisy, delayed position measurements on the design plant and
//! on the truth plant; its checks and fallbacks; in the control loop,
//! allocation-free and deterministic.
#![allow(non_snake_case)] // the paper's symbols (T_1y, v_S)

use alloc_counter::{count_allocations, CountingAlloc};
use rf_control::drive_lag::{DriveLagAdapter, DriveLagSettings, LagEstimator};
use rf_control::{
    simulate, ControlError, ControlLoop, ControllerConfig, Input, PlantKind, SimConfig,
};
use rf_model::plant::{DesignPlant, Plant};
use rf_model::sensors::{SensorConfig, SensorInput, Sensors};
use rf_model::truth::{Drive, TruthPlant};
use rf_model::{Params, TruthConfig};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

const TS: f64 = 0.003;

/// Velocity commands of rest-to-rest moves at sample k: trapezoids of the
/// carriage (±1.5 m/s, 3 m/s²) and the cage (±0.6 m/s, 2 m/s², up and
/// down within the beam), 0.3 s of rest between moves.
fn command(k: usize) -> (f64, f64) {
    let trapezoid = |t: f64, v: f64, a: f64, cruise: f64| {
        let ramp = v / a;
        if t < ramp {
            a * t
        } else if t < ramp + cruise {
            v
        } else if t < 2.0 * ramp + cruise {
            v - a * (t - ramp - cruise)
        } else {
            0.0
        }
    };
    let t = k as f64 * TS;
    let period = 2.0;
    let i = (t / period).floor() as i64;
    let tau = t - i as f64 * period - 0.3;
    if tau < 0.0 {
        return (0.0, 0.0);
    }
    let sign = if i % 2 == 0 { 1.0 } else { -1.0 };
    (
        sign * trapezoid(tau, 1.5, 3.0, 0.6),
        sign * trapezoid(tau, 0.6, 2.0, 0.5),
    )
}

/// Runs `plant` with [`command`] for `seconds`, measured by the rig's
/// sensors (noise, quantisation, `delay` samples); feeds `y` and `x` the
/// carriage position and cage height, each estimator told `told_delay`.
fn run<P: Plant>(
    plant: &mut P,
    gauge: fn(&P) -> f64,
    seconds: f64,
    seed: u64,
    delay: usize,
    y: &mut LagEstimator,
    x: &mut LagEstimator,
) {
    let cfg = SensorConfig {
        delay_steps: delay,
        seed,
        ..SensorConfig::default()
    };
    let input = |p: &P| SensorInput::new(&p.state(), gauge(p));
    let mut sensors = Sensors::new(cfg, &input(plant), 0.0).unwrap();
    for k in 0..(seconds / TS) as usize {
        let m = sensors.sample(&input(plant), k as f64 * TS);
        y.measure(m.y_S);
        x.measure(m.x_K);
        let (v_S, v_K) = command(k);
        y.record(v_S);
        x.record(v_K);
        plant.step(v_S, v_K, TS).unwrap();
    }
}

fn estimators(nominal: &Params, delay: usize) -> (LagEstimator, LagEstimator) {
    let s = DriveLagSettings {
        enabled: true,
        ..DriveLagSettings::default()
    };
    (
        LagEstimator::new(nominal.T_1y, TS, delay, s).unwrap(),
        LagEstimator::new(nominal.T_1x, TS, delay, s).unwrap(),
    )
}

/// The lab rig with T_1y × `fy` and T_1x × `fx`.
fn with_lags(fy: f64, fx: f64) -> Params {
    let p = Params::lab_rig();
    p.with("T_1y", fy * p.T_1y)
        .and_then(|q| q.with("T_1x", fx * q.T_1x))
        .unwrap()
}

#[test]
fn the_design_plant_lags_are_recovered_to_a_tenth_of_a_percent_with_rig_noise() {
    let nominal = Params::lab_rig();
    for (fy, fx, seed) in [(1.2, 0.9, 1), (0.8, 1.1, 2), (1.0, 1.0, 3)] {
        let truth = with_lags(fy, fx);
        let mut plant = DesignPlant::new(truth, 0.0, 0.2, 4).unwrap();
        let (mut y, mut x) = estimators(&nominal, 1);
        run(&mut plant, |p| p.state().v_1, 8.0, seed, 1, &mut y, &mut x);
        let (ey, ex) = (y.estimate(), x.estimate());
        let rel = |e: f64, t: f64| (e - t).abs() / t;
        println!(
            "design plant: T_1y {:.5} s (true {:.5}, {:+.3} %, s.e. {:.1e}), T_1x {:.5} s \
             (true {:.5}, {:+.3} %)",
            ey.T_1,
            truth.T_1y,
            100.0 * (ey.T_1 / truth.T_1y - 1.0),
            ey.std_error,
            ex.T_1,
            truth.T_1x,
            100.0 * (ex.T_1 / truth.T_1x - 1.0)
        );
        assert!(ey.valid && ex.valid, "{ey:?} {ex:?}");
        assert!(rel(ey.T_1, truth.T_1y) < 1e-3, "{ey:?}");
        assert!(rel(ex.T_1, truth.T_1x) < 1e-3, "{ex:?}");
        // The standard error is honest: the error is within a few of it
        // (or within the trapezoid rule's O(t_s²) share).
        assert!((ey.T_1 - truth.T_1y).abs() < 5.0 * ey.std_error + 1e-4 * truth.T_1y);
    }
}

#[test]
fn the_truth_plant_lags_are_recovered_too() {
    // The truth plant's carriage follows the same first-order lag (9): the
    // beam's reaction does not reach y_S through a velocity-controlled
    // drive, so the estimate is as unbiased as on the design plant.
    let nominal = Params::lab_rig();
    for (fy, fx, seed) in [(1.2, 1.1, 4), (0.8, 0.9, 5)] {
        let truth = with_lags(fy, fx).with("m_K", 12.0).unwrap();
        let mut plant = TruthPlant::new(truth, TruthConfig::default(), 0.0, 0.2).unwrap();
        let (mut y, mut x) = estimators(&nominal, 1);
        run(
            &mut plant,
            TruthPlant::gauge_deflection,
            8.0,
            seed,
            1,
            &mut y,
            &mut x,
        );
        let (ey, ex) = (y.estimate(), x.estimate());
        let bias_y = ey.T_1 / truth.T_1y - 1.0;
        let bias_x = ex.T_1 / truth.T_1x - 1.0;
        println!(
            "truth plant N = 3: T_1y {:+.3} %, T_1x {:+.3} %",
            100.0 * bias_y,
            100.0 * bias_x
        );
        assert!(ey.valid && ex.valid);
        assert!(bias_y.abs() < 1e-3 && bias_x.abs() < 1e-3);
    }
}

#[test]
fn a_second_order_drive_gives_its_equivalent_lag() {
    // Unmodelled drive dynamics ω²/(s² + 2ζωs + ω²): the following error of
    // a ramp is (2ζ/ω) ẏ, and the ÿ/ω² term averages out over rest-to-rest
    // moves (∫ ẏ ÿ dt = 0), so the estimate is the equivalent lag 2ζ/ω.
    let nominal = Params::lab_rig();
    let (omega, zeta) = (80.0, 0.8);
    let cfg = TruthConfig {
        drive: Drive::SecondOrder { omega, zeta },
        ..TruthConfig::default()
    };
    let mut plant = TruthPlant::new(nominal, cfg, 0.0, 0.2).unwrap();
    let (mut y, mut x) = estimators(&nominal, 1);
    run(
        &mut plant,
        TruthPlant::gauge_deflection,
        8.0,
        6,
        1,
        &mut y,
        &mut x,
    );
    let e = y.estimate();
    let equivalent = 2.0 * zeta / omega;
    println!(
        "second-order drive: T_1y {:.5} s, 2ζ/ω = {equivalent:.5} s",
        e.T_1
    );
    assert!(e.valid);
    assert!((e.T_1 / equivalent - 1.0).abs() < 0.02, "{e:?}");
}

#[test]
fn a_wrong_delay_shifts_the_lag_by_the_difference() {
    // A delay and a lag look alike: told one sample less, the estimate is
    // one sample longer.
    let nominal = Params::lab_rig();
    let truth = with_lags(1.0, 1.0);
    let mut plant = DesignPlant::new(truth, 0.0, 0.2, 4).unwrap();
    let (mut y, mut x) = estimators(&nominal, 0);
    run(&mut plant, |p| p.state().v_1, 8.0, 7, 1, &mut y, &mut x);
    let e = y.estimate();
    assert!(
        (e.raw - (truth.T_1y + TS)).abs() < 0.02 * truth.T_1y,
        "{e:?}"
    );
}

#[test]
fn unexcited_or_implausible_estimates_fall_back_to_the_nominal_lag() {
    let nominal = Params::lab_rig();
    // At rest: nothing to learn from.
    let (mut y, _) = estimators(&nominal, 1);
    for _ in 0..2000 {
        y.measure(0.5);
        y.record(0.0);
    }
    let e = y.estimate();
    assert!(!e.excited && !e.valid);
    assert_eq!(e.T_1, nominal.T_1y);
    // A plant lag three times the nominal one lies outside the plausible
    // range (× 0.5 … × 2): excited, but the nominal lag stays.
    let truth = with_lags(3.0, 1.0);
    let mut plant = DesignPlant::new(truth, 0.0, 0.2, 4).unwrap();
    let (mut y, mut x) = estimators(&nominal, 1);
    run(&mut plant, |p| p.state().v_1, 8.0, 8, 1, &mut y, &mut x);
    let e = y.estimate();
    assert!(e.excited && !e.valid, "{e:?}");
    assert!((e.raw / truth.T_1y - 1.0).abs() < 0.05, "{e:?}");
    assert_eq!(e.T_1, nominal.T_1y);
    // Before any data: no estimate.
    let (fresh, _) = estimators(&nominal, 1);
    assert!(!fresh.estimate().valid);
}

#[test]
fn bad_settings_are_errors_naming_the_field() {
    let base = DriveLagSettings::default();
    let cases = [
        (
            DriveLagSettings {
                min_factor: 1.5,
                ..base
            },
            "drive_lag.min_factor",
        ),
        (
            DriveLagSettings {
                max_factor: 0.9,
                ..base
            },
            "drive_lag.max_factor",
        ),
        (
            DriveLagSettings {
                forgetting: 0.0,
                ..base
            },
            "drive_lag.forgetting",
        ),
        (
            DriveLagSettings {
                forgetting: 1.01,
                ..base
            },
            "drive_lag.forgetting",
        ),
        (
            DriveLagSettings {
                prior_weight: -1.0,
                ..base
            },
            "drive_lag.prior_weight",
        ),
        (
            DriveLagSettings {
                settle: f64::NAN,
                ..base
            },
            "drive_lag.settle",
        ),
        (
            DriveLagSettings {
                max_rel_std_error: 0.0,
                ..base
            },
            "drive_lag.max_rel_std_error",
        ),
    ];
    for (s, name) in cases {
        match s.validate() {
            Err(ControlError::InvalidConfig { field, .. }) => assert_eq!(field, name),
            other => panic!("{name}: {other:?}"),
        }
        let cfg = ControllerConfig {
            drive_lag: s,
            ..ControllerConfig::robust()
        };
        assert!(cfg.validate().is_err(), "{name}");
    }
    assert!(LagEstimator::new(0.02, TS, 17, base).is_err());
    assert!(LagEstimator::new(-0.02, TS, 1, base).is_err());
}

fn lag_config() -> ControllerConfig {
    ControllerConfig {
        drive_lag: DriveLagSettings {
            enabled: true,
            ..DriveLagSettings::default()
        },
        ..ControllerConfig::robust()
    }
}

/// The paper scenario, a loop with the drive-lag estimate on the lab rig's
/// nominal parameters (one-sample delay), the design plant `truth` at the
/// plan's start and the rig's sensors on it.
fn lag_loop_on(truth: Params) -> (rf_traj::Trajectory, ControlLoop, DesignPlant, Sensors) {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, TS).unwrap();
    let lp = ControlLoop::new(p, lag_config(), &traj, 1).unwrap();
    let plant = DesignPlant::new(truth, traj.y[0][0], traj.x[0][0], 4).unwrap();
    let first = SensorInput::new(&plant.state(), 0.0);
    let sensors = Sensors::new(SensorConfig::default(), &first, 0.0).unwrap();
    (traj, lp, plant, sensors)
}

#[test]
fn the_loop_learns_the_lags_between_moves_without_allocating() {
    let (p, truth) = (Params::lab_rig(), with_lags(1.2, 0.9));
    let (traj, mut lp, mut plant, mut sensors) = lag_loop_on(truth);
    let mut changed_at = None;
    let (_, n) = count_allocations(|| {
        for k in 0..traj.len() {
            let s = plant.state();
            let m = sensors.sample(&SensorInput::new(&s, s.v_1), traj.t[k]);
            let c = lp.cycle(k, &Input::Sensors(m)).unwrap();
            if changed_at.is_none() && lp.controller().params().T_1y != p.T_1y {
                changed_at = Some(k);
            }
            plant.step(c.v_S, c.v_K, TS).unwrap();
        }
    });
    assert_eq!(
        n, 0,
        "{n} allocations in the loop with the drive-lag estimate"
    );
    // Applied only while the plan rests, and close to the plant's lags.
    let k = changed_at.expect("the model's lag was updated");
    assert!(lp.controller().reference().rests(k));
    let model = *lp.controller().params();
    assert!((model.T_1y / truth.T_1y - 1.0).abs() < 0.01, "{model:?}");
    assert!((model.T_1x / truth.T_1x - 1.0).abs() < 0.01, "{model:?}");
    let a = lp.drive_lag().unwrap();
    assert_eq!(a.applied(), (model.T_1y, model.T_1x));
    assert!(a.updates() >= 1);
    // A payload told between moves keeps the learned lags.
    lp.set_params(p.with("m_K", 9.0).unwrap()).unwrap();
    assert_eq!(lp.controller().params().T_1y, model.T_1y);
}

#[test]
fn runs_with_the_drive_lag_estimate_are_bit_identical_and_record_the_model() {
    let p = Params::lab_rig();
    let traj = rf_traj::paper_scenario(p.l, TS).unwrap();
    let sim = SimConfig {
        plant: PlantKind::Truth(TruthConfig::default()),
        plant_params: Some(with_lags(0.8, 1.1)),
        rig_noise: true,
        delay_steps: 1,
        seed: 9,
        ..SimConfig::default()
    };
    let a = simulate(&traj, &p, &lag_config(), &sim).unwrap();
    let b = simulate(&traj, &p, &lag_config(), &sim).unwrap();
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.u_y), bits(&b.u_y));
    assert_eq!(bits(&a.T_1y_model), bits(&b.T_1y_model));
    assert_eq!(a.T_1y_model.len(), traj.len());
    assert_eq!(a.T_1y_model[0], p.T_1y);
    let last = (*a.T_1y_model.last().unwrap(), *a.T_1x_model.last().unwrap());
    assert!((last.0 / (0.8 * p.T_1y) - 1.0).abs() < 0.01, "{last:?}");
    assert!((last.1 / (1.1 * p.T_1x) - 1.0).abs() < 0.01, "{last:?}");
    // Off, the model keeps its lags and the run is the one without the estimator.
    let off = simulate(&traj, &p, &ControllerConfig::robust(), &sim).unwrap();
    assert!(off.T_1y_model.iter().all(|&t| t == p.T_1y));
    let first_move_end = traj.moves()[0].t_end;
    let k = traj.t.iter().position(|&t| t > first_move_end).unwrap();
    assert_eq!(bits(&a.u_y[..k]), bits(&off.u_y[..k]));
}

#[test]
fn the_adapter_applies_only_after_the_settle_time_of_a_rest() {
    let p = Params::lab_rig();
    let s = DriveLagSettings {
        enabled: true,
        settle: 0.03,
        ..DriveLagSettings::default()
    };
    let mut a = DriveLagAdapter::new(&with_lags(1.0, 1.0), TS, 0, s).unwrap();
    // Feed a plant with T_1y × 1.3 through exact (ideal) position samples.
    let truth = with_lags(1.3, 1.0);
    let mut plant = DesignPlant::new(truth, 0.0, 0.2, 4).unwrap();
    let mut updates = Vec::new();
    for k in 0..3000 {
        let st = plant.state();
        a.measure(Some((st.y_S, st.x_K)));
        let c = command(k);
        a.record(c);
        if let Some(l) = a.at_rest(c == (0.0, 0.0)) {
            updates.push((k, l));
        }
        plant.step(c.0, c.1, TS).unwrap();
    }
    assert!(!updates.is_empty());
    for &(k, _) in &updates {
        // 10 samples (0.03 s) into a rest between moves.
        let into = (0..10).all(|j| command(k - j) == (0.0, 0.0));
        assert!(
            into && command(k - 10) != (0.0, 0.0),
            "update at sample {k}"
        );
    }
    let (ty, _) = updates.last().unwrap().1;
    assert!((ty / truth.T_1y - 1.0).abs() < 0.01);
    assert_eq!(a.applied().1, p.T_1x, "the unchanged x lag stays nominal");
}

#[test]
fn the_observers_take_new_lags_in_place_as_if_built_for_them() {
    use rf_control::modal_observer::ModalKalmanObserver;
    use rf_control::{KalmanObserver, KalmanTuning, Measurement};
    let p = Params::lab_rig();
    let q = with_lags(1.2, 0.9);
    let tuning = KalmanTuning::default();
    let mut moved = ModalKalmanObserver::new(p, TS, tuning, 1).unwrap();
    let mut fresh = ModalKalmanObserver::new(q, TS, tuning, 1).unwrap();
    let (r, n) = count_allocations(|| moved.set_lags(&q));
    r.unwrap();
    assert_eq!(n, 0);
    let cfg = ControllerConfig::default();
    let new_one = |p: Params| KalmanObserver::new(p, &cfg, 1).unwrap();
    let (mut moved_1, mut fresh_1) = (new_one(p), new_one(q));
    moved_1.set_params(q).unwrap();
    for k in 0..400 {
        let (v_S, v_K) = command(k);
        let m = Measurement {
            y_S: 1e-3 * k as f64,
            x_K: 0.2 + 2e-4 * k as f64,
            v_1_gauge: 1e-4 * (0.1 * k as f64).sin(),
            t: k as f64 * TS,
        };
        let (a, b) = (moved.update(&m).unwrap(), fresh.update(&m).unwrap());
        assert_eq!(
            a.to_array().map(f64::to_bits),
            b.to_array().map(f64::to_bits)
        );
        let (a, b) = (moved_1.update(&m).unwrap(), fresh_1.update(&m).unwrap());
        assert_eq!(
            a.to_array().map(f64::to_bits),
            b.to_array().map(f64::to_bits)
        );
        moved.record_input(v_S, v_K);
        fresh.record_input(v_S, v_K);
        moved_1.record_input(v_S, v_K);
        fresh_1.record_input(v_S, v_K);
    }
}

#[test]
fn a_lag_switched_off_is_estimated_but_stays_nominal() {
    let p = Params::lab_rig();
    let truth = with_lags(1.3, 1.2);
    for (carriage, cage) in [(true, false), (false, true)] {
        let s = DriveLagSettings {
            enabled: true,
            carriage,
            cage,
            settle: 0.03,
            ..DriveLagSettings::default()
        };
        let mut a = DriveLagAdapter::new(&p, TS, 0, s).unwrap();
        let mut plant = DesignPlant::new(truth, 0.0, 0.2, 4).unwrap();
        for k in 0..3000 {
            let st = plant.state();
            a.measure(Some((st.y_S, st.x_K)));
            let c = command(k);
            a.record(c);
            a.at_rest(c == (0.0, 0.0));
            plant.step(c.0, c.1, TS).unwrap();
        }
        let (ey, ex) = a.estimates();
        assert!(ey.valid && ex.valid);
        let (ty, tx) = a.applied();
        assert_eq!(ty == p.T_1y, !carriage);
        assert_eq!(tx == p.T_1x, !cage);
        if carriage {
            assert!((ty / truth.T_1y - 1.0).abs() < 0.01);
        } else {
            assert!((tx / truth.T_1x - 1.0).abs() < 0.01);
        }
    }
}

/// The outputs of `obs` fed the measurements and commands of the lag test
/// above for 400 steps.
/// The modal observer for `q` (default noise levels, one sample of delay).
fn new_one(q: Params) -> rf_control::modal_observer::ModalKalmanObserver {
    rf_control::modal_observer::ModalKalmanObserver::new(
        q,
        TS,
        rf_control::KalmanTuning::default(),
        1,
    )
    .unwrap()
}

fn modal_outputs(obs: &mut rf_control::modal_observer::ModalKalmanObserver) -> Vec<[f64; 6]> {
    use rf_control::Measurement;
    (0..400)
        .map(|k| {
            let m = Measurement {
                y_S: 1e-3 * k as f64,
                x_K: 0.2 + 2e-4 * k as f64,
                v_1_gauge: 1e-4 * (0.1 * k as f64).sin(),
                t: k as f64 * TS,
            };
            let out = obs.update(&m).unwrap().to_array();
            let (v_S, v_K) = command(k);
            obs.record_input(v_S, v_K);
            out
        })
        .collect()
}

#[test]
#[allow(non_snake_case)]
fn the_modal_observer_rebuilds_only_the_grid_points_a_cycle_needs_and_the_same_bits() {
    use rf_control::modal_observer::KAPPA_GRID;
    let p = Params::lab_rig();
    let q = with_lags(1.2, 0.9)
        .with("m_K", 1.7 * p.m_K)
        .and_then(|q| q.with("E", 0.92 * p.E))
        .unwrap();
    for new in [q, with_lags(0.8, 1.0)] {
        let mut lazy = new_one(p);
        assert_eq!(lazy.stale_points(), 0);
        lazy.set_params(&new).unwrap();
        assert_eq!(lazy.stale_points(), KAPPA_GRID);
        let mut eager = new_one(p);
        eager.set_params(&new).unwrap();
        let (r, n) = count_allocations(|| eager.prepare_all());
        r.unwrap();
        assert_eq!((n, eager.stale_points()), (0, 0));
        // modal_outputs moves the cage over x_K 0.2 .. 0.28 m (κ 0.11 .. 0.16).
        let (a, b) = (modal_outputs(&mut lazy), modal_outputs(&mut eager));
        assert_eq!(bits(&a), bits(&b));
        let rebuilt = KAPPA_GRID - lazy.stale_points();
        assert!((2..=8).contains(&rebuilt), "{rebuilt} grid points rebuilt");
        // Back to the parameters it was built for: the rebuilt points again.
        lazy.set_params(&p).unwrap();
        assert_eq!(lazy.stale_points(), rebuilt);
    }
}

/// The largest deviation of each output of `a` from `b`, relative to its
/// largest magnitude in `b`.
fn relative_deviation(a: &[[f64; 6]], b: &[[f64; 6]]) -> [f64; 6] {
    std::array::from_fn(|i| {
        let dev = a.iter().zip(b).map(|(x, y)| (x[i] - y[i]).abs());
        let scale = b.iter().map(|y| y[i].abs()).fold(0.0, f64::max);
        dev.fold(0.0, f64::max) / scale
    })
}

fn bits(trace: &[[f64; 6]]) -> Vec<[u64; 6]> {
    trace.iter().map(|x| x.map(f64::to_bits)).collect()
}

#[test]
#[allow(non_snake_case)]
fn the_modal_observer_takes_new_beam_parameters_in_place_as_if_built_for_them() {
    let p = Params::lab_rig();
    let built_for_p = modal_outputs(&mut new_one(p));
    for (m_K, E, T_1y, T_1x) in [
        (1.5, 0.9, 1.2, 0.9),
        (0.6, 1.3, 1.0, 1.0),
        (2.5, 0.75, 0.8, 1.1),
    ] {
        let q = with_lags(T_1y, T_1x)
            .with("m_K", m_K * p.m_K)
            .and_then(|q| q.with("E", E * p.E))
            .unwrap();
        let mut moved = new_one(p);
        let (r, n) = count_allocations(|| moved.set_params(&q));
        r.unwrap();
        assert_eq!(n, 0, "{n} allocations in set_params");
        let fresh = modal_outputs(&mut new_one(q));
        // The linear expansion rounds differently: measured ≤ 5e-14.
        let dev = relative_deviation(&modal_outputs(&mut moved), &fresh);
        assert!(dev.iter().all(|d| *d < 5e-12), "{q:?}: {dev:?}");
        // The parameters matter: the observer built for p is far off.
        let off = relative_deviation(&built_for_p, &fresh);
        assert!(off[1] > 0.1, "{q:?}: {off:?}");
        // Back at the parameters it was built for: bit-identical to a new one.
        let mut back = new_one(p);
        back.set_params(&q).unwrap();
        back.set_params(&p).unwrap();
        assert_eq!(bits(&modal_outputs(&mut back)), bits(&built_for_p));
        // The same m_K and E with new lags: set_lags, bit for bit.
        let lags = with_lags(T_1y, T_1x);
        let (mut a, mut b) = (new_one(p), new_one(p));
        let (r, n) = count_allocations(|| a.set_params(&lags));
        r.unwrap();
        assert_eq!(n, 0);
        b.set_lags(&lags).unwrap();
        assert_eq!(bits(&modal_outputs(&mut a)), bits(&modal_outputs(&mut b)));
    }
}

/// Outside the controller's cycles (idle, open-loop commands: the daemon's
/// `ControlLoop::observe`), zero commands count as rest: the lags learned
/// reach the model only after a settle time of them, never while the drives
/// are commanded to move. Allocation-free.
#[test]
fn observed_cycles_apply_the_lags_only_after_the_settle_time_of_zero_commands() {
    let (p, truth) = (Params::lab_rig(), with_lags(1.3, 0.8));
    let (_, mut lp, mut plant, mut sensors) = lag_loop_on(truth);
    let settle = (lag_config().drive_lag.settle / TS).round() as usize;
    let mut changes = Vec::with_capacity(16);
    let mut model = (p.T_1y, p.T_1x);
    let (_, n) = count_allocations(|| {
        // Moves of 1.7 s each followed by 0.3 s of rest (shorter than the
        // settle time), then 1 s of zero commands.
        for k in 0..4000 {
            let c = if k < 3000 { command(k) } else { (0.0, 0.0) };
            let s = plant.state();
            let m = sensors.sample(&SensorInput::new(&s, s.v_1), k as f64 * TS);
            lp.observe(&Input::Sensors(m), c).unwrap();
            let now = lp.controller().params();
            if (now.T_1y, now.T_1x) != model {
                model = (now.T_1y, now.T_1x);
                changes.push(k);
            }
            plant.step(c.0, c.1, TS).unwrap();
        }
    });
    assert_eq!(n, 0, "{n} allocations");
    // The 0.3 s rests are too short: one change, after `settle` samples of
    // the final stand-still.
    let last_move = (0..3000).rev().find(|&k| command(k) != (0.0, 0.0)).unwrap();
    assert_eq!(changes, [last_move + settle], "{changes:?}");
    assert!((model.0 / truth.T_1y - 1.0).abs() < 0.01, "{model:?}");
    assert!((model.1 / truth.T_1x - 1.0).abs() < 0.01, "{model:?}");
    assert_eq!(lp.drive_lag().unwrap().applied(), model);
}
