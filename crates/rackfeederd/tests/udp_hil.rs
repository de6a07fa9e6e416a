//! Hardware-in-the-loop over loopback UDP with the plant-simulator peer:
//! a short move end to end, fault injection through the peer, and the
//! drive-lag estimate with the link's delay stated.

mod common;
use common::*;
use rackfeederd::peer::{Fault, FaultKind, PeerConfig, PeerReport};
use rackfeederd::sim::SimPlant;
use rackfeederd::{flags, run, RunState, StopReason, Summary};
use std::time::Duration;

fn short_move_toml(port: u16, extra: &str) -> String {
    format!(
        "[trajectory]\nsource = \"waypoints\"\nwaypoints = [[0.0, 0.45], [0.4, 0.6]]\ndwell = 0.3\n\n\
         [io]\nbackend = \"udp\"\n\n[udp]\nbind = \"127.0.0.1:{port}\"\npeer = \"127.0.0.1:{}\"\n\n\
         [telemetry]\npath = \"telemetry.csv\"\n\n{extra}\n",
        port + 1
    )
}

/// Runs the daemon (real time, no SCHED_FIFO) against the plant-simulator
/// peer serving `plant` with `faults` injected, until both are done.
fn with_peer(
    cfg: &rackfeederd::DaemonConfig,
    p: &rackfeederd::config::Prepared,
    plant: SimPlant,
    faults: Vec<Fault>,
) -> (Summary, PeerReport) {
    let (bind, daemon) = (p.peer, p.bind);
    let peer = std::thread::spawn(move || {
        rackfeederd::peer::run(PeerConfig {
            bind,
            daemon,
            plant,
            ts: 0.003,
            v_S_max: 3.0,
            v_K_max: 2.5,
            faults,
            idle_timeout: Duration::from_millis(400),
            max_duration: Duration::from_secs(30),
            orders_socket: None,
        })
        .unwrap()
    });
    std::thread::sleep(Duration::from_millis(20));
    let s = run(cfg, &no_rt()).unwrap();
    (s, peer.join().unwrap())
}

/// The short move over UDP against the peer with `faults` injected, the
/// lax deadline budget and the further `[safety]` keys `safety`.
fn hil(
    name: &str,
    port: u16,
    safety: &str,
    faults: Vec<Fault>,
) -> (
    Summary,
    PeerReport,
    std::path::PathBuf,
    rackfeederd::DaemonConfig,
) {
    let dir = tmpdir(name);
    let cfg = config(
        &short_move_toml(port, &format!("{LAX_DEADLINES}{safety}")),
        &dir,
    );
    let p = cfg.prepare().unwrap();
    let plant = SimPlant::new(
        p.params,
        p.traj.y[0][0],
        p.traj.x[0][0],
        4,
        p.sim.sensors,
        0,
        0,
        p.ctrl.ts,
    )
    .unwrap();
    let (s, rep) = with_peer(&cfg, &p, plant, faults);
    // Whatever happened: every command finite and within the limits.
    assert!(s.all_commands_finite);
    assert!(s.max_abs_v_S <= 3.0 && s.max_abs_v_K <= 2.5);
    assert_eq!(rep.non_finite_commands, 0, "{rep:?}");
    assert_eq!(rep.out_of_limit_commands, 0, "{rep:?}");
    (s, rep, dir, cfg)
}

#[test]
fn short_move_end_to_end_tracks_like_the_simulation() {
    let (s, rep, dir, cfg) = hil("udp-e2e", 47400, "", vec![]);
    assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
    assert!(rep.commands as f64 >= s.cycles as f64 * 0.95, "{rep:?}");
    let recs = read_telemetry(&dir);
    let p = cfg.prepare().unwrap();
    let sim = rf_control::simulate(&p.traj, &p.params, &p.ctrl, &p.sim).unwrap();
    // Tracking within the closed-loop bounds: the TCP follows the plan
    // within the simulation's own error plus 1 mm, and ends within 1 mm.
    let sim_err = (0..p.traj.len())
        .map(|k| (sim.y_K[k] - sim.y_Kd[k]).abs())
        .fold(0.0, f64::max);
    let mut max_err = 0.0f64;
    for r in recs.iter().filter(|r| r.k >= 0 && r.y_K.is_finite()) {
        max_err = max_err.max((r.y_K - r.y_Kd).abs());
    }
    assert!(
        max_err <= sim_err + 1e-3,
        "udp max |e_y| {max_err} vs sim {sim_err}"
    );
    let last = recs.iter().rev().find(|r| r.y_K.is_finite()).unwrap();
    assert!(
        (last.y_K - 0.4).abs() < 1e-3 && (last.x_K - 0.6).abs() < 1e-3,
        "{last:?}"
    );
    eprintln!(
        "udp e2e: max |e_y| {max_err:.3e} m (sim {sim_err:.3e}); {}",
        s.text()
    );
}

