//! State estimation for the controller: a κ-scheduled Kalman filter with an
//! input-disturbance state, and compensation of a known measurement delay.
//!
//! # Model
//! Horizontal axis, augmented state z = \[y_S, v_1, ẏ_S, v̇_1, d\]:
//!
//! ```text
//! z_{k+1} = [A_d(κ_k)  b_d(κ_k)] z_k + [b_d(κ_k)] u_k + w_k,   y_k = [1 0 0 0 0] z_k + n_k
//!           [   0         1    ]       [   0    ]                     [0 1 0 0 0]
//! ```
//!
//! with the design model discretised at the measured κ (Euler (42) or ZOH),
//! measurements y_S (carriage encoder) and the strain-gauge deflection v_1.
//! d is an *input disturbance*: a slowly varying offset on the carriage's
//! velocity command (random walk). It was chosen over an output offset
//! because the dominant real errors act through the drive (an offset or
//! gain error of the velocity loop, friction, a lag mismatch) and because an
//! input disturbance can be cancelled through the actuator: the controller
//! applies v_S = v\[0\] − d̂, which gives integral action against a constant
//! offset without touching the MPC. Vertical axis: \[x_K, ẋ_K\] with the lag
//! (14), measured x_K.
//!
//! # Delay compensation
//! With a measurement delay of D samples the filter runs D samples behind:
//! at cycle k it predicts to k − D with the input applied then and updates
//! with the measurement taken at k − D. The present state is then predicted
//! over the last D applied inputs (a buffer of fixed capacity
//! [`MAX_DELAY`]), so the MPC sees the state at k.
//!
//! Everything is fixed-size: a cycle allocates nothing.

use crate::controller::StateMeasurement;
use crate::error::ControlError;
use crate::reference::discrete_model;
use crate::settings::{ControllerConfig, Discretization, KalmanTuning};
use nalgebra::{Matrix2, SMatrix, SVector, Vector2};
pub use rf_model::sensors::Measurement;
use rf_model::Params;

pub use crate::settings::observer::MAX_DELAY;

/// The commands (v_S, v_K) applied in the last cycles, newest first:
/// `get(j)` is the command applied at k − 1 − j. Fixed capacity, no allocation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputHistory([(f64, f64); MAX_DELAY + 1]);

impl Default for InputHistory {
    fn default() -> Self {
        InputHistory([(0.0, 0.0); MAX_DELAY + 1])
    }
}

impl InputHistory {
    /// The command applied `j` cycles before the last one (`j <= MAX_DELAY`).
    pub fn get(&self, j: usize) -> (f64, f64) {
        self.0[j]
    }

    /// Pushes the command applied in this cycle.
    pub fn record(&mut self, v_S: f64, v_K: f64) {
        self.0.copy_within(0..MAX_DELAY, 1);
        self.0[0] = (v_S, v_K);
    }

    /// Forgets every command (all zero).
    pub fn clear(&mut self) {
        *self = InputHistory::default();
    }
}

/// Checks that every value of a rig measurement is finite.
pub(crate) fn check_measurement(m: &Measurement) -> Result<(), ControlError> {
    for (field, value) in [("y_S", m.y_S), ("x_K", m.x_K), ("v_1_gauge", m.v_1_gauge)] {
        if !value.is_finite() {
            return Err(ControlError::NonFiniteMeasurement { field, value });
        }
    }
    Ok(())
}

/// The Kalman measurement update of `z`, `cov` with two measurements `y`
/// (rows `h`, noise covariance `r`), the covariance in Joseph form so that it
/// stays symmetric positive definite. Allocation-free.
pub(crate) fn measurement_update<const N: usize>(
    z: &mut SVector<f64, N>,
    cov: &mut SMatrix<f64, N, N>,
    h: &SMatrix<f64, 2, N>,
    r: &Matrix2<f64>,
    y: &Vector2<f64>,
) -> Result<(), ControlError> {
    let s = h * *cov * h.transpose() + r;
    let s_inv = s.try_inverse().ok_or(ControlError::InvalidConfig {
        field: "kalman",
        value: f64::NAN,
        rule: "a positive-definite innovation covariance",
    })?;
    let k = *cov * h.transpose() * s_inv;
    *z += k * (y - h * *z);
    let i_kh = SMatrix::<f64, N, N>::identity() - k * h;
    *cov = i_kh * *cov * i_kh.transpose() + k * r * k.transpose();
    Ok(())
}

