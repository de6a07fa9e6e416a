//! The control engine: the state machine, the plausibility checks, the
//! safety budgets and the controlled stop around `rf_control::ControlLoop`
//! (estimator → controller → disturbance compensation → limits, the same
//! cycle as `rf_control::simulate`).
//!
//! [`Engine::step`] is one control cycle's decision; it allocates nothing,
//! takes no lock and never blocks.

use crate::config::SafetySection;
pub use crate::cycle::{flags, input_from_values, Output, Reading};
use crate::miss_window::MissWindow;
pub use crate::state::{RunState, StopReason};
use rf_control::{ControlLoop, Input};

/// Counters of the engine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EngineCounters {
    pub bad_cycles: u64,
    pub non_finite: u64,
    pub implausible: u64,
    pub control_errors: u64,
    pub deadline_misses: u64,
    pub limited: u64,
    pub saturated: u64,
    pub max_consecutive_bad: u32,
    pub param_swaps: u64,
}

/// Plausibility ranges and budgets: the validated `[safety]` section.
pub type Safety = SafetySection;

/// The control engine.
pub struct Engine {
    ctrl: Box<ControlLoop>,
    safety: Safety,
    ts: f64,
    l: f64,
    v_S_max: f64,
    v_K_max: f64,
    n: usize,
    state: RunState,
    k: usize,
    last: (f64, f64),
    consecutive_bad: u32,
    reason: StopReason,
    counters: EngineCounters,
    misses: MissWindow,
    /// Open-loop commands per sample instead of the controller's.
    commands: Option<Vec<[f64; 2]>>,
    /// The estimator has followed every cycle (a frame, or a time update
    /// without one) since it (re)started: a run may start from its estimate.
    tracking: bool,
    /// Orders mode: segments are started by [`Engine::begin_segment`]; the
    /// end of one does not stop the run.
    orders: bool,
}

/// One step of the controlled-stop ramp.
fn ramp(v: f64, dv: f64) -> f64 {
    if v > dv {
        v - dv
    } else if v < -dv {
        v + dv
    } else {
        0.0
    }
}

fn limit(v: f64, max: f64) -> f64 {
    if v.is_finite() {
        v.clamp(-max, max)
    } else {
        0.0
    }
}

impl Engine {
    /// An engine around the control loop `ctrl` (starts in idle).
    pub fn new(ctrl: ControlLoop, safety: Safety) -> Self {
        let cfg = *ctrl.controller().config();
        let l = ctrl.controller().params().l;
        let n = ctrl.controller().samples();
        Engine {
            ctrl: Box::new(ctrl),
            safety,
            ts: cfg.ts,
            l,
            v_S_max: cfg.v_S_max,
            v_K_max: cfg.v_K_max,
            n,
            state: RunState::Idle,
            k: 0,
            last: (0.0, 0.0),
            consecutive_bad: 0,
            reason: StopReason::None,
            counters: EngineCounters::default(),
            misses: MissWindow::new((safety.deadline_miss_window_s / cfg.ts).round() as u64),
            commands: None,
            tracking: true,
            orders: false,
        }
    }

    /// Switches to orders mode: the engine stays idle until
    /// [`Engine::begin_segment`], and the end of a segment does not stop it.
    pub fn set_orders_mode(&mut self) {
        self.orders = true;
    }

    /// Whether the engine is in orders mode.
    pub fn orders_mode(&self) -> bool {
        self.orders
    }

    /// Orders mode: the running segment has played its last sample.
    pub fn segment_finished(&self) -> bool {
        self.orders && self.state == RunState::Running && self.k >= self.n
    }

