//! The real-time side of the orders: takes planned segments off the ring in
//! order, starts them in the engine, measures each move as it is driven and
//! reports events. Allocation-free: segments arrive allocated and leave
//! through the retire ring.

use super::events::{Event, OrderFigures};
use super::segment::Segment;
use crate::cycle::{Output, Reading};
use crate::engine::Engine;
use crate::shared::Retired;
use crate::state::{RunState, StopReason};
use rf_control::metrics::{SETTLE, SETTLE_BAND};

/// Cancelled sequence numbers remembered until their plans are popped.
const CANCEL_SLOTS: usize = 64;

/// Per-move accumulators (the definitions of `rf_control::metrics::per_move`).
#[derive(Debug, Clone, Copy, Default)]
struct Acc {
    fig: OrderFigures,
    last_outside: Option<usize>,
    last_in_window: Option<usize>,
}

/// The cycle's order queue.
pub struct OrderRunner {
    queue: rtrb::Consumer<Box<Segment>>,
    events: rtrb::Producer<Event>,
    current: Option<Box<Segment>>,
    /// The order the next plan must start from (0: the held position).
    head: u64,
    cancelled: [u64; CANCEL_SLOTS],
    acc: Acc,
    ts: f64,
    last_state: RunState,
    /// Orders started so far.
    pub started: u64,
    /// Events lost because the ring was full.
    pub events_dropped: u64,
}

/// Hands `r` to the retire ring (leaked if there is none or it is full:
/// never freed on the real-time thread).
pub(crate) fn retire(ring: &mut Option<rtrb::Producer<Retired>>, r: Retired) {
    match ring {
        Some(p) => {
            if let Err(rtrb::PushError::Full(r)) = p.push(r) {
                std::mem::forget(r);
            }
        }
        None => std::mem::forget(r),
    }
}

impl OrderRunner {
    pub fn new(
        queue: rtrb::Consumer<Box<Segment>>,
        events: rtrb::Producer<Event>,
        ts: f64,
    ) -> Self {
        OrderRunner {
            queue,
            events,
            current: None,
            head: 0,
            cancelled: [0; CANCEL_SLOTS],
            acc: Acc::default(),
            ts,
            last_state: RunState::Idle,
            started: 0,
            events_dropped: 0,
        }
    }

    fn emit(&mut self, e: Event) {
        if self.events.push(e).is_err() {
            self.events_dropped += 1;
        }
    }

    /// The sequence number of the running order (0 = none).
    pub fn current(&self) -> u64 {
        self.current.as_ref().map_or(0, |s| s.seq)
    }

    /// Whether no order runs and none waits in the ring.
    pub fn is_empty(&self) -> bool {
        self.current.is_none() && self.queue.is_empty()
    }

    /// Marks the plan `seq` cancelled (dropped when its turn comes; a plan
    /// already started is not affected).
    pub fn cancel(&mut self, seq: u64) {
        if seq == 0 || self.current() == seq {
            return;
        }
        if let Some(slot) = self.cancelled.iter_mut().find(|s| **s == 0) {
            *slot = seq;
        }
    }

    fn take_cancelled(&mut self, seq: u64) -> bool {
        match self.cancelled.iter_mut().find(|s| **s == seq) {
            Some(slot) => {
                *slot = 0;
                true
            }
            None => false,
        }
    }