/// A horizontal model of [`DelayedKalman`]: state z of dimension `N` with the
/// input disturbance d last, the measurement y = \[y_S, v_1 (gauge)\].
pub trait HorizontalFilter<const N: usize> {
    /// The transition of z over a sample at the cage height `x_K` \[m\]:
    /// z' = F z + G u_S.
    fn transition(
        &mut self,
        x_K: f64,
    ) -> Result<(SMatrix<f64, N, N>, SVector<f64, N>), ControlError>;
    /// The diagonal of the process noise covariance over a sample `ts` \[s\].
    fn process_noise(&self, t: &KalmanTuning, ts: f64) -> SVector<f64, N>;
    /// The estimate and its covariance at the first measurement (at rest).
    fn start(&self, meas: &Measurement, t: &KalmanTuning) -> (SVector<f64, N>, SMatrix<f64, N, N>);
    /// The rows of y in z.
    fn measurement_rows(&self) -> SMatrix<f64, 2, N>;
    /// The controller's state from the present z and \[x_K, ẋ_K\].
    fn present(
        &mut self,
        z: &SVector<f64, N>,
        xv: &Vector2<f64>,
    ) -> Result<StateMeasurement, ControlError>;
}

/// The Kalman filter with an input-disturbance state and delay compensation
/// of the module docs on the horizontal model `M`, beside the vertical axis'
/// filter: [`KalmanObserver`] on the design model, and
/// [`ModalKalmanObserver`](crate::modal_observer::ModalKalmanObserver) on a
/// three-mode beam.
#[derive(Debug, Clone)]
pub struct DelayedKalman<M, const N: usize> {
    pub(crate) model: M,
    tuning: KalmanTuning,
    ts: f64,
    delay: usize,
    z: SVector<f64, N>,
    cov: SMatrix<f64, N, N>,
    vertical: VerticalKalman,
    /// Inputs (v_S, v_K) applied at k−1, k−2, …, newest first.
    inputs: InputHistory,
    started: bool,
}

/// The checks both Kalman observers make at construction: every noise level
/// finite and > 0, the delay within [`MAX_DELAY`].
pub(crate) fn check_settings(tuning: &KalmanTuning, delay: usize) -> Result<(), ControlError> {
    tuning.validate()?;
    if delay > MAX_DELAY {
        return Err(ControlError::InvalidConfig {
            field: "delay_steps",
            value: delay as f64,
            rule: "<= 16 samples for the observer's delay compensation",
        });
    }
    Ok(())
}

impl<M: HorizontalFilter<N>, const N: usize> DelayedKalman<M, N> {
    /// A filter on `model` at rest, for the sampling time `ts`, the noise
    /// levels `tuning` and a measurement delay of `delay` samples, with the
    /// vertical filter `vertical` (the settings checked by the caller).
    pub(crate) fn on(
        model: M,
        ts: f64,
        tuning: KalmanTuning,
        delay: usize,
        vertical: VerticalKalman,
    ) -> Self {
        DelayedKalman {
            model,
            tuning,
            ts,
            delay,
            z: SVector::zeros(),
            cov: SMatrix::zeros(),
            vertical,
            inputs: InputHistory::default(),
            started: false,
        }
    }

    /// The estimated input disturbance d̂ \[m/s\] (apply v_S − d̂).
    pub fn input_offset(&self) -> f64 {
        self.z[N - 1]
    }

    /// Forgets the estimate: the next update starts again at rest at the
    /// measurement (e.g. when the controller is switched on again).
    pub fn reset(&mut self) {
        self.started = false;
        self.vertical.reset();
        self.inputs.clear();
    }

    /// The vertical filter takes the lag T_1x of `p` (keeps its estimate).
    /// Allocation-free.
    pub(crate) fn set_vertical_lag(&mut self, p: &Params) -> Result<(), ControlError> {
        self.vertical.set_lag(p, self.ts)
    }

    /// Records the commands applied in this cycle (newest first buffer).
    pub fn record_input(&mut self, v_S: f64, v_K: f64) {
        self.inputs.record(v_S, v_K);
    }

    /// Predicts z from k−D−1 to k−D with the input applied at k−D−1.
    fn time_update(&mut self) -> Result<(), ControlError> {
        let (u_S, _) = self.inputs.get(self.delay);
        let (f, g) = self.model.transition(self.vertical.x_K())?;
        self.z = f * self.z + g * u_S;
        let q = SMatrix::from_diagonal(&self.model.process_noise(&self.tuning, self.ts));
        self.cov = f * self.cov * f.transpose() + q;
        Ok(())
    }

    /// A cycle without a measurement (a dropped or rejected frame): the time
    /// update alone, so that the filter stays in step with the machine.
    /// Call [`record_input`](Self::record_input) with the commands applied.
    /// No effect before the first measurement.
    pub fn coast(&mut self) -> Result<(), ControlError> {
        if self.started {
            self.time_update()?;
            self.vertical.coast(self.inputs.get(self.delay).1);
        }
        Ok(())
    }

