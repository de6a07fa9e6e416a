//! The plant-simulator peer for hardware-in-the-loop tests: a [`SimPlant`]
//! (design or truth plant, full-state or rig sensors) behind the UDP
//! protocol, with fault injection.
//!
//! Until the first command arrives it sends a sensor frame of the initial
//! state every period (flagged `FRAME_RESTART`: a peer that has applied no
//! command announces the start of its sequence); then, for every valid command frame, it holds the
//! commands over t_s, and answers with one sensor frame (`ack` = the
//! command's sequence number) — lockstep with the daemon. It checks every
//! command it receives (finite, within the limits) and stops by itself
//! after `idle_timeout` without commands (or `max_duration`).
//!
//! With `orders_socket` it follows the daemon's order events there and
//! puts each order's payload on its plant's cage when the move starts
//! ([`follow`]; the UDP frames carry no payload).

pub mod follow;

use crate::protocol::{CommandFrame, SensorFrame, FRAME_RESTART};
use crate::sim::SimPlant;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A fault injected into the reply to the `at`-th command (1-based), for
/// `count` consecutive replies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub kind: FaultKind,
    pub at: u64,
    pub count: u64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultKind {
    /// Send nothing.
    Drop,
    /// y_S = NaN.
    Nan,
    /// Flip a payload bit after the CRC was computed.
    Crc,
    /// Version 2 instead of 1.
    Version,
    /// Send the previous frame again (old sequence number) instead.
    Replay,
    /// Send this many frames at once (consecutive sequence numbers).
    Burst(u32),
    /// An impossible cage height (x_K = 100 m).
    Impossible,
    /// This frame's sequence number is 2^64 − 1 (the next ones continue
    /// the peer's own count).
    MaxSeq,
    /// The peer restarts: its sequence starts again at 1 with a restart
    /// announcement (`FRAME_RESTART`, `ack = 0`) instead of this reply.
    Restart,
    /// The peer restarts without announcing it: its sequence starts again
    /// at 1 with ordinary replies.
    SilentRestart,
}

impl Fault {
    /// Parses `KIND@AT[xCOUNT]`, KIND one of drop, nan, crc, version,
    /// replay, burstN, impossible, maxseq, restart, silent-restart; e.g.
    /// `drop@100x3`, `burst5@300`.
    pub fn parse(s: &str) -> Result<Fault, String> {
        let (kind, rest) = s
            .split_once('@')
            .ok_or_else(|| format!("fault {s:?}: expected KIND@AT[xCOUNT]"))?;
        let (at, count) = match rest.split_once('x') {
            Some((a, c)) => (a, c),
            None => (rest, "1"),
        };
        let at: u64 = at.parse().map_err(|_| format!("fault {s:?}: bad AT"))?;
        let count: u64 = count
            .parse()
            .map_err(|_| format!("fault {s:?}: bad COUNT"))?;
        let kind = match kind {
            "drop" => FaultKind::Drop,
            "nan" => FaultKind::Nan,
            "crc" => FaultKind::Crc,
            "version" => FaultKind::Version,
            "replay" => FaultKind::Replay,
            "impossible" => FaultKind::Impossible,
            "maxseq" => FaultKind::MaxSeq,
            "restart" => FaultKind::Restart,
            "silent-restart" => FaultKind::SilentRestart,
            k if k.starts_with("burst") => {
                let n = k[5..].parse().unwrap_or(4);
                FaultKind::Burst(n)
            }
            k => return Err(format!("fault {s:?}: unknown kind {k:?}")),
        };
        Ok(Fault { kind, at, count })
    }
}

/// The peer's configuration.
#[allow(non_snake_case)]
pub struct PeerConfig {
    /// Where the peer listens (the daemon's `udp.peer`).
    pub bind: SocketAddr,
    /// The daemon (its `udp.bind`).
    pub daemon: SocketAddr,
    pub plant: SimPlant,
    pub ts: f64,
    pub v_S_max: f64,
    pub v_K_max: f64,
    pub faults: Vec<Fault>,
    /// Stop after this long without a command (once one has arrived), or
    /// without the first command.
    pub idle_timeout: Duration,
    pub max_duration: Duration,
    /// The daemon's control socket: follow its order events and carry each
    /// order's payload ([`follow`]); none = the plant's own m_K throughout.
    pub orders_socket: Option<PathBuf>,
}

/// What the peer saw.
#[derive(Debug, Clone, Default)]
pub struct PeerReport {
    pub commands: u64,
    pub bad_command_frames: u64,
    pub out_of_order_commands: u64,
    pub frames_sent: u64,
    pub faults_injected: u64,
    pub non_finite_commands: u64,
    pub out_of_limit_commands: u64,
    pub max_abs_v_S: f64,
    pub max_abs_v_K: f64,
    pub last_state: u32,
    pub final_truth: [f64; 6],
    pub plant_errors: u64,
    /// Whether the peer subscribed to the daemon's order events.
    pub followed_orders: bool,
    /// The payload changes put on the plant, in order: each with the
    /// daemon cycle its move began and the plant steps taken with the
    /// previous payload after that (see [`follow::lag_steps`]).
    pub payloads: Vec<(follow::PayloadChange, u64)>,
    /// The most steps of any change in `payloads`.
    pub max_payload_lag_steps: u64,
}

fn fault_for(faults: &[Fault], i: u64) -> Option<FaultKind> {
    faults
        .iter()
        .find(|f| i >= f.at && i < f.at + f.count)
        .map(|f| f.kind)
}