    /// Before the engine's step: ends the running order (done, or aborted
    /// by a stop), starts the next valid one and returns its payload \[kg\]
    /// for the plant; idles the engine when the queue is empty.
    pub fn before_step(
        &mut self,
        engine: &mut Engine,
        retired: &mut Option<rtrb::Producer<Retired>>,
        cycle: u64,
        mono_ns: u64,
    ) -> Option<f64> {
        let state = engine.state();
        if let Some(cur) = self.current.take() {
            if state != RunState::Running {
                // A controlled stop or a fault ended it: flush the queue, the
                // plans after it no longer start where the machine is.
                self.emit(Event::Aborted {
                    seq: cur.seq,
                    cycle,
                });
                retire(retired, Retired::Segment(cur));
                while let Ok(s) = self.queue.pop() {
                    self.emit(Event::Aborted { seq: s.seq, cycle });
                    retire(retired, Retired::Segment(s));
                }
                self.cancelled = [0; CANCEL_SLOTS];
                self.head = 0;
                return None;
            }
            if engine.segment_finished() {
                let figures = self.figures(cur.arrival);
                self.emit(Event::Done {
                    seq: cur.seq,
                    cycle,
                    figures,
                });
                retire(retired, Retired::Segment(cur));
            } else {
                self.current = Some(cur);
                return None;
            }
        }
        // No order runs.
        if !matches!(
            engine.state(),
            RunState::Idle | RunState::Done | RunState::Running
        ) {
            // Stopping or faulted: nothing may start.
            while let Ok(s) = self.queue.pop() {
                self.emit(Event::Aborted { seq: s.seq, cycle });
                retire(retired, Retired::Segment(s));
            }
            return None;
        }
        while let Ok(mut s) = self.queue.pop() {
            if self.take_cancelled(s.seq) {
                self.emit(Event::Cancelled { seq: s.seq });
                retire(retired, Retired::Segment(s));
                continue;
            }
            if s.after != self.head {
                self.emit(Event::Superseded { seq: s.seq });
                retire(retired, Retired::Segment(s));
                continue;
            }
            if engine.begin_segment(&mut s.update).is_err() {
                self.emit(Event::Failed { seq: s.seq });
                retire(retired, Retired::Segment(s));
                continue;
            }
            self.head = s.seq;
            self.started += 1;
            self.acc = Acc::default();
            self.emit(Event::Started {
                seq: s.seq,
                cycle,
                mono_ns,
            });
            let payload = s.payload_kg;
            self.current = Some(s);
            return Some(payload);
        }
        engine.finish_orders();
        None
    }

    /// After the engine's step: accumulates the running move's figures from
    /// this cycle's reading and output, and reports a state change.
    pub fn after_step(&mut self, reading: &Reading, out: &Output, reason: StopReason, cycle: u64) {
        if let (Some(cur), true) = (&self.current, out.k >= 0) {
            let k = out.k as usize;
            let e_y = (out.y_Kd - reading.actual[2]).abs();
            let e_x = (out.x_Kd - reading.actual[3]).abs();
            // A cycle without a measurement (a missing UDP frame: NaN
            // position) tells nothing about the errors and is skipped.
            let measured = e_y.is_finite() && e_x.is_finite();
            let a = &mut self.acc;
            a.fig.max_abs_e_x = a.fig.max_abs_e_x.max(e_x);
            if k < cur.arrival {
                a.fig.max_abs_e_y = a.fig.max_abs_e_y.max(e_y);
            } else {
                a.last_in_window = Some(k);
                if measured && e_y >= SETTLE_BAND {
                    a.last_outside = Some(k);
                }
            }
            let settled_at =
                (cur.arrival + (SETTLE / self.ts).round() as usize).min(cur.samples - 1);
            // The newest measurement up to the settle sample.
            if k <= settled_at && measured {
                a.fig.abs_e_y_settled = e_y;
                a.fig.abs_e_x_settled = e_x;
            }
        }
        if out.state != self.last_state {
            let e = Event::State {
                from: self.last_state,
                to: out.state,
                reason,
                cycle,
            };
            self.last_state = out.state;
            self.emit(e);
        }
    }

    fn figures(&self, arrival: usize) -> OrderFigures {
        let a = &self.acc;
        let mut f = a.fig;
        f.settling_time = match (a.last_outside, a.last_in_window) {
            (None, _) => 0.0,
            (Some(k), Some(last)) if k < last => (k + 1 - arrival) as f64 * self.ts,
            _ => f64::INFINITY,
        };
        f
    }
}
