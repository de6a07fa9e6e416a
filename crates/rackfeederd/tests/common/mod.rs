#![allow(dead_code)]
use rackfeederd::{DaemonConfig, RunOptions, RunState, StopReason, Summary};
use std::path::{Path, PathBuf};

/// A fresh temporary directory for one test.
pub fn tmpdir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rackfeederd-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A config from TOML text (paths relative to `dir`).
pub fn config(toml: &str, dir: &Path) -> DaemonConfig {
    DaemonConfig::from_toml_str(toml, dir).unwrap_or_else(|e| panic!("{e}"))
}

/// The first paper move, sim backend, telemetry in `dir`.
pub fn first_move_toml(extra: &str) -> String {
    format!(
        "[trajectory]\nsource = \"paper\"\nmoves = 1\n\n[telemetry]\npath = \"telemetry.csv\"\n\n{extra}\n"
    )
}

/// A fresh directory `name` and the config of the first paper move with
/// the sections `extra`.
pub fn first_move(name: &str, extra: &str) -> (PathBuf, DaemonConfig) {
    let dir = tmpdir(name);
    let cfg = config(&first_move_toml(extra), &dir);
    (dir, cfg)
}

/// A generous deadline budget for real-time runs: the test machine is
/// shared and not real-time.
pub const LAX_DEADLINES: &str = "[safety]\nmax_deadline_misses = 1000\n";

/// The run ended in `state` for `reason` (the summary printed otherwise).
pub fn assert_ends(s: &Summary, state: RunState, reason: StopReason) {
    assert_eq!(s.final_state, state, "{}", s.text());
    assert_eq!(s.stop_reason, reason, "{}", s.text());
}

pub fn read_telemetry(dir: &Path) -> Vec<rackfeederd::telemetry::Record> {
    let text = std::fs::read_to_string(dir.join("telemetry.csv")).unwrap();
    rackfeederd::telemetry::read_csv(&text).unwrap()
}

/// Quiet lockstep run, as fast as possible.
pub fn fast() -> RunOptions {
    RunOptions {
        fast: true,
        quiet: true,
        ..Default::default()
    }
}

/// Quiet real-time run without SCHED_FIFO / mlockall.
pub fn no_rt() -> RunOptions {
    RunOptions {
        no_rt: true,
        quiet: true,
        ..Default::default()
    }
}

/// Sections of the rig's sensors with the Kalman observer (design plant).
pub const KALMAN_RIG: &str =
    "[controller]\nobserver = \"kalman\"\n[plant]\nnoise = true\ndelay_steps = 1\nseed = 3\n";

/// Sections of the realistic case: the truth plant (three Ritz functions)
/// on the rig's sensors with noise and a delay, the modal Kalman observer,
/// the energy-consistent model, M = 50, eta = 0.2.
pub const MODAL_TRUTH: &str =
    "[controller]\nobserver = \"kalman_modal\"\ncage_inertia = \"energy\"\nhorizon = 50\n\
     eta = 0.2\n[plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\n\
     seed = 7\n";

/// The realistic case with today's best setting for it: the robust preset
/// (modal Kalman observer, energy-consistent model, blended target, M = 50,
/// eta = 0.5) on the truth plant and noisy, delayed rig sensors of
/// [`MODAL_TRUTH`].
pub const ROBUST_TRUTH: &str = "[controller]\npreset = \"robust\"\n[plant]\nkind = \"truth\"\n\
     modes = 3\nnoise = true\ndelay_steps = 1\nseed = 7\n";

/// A connection to the control socket at `path` (writer, reader), retried
/// for up to 10 s: the socket file appears at bind, before the daemon
/// listens (a connect in between is refused).
pub fn connect(
    path: &Path,
) -> (
    std::os::unix::net::UnixStream,
    std::io::BufReader<std::os::unix::net::UnixStream>,
) {
    let t0 = std::time::Instant::now();
    loop {
        if let Ok(s) = std::os::unix::net::UnixStream::connect(path) {
            let r = std::io::BufReader::new(s.try_clone().unwrap());
            return (s, r);
        }
        assert!(
            t0.elapsed() < std::time::Duration::from_secs(10),
            "no socket"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// One JSON-lines request on the control socket and its reply.
pub fn ask(
    s: &mut std::os::unix::net::UnixStream,
    r: &mut std::io::BufReader<std::os::unix::net::UnixStream>,
    line: &str,
) -> serde_json::Value {
    use std::io::{BufRead, Write};
    writeln!(s, "{line}").unwrap();
    let mut out = String::new();
    r.read_line(&mut out).unwrap();
    serde_json::from_str(&out).unwrap()
}
