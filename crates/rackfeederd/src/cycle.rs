//! What one cycle reads from a backend ([`Reading`]) and produces
//! ([`Output`]), and its fault / event bits ([`flags`]).

use crate::state::RunState;
use rf_control::{Input, Measurement, StateMeasurement};

/// Fault / event bits of one cycle (the telemetry's `flags` column).
pub mod flags {
    /// No valid sensor frame this cycle.
    pub const MISSING: u32 = 1 << 0;
    /// A frame was late (its acknowledgement lags the commands).
    pub const LATE: u32 = 1 << 1;
    /// A frame had a bad CRC.
    pub const CRC: u32 = 1 << 2;
    /// A frame had a bad magic, version, kind or length.
    pub const FORMAT: u32 = 1 << 3;
    /// A frame was out of sequence (replayed or old sequence number).
    pub const SEQUENCE: u32 = 1 << 4;
    /// The measurement had a non-finite value.
    pub const NON_FINITE: u32 = 1 << 5;
    /// The measurement was physically impossible (outside the safety ranges).
    pub const IMPLAUSIBLE: u32 = 1 << 6;
    /// The controller returned an error.
    pub const CONTROL: u32 = 1 << 7;
    /// One or more deadlines were missed before this cycle.
    pub const DEADLINE: u32 = 1 << 8;
    /// The controller limited a command (its `saturated`).
    pub const SATURATED: u32 = 1 << 9;
    /// The plant/backend reported an error.
    pub const BACKEND: u32 = 1 << 10;
    /// The final safety clamp changed a command.
    pub const LIMITED: u32 = 1 << 11;
    /// More than one valid frame arrived (a burst; the newest was used).
    pub const BURST: u32 = 1 << 12;
    /// A frame came from an unexpected sender.
    pub const FOREIGN: u32 = 1 << 13;
    /// A new controller (parameter set) was swapped in this cycle.
    pub const PARAMS_SWAPPED: u32 = 1 << 14;
    /// The peer's sequence was taken afresh (a restart frame, or a resync
    /// after frames that were all out of sequence).
    pub const SEQUENCE_RESET: u32 = 1 << 15;

    /// Bits that make a cycle "bad" (no usable measurement).
    pub const BAD: u32 = MISSING | NON_FINITE | IMPLAUSIBLE | CONTROL;
}

/// What a backend read this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The newest accepted measurement (None = none this cycle): the full
    /// state (observer "state") or the rig's sensors (the other observers).
    pub meas: Option<Input>,
    /// Actual positions for the telemetry \[y_S, v_1, y_K, x_K\] (the truth
    /// for the sim backend, the measurement otherwise; NaN if unknown).
    pub actual: [f64; 4],
    /// Fault bits the backend found (frames rejected, plant error ...).
    pub flags: u32,
}

/// The result of one cycle.
#[allow(non_snake_case)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    pub v_S: f64,
    pub v_K: f64,
    pub u_d: f64,
    /// Trajectory sample index used (-1 = none).
    pub k: i64,
    pub y_Kd: f64,
    pub x_Kd: f64,
    pub state: RunState,
    pub flags: u32,
    /// The state the controller used this cycle \[y_S, v_1, ẏ_S, v̇_1\]
    /// (`ControlLoop::last_estimate`; NaN when the controller did not run).
    pub est: [f64; 4],
}

impl Reading {
    /// The six values of a UDP sensor frame \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\]
    /// (rig sensors: v_1 = the gauge, the velocities NaN = not measured).
    pub fn frame_values(&self) -> [f64; 6] {
        match self.meas {
            None => [f64::NAN; 6],
            Some(Input::State(m)) => m.to_array(),
            Some(Input::Sensors(f)) => [f.y_S, f.v_1_gauge, f64::NAN, f64::NAN, f.x_K, f64::NAN],
        }
    }
}

/// The controller's input from the six values of a sensor frame
/// \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\]: the full state, or (`full_state` false)
/// the rig's sensors y_S, x_K and the gauge in the v_1 field, taken at `t` \[s\].
pub fn input_from_values(v: [f64; 6], t: f64, full_state: bool) -> Input {
    if full_state {
        Input::State(StateMeasurement::from_array(v))
    } else {
        Input::Sensors(Measurement {
            y_S: v[0],
            x_K: v[4],
            v_1_gauge: v[1],
            t,
        })
    }
}
