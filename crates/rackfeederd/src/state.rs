//! The daemon's run states and stop reasons (shared by the engine, the
//! loop, the control socket and the telemetry).

/// The daemon's states.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum RunState {
    /// Holding, zero velocity.
    Idle = 0,
    /// Tracking the trajectory.
    Running = 1,
    /// Ramping the commands down.
    Stopping = 2,
    /// Stopped after a fault; needs a reset.
    Faulted = 3,
    /// Trajectory finished (or stopped on request); zero velocity.
    Done = 4,
}

impl RunState {
    pub fn name(self) -> &'static str {
        match self {
            RunState::Idle => "idle",
            RunState::Running => "running",
            RunState::Stopping => "stopping",
            RunState::Faulted => "faulted",
            RunState::Done => "done",
        }
    }
    pub fn from_u8(v: u8) -> RunState {
        match v {
            1 => RunState::Running,
            2 => RunState::Stopping,
            3 => RunState::Faulted,
            4 => RunState::Done,
            _ => RunState::Idle,
        }
    }
}

/// Why the daemon stopped (or is stopping).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum StopReason {
    None = 0,
    /// SIGINT / SIGTERM.
    Signal = 1,
    /// `stop` on the control socket.
    Command = 2,
    /// More consecutive bad cycles than `safety.max_bad_cycles`.
    BadCycles = 3,
    /// More deadline misses than `safety.max_deadline_misses`.
    DeadlineMisses = 4,
    /// `--cycles` / `--duration` reached.
    Limit = 5,
    /// The plant/backend failed.
    Backend = 6,
    /// The trajectory ended.
    TrajectoryEnd = 7,
}

impl StopReason {
    pub fn name(self) -> &'static str {
        match self {
            StopReason::None => "none",
            StopReason::Signal => "signal",
            StopReason::Command => "stop command",
            StopReason::BadCycles => "consecutive bad cycles over budget",
            StopReason::DeadlineMisses => "deadline misses over budget",
            StopReason::Limit => "cycle/duration limit",
            StopReason::Backend => "backend/plant error",
            StopReason::TrajectoryEnd => "trajectory end",
        }
    }
    pub fn from_u8(v: u8) -> StopReason {
        match v {
            1 => StopReason::Signal,
            2 => StopReason::Command,
            3 => StopReason::BadCycles,
            4 => StopReason::DeadlineMisses,
            5 => StopReason::Limit,
            6 => StopReason::Backend,
            7 => StopReason::TrajectoryEnd,
            _ => StopReason::None,
        }
    }
    /// Whether this stop ends in `Faulted` (else `Done`/`Idle`).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            StopReason::BadCycles | StopReason::DeadlineMisses | StopReason::Backend
        )
    }
}
