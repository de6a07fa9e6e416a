//! The daemon's configuration file (TOML), its validation and what it builds
//! (parameters, controller configuration, trajectory).
//!
//! Every section is optional; missing keys take the documented defaults
//! (docs/daemon.md). Unknown keys are errors. [`DaemonConfig::load`] parses
//! and validates; [`DaemonConfig::prepare`] builds everything the loop needs.
//! Errors name the key and the offending value.

use mpc_core::MpcConfig;
use rf_control::{
    ControllerConfig, Discretization, ObserverKind, ReferenceMethod, Scheduling, WarmStart,
};
use rf_model::{CageInertia, Params, PARAM_NAMES};
use rf_traj::{Limits, Trajectory};
use serde::Deserialize;
use std::fmt;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// A configuration error: the key, the value and the rule it breaks.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError {
    /// Dotted key, e.g. `rt.period_us`.
    pub key: String,
    /// The offending value as written (or a short description).
    pub value: String,
    /// What is wrong / what is expected.
    pub rule: String,
}

impl ConfigError {
    pub fn new(key: impl Into<String>, value: impl fmt::Display, rule: impl Into<String>) -> Self {
        ConfigError {
            key: key.into(),
            value: value.to_string(),
            rule: rule.into(),
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "invalid config: {} = {}: {}",
            self.key, self.value, self.rule
        )
    }
}

impl std::error::Error for ConfigError {}

fn err<T>(key: &str, value: impl fmt::Display, rule: &str) -> Result<T, ConfigError> {
    Err(ConfigError::new(key, value, rule))
}

/// The whole configuration file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Physical parameters: `file = "params.toml"` and/or inline overrides of
    /// the lab-rig defaults (keys of `rf_model::PARAM_NAMES`).
    #[serde(default)]
    pub params: toml::Table,
    #[serde(default)]
    pub controller: ControllerSection,
    #[serde(default)]
    pub trajectory: TrajectorySection,
    #[serde(default)]
    pub io: IoSection,
    #[serde(default)]
    pub sim: SimSection,
    #[serde(default)]
    pub udp: UdpSection,
    #[serde(default)]
    pub rt: RtSection,
    #[serde(default)]
    pub safety: SafetySection,
    #[serde(default)]
    pub telemetry: TelemetrySection,
    #[serde(default)]
    pub control: ControlSection,
    #[serde(default)]
    pub run: RunSection,
    #[serde(default)]
    pub orders: crate::orders::OrdersSection,
    /// Directory relative paths are resolved against (the config file's).
    #[serde(skip)]
    pub base_dir: PathBuf,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SchedulingOpt {
    #[default]
    Frozen,
    Planned,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum WarmStartOpt {
    #[default]
    Reference,
    Shift,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum DiscretizationOpt {
    #[default]
    Euler,
    Zoh,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum ReferenceOpt {
    #[default]
    Paper,
    Inverse,
    Anchored,
    Blended,
}

/// `controller.observer`: what the controller is fed with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ObserverOpt {
    /// The full measured state (y_S, v_1, their rates, x_K, ẋ_K).
    #[default]
    State,
    /// Rig sensors (y_S, x_K, gauge), velocities by finite differences.
    None,
    /// Rig sensors, one-mode Kalman filter with disturbance state and delay compensation.
    Kalman,
    /// Rig sensors, three-mode Kalman filter (first mode to the MPC).
    KalmanModal,
}

impl ObserverOpt {
    /// The rf-control observer.
    pub fn kind(self) -> ObserverKind {
        match self {
            ObserverOpt::State => ObserverKind::State,
            ObserverOpt::None => ObserverKind::FiniteDifference,
            ObserverOpt::Kalman => ObserverKind::Kalman,
            ObserverOpt::KalmanModal => ObserverKind::ModalKalman,
        }
    }
}

/// `controller.cage_inertia`: the cage term of m22 in the design model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum CageInertiaOpt {
    /// Eq. (5) as printed.
    #[default]
    Paper,
    /// Energy-consistent.
    Energy,
}

/// `sim.plant`: the simulated plant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum PlantOpt {
    /// The design model (one Ritz function).
    #[default]
    Design,
    /// The truth plant with `sim.modes` Ritz functions.
    Truth,
}

