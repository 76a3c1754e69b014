//! The real-time device runtime: one [`DeviceRuntime`] per device, ticked by the loop host.
//!
//! State machine (events for every change):
//!
//! ```text
//!  Idle --Start--> Running --Pause--> Paused --Resume--> Running
//!  Running/Paused --Stop--> Stopping --(ramp done)--> Idle          ExerciseEnded Stopped
//!  Running --(last cycle done)--> Idle                                ExerciseEnded Completed
//!  any --Estop--> Estop (latched, limp in the same tick)              ExerciseEnded Aborted
//!  any enabled --limit/velocity/force/deadman--> Stopping (protective stop, category 2:
//!        decelerate, then hold with power on) --LowerToRest--> Stopping (lowering) --> Idle
//!                                                  --Release--> Fault (drives off, brakes)
//!                                                  --Resume (deadman only)--> Running
//!  any --non-finite sensors, encoder jump, bus, clock--> Fault (category 0: drives off)
//!  Estop/Fault --Reset (at rest)--> Idle (homing back to the home pose)
//! ```

mod device_runtime;
pub mod estimator;
pub mod motion;
pub mod supervisor;

pub use device_runtime::{
    DEADMAN_TIMEOUT_S, DeviceRuntime, GAIN_BLEND_S, HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S,
    LATE_TICK_PERIODS, LOWER_TO_REST_SPEED_M_PER_S, LOWER_TO_REST_SPEED_RAD_PER_S,
    MAX_UNACKED_WRITES, OVERRUN_STREAK_TICKS, PAUSE_RAMP_S, PROTECTIVE_CATCH_S, PROTECTIVE_REST_S,
    PROTECTIVE_TIMEOUT_S, STALE_FRAME_TICKS, STALE_SENSOR_TICKS, START_TOLERANCE_M,
    START_TOLERANCE_RAD, STOP_DECEL_S, STOP_MAX_S, STOP_RETURN_MAX_S,
};

use crate::exercise::ExercisePlan;

/// Size of the per-DoF arrays of a [`Sample`].
pub const MAX_DOFS: usize = 16;
/// Size of the force array of a [`Sample`].
pub const MAX_FORCES: usize = 12;

/// Device state as the contract names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceState {
    /// Holding home, ready for an exercise.
    Idle,
    /// An exercise is running.
    Running,
    /// An exercise is paused (held at its reference).
    Paused,
    /// Controlled stop in progress (exercise stop or protective stop).
    Stopping,
    /// Emergency stop latched; drives disabled.
    Estop,
    /// Fault latched; drives disabled.
    Fault,
}

impl DeviceState {
    /// Contract name.
    pub fn as_str(&self) -> &'static str {
        match self {
            DeviceState::Idle => "idle",
            DeviceState::Running => "running",
            DeviceState::Paused => "paused",
            DeviceState::Stopping => "stopping",
            DeviceState::Estop => "estop",
            DeviceState::Fault => "fault",
        }
    }
}

/// Finer-grained phase of what the reference is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// No exercise (idle hold or homing, or drives disabled).
    Idle,
    /// First cycle: amplitude rising.
    RampIn,
    /// Full amplitude.
    Steady,
    /// Last cycle: amplitude falling.
    RampOut,
    /// Paused (or slowing down into the pause).
    Paused,
    /// Exercise stop: slowing down, then returning home.
    Stopping,
    /// Protective stop: holding still before going limp.
    Holding,
    /// Idle, moving back to the home pose (after a reset); exercises start once home.
    Homing,
    /// After a protective stop, on the therapist's "lower to rest": moving slowly to the
    /// rest pose (the home pose the exercise started from) with power on.
    Lowering,
}

impl Phase {
    /// snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Phase::Idle => "idle",
            Phase::RampIn => "ramp_in",
            Phase::Steady => "steady",
            Phase::RampOut => "ramp_out",
            Phase::Paused => "paused",
            Phase::Stopping => "stopping",
            Phase::Holding => "holding",
            Phase::Homing => "homing",
            Phase::Lowering => "lowering",
        }
    }
}

/// One control-loop sample.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Device time (the `now_s` passed to tick), s.
    pub t_s: f64,
    /// Time since the exercise started, s (wall time on the device clock, pauses included;
    /// 0 without an exercise).
    pub exercise_t_s: f64,
    /// Token of the running exercise, 0 = none.
    pub exercise_token: u64,
    /// Device state after this tick.
    pub state: DeviceState,
    /// Phase after this tick.
    pub phase: Phase,
    /// Completed cycles of the exercise.
    pub rep: u32,
    /// Reference per DoF; NaN where the DoF has no reference (and beyond the DoF count).
    pub reference: [f64; MAX_DOFS],
    /// Measured position per DoF (index = `DeviceDescription::dofs`; NaN beyond the count).
    pub position: [f64; MAX_DOFS],
    /// Force/torque per channel (index = `DeviceDescription::force_channels`; NaN beyond).
    pub force: [f64; MAX_FORCES],
    /// Generalized force the controller commanded on each DoF this tick, before the
    /// actuators (N on `_m` DoFs, N·m on `_rad` DoFs; the 3RRP's task wrench on `gh_x_m`,
    /// `gh_z_m`, `flexion_rad`): the torque the device applies to the limb where no
    /// force sensor measures it. 0 where the drives are off or the DoF is not driven.
    pub effort: [f64; MAX_DOFS],
    /// Support level of the running exercise, 0 (none) .. 1 (full prescribed impedance):
    /// 1 in passive mode, adapted between repetitions in active-assisted mode, 0 in
    /// active and resistive mode; NaN without an exercise.
    pub assistance: f64,
}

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
    /// (at most [`LOWER_TO_REST_SPEED_RAD_PER_S`] and [`LOWER_TO_REST_SPEED_M_PER_S`]), then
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
    /// running exercise ([`DEADMAN_TIMEOUT_S`]); ignored without an exercise.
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

