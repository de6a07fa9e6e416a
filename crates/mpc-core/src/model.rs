//! The prediction-model interface and its linear time-varying implementation.

use nalgebra::{SMatrix, SVector};

use crate::MpcError;

/// What the MPC may assume about a [`PredictionModel`]; it selects the
/// cheapest correct Jacobian recursion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Structure {
    /// General nonlinear stages: the Jacobians are evaluated along the
    /// predicted trajectory, `jacobians(i, x_i, u_i)`, and every trial of a
    /// line search is a new forward prediction. O(M N³) per iteration.
    Nonlinear,
    /// Every stage is linear, `f_i(x, u) = A_i x + b_i u` (no affine term),
    /// with `(A_i, b_i)` independent of `(x, u)`. The MPC then uses only
    /// `jacobians` (called with `x_0` and `u_i`; their values must not
    /// matter): φ_M = A_{M−1}⋯A_0 x_0 + J u comes out of the backward
    /// recursion, and the terminal error along `u + ηΔu` is `e + η J Δu`
    /// exactly, so line-search trials cost O(N) instead of a forward
    /// prediction. O(M N³) per step. (An affine model, `+ w_i`, must report
    /// [`Structure::Nonlinear`].)
    Linear,
    /// [`Structure::Linear`] with the same `(A, b)` at every stage (the
    /// paper's frozen κ). Only `jacobians(0, ..)` is called; J is built by the
    /// Krylov recursion `c ← A c` of (39) and φ_M = A^M x_0 + J u by a second
    /// one, `d ← A d`. O(M N²) per step.
    TimeInvariant,
}

/// A discrete-time prediction model with one scalar input per stage:
/// `x_{i+1} = f_i(x_i, u_i)`, `i = 0, …, M − 1` (eq. 17 in its general form).
///
/// The MPC only calls the methods with `i < self.stages()`.
pub trait PredictionModel<const N: usize> {
    /// The number of stages M; must equal the horizon of the controller.
    fn stages(&self) -> usize;

    /// One stage of the prediction: `f_i(x, u)`.
    fn predict(&self, i: usize, x: &SVector<f64, N>, u: f64) -> SVector<f64, N>;

    /// The Jacobians `(A_i, b_i) = (∂f_i/∂x, ∂f_i/∂u)` at `(x, u)`.
    fn jacobians(
        &self,
        i: usize,
        x: &SVector<f64, N>,
        u: f64,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>);

    /// The structure the MPC may exploit. The default, [`Structure::Nonlinear`],
    /// is always correct.
    fn structure(&self) -> Structure {
        Structure::Nonlinear
    }
}

/// A linear time-varying prediction model `x_{i+1} = A_i x_i + b_i u_i`.
///
/// - [`set_all`](Self::set_all): one `(A, b)` for every stage (LTI, frozen κ).
///   O(1): only one pair is stored and [`Structure::TimeInvariant`] is reported.
/// - [`set_stage`](Self::set_stage): a pair per stage (LPV, κ scheduled along
///   the planned trajectory). The first `set_stage` after `set_all` copies the
///   common pair into all M slots (O(M), once); the model then reports
///   [`Structure::Linear`] until the next `set_all`.
///
/// Storage for M pairs is allocated in [`new`](Self::new) and never again.
#[derive(Debug, Clone, PartialEq)]
pub struct LtvModel<const N: usize> {
    a: Vec<SMatrix<f64, N, N>>,
    b: Vec<SVector<f64, N>>,
    uniform: bool,
}

impl<const N: usize> LtvModel<N> {
    /// A model of `stages >= 1` stages, all `(A, b) = (0, 0)` (time invariant).
    pub fn new(stages: usize) -> Result<Self, MpcError> {
        if stages == 0 {
            return Err(MpcError::InvalidConfig {
                field: "stages",
                value: 0.0,
                rule: ">= 1",
            });
        }
        Ok(Self {
            a: vec![SMatrix::zeros(); stages],
            b: vec![SVector::zeros(); stages],
            uniform: true,
        })
    }

    /// A time-invariant model with `(a, b)` at every stage.
    pub fn time_invariant(
        stages: usize,
        a: &SMatrix<f64, N, N>,
        b: &SVector<f64, N>,
    ) -> Result<Self, MpcError> {
        let mut m = Self::new(stages)?;
        m.set_all(a, b);
        Ok(m)
    }

    /// Number of stages M.
    pub fn stages(&self) -> usize {
        self.a.len()
    }

    /// Uses `(a, b)` at every stage (LTI / frozen κ). O(1).
    #[inline]
    pub fn set_all(&mut self, a: &SMatrix<f64, N, N>, b: &SVector<f64, N>) {
        self.a[0] = *a;
        self.b[0] = *b;
        self.uniform = true;
    }

    /// Sets `(A_i, b_i)` of stage `i` (LPV). O(1), except the first call after
    /// [`set_all`](Self::set_all), which first copies the common pair to every stage.
    #[inline]
    pub fn set_stage(
        &mut self,
        i: usize,
        a: &SMatrix<f64, N, N>,
        b: &SVector<f64, N>,
    ) -> Result<(), MpcError> {
        let stages = self.a.len();
        if i >= stages {
            return Err(MpcError::StageOutOfRange { index: i, stages });
        }
        if self.uniform {
            let (a0, b0) = (self.a[0], self.b[0]);
            self.a.fill(a0);
            self.b.fill(b0);
            self.uniform = false;
        }
        self.a[i] = *a;
        self.b[i] = *b;
        Ok(())
    }

    /// `(A_i, b_i)`, or `None` for `i >= stages`.
    pub fn stage(&self, i: usize) -> Option<(&SMatrix<f64, N, N>, &SVector<f64, N>)> {
        if i >= self.a.len() {
            return None;
        }
        let k = self.slot(i);
        Some((&self.a[k], &self.b[k]))
    }

    /// `true` after [`set_all`](Self::set_all) (and until the next `set_stage`).
    pub fn is_time_invariant(&self) -> bool {
        self.uniform
    }

    #[inline(always)]
    fn slot(&self, i: usize) -> usize {
        if self.uniform {
            0
        } else {
            i
        }
    }
}

impl<const N: usize> PredictionModel<N> for LtvModel<N> {
    #[inline]
    fn stages(&self) -> usize {
        self.a.len()
    }

    #[inline(always)]
    fn predict(&self, i: usize, x: &SVector<f64, N>, u: f64) -> SVector<f64, N> {
        let k = self.slot(i);
        crate::kernels::affine(&self.a[k], x, &self.b[k], u)
    }

    #[inline(always)]
    fn jacobians(
        &self,
        i: usize,
        _x: &SVector<f64, N>,
        _u: f64,
    ) -> (SMatrix<f64, N, N>, SVector<f64, N>) {
        let k = self.slot(i);
        (self.a[k], self.b[k])
    }

    #[inline]
    fn structure(&self) -> Structure {
        if self.uniform {
            Structure::TimeInvariant
        } else {
            Structure::Linear
        }
    }
}
