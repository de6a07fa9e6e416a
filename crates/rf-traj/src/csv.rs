//! A small, dependency-free CSV format for sampled trajectories.
//!
//! Layout (see `docs/trajectory.md` for the full description):
//!
//! ```text
//! # rackfeeder-trajectory version=1
//! # sampling ts=0.003 duration=12.382...
//! # limits v_y=2.0 a_y=6.0 j_y=60.0 v_x=1.5 a_x=6.0 j_x=60.0
//! # start y=0.0 x=0.45
//! # move t_start=1.0 t_end=2.845... y_from=0.0 x_from=0.45 y_to=1.5 x_to=1.53 binding=v_y
//! #   shaper 0.27@0.0 0.5@0.17 0.23@0.34      (a shaped move only: amplitude@delay [s])
//! t,y,y1,y2,y3,y4,y5,x,x1,x2
//! 0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.45,0.0,0.0
//! ...
//! ```
//!
//! Numbers are written in Rust's shortest round-trip representation, so a
//! write/read cycle is bit-exact. Lines starting with `#` are comments; the
//! metadata comments above (all optional) are recognised before the header.
//! With `start`/`move` metadata the reader rebuilds the analytic plan and
//! checks that every sample agrees with it.

use std::fmt::Write as _;
use std::io::{BufRead, BufReader, BufWriter, Read, Write};

use crate::limits::{Binding, Limits, LIMIT_FIELDS};
use crate::plan::{min_move_time, Move, Plan};
use crate::trajectory::GRID_TOLERANCE;
use crate::{Shaper, TrajError, Trajectory};

/// The header line's column names, in order.
pub const CSV_COLUMNS: [&str; 10] = ["t", "y", "y1", "y2", "y3", "y4", "y5", "x", "x1", "x2"];

/// The format version written to and accepted from the first comment line.
pub const CSV_VERSION: u32 = 1;

/// Relative tolerance when checking samples against move metadata.
const PLAN_TOLERANCE: f64 = 1e-9;

fn row(out: &mut String, t: f64, y: &[f64; 6], x: &[f64; 3]) {
    out.clear();
    let _ = write!(out, "{t:?}");
    for v in y.iter().chain(x) {
        let _ = write!(out, ",{v:?}");
    }
    out.push('\n');
}

/// Writes `traj` as CSV to `w` (buffered internally).
pub fn write_csv<W: Write>(traj: &Trajectory, w: W) -> Result<(), TrajError> {
    let mut w = BufWriter::new(w);
    writeln!(w, "# rackfeeder-trajectory version={CSV_VERSION}")?;
    writeln!(
        w,
        "# sampling ts={:?} duration={:?}",
        traj.ts,
        traj.duration()
    )?;
    if let Some(p) = &traj.plan {
        if let Some(l) = p.limits() {
            let mut s = String::from("# limits");
            for (k, v) in LIMIT_FIELDS.iter().zip(l.as_array()) {
                let _ = write!(s, " {k}={v:?}");
            }
            writeln!(w, "{s}")?;
        }
        let s = p.start();
        writeln!(w, "# start y={:?} x={:?}", s[0], s[1])?;
        for m in p.moves() {
            writeln!(
                w,
                "# move t_start={:?} t_end={:?} y_from={:?} x_from={:?} y_to={:?} x_to={:?} binding={}",
                m.t_start,
                m.t_end,
                m.from[0],
                m.from[1],
                m.to[0],
                m.to[1],
                m.binding.map_or("none", |b| b.field())
            )?;
            if let Some(sh) = &m.shaper {
                let mut line = String::from("#   shaper");
                for (a, d) in sh.impulses() {
                    let _ = write!(line, " {a:?}@{d:?}");
                }
                writeln!(w, "{line}")?;
            }
        }
    }
    writeln!(w, "{}", CSV_COLUMNS.join(","))?;
    let mut buf = String::with_capacity(256);
    for k in 0..traj.len() {
        row(&mut buf, traj.t[k], &traj.y[k], &traj.x[k]);
        w.write_all(buf.as_bytes())?;
    }
    w.flush()?;
    Ok(())
}

/// `traj` as a CSV string.
pub fn to_csv_string(traj: &Trajectory) -> String {
    let mut v = Vec::new();
    write_csv(traj, &mut v).expect("writing to a Vec cannot fail");
    String::from_utf8(v).expect("the CSV writer emits UTF-8")
}

