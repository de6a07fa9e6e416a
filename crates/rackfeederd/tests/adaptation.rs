//! The online adaptation in the daemon: the control socket's `status`
//! reports its estimate (the model's m_K, the last raw estimate, whether it
//! was accepted) while the sim backend runs in real time.

mod common;
use common::*;
use rackfeederd::{run, RunOptions, RunState};
use std::io::BufReader;
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

/// A daemon running the first move in real time (its first cycle done): its directory, the
/// prepared config, the run's thread, a connection to its control socket
/// (writer, reader), the start time and how long it runs (the move, 0.5 s
/// after arrival and a margin) \[s\].
type Running = (
    std::path::PathBuf,
    rackfeederd::config::Prepared,
    std::thread::JoinHandle<rackfeederd::Summary>,
    UnixStream,
    BufReader<UnixStream>,
    Instant,
    f64,
);

/// Row 3d with `sections` on the noisy, delayed truth plant N = 3 with
/// `plant_params`.
fn start(name: &str, sections: &str, plant_params: &str) -> Running {
    let dir = tmpdir(name);
    let sock = dir.join("ctl.sock");
    let extra = format!(
        "[controller]\npreset = \"robust\"\n{sections}\
         [plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\n\
         [plant_params]\n{plant_params}[control]\nsocket = \"{}\"\n\
         [run]\nexit_when_done = false\n{LAX_DEADLINES}",
        sock.display()
    );
    let cfg = config(&first_move_toml(&extra), &dir);
    let p = cfg.prepare().unwrap();
    let seconds = p.traj.duration() + 3.0;
    let h = std::thread::spawn(move || {
        run(
            &cfg,
            &RunOptions {
                max_duration: Some(Duration::from_secs_f64(seconds)),
                ..no_rt()
            },
        )
        .unwrap()
    });
    let t0 = Instant::now();
    let (mut s, mut r) = connect(&sock);
    // The socket is up before the first cycle has published its state.
    while ask(&mut s, &mut r, r#"{"cmd":"status"}"#)["cycles"] == 0 {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(5));
    }
    (dir, p, h, s, r, t0, seconds)
}

#[test]
#[allow(non_snake_case)]
fn status_reports_the_adaptations_estimate() {
    let (dir, p, h, mut s, mut r, t0, seconds) = start(
        "adapt-status",
        "[controller.adaptation]\nenabled = true\n",
        "m_K = 9.0\n",
    );
    let nominal = p.params.m_K;
    let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
    let a = &st["adaptation"];
    assert_eq!(a["enabled"], true, "{st}");
    assert_eq!(a["last"], "none", "{st}");
    assert!(a["m_K_raw"].is_null(), "NaN before any estimate: {st}");
    assert_eq!(a["m_K_model"].as_f64(), Some(nominal), "{st}");
    // Until the move's window has closed.
    let st = loop {
        let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
        if st["adaptation"]["last"] != "none" {
            break st;
        }
        assert!(t0.elapsed() < Duration::from_secs_f64(seconds), "{st}");
        std::thread::sleep(Duration::from_millis(20));
    };
    let a = &st["adaptation"];
    assert_eq!(a["last"], "accepted", "{st}");
    assert_eq!(
        (a["accepted"].as_u64(), a["fallbacks"].as_u64()),
        (Some(1), Some(0))
    );
    let raw = a["m_K_raw"].as_f64().unwrap();
    assert!(raw > nominal, "towards the plant's heavier cage: {st}");
    assert_eq!(a["m_K_model"].as_f64(), Some(raw), "{st}");
    let summary = h.join().unwrap();
    assert_eq!(summary.final_state, RunState::Done, "{}", summary.text());
    // The telemetry says the same.
    let last = read_telemetry(&dir).pop().unwrap();
    assert_eq!((last.adapt, last.m_K_raw, last.m_K_model), (1, raw, raw));
}

/// The drive-lag estimate in `status` while the sim backend runs in real
/// time: the model's lags start nominal and, after the move has settled,
/// take the estimate of the plant's slower carriage drive; the telemetry
/// says the same.
#[test]
#[allow(non_snake_case)]
fn status_reports_the_drive_lag_estimate() {
    let (dir, p, h, mut s, mut r, t0, seconds) = start(
        "drive-lag-status",
        "[controller.drive_lag]\nenabled = true\n",
        "T_1y = 0.024\n",
    );
    let (T_1y, T_1x) = (p.params.T_1y, p.params.T_1x);
    let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
    let l = &st["drive_lag"];
    assert_eq!(l["enabled"], true, "{st}");
    assert_eq!(l["updates"], 0, "{st}");
    assert_eq!(
        (l["T_1y_model"].as_f64(), l["T_1x_model"].as_f64()),
        (Some(T_1y), Some(T_1x)),
        "{st}"
    );
    let st = loop {
        let st = ask(&mut s, &mut r, r#"{"cmd":"status"}"#);
        if st["drive_lag"]["updates"] != 0 {
            break st;
        }
        assert!(t0.elapsed() < Duration::from_secs_f64(seconds), "{st}");
        std::thread::sleep(Duration::from_millis(20));
    };
    let l = &st["drive_lag"];
    assert_eq!(l["updates"], 1, "{st}");
    assert_eq!(l["T_1y_valid"], true, "{st}");
    let (model, raw) = (
        l["T_1y_model"].as_f64().unwrap(),
        l["T_1y_raw"].as_f64().unwrap(),
    );
    assert!(
        (model - 0.024).abs() < 0.25 * (T_1y - 0.024).abs(),
        "towards the plant's slower drive: {st}"
    );
    assert!((raw - model).abs() < 0.05 * model, "{st}");
    let summary = h.join().unwrap();
    assert_eq!(summary.final_state, RunState::Done, "{}", summary.text());
    let last = read_telemetry(&dir).pop().unwrap();
    assert_eq!(last.T_1y_model.to_bits(), model.to_bits());
}
