//! The online adaptation in the daemon: the control socket's `status`
//! reports its estimate (the model's m_K, the last raw estimate, whether it
//! was accepted) while the sim backend runs in real time.

mod common;
use common::*;
use rackfeederd::{run, RunOptions, RunState};
use std::io::BufReader;
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

#[test]
#[allow(non_snake_case)]
fn status_reports_the_adaptations_estimate() {
    let dir = tmpdir("adapt-status");
    let sock = dir.join("ctl.sock");
    let extra = format!(
        "[controller]\npreset = \"robust\"\n[controller.adaptation]\nenabled = true\n\
         [plant]\nkind = \"truth\"\nmodes = 3\nnoise = true\ndelay_steps = 1\n\
         [plant_params]\nm_K = 9.0\n[control]\nsocket = \"{}\"\n\
         [run]\nexit_when_done = false\n{LAX_DEADLINES}",
        sock.display()
    );
    let cfg = config(&first_move_toml(&extra), &dir);
    let p = cfg.prepare().unwrap();
    let nominal = p.params.m_K;
    // The move, its 0.5 s window after arrival, and a margin.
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
    while !sock.exists() {
        assert!(t0.elapsed() < Duration::from_secs(5));
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut s = UnixStream::connect(&sock).unwrap();
    let mut r = BufReader::new(s.try_clone().unwrap());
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
