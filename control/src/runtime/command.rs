//! What the loop host asks of a [`DeviceRuntime`](super::DeviceRuntime), and why it may refuse.

use crate::exercise::ExercisePlan;
use crate::safety::SafetyKind;
use crate::sample::DeviceState;

/// Commands from the loop host (`Copy`: they cross a lock-free queue).
// `Start` carries the whole plan by value on purpose: boxing it would free memory inside the
// tick when the command is consumed.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
pub enum Command {
    /// Start `plan`; `token` identifies the exercise in samples and events (non-zero).
    Start {
        /// Caller-chosen identifier (0 is reserved for "no exercise").
        token: u64,
        /// Validated plan for this device.
        plan: ExercisePlan,
    },
    /// Slow the exercise to a halt and hold.
    Pause,
    /// Continue a paused exercise, or one held by a resumable protective stop (the deadman:
    /// the limb rejoins the exercise's path, then the exercise clock speeds up again).
    Resume,
    /// Controlled stop and return home.
    Stop,
    /// Emergency stop: drives off at once, latched.
    Estop,
    /// Leave Estop/Fault (device must be at rest).
    Reset,
    /// After a protective stop (the limb held with power on): move slowly to the rest pose
    /// (at most [`LOWER_TO_REST_SPEED_RAD_PER_S`](super::LOWER_TO_REST_SPEED_RAD_PER_S) and [`LOWER_TO_REST_SPEED_M_PER_S`](super::LOWER_TO_REST_SPEED_M_PER_S)), then
    /// idle there.
    LowerToRest,
    /// After a protective stop: drives off (the brakes hold the limb; a reset is needed).
    Release,
    /// The host found a fault the loop cannot see (`kind`, `detail`): a running exercise
    /// ends in a protective stop (category 2); without one it changes nothing.
    HostFault {
        /// What the host found (e.g. [`SafetyKind::RecordingFailed`]).
        kind: SafetyKind,
        /// Why, for the therapist.
        detail: &'static str,
    },
    /// The operator's client is alive: arms (first beat) and refreshes the deadman of the
    /// running exercise ([`DEADMAN_TIMEOUT_S`](super::DEADMAN_TIMEOUT_S)); ignored without an exercise.
    Heartbeat,
}

/// Why a command was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CommandError {
    /// An exercise is already running (or pausing/stopping).
    #[error("the device is busy with an exercise")]
    Busy,
    /// The command does not apply in this state.
    #[error("the command is not allowed while the device is {}", state.as_str())]
    WrongState {
        /// State at the time of the command.
        state: DeviceState,
    },
    /// The command would not be safe now.
    #[error("not safe: {reason}")]
    NotSafe {
        /// Human-readable reason.
        reason: &'static str,
    },
}
