//! The daemon's configuration file (TOML), its validation and what it builds
//! (parameters, controller settings, plant, trajectory).
//!
//! `[controller]` and `[plant]` are rf-control's settings types unchanged
//! (the same keys as Python's `rackfeeder.ControllerConfig` and
//! `PlantConfig`, checked by their own `validate()`); `[controller]` may
//! start from `preset = "paper" | "robust"`. The other sections are the
//! daemon's own ([`sections`]). Every section is optional; missing keys take
//! the documented defaults (docs/daemon.md). Unknown keys are errors.
//! [`DaemonConfig::load`] parses; [`DaemonConfig::prepare`] validates and
//! builds everything the loop needs. Errors are [`ConfigError`]s.

mod error;
mod params;
pub mod sections;
pub mod trajectory;

pub use error::ConfigError;
pub use params::{params_from_table, params_in};
pub use sections::{
    BackendKind, ControlSection, IoSection, RtSection, RunSection, SafetySection, TelemetrySection,
    UdpSection,
};
pub use trajectory::{DwellOpt, TrajSource, TrajectorySection};

use rf_control::settings::controller_from_table;
use rf_control::{ControllerConfig, ObserverKind, PlantSettings};
use rf_model::Params;
use rf_traj::Trajectory;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

/// The whole configuration file.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// The controller's design parameters: `file = "params.toml"` and/or
    /// inline overrides of the lab-rig defaults (keys of `rf_model::PARAM_NAMES`).
    #[serde(default)]
    pub params: toml::Table,
    /// The sim backend plant's own parameters (model mismatch), like
    /// `[params]`; absent = the controller's.
    #[serde(default)]
    pub plant_params: Option<toml::Table>,
    /// [`ControllerConfig`] with an optional `preset`, read by
    /// [`DaemonConfig::controller_config`].
    #[serde(default)]
    pub controller: toml::Table,
    /// The sim backend's plant, sensors, delay and seed.
    #[serde(default)]
    pub plant: PlantSettings,
    #[serde(default)]
    pub trajectory: TrajectorySection,
    #[serde(default)]
    pub io: IoSection,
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
    /// Transport orders over the control socket (docs/daemon.md).
    #[serde(default)]
    pub orders: crate::orders::OrdersSection,
    /// Directory relative paths are resolved against (the config file's).
    #[serde(skip)]
    pub base_dir: PathBuf,
    /// The file the config was read from (for error positions).
    #[serde(skip)]
    pub path: PathBuf,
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

impl Prepared {
    /// The limits that bound every transport order: the trajectory's
    /// (`trajectory.limits`), default the paper's.
    pub fn order_limits(&self) -> rf_traj::Limits {
        self.traj
            .plan
            .as_ref()
            .and_then(|pl| pl.limits().copied())
            .unwrap_or(rf_traj::Limits::PAPER)
    }
}

/// `p` against `base_dir` unless absolute.
pub(crate) fn resolve(base_dir: &Path, p: &Path) -> PathBuf {
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base_dir.join(p)
    }
}

impl DaemonConfig {
    /// Parses a TOML string (relative paths against `base_dir`; `path`
    /// names it in errors).
    pub fn from_toml_str(s: &str, base_dir: &Path) -> Result<Self, ConfigError> {
        Self::parse(s, base_dir, Path::new("(config)"))
    }

    /// Parses the text of the config file at `path` (read by the caller;
    /// relative paths against its directory, errors naming it).
    pub fn from_toml_str_at(s: &str, path: &Path) -> Result<Self, ConfigError> {
        Self::parse(s, path.parent().unwrap_or(Path::new(".")), path)
    }

    fn parse(s: &str, base_dir: &Path, path: &Path) -> Result<Self, ConfigError> {
        let mut c: DaemonConfig = toml::from_str(s).map_err(|e| ConfigError::parse(path, s, &e))?;
        c.base_dir = base_dir.to_path_buf();
        c.path = path.to_path_buf();
        Ok(c)
    }