    /// Orders mode: starts the segment prepared in `u` (reference, design
    /// parameters, observer models; exchanged with the control loop's: `u`
    /// then holds the old ones, to be dropped off the real-time thread) from
    /// its first sample. From idle/done this starts the run; while running
    /// it follows on at once. Allocation-free. Errors (changing nothing)
    /// outside orders mode, when stopping or faulted, or for a malformed
    /// update.
    pub fn begin_segment(
        &mut self,
        u: &mut rf_control::LoopUpdate,
    ) -> Result<(), rf_control::ControlError> {
        let can = self.orders
            && matches!(
                self.state,
                RunState::Idle | RunState::Done | RunState::Running
            );
        if !can {
            return Err(rf_control::ControlError::InvalidConfig {
                field: "state",
                value: self.state as u8 as f64,
                rule: "a segment starts in orders mode from idle, done or running",
            });
        }
        self.ctrl.apply_update(u)?;
        self.n = self.ctrl.controller().samples();
        if self.state == RunState::Running {
            self.k = 0;
        } else {
            self.start();
        }
        Ok(())
    }

    /// Orders mode: running → idle at the end of the last queued segment.
    pub fn finish_orders(&mut self) {
        if self.orders && self.state == RunState::Running {
            self.state = RunState::Idle;
            self.reason = StopReason::None;
        }
    }

    /// Plays `commands` \[v_S, v_K\] open loop, one per cycle, instead of
    /// the controller's (an identification experiment); the run ends after
    /// the last. Call before the run (it keeps the vector: no allocation in
    /// the cycle). Errors if there are more commands than reference samples.
    pub fn set_commands(&mut self, commands: Vec<[f64; 2]>) -> Result<(), String> {
        let samples = self.ctrl.controller().samples();
        if commands.is_empty() || commands.len() > samples {
            return Err(format!(
                "{} open-loop commands for a reference of {samples} samples",
                commands.len()
            ));
        }
        self.n = commands.len();
        self.commands = Some(commands);
        Ok(())
    }

    pub fn state(&self) -> RunState {
        self.state
    }
    pub fn stop_reason(&self) -> StopReason {
        self.reason
    }
    pub fn counters(&self) -> &EngineCounters {
        &self.counters
    }
    /// The control loop (estimator and controller).
    pub fn control_loop(&self) -> &ControlLoop {
        &self.ctrl
    }
    /// The next trajectory sample.
    pub fn sample(&self) -> usize {
        self.k
    }
    /// The last command sent.
    pub fn last_command(&self) -> (f64, f64) {
        self.last
    }

    /// idle/done → running from the trajectory's start. Returns whether it started.
    pub fn start(&mut self) -> bool {
        if matches!(self.state, RunState::Idle | RunState::Done) {
            self.state = RunState::Running;
            self.k = 0;
            self.consecutive_bad = 0;
            self.reason = StopReason::None;
            // The estimator runs in every cycle with a usable frame; if it
            // has seen them all it keeps its estimate (incl. the input
            // disturbance), else it starts afresh (at rest, from the next
            // frame). The MPC's warm start restarts either way.
            if self.tracking {
                self.ctrl.restart_controller();
            } else {
                self.ctrl.reset();
                self.tracking = true;
            }
            true
        } else {
            false
        }
    }

    /// Starts a controlled stop (no effect when already stopping/stopped,
    /// except that a fault overrides a non-fault stop reason).
    pub fn request_stop(&mut self, reason: StopReason) {
        match self.state {
            RunState::Running => {
                self.state = RunState::Stopping;
                self.reason = reason;
            }
            RunState::Stopping => {
                if reason.is_fault() && !self.reason.is_fault() {
                    self.reason = reason;
                }
            }
            RunState::Idle | RunState::Done => {
                if reason.is_fault() {
                    self.state = RunState::Faulted;
                    self.reason = reason;
                } else if reason == StopReason::Signal
                    || reason == StopReason::Limit
                    || (self.orders && reason == StopReason::Command)
                {
                    self.state = RunState::Done;
                    self.reason = reason;
                }
            }
            RunState::Faulted => {}
        }
    }

