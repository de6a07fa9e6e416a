//! The error type of trajectory planning and CSV import.

/// Everything that can go wrong when planning, sampling or reading a trajectory.
#[derive(Debug, thiserror::Error)]
pub enum TrajError {
    /// A kinematic limit is not finite or not strictly positive.
    #[error("invalid limit {field} = {value}: must be finite and > 0")]
    InvalidLimit { field: &'static str, value: f64 },
    /// A waypoint coordinate is not finite (`axis` is `"y"` or `"x"`).
    #[error("waypoint {index}: {axis} = {value} is not finite")]
    NonFiniteWaypoint {
        index: usize,
        axis: &'static str,
        value: f64,
    },
    /// At least one waypoint (the start position) is needed.
    #[error("at least one waypoint is needed")]
    NoWaypoints,
    /// A dwell time is negative or not finite.
    #[error("invalid dwell {index} = {value} s: must be finite and >= 0")]
    InvalidDwell { index: usize, value: f64 },
    /// A per-gap dwell list has the wrong length.
    #[error(
        "{got} dwell times given for {moves} moves; expected {expected} \
         (one before the first move, one between moves, one after the last)"
    )]
    DwellCount {
        moves: usize,
        expected: usize,
        got: usize,
    },
    /// The sampling time is not finite or not strictly positive.
    #[error("invalid sampling time ts = {0} s: must be finite and > 0")]
    InvalidTs(f64),
    /// Sampling would need more than [`crate::MAX_SAMPLES`] samples.
    #[error("trajectory of {duration} s at ts = {ts} s needs more than {max} samples")]
    TooManySamples { duration: f64, ts: f64, max: usize },
    /// The beam length of a scenario is not finite or not strictly positive.
    #[error("invalid beam length l = {0} m: must be finite and > 0")]
    InvalidBeamLength(f64),
    /// A sampled trajectory assembled from raw arrays is inconsistent.
    #[error("invalid trajectory samples: {0}")]
    InvalidSamples(String),
    /// A malformed CSV file. `line` is 1-based; `column` is the column's
    /// header name when the problem is in one field.
    #[error("CSV line {line}{}: {message}", column.as_ref().map(|c| format!(", column {c}")).unwrap_or_default())]
    Csv {
        line: usize,
        column: Option<String>,
        message: String,
    },
    /// An input shaper or a shaping request breaks a rule (named in the message).
    #[error("invalid input shaper: {0}")]
    InvalidShaper(String),
    /// Reading or writing failed.
    #[error("I/O error: {0}")]
    Io(#[from] std::io::Error),
}

impl TrajError {
    /// Shorthand for a CSV error.
    pub(crate) fn csv(line: usize, column: Option<&str>, message: impl Into<String>) -> Self {
        TrajError::Csv {
            line,
            column: column.map(str::to_owned),
            message: message.into(),
        }
    }
}
