//! CSV export/import: bit-exact round trip and error reporting.

// Index loops mirror the sample/channel indices of the checks.
#![allow(clippy::needless_range_loop)]

use rf_traj::{
    from_csv_str, paper_scenario, plan_moves, read_csv, to_csv_string, write_csv, Dwell, Limits,
    TrajError, Trajectory, CSV_COLUMNS,
};

fn awkward() -> Trajectory {
    // Values without short decimal forms, a negative coordinate and -0.0.
    let wp = [
        [-0.0, 0.1 + 0.2],
        [1.0 / 3.0, 1.234_567_890_123_456_7],
        [-0.7, 0.3],
        [-0.7, 0.3],
    ];
    let lim = Limits::new(1.9, 5.5, 55.5, 1.3, 4.4, 44.4).unwrap();
    plan_moves(
        &wp,
        &lim,
        Dwell::Each(vec![0.1, 0.2 / 3.0, 0.0, 0.3]),
        0.001,
    )
    .unwrap()
}

fn assert_bits_eq(a: &Trajectory, b: &Trajectory) {
    assert_eq!(a.ts.to_bits(), b.ts.to_bits());
    assert_eq!(a.len(), b.len());
    for k in 0..a.len() {
        assert_eq!(a.t[k].to_bits(), b.t[k].to_bits(), "t[{k}]");
        for i in 0..6 {
            assert_eq!(a.y[k][i].to_bits(), b.y[k][i].to_bits(), "y[{k}][{i}]");
        }
        for i in 0..3 {
            assert_eq!(a.x[k][i].to_bits(), b.x[k][i].to_bits(), "x[{k}][{i}]");
        }
    }
}

#[test]
fn round_trip_is_bit_exact() {
    for traj in [paper_scenario(1.8, 0.003).unwrap(), awkward()] {
        let s = to_csv_string(&traj);
        let back = from_csv_str(&s).unwrap();
        assert_bits_eq(&traj, &back);
        // The plan (moves, start, duration, limits, bindings) survives too.
        assert_eq!(traj.plan, back.plan);
        // Writing again gives the same text.
        assert_eq!(s, to_csv_string(&back));
        // Through the io traits.
        let mut buf = Vec::new();
        write_csv(&traj, &mut buf).unwrap();
        assert_eq!(buf, s.as_bytes());
        let again = read_csv(&buf[..]).unwrap();
        assert_bits_eq(&traj, &again);
    }
}

#[test]
fn header_and_metadata_layout() {
    let traj = paper_scenario(1.8, 0.003).unwrap();
    let s = to_csv_string(&traj);
    let lines: Vec<&str> = s.lines().collect();
    assert_eq!(lines[0], "# rackfeeder-trajectory version=1");
    assert!(lines[1].starts_with("# sampling ts=0.003 duration="));
    assert_eq!(
        lines[2],
        "# limits v_y=2.0 a_y=6.0 j_y=60.0 v_x=1.5 a_x=6.0 j_x=60.0"
    );
    assert_eq!(lines[3], "# start y=0.0 x=0.45");
    assert!(lines[4]
        .starts_with("# move t_start=1.0 t_end=2.845703125 y_from=0.0 x_from=0.45 y_to=1.5 x_to="));
    assert!(lines[4].ends_with(" binding=v_y"));
    assert_eq!(lines[8], CSV_COLUMNS.join(","));
    assert_eq!(lines[8], "t,y,y1,y2,y3,y4,y5,x,x1,x2");
    assert_eq!(lines[9], "0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.45,0.0,0.0");
    assert_eq!(lines.len(), 9 + traj.len());
}

/// Drops every comment line: a plain CSV.
fn plain(s: &str) -> String {
    s.lines()
        .filter(|l| !l.starts_with('#'))
        .map(|l| format!("{l}\n"))
        .collect()
}

#[test]
fn plain_csv_without_metadata() {
    let traj = awkward();
    let back = from_csv_str(&plain(&to_csv_string(&traj))).unwrap();
    assert!(back.plan.is_none());
    assert!(back.moves().is_empty());
    assert_eq!(back.ts, traj.t[1] - traj.t[0]);
    for k in 0..traj.len() {
        assert_eq!(back.y[k], traj.y[k]);
    }
    // Interpolating evaluator: exact at samples, held beyond the ends.
    assert_eq!(back.eval_y(back.t[17]), traj.y[17]);
    let mid = back.eval_x(0.5 * (back.t[300] + back.t[301]));
    for i in 0..3 {
        assert!((mid[i] - 0.5 * (traj.x[300][i] + traj.x[301][i])).abs() < 1e-12);
    }
    assert_eq!(back.eval_y(1e6), *traj.y.last().unwrap());
    assert_eq!(back.y_at_index(10 * back.len()), *traj.y.last().unwrap());
    // Whitespace, CRLF and free comments are tolerated.
    let s = "# made by hand\r\n t , y,y1,y2,y3,y4,y5,x,x1,x2\r\n0, 1,0,0,0,0,0, 2,0,0\r\n\r\n0.5,1,0,0,0,0,0,2,0,0\r\n# trailing note\n";
    let t = from_csv_str(s).unwrap();
    assert_eq!(t.ts, 0.5);
    assert_eq!(t.len(), 2);
}

