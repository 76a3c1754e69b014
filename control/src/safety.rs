//! Safety vocabulary shared by the supervisor, the runtime, the metrics and the host: kinds of
//! safety event, stop categories, and what a check measured (a DoF or channel *index* and SI
//! values — the host names the joint and formats the units, off the loop). Imports only the
//! ground floor.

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

/// A protective stop in progress (category 2), as [`DeviceRuntime::protective_stop`](crate::runtime::DeviceRuntime::protective_stop) reports it.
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
