//! The sim backend reproduces rf_control::simulate bit for bit (both run
//! the plant side `rf_control::SimIo`; the daemon's engine wraps the same
//! control cycle): the design plant with the full-state path (ideal, noisy
//! and delayed) and with the rig sensors and the Kalman observer, and the
//! truth plant with the rig sensors and the modal Kalman observer.

mod common;
use common::*;
use rackfeederd::{run, RunOptions, RunState, StopReason};
use std::time::Duration;

fn compare_with_simulate(dir: &std::path::Path, cfg: &rackfeederd::DaemonConfig) -> usize {
    let p = cfg.prepare().unwrap();
    let sim = rf_control::simulate(&p.traj, &p.params, &p.ctrl, &p.sim).unwrap();
    let recs = read_telemetry(dir);
    let n = p.traj.len();
    assert!(recs.len() >= n, "{} records < {n} samples", recs.len());
    for (k, r) in recs.iter().enumerate().take(n) {
        assert_eq!(r.k, k as i64);
        if k + 1 < n {
            assert_eq!(r.state, RunState::Running as u8, "cycle {k}");
        }
        let pairs = [
            ("v_S", r.v_S, sim.u_y[k]),
            ("v_K", r.v_K, sim.u_x[k]),
            ("u_d", r.u_d, sim.u_d[k]),
            ("y_K", r.y_K, sim.y_K[k]),
            ("x_K", r.x_K, sim.x_K[k]),
            ("y_S", r.y_S, sim.y_S[k]),
            ("v_1", r.v_1, sim.v_1[k]),
            ("y_Kd", r.y_Kd, sim.y_Kd[k]),
            ("x_Kd", r.x_Kd, sim.x_Kd[k]),
        ];
        for (name, a, b) in pairs {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{name} at k = {k}: daemon {a} vs simulate {b}"
            );
        }
    }
    n
}

#[test]
fn fast_first_move_matches_simulate_bit_identically() {
    let (dir, cfg) = first_move("fast", "");
    let s = run(&cfg, &fast()).unwrap();
    assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
    let n = compare_with_simulate(&dir, &cfg);
    assert!(n > 900, "the first move has {n} samples");
    assert_eq!(s.telemetry_dropped, 0);
    assert!(s.all_commands_finite);
}

/// The configuration that tracks the realistic case (docs/comparison.md,
/// row 3b): the truth plant with N = 3 Ritz functions and noisy rig sensors
/// delayed by one sample, the three-mode Kalman observer, the
/// energy-consistent design model, M = 50, eta = 0.2.
const REALISTIC: &str = "[controller]\nobserver = \"kalman_modal\"\ncage_inertia = \"energy\"\n\
horizon = 50\neta = 0.2\n\n[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\n\
delay_steps = 1\nseed = 7\n";

#[test]
fn fast_truth_plant_modal_kalman_matches_simulate_bit_identically() {
    let (dir, cfg) = first_move("fast-truth-modal", REALISTIC);
    let p = cfg.prepare().unwrap();
    assert!(matches!(
        p.sim.plant,
        rf_control::PlantKind::Truth(rf_model::truth::TruthConfig { modes: 3, .. })
    ));
    assert!(p.sim.rig_noise && p.sim.delay_steps == 1 && p.sim.seed == 7);
    assert_eq!(p.ctrl.observer, rf_control::ObserverKind::KalmanModal);
    assert_eq!(p.ctrl.cage_inertia, rf_model::CageInertia::FromEnergy);
    assert_eq!((p.ctrl.horizon, p.ctrl.eta), (50, 0.2));
    let s = run(&cfg, &fast()).unwrap();
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    assert_eq!(s.stop_reason, StopReason::TrajectoryEnd);
    let n = compare_with_simulate(&dir, &cfg);
    // The estimate columns: finite while tracking, the observer's own
    // (not the plant's truth, which it only approximates).
    let recs = read_telemetry(&dir);
    let mut max_dev = 0.0f64;
    for r in recs.iter().take(n) {
        for v in [r.y_S_hat, r.v_1_hat, r.y_S_dot_hat, r.v_1_dot_hat] {
            assert!(v.is_finite(), "cycle {}: {r:?}", r.cycle);
        }
        max_dev = max_dev.max((r.y_S_hat - r.y_S).abs());
    }
    assert!(
        max_dev > 0.0 && max_dev < 5e-3,
        "|y_S_hat - y_S| <= {max_dev}"
    );
    // After the move (stopping, done) the controller does not run, the
    // estimator still follows the machine.
    assert!(recs[n..]
        .iter()
        .all(|r| (r.y_S_hat - r.y_S).abs() < 5e-3 && r.v_1_dot_hat.is_finite()));
}

