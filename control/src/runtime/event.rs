//! What a [`DeviceRuntime`](super::DeviceRuntime) tells its host (through the tick's callback).

use super::CommandError;
use crate::safety::{Measured, ProtectiveStopStatus, SafetyKind};
use crate::sample::{DeviceState, ExerciseOutcome};

/// Something the host should know about (forwarded to clients).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The device state changed.
    StateChanged {
        /// New state.
        state: DeviceState,
    },
    /// A safety event.
    Safety {
        /// What happened.
        kind: SafetyKind,
        /// Human-readable detail.
        detail: &'static str,
        /// The value that broke the limit, where a check measured one.
        measured: Option<Measured>,
    },
    /// An exercise ended.
    ExerciseEnded {
        /// Its token.
        token: u64,
        /// How.
        outcome: ExerciseOutcome,
    },
    /// A protective stop (category 2) began, came to hold, stopped being resumable, or
    /// ended (`None`: lowered, released, resumed or overtaken by a category-0 stop).
    ProtectiveStopChanged {
        /// The stop now in progress.
        stop: Option<ProtectiveStopStatus>,
    },
    /// A command was applied or refused.
    CommandDone {
        /// The host's request id.
        request_id: u64,
        /// Outcome.
        result: Result<(), CommandError>,
    },
}