/// Puts a payload the daemon announced on the plant; `done` is the last
/// command the plant has stepped with.
fn take_payload(
    follower: &mut Option<follow::Follower>,
    plant: &mut SimPlant,
    rep: &mut PeerReport,
    done: u64,
) {
    if let Some(ch) = follower.as_mut().and_then(follow::Follower::poll) {
        plant.set_payload(ch.payload_kg);
        let lag = follow::lag_steps(&ch, done);
        rep.payloads.push((ch, lag));
        rep.max_payload_lag_steps = rep.max_payload_lag_steps.max(lag);
    }
}

/// Runs the peer until it times out.
pub fn run(mut cfg: PeerConfig) -> std::io::Result<PeerReport> {
    let sock = UdpSocket::bind(cfg.bind)?;
    let period = Duration::from_secs_f64(cfg.ts);
    sock.set_read_timeout(Some(period))?;
    let mut rep = PeerReport::default();
    let mut seq = 0u64;
    let mut last_cmd_seq = 0u64;
    let mut prev_frame: Option<[u8; crate::protocol::SENSOR_FRAME_LEN]> = None;
    let started = Instant::now();
    let mut last_rx = Instant::now();
    let now_ns = |t: &Instant| t.elapsed().as_nanos() as u64;
    let mut buf = [0u8; 256];
    let mut follower = cfg
        .orders_socket
        .take()
        .map(|p| follow::Follower::new(p, cfg.ts));
    loop {
        if started.elapsed() > cfg.max_duration || last_rx.elapsed() > cfg.idle_timeout {
            break;
        }
        match sock.recv_from(&mut buf) {
            Ok((n, from)) => {
                if from != cfg.daemon {
                    continue;
                }
                let Ok(c) = CommandFrame::decode(&buf[..n]) else {
                    rep.bad_command_frames += 1;
                    continue;
                };
                if c.seq <= last_cmd_seq {
                    rep.out_of_order_commands += 1;
                    continue;
                }
                last_cmd_seq = c.seq;
                last_rx = Instant::now();
                rep.commands += 1;
                rep.last_state = c.state;
                if !(c.v_S.is_finite() && c.v_K.is_finite()) {
                    rep.non_finite_commands += 1;
                    continue;
                }
                if c.v_S.abs() > cfg.v_S_max || c.v_K.abs() > cfg.v_K_max {
                    rep.out_of_limit_commands += 1;
                }
                rep.max_abs_v_S = rep.max_abs_v_S.max(c.v_S.abs());
                rep.max_abs_v_K = rep.max_abs_v_K.max(c.v_K.abs());
                // A payload announced by now rides on this step already.
                take_payload(&mut follower, &mut cfg.plant, &mut rep, c.seq - 1);
                cfg.plant.write(c.v_S, c.v_K);
                let values = cfg.plant.read().frame_values();
                let i = rep.commands;
                let fault = fault_for(&cfg.faults, i);
                if fault.is_some() {
                    rep.faults_injected += 1;
                }
                let mut frames = 1u32;
                let mut f = SensorFrame {
                    seq: 0,
                    timestamp_ns: now_ns(&started),
                    ack: c.seq,
                    values,
                    flags: 0,
                };
                match fault {
                    Some(FaultKind::Drop) => continue,
                    Some(FaultKind::Nan) => f.values[0] = f64::NAN,
                    Some(FaultKind::Impossible) => f.values[4] = 100.0,
                    Some(FaultKind::Burst(n)) => frames = n.max(1),
                    Some(FaultKind::Restart) => {
                        seq = 0;
                        f.ack = 0;
                        f.flags = FRAME_RESTART;
                    }
                    Some(FaultKind::SilentRestart) => seq = 0,
                    Some(FaultKind::Replay) => {
                        if let Some(p) = prev_frame {
                            sock.send_to(&p, cfg.daemon)?;
                            rep.frames_sent += 1;
                            continue;
                        }
                    }
                    _ => {}
                }
                for _ in 0..frames {
                    seq += 1;
                    f.seq = if fault == Some(FaultKind::MaxSeq) {
                        u64::MAX
                    } else {
                        seq
                    };
                    let mut b = f.encode();
                    prev_frame = Some(b);
                    match fault {
                        Some(FaultKind::Crc) => b[40] ^= 0x10,
                        Some(FaultKind::Version) => b[4] = 2,
                        _ => {}
                    }
                    sock.send_to(&b, cfg.daemon)?;
                    rep.frames_sent += 1;
                }
            }
            Err(e)
                if e.kind() == std::io::ErrorKind::WouldBlock
                    || e.kind() == std::io::ErrorKind::TimedOut =>
            {
                take_payload(&mut follower, &mut cfg.plant, &mut rep, last_cmd_seq);
                if rep.commands == 0 {
                    // Announce the initial state until the daemon answers.
                    seq += 1;
                    let s = cfg.plant.ideal_frame_values();
                    let f = SensorFrame {
                        seq,
                        timestamp_ns: now_ns(&started),
                        ack: 0,
                        values: s,
                        flags: FRAME_RESTART,
                    };
                    let b = f.encode();
                    prev_frame = Some(b);
                    sock.send_to(&b, cfg.daemon)?;
                    rep.frames_sent += 1;
                }
            }
            Err(e) => return Err(e),
        }
    }
    rep.final_truth = cfg.plant.truth();
    rep.plant_errors = cfg.plant.errors();
    rep.followed_orders = follower.is_some_and(|f| f.subscribed);
    Ok(rep)
}
