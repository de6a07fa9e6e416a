//! The control thread's order book: validates and plans orders, hands the
//! plans to the cycle, follows them through the cycle's events, lists the
//! queue and estimates when it will be done. Not real-time: it allocates.

use super::events::{Event, OrderFigures};
use super::segment::{plan, MoveRequest, Segment};
use super::settings::OrdersSection;
use crate::shared::{Request, Shared};
use crate::state::RunState;
use rf_control::ControllerConfig;
use rf_model::Params;
use rf_traj::{Limits, LIMIT_FIELDS};
use serde_json::{json, Map, Value};
use std::collections::VecDeque;
use std::sync::atomic::Ordering::Relaxed;

/// Finished orders kept for `order` / `orders` queries.
const KEEP_FINISHED: usize = 256;
/// A queued order that would start sooner than this can no longer be
/// cancelled \[s\] (the cycle may already be taking it).
const CANCEL_MARGIN_S: f64 = 0.1;
/// The keys a `move` request may carry.
const MOVE_KEYS: [&str; 6] = ["cmd", "id", "to", "payload_kg", "limits", "dwell"];

/// One order as the book follows it.
#[derive(Debug, Clone)]
pub struct Order {
    pub seq: u64,
    /// Sequence numbers of plans replaced by a replan (after a cancel).
    old_seqs: Vec<u64>,
    pub id: String,
    pub req: MoveRequest,
    /// Samples of the plan (move and dwell) and the arrival sample.
    pub samples: usize,
    pub arrival: usize,
    /// "queued", "running", "done", "cancelled", "aborted", "failed".
    pub status: &'static str,
    /// CLOCK_MONOTONIC when the request arrived and when the cycle that
    /// started its move woke \[ns\].
    pub accepted_ns: u64,
    pub started_ns: Option<u64>,
    /// Whether the daemon was idle when it was accepted (its start delay is
    /// then the acceptance-to-motion delay).
    pub accepted_idle: bool,
    pub plan_ns: u64,
    pub started_cycle: Option<u64>,
    pub done_cycle: Option<u64>,
    pub figures: Option<OrderFigures>,
}

impl Order {
    /// The order as a JSON object.
    pub fn to_json(&self, ts: f64) -> Value {
        json!({
            "id": self.id,
            "seq": self.seq,
            "status": self.status,
            "from": self.req.from,
            "to": self.req.to,
            "payload_kg": self.req.payload_kg,
            "dwell": self.req.dwell_s,
            "move_s": self.arrival as f64 * ts,
            "duration_s": self.samples as f64 * ts,
            "plan_ms": self.plan_ns as f64 * 1e-6,
            "accepted_idle": self.accepted_idle,
            "start_delay_ms": self.started_ns.map(|s| s.saturating_sub(self.accepted_ns) as f64 * 1e-6),
            "started_t": self.started_cycle.map(|c| c as f64 * ts),
            "done_t": self.done_cycle.map(|c| c as f64 * ts),
            "result": self.figures.map(|f| f.to_json()),
        })
    }
}

/// The order book.
pub struct OrderBook {
    settings: OrdersSection,
    limits: Limits,
    /// The design parameters orders are planned with (payload added).
    pub params: Params,
    ctrl: ControllerConfig,
    /// The measurement delay the observer compensates \[samples\].
    delay_steps: usize,
    y_range: (f64, f64),
    max_payload: f64,
    plans: rtrb::Producer<Box<Segment>>,
    events: rtrb::Consumer<Event>,
    next_seq: u64,
    /// The running order (if any) first, then the queued ones in order.
    active: VecDeque<Order>,
    finished: VecDeque<Order>,
    /// Where the last plan ends and its sequence number, for an empty book.
    tail: ([f64; 2], u64),
    /// A controlled stop ended the chain: the next plan starts where the
    /// machine is.
    broken: bool,
    ts: f64,
}

fn reject(field: &str, msg: impl std::fmt::Display) -> Value {
    json!({"ok": false, "field": field, "error": format!("{field}: {msg}")})
}