fn expect_csv_err(s: &str, line: usize, column: Option<&str>, needle: &str) {
    match from_csv_str(s) {
        Err(TrajError::Csv {
            line: l,
            column: c,
            message,
        }) => {
            assert_eq!(l, line, "{message}");
            assert_eq!(c.as_deref(), column, "{message}");
            assert!(message.contains(needle), "{message:?} lacks {needle:?}");
            let shown = TrajError::Csv {
                line: l,
                column: c,
                message,
            }
            .to_string();
            assert!(shown.contains(&format!("line {line}")), "{shown}");
            if let Some(col) = column {
                assert!(shown.contains(&format!("column {col}")), "{shown}");
            }
        }
        other => panic!("expected a CSV error at line {line}, got {other:?}"),
    }
}

const H: &str = "t,y,y1,y2,y3,y4,y5,x,x1,x2\n";

#[test]
fn malformed_files_name_line_and_column() {
    let ok = "0.0,0,0,0,0,0,0,0,0,0\n";
    expect_csv_err("", 1, None, "no header");
    expect_csv_err("# only a comment\n", 1, None, "no header");
    expect_csv_err(H, 1, None, "no data rows");
    expect_csv_err("t,y,y1,y2,y3,y4,y5,x,x1\n", 1, None, "header has 9 columns");
    expect_csv_err("t,y,y1,y2,y3,y4,y6,x,x1,x2\n", 1, Some("y5"), "\"y6\"");
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,abc,0,0,0,0,0\n"),
        3,
        Some("y3"),
        "\"abc\"",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,0,0,0\n"),
        3,
        None,
        "9 fields",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,0,0,0,0,0\n"),
        3,
        None,
        "11 fields",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,0,NaN,0,0\n"),
        3,
        Some("x"),
        "non-finite",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,inf,0,0,0\n"),
        3,
        Some("y5"),
        "non-finite",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,0,0,0,\n"),
        3,
        Some("x2"),
        "cannot parse",
    );
    expect_csv_err(
        &format!("{H}{ok}0.1,0,0,0,0,0,0,0,0,0\n0.25,0,0,0,0,0,0,0,0,0\n"),
        4,
        Some("t"),
        "non-uniform",
    );
    expect_csv_err(
        &format!("{H}{ok}0.0,0,0,0,0,0,0,0,0,0\n"),
        3,
        Some("t"),
        "does not increase",
    );
    expect_csv_err(&format!("{H}{ok}"), 2, Some("t"), "single row");
    expect_csv_err(
        &format!("# sampling ts=0.2 duration=0.1\n{H}{ok}0.1,0,0,0,0,0,0,0,0,0\n"),
        4,
        Some("t"),
        "non-uniform",
    );
    // Metadata.
    expect_csv_err(
        &format!("# rackfeeder-trajectory version=2\n{H}{ok}"),
        1,
        Some("version"),
        "unsupported",
    );
    expect_csv_err(
        &format!("# sampling ts=0 duration=1\n{H}{ok}"),
        1,
        Some("ts"),
        "> 0",
    );
    expect_csv_err(
        &format!("# sampling ts=0.1\n{H}{ok}"),
        1,
        Some("duration"),
        "missing",
    );
    expect_csv_err(
        &format!("# sampling ts=0.1 duration=x\n{H}{ok}"),
        1,
        Some("duration"),
        "cannot parse",
    );
    expect_csv_err(
        &format!("# limits v_y=2 a_y=6 j_y=-60 v_x=1.5 a_x=6 j_x=60\n{H}{ok}"),
        1,
        Some("j_y"),
        "invalid limit",
    );
    expect_csv_err(
        &format!("# start y=0 x=0 z=1\n{H}{ok}"),
        1,
        Some("z"),
        "unknown key",
    );
    expect_csv_err(
        &format!("# start y=0 y=0\n{H}{ok}"),
        1,
        Some("y"),
        "duplicate",
    );
}

#[test]
fn samples_must_agree_with_move_metadata() {
    let traj = paper_scenario(1.8, 0.003).unwrap();
    let s = to_csv_string(&traj);
    let mut lines: Vec<String> = s.lines().map(str::to_owned).collect();
    // Perturb y2 of the sample at t ≈ 1.5 s (line numbers are 1-based).
    let k = 500;
    let li = 9 + k;
    let mut f: Vec<String> = lines[li].split(',').map(str::to_owned).collect();
    let v: f64 = f[3].parse().unwrap();
    f[3] = format!("{:?}", v + 1e-3);
    lines[li] = f.join(",");
    let edited = lines.join("\n");
    expect_csv_err(&edited, li + 1, Some("y2"), "disagrees");
    // A move that does not join up.
    let mut lines: Vec<String> = s.lines().map(str::to_owned).collect();
    lines[5] = lines[5].replace("y_from=1.5", "y_from=1.25");
    expect_csv_err(&lines.join("\n"), 4, None, "inconsistent metadata");
    // An unknown binding name.
    let lines: Vec<String> = s
        .lines()
        .map(|l| l.replacen("binding=v_y", "binding=v_z", 1))
        .collect();
    expect_csv_err(&lines.join("\n"), 5, Some("binding"), "unknown limit");
}

#[test]
fn io_errors_are_reported() {
    struct Failing;
    impl std::io::Write for Failing {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::Error::other("disk full"))
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }
    let traj = paper_scenario(1.8, 0.003).unwrap();
    assert!(matches!(write_csv(&traj, Failing), Err(TrajError::Io(_))));
    let bytes = b"t,y,y1,y2,y3,y4,y5,x,x1,x2\n0,\xff,0,0,0,0,0,0,0,0\n";
    match read_csv(&bytes[..]) {
        Err(TrajError::Csv { line: 2, .. }) => {}
        other => panic!("{other:?}"),
    }
}