    /// One cycle: `meas` was taken `delay` samples ago; returns the estimate
    /// of the present state. Call [`record_input`](Self::record_input) with
    /// the commands applied after the cycle.
    pub fn update(&mut self, meas: &Measurement) -> Result<StateMeasurement, ControlError> {
        check_measurement(meas)?;
        let t = self.tuning;
        if !self.started {
            (self.z, self.cov) = self.model.start(meas, &t);
            self.started = true;
        } else {
            self.time_update()?;
        }
        self.vertical.step(meas.x_K, self.inputs.get(self.delay).1);
        let h = self.model.measurement_rows();
        let r = Matrix2::from_diagonal(&Vector2::new(t.r_y_S.powi(2), t.r_v_1.powi(2)));
        let y = Vector2::new(meas.y_S, meas.v_1_gauge);
        measurement_update(&mut self.z, &mut self.cov, &h, &r, &y)?;

        // Delay compensation: predict over the inputs applied at k−D … k−1.
        let mut z = self.z;
        let mut xv = self.vertical.state();
        for j in (0..self.delay).rev() {
            let (u_S, u_K) = self.inputs.get(j);
            let (f, g) = self.model.transition(xv[0])?;
            z = f * z + g * u_S;
            xv = self.vertical.predict(&xv, u_K);
        }
        self.model.present(&z, &xv)
    }
}

type Z = SVector<f64, 5>;
type P5 = SMatrix<f64, 5, 5>;

/// The design model of [`KalmanObserver`]: z = \[y_S, v_1, ẏ_S, v̇_1, d\]
/// discretised at the measured κ.
#[derive(Debug, Clone)]
pub struct DesignFilter {
    p: Params,
    ts: f64,
    method: Discretization,
    cage: rf_model::CageInertia,
}

impl HorizontalFilter<5> for DesignFilter {
    #[inline]
    fn transition(&mut self, x_K: f64) -> Result<(P5, Z), ControlError> {
        let kappa = (x_K / self.p.l).clamp(0.0, 1.0);
        let (a, b) = discrete_model(&self.p, kappa, self.ts, self.method, self.cage)?;
        let mut f = P5::identity();
        f.fixed_view_mut::<4, 4>(0, 0).copy_from(&a);
        f.fixed_view_mut::<4, 1>(0, 4).copy_from(&b);
        let mut g = Z::zeros();
        g.fixed_rows_mut::<4>(0).copy_from(&b);
        Ok((f, g))
    }

    #[inline]
    fn process_noise(&self, t: &KalmanTuning, ts: f64) -> Z {
        let (q_y, q_v) = ((t.q_y_S_ddot * ts).powi(2), (t.q_v_1_ddot * ts).powi(2));
        Z::new(0.0, 0.0, q_y, q_v, t.q_d.powi(2) * ts)
    }

    #[inline]
    fn start(&self, meas: &Measurement, t: &KalmanTuning) -> (Z, P5) {
        // At rest at the first measurement, with the measurement uncertainty
        // on the positions and a generous one elsewhere.
        let z = Z::new(meas.y_S, meas.v_1_gauge, 0.0, 0.0, 0.0);
        let cov = P5::from_diagonal(&Z::new(t.r_y_S.powi(2), t.r_v_1.powi(2), 1e-4, 1e-4, 1e-4));
        (z, cov)
    }

    #[inline]
    fn measurement_rows(&self) -> SMatrix<f64, 2, 5> {
        SMatrix::<f64, 2, 5>::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    }

    #[inline]
    fn present(&mut self, z: &Z, xv: &Vector2<f64>) -> Result<StateMeasurement, ControlError> {
        Ok(StateMeasurement {
            y_S: z[0],
            v_1: z[1],
            y_S_dot: z[2],
            v_1_dot: z[3],
            x_K: xv[0],
            x_K_dot: xv[1],
        })
    }
}

/// The Kalman filter with delay compensation of the module docs, on the
/// design model.
pub type KalmanObserver = DelayedKalman<DesignFilter, 5>;

impl KalmanObserver {
    /// A filter for the design parameters `p` with the sampling time,
    /// discretisation, cage inertia and noise levels of `cfg`, and a
    /// measurement delay of `delay` samples (<= [`MAX_DELAY`]).
    pub fn new(p: Params, cfg: &ControllerConfig, delay: usize) -> Result<Self, ControlError> {
        let (ts, tuning) = (cfg.ts, cfg.kalman);
        check_settings(&tuning, delay)?;
        let vertical = VerticalKalman::new(&p, ts, &tuning)?;
        let (method, cage) = (cfg.discretization, cfg.cage_inertia);
        let model = DesignFilter {
            p,
            ts,
            method,
            cage,
        };
        Ok(DelayedKalman::on(model, ts, tuning, delay, vertical))
    }

