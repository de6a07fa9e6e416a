//! Commands are always finite and within limits whatever the input; the
//! control socket (JSON lines, mode 0600) drives the state machine and swaps
//! parameters between moves.

mod common;
use common::*;
use rackfeederd::engine::{Engine, Reading, StopReason};
use rackfeederd::{run, RunOptions, RunState};
use rand::{RngExt, SeedableRng};
use rf_control::StateMeasurement;
use rf_model::plant::Plant;
use rf_model::truth::TruthPlant;
use std::io::{BufRead, Write};
use std::os::unix::fs::PermissionsExt;
use std::time::Duration;

#[test]
fn commands_stay_finite_and_limited_for_garbage_input() {
    let limits = "[controller]\nv_S_max = 0.5\nv_K_max = 0.4\n";
    let (_dir, cfg) = first_move("garbage", limits);
    let p = cfg.prepare().unwrap();
    let ctrl = rf_control::ControlLoop::new(p.params, p.ctrl, &p.traj, 0).unwrap();
    let mut e = Engine::new(ctrl, cfg.safety);
    e.start();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(1);
    let specials = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        0.0,
        0.45,
        5e-324,
    ];
    for i in 0..20_000 {
        if e.state() == RunState::Faulted || e.state() == RunState::Done {
            e.reset();
            e.start();
        }
        let mut a = [0.0; 6];
        for v in a.iter_mut() {
            *v = if rng.random_bool(0.3) {
                specials[rng.random_range(0..specials.len())]
            } else {
                rng.random_range(-3.0..3.0)
            };
        }
        if i % 3 == 0 {
            a = [0.0, 0.0, 0.0, 0.0, 0.45, 0.0]; // sometimes a good frame
        }
        let r = Reading {
            meas: if i % 7 == 0 {
                None
            } else {
                Some(rf_control::Input::State(StateMeasurement::from_array(a)))
            },
            actual: [f64::NAN; 4],
            flags: 0,
        };
        let o = e.step(&r, u32::from(i % 97 == 0));
        assert!(o.v_S.is_finite() && o.v_K.is_finite(), "cycle {i}: {o:?}");
        assert!(o.v_S.abs() <= 0.5 && o.v_K.abs() <= 0.4, "cycle {i}: {o:?}");
    }
    assert!(e.counters().non_finite > 0 && e.counters().implausible > 0);
}

/// The rig's sensors reading the truth plant exactly.
fn rig_sensors(plant: &TruthPlant) -> rf_control::Input {
    let s = plant.state();
    rf_control::Input::Sensors(rf_control::Measurement {
        y_S: s.y_S,
        x_K: s.x_K,
        v_1_gauge: plant.gauge_deflection(),
        t: 0.0,
    })
}