/// `[controller]`.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSection {
    pub horizon: usize,
    pub mu: f64,
    pub eta: f64,
    pub iterations: u32,
    pub scheduling: SchedulingOpt,
    pub mpc: bool,
    pub warm_start: WarmStartOpt,
    pub discretization: DiscretizationOpt,
    pub reference: ReferenceOpt,
    /// What the controller is fed with.
    pub observer: ObserverOpt,
    /// The cage term of m22 (design model, reference, one-mode Kalman).
    pub cage_inertia: CageInertiaOpt,
    /// The measurement delay the Kalman observers compensate \[samples\]
    /// (default: `sim.delay_steps` with the sim backend, 0 with udp).
    pub delay_steps: Option<usize>,
    pub K_R: f64,
    pub v_S_max: f64,
    pub v_K_max: f64,
}

impl Default for ControllerSection {
    fn default() -> Self {
        let d = ControllerConfig::default();
        ControllerSection {
            horizon: d.horizon,
            mu: d.mpc.mu,
            eta: d.mpc.eta,
            iterations: d.mpc.iterations,
            scheduling: SchedulingOpt::Frozen,
            mpc: d.mpc_enabled,
            warm_start: WarmStartOpt::Reference,
            discretization: DiscretizationOpt::Euler,
            reference: ReferenceOpt::Paper,
            observer: ObserverOpt::State,
            cage_inertia: CageInertiaOpt::Paper,
            delay_steps: None,
            K_R: d.K_R,
            v_S_max: d.v_S_max,
            v_K_max: d.v_K_max,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum TrajSource {
    /// The paper's Fig. 4 scenario (optionally only its first `moves` moves).
    #[default]
    Paper,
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

/// `[trajectory.limits]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsSection {
    pub v_y: f64,
    pub a_y: f64,
    pub j_y: f64,
    pub v_x: f64,
    pub a_x: f64,
    pub j_x: f64,
}

/// `[trajectory]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectorySection {
    pub source: TrajSource,
    /// Paper scenario: use only the first `moves` moves (1..=4).
    pub moves: Option<usize>,
    /// `[[y_K, x_K], ...]` in m (source = "waypoints").
    pub waypoints: Vec<[f64; 2]>,
    /// Dwell before, between and after the moves, s (default 1 s).
    pub dwell: Option<DwellOpt>,
    /// Kinematic limits (default: the paper's).
    pub limits: Option<LimitsSection>,
    /// CSV path (source = "csv" or "commands").
    pub csv: Option<PathBuf>,
    /// `[y_K, x_K]` in m where the commands start (source = "commands";
    /// default `[0, l/2]`).
    pub start: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    #[default]
    Sim,
    Udp,
}

/// `[io]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct IoSection {
    pub backend: BackendKind,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum SensorPreset {
    #[default]
    Ideal,
    Rig,
}

/// `[sim]`: the in-process plant and its sensors.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSection {
    /// The plant: `design` (one Ritz function) or `truth` (`modes` Ritz functions).
    pub plant: PlantOpt,
    /// Ritz functions of the truth plant (1..=6).
    pub modes: usize,
    /// RK4 sub-steps per period (the truth plant uses at least 10, as
    /// `rf.simulate`, and more if its stability guard needs them).
    pub substeps: usize,
    /// Sensor preset (`ideal` | `rig`), overridden by `sigma`/`quantum`
    /// (the six channels of the full-state path, observer "state").
    pub sensors: SensorPreset,
    pub sigma: Option<[f64; 6]>,
    pub quantum: Option<[f64; 6]>,
    /// Noise of the rig sensors (y_S, x_K, gauge; the other observers).
    /// Default: on with `sensors = "rig"`, off with `"ideal"`.
    pub rig_noise: Option<bool>,
    pub delay_steps: usize,
    pub seed: u64,
    /// The plant's own parameters (model mismatch), like `[params]`
    /// (`file` and/or inline overrides of the lab rig); default: `[params]`.
    pub plant_params: Option<toml::Table>,
}

impl Default for SimSection {
    fn default() -> Self {
        SimSection {
            plant: PlantOpt::Design,
            modes: 3,
            substeps: 4,
            sensors: SensorPreset::Ideal,
            sigma: None,
            quantum: None,
            rig_noise: None,
            delay_steps: 0,
            seed: 0,
            plant_params: None,
        }
    }
}

impl SimSection {
    /// The sensor model as rf-control's [`rf_control::SensorConfig`].
    pub fn sensor_config(&self) -> rf_control::SensorConfig {
        let mut s = match self.sensors {
            SensorPreset::Ideal => rf_control::SensorConfig::IDEAL,
            SensorPreset::Rig => rf_control::SensorConfig::RIG,
        };
        if let Some(sig) = self.sigma {
            s.sigma = sig;
        }
        if let Some(q) = self.quantum {
            s.quantum = q;
        }
        s
    }