#[test]
fn estimate_columns_with_the_state_observer_are_the_measured_state() {
    let (dir, cfg) = first_move("est-state", "");
    run(&cfg, &fast()).unwrap();
    // Ideal sensors, no delay: the controller sees the plant's true state.
    for r in read_telemetry(&dir).iter().filter(|r| r.k >= 0) {
        assert_eq!(r.y_S_hat.to_bits(), r.y_S.to_bits(), "cycle {}", r.cycle);
        assert_eq!(r.v_1_hat.to_bits(), r.v_1.to_bits(), "cycle {}", r.cycle);
    }
}

#[test]
fn fast_with_noisy_delayed_sensors_matches_simulate() {
    let extra = "[plant]\nnoise = true\ndelay_steps = 2\nseed = 42\n\n[controller]\nscheduling = \"planned\"\n";
    let (dir, cfg) = first_move("noisy", extra);
    let s = run(&cfg, &fast()).unwrap();
    assert_eq!(s.final_state, RunState::Done);
    compare_with_simulate(&dir, &cfg);
}

#[test]
fn real_time_first_move_matches_simulate() {
    let (dir, cfg) = first_move("realtime", LAX_DEADLINES);
    let t0 = std::time::Instant::now();
    let s = run(&cfg, &no_rt()).unwrap();
    let wall = t0.elapsed().as_secs_f64();
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    let n = compare_with_simulate(&dir, &cfg);
    // Real time: the cycles take n · 3 ms of wall-clock time (no drift).
    let expect = (s.cycles + s.counters.deadline_misses) as f64 * 0.003;
    assert!(
        (wall - expect).abs() < 0.25,
        "wall {wall} s for {} cycles ({n} samples)",
        s.cycles
    );
    let recs = read_telemetry(&dir);
    // Absolute deadlines on a fixed grid (no drift): every cycle's deadline
    // is t0 + j · period for a whole j (missed periods are skipped).
    let t_first = recs[0].mono_ns as i64 - recs[0].lateness_ns;
    let mut skipped = 0i64;
    for r in &recs {
        skipped += i64::from(r.missed);
        let nominal = r.mono_ns as i64 - r.lateness_ns;
        assert_eq!(
            nominal - t_first,
            (r.cycle as i64 + skipped) * 3_000_000,
            "cycle {}",
            r.cycle
        );
    }
    eprintln!("{}", s.text());
}