    /// Replaces the design parameters (e.g. a payload change, or online
    /// estimates of the drive lags: T_1x reaches the vertical filter).
    pub fn set_params(&mut self, p: Params) -> Result<(), ControlError> {
        if p.T_1x != self.model.p.T_1x {
            self.set_vertical_lag(&p)?;
        }
        self.model.p = p;
        Ok(())
    }

    /// The estimated input disturbance d̂ \[m/s\] (as [`Self::input_offset`]).
    pub fn disturbance(&self) -> f64 {
        self.input_offset()
    }
}

/// The vertical axis' Kalman filter: state \[x_K, ẋ_K\] with the lag (14)
/// discretised exactly (ZOH), measured x_K.
#[derive(Debug, Clone)]
pub struct VerticalKalman {
    a: Matrix2<f64>,
    b: Vector2<f64>,
    x: Vector2<f64>,
    cov: Matrix2<f64>,
    r: f64,
    q: f64,
    started: bool,
}

impl VerticalKalman {
    /// For the lag T_1x of `p`, sampling time `ts` and the noise levels of `t`.
    pub fn new(p: &Params, ts: f64, t: &KalmanTuning) -> Result<Self, ControlError> {
        let (a, b) = VerticalKalman::model(p, ts)?;
        Ok(VerticalKalman {
            a,
            b,
            x: Vector2::zeros(),
            cov: Matrix2::zeros(),
            r: t.r_x_K.powi(2),
            q: (t.q_x_K_ddot * ts).powi(2),
            started: false,
        })
    }

    fn model(p: &Params, ts: f64) -> Result<(Matrix2<f64>, Vector2<f64>), ControlError> {
        let (ax, bx) = rf_model::DesignModel::paper(*p).vertical_state_space();
        Ok(Discretization::Zoh.apply(&ax, &bx, ts)?)
    }

    /// Takes the lag T_1x of `p` (keeps the estimate). Allocation-free.
    pub fn set_lag(&mut self, p: &Params, ts: f64) -> Result<(), ControlError> {
        (self.a, self.b) = VerticalKalman::model(p, ts)?;
        Ok(())
    }

    /// Forgets the estimate (the next step starts at rest at the measurement).
    pub fn reset(&mut self) {
        self.started = false;
    }

    /// The present estimate's height x_K \[m\].
    pub fn x_K(&self) -> f64 {
        self.x[0]
    }

    /// The present estimate \[x_K, ẋ_K\].
    pub fn state(&self) -> Vector2<f64> {
        self.x
    }

    /// One step of the model from `x` with the command `u` held.
    pub fn predict(&self, x: &Vector2<f64>, u: f64) -> Vector2<f64> {
        self.a * x + self.b * u
    }

    /// The time update alone (a cycle without a measurement): predicts
    /// with the previously applied command `u_prev`. No effect before the
    /// first measurement.
    pub fn coast(&mut self, u_prev: f64) {
        if self.started {
            self.x = self.a * self.x + self.b * u_prev;
            self.cov = self.a * self.cov * self.a.transpose()
                + Matrix2::from_diagonal(&Vector2::new(0.0, self.q));
        }
    }

    /// Predicts with the previously applied command `u_prev` (not on the
    /// first call, which initialises at rest) and updates with `x_K`.
    pub fn step(&mut self, x_K: f64, u_prev: f64) {
        if self.started {
            self.coast(u_prev);
        } else {
            self.x = Vector2::new(x_K, 0.0);
            self.cov = Matrix2::from_diagonal(&Vector2::new(self.r, 1e-4));
            self.started = true;
        }
        let s = self.cov[(0, 0)] + self.r;
        let k = self.cov.column(0) / s;
        self.x += k * (x_K - self.x[0]);
        let i_k = Matrix2::identity() - k * Vector2::new(1.0, 0.0).transpose();
        self.cov = i_k * self.cov * i_k.transpose() + k * k.transpose() * self.r;
    }
}

/// Backward finite differences of measured positions (no delay compensation).
#[derive(Debug, Clone, Default)]
pub struct FiniteDifference {
    last: Option<Measurement>,
    ts: f64,
}

impl FiniteDifference {
    /// For the sampling time `ts`.
    pub fn new(ts: f64) -> Self {
        FiniteDifference { last: None, ts }
    }

    /// Forgets the previous measurement.
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// The state from this and the previous measurement.
    pub fn update(&mut self, m: &Measurement) -> StateMeasurement {
        let prev = self.last.unwrap_or(*m);
        self.last = Some(*m);
        StateMeasurement {
            y_S: m.y_S,
            v_1: m.v_1_gauge,
            y_S_dot: (m.y_S - prev.y_S) / self.ts,
            v_1_dot: (m.v_1_gauge - prev.v_1_gauge) / self.ts,
            x_K: m.x_K,
            x_K_dot: (m.x_K - prev.x_K) / self.ts,
        }
    }
}
