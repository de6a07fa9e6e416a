//! `[trajectory]`: where the plan comes from (the paper's scenario,
//! waypoints, a planner CSV, or open-loop commands) and its building.

use super::error::{err, ConfigError};
use super::resolve;
use rf_control::ControllerConfig;
use rf_model::Params;
use rf_traj::{Limits, Trajectory};
use serde::Deserialize;
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TrajSource {
    /// The paper's Fig. 4 scenario (optionally only its first `moves` moves).
    #[default]
    Paper,
    /// The industrial scenario for the mast length l
    /// (`rf_traj::industrial_waypoints`; default limits `Limits::INDUSTRIAL`
    /// and dwell `INDUSTRIAL_DWELL`; optionally only its first `moves` moves).
    Industrial,
    /// `waypoints` with `limits` and `dwell`.
    Waypoints,
    /// A CSV exported by the planner (`csv`).
    Csv,
    /// Open-loop velocity commands (`csv` with columns t, v_S, v_K, e.g.
    /// an identification experiment from `rackfeeder experiment`), played
    /// from `start`; the controller only holds the rest position's
    /// reference, the safety checks apply as in tracking.
    Commands,
}

/// Dwell: one value for every gap, or one per waypoint.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum DwellOpt {
    Uniform(f64),
    Each(Vec<f64>),
}

/// `[trajectory]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySection {
    pub source: TrajSource,
    /// Paper or industrial scenario: use only the first `moves` moves (1..=4).
    pub moves: Option<usize>,
    /// `[[y_K, x_K], ...]` in m (source = "waypoints").
    pub waypoints: Vec<[f64; 2]>,
    /// Dwell before, between and after the moves, s (default 1 s).
    pub dwell: Option<DwellOpt>,
    /// Kinematic limits (default: the paper's).
    pub limits: Option<Limits>,
    /// CSV path (source = "csv" or "commands").
    pub csv: Option<PathBuf>,
    /// `[y_K, x_K]` in m where the commands start (source = "commands";
    /// default `[0, l/2]`).
    pub start: Option<[f64; 2]>,
}

impl TrajectorySection {
    /// The resolved `csv` path, which `source` needs.
    fn csv_path(&self, base_dir: &Path, source: &str) -> Result<PathBuf, ConfigError> {
        match &self.csv {
            Some(p) => Ok(resolve(base_dir, p)),
            None => err(
                "trajectory.csv",
                "(missing)",
                &format!("source = {source:?} needs a csv path"),
            ),
        }
    }

    /// The trajectory sampled at t_s. For source = "commands" it rests at
    /// `start` for as many samples as there are `commands` (read from the
    /// file if not given).
    pub fn build(
        &self,
        params: &Params,
        ts: f64,
        base_dir: &Path,
        commands: Option<&[[f64; 2]]>,
        ctrl: &ControllerConfig,
    ) -> Result<Trajectory, ConfigError> {
        let t = self;
        let industrial = t.source == TrajSource::Industrial;
        let limits = match t.limits {
            None if industrial => Limits::INDUSTRIAL,
            None => Limits::PAPER,
            Some(l) => {
                l.validate().map_err(|e| {
                    ConfigError::invalid("trajectory.limits", format!("{l:?}"), e.to_string())
                })?;
                l
            }
        };
        let dwell: rf_traj::Dwell = match &t.dwell {
            None if industrial => rf_traj::INDUSTRIAL_DWELL.into(),
            None => rf_traj::PAPER_DWELL.into(),
            Some(DwellOpt::Uniform(d)) => (*d).into(),
            Some(DwellOpt::Each(v)) => v.clone().into(),
        };
        let traj = match t.source {
            TrajSource::Paper | TrajSource::Industrial => {
                let (name, wp) = if industrial {
                    ("industrial", rf_traj::industrial_waypoints(params.l))
                } else {
                    ("paper", rf_traj::paper_waypoints(params.l))
                };
                let wp =
                    wp.map_err(|e| ConfigError::invalid("params.l", params.l, e.to_string()))?;
                let n = match t.moves {
                    None => wp.len(),
                    Some(m) if (1..wp.len()).contains(&m) => m + 1,
                    Some(m) => {
                        return err(
                            "trajectory.moves",
                            m,
                            "must be in 1..=4 (the scenario has 4 moves)",
                        )
                    }
                };
                rf_traj::plan_moves(&wp[..n], &limits, dwell, ts)
                    .map_err(|e| ConfigError::invalid("trajectory", name, e.to_string()))?
            }
            TrajSource::Waypoints => {
                if t.waypoints.is_empty() {
                    return err(
                        "trajectory.waypoints",
                        "[]",
                        "source = \"waypoints\" needs at least one waypoint",
                    );
                }
                rf_traj::plan_moves(&t.waypoints, &limits, dwell, ts).map_err(|e| {
                    ConfigError::invalid(
                        "trajectory.waypoints",
                        format!("{:?}", t.waypoints),
                        e.to_string(),
                    )
                })?
            }
            TrajSource::Commands => {
                let n = match commands {
                    Some(c) => c.len(),
                    None => self.commands(params, ts, base_dir, ctrl)?.len(),
                };
                let start = t.start.unwrap_or([0.0, 0.5 * params.l]);
                let rest = rf_traj::Dwell::from(n as f64 * ts);
                rf_traj::plan_moves(&[start], &limits, rest, ts).map_err(|e| {
                    ConfigError::invalid("trajectory.start", format!("{start:?}"), e.to_string())
                })?
            }
            TrajSource::Csv => {
                let path = self.csv_path(base_dir, "csv")?;
                let f = std::fs::File::open(&path)
                    .map_err(|e| ConfigError::read("trajectory.csv", &path, &e))?;
                let traj = rf_traj::read_csv(std::io::BufReader::new(f)).map_err(|e| {
                    ConfigError::invalid("trajectory.csv", path.display(), e.to_string())
                })?;
                if (traj.ts - ts).abs() > 1e-9 * ts {
                    return err(
                        "trajectory.csv",
                        path.display(),
                        &format!(
                            "sampled at ts = {} s, but rt.period_us gives {ts} s",
                            traj.ts
                        ),
                    );
                }
                traj
            }
        };
        for (k, x) in traj.x.iter().enumerate() {
            if !(0.0..=params.l).contains(&x[0]) {
                return err(
                    "trajectory",
                    format!("x_K = {} at sample {k}", x[0]),
                    "the planned cage height must lie on the beam [0, params.l]",
                );
            }
        }
        Ok(traj)
    }