    /// faulted/done → idle, counters of the current fault cleared.
    pub fn reset(&mut self) -> bool {
        if matches!(
            self.state,
            RunState::Faulted | RunState::Done | RunState::Idle
        ) {
            self.state = RunState::Idle;
            self.reason = StopReason::None;
            self.consecutive_bad = 0;
            self.counters.deadline_misses = 0;
            self.misses.reset();
            true
        } else {
            false
        }
    }

    /// Whether a new controller may be swapped in now (between moves: not
    /// running, or running in a dwell where the plan is at rest).
    pub fn can_swap(&self) -> bool {
        match self.state {
            RunState::Idle | RunState::Done | RunState::Faulted => true,
            RunState::Stopping => false,
            // A running segment's reference is not the new loop's.
            RunState::Running if self.orders => false,
            RunState::Running => {
                let k = self.k.min(self.n.saturating_sub(1));
                self.ctrl.controller().reference().rests(k)
            }
        }
    }

    /// Swaps in a control loop prepared off the real-time thread (same
    /// trajectory and observer, new parameters) and returns the old one (to
    /// be dropped off the real-time thread). Refused (returned back) unless
    /// [`Engine::can_swap`] and the trajectory length matches. The new
    /// loop's estimator starts afresh from the next measurement.
    pub fn swap_controller(&mut self, new: Box<ControlLoop>) -> Box<ControlLoop> {
        let samples_match = new.controller().samples() == self.ctrl.controller().samples();
        if !self.can_swap() || !(samples_match || self.orders) {
            return new;
        }
        if self.orders {
            self.n = new.controller().samples();
        }
        self.counters.param_swaps += 1;
        self.tracking = true; // a fresh estimator, started by the next frame
        self.l = new.controller().params().l;
        std::mem::replace(&mut self.ctrl, new)
    }

    fn plausible(&self, input: &Input) -> u32 {
        let s = &self.safety;
        let (finite, ok) = match input {
            Input::State(m) => (
                m.to_array().iter().all(|v| v.is_finite()),
                (0.0..=self.l).contains(&m.x_K)
                    && (s.y_min..=s.y_max).contains(&m.y_S)
                    && m.y_S_dot.abs() <= s.max_speed
                    && m.x_K_dot.abs() <= s.max_speed
                    && m.v_1.abs() <= s.max_deflection
                    && m.v_1_dot.abs() <= s.max_deflection_rate,
            ),
            Input::Sensors(f) => (
                f.y_S.is_finite() && f.x_K.is_finite() && f.v_1_gauge.is_finite(),
                (0.0..=self.l).contains(&f.x_K)
                    && (s.y_min..=s.y_max).contains(&f.y_S)
                    && f.v_1_gauge.abs() <= s.max_deflection,
            ),
        };
        if !finite {
            flags::NON_FINITE
        } else if ok {
            0
        } else {
            flags::IMPLAUSIBLE
        }
    }