impl OrderBook {
    /// A book planning from `home` \[y_K, x_K\] under `limits`, with the
    /// carriage range `y_range` of the safety section.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        settings: OrdersSection,
        limits: Limits,
        params: Params,
        ctrl: ControllerConfig,
        delay_steps: usize,
        y_range: (f64, f64),
        home: [f64; 2],
        plans: rtrb::Producer<Box<Segment>>,
        events: rtrb::Consumer<Event>,
    ) -> Self {
        OrderBook {
            settings,
            limits,
            max_payload: settings.max_payload_kg.unwrap_or(params.m_K),
            params,
            ctrl,
            delay_steps,
            y_range,
            plans,
            events,
            next_seq: 1,
            active: VecDeque::new(),
            finished: VecDeque::new(),
            tail: (home, 0),
            broken: false,
            ts: ctrl.ts,
        }
    }

    /// The ring capacity the plans need: every queued order may be
    /// replanned once more before the cycle pops the stale plans.
    pub fn ring_capacity(settings: &OrdersSection) -> usize {
        4 * settings.capacity + 16
    }

    fn queued(&self) -> usize {
        self.active.iter().filter(|o| o.status == "queued").count()
    }

    /// Seconds until the queue is done (the running move's rest plus every
    /// queued one), and until each active order starts.
    fn eta(&self, shared: &Shared) -> (f64, Vec<f64>) {
        let k = shared.k.load(Relaxed) as usize;
        let mut t = 0.0;
        let mut starts = Vec::with_capacity(self.active.len());
        for o in &self.active {
            starts.push(t);
            let left = if o.status == "running" {
                o.samples.saturating_sub(k)
            } else {
                o.samples
            };
            t += left as f64 * self.ts;
        }
        (t, starts)
    }

    fn tail_now(&self, shared: &Shared) -> ([f64; 2], u64) {
        match self.active.back() {
            Some(o) => (o.req.to, o.seq),
            None if self.broken => (
                [
                    f64::from_bits(shared.pos_y.load(Relaxed)),
                    f64::from_bits(shared.pos_x.load(Relaxed)),
                ],
                0,
            ),
            None => self.tail,
        }
    }

    fn find(&self, seq: u64) -> Option<usize> {
        self.active.iter().position(|o| o.seq == seq)
    }

    fn finish(&mut self, i: usize, status: &'static str) {
        if let Some(mut o) = self.active.remove(i) {
            o.status = status;
            if status == "done" {
                self.tail = (o.req.to, o.seq);
            }
            if self.finished.len() == KEEP_FINISHED {
                self.finished.pop_front();
            }
            self.finished.push_back(o);
        }
    }

    fn number(v: &Value, field: &str) -> Result<f64, Value> {
        match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            // serde_json cannot carry NaN: "NaN" strings and nulls land here.
            _ => Err(reject(field, format!("{v} is not a finite number"))),
        }
    }

    fn parse_move(&self, v: &Map<String, Value>, from: [f64; 2]) -> Result<MoveRequest, Value> {
        if let Some(k) = v.keys().find(|k| !MOVE_KEYS.contains(&k.as_str())) {
            return Err(reject(
                k,
                format!("unknown key (expected one of {MOVE_KEYS:?})"),
            ));
        }
        let to = match v.get("to").and_then(Value::as_array) {
            Some(a) if a.len() == 2 => a,
            _ => return Err(reject("to", "must be [y_K, x_K] in m")),
        };
        let y = Self::number(&to[0], "to[0]")?;
        let x = Self::number(&to[1], "to[1]")?;
        let (y_min, y_max) = self.y_range;
        if !(y_min..=y_max).contains(&y) {
            return Err(reject(
                "to[0]",
                format!("y_K = {y} m is outside the rack [{y_min}, {y_max}] m"),
            ));
        }
        let l = self.params.l;
        if !(0.0..=l).contains(&x) {
            return Err(reject(
                "to[1]",
                format!("x_K = {x} m is outside the beam [0, {l}] m"),
            ));
        }
        let payload_kg = match v.get("payload_kg") {
            None | Some(Value::Null) => 0.0,
            Some(p) => Self::number(p, "payload_kg")?,
        };
        if !(0.0..=self.max_payload).contains(&payload_kg) {
            return Err(reject(
                "payload_kg",
                format!(
                    "{payload_kg} kg is outside [0, {}] kg (orders.max_payload_kg)",
                    self.max_payload
                ),
            ));
        }
        let mut limits = self.limits;
        match v.get("limits") {
            None | Some(Value::Null) => {}
            Some(Value::Object(m)) => {
                let mut arr = limits.as_array();
                let max = self.limits.as_array();
                for (k, x) in m {
                    let field = format!("limits.{k}");
                    let Some(i) = LIMIT_FIELDS.iter().position(|f| f == k) else {
                        return Err(reject(
                            &field,
                            format!("unknown limit (expected one of {LIMIT_FIELDS:?})"),
                        ));
                    };
                    let x = Self::number(x, &field)?;
                    if !(x > 0.0 && x <= max[i]) {
                        return Err(reject(
                            &field,
                            format!("{x} must be > 0 and <= the configured {}", max[i]),
                        ));
                    }
                    arr[i] = x;
                }
                limits = Limits::from_array(arr).map_err(|e| reject("limits", e))?;
            }
            Some(_) => return Err(reject("limits", "must be an object of limits")),
        }
        let dwell_s = match v.get("dwell") {
            None | Some(Value::Null) => self.settings.dwell_s,
            Some(d) => Self::number(d, "dwell")?,
        };
        if !(0.0..=60.0).contains(&dwell_s) {
            return Err(reject("dwell", format!("{dwell_s} s is outside [0, 60] s")));
        }
        Ok(MoveRequest {
            from,
            to: [y, x],
            payload_kg,
            limits,
            dwell_s,
        })
    }

    /// `{"cmd":"move", …}`: validates, plans and queues an order. A
    /// rejection names the field and changes nothing.
    pub fn move_cmd(&mut self, v: &Value, shared: &Shared) -> Value {
        let received_ns = crate::rt::now_ns();
        let Some(obj) = v.as_object() else {
            return reject("cmd", "a move request is a JSON object");
        };
        let state = RunState::from_u8(shared.state.load(Relaxed));
        if matches!(state, RunState::Faulted | RunState::Stopping) {
            return reject(
                "state",
                format!("the daemon is {} (reset it first)", state.name()),
            );
        }
        let (from, after) = self.tail_now(shared);
        let req = match self.parse_move(obj, from) {
            Ok(r) => r,
            Err(e) => return e,
        };
        let id = match obj.get("id") {
            None | Some(Value::Null) => format!("o{}", self.next_seq),
            Some(Value::String(s)) if !s.is_empty() && s.len() <= 64 => s.clone(),
            Some(other) => {
                return reject("id", format!("{other} must be a string of 1..=64 bytes"))
            }
        };
        if self.active.iter().any(|o| o.id == id) {
            return reject("id", format!("{id:?} is already queued or running"));
        }
        if self.queued() >= self.settings.capacity {
            return reject(
                "queue",
                format!(
                    "full ({} orders queued, orders.capacity)",
                    self.settings.capacity
                ),
            );
        }
        let seq = self.next_seq;
        let seg = match plan(seq, after, &req, &self.params, &self.ctrl, self.delay_steps) {
            Ok(s) => s,
            Err(e) => return reject("to", format!("cannot plan the move: {e}")),
        };
        let (samples, arrival, plan_ns) = (seg.samples, seg.arrival, seg.plan_ns);
        let accepted_idle = self.active.is_empty();
        let (eta, _) = self.eta(shared);
        if self.plans.push(seg).is_err() {
            return reject("queue", "full (the plan ring has no room; retry shortly)");
        }
        self.next_seq += 1;
        self.broken = false;
        let now_t = shared.cycles.load(Relaxed) as f64 * self.ts;
        let (to, payload_kg) = (req.to, req.payload_kg);
        self.active.push_back(Order {
            seq,
            old_seqs: Vec::new(),
            id: id.clone(),
            req,
            samples,
            arrival,
            status: "queued",
            accepted_ns: received_ns,
            started_ns: None,
            accepted_idle,
            plan_ns,
            started_cycle: None,
            done_cycle: None,
            figures: None,
        });
        json!({
            "ok": true,
            "id": id,
            "seq": seq,
            "from": from,
            "to": to,
            "payload_kg": payload_kg,
            "move_s": arrival as f64 * self.ts,
            "duration_s": samples as f64 * self.ts,
            "start_in_s": eta,
            "start_t": now_t + eta,
            "plan_ms": plan_ns as f64 * 1e-6,
        })
    }

    /// `{"cmd":"cancel","id":…}`: removes a queued order and replans the
    /// ones after it from the end of the one before. A running move is not
    /// cancelled: it finishes (a `stop` ends it with the controlled stop).
    pub fn cancel_cmd(
        &mut self,
        v: &Value,
        shared: &Shared,
        requests: &mut rtrb::Producer<Request>,
    ) -> Value {
        let Some(id) = v.get("id").and_then(Value::as_str) else {
            return reject("id", "cancel needs the order's id (a string)");
        };
        let Some(i) = self.active.iter().position(|o| o.id == id) else {
            return match self.finished.iter().rev().find(|o| o.id == id) {
                Some(o) => reject("id", format!("order {id:?} is already {}", o.status)),
                None => reject("id", format!("no order {id:?}")),
            };
        };
        if self.active[i].status == "running" {
            return reject(
                "id",
                format!(
                    "order {id:?} is running: a running move finishes (stop ends it with the controlled stop)"
                ),
            );
        }
        let (_, starts) = self.eta(shared);
        if starts[i] < CANCEL_MARGIN_S {
            return reject("id", format!("order {id:?} is starting now"));
        }
        let replan = self.active.len() - i - 1;
        if self.plans.slots() < replan {
            return reject(
                "queue",
                "the plan ring has no room to replan; retry shortly",
            );
        }
        if requests.push(Request::Cancel(self.active[i].seq)).is_err() {
            return reject("queue", "request queue full; retry shortly");
        }
        let (mut from, mut after) = if i == 0 {
            self.tail
        } else {
            (self.active[i - 1].req.to, self.active[i - 1].seq)
        };
        self.finish(i, "cancelled");
        for j in i..self.active.len() {
            let mut req = self.active[j].req;
            req.from = from;
            let seq = self.next_seq;
            let seg = match plan(seq, after, &req, &self.params, &self.ctrl, self.delay_steps) {
                Ok(s) => s,
                // Planned once from another start: cannot fail for valid input.
                Err(e) => return json!({"ok": false, "error": format!("replanning: {e}")}),
            };
            let o = &mut self.active[j];
            o.samples = seg.samples;
            o.arrival = seg.arrival;
            o.plan_ns = seg.plan_ns;
            if self.plans.push(seg).is_err() {
                return json!({"ok": false, "error": "replanning: the plan ring is full"});
            }
            self.next_seq += 1;
            o.old_seqs.push(o.seq);
            o.seq = seq;
            o.req = req;
            (from, after) = (req.to, seq);
        }
        json!({"ok": true, "id": id, "cancelled": true, "replanned": replan})
    }

    /// `{"cmd":"orders"}`: the running and queued orders, and the last
    /// finished ones.
    pub fn list(&self, shared: &Shared) -> Value {
        let (eta, starts) = self.eta(shared);
        let active: Vec<Value> = self
            .active
            .iter()
            .zip(&starts)
            .map(|(o, s)| {
                let mut j = o.to_json(self.ts);
                j["start_in_s"] = json!(s);
                j
            })
            .collect();
        let done: Vec<Value> = self
            .finished
            .iter()
            .rev()
            .take(20)
            .map(|o| o.to_json(self.ts))
            .collect();
        json!({"ok": true, "orders": active, "finished": done, "eta_s": eta})
    }

    /// `{"cmd":"order","id":…}`: one order (active or finished).
    pub fn order(&self, v: &Value) -> Value {
        let Some(id) = v.get("id").and_then(Value::as_str) else {
            return reject("id", "needs the order's id (a string)");
        };
        match self
            .active
            .iter()
            .chain(self.finished.iter().rev())
            .find(|o| o.id == id)
        {
            Some(o) => {
                let mut j = o.to_json(self.ts);
                j["ok"] = json!(true);
                j
            }
            None => reject("id", format!("no order {id:?}")),
        }
    }

    /// The orders part of the status.
    pub fn status(&self, shared: &Shared) -> Value {
        let (eta, _) = self.eta(shared);
        let current = self
            .active
            .front()
            .filter(|o| o.status == "running")
            .map(|o| o.id.clone());
        json!({
            "current": current,
            "queued": self.queued(),
            "eta_s": eta,
            "events_dropped": shared.events_dropped.load(Relaxed),
        })
    }

    /// Takes the cycle's events, follows the orders and returns the event
    /// lines for the subscribers.
    pub fn pump(&mut self) -> Vec<String> {
        let mut lines = Vec::new();
        while let Ok(e) = self.events.pop() {
            let ts = self.ts;
            let mut j = json!({"event": e.name()});
            match e {
                Event::Started {
                    seq,
                    cycle,
                    mono_ns,
                } => {
                    let i = match self.find(seq) {
                        Some(i) => Some(i),
                        None => self.revive(seq),
                    };
                    if let Some(i) = i {
                        let o = &mut self.active[i];
                        o.status = "running";
                        o.started_ns = Some(mono_ns);
                        o.started_cycle = Some(cycle);
                        j["id"] = json!(o.id);
                        j["to"] = json!(o.req.to);
                        j["payload_kg"] = json!(o.req.payload_kg);
                    }
                    j["t"] = json!(cycle as f64 * ts);
                }
                Event::Done {
                    seq,
                    cycle,
                    figures,
                } => {
                    if let Some(i) = self.find(seq) {
                        let o = &mut self.active[i];
                        o.figures = Some(figures);
                        o.done_cycle = Some(cycle);
                        j["id"] = json!(o.id);
                        self.finish(i, "done");
                    }
                    j["t"] = json!(cycle as f64 * ts);
                    j["result"] = figures.to_json();
                }
                Event::Cancelled { seq } => {
                    if let Some(o) = self.finished.iter().rev().find(|o| o.seq == seq) {
                        j["id"] = json!(o.id);
                    }
                }
                Event::Superseded { seq } | Event::Aborted { seq, .. } | Event::Failed { seq } => {
                    // A replaced plan of a live order is expected; anything
                    // else ends the order.
                    if let Some(i) = self.find(seq) {
                        j["id"] = json!(self.active[i].id);
                        let status = if matches!(e, Event::Failed { .. }) {
                            "failed"
                        } else {
                            "aborted"
                        };
                        self.finish(i, status);
                        if !matches!(e, Event::Failed { .. }) {
                            self.broken = true;
                        }
                    } else {
                        continue;
                    }
                }
                Event::State {
                    from,
                    to,
                    reason,
                    cycle,
                } => {
                    j["from"] = json!(from.name());
                    j["to"] = json!(to.name());
                    j["reason"] = json!(reason.name());
                    j["t"] = json!(cycle as f64 * ts);
                }
            }
            lines.push(j.to_string());
        }
        lines
    }

    /// A plan started whose cancel came too late: the order runs after all.
    fn revive(&mut self, seq: u64) -> Option<usize> {
        if let Some(i) = self.active.iter().position(|o| o.old_seqs.contains(&seq)) {
            self.active[i].seq = seq;
            return Some(i);
        }
        let i = self.finished.iter().position(|o| o.seq == seq)?;
        let o = self.finished.remove(i)?;
        self.active.push_front(o);
        Some(0)
    }
}