#[test]
fn cycle_limit_makes_a_controlled_stop() {
    let (dir, cfg) = first_move("limit", "");
    // Stop in the middle of the move.
    let p = cfg.prepare().unwrap();
    let mid = (p.traj.moves()[0].t_start / 0.003) as u64 + 150;
    let s = run(
        &cfg,
        &RunOptions {
            max_cycles: Some(mid),
            ..fast()
        },
    )
    .unwrap();
    assert_eq!(s.final_state, RunState::Done);
    assert_eq!(s.stop_reason, StopReason::Limit);
    let recs = read_telemetry(&dir);
    let stopping: Vec<_> = recs
        .iter()
        .filter(|r| r.state == RunState::Stopping as u8)
        .collect();
    assert!(!stopping.is_empty());
    // The ramp stays within the deceleration (6 m/s² · 3 ms).
    for w in recs.windows(2) {
        if w[1].state == RunState::Stopping as u8 || w[1].state == RunState::Done as u8 {
            assert!((w[1].v_S - w[0].v_S).abs() <= 6.0 * 0.003 + 1e-12);
            assert!((w[1].v_K - w[0].v_K).abs() <= 6.0 * 0.003 + 1e-12);
        }
    }
    assert_eq!(recs.last().unwrap().v_S, 0.0);
    assert_eq!(recs.last().unwrap().v_K, 0.0);
    let _ = Duration::ZERO;
}

#[test]
fn fast_design_plant_rig_sensors_kalman_matches_simulate_bit_identically() {
    // The rig's sensors on the design plant (its gauge reads v_1) with
    // noise and a delay of two samples, the one-mode Kalman observer.
    let extra =
        "[controller]\nobserver = \"kalman\"\n\n[plant]\nnoise = true\ndelay_steps = 2\nseed = 5\n";
    let (dir, cfg) = first_move("fast-design-kalman", extra);
    let p = cfg.prepare().unwrap();
    assert_eq!(p.ctrl.observer, rf_control::ObserverKind::Kalman);
    assert!(p.sim.rig_noise && p.sim.delay_steps == 2);
    let s = run(&cfg, &fast()).unwrap();
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    assert_eq!(s.stop_reason, StopReason::TrajectoryEnd);
    compare_with_simulate(&dir, &cfg);
}

/// Runs `sections` (the first two paper moves) with the fast clock and
/// checks it against `rf_control::simulate` bit for bit, the model's m_K, E
/// and drive lags per cycle included.
fn run_adaptive(
    name: &str,
    sections: &str,
) -> (
    rackfeederd::config::Prepared,
    Vec<rackfeederd::telemetry::Record>,
) {
    let dir = tmpdir(name);
    let cfg = config(
        &first_move_toml(sections).replace("moves = 1", "moves = 2"),
        &dir,
    );
    let p = cfg.prepare().unwrap();
    let s = run(&cfg, &fast()).unwrap();
    assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
    let n = compare_with_simulate(&dir, &cfg);
    let sim = rf_control::simulate(&p.traj, &p.params, &p.ctrl, &p.sim).unwrap();
    let recs = read_telemetry(&dir);
    for (k, r) in recs.iter().enumerate().take(n) {
        assert_eq!(r.m_K_model.to_bits(), sim.m_K_model[k].to_bits(), "k = {k}");
        assert_eq!(r.E_model.to_bits(), sim.E_model[k].to_bits(), "k = {k}");
        assert_eq!(
            r.T_1y_model.to_bits(),
            sim.T_1y_model[k].to_bits(),
            "k = {k}"
        );
        assert_eq!(
            r.T_1x_model.to_bits(),
            sim.T_1x_model[k].to_bits(),
            "k = {k}"
        );
    }
    (p, recs)
}

/// Row 3d (the `robust` preset) with the online adaptation on the truth
/// plant with a heavier cage: two paper moves, so that the estimate of the
/// first updates the model for the second.
const ADAPTIVE: &str =
    "[controller]\npreset = \"robust\"\n[controller.adaptation]\nenabled = true\n\
[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\nseed = 11\n\
[plant_params]\nm_K = 9.0\n";