    /// One cycle: `r` is this cycle's reading, `missed` the deadlines missed
    /// since the last cycle. Allocation-free.
    pub fn step(&mut self, r: &Reading, missed: u32) -> Output {
        let mut fl = r.flags;
        // Measurement checks.
        let mut meas = r.meas;
        if let Some(m) = &meas {
            let f = self.plausible(m);
            if f != 0 {
                fl |= f;
                if f == flags::NON_FINITE {
                    self.counters.non_finite += 1;
                } else {
                    self.counters.implausible += 1;
                }
                meas = None;
            }
        } else {
            fl |= flags::MISSING;
        }
        let in_window = self.misses.cycle(missed);
        if missed > 0 {
            fl |= flags::DEADLINE;
            self.counters.deadline_misses += u64::from(missed);
            if in_window > self.safety.max_deadline_misses {
                self.request_stop(StopReason::DeadlineMisses);
            }
        }
        if r.flags & flags::BACKEND != 0 {
            self.request_stop(StopReason::Backend);
        }

        let kk = self.k.min(self.n.saturating_sub(1));
        let y_Kd = self.ctrl.controller().reference().y[kk][0];
        let x_Kd = self.ctrl.controller().reference().x[kk][0];
        let mut est = [f64::NAN; 4];
        let mut u_d = 0.0;
        let mut k_out = -1i64;
        let (mut v_S, mut v_K) = (0.0, 0.0);

        let stopping = self.state == RunState::Stopping;
        // Set when the controller ran (its cycle updates the estimator).
        let mut estimated = false;
        if self.state == RunState::Running {
            let k = self.k;
            k_out = k as i64;
            let mut good = false;
            if let Some(c) = &self.commands {
                // Open loop: the command of this sample, given a usable frame.
                if meas.is_some() {
                    [v_S, v_K] = c[k];
                    good = true;
                }
            } else if let Some(m) = meas {
                estimated = true;
                match self.ctrl.cycle(k, &m) {
                    Ok(c) => {
                        v_S = c.v_S;
                        v_K = c.v_K;
                        u_d = c.u_d;
                        if c.saturated {
                            fl |= flags::SATURATED;
                            self.counters.saturated += 1;
                        }
                        let e = self.ctrl.last_estimate();
                        est = [e.y_S, e.v_1, e.y_S_dot, e.v_1_dot];
                        good = true;
                    }
                    Err(_) => {
                        // The frame may have reached the estimator, the
                        // command did not: start it afresh next run.
                        self.tracking = false;
                        fl |= flags::CONTROL;
                        self.counters.control_errors += 1;
                    }
                }
            }
            if good {
                self.consecutive_bad = 0;
            } else {
                // Within budget: hold the last command.
                self.counters.bad_cycles += 1;
                self.consecutive_bad += 1;
                self.counters.max_consecutive_bad =
                    self.counters.max_consecutive_bad.max(self.consecutive_bad);
                (v_S, v_K) = self.last;
                // The plan's u_d here (computed now if a parameter update
                // left this sample for the cycle that would have read it).
                let kh = k.min(self.n - 1);
                u_d = match self.ctrl.prepare_reference(kh) {
                    Ok(()) => self.ctrl.controller().reference().u_d[kh],
                    Err(_) => f64::NAN,
                };
                if self.consecutive_bad > self.safety.max_bad_cycles {
                    // The ramp starts next cycle from this (held) command.
                    self.request_stop(StopReason::BadCycles);
                }
            }
            self.k += 1;
            if self.state == RunState::Running && self.k >= self.n && !self.orders {
                self.request_stop(StopReason::TrajectoryEnd);
            }
        } else if stopping {
            // Ramp down from the last command sent, within the deceleration.
            v_S = ramp(self.last.0, self.safety.decel_y * self.ts);
            v_K = ramp(self.last.1, self.safety.decel_x * self.ts);
            if v_S == 0.0 && v_K == 0.0 {
                self.state = if self.reason.is_fault() {
                    RunState::Faulted
                } else {
                    RunState::Done
                };
            }
        }
        // Idle, faulted, done: zero velocity.

        // The final guard: finite and within the velocity limits, always.
        let (s, kz) = (limit(v_S, self.v_S_max), limit(v_K, self.v_K_max));
        if s.to_bits() != v_S.to_bits() || kz.to_bits() != v_K.to_bits() {
            fl |= flags::LIMITED;
            self.counters.limited += 1;
        }
        self.last = (s, kz);
        // Outside the controller's cycles the estimator still follows the
        // machine, with the command just sent.
        // A cycle without a usable frame only advances the estimator.
        if !estimated {
            let kept = match &meas {
                Some(m) => self.ctrl.observe(m, (s, kz)).is_ok(),
                None => matches!(self.ctrl.coast((s, kz)), Ok(true)),
            };
            if kept && meas.is_some() {
                let e = self.ctrl.last_estimate();
                est = [e.y_S, e.v_1, e.y_S_dot, e.v_1_dot];
            }
            self.tracking &= kept;
        }
        Output {
            v_S: s,
            v_K: kz,
            u_d,
            k: k_out,
            y_Kd,
            x_Kd,
            state: self.state,
            flags: fl,
            est,
        }
    }
}