#[test]
fn truth_plant_with_rig_sensors_and_modal_kalman_over_udp() {
    // The peer serves the truth plant (N = 3) through the rig's sensors:
    // y_S, x_K and the gauge in the v_1 field, velocities NaN (not
    // measured); the daemon's modal Kalman observer runs on them.
    let extra = "[controller]\nobserver = \"kalman_modal\"\ncage_inertia = \"energy\"\n\
                 horizon = 50\neta = 0.2\n[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\n\
                 seed = 7\n[safety]\nmax_deadline_misses = 1000\n";
    let dir = tmpdir("udp-truth");
    let cfg = config(&short_move_toml(47430, extra), &dir);
    let p = cfg.prepare().unwrap();
    assert_eq!(
        p.observer_delay, 0,
        "udp: no compensated delay unless configured"
    );
    let plant = SimPlant::of_config(&p).unwrap();
    assert!(!plant.full_state());
    let (s, rep) = with_peer(&cfg, &p, plant, vec![]);
    assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
    assert_eq!(
        s.counters.non_finite + s.counters.implausible,
        0,
        "{:?}",
        s.counters
    );
    assert_eq!(
        rep.non_finite_commands + rep.out_of_limit_commands,
        0,
        "{rep:?}"
    );
    let recs = read_telemetry(&dir);
    let tracking: Vec<_> = recs
        .iter()
        .filter(|r| r.k >= 0 && r.y_K.is_finite())
        .collect();
    assert!(tracking
        .iter()
        .all(|r| r.v_1_hat.is_finite() && r.y_S_dot_hat.is_finite()));
    let max_err = tracking
        .iter()
        .map(|r| (r.y_K - r.y_Kd).abs())
        .fold(0.0, f64::max);
    // The sensors' y_K (y_S + c2 · gauge) with the beam's higher modes in
    // the gauge: within 1 cm of the plan during the move, at rest within 1 mm.
    assert!(max_err < 1e-2, "udp truth max |e_y| {max_err}");
    let last = recs.iter().rev().find(|r| r.y_K.is_finite()).unwrap();
    assert!((last.y_S - 0.4).abs() < 1e-3, "{last:?}");
    eprintln!("udp truth/modal: max |e_y| {max_err:.3e} m; {}", s.text());
}

#[test]
fn injected_faults_within_budget_are_detected_and_ridden_through() {
    let faults = vec![
        Fault {
            kind: FaultKind::Drop,
            at: 80,
            count: 3,
        },
        Fault {
            kind: FaultKind::Nan,
            at: 120,
            count: 1,
        },
        Fault {
            kind: FaultKind::Crc,
            at: 160,
            count: 1,
        },
        Fault {
            kind: FaultKind::Replay,
            at: 200,
            count: 1,
        },
        Fault {
            kind: FaultKind::Burst(5),
            at: 240,
            count: 1,
        },
        Fault {
            kind: FaultKind::Version,
            at: 280,
            count: 1,
        },
        Fault {
            kind: FaultKind::Impossible,
            at: 320,
            count: 1,
        },
    ];
    let (s, rep, dir, _) = hil("udp-faults", 47410, "", faults);
    assert_eq!(s.final_state, RunState::Done, "{}", s.text());
    assert_eq!(rep.faults_injected, 9);
    let u = s.udp;
    assert!(u.missing >= 3, "dropped frames: {u:?}");
    assert!(u.bad_crc >= 1, "{u:?}");
    assert!(u.bad_format >= 1, "version: {u:?}");
    assert!(u.out_of_sequence >= 1, "replay: {u:?}");
    assert!(u.superseded >= 4, "burst: {u:?}");
    assert!(s.counters.non_finite >= 1, "NaN: {:?}", s.counters);
    assert!(s.counters.implausible >= 1, "impossible: {:?}", s.counters);
    let recs = read_telemetry(&dir);
    let seen = recs.iter().fold(0u32, |a, r| a | r.flags);
    for f in [
        flags::MISSING,
        flags::CRC,
        flags::FORMAT,
        flags::SEQUENCE,
        flags::BURST,
        flags::NON_FINITE,
        flags::IMPLAUSIBLE,
    ] {
        assert!(seen & f != 0, "flag {f:#x} never raised");
    }
}

#[test]
fn a_long_dropout_makes_a_controlled_stop_into_faulted() {
    // 30 dropped frames during the move > budget 5.
    let faults = vec![Fault {
        kind: FaultKind::Drop,
        at: 150,
        count: 30,
    }];
    let safety = "decel_y = 4.0\ndecel_x = 4.0\n";
    let (s, _rep, dir, _) = hil("udp-dropout", 47420, safety, faults);
    assert_ends(&s, RunState::Faulted, StopReason::BadCycles);
    let recs = read_telemetry(&dir);
    let first_stop = recs
        .iter()
        .position(|r| r.state == RunState::Stopping as u8)
        .unwrap();
    for w in recs[first_stop - 1..].windows(2) {
        assert!(
            (w[1].v_S - w[0].v_S).abs() <= 4.0 * 0.003 + 1e-12,
            "{:?}",
            w
        );
        assert!(
            (w[1].v_K - w[0].v_K).abs() <= 4.0 * 0.003 + 1e-12,
            "{:?}",
            w
        );
    }
    let last = recs.last().unwrap();
    assert_eq!((last.v_S, last.v_K), (0.0, 0.0));
    assert_eq!(last.state, RunState::Faulted as u8);
}

