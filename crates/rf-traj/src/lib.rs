//! Trajectory planning for the rack feeder: synchronous, four times
//! continuously differentiable rest-to-rest moves of the cage
//! (`y_K` horizontal, `x_K` vertical), time-scaled to the shortest duration
//! that meets per-axis limits on |velocity|, |acceleration| and |jerk|.
//!
//! * [`shape`]: the degree-9 rest-to-rest polynomial and its peak constants.
//! * [`Limits`], [`axis_min_time`], [`min_move_time`]: time scaling.
//! * [`Plan`]: waypoints + dwells → analytic moves, evaluable at any `t`;
//!   [`Plan::shaped`] convolves each move's `y` with an input [`Shaper`].
//! * [`Trajectory`]: the plan sampled at `ts` (`y` with derivatives 1..=5,
//!   `x` with 1..=2), plus the plan itself.
//! * [`csv`]: a documented CSV format (bit-exact round trip).
//! * [`paper_scenario`]: the paper's Fig. 4 scenario.
//! * [`industrial_scenario`]: the same pattern on an industrial aisle (30 m mast).
//!
//! The core is pure: the only I/O is in [`csv`], on `std::io::Read`/`Write`.

pub mod csv;
mod error;
mod limits;
mod plan;
mod scenario;
pub mod shape;
pub mod shaper;
mod trajectory;

pub use crate::csv::{from_csv_str, read_csv, to_csv_string, write_csv, CSV_COLUMNS};
pub use error::TrajError;
pub use limits::{axis_min_time, axis_min_times, Axis, Binding, LimitKind, Limits, LIMIT_FIELDS};
pub use plan::{min_move_time, plan_moves, Dwell, Move, Plan};
pub use scenario::{
    industrial_plan, industrial_scenario, industrial_waypoints, paper_plan, paper_scenario,
    paper_waypoints, INDUSTRIAL_DWELL, LAB_BEAM_LENGTH, PAPER_DWELL,
};
pub use shaper::Shaper;
pub use trajectory::{Trajectory, GRID_TOLERANCE};

/// The default sampling time of the controller, s (3 ms).
pub const TS_DEFAULT: f64 = 0.003;

/// The most samples [`Plan::sample`] produces (guards against a tiny `ts`).
pub const MAX_SAMPLES: usize = 50_000_000;
