//! The binaries: --check, bad configs, SIGINT, and the plant-sim peer binary.

mod common;
use common::*;
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const D: &str = env!("CARGO_BIN_EXE_rackfeederd");
const PEER: &str = env!("CARGO_BIN_EXE_rackfeeder-plant-sim");

fn write_cfg(dir: &std::path::Path, body: &str) -> std::path::PathBuf {
    let p = dir.join("daemon.toml");
    std::fs::write(&p, body).unwrap();
    p
}

/// Runs the daemon binary with `args` and `--config cfg` to its end: its
/// output and its stderr as text.
fn run_daemon(args: &[&str], cfg: impl AsRef<std::ffi::OsStr>) -> (Output, String) {
    let out = Command::new(D)
        .args(args)
        .arg("--config")
        .arg(cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    (out, err)
}

#[test]
fn example_config_checks() {
    let ex = concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/daemon.toml");
    let (out, err) = run_daemon(&["--check"], ex);
    assert!(out.status.success(), "{err}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("config OK"));
}

#[test]
fn bad_configs_are_rejected_naming_key_and_value() {
    let dir = tmpdir("badcfg");
    let cases = [
        ("[rt]\nperiod_us = 0\n", "rt.period_us = 0"),
        ("[rt]\nspin_us = 5000\n", "rt.spin_us = 5000"),
        ("[rt]\npriority = 150\n", "rt.priority = 150"),
        ("[safety]\ndecel_y = -1.0\n", "safety.decel_y = -1"),
        (
            "[safety]\ndeadline_miss_window_s = -2.0\n",
            "safety.deadline_miss_window_s = -2",
        ),
        ("[controller]\nreference = \"later\"\n", "later"),
        ("[controller]\nhorizon = 0\n", "controller.horizon = 0"),
        ("[controller]\nscheduling = \"sometimes\"\n", "sometimes"),
        ("[controller]\nv_S_max = nan\n", "controller.v_S_max = NaN"),
        ("[params]\nm_K = -1.0\n", "params.m_K"),
        ("[params]\nbogus = 1.0\n", "params.bogus = 1"),
        ("[trajectory]\nmoves = 9\n", "trajectory.moves = 9"),
        (
            "[trajectory]\nsource = \"csv\"\ncsv = \"missing.csv\"\n",
            "trajectory.csv",
        ),
        (
            "[udp]\nbind = \"10.1.2.3:5000\"\n",
            "udp.bind = \"10.1.2.3:5000\"",
        ),
        ("[udp]\npeer = \"nonsense\"\n", "udp.peer = \"nonsense\""),
        ("[rt]\nperiod_ms = 3\n", "period_ms"),
        (
            "[telemetry]\nring_capacity = 1\n",
            "telemetry.ring_capacity = 1",
        ),
        ("[controller]\nobserver = \"magic\"\n", "magic"),
        ("[controller]\ncage_inertia = \"heavy\"\n", "heavy"),
        ("[plant]\nkind = \"toy\"\n", "toy"),
        ("[plant]\nkind = \"truth\"\nmodes = 9\n", "plant.modes = 9"),
        (
            "[controller]\nobserver = \"kalman\"\ndelay_steps = 17\n",
            "controller.delay_steps = 17",
        ),
        (
            "[controller]\nobserver = \"kalman_modal\"\n[plant]\ndelay_steps = 20\n",
            "plant.delay_steps = 20",
        ),
        ("[plant_params]\nm_K = -2.0\n", "plant_params.m_K"),
    ];
    for (body, needle) in cases {
        let cfg = write_cfg(&dir, body);
        let (out, err) = run_daemon(&["--check"], &cfg);
        assert_eq!(out.status.code(), Some(2), "{body:?} was accepted: {err}");
        assert!(
            err.contains(needle),
            "{body:?}: message {err:?} does not name {needle:?}"
        );
    }
}

#[test]
fn sigint_makes_a_controlled_stop_flushes_and_exits_zero() {
    let dir = tmpdir("sigint");
    let cfg = write_cfg(
        &dir,
        &format!("[telemetry]\npath = \"telemetry.csv\"\n{LAX_DEADLINES}"),
    );
    let child = Command::new(D)
        .args(["--no-rt", "--config"])
        .arg(&cfg)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: plain kill(2) on our own child.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("stop reason: signal"), "{err}");
    assert!(err.contains("wake-up lateness"), "{err}");
    let recs = read_telemetry(&dir);
    assert!(recs.len() > 300, "{} records", recs.len());
    let last = recs.last().unwrap();
    assert_eq!((last.v_S, last.v_K), (0.0, 0.0));
    assert_eq!(last.state, rackfeederd::RunState::Done as u8);
}

#[test]
fn plant_sim_binary_serves_a_short_move() {
    let dir = tmpdir("peerbin");
    let cfg = write_cfg(
        &dir,
        "[trajectory]\nsource = \"waypoints\"\nwaypoints = [[0.0, 0.45], [0.3, 0.5]]\ndwell = 0.2\n\
         [io]\nbackend = \"udp\"\n[udp]\nbind = \"127.0.0.1:47430\"\npeer = \"127.0.0.1:47431\"\n\
         [telemetry]\npath = \"telemetry.csv\"\n[safety]\nmax_deadline_misses = 1000\n",
    );
    let peer = Command::new(PEER)
        .args([
            "--udp",
            "--idle-timeout-ms",
            "500",
            "--max-duration",
            "20",
            "--fault",
            "crc@50",
            "--fault",
            "replay@60",
            "--config",
        ])
        .arg(&cfg)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let (out, err) = run_daemon(&["--no-rt"], &cfg);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("final state done"), "{err}");
    let p = peer.wait_with_output().unwrap();
    assert!(
        p.status.success(),
        "peer: {}",
        String::from_utf8_lossy(&p.stderr)
    );
    let recs = read_telemetry(&dir);
    let last = recs.iter().rev().find(|r| r.y_K.is_finite()).unwrap();
    assert!((last.y_K - 0.3).abs() < 1e-3, "{last:?}");
}
