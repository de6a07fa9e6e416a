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
//! so the plant takes the payload a step or a few late; [`lag_steps`]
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
    /// Whether the peer has subscribed at least once.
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
        if self.conn.is_some() || Instant::now() < self.next_try {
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
    /// change in it. While not connected (the daemon not up yet, or gone and
    /// perhaps restarting) it tries to connect every few ms.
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

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn payloads_from_events_and_the_listing() {
        let ts = 0.003;
        let ev = json!({"event": "order_started", "id": "a", "payload_kg": 2.5, "t": 3.0});
        assert_eq!(
            payload_of(&ev, ts),
            Some(PayloadChange {
                payload_kg: 2.5,
                cycle: 1000
            })
        );
        assert_eq!(
            payload_of(&json!({"event": "order_done", "t": 3.0}), ts),
            None
        );
        assert_eq!(
            payload_of(&json!({"ok": true, "subscribed": true}), ts),
            None
        );
        // The listing: the running order, else the newest finished one that
        // started (a cancelled one never did).
        let running = json!({"ok": true, "orders": [
            {"status": "running", "payload_kg": 1.0, "started_t": 0.3},
            {"status": "queued", "payload_kg": 7.0, "started_t": null}],
            "finished": [{"status": "done", "payload_kg": 4.0, "started_t": 0.1}]});
        assert_eq!(
            payload_of(&running, ts).map(|c| (c.payload_kg, c.cycle)),
            Some((1.0, 100))
        );
        let idle = json!({"ok": true, "orders": [], "finished": [
            {"status": "cancelled", "payload_kg": 9.0, "started_t": null},
            {"status": "done", "payload_kg": 4.0, "started_t": 0.6}]});
        assert_eq!(
            payload_of(&idle, ts).map(|c| (c.payload_kg, c.cycle)),
            Some((4.0, 200))
        );
        let fresh = json!({"ok": true, "orders": [], "finished": []});
        assert_eq!(payload_of(&fresh, ts), None);
    }

    #[test]
    fn lag_counts_the_steps_with_the_old_payload() {
        let ch = PayloadChange {
            payload_kg: 1.0,
            cycle: 10,
        };
        // The move's first command is seq 11: taken before it, no lag.
        assert_eq!(lag_steps(&ch, 10), 0);
        // Commands 11 and 12 already stepped the plant.
        assert_eq!(lag_steps(&ch, 12), 2);
        assert_eq!(lag_steps(&ch, 3), 0);
    }
}