/// Stop categories of IEC 60204-1 §9.2.2, as the runtime applies them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StopCategory {
    /// Category 0: power to the drives removed at once (E-STOP; faults that make holding with
    /// power unsafe: lost or implausible position data, a dead drive, the clock). Shorted
    /// windings and the holding brakes keep the limb from falling.
    Uncontrolled,
    /// Category 2: a controlled stop, power left on: the limb is decelerated and then held,
    /// its weight compensated, until the therapist lowers it to rest, releases it or (after a
    /// deadman stop) resumes.
    Controlled,
}

impl StopCategory {
    /// The category's number in IEC 60204-1 (0 or 2).
    pub fn number(&self) -> u8 {
        match self {
            StopCategory::Uncontrolled => 0,
            StopCategory::Controlled => 2,
        }
    }
}

/// A protective stop in progress (category 2), as [`DeviceRuntime::protective_stop`] reports it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProtectiveStopStatus {
    /// What caused it.
    pub kind: SafetyKind,
    /// Always [`StopCategory::Controlled`] (category-0 reactions leave no stop in progress).
    pub category: StopCategory,
    /// Device time of the stop, s.
    pub since_s: f64,
    /// The limb has come to rest and is held (false while decelerating).
    pub held: bool,
    /// `Resume` continues the exercise (a deadman stop: nothing was wrong with the limb).
    pub resumable: bool,
}

/// What a safety check measured against which limit (for the therapist's message: the
/// server names the joint anatomically and shows the units of the screen).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measured {
    /// What was measured.
    pub quantity: Quantity,
    /// The measured value, SI (rad, m, rad/s, m/s, N, N·m, s, ticks).
    pub value: f64,
    /// The limit it broke, same unit.
    pub limit: f64,
}

/// The quantity of a [`Measured`]; DoF and channel indices as in the device description.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Quantity {
    /// Position of a DoF (rad or m) against the edge of its range it passed.
    Position(u8),
    /// Speed of a DoF (rad/s or m/s).
    Speed(u8),
    /// Speed of the GH centre in its plane, m/s.
    GhSpeed,
    /// Lag of a DoF behind a homing or lowering move (rad or m).
    Tracking(u8),
    /// One tick's change of an encoder reading (rad or m).
    EncoderStep(u8),
    /// Magnitude of the interaction force at the shoulder sensor, N.
    InteractionForce,
    /// Interaction torque at the shoulder sensor, N·m.
    InteractionTorque,
    /// A force/torque channel's reading against its full scale (N or N·m).
    ForceChannel(u8),
    /// Time since the operator's last heartbeat, s.
    HeartbeatGap,
    /// Late control ticks in a row.
    LateTicks,
}

/// Kinds of safety event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SafetyKind {
    /// A DoF left its range.
    PositionLimit,
    /// A DoF moved too fast.
    VelocityLimit,
    /// A commanded torque was clipped at the continuous limit.
    TorqueLimit,
    /// The interaction force/torque exceeded its limit.
    ForceLimit,
    /// Sensor data were missing or not finite.
    SensorFault,
    /// Emergency stop.
    Estop,
    /// A protective stop ended (device limp, Fault latched).
    ProtectiveStop,
    /// The control loop ran late for a streak of ticks.
    LoopOverrun,
    /// The operator's client stopped sending heartbeats during an exercise.
    Deadman,
    /// A drive stopped acknowledging commands.
    ActuatorFault,
    /// The host could not record the exercise (e.g. the disk is full): what the therapist
    /// will need afterwards is being lost, so the exercise ends in a protective stop.
    RecordingFailed,
}

impl SafetyKind {
    /// snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            SafetyKind::PositionLimit => "position_limit",
            SafetyKind::VelocityLimit => "velocity_limit",
            SafetyKind::TorqueLimit => "torque_limit",
            SafetyKind::ForceLimit => "force_limit",
            SafetyKind::SensorFault => "sensor_fault",
            SafetyKind::Estop => "estop",
            SafetyKind::ProtectiveStop => "protective_stop",
            SafetyKind::LoopOverrun => "loop_overrun",
            SafetyKind::Deadman => "deadman",
            SafetyKind::ActuatorFault => "actuator_fault",
            SafetyKind::RecordingFailed => "recording_failed",
        }
    }
}

/// How an exercise ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExerciseOutcome {
    /// All repetitions / the whole duration done.
    Completed,
    /// Stopped on request.
    Stopped,
    /// Ended by an e-stop, a protective stop or a fault.
    Aborted,
}

impl ExerciseOutcome {
    /// snake_case name.
    pub fn as_str(&self) -> &'static str {
        match self {
            ExerciseOutcome::Completed => "completed",
            ExerciseOutcome::Stopped => "stopped",
            ExerciseOutcome::Aborted => "aborted",
        }
    }
}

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