    /// Reads and parses a config file (not yet validated).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let s =
            std::fs::read_to_string(path).map_err(|e| ConfigError::read("--config", path, &e))?;
        let base = path.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::parse(&s, &base, path)
    }

    /// The telemetry file, resolved (None = none).
    pub fn telemetry_path(&self) -> Option<PathBuf> {
        if self.telemetry.path.as_os_str().is_empty() {
            None
        } else {
            Some(resolve(&self.base_dir, &self.telemetry.path))
        }
    }

    /// The control socket path, resolved.
    pub fn socket_path(&self) -> Option<PathBuf> {
        self.control
            .socket
            .as_ref()
            .map(|p| resolve(&self.base_dir, p))
    }

    /// The sampling time t_s = period \[s\].
    pub fn ts(&self) -> f64 {
        self.rt.ts()
    }

    /// The controller's design parameters.
    pub fn params(&self) -> Result<Params, ConfigError> {
        params_from_table(&self.params, &self.base_dir)
    }

    /// The plant's own parameters, if given.
    pub fn plant_params(&self) -> Result<Option<Params>, ConfigError> {
        self.plant_params
            .as_ref()
            .map(|t| params_in("plant_params", t, &self.base_dir))
            .transpose()
    }

    /// The controller settings: the preset, the keys of `[controller]`,
    /// t_s from `rt.period_us` (a `controller.ts` must agree with it),
    /// validated.
    pub fn controller_config(&self) -> Result<ControllerConfig, ConfigError> {
        let mut cfg = controller_from_table(self.controller.clone()).map_err(|e| {
            let value = lookup(&self.controller, &e.key);
            ConfigError::invalid(format!("controller.{}", e.key), value, e.message)
        })?;
        let ts = self.ts();
        if self.controller.contains_key("ts") && (cfg.ts - ts).abs() > 1e-9 * ts {
            return Err(ConfigError::invalid(
                "controller.ts",
                cfg.ts,
                format!(
                    "must equal rt.period_us = {} µs (or be left out)",
                    self.rt.period_us
                ),
            ));
        }
        cfg.ts = ts;
        cfg.validate()
            .map_err(|e| ConfigError::from_control("controller", e))?;
        Ok(cfg)
    }

    /// The measurement delay the observer compensates: `controller.delay_steps`,
    /// else the sim plant's delay (0 with udp).
    pub fn observer_delay(&self, ctrl: &ControllerConfig) -> usize {
        ctrl.delay_steps.unwrap_or(match self.io.backend {
            BackendKind::Sim => self.plant.delay_steps,
            BackendKind::Udp => 0,
        })
    }

    /// The trajectory sampled at t_s (see [`TrajectorySection::build`]).
    pub fn trajectory(
        &self,
        params: &Params,
        commands: Option<&[[f64; 2]]>,
    ) -> Result<Trajectory, ConfigError> {
        let ctrl = self.controller_config()?;
        self.trajectory
            .build(params, self.ts(), &self.base_dir, commands, &ctrl)
    }

    /// The open-loop commands of source = "commands".
    pub fn commands(&self, params: &Params) -> Result<Vec<[f64; 2]>, ConfigError> {
        let ctrl = self.controller_config()?;
        self.trajectory
            .commands(params, self.ts(), &self.base_dir, &ctrl)
    }

    /// Validates the whole config and builds what the loop needs.
    pub fn prepare(&self) -> Result<Prepared, ConfigError> {
        self.rt.validate()?;
        self.safety.validate()?;
        self.telemetry.validate()?;
        self.udp.validate()?;
        self.orders.validate()?;
        let params = self.params()?;
        let ctrl = self.controller_config()?;
        // A delay the estimate is not told shifts it by the difference
        // times t_s (rf_control::drive_lag): the UDP link's must be stated.
        if ctrl.drive_lag.enabled
            && self.io.backend == BackendKind::Udp
            && ctrl.delay_steps.is_none()
        {
            return Err(ConfigError::invalid(
                "controller.delay_steps",
                "none",
                "the measurement delay of the udp link in samples, given with \
                 controller.drive_lag.enabled (a delay the estimate is not told shifts \
                 T_1y and T_1x by the difference times t_s)",
            ));
        }
        let plant_params = self.plant_params()?;
        let sim = self
            .plant
            .sim_config(plant_params)
            .map_err(|e| ConfigError::from_control("plant", e))?;
        let observer_delay = self.observer_delay(&ctrl);
        if ctrl.observer != ObserverKind::State && observer_delay > rf_control::settings::MAX_DELAY
        {
            let key = if ctrl.delay_steps.is_some() {
                "controller.delay_steps"
            } else {
                "plant.delay_steps"
            };
            return Err(ConfigError::invalid(
                key,
                observer_delay,
                format!(
                    "must be <= {} samples (the observer's delay compensation)",
                    rf_control::settings::MAX_DELAY
                ),
            ));
        }
        let (ts, dir) = (self.ts(), &self.base_dir);
        let commands = match self.trajectory.source {
            TrajSource::Commands => Some(self.trajectory.commands(&params, ts, dir, &ctrl)?),
            _ => None,
        };
        let traj = self
            .trajectory
            .build(&params, ts, dir, commands.as_deref(), &ctrl)?;
        // Shaped in the planner if `controller.shaper` asks (a CSV without
        // its plan cannot be).
        let traj = rf_control::shaping::shape_trajectory(&traj, &params, &ctrl)
            .map_err(|e| ConfigError::from_control("controller", e))?
            .into_owned();
        // The control loop's own checks (reference over the whole
        // trajectory, the observer's models).
        rf_control::ControlLoop::new(params, ctrl, &traj, observer_delay)
            .map_err(|e| ConfigError::from_control("controller", e))?;
        let bind = self.udp.addr("udp.bind", &self.udp.bind)?;
        let peer = self.udp.addr("udp.peer", &self.udp.peer)?;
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

    /// The run's settings as `rf.simulate` takes them: what the sim backend
    /// runs, for `rackfeeder simulate --config`.
    pub fn run_settings(&self) -> Result<(ControllerConfig, PlantSettings), ConfigError> {
        let ctrl = self.controller_config()?;
        self.plant
            .validate()
            .map_err(|e| ConfigError::from_control("plant", e))?;
        Ok((ctrl, self.plant))
    }
}

/// The value at a dotted key of `t`, as written (empty if absent).
fn lookup(t: &toml::Table, key: &str) -> String {
    let mut parts = key.split('.');
    let mut v = parts.next().and_then(|k| t.get(k));
    for k in parts {
        v = v.and_then(|x| x.get(k));
    }
    v.map_or_else(String::new, |x| x.to_string())
}