/// Parses `key=value` tokens; `keys` must all be present exactly once.
/// Returns the values in the order of `keys` and the optional extra string
/// keys requested by `optional`.
fn parse_kv(
    line: usize,
    tokens: &[&str],
    keys: &[&str],
    optional: &[&str],
) -> Result<(Vec<f64>, Vec<Option<String>>), TrajError> {
    let mut vals: Vec<Option<f64>> = vec![None; keys.len()];
    let mut opts: Vec<Option<String>> = vec![None; optional.len()];
    for tok in tokens {
        let (k, v) = tok.split_once('=').ok_or_else(|| {
            TrajError::csv(line, None, format!("expected key=value, found {tok:?}"))
        })?;
        if let Some(i) = keys.iter().position(|x| *x == k) {
            if vals[i].is_some() {
                return Err(TrajError::csv(line, Some(k), "duplicate key"));
            }
            let x = parse_number(line, k, v)?;
            vals[i] = Some(x);
        } else if let Some(i) = optional.iter().position(|x| *x == k) {
            opts[i] = Some(v.to_owned());
        } else {
            return Err(TrajError::csv(
                line,
                Some(k),
                format!("unknown key (expected {keys:?})"),
            ));
        }
    }
    let mut out = Vec::with_capacity(keys.len());
    for (k, v) in keys.iter().zip(vals) {
        out.push(v.ok_or_else(|| TrajError::csv(line, Some(k), "missing"))?);
    }
    Ok((out, opts))
}

fn parse_number(line: usize, column: &str, text: &str) -> Result<f64, TrajError> {
    let v: f64 = text.trim().parse().map_err(|_| {
        TrajError::csv(
            line,
            Some(column),
            format!("cannot parse {:?} as a number", text.trim()),
        )
    })?;
    if !v.is_finite() {
        return Err(TrajError::csv(
            line,
            Some(column),
            format!("non-finite value {v}"),
        ));
    }
    Ok(v)
}

#[derive(Default)]
struct Meta {
    ts: Option<(usize, f64)>,
    duration: Option<f64>,
    limits: Option<(usize, Limits)>,
    start: Option<(usize, [f64; 2])>,
    moves: Vec<(usize, Move, bool)>,
}

