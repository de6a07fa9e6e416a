//! The control cycle as it runs on the machine: estimator → controller →
//! disturbance compensation → command limits → (with
//! `cfg.adaptation.enabled`) the online cage-mass adaptation, which updates
//! the design model at the end of each move's window. Used by the
//! closed-loop simulation and by the daemon. Allocation-free after
//! construction.

use crate::adaptation::{CageMassEstimator, MoveAdapter};
use crate::controller::{Command, Controller, StateMeasurement};
use crate::drive_lag::DriveLagAdapter;
use crate::error::ControlError;
use crate::modal_observer::ModalKalmanObserver;
use crate::observer::{FiniteDifference, KalmanObserver, Measurement};
use crate::reference::Reference;
use crate::settings::{ControllerConfig, ObserverKind};
use rf_model::Params;
use rf_traj::Trajectory;
use std::time::Instant;

/// A new trajectory and design parameters for a running [`ControlLoop`]
/// (e.g. the next transport order with its payload), prepared off the
/// real-time thread and taken in by [`ControlLoop::apply_update`].
#[derive(Debug)]
pub struct LoopUpdate {
    /// The reference of the new trajectory for `params`.
    pub reference: Reference,
    /// The design parameters.
    pub params: Params,
    /// The modal observer's models for `params` (that observer only).
    modal: Option<Box<ModalKalmanObserver>>,
    /// The adaptation windows of the new trajectory's moves (adaptation on only).
    windows: Option<Vec<(f64, f64)>>,
}

/// Seconds after a move's arrival at which its adaptation window closes
/// and its estimate is applied.
pub const ADAPTATION_SETTLE: f64 = 0.5;

/// The adaptation windows of the moves of `traj`'s plan, each closed at
/// the trajectory's last sample at the latest (a plan that ends less than
/// [`ADAPTATION_SETTLE`] after its last arrival, e.g. an order's segment
/// with a short dwell, still applies its estimate).
fn windows(traj: &Trajectory) -> Vec<(f64, f64)> {
    let t_last = traj.t.last().copied().unwrap_or(f64::INFINITY);
    let moves = traj.moves().iter().map(|m| (m.t_start, m.t_end));
    let mut w = MoveAdapter::windows(moves, ADAPTATION_SETTLE);
    for (_, end) in &mut w {
        *end = end.min(t_last);
    }
    w
}

/// With `cfg.adaptation.enabled`: the adapter of the design parameters
/// `params` fed by the moves of `traj`.
fn adapter(
    params: Params,
    cfg: &ControllerConfig,
    traj: &Trajectory,
) -> Result<Option<MoveAdapter>, ControlError> {
    if !cfg.adaptation.enabled {
        return Ok(None);
    }
    let est = CageMassEstimator::new(params, cfg.cage_inertia, cfg.ts, cfg.adaptation)?;
    let mut a = MoveAdapter::new(est, [], ADAPTATION_SETTLE)?;
    a.swap_moves(&mut windows(traj));
    Ok(Some(a))
}

impl LoopUpdate {
    /// The update for `traj` with `params`, for a loop configured by `cfg`
    /// whose observer compensates `delay_steps` (as in [`ControlLoop::new`]).
    /// Allocates; call it off the real-time thread.
    pub fn new(
        traj: &Trajectory,
        params: Params,
        cfg: &ControllerConfig,
        delay_steps: usize,
    ) -> Result<Self, ControlError> {
        let reference = Reference::new(traj, &params, cfg)?;
        let modal = match cfg.observer {
            ObserverKind::KalmanModal => Some(Box::new(ModalKalmanObserver::new(
                params,
                cfg.ts,
                cfg.kalman,
                delay_steps,
            )?)),
            _ => None,
        };
        let windows = cfg.adaptation.enabled.then(|| windows(traj));
        Ok(LoopUpdate {
            reference,
            params,
            modal,
            windows,
        })
    }

    /// The samples of the new trajectory.
    pub fn samples(&self) -> usize {
        self.reference.samples
    }
}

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

