//! Open-loop command playback (`trajectory.source = "commands"`): an
//! identification experiment run by the daemon, and bad command files.
#![allow(non_snake_case)] // the paper's symbols (v_S, v_K)

mod common;
use common::*;
use rackfeederd::{run, RunState};
use std::fmt::Write as _;

const TS: f64 = 0.003;

/// Steps on both axes: v_S 0.2 m/s for 100 periods, then 0; v_K −0.1 m/s for
/// 50 periods, then 0; 300 rows in all.
fn steps_csv() -> (String, Vec<[f64; 2]>) {
    let mut text = String::from("# a step experiment\nt,v_S,v_K,segment\n");
    let mut rows = Vec::new();
    for k in 0..300 {
        let v_S = if k < 100 { 0.2 } else { 0.0 };
        let v_K = if k < 50 { -0.1 } else { 0.0 };
        writeln!(text, "{},{v_S},{v_K},0", k as f64 * TS).unwrap();
        rows.push([v_S, v_K]);
    }
    (text, rows)
}

fn commands_toml(extra: &str) -> String {
    format!(
        "[trajectory]\nsource = \"commands\"\ncsv = \"cmds.csv\"\nstart = [0.0, 0.9]\n\n\
         [telemetry]\npath = \"telemetry.csv\"\n\n{extra}\n"
    )
}

#[test]
fn the_daemon_plays_commands_open_loop() {
    let dir = tmpdir("openloop");
    let (text, rows) = steps_csv();
    std::fs::write(dir.join("cmds.csv"), text).unwrap();
    let cfg = config(&commands_toml(""), &dir);
    let s = run(&cfg, &fast()).unwrap();
    assert_eq!(s.final_state, RunState::Done);
    let tel = read_telemetry(&dir);
    let played: Vec<[f64; 2]> = tel
        .iter()
        .filter(|r| r.k >= 0)
        .map(|r| [r.v_S, r.v_K])
        .collect();
    assert_eq!(played, rows, "the commands are sent bit for bit, in order");
    // The plant followed them: the carriage lag (9) integrates to
    // 0.2 m/s · 0.3 s = 60 mm once it has settled, the cage moved 15 mm down.
    let last = tel.last().unwrap();
    assert!((last.y_S - 0.06).abs() < 1e-3, "{last:?}");
    assert!((last.x_K - (0.9 - 0.015)).abs() < 1e-3, "{last:?}");
}

#[test]
fn bad_command_files_are_rejected_naming_the_line() {
    let dir = tmpdir("openloop-bad");
    let mut down = String::from("t,v_S,v_K\n");
    for k in 0..200 {
        writeln!(down, "{},0,-2.0", k as f64 * TS).unwrap();
    }
    let cases: [(&str, &str); 6] = [
        ("t,v_S\n0,0\n", "no column \"v_K\""),
        ("t,v_S,v_K\n0,0,0\n0.004,0,0\n", "line 3: t = 0.004"),
        ("t,v_S,v_K\n0,0,0\n0.003,nan,0\n", "line 3, column v_S"),
        ("t,v_S,v_K\n0,9.0,0\n", "exceed controller.v_S_max"),
        (&down, "off the beam"),
        ("t,v_S,v_K\n", "no command rows"),
    ];
    for (body, needle) in cases {
        std::fs::write(dir.join("cmds.csv"), body).unwrap();
        let cfg = config(&commands_toml(""), &dir);
        let e = cfg
            .prepare()
            .err()
            .unwrap_or_else(|| panic!("{body:?} accepted"));
        let msg = e.to_string();
        assert!(
            msg.contains("trajectory.csv") && msg.contains(needle),
            "{body:?}: {msg}"
        );
    }
}