fn parse_meta(line: usize, text: &str, meta: &mut Meta) -> Result<(), TrajError> {
    let tokens: Vec<&str> = text.split_whitespace().collect();
    let Some((&kind, rest)) = tokens.split_first() else {
        return Ok(());
    };
    let dup = |what: &str| {
        Err(TrajError::csv(
            line,
            None,
            format!("duplicate '# {what}' line"),
        ))
    };
    match kind {
        "rackfeeder-trajectory" => {
            let (v, _) = parse_kv(line, rest, &["version"], &[])?;
            if v[0] != CSV_VERSION as f64 {
                return Err(TrajError::csv(
                    line,
                    Some("version"),
                    format!(
                        "unsupported format version {} (this reader knows {CSV_VERSION})",
                        v[0]
                    ),
                ));
            }
        }
        "sampling" => {
            if meta.ts.is_some() {
                return dup("sampling");
            }
            let (v, _) = parse_kv(line, rest, &["ts", "duration"], &[])?;
            if v[0] <= 0.0 {
                return Err(TrajError::csv(
                    line,
                    Some("ts"),
                    format!("ts = {} must be > 0", v[0]),
                ));
            }
            if v[1] < 0.0 {
                return Err(TrajError::csv(
                    line,
                    Some("duration"),
                    format!("duration = {} must be >= 0", v[1]),
                ));
            }
            meta.ts = Some((line, v[0]));
            meta.duration = Some(v[1]);
        }
        "limits" => {
            if meta.limits.is_some() {
                return dup("limits");
            }
            let (v, _) = parse_kv(line, rest, &LIMIT_FIELDS, &[])?;
            let l =
                Limits::from_array([v[0], v[1], v[2], v[3], v[4], v[5]]).map_err(|e| match e {
                    TrajError::InvalidLimit { field, value } => TrajError::csv(
                        line,
                        Some(field),
                        format!("invalid limit {value}: must be > 0"),
                    ),
                    other => other,
                })?;
            meta.limits = Some((line, l));
        }
        "start" => {
            if meta.start.is_some() {
                return dup("start");
            }
            let (v, _) = parse_kv(line, rest, &["y", "x"], &[])?;
            meta.start = Some((line, [v[0], v[1]]));
        }
        "move" => {
            let keys = ["t_start", "t_end", "y_from", "x_from", "y_to", "x_to"];
            let (v, opt) = parse_kv(line, rest, &keys, &["binding"])?;
            let (binding, known) = match opt[0].as_deref() {
                None => (None, false),
                Some("none") => (None, true),
                Some(f) => (
                    Some(Binding::from_field(f).ok_or_else(|| {
                        TrajError::csv(
                            line,
                            Some("binding"),
                            format!(
                                "unknown limit {f:?} (expected one of {LIMIT_FIELDS:?} or none)"
                            ),
                        )
                    })?),
                    true,
                ),
            };
            let m = Move {
                t_start: v[0],
                t_end: v[1],
                from: [v[2], v[3]],
                to: [v[4], v[5]],
                binding,
                shaper: None,
            };
            meta.moves.push((line, m, known));
        }
        "shaper" => {
            let Some((_, m, _)) = meta.moves.last_mut() else {
                return Err(TrajError::csv(
                    line,
                    None,
                    "'# shaper' before any '# move' line",
                ));
            };
            if m.shaper.is_some() {
                return dup("shaper");
            }
            let mut impulses = Vec::with_capacity(rest.len());
            for tok in rest {
                let pair = tok
                    .split_once('@')
                    .and_then(|(a, d)| Some((a.parse::<f64>().ok()?, d.parse::<f64>().ok()?)));
                impulses.push(pair.ok_or_else(|| {
                    TrajError::csv(
                        line,
                        Some("shaper"),
                        format!("expected amplitude@delay, found {tok:?}"),
                    )
                })?);
            }
            let sh = Shaper::new(&impulses)
                .map_err(|e| TrajError::csv(line, Some("shaper"), e.to_string()))?;
            m.shaper = Some(sh);
        }
        _ => {} // a free comment
    }
    Ok(())
}

