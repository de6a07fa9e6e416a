//! What the cycle reports about orders and states (plain values, sent
//! through a ring to the control thread, which turns them into JSON lines).

use crate::state::{RunState, StopReason};
use serde_json::{json, Value};

/// The figures of one driven order, from the per-move metric definitions
/// of `rf_control::metrics` (e_y = y_Kd − y_K, e_x = x_Kd − x_K; y_K, x_K
/// as the telemetry records them). Cycles without a measurement (a missing
/// UDP frame) are skipped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct OrderFigures {
    /// max |e_y| during the move \[m\].
    pub max_abs_e_y: f64,
    /// max |e_x| over the move and its dwell \[m\].
    pub max_abs_e_x: f64,
    /// Time after arrival from which |e_y| < `SETTLE_BAND` until the end of
    /// the dwell \[s\]; 0 if settled on arrival, infinite if never.
    pub settling_time: f64,
    /// |e_y| and |e_x| `SETTLE` (0.5 s) after arrival, or at the end of a
    /// shorter dwell; from the newest measurement up to that sample \[m\].
    pub abs_e_y_settled: f64,
    pub abs_e_x_settled: f64,
}

/// One event of the cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// An order's move started (`mono_ns`: the cycle's wake-up, CLOCK_MONOTONIC).
    Started { seq: u64, cycle: u64, mono_ns: u64 },
    /// An order arrived and dwelt.
    Done {
        seq: u64,
        cycle: u64,
        figures: OrderFigures,
    },
    /// A cancelled order was taken off the queue.
    Cancelled { seq: u64 },
    /// A plan whose start is no longer the end of the plan before it (a
    /// cancel replanned its successors) was dropped.
    Superseded { seq: u64 },
    /// The running order, or a queued one, was ended by a controlled stop
    /// or a fault.
    Aborted { seq: u64, cycle: u64 },
    /// The cycle could not take the plan (never for plans of the order book).
    Failed { seq: u64 },
    /// The run state changed.
    State {
        from: RunState,
        to: RunState,
        reason: StopReason,
        cycle: u64,
    },
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

impl OrderFigures {
    /// As a JSON object (an infinite settling time as null).
    pub fn to_json(&self) -> Value {
        json!({
            "max_abs_e_y": self.max_abs_e_y,
            "max_abs_e_x": self.max_abs_e_x,
            "settling_time": finite_or_null(self.settling_time),
            "abs_e_y_settled": self.abs_e_y_settled,
            "abs_e_x_settled": self.abs_e_x_settled,
        })
    }
}

impl Event {
    /// The event name in the JSON stream.
    pub fn name(&self) -> &'static str {
        match self {
            Event::Started { .. } => "order_started",
            Event::Done { .. } => "order_done",
            Event::Cancelled { .. } => "order_cancelled",
            Event::Superseded { .. } => "order_superseded",
            Event::Aborted { .. } => "order_aborted",
            Event::Failed { .. } => "order_failed",
            Event::State { to, .. } if *to == RunState::Faulted => "fault",
            Event::State { .. } => "state",
        }
    }
}
