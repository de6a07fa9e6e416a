//! The daemon's own sections: backend, UDP, real time, safety, telemetry,
//! control socket, run behaviour; each with its defaults and one `validate()`.

use super::error::{check_pos, err, ConfigError};
use serde::Deserialize;
use std::path::PathBuf;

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

/// An error unless `v` lies in `range` (`unit` follows the range in the message).
fn in_range<T: PartialOrd + std::fmt::Display>(
    key: &str,
    v: T,
    range: std::ops::RangeInclusive<T>,
    unit: &str,
) -> Result<(), ConfigError> {
    if range.contains(&v) {
        Ok(())
    } else {
        let rule = format!("must be in {}..={}{unit}", range.start(), range.end());
        err(key, v, &rule)
    }
}

impl RtSection {
    /// Checks the period, spin, priority and CPU.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range("rt.period_us", self.period_us, 500..=1_000_000, " µs")?;
        if self.spin_us >= self.period_us {
            return err("rt.spin_us", self.spin_us, "must be < rt.period_us");
        }
        in_range("rt.priority", self.priority, 0..=99, " (0 = no SCHED_FIFO)")?;
        if let Some(cpu) = self.cpu {
            let n = std::thread::available_parallelism().map_or(1, |n| n.get());
            if cpu >= n.max(libc::CPU_SETSIZE as usize).min(1024) {
                return err("rt.cpu", cpu, "no such CPU");
            }
        }
        Ok(())
    }

    /// The sampling time t_s = period \[s\].
    pub fn ts(&self) -> f64 {
        self.period_us as f64 / 1e6
    }
}

impl SafetySection {
    /// Checks the decelerations, plausibility limits and deadline window.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check_pos("safety.decel_y", self.decel_y)?;
        if !(self.deadline_miss_window_s.is_finite() && self.deadline_miss_window_s >= 0.0) {
            return err(
                "safety.deadline_miss_window_s",
                self.deadline_miss_window_s,
                "must be finite and >= 0 s (0 = the whole run)",
            );
        }
        check_pos("safety.decel_x", self.decel_x)?;
        check_pos("safety.max_speed", self.max_speed)?;
        check_pos("safety.max_deflection", self.max_deflection)?;
        check_pos("safety.max_deflection_rate", self.max_deflection_rate)?;
        if !(self.y_min.is_finite() && self.y_max.is_finite() && self.y_min < self.y_max) {
            return err(
                "safety.y_min",
                format!("{} (y_max = {})", self.y_min, self.y_max),
                "must be finite with y_min < y_max",
            );
        }
        Ok(())
    }
}

impl TelemetrySection {
    /// Checks the ring capacity.
    pub fn validate(&self) -> Result<(), ConfigError> {
        in_range(
            "telemetry.ring_capacity",
            self.ring_capacity,
            16..=10_000_000,
            "",
        )
    }
}

impl UdpSection {
    /// Checks the frame age (the addresses are checked by [`UdpSection::addr`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.max_frame_age == 0 {
            return err("udp.max_frame_age", 0, "must be >= 1");
        }
        Ok(())
    }

    /// The address of `key` (`udp.bind` or `udp.peer`): an IP:port, loopback
    /// unless `allow_remote`.
    pub fn addr(&self, key: &str, s: &str) -> Result<std::net::SocketAddr, ConfigError> {
        let a: std::net::SocketAddr = s.parse().map_err(|_| {
            ConfigError::invalid(key, format!("{s:?}"), "must be an IP:port address")
        })?;
        if !self.allow_remote && !a.ip().is_loopback() {
            return err(
                key,
                format!("{s:?}"),
                "must be a loopback address unless udp.allow_remote = true",
            );
        }
        Ok(a)
    }
}