/// Reads a trajectory written by [`write_csv`] (or any file with the header
/// `t,y,y1,y2,y3,y4,y5,x,x1,x2` and uniformly spaced `t`).
///
/// Errors name the 1-based line and, where it applies, the column: malformed
/// or missing header, wrong field count, unparsable or non-finite numbers,
/// non-uniform `t`, invalid metadata, samples disagreeing with the metadata.
pub fn read_csv<R: Read>(r: R) -> Result<Trajectory, TrajError> {
    let reader = BufReader::new(r);
    let mut meta = Meta::default();
    let mut header_seen = false;
    let mut t = Vec::new();
    let mut y = Vec::new();
    let mut x = Vec::new();
    let mut lines_of_rows = Vec::new();
    let mut last_line = 0;
    for (i, line) in reader.lines().enumerate() {
        let n = i + 1;
        last_line = n;
        let line = line.map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidData => TrajError::csv(n, None, "not valid UTF-8"),
            _ => TrajError::Io(e),
        })?;
        let text = line.trim();
        if text.is_empty() {
            continue;
        }
        if let Some(c) = text.strip_prefix('#') {
            if !header_seen {
                parse_meta(n, c, &mut meta)?;
            }
            continue;
        }
        let fields: Vec<&str> = text.split(',').collect();
        if !header_seen {
            if fields.len() != CSV_COLUMNS.len() {
                return Err(TrajError::csv(
                    n,
                    None,
                    format!(
                        "header has {} columns, expected {:?}",
                        fields.len(),
                        CSV_COLUMNS.join(",")
                    ),
                ));
            }
            for (j, (f, want)) in fields.iter().zip(CSV_COLUMNS).enumerate() {
                if f.trim() != want {
                    return Err(TrajError::csv(
                        n,
                        Some(want),
                        format!(
                            "header column {} is {:?}, expected {want:?}",
                            j + 1,
                            f.trim()
                        ),
                    ));
                }
            }
            header_seen = true;
            continue;
        }
        if fields.len() != CSV_COLUMNS.len() {
            return Err(TrajError::csv(
                n,
                None,
                format!("{} fields, expected {}", fields.len(), CSV_COLUMNS.len()),
            ));
        }
        let mut v = [0.0; 10];
        for (j, f) in fields.iter().enumerate() {
            v[j] = parse_number(n, CSV_COLUMNS[j], f)?;
        }
        t.push(v[0]);
        y.push([v[1], v[2], v[3], v[4], v[5], v[6]]);
        x.push([v[7], v[8], v[9]]);
        lines_of_rows.push(n);
    }
    if !header_seen {
        return Err(TrajError::csv(
            last_line.max(1),
            None,
            format!("no header line {:?}", CSV_COLUMNS.join(",")),
        ));
    }
    if t.is_empty() {
        return Err(TrajError::csv(last_line, None, "no data rows"));
    }
    let ts = match meta.ts {
        Some((_, ts)) => ts,
        None if t.len() >= 2 => t[1] - t[0],
        None => {
            return Err(TrajError::csv(
                lines_of_rows[0],
                Some("t"),
                "a single row needs a '# sampling ts=... duration=...' line",
            ))
        }
    };
    if !(ts.is_finite() && ts > 0.0) {
        return Err(TrajError::csv(
            lines_of_rows.get(1).copied().unwrap_or(lines_of_rows[0]),
            Some("t"),
            format!("t does not increase (ts = {ts})"),
        ));
    }
    for k in 0..t.len() {
        let expected = t[0] + k as f64 * ts;
        if (t[k] - expected).abs() > GRID_TOLERANCE * ts {
            return Err(TrajError::csv(
                lines_of_rows[k],
                Some("t"),
                format!(
                    "non-uniform time: t = {:?}, expected {expected:?} (ts = {ts:?})",
                    t[k]
                ),
            ));
        }
    }
    let mut traj = Trajectory {
        ts,
        t,
        y,
        x,
        plan: None,
    };
    if meta.start.is_some() || !meta.moves.is_empty() {
        let meta_line = meta
            .start
            .map(|s| s.0)
            .or(meta.moves.first().map(|m| m.0))
            .unwrap_or(1);
        let start = meta
            .start
            .map(|s| s.1)
            .or(meta.moves.first().map(|m| m.1.from))
            .unwrap_or([traj.y[0][0], traj.x[0][0]]);
        let limits = meta.limits.map(|l| l.1);
        let moves: Vec<Move> = meta
            .moves
            .iter()
            .map(|&(_, mut m, known)| {
                if !known {
                    if let Some(l) = &limits {
                        let (dur, b) = min_move_time(m.from, m.to, l);
                        if (dur - m.base_duration()).abs() <= 1e-9 * dur.max(1e-300) {
                            m.binding = b;
                        }
                    }
                }
                m
            })
            .collect();
        let duration = meta.duration.unwrap_or(traj.t[traj.len() - 1]);
        let plan = Plan::from_parts(start, moves, duration, limits).map_err(|e| match e {
            TrajError::InvalidSamples(m) => {
                TrajError::csv(meta_line, None, format!("inconsistent metadata: {m}"))
            }
            other => other,
        })?;
        check_against_plan(&traj, &plan, &lines_of_rows)?;
        traj.plan = Some(plan);
    }
    Ok(traj)
}

fn check_against_plan(traj: &Trajectory, plan: &Plan, lines: &[usize]) -> Result<(), TrajError> {
    let (py, px) = traj.peak_abs();
    let scale: Vec<f64> = py.iter().chain(&px).map(|v| v.max(1.0)).collect();
    for (k, (&tk, &line)) in traj.t.iter().zip(lines).enumerate() {
        let ey = plan.eval_y(tk);
        let ex = plan.eval_x(tk);
        let got = traj.y[k].iter().chain(&traj.x[k]);
        let want = ey.iter().chain(&ex);
        for (c, (a, b)) in got.zip(want).enumerate() {
            if (a - b).abs() > PLAN_TOLERANCE * scale[c] {
                return Err(TrajError::csv(
                    line,
                    Some(CSV_COLUMNS[c + 1]),
                    format!("sample {a:?} disagrees with the move metadata ({b:?})"),
                ));
            }
        }
    }
    Ok(())
}

/// Reads a trajectory from a CSV string; see [`read_csv`].
pub fn from_csv_str(s: &str) -> Result<Trajectory, TrajError> {
    read_csv(s.as_bytes())
}
