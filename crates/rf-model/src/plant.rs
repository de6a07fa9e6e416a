//! Simulated plants: the design model of section 2 integrated in continuous
//! time, with the inputs held constant over a sample.
//!
//! A [`Plant`] is stepped by the closed loop: it takes the two velocity
//! commands v_S, v_K \[m/s\] and a sample time, and exposes its true state as
//! [`PlantState`]. Stepping allocates nothing.

use crate::error::ModelError;
use crate::matrices::{ritz_at_cage, DesignModel};
use crate::params::Params;
use nalgebra::{SVector, Vector4};

/// The true physical state of a rack feeder as the closed loop sees it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlantState {
    /// Carriage position y_S \[m\].
    pub y_S: f64,
    /// Tip deflection of the first Ritz function v_1 \[m\].
    pub v_1: f64,
    /// Carriage velocity ẏ_S \[m/s\].
    pub y_S_dot: f64,
    /// Deflection rate v̇_1 \[m/s\].
    pub v_1_dot: f64,
    /// Cage height x_K \[m\].
    pub x_K: f64,
    /// Cage vertical velocity ẋ_K \[m/s\].
    pub x_K_dot: f64,
    /// Cage (TCP) horizontal position y_K \[m\] (43).
    pub y_K: f64,
}

/// A plant the closed loop can drive.
pub trait Plant {
    /// Advances the plant by `dt` seconds with the commands held constant.
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError>;
    /// The present true state.
    fn state(&self) -> PlantState;
    /// The beam length l \[m\] (to form κ = x_K / l).
    fn length(&self) -> f64;
    /// Changes the cage mass m_K \[kg\] (a pick or a drop of a payload);
    /// validated like every parameter change, the plant is unchanged on error.
    fn set_payload(&mut self, m_K: f64) -> Result<(), ModelError>;
}

/// The design model as a plant: A_y(κ(t)), b_y(κ(t)) of (13) with
/// κ(t) = x_K(t)/l, and the vertical lag (14), integrated by classical RK4
/// with `substeps` steps per call of [`Plant::step`].
///
/// State: \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\].
#[derive(Debug, Clone)]
pub struct DesignPlant {
    p: Params,
    x: SVector<f64, 6>,
    substeps: usize,
}

impl DesignPlant {
    /// A plant at rest at carriage position `y_S` and cage height `x_K`.
    pub fn new(p: Params, y_S: f64, x_K: f64, substeps: usize) -> Result<Self, ModelError> {
        let mut plant = DesignPlant {
            p,
            x: SVector::zeros(),
            substeps: 1,
        };
        plant.set_substeps(substeps)?;
        plant.set_state(&[y_S, 0.0, 0.0, 0.0, x_K, 0.0])?;
        Ok(plant)
    }

    /// Sets the number of RK4 sub-steps per sample (>= 1).
    pub fn set_substeps(&mut self, substeps: usize) -> Result<(), ModelError> {
        if substeps == 0 {
            return Err(ModelError::InvalidArgument {
                name: "substeps",
                value: 0.0,
                reason: "at least one RK4 sub-step per sample",
            });
        }
        self.substeps = substeps;
        Ok(())
    }

    /// Sets the full state \[y_S, v_1, ẏ_S, v̇_1, x_K, ẋ_K\] (e.g. the deflected
    /// beam of the paper's Fig. 8).
    pub fn set_state(&mut self, x: &[f64; 6]) -> Result<(), ModelError> {
        const NAMES: [&str; 6] = ["y_S", "v_1", "y_S_dot", "v_1_dot", "x_K", "x_K_dot"];
        for (name, v) in NAMES.iter().zip(x) {
            if !v.is_finite() {
                return Err(ModelError::InvalidArgument {
                    name,
                    value: *v,
                    reason: "the plant state must be finite",
                });
            }
        }
        check_height(x[4], self.p.l)?;
        self.x = SVector::from_column_slice(x);
        Ok(())
    }

    /// The parameters of this plant.
    pub fn params(&self) -> &Params {
        &self.p
    }

    /// Replaces the parameters (e.g. a payload change at a waypoint).
    pub fn set_params(&mut self, p: Params) {
        self.p = p;
    }

    fn deriv(&self, x: &SVector<f64, 6>, v_S: f64, v_K: f64) -> SVector<f64, 6> {
        let kappa = x[4] / self.p.l;
        let m = DesignModel::paper(self.p).horizontal(kappa);
        let xy = Vector4::new(x[0], x[1], x[2], x[3]);
        let dy = m.a * xy + m.b * v_S;
        let x_K_ddot = (v_K - x[5]) / self.p.T_1x;
        SVector::<f64, 6>::from([dy[0], dy[1], dy[2], dy[3], x[5], x_K_ddot])
    }
}

/// The cage must stay on the beam, 0 <= x_K <= l.
pub(crate) fn check_height(x_K: f64, l: f64) -> Result<(), ModelError> {
    if (0.0..=l).contains(&x_K) {
        Ok(())
    } else {
        Err(ModelError::InvalidArgument {
            name: "x_K",
            value: x_K,
            reason: "the cage left the beam (0 <= x_K <= l)",
        })
    }
}

fn check_command(name: &'static str, v: f64) -> Result<(), ModelError> {
    ModelError::unless(v.is_finite(), name, v, "velocity commands must be finite")
}

/// The arguments of [`Plant::step`]: finite commands, a finite step > 0.
pub(crate) fn check_step_inputs(v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
    check_command("v_S", v_S)?;
    check_command("v_K", v_K)?;
    let positive = dt.is_finite() && dt > 0.0;
    ModelError::unless(positive, "dt", dt, "the step must be finite and > 0 s")
}

impl Plant for DesignPlant {
    fn step(&mut self, v_S: f64, v_K: f64, dt: f64) -> Result<(), ModelError> {
        check_step_inputs(v_S, v_K, dt)?;
        let h = dt / self.substeps as f64;
        let mut x = self.x;
        for _ in 0..self.substeps {
            let k1 = self.deriv(&x, v_S, v_K);
            let k2 = self.deriv(&(x + k1 * (0.5 * h)), v_S, v_K);
            let k3 = self.deriv(&(x + k2 * (0.5 * h)), v_S, v_K);
            let k4 = self.deriv(&(x + k3 * h), v_S, v_K);
            x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        }
        check_height(x[4], self.p.l)?;
        self.x = x;
        Ok(())
    }

    fn state(&self) -> PlantState {
        let x = &self.x;
        PlantState {
            y_S: x[0],
            v_1: x[1],
            y_S_dot: x[2],
            v_1_dot: x[3],
            x_K: x[4],
            x_K_dot: x[5],
            y_K: x[0] + ritz_at_cage(x[4] / self.p.l) * x[1],
        }
    }

    fn length(&self) -> f64 {
        self.p.l
    }

    fn set_payload(&mut self, m_K: f64) -> Result<(), ModelError> {
        self.p = self.p.with("m_K", m_K)?;
        Ok(())
    }
}