    /// The open-loop commands of source = "commands": a CSV with a header
    /// naming (at least) `t`, `v_S`, `v_K` (other columns ignored, `#`
    /// comments), one row per period; every value finite, within the
    /// controller's velocity limits, and the cage kept on the beam.
    pub fn commands(
        &self,
        params: &Params,
        ts: f64,
        base_dir: &Path,
        ctrl: &ControllerConfig,
    ) -> Result<Vec<[f64; 2]>, ConfigError> {
        let t = self;
        let path = self.csv_path(base_dir, "commands")?;
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ConfigError::read("trajectory.csv", &path, &e))?;
        let bad = |what: String| ConfigError::invalid("trajectory.csv", path.display(), what);
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (_, header) = lines.next().ok_or_else(|| bad("empty file".into()))?;
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        let col = |name: &str| {
            names
                .iter()
                .position(|n| *n == name)
                .ok_or_else(|| bad(format!("no column {name:?} in the header {header:?}")))
        };
        let (it, is, ik) = (col("t")?, col("v_S")?, col("v_K")?);
        let c = ctrl;
        let start = t.start.unwrap_or([0.0, 0.5 * params.l]);
        let mut x_K = start[1];
        let mut out = Vec::new();
        let mut t0 = None;
        for (lineno, line) in lines {
            let cells: Vec<&str> = line.split(',').map(str::trim).collect();
            let num = |i: usize, name: &str| -> Result<f64, ConfigError> {
                let cell = cells.get(i).copied().unwrap_or("");
                match cell.parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(v),
                    _ => Err(bad(format!(
                        "line {}, column {name}: not a finite number: {cell:?}",
                        lineno + 1
                    ))),
                }
            };
            let (tk, v_S, v_K) = (num(it, "t")?, num(is, "v_S")?, num(ik, "v_K")?);
            let t_first = *t0.get_or_insert(tk);
            let expected = t_first + out.len() as f64 * ts;
            if (tk - expected).abs() > 1e-6 {
                return Err(bad(format!(
                    "line {}: t = {tk} s, expected {expected} s (one row per period of {ts} s)",
                    lineno + 1
                )));
            }
            if v_S.abs() > c.v_S_max || v_K.abs() > c.v_K_max {
                return Err(bad(format!(
                    "line {}: v_S = {v_S}, v_K = {v_K} m/s exceed controller.v_S_max = {}, \
                     controller.v_K_max = {}",
                    lineno + 1,
                    c.v_S_max,
                    c.v_K_max
                )));
            }
            x_K += ts * v_K;
            if !(-1e-9..=params.l + 1e-9).contains(&x_K) {
                return Err(bad(format!(
                    "line {}: the commands take the cage to x_K = {x_K} m, off the beam [0, {}]",
                    lineno + 1,
                    params.l
                )));
            }
            out.push([v_S, v_K]);
        }
        if out.is_empty() {
            return Err(bad("no command rows".into()));
        }
        Ok(out)
    }
}
