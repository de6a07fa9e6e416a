//! The local control socket: a Unix-domain stream socket (mode 0600)
//! speaking JSON lines. One request per line, one JSON reply per line:
//!
//! - `{"cmd":"status"}` → state, cycles, latency statistics, fault counters
//! - `{"cmd":"start"}`, `{"cmd":"stop"}`, `{"cmd":"reset"}`
//! - `{"cmd":"params","file":"p.toml"}` or `{"cmd":"params","set":{"m_K":12.0}}`
//!   → a control loop (controller and observer) with the new parameters is
//!   built here (off the real-time thread) and swapped in by the cycle
//!   between moves.
//!
//! Everything here runs on a non-real-time thread; it talks to the cycle
//! only through lock-free rings and atomics.

use crate::orders::OrderBook;
use crate::shared::{Request, Retired, Shared};
use crate::state::{AdaptState, RunState, StopReason};
use rf_control::{ControlLoop, ControllerConfig};
use rf_traj::Trajectory;
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What the control thread needs.
pub struct ControlContext {
    pub shared: Arc<Shared>,
    pub requests: rtrb::Producer<Request>,
    pub retired: rtrb::Consumer<Retired>,
    pub ctrl_cfg: ControllerConfig,
    /// The measurement delay the observer compensates \[samples\].
    pub observer_delay: usize,
    pub traj: Trajectory,
    pub base_dir: PathBuf,
    /// The order book (orders mode).
    pub orders: Option<OrderBook>,
    /// Connections subscribed to the events (kept by the control thread).
    pub subscribers: usize,
}

/// The running control thread.
pub struct ControlHandle {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    path: PathBuf,
}

impl ControlHandle {
    /// Stops the thread and removes the socket file.
    pub fn stop(mut self) {
        self.stop.store(true, Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Binds the socket (replacing a stale one), sets mode 0600 and serves it.
pub fn spawn(path: &Path, mut ctx: ControlContext) -> std::io::Result<ControlHandle> {
    if path.exists() {
        // A live daemon would answer; a stale file is removed.
        if UnixStream::connect(path).is_ok() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::AddrInUse,
                "another daemon is listening on this socket",
            ));
        }
        std::fs::remove_file(path)?;
    }
    let listener = UnixListener::bind(path)?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))?;
    listener.set_nonblocking(true)?;
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    let thread = std::thread::Builder::new()
        .name("rf-control".into())
        .spawn(move || {
            let mut clients: Vec<Client> = Vec::new();
            while !stop2.load(Relaxed) {
                // Drop controllers the cycle has replaced.
                while ctx.retired.pop().is_ok() {}
                while let Ok((s, _)) = listener.accept() {
                    let _ = s.set_nonblocking(true);
                    if let Ok(w) = s.try_clone() {
                        clients.push(Client {
                            r: BufReader::new(s),
                            w,
                            line: Vec::new(),
                            skipping: false,
                            subscribed: false,
                        });
                    }
                }
                clients.retain_mut(|c| serve(c, &mut ctx));
                broadcast(&mut ctx, &mut clients);
                ctx.subscribers = clients.iter().filter(|c| c.subscribed).count();
                // Orders are served within a millisecond (their delay to
                // motion counts), the other requests within 10 ms.
                let poll = if ctx.orders.is_some() { 1 } else { 10 };
                std::thread::sleep(Duration::from_millis(poll));
            }
            // The events of the last cycles before the exit.
            broadcast(&mut ctx, &mut clients);
        })?;
    Ok(ControlHandle {
        stop,
        thread: Some(thread),
        path: path.to_path_buf(),
    })
}

/// Sends the cycle's order events to the subscribers (a subscriber that
/// cannot keep up is dropped).
fn broadcast(ctx: &mut ControlContext, clients: &mut Vec<Client>) {
    if let Some(book) = &mut ctx.orders {
        let lines = book.pump();
        if !lines.is_empty() {
            clients.retain_mut(|c| {
                !c.subscribed || lines.iter().all(|l| writeln!(c.w, "{l}").is_ok())
            });
        }
    }
}

/// Longest request line accepted \[bytes\].
const MAX_REQUEST_LEN: usize = 64 * 1024;

/// One connected client and the part of a request line read so far.
struct Client {
    r: BufReader<UnixStream>,
    w: UnixStream,
    line: Vec<u8>,
    /// The rest of an over-long line is being discarded.
    skipping: bool,
    /// Order and state events are streamed to this client.
    subscribed: bool,
}

