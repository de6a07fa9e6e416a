//! Input shaping of the planned horizontal move (a planner/reference
//! setting): which shaper, and at which κ of a move its mode is taken.
//! Applied by [`crate::shaping`].

use serde::{Deserialize, Serialize};

/// The input shaper each move's `y` is convolved with (`rf_traj::Shaper`),
/// tuned to the first mode of the design model. With a shaper the reference
/// is the shaped plan taken as the carriage's: feedforward
/// u_d = ẏ_d + T_1y ÿ_d (the drive lag (9) inverted), desired state
/// x_d = (y_d, 0, ẏ_d, 0); the beam is left to the shaper.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShaperKind {
    /// No shaping: the planned cage move with the energy-model feedforward (45)-(53).
    #[default]
    None,
    /// Zero vibration: two impulses, adds half a damped period.
    Zv,
    /// Zero vibration and derivative: three impulses, adds one damped period.
    Zvd,
}

/// Where along a move the shaper's mode (the design model's first mode) is taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShaperKappa {
    /// At the start height's κ.
    Start,
    /// At the mean of the start and end κ.
    Mean,
    /// At the end height's κ, where the residual vibration rings after arrival.
    #[default]
    End,
}

super::choices!(ShaperKind: None, Zv, Zvd);
super::choices!(ShaperKappa: Start, Mean, End);