#[test]
#[allow(non_snake_case)]
fn fast_with_online_adaptation_matches_simulate_bit_identically() {
    let (p, recs) = run_adaptive("fast-adaptive", ADAPTIVE);
    assert!(p.ctrl.adaptation.enabled);
    assert_eq!(p.traj.moves().len(), 2);
    // The model starts nominal and is updated once the first move's window
    // closes (0.5 s after arrival) with an accepted estimate, towards the
    // plant's heavier cage.
    let nominal = p.params.m_K;
    assert_eq!(recs[0].m_K_model, nominal);
    assert!(recs[0].m_K_raw.is_nan() && recs[0].adapt == 0);
    let close = ((p.traj.moves()[0].t_end + 0.5) / 0.003).ceil() as usize;
    assert!(recs[..close - 1]
        .iter()
        .all(|r| r.m_K_model == nominal && r.adapt == 0));
    let after = &recs[close + 1];
    assert_eq!(after.adapt, 1, "{after:?}");
    assert!(after.m_K_raw > nominal, "{after:?}");
    assert_eq!(after.m_K_model.to_bits(), after.m_K_raw.to_bits());
}

/// As above with the estimate applied during the moves and E estimated too
/// (the m_K prior shifted, E's prior weighted) and the gated rest horizon,
/// on a plant with a heavier cage and a softer beam.
#[test]
#[allow(non_snake_case)]
fn fast_with_in_motion_joint_adaptation_matches_simulate_bit_identically() {
    let toml = ADAPTIVE
        .replace(
            "enabled = true\n",
            "enabled = true\nin_motion = 2\nstiffness = true\nmax_kappa = 0.85\n\
             prior_factor = 1.2\nstiffness_prior_factor = 5.0\n",
        )
        .replace("m_K = 9.0\n", "m_K = 9.0\nE = 6.3e10\n")
        .replace(
            "preset = \"robust\"\n",
            "preset = \"robust\"\nrest_horizon = 35\nrest_deflection = 2e-4\n",
        );
    let (p, recs) = run_adaptive("fast-adaptive-joint", &toml);
    assert!(p.ctrl.adaptation.stiffness && p.ctrl.adaptation.in_motion == 2);
    assert!(p.ctrl.rest_horizon == 35 && p.ctrl.rest_deflection == 2e-4);
    // The model starts on the prior (1.2 x the nominal m_K), not the nominal.
    assert_eq!(recs[0].m_K_model, 1.2 * p.params.m_K);
    // The model's E moves during the first move, towards the softer beam.
    let first_end = (p.traj.moves()[0].t_end / 0.003) as usize;
    let during = &recs[first_end - 1];
    assert!(during.E_model < p.params.E, "{during:?}");
}

/// The drive-lag estimate on a plant whose carriage and cage drives are
/// slower and faster than nominal: the same lags per cycle as
/// `rf_control::simulate`, changed after the first move towards the plant's.
#[test]
#[allow(non_snake_case)]
fn fast_with_drive_lag_estimate_matches_simulate_bit_identically() {
    let toml = ADAPTIVE
        .replace(
            "enabled = true\n",
            "enabled = true\n[controller.drive_lag]\nenabled = true\n",
        )
        .replace("m_K = 9.0\n", "m_K = 9.0\nT_1y = 0.024\nT_1x = 0.02\n");
    let (p, recs) = run_adaptive("fast-drive-lag", &toml);
    assert!(p.ctrl.drive_lag.enabled);
    let (T_1y, T_1x) = (p.params.T_1y, p.params.T_1x);
    assert!(
        T_1y < 0.024 && T_1x > 0.02,
        "the nominal lags {T_1y}, {T_1x}"
    );
    assert_eq!((recs[0].T_1y_model, recs[0].T_1x_model), (T_1y, T_1x));
    // Changed at rest after the first move, towards the plant's lags.
    let first_end = (p.traj.moves()[0].t_end / 0.003) as usize;
    assert!(recs[..first_end]
        .iter()
        .all(|r| (r.T_1y_model, r.T_1x_model) == (T_1y, T_1x)));
    let last = recs[p.traj.len() - 1];
    assert!(
        (last.T_1y_model - 0.024).abs() < (T_1y - 0.024).abs()
            && (last.T_1x_model - 0.02).abs() < (T_1x - 0.02).abs(),
        "{last:?}"
    );
}