/// Controller plus estimator for one trajectory, and the online
/// adaptation if configured.
#[derive(Debug, Clone)]
pub struct ControlLoop {
    ctrl: Controller,
    est: Estimator,
    last_estimate: StateMeasurement,
    adapter: Option<MoveAdapter>,
    /// The drive-lag estimate (with `cfg.drive_lag.enabled`).
    lags: Option<DriveLagAdapter>,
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
        let adapter = adapter(params, &cfg, traj)?;
        // With adaptation the model starts on the estimator's prior of m_K
        // (`prior_factor` times the nominal one).
        let params = match &adapter {
            Some(a) if a.applied_m_K() != params.m_K => params.with("m_K", a.applied_m_K())?,
            _ => params,
        };
        let ctrl = Controller::new(params, cfg, traj)?;
        let est = match cfg.observer {
            ObserverKind::State => Estimator::State,
            ObserverKind::FiniteDifference => {
                Estimator::FiniteDifference(FiniteDifference::new(cfg.ts))
            }
            ObserverKind::Kalman => {
                Estimator::Kalman(Box::new(KalmanObserver::new(params, &cfg, delay_steps)?))
            }
            ObserverKind::KalmanModal => Estimator::Modal(Box::new(ModalKalmanObserver::new(
                params,
                cfg.ts,
                cfg.kalman,
                delay_steps,
            )?)),
        };
        let lags = if cfg.drive_lag.enabled {
            Some(DriveLagAdapter::new(
                &params,
                cfg.ts,
                delay_steps,
                cfg.drive_lag,
            )?)
        } else {
            None
        };
        Ok(ControlLoop {
            ctrl,
            est,
            last_estimate: StateMeasurement::default(),
            adapter,
            lags,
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

    /// The online adaptation (None when `cfg.adaptation.enabled` is false).
    pub fn adapter(&self) -> Option<&MoveAdapter> {
        self.adapter.as_ref()
    }

    /// The drive-lag estimate (None when `cfg.drive_lag.enabled` is false).
    pub fn drive_lag(&self) -> Option<&DriveLagAdapter> {
        self.lags.as_ref()
    }

    /// Swaps in new design parameters (between moves); allocation-free.
    /// With adaptation, their m_K is what the controller is told (e.g. an
    /// announced payload): it becomes the estimator's prior, with the
    /// correction learned so far (see [`MoveAdapter::announce`]), and the
    /// model takes that corrected value. With the drive-lag estimate, the
    /// lags in use replace theirs.
    pub fn set_params(&mut self, params: Params) -> Result<(), ControlError> {
        let model = self.with_learned(params)?;
        self.set_model(model)
    }

    /// The parameters `told` to the controller with what was learned so far:
    /// with adaptation, m_K the announced value plus the learned correction
    /// (the estimator's new prior, see [`MoveAdapter::announce`]) and the
    /// learned E; with the drive-lag estimate, the lags in use.
    fn with_learned(&mut self, told: Params) -> Result<Params, ControlError> {
        let mut model = told;
        if let Some(a) = &mut self.adapter {
            model = model.with("m_K", a.announce(told.m_K))?;
            if a.learns_stiffness() {
                model = model.with("E", a.applied_E())?;
            }
        }
        if let Some((t_y, t_x)) = self.lags.as_ref().map(DriveLagAdapter::applied) {
            model = model.with("T_1y", t_y)?.with("T_1x", t_x)?;
        }
        Ok(model)
    }

    /// The design parameters of the controller and the observer (the modal
    /// observer takes a new m_K or E lazily, see [`ModalKalmanObserver::set_params`]).
    fn set_model(&mut self, params: Params) -> Result<(), ControlError> {
        self.ctrl.set_params(params)?;
        match &mut self.est {
            Estimator::Kalman(k) => k.set_params(params)?,
            Estimator::Modal(k) => k.set_params(&params)?,
            _ => {}
        }
        Ok(())
    }

    /// Takes in `u` (prepared off the real-time thread): the controller's
    /// reference and design parameters, and the observer's models for them.
    /// Nothing is allocated or freed: `u` then holds what it replaced, to be
    /// dropped off the real-time thread. The estimate is kept. Errors, and
    /// changes nothing, if `u` was prepared for another observer or its
    /// reference is malformed (see [`Controller::swap_reference`]).
    pub fn apply_update(&mut self, u: &mut LoopUpdate) -> Result<(), ControlError> {
        if matches!(self.est, Estimator::Modal(_)) != u.modal.is_some() {
            return Err(ControlError::InvalidConfig {
                field: "observer",
                value: f64::NAN,
                rule: "an update prepared for this loop's observer",
            });
        }
        if self.adapter.is_some() != u.windows.is_some() {
            return Err(ControlError::InvalidConfig {
                field: "adaptation.enabled",
                value: f64::NAN,
                rule: "an update prepared for this loop's adaptation",
            });
        }
        let old = *self.ctrl.params();
        self.ctrl.swap_reference(&mut u.reference, u.params)?;
        match (&mut self.est, &mut u.modal) {
            (Estimator::Kalman(k), _) => k.set_params(u.params)?,
            (Estimator::Modal(k), Some(m)) => k.swap_models(m),
            _ => {}
        }
        let told = u.params;
        u.params = old;
        if let (Some(a), Some(w)) = (&mut self.adapter, &mut u.windows) {
            // The new plan's moves; its m_K (the announced payload) becomes
            // the prior, corrected by what was learned so far.
            a.swap_moves(w);
        }
        let model = self.with_learned(told)?;
        // One model update (a reference recompute) for all corrections.
        if model != told {
            self.set_model(model)?;
        }
        Ok(())
    }

    /// Makes sure the controller's reference holds the present parameters'
    /// values for the samples a cycle at `k` reads
    /// ([`Controller::prepare_reference`]). Allocates nothing.
    pub fn prepare_reference(&mut self, k: usize) -> Result<(), ControlError> {
        self.ctrl.prepare_reference(k)
    }

    /// Restarts the estimator (from the next measurement, at rest) and the
    /// MPC's warm start, e.g. when the controller is switched on again after
    /// a stop. Allocation-free.
    pub fn reset(&mut self) {
        self.ctrl.reset();
        if let Some(a) = &mut self.adapter {
            a.rewind();
        }
        if let Some(l) = &mut self.lags {
            l.reset();
        }
        match &mut self.est {
            Estimator::State => {}
            Estimator::FiniteDifference(fd) => fd.reset(),
            Estimator::Kalman(kf) => kf.reset(),
            Estimator::Modal(kf) => kf.reset(),
        }
    }

    /// Restarts only the MPC's warm start and keeps the estimate, for an
    /// estimator that has been fed every cycle by [`ControlLoop::observe`].
    /// The adaptation starts again at the trajectory's first move (keeping
    /// its applied value).
    pub fn restart_controller(&mut self) {
        self.ctrl.reset();
        if let Some(a) = &mut self.adapter {
            a.rewind();
        }
    }

    /// The estimator alone, for cycles in which the controller does not run
    /// (idle, stopping, open-loop commands): updates it with `input` and
    /// records `applied`, the commands sent this cycle \[m/s\], so that a
    /// run can start from a converged estimate. With the drive-lag
    /// estimate, zero commands count as rest: once they have lasted the
    /// settle time its lags update the model. Allocation-free.
    pub fn observe(&mut self, input: &Input, applied: (f64, f64)) -> Result<(), ControlError> {
        let (state, _) = self.estimate(input)?;
        self.last_estimate = state;
        match &mut self.est {
            Estimator::Kalman(kf) => kf.record_input(applied.0, applied.1),
            Estimator::Modal(kf) => kf.record_input(applied.0, applied.1),
            _ => {}
        }
        // Commanded to stand still, the drives settle as at a planned rest:
        // the lags learned in the last moves reach the model before the
        // next plan (an order arriving after an idle spell).
        self.estimate_lags(input, applied, applied == (0.0, 0.0))
    }

    /// A cycle without a usable frame: the Kalman observers' time update
    /// alone, with `applied`, the commands sent this cycle, recorded, so the
    /// estimate stays in step with the machine (a skipped cycle would
    /// otherwise leave it one sample behind for good). Returns `false` for
    /// the finite-difference estimator, which cannot bridge a gap (it then
    /// differences over two samples once). Allocation-free.
    pub fn coast(&mut self, applied: (f64, f64)) -> Result<bool, ControlError> {
        if let Some(l) = &mut self.lags {
            l.measure(None);
            l.record(applied);
        }
        match &mut self.est {
            Estimator::Kalman(kf) => {
                kf.coast()?;
                kf.record_input(applied.0, applied.1);
            }
            Estimator::Modal(kf) => {
                kf.coast()?;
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
        self.cycle_with(k, input, || ()).map(|(cmd, _)| cmd)
    }

    /// [`ControlLoop::cycle`] with its compute time split \[ns\]: the
    /// estimator (its update, and recording the commands) and the
    /// controller (the horizontal law, the vertical channel (16) and the
    /// disturbance offset). Allocation-free; `Instant` reads only.
    pub fn cycle_timed(
        &mut self,
        k: usize,
        input: &Input,
    ) -> Result<(Command, CycleTimes), ControlError> {
        let (cmd, [t0, t1, t2, t3]) = self.cycle_with(k, input, Instant::now)?;
        let ns = |a: Instant, b: Instant| b.duration_since(a).as_nanos() as u64;
        Ok((
            cmd,
            CycleTimes {
                estimator_ns: ns(t0, t1) + ns(t2, t3),
                controller_ns: ns(t1, t2),
            },
        ))
    }

    /// The cycle, with `mark` read before the estimator, after it, after
    /// the controller and after recording the commands.
    fn cycle_with<T>(
        &mut self,
        k: usize,
        input: &Input,
        mut mark: impl FnMut() -> T,
    ) -> Result<(Command, [T; 4]), ControlError> {
        let t0 = mark();
        let (state, offset) = self.estimate(input)?;
        self.last_estimate = state;
        let t1 = mark();
        let mut cmd = self.ctrl.cycle(k, &state)?;
        let cfg = self.ctrl.config();
        if offset != 0.0 {
            let raw = cmd.v_S - offset;
            cmd.v_S = raw.clamp(-cfg.v_S_max, cfg.v_S_max);
            cmd.saturated |= cmd.v_S != raw;
        }
        let t2 = mark();
        match &mut self.est {
            Estimator::Kalman(kf) => kf.record_input(cmd.v_S, cmd.v_K),
            Estimator::Modal(kf) => kf.record_input(cmd.v_S, cmd.v_K),
            _ => {}
        }
        // The adaptation's model update counts as the estimator's time.
        self.adapt(k, &state)?;
        let rests = self.ctrl.reference().rests(k);
        self.estimate_lags(input, (cmd.v_S, cmd.v_K), rests)?;
        Ok((cmd, [t0, t1, t2, mark()]))
    }

    /// Feeds the adaptation with the state this cycle used (the observer's
    /// estimate of the first Ritz coordinate, not the raw gauge: the foot
    /// strain also sees the higher modes and the quasi-static shape, which
    /// bias a one-mode regression); a window that closes with a new valid
    /// estimate updates the model for the next cycle.
    fn adapt(&mut self, k: usize, state: &StateMeasurement) -> Result<(), ControlError> {
        let Some(a) = &mut self.adapter else {
            return Ok(());
        };
        let p = *self.ctrl.params();
        let t = self.ctrl.reference().time(k);
        if let Some((m_K, E)) = a.sample(t, state.y_S, state.v_1, state.x_K / p.l) {
            self.set_model(p.with("m_K", m_K)?.with("E", E)?)?;
        }
        Ok(())
    }

    /// Feeds the drive-lag estimate with this cycle's measured positions
    /// (the raw ones: the observer's would carry its model's lag), commands
    /// and whether the machine rests; a new estimate updates the model for
    /// the next cycle.
    fn estimate_lags(
        &mut self,
        input: &Input,
        cmd: (f64, f64),
        rests: bool,
    ) -> Result<(), ControlError> {
        let Some(l) = &mut self.lags else {
            return Ok(());
        };
        l.measure(Some(positions(input)));
        l.record(cmd);
        if let Some((t_y, t_x)) = l.at_rest(rests) {
            let p = *self.ctrl.params();
            self.set_model(p.with("T_1y", t_y)?.with("T_1x", t_x)?)?;
        }
        Ok(())
    }
}

/// The measured carriage position and cage height of a cycle's input \[m\].
fn positions(input: &Input) -> (f64, f64) {
    match input {
        Input::State(s) => (s.y_S, s.x_K),
        Input::Sensors(m) => (m.y_S, m.x_K),
    }
}

/// The compute time of one [`ControlLoop::cycle_timed`] \[ns\].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CycleTimes {
    /// The estimator: its measurement update and the record of the commands.
    pub estimator_ns: u64,
    /// The controller: horizontal law, vertical channel, disturbance offset.
    pub controller_ns: u64,
}
