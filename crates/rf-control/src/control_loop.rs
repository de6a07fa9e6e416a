//! The control cycle as it runs on the machine: estimator → controller →
//! disturbance compensation → command limits. Used by the closed-loop
//! simulation and by the daemon. Allocation-free after construction.

use crate::controller::{Command, Controller, StateMeasurement};
use crate::error::ControlError;
use crate::modal_observer::ModalKalmanObserver;
use crate::observer::{FiniteDifference, KalmanObserver, Measurement};
use crate::settings::{ControllerConfig, ObserverKind};
use rf_model::Params;
use rf_traj::Trajectory;

#[derive(Debug, Clone)]
enum Estimator {
    State,
    FiniteDifference(FiniteDifference),
    Kalman(Box<KalmanObserver>),
    Modal(Box<ModalKalmanObserver>),
}

/// What a cycle is fed with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Input {
    /// The full state (only with [`ObserverKind::State`]).
    State(StateMeasurement),
    /// The rig's sensors (positions and gauge deflection).
    Sensors(Measurement),
}

/// Controller plus estimator for one trajectory.
#[derive(Debug, Clone)]
pub struct ControlLoop {
    ctrl: Controller,
    est: Estimator,
    last_estimate: StateMeasurement,
}

impl ControlLoop {
    /// `delay_steps` is the known measurement delay the Kalman observer
    /// compensates (ignored by the other estimators).
    pub fn new(
        params: Params,
        cfg: ControllerConfig,
        traj: &Trajectory,
        delay_steps: usize,
    ) -> Result<Self, ControlError> {
        let ctrl = Controller::new(params, cfg, traj)?;
        let est = match cfg.observer {
            ObserverKind::State => Estimator::State,
            ObserverKind::FiniteDifference => {
                Estimator::FiniteDifference(FiniteDifference::new(cfg.ts))
            }
            ObserverKind::Kalman => Estimator::Kalman(Box::new(KalmanObserver::new(
                params,
                cfg.ts,
                cfg.discretization,
                cfg.cage_inertia,
                cfg.kalman,
                delay_steps,
            )?)),
            ObserverKind::KalmanModal => Estimator::Modal(Box::new(ModalKalmanObserver::new(
                params,
                cfg.ts,
                cfg.kalman,
                delay_steps,
            )?)),
        };
        Ok(ControlLoop {
            ctrl,
            est,
            last_estimate: StateMeasurement::default(),
        })
    }

    /// The controller.
    pub fn controller(&self) -> &Controller {
        &self.ctrl
    }

    /// The state the controller used in the last cycle.
    pub fn last_estimate(&self) -> &StateMeasurement {
        &self.last_estimate
    }

    /// Swaps in new design parameters (between moves); allocation-free.
    pub fn set_params(&mut self, params: Params) -> Result<(), ControlError> {
        self.ctrl.set_params(params)?;
        if let Estimator::Kalman(k) = &mut self.est {
            k.set_params(params);
        }
        Ok(())
    }

    /// Restarts the estimator (from the next measurement, at rest) and the
    /// MPC's warm start, e.g. when the controller is switched on again after
    /// a stop. Allocation-free.
    pub fn reset(&mut self) {
        self.ctrl.reset();
        match &mut self.est {
            Estimator::State => {}
            Estimator::FiniteDifference(fd) => fd.reset(),
            Estimator::Kalman(kf) => kf.reset(),
            Estimator::Modal(kf) => kf.reset(),
        }
    }

    /// Restarts only the MPC's warm start and keeps the estimate, for an
    /// estimator that has been fed every cycle by [`ControlLoop::observe`].
    pub fn restart_controller(&mut self) {
        self.ctrl.reset();
    }

    /// The estimator alone, for cycles in which the controller does not run
    /// (idle, stopping, open-loop commands): updates it with `input` and
    /// records `applied`, the commands sent this cycle \[m/s\], so that a
    /// run can start from a converged estimate. Allocation-free.
    pub fn observe(&mut self, input: &Input, applied: (f64, f64)) -> Result<(), ControlError> {
        let (state, _) = self.estimate(input)?;
        self.last_estimate = state;
        match &mut self.est {
            Estimator::Kalman(kf) => kf.record_input(applied.0, applied.1),
            Estimator::Modal(kf) => kf.record_input(applied.0, applied.1),
            _ => {}
        }
        Ok(())
    }

    /// A cycle without a usable frame: the Kalman observers' time update
    /// alone, with `applied`, the commands sent this cycle, recorded, so the
    /// estimate stays in step with the machine (a skipped cycle would
    /// otherwise leave it one sample behind for good). Returns `false` for
    /// the finite-difference estimator, which cannot bridge a gap (it then
    /// differences over two samples once). Allocation-free.
    pub fn coast(&mut self, applied: (f64, f64)) -> Result<bool, ControlError> {
        match &mut self.est {
            Estimator::Kalman(kf) => {
                kf.coast()?;
                kf.record_input(applied.0, applied.1);
            }
            Estimator::Modal(kf) => {
                kf.coast();
                kf.record_input(applied.0, applied.1);
            }
            Estimator::State => {}
            Estimator::FiniteDifference(_) => return Ok(false),
        }
        Ok(true)
    }

    fn estimate(&mut self, input: &Input) -> Result<(StateMeasurement, f64), ControlError> {
        Ok(match (&mut self.est, input) {
            (Estimator::State, Input::State(s)) => (*s, 0.0),
            (Estimator::FiniteDifference(fd), Input::Sensors(m)) => (fd.update(m), 0.0),
            (Estimator::Kalman(kf), Input::Sensors(m)) => {
                let s = kf.update(m)?;
                (s, kf.input_offset())
            }
            (Estimator::Modal(kf), Input::Sensors(m)) => {
                let s = kf.update(m)?;
                (s, kf.input_offset())
            }
            (_, _) => {
                return Err(ControlError::InvalidConfig {
                    field: "observer",
                    value: f64::NAN,
                    rule: "'state' needs the full state; 'none'/'kalman' need sensor frames",
                })
            }
        })
    }

    /// One cycle at sample k.
    pub fn cycle(&mut self, k: usize, input: &Input) -> Result<Command, ControlError> {
        let (state, offset) = self.estimate(input)?;
        self.last_estimate = state;
        let mut cmd = self.ctrl.cycle(k, &state)?;
        let cfg = self.ctrl.config();
        if offset != 0.0 {
            let raw = cmd.v_S - offset;
            cmd.v_S = raw.clamp(-cfg.v_S_max, cfg.v_S_max);
            cmd.saturated |= cmd.v_S != raw;
        }
        match &mut self.est {
            Estimator::Kalman(kf) => kf.record_input(cmd.v_S, cmd.v_K),
            Estimator::Modal(kf) => kf.record_input(cmd.v_S, cmd.v_K),
            _ => {}
        }
        Ok(cmd)
    }
}
