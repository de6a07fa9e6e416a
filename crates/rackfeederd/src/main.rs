//! `rackfeederd --config daemon.toml [--check] [--cycles N] [--duration S] [--no-rt] [--fast]`

use clap::Parser;
use rackfeederd::{DaemonConfig, RunOptions, RunState};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

/// The rack-feeder control daemon (3 ms cycle, sim or UDP backend).
#[derive(Parser, Debug)]
#[command(name = "rackfeederd", version)]
struct Cli {
    /// The configuration file (TOML, see docs/daemon.md).
    #[arg(long, short)]
    config: PathBuf,
    /// Validate the configuration and exit.
    #[arg(long)]
    check: bool,
    /// Stop (controlled) after this many cycles.
    #[arg(long)]
    cycles: Option<u64>,
    /// Stop (controlled) after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Do not ask for SCHED_FIFO / mlockall / CPU affinity.
    #[arg(long)]
    no_rt: bool,
    /// Run as fast as possible instead of every period (sim backend only;
    /// for tests).
    #[arg(long)]
    fast: bool,
    /// Override telemetry.path.
    #[arg(long)]
    telemetry: Option<PathBuf>,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let mut cfg = match DaemonConfig::load(&cli.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rackfeederd: {e}");
            return ExitCode::from(2);
        }
    };
    if let Some(t) = cli.telemetry {
        cfg.telemetry.path = std::env::current_dir().map(|d| d.join(&t)).unwrap_or(t);
    }
    if let Some(d) = cli.duration {
        if !(d.is_finite() && d > 0.0) {
            eprintln!("rackfeederd: invalid --duration {d}: must be > 0 s");
            return ExitCode::from(2);
        }
    }
    if cli.fast && cfg.io.backend != rackfeederd::config::BackendKind::Sim {
        eprintln!("rackfeederd: --fast needs io.backend = \"sim\"");
        return ExitCode::from(2);
    }
    match cfg.prepare() {
        Ok(p) => {
            if cli.check {
                println!(
                    "config OK: {} samples ({:.3} s) at t_s = {} s, backend {:?}",
                    p.traj.len(),
                    p.traj.len() as f64 * p.ctrl.ts,
                    p.ctrl.ts,
                    cfg.io.backend
                );
                return ExitCode::SUCCESS;
            }
        }
        Err(e) => {
            eprintln!("rackfeederd: {e}");
            return ExitCode::from(2);
        }
    }
    rackfeederd::rt::install_signal_handlers();
    let opts = RunOptions {
        fast: cli.fast,
        no_rt: cli.no_rt,
        max_cycles: cli.cycles,
        max_duration: cli.duration.map(Duration::from_secs_f64),
        watch_signals: true,
        quiet: false,
    };
    match rackfeederd::run(&cfg, &opts) {
        Ok(s) => {
            if s.final_state == RunState::Faulted {
                eprintln!("rackfeederd: faulted: {}", s.stop_reason.name());
                ExitCode::from(3)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("rackfeederd: {e}");
            ExitCode::from(1)
        }
    }
}
