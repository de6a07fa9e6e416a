//! The payload of the peer's simulated plant, from the daemon's order
//! events.
//!
//! A drive never receives "the payload": on the machine the load changes
//! because the load handler picked it up, and the daemon knows it from the
//! order. The plant simulator stands in for the machine *and* the world
//! around it, so it learns the payload where the world's information is:
//! it subscribes to the daemon's control socket (`{"cmd":"subscribe"}`, the
//! public event stream any client may read) and puts each
//! `order_started`'s `payload_kg` on its cage. The UDP protocol is left as
//! it is. On connecting it asks `{"cmd":"orders"}` for the payload of an
//! order already running (or the last one started).
//!
//! The event reaches the peer after the command of the move's first cycle
//! (the daemon's control thread forwards it within about a millisecond),
//! so the plant takes the payload a step or a few late; [`Follower::apply`]
//! reports that lag. Not real-time code: it allocates.

use serde_json::Value;
use std::io::{BufRead, BufReader, ErrorKind, Write};
use std::os::unix::net::UnixStream;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often a missing socket is tried again.
const RETRY: Duration = Duration::from_millis(5);

/// A payload change: the kilograms and the daemon cycle whose move they
/// belong to (its command frame has `seq` = cycle + 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadChange {
    pub payload_kg: f64,
    pub cycle: u64,
}

/// Follows the order events on the daemon's control socket.
pub struct Follower {
    path: PathBuf,
    ts: f64,
    conn: Option<BufReader<UnixStream>>,
    next_try: Instant,
    line: Vec<u8>,
    /// Whether the socket was ever connected and subscribed.
    pub subscribed: bool,
}

impl Follower {
    /// Follows the socket at `path` of a daemon with period `ts` \[s\].
    pub fn new(path: PathBuf, ts: f64) -> Self {
        Follower {
            path,
            ts,
            conn: None,
            next_try: Instant::now(),
            line: Vec::new(),
            subscribed: false,
        }
    }

    fn connect(&mut self) {
        if self.subscribed || Instant::now() < self.next_try {
            return;
        }
        self.next_try = Instant::now() + RETRY;
        let Ok(mut s) = UnixStream::connect(&self.path) else {
            return;
        };
        let sent = writeln!(s, "{{\"cmd\":\"subscribe\"}}\n{{\"cmd\":\"orders\"}}");
        if sent.is_ok() && s.set_nonblocking(true).is_ok() {
            self.conn = Some(BufReader::new(s));
            self.subscribed = true;
        }
    }

    /// Reads what has arrived (never blocks) and returns the newest payload
    /// change in it. Connects (again every few ms) until it has subscribed
    /// once; a daemon that went away is not followed further.
    pub fn poll(&mut self) -> Option<PayloadChange> {
        self.connect();
        let conn = self.conn.as_mut()?;
        let mut newest = None;
        loop {
            match conn.read_until(b'\n', &mut self.line) {
                Ok(0) => {
                    self.conn = None;
                    break;
                }
                Ok(_) if self.line.ends_with(b"\n") => {
                    if let Ok(v) = serde_json::from_slice::<Value>(&self.line) {
                        newest = payload_of(&v, self.ts).or(newest);
                    }
                    self.line.clear();
                }
                Ok(_) => {}
                Err(e) if e.kind() == ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == ErrorKind::Interrupted => {}
                Err(_) => {
                    self.conn = None;
                    break;
                }
            }
        }
        newest
    }
}

/// The payload a line announces: an `order_started` event, or in the
/// `orders` listing the running order, else the last one started (`ts`
/// turns the daemon time `t` = cycle · t_s into the cycle).
fn payload_of(v: &Value, ts: f64) -> Option<PayloadChange> {
    let change = |kg: &Value, t: &Value| {
        Some(PayloadChange {
            payload_kg: kg.as_f64()?,
            cycle: (t.as_f64()? / ts).round().max(0.0) as u64,
        })
    };
    if v["event"] == "order_started" {
        return change(&v["payload_kg"], &v["t"]);
    }
    let orders = v["orders"].as_array()?;
    let o = orders
        .iter()
        .find(|o| o["status"] == "running")
        .or_else(|| {
            v["finished"]
                .as_array()?
                .iter()
                .find(|o| !o["started_t"].is_null())
        })?;
    change(&o["payload_kg"], &o["started_t"])
}

/// Steps the plant took with the old payload: the change belongs to the
/// command `cycle + 1`, and the plant takes it before command
/// `last_cmd_seq + 1`.
pub fn lag_steps(change: &PayloadChange, last_cmd_seq: u64) -> u64 {
    last_cmd_seq.saturating_sub(change.cycle)
}
