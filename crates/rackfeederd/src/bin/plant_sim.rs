//! `rackfeeder-plant-sim --udp --config daemon.toml [--follow-orders] [--fault drop@100x3 ...]`
//!
//! The plant-simulator peer: the simulated plant of the config's `[plant]`
//! section (design or truth) behind the UDP protocol, at
//! the daemon's `udp.peer` address, answering the daemon at `udp.bind`.
//! With `--follow-orders` its cage carries each transport order's payload,
//! learnt from the daemon's order events on `control.socket`.

use clap::Parser;
use rackfeederd::peer::{Fault, PeerConfig};
use rackfeederd::sim::SimPlant;
use rackfeederd::DaemonConfig;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser, Debug)]
#[command(name = "rackfeeder-plant-sim", version)]
struct Cli {
    /// Serve the UDP protocol (the only transport).
    #[arg(long)]
    udp: bool,
    /// The daemon's configuration (params, trajectory start, sim sensors, udp addresses).
    #[arg(long, short)]
    config: PathBuf,
    /// Faults to inject: `KIND@AT[xCOUNT]` (drop, nan, crc, version, replay, burstN, impossible, maxseq, restart, silent-restart).
    #[arg(long)]
    fault: Vec<String>,
    /// Carry each order's payload: subscribe to the order events on the
    /// config's `control.socket` (needs `orders.enabled`).
    #[arg(long)]
    follow_orders: bool,
    /// Exit after this many ms without a command.
    #[arg(long, default_value_t = 1000)]
    idle_timeout_ms: u64,
    /// Exit after this many seconds in any case.
    #[arg(long, default_value_t = 600.0)]
    max_duration: f64,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if !cli.udp {
        eprintln!("rackfeeder-plant-sim: only --udp is supported");
        return ExitCode::from(2);
    }
    let cfg = match DaemonConfig::load(&cli.config) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rackfeeder-plant-sim: {e}");
            return ExitCode::from(2);
        }
    };
    let p = match cfg.prepare() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("rackfeeder-plant-sim: {e}");
            return ExitCode::from(2);
        }
    };
    let orders_socket = match (cli.follow_orders, cfg.socket_path()) {
        (false, _) => None,
        (true, Some(s)) if cfg.orders.enabled => Some(s),
        (true, _) => {
            eprintln!(
                "rackfeeder-plant-sim: --follow-orders needs orders.enabled = true and control.socket in {}",
                cli.config.display()
            );
            return ExitCode::from(2);
        }
    };
    let mut faults = Vec::new();
    for f in &cli.fault {
        match Fault::parse(f) {
            Ok(f) => faults.push(f),
            Err(e) => {
                eprintln!("rackfeeder-plant-sim: {e}");
                return ExitCode::from(2);
            }
        }
    }
    // The plant and sensors of the config's [plant] section: the design or
    // truth plant, full-state sensors for observer "state", else the rig's
    // (y_S, x_K, gauge; velocities sent as NaN = not measured).
    let plant = match SimPlant::of_config(&p) {
        Ok(pl) => pl,
        Err(e) => {
            eprintln!("rackfeeder-plant-sim: {e}");
            return ExitCode::from(2);
        }
    };
    let pc = PeerConfig {
        bind: p.peer,
        daemon: p.bind,
        plant,
        ts: p.ctrl.ts,
        v_S_max: p.ctrl.v_S_max,
        v_K_max: p.ctrl.v_K_max,
        faults,
        idle_timeout: Duration::from_millis(cli.idle_timeout_ms),
        max_duration: Duration::from_secs_f64(cli.max_duration),
        orders_socket,
    };
    match rackfeederd::peer::run(pc) {
        Ok(r) => {
            eprintln!("rackfeeder-plant-sim: {r:?}");
            if r.non_finite_commands > 0 || r.out_of_limit_commands > 0 {
                ExitCode::from(4)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("rackfeeder-plant-sim: {e}");
            ExitCode::from(1)
        }
    }
}