/// Serves the complete lines available (a line cut by end of input counts
/// as complete); false when the client is gone. A line that is not UTF-8 or
/// is longer than [`MAX_REQUEST_LEN`] gets an error reply (the rest of an
/// over-long line is discarded).
fn serve(c: &mut Client, ctx: &mut ControlContext) -> bool {
    loop {
        match c.r.read_until(b'\n', &mut c.line) {
            Ok(0) => return false,
            Ok(_) if c.skipping => {
                c.skipping = false;
                c.line.clear();
            }
            Ok(_) => {
                let reply = match std::str::from_utf8(&c.line) {
                    Ok(text) => handle(text.trim(), ctx),
                    Err(e) => json!({
                        "ok": false,
                        "error": format!("request is not UTF-8 (invalid byte at offset {})", e.valid_up_to()),
                    }),
                };
                c.line.clear();
                if reply.get("subscribed") == Some(&Value::Bool(true)) {
                    c.subscribed = true;
                }
                if writeln!(c.w, "{reply}").is_err() {
                    return false;
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                // Part of a line may have arrived: keep it for the next round.
                if c.skipping {
                    c.line.clear();
                } else if c.line.len() > MAX_REQUEST_LEN {
                    c.line.clear();
                    c.skipping = true;
                    let reply = json!({
                        "ok": false,
                        "error": format!("request longer than {MAX_REQUEST_LEN} bytes"),
                    });
                    return writeln!(c.w, "{reply}").is_ok();
                }
                return true;
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(_) => return false,
        }
    }
}

/// The status object.
pub fn status(s: &Shared) -> Value {
    let us = |ns: u64| ns as f64 / 1000.0;
    json!({
        "ok": true,
        "state": RunState::from_u8(s.state.load(Relaxed)).name(),
        "stop_reason": StopReason::from_u8(s.reason.load(Relaxed)).name(),
        "cycles": s.cycles.load(Relaxed),
        "sample": s.k.load(Relaxed),
        "lateness_us": {
            "p50": us(s.lateness.quantile(0.5)),
            "p99": us(s.lateness.quantile(0.99)),
            "p999": us(s.lateness.quantile(0.999)),
            "max": us(s.lateness.max()),
        },
        "compute_us": {
            "p50": us(s.compute.quantile(0.5)),
            "p99": us(s.compute.quantile(0.99)),
            "max": us(s.compute.max()),
        },
        "faults": {
            "deadline_misses": s.deadline_misses.load(Relaxed),
            "bad_cycles": s.bad_cycles.load(Relaxed),
            "non_finite": s.non_finite.load(Relaxed),
            "implausible": s.implausible.load(Relaxed),
            "control_errors": s.control_errors.load(Relaxed),
            "limited": s.limited.load(Relaxed),
            "udp_missing": s.udp_missing.load(Relaxed),
            "udp_late": s.udp_late.load(Relaxed),
            "udp_bad_crc": s.udp_bad_crc.load(Relaxed),
            "udp_bad_format": s.udp_bad_format.load(Relaxed),
            "udp_out_of_sequence": s.udp_out_of_sequence.load(Relaxed),
            "udp_peer_restarts": s.udp_restarts.load(Relaxed),
            "udp_sequence_resyncs": s.udp_resyncs.load(Relaxed),
            "udp_burst_superseded": s.udp_superseded.load(Relaxed),
            "udp_foreign": s.udp_foreign.load(Relaxed),
        },
        "adaptation": {
            "m_K_model": f64::from_bits(s.m_K_model.load(Relaxed)),
            "m_K_raw": f64::from_bits(s.m_K_raw.load(Relaxed)),
            "E_model": f64::from_bits(s.E_model.load(Relaxed)),
            "E_raw": f64::from_bits(s.E_raw.load(Relaxed)),
            "last": AdaptState::from_u8(s.adapt.load(Relaxed)).name(),
            "accepted": s.adapt_accepted.load(Relaxed),
            "fallbacks": s.adapt_fallbacks.load(Relaxed),
        },
        "drive_lag": {
            "T_1y_model": f64::from_bits(s.T_1y_model.load(Relaxed)),
            "T_1x_model": f64::from_bits(s.T_1x_model.load(Relaxed)),
            "T_1y_raw": f64::from_bits(s.T_1y_raw.load(Relaxed)),
            "T_1x_raw": f64::from_bits(s.T_1x_raw.load(Relaxed)),
            "T_1y_valid": s.lags_valid.load(Relaxed) & 1 != 0,
            "T_1x_valid": s.lags_valid.load(Relaxed) & 2 != 0,
            "updates": s.lag_updates.load(Relaxed),
        },
        "telemetry_dropped": s.telemetry_dropped.load(Relaxed),
        "param_swaps": s.param_swaps.load(Relaxed),
        "params_pending": s.params_pending.load(Relaxed) != 0,
    })
}

fn push(ctx: &mut ControlContext, r: Request) -> Value {
    match ctx.requests.push(r) {
        Ok(()) => json!({"ok": true}),
        Err(_) => json!({"ok": false, "error": "request queue full"}),
    }
}

/// The request with the non-standard number tokens some encoders write
/// (`NaN`, `Infinity`, `-Infinity`, e.g. Python's json) turned into strings,
/// so that the field holding one is rejected by name rather than the whole
/// line as bad JSON.
fn nan_tolerant(line: &str) -> Option<Value> {
    if !(line.contains("NaN") || line.contains("Infinity")) {
        return None;
    }
    let fixed = line
        .replace("-Infinity", "\"-Infinity\"")
        .replace("Infinity", "\"Infinity\"")
        .replace("\"-\"Infinity\"\"", "\"-Infinity\"")
        .replace("NaN", "\"NaN\"");
    serde_json::from_str(&fixed).ok()
}

fn handle(line: &str, ctx: &mut ControlContext) -> Value {
    let v: Value = match serde_json::from_str(line).or_else(|e| nan_tolerant(line).ok_or(e)) {
        Ok(v) => v,
        Err(e) => return json!({"ok": false, "error": format!("bad JSON: {e}")}),
    };
    let cmd = v.get("cmd").and_then(Value::as_str).unwrap_or("");
    match cmd {
        "status" => {
            let mut s = status(&ctx.shared);
            s["adaptation"]["enabled"] = json!(ctx.ctrl_cfg.adaptation.enabled);
            s["drive_lag"]["enabled"] = json!(ctx.ctrl_cfg.drive_lag.enabled);
            if let Some(book) = &ctx.orders {
                s["orders"] = book.status(&ctx.shared);
                s["orders"]["subscribers"] = json!(ctx.subscribers);
            }
            s
        }
        "start" if ctx.orders.is_some() => {
            json!({"ok": false, "error": "start: orders start themselves (send move)"})
        }
        "move" | "cancel" | "orders" | "order" | "subscribe" => {
            let Some(book) = &mut ctx.orders else {
                return json!({"ok": false, "error": format!("{cmd}: orders are off (orders.enabled = false)")});
            };
            match cmd {
                "move" => book.move_cmd(&v, &ctx.shared),
                "cancel" => book.cancel_cmd(&v, &ctx.shared, &mut ctx.requests),
                "orders" => book.list(&ctx.shared),
                "order" => book.order(&v),
                _ => json!({"ok": true, "subscribed": true}),
            }
        }
        "start" => push(ctx, Request::Start),
        "stop" => push(ctx, Request::Stop),
        "reset" => push(ctx, Request::Reset),
        "params" => {
            let mut table = toml::Table::new();
            if let Some(f) = v.get("file").and_then(Value::as_str) {
                table.insert("file".into(), toml::Value::String(f.into()));
            }
            if let Some(set) = v.get("set").and_then(Value::as_object) {
                for (k, x) in set {
                    let Some(x) = x.as_f64() else {
                        return json!({"ok": false, "error": format!("params.{k}: not a number")});
                    };
                    table.insert(k.clone(), toml::Value::Float(x));
                }
            }
            let p = match crate::config::params_from_table(&table, &ctx.base_dir) {
                Ok(p) => p,
                Err(e) => return json!({"ok": false, "error": e.to_string()}),
            };
            match ControlLoop::new(p, ctx.ctrl_cfg, &ctx.traj, ctx.observer_delay) {
                Ok(c) => {
                    if let Some(book) = &mut ctx.orders {
                        // Orders accepted from now on are planned with them.
                        book.params = p;
                    }
                    let mut r = push(ctx, Request::Swap(Box::new(c)));
                    r["note"] = json!("swapped in between moves");
                    r
                }
                Err(e) => json!({"ok": false, "error": e.to_string()}),
            }
        }
        other => {
            json!({"ok": false, "error": format!("unknown cmd {other:?} (status|start|stop|reset|params|move|cancel|orders|order|subscribe)")})
        }
    }
}