#[test]
fn control_socket_status_start_params_stop() {
    let dir = tmpdir("socket");
    let sock = dir.join("ctl.sock");
    let extra = format!(
        "[control]\nsocket = \"{}\"\n[run]\nautostart = false\n{LAX_DEADLINES}",
        sock.display()
    );
    let cfg = config(&first_move_toml(&extra), &dir);
    let h = std::thread::spawn(move || {
        run(
            &cfg,
            &RunOptions {
                max_duration: Some(Duration::from_secs(20)),
                ..no_rt()
            },
        )
        .unwrap()
    });
    let t0 = std::time::Instant::now();
    while !sock.exists() {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(10));
    }
    let mode = std::fs::metadata(&sock).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600);
    let (mut s, mut r) = connect(&sock);
    std::thread::sleep(Duration::from_millis(50));
    let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
    assert_eq!(st["state"], "idle", "{st}");
    assert!(st["cycles"].as_u64().unwrap() > 0);
    let bad = ask(&mut s, &mut r, r#"{"cmd":"params","set":{"m_K":-3.0}}"#);
    assert_eq!(bad["ok"], false, "{bad}");
    let ok = ask(&mut s, &mut r, r#"{"cmd":"params","set":{"m_K":7.5}}"#);
    assert_eq!(ok["ok"], true, "{ok}");
    std::thread::sleep(Duration::from_millis(50));
    let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
    assert_eq!(st["param_swaps"], 1, "{st}");
    assert_eq!(ask(&mut s, &mut r, r#"{"cmd":"start"}"#)["ok"], true);
    std::thread::sleep(Duration::from_millis(300));
    let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
    assert_eq!(st["state"], "running", "{st}");
    assert!(st["lateness_us"]["p99"].as_f64().is_some());
    assert_eq!(ask(&mut s, &mut r, r#"{"cmd":"bogus"}"#)["ok"], false);
    // A request that is not UTF-8 gets an error reply; the connection stays.
    s.write_all(b"{\"cmd\":\"st\xffatus\"}\n").unwrap();
    let mut out = String::new();
    r.read_line(&mut out).unwrap();
    let e: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(e["ok"], false, "{e}");
    assert!(
        e["error"]
            .as_str()
            .unwrap()
            .contains("UTF-8 (invalid byte at offset 10)"),
        "{e}"
    );
    // A request that arrives in two pieces is served whole.
    s.write_all(br#"{"cmd":"sta"#).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    let st = ask(&mut s, &mut r, r#"tus"}"#);
    assert_eq!(st["state"], "running", "{st}");
    assert_eq!(ask(&mut s, &mut r, r#"{"cmd":"stop"}"#)["ok"], true);
    let summary = h.join().unwrap();
    assert_eq!(summary.final_state, RunState::Done);
    assert_eq!(summary.stop_reason, rackfeederd::StopReason::Command);
    assert_eq!(summary.counters.param_swaps, 1);
    assert!(!sock.exists(), "the socket file is removed at exit");
}

/// Steps a started engine with a good full-state frame; `miss(i)` deadlines
/// missed before cycle i. Returns the cycle at which the controlled stop
/// began (state left running), if any.
fn first_stop(safety_toml: &str, cycles: usize, miss: impl Fn(usize) -> u32) -> Option<usize> {
    let dir = tmpdir("misswin");
    let toml = format!(
        "[trajectory]\nsource = \"paper\"\n\n[telemetry]\npath = \"telemetry.csv\"\n\n{safety_toml}"
    );
    let cfg = config(&toml, &dir);
    let p = cfg.prepare().unwrap();
    let ctrl = rf_control::ControlLoop::new(p.params, p.ctrl, &p.traj, 0).unwrap();
    let mut e = Engine::new(ctrl, cfg.safety);
    e.start();
    let rest = [0.0, 0.0, 0.0, 0.0, p.traj.x[0][0], 0.0];
    for i in 0..cycles {
        let r = Reading {
            meas: Some(rf_control::Input::State(StateMeasurement::from_array(rest))),
            actual: [f64::NAN; 4],
            flags: 0,
        };
        e.step(&r, miss(i));
        if e.state() != RunState::Running {
            assert_eq!(e.stop_reason(), StopReason::DeadlineMisses, "cycle {i}");
            return Some(i);
        }
    }
    None
}

#[test]
fn deadline_misses_count_over_a_sliding_window() {
    // Budget 2 per 1 s (333 periods of 3 ms): one miss every 200 cycles is
    // never more than 2 in a window, over 4,000 cycles (12 s).
    let windowed = "[safety]\nmax_deadline_misses = 2\ndeadline_miss_window_s = 1.0\n";
    let spaced = |i: usize| u32::from(i % 200 == 199);
    assert_eq!(first_stop(windowed, 4000, spaced), None);
    // Three misses within 30 cycles exceed it: the stop begins at the third.
    let burst = |i: usize| u32::from(i == 1000 || i == 1010 || i == 1030);
    assert_eq!(first_stop(windowed, 4000, burst), Some(1030));
    // One long stall that skips three periods at once, likewise.
    assert_eq!(
        first_stop(windowed, 4000, |i| 3 * u32::from(i == 500)),
        Some(500)
    );
    // Without a window (0 = the whole run) the spaced misses add up.
    let whole = "[safety]\nmax_deadline_misses = 2\ndeadline_miss_window_s = 0.0\n";
    assert_eq!(first_stop(whole, 4000, spaced), Some(599));
}

/// The modal Kalman observer on an idle engine follows a beam that still
/// oscillates (10 mm tip deflection released at rest), and a run started
/// afterwards begins from that estimate instead of "at rest at the
/// measurement": the first run cycle's v̇_1 estimate is close to the truth.
#[test]
fn the_estimator_follows_the_machine_between_runs() {
    use rf_model::truth::{DeflectionShape, TruthConfig};
    let extra = "[controller]\nobserver = \"kalman_modal\"\ncage_inertia = \"energy\"\n\
                 [run]\nautostart = false\n";
    let (_dir, cfg) = first_move("tracking", extra);
    let p = cfg.prepare().unwrap();
    let engine = |_: ()| {
        let ctrl = rf_control::ControlLoop::new(p.params, p.ctrl, &p.traj, 0).unwrap();
        Engine::new(ctrl, cfg.safety)
    };
    let frame = |plant: &TruthPlant| Reading {
        meas: Some(rig_sensors(plant)),
        actual: [f64::NAN; 4],
        flags: 0,
    };
    let modes = TruthConfig {
        modes: 3,
        ..TruthConfig::default()
    };
    let mut plant = TruthPlant::new(p.params, modes, 0.0, p.traj.x[0][0]).unwrap();
    plant
        .set_tip_deflection(0.01, DeflectionShape::StaticTipLoad)
        .unwrap();
    let mut tracked = engine(());
    let mut fresh = engine(());
    for _ in 0..400 {
        let o = tracked.step(&frame(&plant), 0);
        assert_eq!(tracked.state(), RunState::Idle);
        assert_eq!((o.v_S, o.v_K), (0.0, 0.0));
        plant.step(o.v_S, o.v_K, 0.003).unwrap();
    }
    let truth = plant.state().v_1_dot;
    assert!(truth.abs() > 0.02, "the beam still moves: {truth} m/s");
    assert!(tracked.start() && fresh.start());
    let r = frame(&plant);
    let est_tracked = tracked.step(&r, 0).est[3];
    let est_fresh = fresh.step(&r, 0).est[3];
    let (e_tracked, e_fresh) = ((est_tracked - truth).abs(), (est_fresh - truth).abs());
    assert!(
        e_tracked < 0.2 * truth.abs() && e_tracked < 0.2 * e_fresh,
        "v_1_dot: truth {truth}, tracked {est_tracked}, fresh {est_fresh}"
    );
}

/// Dropped frames within the budget: the estimator coasts through them
/// (time update with the held command) and stays in step with the machine.
/// The first paper move on the truth plant with every 4th frame lost: the
/// velocity estimates stay as close to the truth as without losses, and the
/// tracking error too.
#[test]
fn the_estimator_coasts_through_dropped_frames() {
    // The modal filter on the N = 3 plant, the one-mode filter on N = 1.
    coast_through_dropped_frames("kalman_modal", 3);
    coast_through_dropped_frames("kalman", 1);
}

fn coast_through_dropped_frames(observer: &str, n_modes: usize) {
    use rf_model::truth::TruthConfig;
    let extra = format!(
        "[controller]\nobserver = \"{observer}\"\ncage_inertia = \"energy\"\n\
         horizon = 50\neta = 0.5\n[safety]\nmax_bad_cycles = 3\n"
    );
    let (_dir, cfg) = first_move(&format!("coast-{observer}"), &extra);
    let p = cfg.prepare().unwrap();
    let run_with = |drop_every: usize| {
        let ctrl = rf_control::ControlLoop::new(p.params, p.ctrl, &p.traj, 0).unwrap();
        let mut e = Engine::new(ctrl, cfg.safety);
        e.start();
        let modes = TruthConfig {
            modes: n_modes,
            ..TruthConfig::default()
        };
        let mut plant = TruthPlant::new(p.params, modes, 0.0, p.traj.x[0][0]).unwrap();
        let (mut worst_speed_err, mut worst_e_y) = (0.0f64, 0.0f64);
        for i in 0..p.traj.len() {
            let s = plant.state();
            let lost = drop_every > 0 && i % drop_every == drop_every - 1;
            let r = Reading {
                meas: (!lost).then(|| rig_sensors(&plant)),
                actual: [f64::NAN; 4],
                flags: 0,
            };
            let o = e.step(&r, 0);
            if !lost {
                worst_speed_err = worst_speed_err.max((o.est[2] - s.y_S_dot).abs());
            }
            worst_e_y = worst_e_y.max((p.traj.y[i][0] - s.y_K).abs());
            plant.step(o.v_S, o.v_K, 0.003).unwrap();
        }
        assert_eq!(
            e.state(),
            RunState::Stopping,
            "{:?} {:?}",
            e.stop_reason(),
            e.counters()
        );
        (worst_speed_err, worst_e_y)
    };
    let (speed_clean, e_y_clean) = run_with(0);
    let (speed_lossy, e_y_lossy) = run_with(4);
    eprintln!(
        "{observer}: max |y_S_dot_hat - y_S_dot|: {speed_clean:.2e} clean, {speed_lossy:.2e} with losses; \
         max |e_y| {e_y_clean:.2e} / {e_y_lossy:.2e} m"
    );
    assert!(speed_lossy < 2.0 * speed_clean + 1e-3);
    assert!(e_y_lossy < 1.5 * e_y_clean);
}