    /// Whether the rig sensors are noisy.
    pub fn rig_noise(&self) -> bool {
        self.rig_noise.unwrap_or(self.sensors == SensorPreset::Rig)
    }

    /// The simulated plant as rf-control's [`rf_control::PlantKind`].
    pub fn plant_kind(&self) -> rf_control::PlantKind {
        match self.plant {
            PlantOpt::Design => rf_control::PlantKind::Design,
            PlantOpt::Truth => rf_control::PlantKind::Truth(rf_model::truth::TruthConfig {
                modes: self.modes,
                substeps: self.substeps.max(10),
                ..rf_model::truth::TruthConfig::default()
            }),
        }
    }
}

/// `[udp]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UdpSection {
    /// Local address the daemon binds (sensor frames arrive here).
    pub bind: String,
    /// The peer (drive/plant) command frames are sent to.
    pub peer: String,
    /// A sensor frame whose `ack` lags the newest command by more than this
    /// many commands is late and rejected.
    pub max_frame_age: u64,
    /// Permit non-loopback addresses.
    pub allow_remote: bool,
}

impl Default for UdpSection {
    fn default() -> Self {
        UdpSection {
            bind: "127.0.0.1:47100".into(),
            peer: "127.0.0.1:47101".into(),
            max_frame_age: 2,
            allow_remote: false,
        }
    }
}

/// `[rt]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtSection {
    /// Cycle period in µs (also the controller's t_s).
    pub period_us: u64,
    /// Busy-wait this long before each deadline (0 = sleep only).
    pub spin_us: u64,
    /// SCHED_FIFO priority (1..=99), 0 = do not change the policy.
    pub priority: i32,
    /// CPU to pin the cycle thread to.
    pub cpu: Option<usize>,
    /// mlockall(MCL_CURRENT | MCL_FUTURE).
    pub mlock: bool,
}

impl Default for RtSection {
    fn default() -> Self {
        RtSection {
            period_us: 3000,
            spin_us: 100,
            priority: 80,
            cpu: None,
            mlock: true,
        }
    }
}

/// `[safety]`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySection {
    /// Consecutive bad cycles (no valid frame, implausible frame, controller
    /// error) tolerated; one more starts the controlled stop.
    pub max_bad_cycles: u32,
    /// Deadline misses tolerated within `deadline_miss_window_s`; one more
    /// starts the controlled stop.
    pub max_deadline_misses: u64,
    /// The sliding window over which deadline misses are counted \[s\]
    /// (to 1/16 of it); 0 = over the whole run (since the last reset).
    pub deadline_miss_window_s: f64,
    /// Deceleration of the controlled stop, carriage command \[m/s²\].
    pub decel_y: f64,
    /// Deceleration of the controlled stop, cage command \[m/s²\].
    pub decel_x: f64,
    /// Plausible carriage range \[m\].
    pub y_min: f64,
    pub y_max: f64,
    /// Plausible |velocity| of both axes \[m/s\].
    pub max_speed: f64,
    /// Plausible |v_1| \[m\] and |v̇_1| \[m/s\].
    pub max_deflection: f64,
    pub max_deflection_rate: f64,
}

impl Default for SafetySection {
    fn default() -> Self {
        SafetySection {
            max_bad_cycles: 5,
            max_deadline_misses: 20,
            deadline_miss_window_s: 10.0,
            decel_y: 6.0,
            decel_x: 6.0,
            y_min: -1.0,
            y_max: 3.0,
            max_speed: 5.0,
            max_deflection: 0.1,
            max_deflection_rate: 2.0,
        }
    }
}