#[test]
fn a_bogus_maximal_sequence_and_peer_restarts_do_not_lock_the_peer_out() {
    // A frame with seq = 2^64 - 1, a restart announced by the peer
    // (FRAME_RESTART, ack = 0, seq from 1 again) and a restart it does not
    // announce: each would reject every later frame as out of sequence;
    // the daemon takes the sequence afresh and the move completes.
    let faults = ["maxseq@100", "restart@200", "silent-restart@300"]
        .map(|f| Fault::parse(f).unwrap())
        .to_vec();
    // A loaded machine drops frames next to a resync's out-of-sequence
    // cycles; the budget lets the run show the resync, not the load.
    let (s, rep, dir, _) = hil("udp-seq-reset", 47440, "max_bad_cycles = 20\n", faults);
    assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
    assert_eq!(rep.faults_injected, 3);
    let u = s.udp;
    assert_eq!(u.restarts, 1, "{u:?}");
    assert_eq!(u.resyncs, 2, "{u:?}");
    // Out of sequence for RESYNC_AFTER_CYCLES cycles each (the last one's
    // frame starts the sequence afresh), the cycles before it missing.
    let n = u64::from(rackfeederd::udp::RESYNC_AFTER_CYCLES);
    assert!(u.out_of_sequence >= 2 * n, "{u:?}");
    assert!(u.missing >= 2 * (n - 1), "{u:?}");
    assert!(s.counters.max_consecutive_bad < 5, "{:?}", s.counters);
    let recs = read_telemetry(&dir);
    let resets = recs
        .iter()
        .filter(|r| r.flags & flags::SEQUENCE_RESET != 0)
        .count();
    assert_eq!(resets, 3);
    let last = recs.iter().rev().find(|r| r.y_K.is_finite()).unwrap();
    assert!(
        (last.y_K - 0.4).abs() < 1e-3 && (last.x_K - 0.6).abs() < 1e-3,
        "{last:?}"
    );
}

/// The drive-lag estimate over UDP: the peer serves the truth plant with a
/// slower carriage drive (T_1y 0.024 s against the nominal 0.020 s) and
/// `controller.delay_steps` states the link's delay. With the loopback
/// peer's own delay stated (0 samples: the frame a cycle reads is the
/// plant's state after the last command) the model's T_1y ends near the
/// plant's; one sample too many shifts it by about t_s (3 ms), as the
/// estimate's docs say a wrong delay does.
#[test]
#[allow(non_snake_case)]
fn drive_lag_estimate_over_udp_with_the_links_delay_stated() {
    let T_1y = |delay: usize, port: u16| {
        let extra = format!(
            "[controller]\npreset = \"robust\"\ndelay_steps = {delay}\n\
             [controller.drive_lag]\nenabled = true\n\
             [plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\nseed = 7\n\
             [plant_params]\nT_1y = 0.024\n[safety]\nmax_deadline_misses = 1000\n"
        );
        let dir = tmpdir(&format!("udp-drive-lag-{delay}"));
        let toml = short_move_toml(port, &extra).replace(
            "waypoints = [[0.0, 0.45], [0.4, 0.6]]\ndwell = 0.3",
            "waypoints = [[0.0, 0.45], [0.4, 0.6], [0.0, 0.45]]\ndwell = 0.8",
        );
        let cfg = config(&toml, &dir);
        let p = cfg.prepare().unwrap();
        assert_eq!(p.observer_delay, delay);
        let plant = SimPlant::of_config(&p).unwrap();
        let (s, _) = with_peer(&cfg, &p, plant, vec![]);
        assert_ends(&s, RunState::Done, StopReason::TrajectoryEnd);
        let recs = read_telemetry(&dir);
        let last = recs.iter().rev().find(|r| r.k >= 0).unwrap();
        (p.params.T_1y, last.T_1y_model)
    };
    let (nominal, stated) = T_1y(0, 47460);
    let (_, one_late) = T_1y(1, 47470);
    eprintln!("udp drive lag: nominal {nominal}, delay 0 -> {stated}, delay 1 -> {one_late}");
    assert!((stated / 0.024 - 1.0).abs() < 0.05, "{stated}");
    assert!(
        ((stated - one_late) - 0.003).abs() < 0.001,
        "{stated} {one_late}"
    );
}
