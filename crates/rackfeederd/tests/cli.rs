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

/// Starts the daemon binary with `--no-rt --config cfg` (stderr piped).
fn spawn_daemon(cfg: &std::path::Path) -> std::process::Child {
    Command::new(D)
        .args(["--no-rt", "--config"])
        .arg(cfg)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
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
    let child = spawn_daemon(&cfg);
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

/// Starts the peer binary with `--udp`, `args` and `--config cfg`, and gives
/// it 100 ms to bind.
fn spawn_peer(args: &[&str], cfg: &std::path::Path) -> std::process::Child {
    let peer = Command::new(PEER)
        .arg("--udp")
        .args(args)
        .arg("--config")
        .arg(cfg)
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    peer
}

/// Waits for the peer binary to succeed; its report (stderr).
fn peer_report(peer: std::process::Child) -> String {
    let p = peer.wait_with_output().unwrap();
    let rep = String::from_utf8_lossy(&p.stderr).into_owned();
    assert!(p.status.success(), "peer: {rep}");
    rep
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
    let peer = spawn_peer(
        &[
            "--idle-timeout-ms",
            "500",
            "--max-duration",
            "20",
            "--fault",
            "crc@50",
            "--fault",
            "replay@60",
        ],
        &cfg,
    );
    let (out, err) = run_daemon(&["--no-rt"], &cfg);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("final state done"), "{err}");
    peer_report(peer);
    let recs = read_telemetry(&dir);
    let last = recs.iter().rev().find(|r| r.y_K.is_finite()).unwrap();
    assert!((last.y_K - 0.3).abs() < 1e-3, "{last:?}");
}

/// `--follow-orders`: the peer binary's cage carries the order's payload,
/// learnt from the daemon binary's order events; refused without orders.
#[test]
fn plant_sim_binary_follows_the_orders_payload() {
    use std::io::{BufRead, BufReader, Write};
    let dir = tmpdir("peerbin-orders");
    let sock = dir.join("rf.sock");
    let body = format!(
        "[trajectory]\nsource = \"waypoints\"\nwaypoints = [[0.5, 0.6]]\n\
         [io]\nbackend = \"udp\"\n[udp]\nbind = \"127.0.0.1:47450\"\npeer = \"127.0.0.1:47451\"\n\
         [control]\nsocket = \"{}\"\n[orders]\nenabled = true\ndwell_s = 0.2\n\
         [telemetry]\npath = \"telemetry.csv\"\n{LAX_DEADLINES}",
        sock.display()
    );
    let cfg = write_cfg(&dir, &body);
    let peer = spawn_peer(&["--follow-orders", "--max-duration", "30"], &cfg);
    let daemon = spawn_daemon(&cfg);
    let t0 = std::time::Instant::now();
    let s = loop {
        if let Ok(s) = std::os::unix::net::UnixStream::connect(&sock) {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "no socket");
        std::thread::sleep(Duration::from_millis(10));
    };
    s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let (mut w, mut r) = (s.try_clone().unwrap(), BufReader::new(s));
    let mut ask = |req: &str| {
        writeln!(w, "{req}").unwrap();
        let mut l = String::new();
        r.read_line(&mut l).unwrap();
        l
    };
    // The order goes out once the peer follows the events.
    while !ask(r#"{"cmd":"status"}"#).contains(r#""subscribers":1"#) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "peer never subscribed"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let r1 = ask(r#"{"cmd":"move","id":"a","to":[0.7,0.7],"payload_kg":4.25}"#);
    assert!(r1.contains(r#""ok":true"#), "{r1}");
    while !ask(r#"{"cmd":"order","id":"a"}"#).contains(r#""status":"done""#) {
        assert!(t0.elapsed() < Duration::from_secs(20), "order not done");
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(ask(r#"{"cmd":"stop"}"#).contains(r#""ok":true"#));
    let d = daemon.wait_with_output().unwrap();
    assert!(d.status.success(), "{}", String::from_utf8_lossy(&d.stderr));
    let rep = peer_report(peer);
    for want in [
        "followed_orders: true",
        "payloads: [(PayloadChange { payload_kg: 4.25, cycle: ",
    ] {
        assert!(rep.contains(want), "{want} not in: {rep}");
    }
    // Without orders in the config the option is refused, naming the file.
    let plain = write_cfg(&dir, "[trajectory]\nsource = \"paper\"\n");
    let out = Command::new(PEER)
        .args(["--udp", "--follow-orders", "--config"])
        .arg(&plain)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--follow-orders needs orders.enabled") && err.contains("daemon.toml"),
        "{err}"
    );
}
