//! What the real-time thread shares with the others: the requests it takes
//! (from the control socket) and the status it publishes (atomics only).

use crate::stats::Histogram;
use rf_control::ControlLoop;
use std::sync::atomic::{AtomicU64, AtomicU8};

/// Requests to the real-time thread (from the control socket).
pub enum Request {
    Start,
    Stop,
    Reset,
    /// A control loop prepared off the real-time thread with new parameters.
    Swap(Box<ControlLoop>),
    /// Drop the queued order plan with this sequence number when its turn
    /// comes (no effect once it has started).
    Cancel(u64),
}

/// What the cycle hands back to be dropped off the real-time thread.
pub enum Retired {
    /// A replaced control loop.
    Loop(Box<ControlLoop>),
    /// A finished or dropped order plan (holding the reference it replaced).
    Segment(Box<crate::orders::Segment>),
}

/// Status shared lock-free with other threads (atomics only).
pub struct Shared {
    pub state: AtomicU8,
    pub reason: AtomicU8,
    pub cycles: AtomicU64,
    pub k: AtomicU64,
    pub bad_cycles: AtomicU64,
    pub non_finite: AtomicU64,
    pub implausible: AtomicU64,
    pub control_errors: AtomicU64,
    pub deadline_misses: AtomicU64,
    pub limited: AtomicU64,
    pub telemetry_dropped: AtomicU64,
    pub param_swaps: AtomicU64,
    pub params_pending: AtomicU64,
    pub udp_missing: AtomicU64,
    pub udp_late: AtomicU64,
    pub udp_bad_crc: AtomicU64,
    pub udp_bad_format: AtomicU64,
    pub udp_out_of_sequence: AtomicU64,
    pub udp_restarts: AtomicU64,
    pub udp_resyncs: AtomicU64,
    pub udp_superseded: AtomicU64,
    pub udp_foreign: AtomicU64,
    /// The running order's sequence number (0 = none).
    pub order_seq: AtomicU64,
    /// Order events lost because their ring was full.
    pub events_dropped: AtomicU64,
    /// Where the machine is \[y_K, x_K\] \[m\] (f64 bits; measured or
    /// estimated), the start of the next order after a controlled stop.
    pub pos_y: AtomicU64,
    pub pos_x: AtomicU64,
    /// The online adaptation: the model's m_K and the last raw estimate
    /// \[kg\] (f64 bits), what became of it (`AdaptState`), windows closed
    /// with an accepted estimate and with the prior kept.
    pub m_K_model: AtomicU64,
    pub m_K_raw: AtomicU64,
    /// The model's Young's modulus and the last raw estimate of it \[Pa\]
    /// (f64 bits; the raw value is the prior while E is not estimated).
    pub E_model: AtomicU64,
    pub E_raw: AtomicU64,
    pub adapt: AtomicU8,
    pub adapt_accepted: AtomicU64,
    pub adapt_fallbacks: AtomicU64,
    /// The drive-lag estimate: the model's T_1y and T_1x and the raw
    /// least-squares values \[s\] (f64 bits; raw NaN before any data or
    /// with the estimate off), which of them are valid (bit 0 T_1y, bit 1
    /// T_1x), and how many times the model's lags were changed.
    pub T_1y_model: AtomicU64,
    pub T_1x_model: AtomicU64,
    pub T_1y_raw: AtomicU64,
    pub T_1x_raw: AtomicU64,
    pub lags_valid: AtomicU8,
    pub lag_updates: AtomicU64,
    pub lateness: Histogram,
    pub compute: Histogram,
}

impl Shared {
    pub fn new() -> Self {
        let z = || AtomicU64::new(0);
        Shared {
            state: AtomicU8::new(0),
            reason: AtomicU8::new(0),
            cycles: z(),
            k: z(),
            bad_cycles: z(),
            non_finite: z(),
            implausible: z(),
            control_errors: z(),
            deadline_misses: z(),
            limited: z(),
            telemetry_dropped: z(),
            param_swaps: z(),
            params_pending: z(),
            udp_missing: z(),
            udp_late: z(),
            udp_bad_crc: z(),
            udp_bad_format: z(),
            udp_out_of_sequence: z(),
            udp_restarts: z(),
            udp_resyncs: z(),
            udp_superseded: z(),
            udp_foreign: z(),
            order_seq: z(),
            events_dropped: z(),
            pos_y: z(),
            pos_x: z(),
            m_K_model: AtomicU64::new(f64::NAN.to_bits()),
            m_K_raw: AtomicU64::new(f64::NAN.to_bits()),
            E_model: AtomicU64::new(f64::NAN.to_bits()),
            E_raw: AtomicU64::new(f64::NAN.to_bits()),
            adapt: AtomicU8::new(0),
            adapt_accepted: z(),
            adapt_fallbacks: z(),
            T_1y_model: AtomicU64::new(f64::NAN.to_bits()),
            T_1x_model: AtomicU64::new(f64::NAN.to_bits()),
            T_1y_raw: AtomicU64::new(f64::NAN.to_bits()),
            T_1x_raw: AtomicU64::new(f64::NAN.to_bits()),
            lags_valid: AtomicU8::new(0),
            lag_updates: z(),
            lateness: Histogram::new(),
            compute: Histogram::new(),
        }
    }
}

impl Default for Shared {
    fn default() -> Self {
        Self::new()
    }
}
