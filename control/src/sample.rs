//! The ground floor: the types every layer shares — the per-DoF array sizes, the device's
//! state and phase, one control-loop [`Sample`] and how an exercise ended. Imports nothing of
//! this crate.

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
    /// force sensor measures it. 0 on a driven DoF while the drives are off; NaN on a DoF the
    /// device does not drive (measured-only DoFs, and the 3RRP's arm angles, whose torques
    /// are the task wrench's). Telemetry shows [`Sample::commanded_effort`].
    pub effort: [f64; MAX_DOFS],
    /// The part of `effort` the device compensation spends on modelled loads,
    /// before its cap and fade (`actuation::compensation`): the device's own dynamics (its friction, inertia, weight
    /// and springs, the elbow's backlash) and, where it carries the limb, the nominal relaxed
    /// arm (its weight, inertia and passive tissue). Same units. `effort − modelled_effort`
    /// is what the impedance adds to move the limb as prescribed: the limb's resistance
    /// beyond a relaxed healthy arm's, from which the interaction is read where no sensor
    /// measures it (its weight is not resistance). 0 without an exercise.
    pub modelled_effort: [f64; MAX_DOFS],
    /// The part of `modelled_effort` for the nominal relaxed limb the device carries: the
    /// carried share of the arm model's weight, its inertia, the nominal tissue (same units;
    /// 0 where none). An interface sensor reads the limb's load on the device, so this is
    /// what it is expected to show of a relaxed healthy arm beyond its resting load: the
    /// interaction read from a sensor is net of its change.
    pub limb_model_effort: [f64; MAX_DOFS],
    /// Support level of the running exercise, 0 (none) .. 1 (full prescribed impedance):
    /// 1 in passive mode, adapted between repetitions in active-assisted mode, 0 in
    /// active and resistive mode; NaN without an exercise.
    pub assistance: f64,
}

impl Sample {
    /// A sample of the running exercise `token` at time 0 in its first repetition, with
    /// nothing referenced, measured or sensed (NaN), no effort and no support level: what a
    /// reconstruction or a test starts from and fills in.
    pub const fn running(token: u64) -> Self {
        Self {
            t_s: 0.0,
            exercise_t_s: 0.0,
            exercise_token: token,
            state: DeviceState::Running,
            phase: Phase::RampIn,
            rep: 0,
            reference: [f64::NAN; MAX_DOFS],
            position: [f64::NAN; MAX_DOFS],
            force: [f64::NAN; MAX_FORCES],
            effort: [0.0; MAX_DOFS],
            modelled_effort: [0.0; MAX_DOFS],
            limb_model_effort: [0.0; MAX_DOFS],
            assistance: f64::NAN,
        }
    }

    /// The effort on DoF `dof` where the device drives it towards a reference: `effort[dof]`
    /// where `reference[dof]` is finite, NaN elsewhere (no reference: drives off, or a DoF
    /// the device only measures; `effort` is NaN on a DoF it does not drive). What the
    /// telemetry WebSocket sends and the stored telemetry keeps.
    pub fn commanded_effort(&self, dof: usize) -> f64 {
        match (self.reference.get(dof), self.effort.get(dof)) {
            (Some(r), Some(&e)) if r.is_finite() => e,
            _ => f64::NAN,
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