/// `[telemetry]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TelemetrySection {
    /// CSV file ("" = no file; statistics are kept anyway).
    pub path: PathBuf,
    /// Records the lock-free ring holds (the drain thread empties it).
    pub ring_capacity: usize,
}

impl Default for TelemetrySection {
    fn default() -> Self {
        TelemetrySection {
            path: PathBuf::from("rackfeederd-telemetry.csv"),
            ring_capacity: 16384,
        }
    }
}

/// `[control]`: the local control socket.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlSection {
    /// Unix-domain socket path (mode 0600); none = no socket.
    pub socket: Option<PathBuf>,
}

/// `[run]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunSection {
    /// Start tracking at once (else wait in idle for `start`).
    pub autostart: bool,
    /// Exit when the trajectory is done.
    pub exit_when_done: bool,
    /// Exit (code 3) when faulted (else wait for `reset`).
    pub exit_on_fault: bool,
}

impl Default for RunSection {
    fn default() -> Self {
        RunSection {
            autostart: true,
            exit_when_done: true,
            exit_on_fault: true,
        }
    }
}

/// What the loop needs, built from a validated config.
#[derive(Debug, Clone)]
pub struct Prepared {
    pub params: Params,
    pub ctrl: ControllerConfig,
    pub traj: Trajectory,
    /// The sim backend's plant, sensors, delay and seed (exactly what
    /// `rf_control::simulate` takes for the same run).
    pub sim: rf_control::SimConfig,
    /// The measurement delay the observer compensates \[samples\].
    pub observer_delay: usize,
    pub bind: SocketAddr,
    pub peer: SocketAddr,
    /// The open-loop commands \[v_S, v_K\] per cycle (source = "commands").
    pub commands: Option<Vec<[f64; 2]>>,
}

fn check_pos(key: &str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        err(key, v, "must be finite and > 0")
    }
}

impl DaemonConfig {
    /// Parses a TOML string (relative paths against `base_dir`).
    pub fn from_toml_str(s: &str, base_dir: &Path) -> Result<Self, ConfigError> {
        let mut c: DaemonConfig = toml::from_str(s).map_err(|e| {
            ConfigError::new("(toml)", "", e.to_string().trim_end().replace('\n', " | "))
        })?;
        c.base_dir = base_dir.to_path_buf();
        Ok(c)
    }

