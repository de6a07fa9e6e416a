//! Per-axis kinematic limits and the minimum-time scaling of one axis.

use crate::shape::{C1, C2, C3};
use crate::TrajError;

/// Limits on |velocity|, |acceleration| and |jerk| of both axes, SI units.
///
/// `y` is the horizontal cage coordinate `y_K`, `x` the vertical `x_K`.
/// Deserialised values are checked with [`Limits::validate`] by their user.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    /// Horizontal velocity limit, m/s.
    pub v_y: f64,
    /// Horizontal acceleration limit, m/s².
    pub a_y: f64,
    /// Horizontal jerk limit, m/s³.
    pub j_y: f64,
    /// Vertical velocity limit, m/s.
    pub v_x: f64,
    /// Vertical acceleration limit, m/s².
    pub a_x: f64,
    /// Vertical jerk limit, m/s³.
    pub j_x: f64,
}

/// The names of the limit fields in the order of [`Limits::as_array`].
pub const LIMIT_FIELDS: [&str; 6] = ["v_y", "a_y", "j_y", "v_x", "a_x", "j_x"];

impl Limits {
    /// The limits of the paper's Fig. 4 experiment: v_y 2.0 m/s, v_x 1.5 m/s,
    /// 6 m/s² and 60 m/s³ on both axes.
    pub const PAPER: Limits = Limits {
        v_y: 2.0,
        a_y: 6.0,
        j_y: 60.0,
        v_x: 1.5,
        a_x: 6.0,
        j_x: 60.0,
    };

    /// Representative limits of an industrial stacker crane (the
    /// `Params::industrial_mast` machine; representative, not measured):
    /// 4 m/s, 1.5 m/s², 3 m/s³ horizontally; 1.5 m/s, 1 m/s², 2 m/s³ vertically.
    pub const INDUSTRIAL: Limits = Limits {
        v_y: 4.0,
        a_y: 1.5,
        j_y: 3.0,
        v_x: 1.5,
        a_x: 1.0,
        j_x: 2.0,
    };

    /// Validated limits (every field finite and > 0).
    pub fn new(
        v_y: f64,
        a_y: f64,
        j_y: f64,
        v_x: f64,
        a_x: f64,
        j_x: f64,
    ) -> Result<Self, TrajError> {
        let l = Limits {
            v_y,
            a_y,
            j_y,
            v_x,
            a_x,
            j_x,
        };
        l.validate()?;
        Ok(l)
    }

    /// `[v_y, a_y, j_y, v_x, a_x, j_x]`.
    pub fn as_array(&self) -> [f64; 6] {
        [self.v_y, self.a_y, self.j_y, self.v_x, self.a_x, self.j_x]
    }

    /// Inverse of [`Limits::as_array`], validated.
    pub fn from_array(a: [f64; 6]) -> Result<Self, TrajError> {
        Self::new(a[0], a[1], a[2], a[3], a[4], a[5])
    }

    /// Every field finite and > 0; the error names the first offending field.
    pub fn validate(&self) -> Result<(), TrajError> {
        for (field, value) in LIMIT_FIELDS.into_iter().zip(self.as_array()) {
            if !(value.is_finite() && value > 0.0) {
                return Err(TrajError::InvalidLimit { field, value });
            }
        }
        Ok(())
    }

    /// The limits `(v, a, j)` of one axis.
    pub fn axis(&self, axis: Axis) -> (f64, f64, f64) {
        match axis {
            Axis::Y => (self.v_y, self.a_y, self.j_y),
            Axis::X => (self.v_x, self.a_x, self.j_x),
        }
    }
}

impl Default for Limits {
    /// [`Limits::PAPER`].
    fn default() -> Self {
        Limits::PAPER
    }
}

/// A motion axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// Horizontal, the cage's `y_K` (carriage travel).
    Y,
    /// Vertical, the cage's `x_K` (along the beam).
    X,
}

/// The kind of a kinematic limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LimitKind {
    Velocity,
    Acceleration,
    Jerk,
}

/// The limit that determines a move's duration.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Binding {
    pub axis: Axis,
    pub kind: LimitKind,
}

impl Binding {
    /// The limit's field name in [`Limits`], e.g. `"v_y"`.
    pub fn field(&self) -> &'static str {
        let i = match self.kind {
            LimitKind::Velocity => 0,
            LimitKind::Acceleration => 1,
            LimitKind::Jerk => 2,
        } + match self.axis {
            Axis::Y => 0,
            Axis::X => 3,
        };
        LIMIT_FIELDS[i]
    }

    /// Inverse of [`Binding::field`].
    pub fn from_field(name: &str) -> Option<Binding> {
        let i = LIMIT_FIELDS.iter().position(|f| *f == name)?;
        let axis = if i < 3 { Axis::Y } else { Axis::X };
        let kind = [
            LimitKind::Velocity,
            LimitKind::Acceleration,
            LimitKind::Jerk,
        ][i % 3];
        Some(Binding { axis, kind })
    }
}

/// The shortest durations of a rest-to-rest move of `|delta|` under each
/// single limit: `[c1·|Δ|/v, √(c2·|Δ|/a), ∛(c3·|Δ|/j)]`. All zero for `Δ = 0`.
pub fn axis_min_times(delta: f64, v: f64, a: f64, j: f64) -> [f64; 3] {
    let d = delta.abs();
    [C1 * d / v, (C2 * d / a).sqrt(), (C3 * d / j).cbrt()]
}

/// The shortest duration of a rest-to-rest move of `|delta|` meeting all
/// three limits, and the limit kind that binds (`None` for `Δ = 0`).
pub fn axis_min_time(delta: f64, v: f64, a: f64, j: f64) -> (f64, Option<LimitKind>) {
    let t = axis_min_times(delta, v, a, j);
    if delta == 0.0 {
        return (0.0, None);
    }
    let kinds = [
        LimitKind::Velocity,
        LimitKind::Acceleration,
        LimitKind::Jerk,
    ];
    let mut best = 0;
    for i in 1..3 {
        if t[i] > t[best] {
            best = i;
        }
    }
    (t[best], Some(kinds[best]))
}
