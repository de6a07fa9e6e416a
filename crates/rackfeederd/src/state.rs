//! The daemon's run states and stop reasons (shared by the engine, the
//! loop, the control socket and the telemetry).

/// A `#[repr(u8)]` enum whose variants each carry their code and name once;
/// `name()` and `from_u8()` (an unknown code is the first variant) follow.
macro_rules! coded_enum {
    ($(#[$m:meta])* pub enum $E:ident {
        $($(#[$vm:meta])* $V:ident = $code:literal => $name:literal,)+
    }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u8)]
        pub enum $E {
            $($(#[$vm])* $V = $code,)+
        }

        impl $E {
            /// The name in the summary, the status and the events.
            pub fn name(self) -> &'static str {
                match self {
                    $($E::$V => $name,)+
                }
            }
            /// The variant of code `v`; an unknown code is the first variant.
            pub fn from_u8(v: u8) -> $E {
                const ALL: &[$E] = &[$($E::$V),+];
                match v {
                    $($code => $E::$V,)+
                    _ => ALL[0],
                }
            }
        }
    };
}

coded_enum! {
    /// The daemon's states.
    pub enum RunState {
        /// Holding, zero velocity.
        Idle = 0 => "idle",
        /// Tracking the trajectory.
        Running = 1 => "running",
        /// Ramping the commands down.
        Stopping = 2 => "stopping",
        /// Stopped after a fault; needs a reset.
        Faulted = 3 => "faulted",
        /// Trajectory finished (or stopped on request); zero velocity.
        Done = 4 => "done",
    }
}

coded_enum! {
    /// Why the daemon stopped (or is stopping).
    pub enum StopReason {
        None = 0 => "none",
        /// SIGINT / SIGTERM.
        Signal = 1 => "signal",
        /// `stop` on the control socket.
        Command = 2 => "stop command",
        /// More consecutive bad cycles than `safety.max_bad_cycles`.
        BadCycles = 3 => "consecutive bad cycles over budget",
        /// More deadline misses than `safety.max_deadline_misses`.
        DeadlineMisses = 4 => "deadline misses over budget",
        /// `--cycles` / `--duration` reached.
        Limit = 5 => "cycle/duration limit",
        /// The plant/backend failed.
        Backend = 6 => "backend/plant error",
        /// The trajectory ended.
        TrajectoryEnd = 7 => "trajectory end",
    }
}

coded_enum! {
    /// What became of the online adaptation's last estimate (the telemetry's
    /// `adapt` column, the status's `adaptation.last`).
    pub enum AdaptState {
        /// Adaptation off, or no move's window has closed yet.
        None = 0 => "none",
        /// The estimate was valid and is the model's m_K.
        Accepted = 1 => "accepted",
        /// Unexcited or implausible: the prior stayed.
        Fallback = 2 => "fallback",
    }
}

impl AdaptState {
    /// The state of the control loop's adaptation now.
    pub fn of(ctrl: &rf_control::ControlLoop) -> AdaptState {
        match ctrl.adapter().and_then(|a| a.last_estimate()) {
            None => AdaptState::None,
            Some(e) if e.valid => AdaptState::Accepted,
            Some(_) => AdaptState::Fallback,
        }
    }
}

impl StopReason {
    /// Whether this stop ends in `Faulted` (else `Done`/`Idle`).
    pub fn is_fault(self) -> bool {
        matches!(
            self,
            StopReason::BadCycles | StopReason::DeadlineMisses | StopReason::Backend
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_read_back_and_an_unknown_code_is_the_first_variant() {
        for v in 0..=4u8 {
            assert_eq!(RunState::from_u8(v) as u8, v);
        }
        for v in 0..=7u8 {
            assert_eq!(StopReason::from_u8(v) as u8, v);
        }
        assert_eq!(RunState::from_u8(5), RunState::Idle);
        assert_eq!(StopReason::from_u8(200), StopReason::None);
        for v in 0..=2u8 {
            assert_eq!(AdaptState::from_u8(v) as u8, v);
        }
        assert_eq!(AdaptState::Fallback.name(), "fallback");
        assert_eq!(RunState::Faulted.name(), "faulted");
        assert_eq!(StopReason::Command.name(), "stop command");
        assert!(StopReason::Backend.is_fault() && !StopReason::Limit.is_fault());
    }
}