    /// Reads and parses a config file (not yet validated).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let s = std::fs::read_to_string(path)
            .map_err(|e| ConfigError::new("--config", path.display(), e.to_string()))?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::from_toml_str(&s, &base)
    }

    fn resolve(&self, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            self.base_dir.join(p)
        }
    }

    /// The telemetry file, resolved (None = none).
    pub fn telemetry_path(&self) -> Option<PathBuf> {
        if self.telemetry.path.as_os_str().is_empty() {
            None
        } else {
            Some(self.resolve(&self.telemetry.path))
        }
    }

    /// The control socket path, resolved.
    pub fn socket_path(&self) -> Option<PathBuf> {
        self.control.socket.as_ref().map(|p| self.resolve(p))
    }

    /// The sampling time t_s = period \[s\].
    pub fn ts(&self) -> f64 {
        self.rt.period_us as f64 / 1e6
    }

    /// The physical parameters.
    pub fn params(&self) -> Result<Params, ConfigError> {
        params_from_table(&self.params, &self.base_dir)
    }

    /// The controller configuration.
    pub fn controller_config(&self) -> Result<ControllerConfig, ConfigError> {
        let c = &self.controller;
        let d = ControllerConfig::default();
        if c.horizon == 0 || c.horizon > 1000 {
            return err(
                "controller.horizon",
                c.horizon,
                "must be in 1..=1000 samples",
            );
        }
        check_pos("controller.v_S_max", c.v_S_max)?;
        check_pos("controller.v_K_max", c.v_K_max)?;
        if !(c.K_R.is_finite() && c.K_R >= 0.0) {
            return err("controller.K_R", c.K_R, "must be finite and >= 0 1/s");
        }
        if !(c.mu.is_finite() && c.mu >= 0.0) {
            return err("controller.mu", c.mu, "must be finite and >= 0");
        }
        if !(c.eta.is_finite() && c.eta > 0.0 && c.eta <= 1.0) {
            return err("controller.eta", c.eta, "must be in (0, 1]");
        }
        if c.iterations == 0 {
            return err("controller.iterations", 0, "must be >= 1");
        }
        let cfg = ControllerConfig {
            ts: self.ts(),
            horizon: c.horizon,
            mpc: MpcConfig {
                mu: c.mu,
                eta: c.eta,
                iterations: c.iterations,
                ..d.mpc
            },
            mpc_enabled: c.mpc,
            scheduling: match c.scheduling {
                SchedulingOpt::Frozen => Scheduling::Frozen,
                SchedulingOpt::Planned => Scheduling::Planned,
            },
            discretization: match c.discretization {
                DiscretizationOpt::Euler => Discretization::Euler,
                DiscretizationOpt::Zoh => Discretization::Zoh,
            },
            warm_start: match c.warm_start {
                WarmStartOpt::Reference => WarmStart::Reference,
                WarmStartOpt::Shift => WarmStart::Shift,
            },
            reference: match c.reference {
                ReferenceOpt::Paper => ReferenceMethod::Paper,
                ReferenceOpt::Inverse => ReferenceMethod::Inverse,
                ReferenceOpt::Anchored => ReferenceMethod::Anchored,
                ReferenceOpt::Blended => ReferenceMethod::Blended,
            },
            cage_inertia: match c.cage_inertia {
                CageInertiaOpt::Paper => CageInertia::AsPrinted,
                CageInertiaOpt::Energy => CageInertia::FromEnergy,
            },
            observer: c.observer.kind(),
            K_R: c.K_R,
            v_S_max: c.v_S_max,
            v_K_max: c.v_K_max,
            ..d
        };
        cfg.validate()
            .map_err(|e| ConfigError::new("controller", "", e.to_string()))?;
        Ok(cfg)
    }

    /// The trajectory sampled at t_s. For source = "commands" it rests at
    /// `start` for as many samples as there are `commands` (read from the
    /// file if not given).
    pub fn trajectory(
        &self,
        params: &Params,
        commands: Option<&[[f64; 2]]>,
    ) -> Result<Trajectory, ConfigError> {
        let t = &self.trajectory;
        let ts = self.ts();
        let limits = match t.limits {
            None => Limits::PAPER,
            Some(l) => Limits::new(l.v_y, l.a_y, l.j_y, l.v_x, l.a_x, l.j_x).map_err(|e| {
                ConfigError::new("trajectory.limits", format!("{l:?}"), e.to_string())
            })?,
        };
        let dwell: rf_traj::Dwell = match &t.dwell {
            None => rf_traj::PAPER_DWELL.into(),
            Some(DwellOpt::Uniform(d)) => (*d).into(),
            Some(DwellOpt::Each(v)) => v.clone().into(),
        };
        let traj = match t.source {
            TrajSource::Paper => {
                let wp = rf_traj::paper_waypoints(params.l)
                    .map_err(|e| ConfigError::new("params.l", params.l, e.to_string()))?;
                let n = match t.moves {
                    None => wp.len(),
                    Some(m) if (1..wp.len()).contains(&m) => m + 1,
                    Some(m) => {
                        return err(
                            "trajectory.moves",
                            m,
                            "must be in 1..=4 (the paper has 4 moves)",
                        )
                    }
                };
                rf_traj::plan_moves(&wp[..n], &limits, dwell, ts)
                    .map_err(|e| ConfigError::new("trajectory", "paper", e.to_string()))?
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
                    ConfigError::new(
                        "trajectory.waypoints",
                        format!("{:?}", t.waypoints),
                        e.to_string(),
                    )
                })?
            }
            TrajSource::Commands => {
                let n = match commands {
                    Some(c) => c.len(),
                    None => self.commands(params)?.len(),
                };
                let start = t.start.unwrap_or([0.0, 0.5 * params.l]);
                let rest = rf_traj::Dwell::from(n as f64 * ts);
                rf_traj::plan_moves(&[start], &limits, rest, ts).map_err(|e| {
                    ConfigError::new("trajectory.start", format!("{start:?}"), e.to_string())
                })?
            }
            TrajSource::Csv => {
                let Some(p) = &t.csv else {
                    return err(
                        "trajectory.csv",
                        "(missing)",
                        "source = \"csv\" needs a csv path",
                    );
                };
                let path = self.resolve(p);
                let f = std::fs::File::open(&path).map_err(|e| {
                    ConfigError::new("trajectory.csv", path.display(), e.to_string())
                })?;
                let traj = rf_traj::read_csv(std::io::BufReader::new(f)).map_err(|e| {
                    ConfigError::new("trajectory.csv", path.display(), e.to_string())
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
    pub fn commands(&self, params: &Params) -> Result<Vec<[f64; 2]>, ConfigError> {
        let t = &self.trajectory;
        let Some(p) = &t.csv else {
            return err(
                "trajectory.csv",
                "(missing)",
                "source = \"commands\" needs a csv path",
            );
        };
        let path = self.resolve(p);
        let text = std::fs::read_to_string(&path)
            .map_err(|e| ConfigError::new("trajectory.csv", path.display(), e.to_string()))?;
        let bad = |what: String| ConfigError::new("trajectory.csv", path.display(), what);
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
        let ts = self.ts();
        let c = &self.controller;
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

    /// Validates everything that does not need a trajectory build.
    fn validate_scalars(&self) -> Result<(), ConfigError> {
        let rt = &self.rt;
        if !(500..=1_000_000).contains(&rt.period_us) {
            return err("rt.period_us", rt.period_us, "must be in 500..=1000000 µs");
        }
        if rt.spin_us >= rt.period_us {
            return err("rt.spin_us", rt.spin_us, "must be < rt.period_us");
        }
        if !(0..=99).contains(&rt.priority) {
            return err(
                "rt.priority",
                rt.priority,
                "must be in 0..=99 (0 = no SCHED_FIFO)",
            );
        }
        if let Some(cpu) = rt.cpu {
            let n = std::thread::available_parallelism().map_or(1, |n| n.get());
            if cpu >= n.max(libc::CPU_SETSIZE as usize).min(1024) {
                return err("rt.cpu", cpu, "no such CPU");
            }
        }
        let s = &self.safety;
        check_pos("safety.decel_y", s.decel_y)?;
        if !(s.deadline_miss_window_s.is_finite() && s.deadline_miss_window_s >= 0.0) {
            return err(
                "safety.deadline_miss_window_s",
                s.deadline_miss_window_s,
                "must be finite and >= 0 s (0 = the whole run)",
            );
        }
        check_pos("safety.decel_x", s.decel_x)?;
        check_pos("safety.max_speed", s.max_speed)?;
        check_pos("safety.max_deflection", s.max_deflection)?;
        check_pos("safety.max_deflection_rate", s.max_deflection_rate)?;
        if !(s.y_min.is_finite() && s.y_max.is_finite() && s.y_min < s.y_max) {
            return err(
                "safety.y_min",
                format!("{} (y_max = {})", s.y_min, s.y_max),
                "must be finite with y_min < y_max",
            );
        }
        if self.telemetry.ring_capacity < 16 || self.telemetry.ring_capacity > 10_000_000 {
            return err(
                "telemetry.ring_capacity",
                self.telemetry.ring_capacity,
                "must be in 16..=10000000",
            );
        }
        let sim = &self.sim;
        if sim.substeps == 0 || sim.substeps > 1000 {
            return err("sim.substeps", sim.substeps, "must be in 1..=1000");
        }
        if sim.delay_steps > 10_000 {
            return err("sim.delay_steps", sim.delay_steps, "must be <= 10000");
        }
        if sim.plant == PlantOpt::Truth && !(1..=6).contains(&sim.modes) {
            return err("sim.modes", sim.modes, "must be in 1..=6 Ritz functions");
        }
        let max_delay = rf_control::observer::MAX_DELAY;
        if self.controller.observer.kind() != ObserverKind::State {
            let (key, d) = match self.controller.delay_steps {
                Some(d) => ("controller.delay_steps", d),
                None if self.io.backend == BackendKind::Sim => ("sim.delay_steps", sim.delay_steps),
                None => ("controller.delay_steps", 0),
            };
            if d > max_delay {
                return err(
                    key,
                    d,
                    &format!("must be <= {max_delay} samples (the observer's delay compensation)"),
                );
            }
        }
        let sc = sim.sensor_config();
        for (name, arr) in [("sim.sigma", sc.sigma), ("sim.quantum", sc.quantum)] {
            for v in arr {
                if !(v.is_finite() && v >= 0.0) {
                    return err(name, v, "every entry must be finite and >= 0");
                }
            }
        }
        if self.udp.max_frame_age == 0 {
            return err("udp.max_frame_age", 0, "must be >= 1");
        }
        self.orders.validate()?;
        Ok(())
    }

    fn addr(&self, key: &str, s: &str) -> Result<SocketAddr, ConfigError> {
        let a: SocketAddr = s
            .parse()
            .map_err(|_| ConfigError::new(key, format!("{s:?}"), "must be an IP:port address"))?;
        if !self.udp.allow_remote && !a.ip().is_loopback() {
            return err(
                key,
                format!("{s:?}"),
                "must be a loopback address unless udp.allow_remote = true",
            );
        }
        Ok(a)
    }

    /// Validates the whole config and builds what the loop needs.
    pub fn prepare(&self) -> Result<Prepared, ConfigError> {
        self.validate_scalars()?;
        let params = self.params()?;
        let ctrl = self.controller_config()?;
        let commands = match self.trajectory.source {
            TrajSource::Commands => Some(self.commands(&params)?),
            _ => None,
        };
        let traj = self.trajectory(&params, commands.as_deref())?;
        let plant_params = match &self.sim.plant_params {
            None => None,
            Some(t) => Some(params_from_table(t, &self.base_dir).map_err(|mut e| {
                e.key = e.key.replacen("params", "sim.plant_params", 1);
                e
            })?),
        };
        let observer_delay = self
            .controller
            .delay_steps
            .unwrap_or(match self.io.backend {
                BackendKind::Sim => self.sim.delay_steps,
                BackendKind::Udp => 0,
            });
        // The control loop's own checks (reference over the whole
        // trajectory, the observer's models).
        rf_control::ControlLoop::new(params, ctrl, &traj, observer_delay)
            .map_err(|e| ConfigError::new("controller", "", e.to_string()))?;
        let sim = rf_control::SimConfig {
            plant: self.sim.plant_kind(),
            plant_params,
            substeps: self.sim.substeps,
            sensors: self.sim.sensor_config(),
            rig_noise: self.sim.rig_noise(),
            delay_steps: self.sim.delay_steps,
            disturbance: None,
            seed: self.sim.seed,
            payload: None,
        };
        let bind = self.addr("udp.bind", &self.udp.bind)?;
        let peer = self.addr("udp.peer", &self.udp.peer)?;
        Ok(Prepared {
            params,
            ctrl,
            traj,
            sim,
            observer_delay,
            bind,
            peer,
            commands,
        })
    }
}

/// Parameters from a `[params]` table: `file` (a params TOML, complete) as
/// the base (else the lab rig), then inline keys override single values.
pub fn params_from_table(t: &toml::Table, base_dir: &Path) -> Result<Params, ConfigError> {
    let mut base = Params::lab_rig();
    if let Some(f) = t.get("file") {
        let Some(fs) = f.as_str() else {
            return err("params.file", f, "must be a path string");
        };
        let path = if Path::new(fs).is_absolute() {
            PathBuf::from(fs)
        } else {
            base_dir.join(fs)
        };
        let s = std::fs::read_to_string(&path)
            .map_err(|e| ConfigError::new("params.file", path.display(), e.to_string()))?;
        base = Params::from_toml_str(&s)
            .map_err(|e| ConfigError::new("params.file", path.display(), e.to_string()))?;
    }
    let mut arr = base.to_array();
    for (key, value) in t {
        if key == "file" {
            continue;
        }
        let Some(i) = PARAM_NAMES.iter().position(|n| n == key) else {
            return err(
                &format!("params.{key}"),
                value,
                &format!("unknown parameter (expected file or one of {PARAM_NAMES:?})"),
            );
        };
        let v = match value {
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return err(&format!("params.{key}"), other, "must be a number"),
        };
        arr[i] = v;
    }
    Params::from_array(arr).map_err(|e| {
        let key = match &e {
            rf_model::ModelError::InvalidParameter { name, .. } => format!("params.{name}"),
            _ => "params".to_string(),
        };
        ConfigError::new(key, "", e.to_string())
    })
}
