//! # rackfeederd: the standalone 3 ms rack-feeder control daemon
//!
//! - [`config`]: the TOML configuration, validated before the loop.
//! - [`engine`]: the state machine, plausibility checks, safety budgets,
//!   controlled stop; [`state`]: its states and stop reasons; [`cycle`]: what
//!   a cycle reads and produces; [`miss_window`]: the deadline-miss budget.
//! - [`daemon`]: the per-cycle function and the periodic loop; [`shared`]:
//!   its requests and the status it publishes.
//! - [`sim`] / [`udp`]: the I/O backends; [`protocol`]: the UDP frames.
//! - [`telemetry`]: the lock-free ring and the CSV drain thread.
//! - [`stats`]: lock-free latency histograms; [`rt`]: clock, sleeps, SCHED_FIFO.
//! - [`control`]: the Unix-domain JSON-lines control socket.
//! - [`orders`]: transport orders taken while running (plan, queue, events).
//! - [`peer`]: the plant-simulator peer (`rackfeeder-plant-sim`).
//!
//! See docs/daemon.md and docs/protocol.md.

#![allow(non_snake_case)]

pub mod config;
pub mod control;
pub mod cycle;
pub mod daemon;
pub mod engine;
pub mod miss_window;
pub mod orders;
pub mod peer;
pub mod protocol;
pub mod rt;
pub mod shared;
pub mod sim;
pub mod state;
pub mod stats;
pub mod telemetry;
pub mod udp;

pub use config::{ConfigError, DaemonConfig};
pub use daemon::{run, Daemon, RunOptions, Summary};
pub use engine::{flags, Engine, RunState, StopReason};
