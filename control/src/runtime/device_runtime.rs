//! [`DeviceRuntime`]: state machine, reference generation, impedance control and safety
//! supervision of one device. Nothing here allocates or blocks: every buffer is a fixed array
//! inside the runtime, events go out through the caller's callback.

use nalgebra::Vector3;

use super::estimator::VelocityEstimator;
use super::motion::{QuinticMove, RateRamp};
use super::supervisor::{Supervisor, Violation};
use super::{
    Command, CommandError, DeviceState, Event, ExerciseOutcome, MAX_DOFS, MAX_FORCES, Measured,
    Phase, Quantity, SafetyKind, Sample,
};
use crate::control_law::{self, ImpedanceGains, presets};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::exercise::envelope::cubic;
use crate::exercise::{ExercisePlan, ModeLaw};
use crate::hardware::{ActuatorCommand, Hardware, MAX_CHANNELS, SensorFrame};
use crate::kinematics::KinematicsError;
use crate::kinematics::oc5::{Oc5Model, actuated_rate_jacobian_with};
use crate::kinematics::rrp3::{self, Rrp3Geometry, Rrp3Joints, TaskPose};
use crate::patient::{SegmentParams, arm_added_inertia, arm_weight_force};

/// Pause: the exercise clock slows from full speed to a halt over this time, s.
pub const PAUSE_RAMP_S: f64 = 0.5;
/// Stop: the exercise clock slows to a halt over this time, s ...
pub const STOP_DECEL_S: f64 = 0.5;
/// ... then the reference returns home in at most this time, s.
pub const STOP_RETURN_MAX_S: f64 = 2.0;
/// Upper bound from Stop to Idle, s.
pub const STOP_MAX_S: f64 = STOP_DECEL_S + STOP_RETURN_MAX_S;
/// Gains change smoothly over this time (e.g. idle → exercise), s.
pub const GAIN_BLEND_S: f64 = 0.5;
/// Peak translational speed of homing and stop-return moves, m/s.
pub const HOMING_SPEED_M_PER_S: f64 = 0.03;
/// Peak rotational speed of homing and stop-return moves, rad/s.
pub const HOMING_SPEED_RAD_PER_S: f64 = 0.3;
/// Homing takes at least this long, s.
const HOMING_MIN_S: f64 = 0.5;
/// Homing takes at most this long, s (the farthest 3RRP pose is 0.12 m away: 7.5 s).
const HOMING_MAX_S: f64 = 10.0;
/// An interaction force sensor that repeats exactly the same reading for this many ticks is
/// stale (a live strain-gauge reading always carries noise: the AssistOn-Arm sensor's is
/// 0.1 N), ticks. Typical 20–100.
pub const STALE_SENSOR_TICKS: u32 = 50;
/// Protective stop: the exercise's full-support gains are blended in over this time, s
/// (short, so a transparent or resistive exercise is caught at once; long enough that the
/// torque does not step).
pub const PROTECTIVE_CATCH_S: f64 = 0.02;
/// Protective stop: the catch holds the GH translations with this stiffness, N/m — raised
/// to it from a softer exercise (the idle hold's 2000 N/m yields 10 mm to the patient's own
/// girdle after a shove) and lowered to it from a stiffer one (20 N/mm with the assembled
/// device's 4.8–6.5 kg rings against the velocity filter and takes 224 ms to settle instead
/// of 184 ms). Typical 5000–15 000.
pub const PROTECTIVE_STIFFNESS_N_PER_M: f64 = 10_000.0;
/// Protective stop: the hold leads the position by at most this much on a translation, m.
pub const PROTECTIVE_MAX_LEAD_M: f64 = 0.005;
/// Protective stop: the hold leads the position by at most this much on a rotation, rad.
pub const PROTECTIVE_MAX_LEAD_RAD: f64 = 0.05;
/// Protective stop: the catch holds rotations at least this stiffly, N·m/rad (a limb
/// held at 50 N·m/rad still creeps at 3–5°/s towards its loaded equilibrium for a few
/// hundred ms; typical 100–300).
pub const PROTECTIVE_STIFFNESS_NM_PER_RAD: f64 = 150.0;
/// Protective stop: once at rest this long, the limb counts as held, s.
pub const PROTECTIVE_REST_S: f64 = 0.2;
/// Protective stop: the limb counts as held after this long at the latest (a spastic limb may
/// never be quite still; the hold goes on regardless), s.
pub const PROTECTIVE_TIMEOUT_S: f64 = 1.0;
/// "Lower to rest" after a protective stop: peak rotational speed, rad/s (issue 14: ≤ 10°/s).
pub const LOWER_TO_REST_SPEED_RAD_PER_S: f64 = 0.15;
/// "Lower to rest": peak translational speed, m/s (issue 14: ≤ 10 mm/s).
pub const LOWER_TO_REST_SPEED_M_PER_S: f64 = 0.008;
/// Lowering to rest takes at most this long, s (170° of flexion at 0.15 rad/s: 37 s).
const LOWER_TO_REST_MAX_S: f64 = 40.0;
/// Start needs the controlled translations within this distance of home, m.
pub const START_TOLERANCE_M: f64 = 0.01;
/// Start needs the controlled rotations within this angle of home, rad.
pub const START_TOLERANCE_RAD: f64 = 0.1;
/// A tick counts as late when it comes more than this many nominal periods after the
/// previous one (dimensionless; 5 = the loop ran below 200 Hz for that tick).
pub const LATE_TICK_PERIODS: f64 = 5.0;
/// This many late ticks in a row during an exercise trigger a protective stop: the
/// controller can no longer guarantee its impedance (typical 5–20).
pub const OVERRUN_STREAK_TICKS: u32 = 10;
/// Time constant with which the force/torque tare follows the sensor while the device is
/// idle at home, s: slow enough that a push is not tared away, fast enough to follow a limb
/// settling into the cuffs (typical 0.5–2).
pub const FORCE_TARE_TAU_S: f64 = 1.0;
/// Ticks in a row with the same sensor frame counter that make a sensor fault (one late
/// frame is tolerated).
pub const STALE_FRAME_TICKS: u32 = 2;
/// Commands the drives may be behind before the actuator counts as not responding: the read
/// of a tick reports every write up to the previous tick, so a healthy bus is never behind.
pub const MAX_UNACKED_WRITES: u64 = 1;
/// Deadman: once the operator's client has sent a [`Command::Heartbeat`] during an exercise,
/// a gap longer than this ends the exercise in a protective stop, s (issue 8: 500 ms; the
/// dashboard beats every 200 ms, so two lost beats are tolerated).
pub const DEADMAN_TIMEOUT_S: f64 = 0.5;

static ASSISTON_CONTROLLED: [usize; 6] = [
    assiston::ABDUCTION,
    assiston::GH_X,
    assiston::GH_Z,
    assiston::FLEXION,
    assiston::IE_ROTATION,
    assiston::ELBOW,
];
static ASSISTON_JOINT_HELD: [usize; 3] =
    [assiston::ABDUCTION, assiston::IE_ROTATION, assiston::ELBOW];
static OC5_CONTROLLED: [usize; 5] = [0, 1, 2, 3, 4];

/// What the reference does.
#[derive(Debug, Clone, Copy)]
enum Motion {
    /// No reference, drives off.
    Limp,
    /// Hold these positions.
    Hold([f64; MAX_DOFS]),
    /// Point-to-point move (homing, return after a stop).
    Move(QuinticMove),
    /// The active exercise generates the reference.
    Exercise,
}

#[derive(Debug, Clone, Copy)]
struct ActiveExercise {
    token: u64,
    plan: ExercisePlan,
    /// Device time of the first tick of the exercise.
    started_s: Option<f64>,
    /// Exercise clock, s.
    tau_s: f64,
    /// Exercise-clock rate (1 running, 0 paused).
    rate: RateRamp,
    /// Stop requested.
    stopping: bool,
    rep: u32,
    phase: Phase,
    /// Support level of the mode law (1 passive, adapted for assist-as-needed).
    level: f64,
    /// Σ (normalised tracking error)² on the primary DoFs over the current repetition.
    error_sq_sum: f64,
    /// Samples in `error_sq_sum`.
    error_count: u32,
}

impl ActiveExercise {
    /// The exercise's gains at its current support level.
    fn gains(&self, description: &DeviceDescription) -> ImpedanceGains {
        presets::with_mode(
            &self.plan.full_support_gains(description),
            description,
            self.plan.primary_dofs(),
            &self.plan.control().law,
            self.level,
        )
    }
}

#[derive(Debug, Clone, Copy)]
struct GainBlend {
    from: ImpedanceGains,
    to: ImpedanceGains,
    t0_s: f64,
    /// Length of the blend, s.
    duration_s: f64,
}

impl GainBlend {
    fn current(&self, now_s: f64) -> ImpedanceGains {
        let mut g = ImpedanceGains::lerp(
            &self.from,
            &self.to,
            cubic((now_s - self.t0_s) / self.duration_s),
        );
        // Gravity feed-forward is compensation, not impedance: applying it at once keeps the
        // end effector from sagging while the stiffness fades in (it only cancels the weight).
        g.task.gravity_feedforward_n = self.to.task.gravity_feedforward_n;
        g
    }

    fn retarget(&mut self, now_s: f64, to: ImpedanceGains) {
        self.retarget_over(now_s, to, GAIN_BLEND_S);
    }

    fn retarget_over(&mut self, now_s: f64, to: ImpedanceGains, duration_s: f64) {
        self.from = self.current(now_s);
        self.to = to;
        self.t0_s = now_s;
        self.duration_s = duration_s;
    }

    fn set_zero(&mut self) {
        self.from = ImpedanceGains::ZERO;
        self.to = ImpedanceGains::ZERO;
    }
}

#[derive(Debug, Clone, Copy)]
struct ProtectiveStop {
    kind: SafetyKind,
    since_s: f64,
    rest_since_s: Option<f64>,
    /// `√(k/m)` of the catch per controlled DoF, rad/s (0: no lead).
    omega: [f64; MAX_DOFS],
    /// Decelerated: the limb is held.
    held: bool,
    /// The exercise is kept (a deadman stop) and may resume.
    resumable: bool,
}

/// The control loop of one device. See the [module docs](super) for the state machine.
pub struct DeviceRuntime<H: Hardware> {
    description: DeviceDescription,
    hardware: H,
    supervisor: Supervisor,
    rrp3: Option<Rrp3Geometry>,
    /// The 5-DoF mechanism (its motor map `J_a`), on that device.
    oc5_model: Option<Oc5Model>,
    controlled: &'static [usize],
    joint_held: &'static [usize],
    home: [f64; MAX_DOFS],
    /// Continuous torque limit per hardware channel, N·m (0 = no motor).
    torque_limit_nm: [f64; MAX_CHANNELS],
    idle_gains: ImpedanceGains,
    /// Nominal arm (000 Table 4.3) for gravity compensation.
    nominal_arm: SegmentParams,

    state: DeviceState,
    motion: Motion,
    homing: bool,
    needs_homing: bool,
    exercise: Option<ActiveExercise>,
    protective: Option<ProtectiveStop>,
    /// After a protective stop: what the drives applied on each joint-held DoF beyond the
    /// nominal arm's weight in the tick of the stop (N·m), kept as feed-forward so the hold
    /// takes over the limb's load without a step (bumpless), while the arm model follows
    /// the pose.
    hold_bias_nm: [f64; MAX_DOFS],
    /// The protective stop last reported by [`Event::ProtectiveStopChanged`].
    reported_stop: Option<super::ProtectiveStopStatus>,
    /// Moving to the rest pose after a protective stop ("lower to rest").
    lowering: bool,
    /// Moving from a protective hold back onto the exercise's path (resume after a deadman
    /// stop): the exercise clock restarts once there.
    rejoining: bool,
    gains: GainBlend,
    torque_saturated: bool,
    /// (token, rep, started_s) of an exercise that ended in the current tick: its last sample
    /// still carries the token and the final repetition count.
    ended_this_tick: Option<(u64, u32, f64)>,

    frame: SensorFrame,
    out: ActuatorCommand,
    estimator: VelocityEstimator,
    sensors_ok: bool,
    ticked: bool,
    last_now_s: f64,
    /// Consecutive late ticks (see [`LATE_TICK_PERIODS`]).
    late_streak: u32,
    /// Time of the operator's last heartbeat during this exercise; `None` = deadman not armed.
    deadman_beat_s: Option<f64>,
    /// The last sensor frame counter seen, and how many ticks in a row it did not advance.
    last_sequence: Option<u64>,
    stale_frames: u32,
    /// Actuator commands written to the hardware so far.
    writes_sent: u64,
    /// Consecutive ticks with the same interaction force reading.
    stale_ticks: u32,
    last_interaction: [f64; 2],
    position: [f64; MAX_DOFS],
    velocity: [f64; MAX_DOFS],
    force: [f64; MAX_FORCES],
    /// The interaction channels' reading with the limb at rest (its weight in the cuffs),
    /// followed while idle and frozen during an exercise; supervision acts on the change.
    force_tare: [f64; MAX_FORCES],
    rrp_s_m: [f64; 3],
    /// `theta` (its bits) of the last forward kinematics and the prong angles' `(sin, cos)`
    /// there: the controller's Jacobian at the same pose reuses them instead of three more
    /// `sin_cos` per tick (bit-identical).
    rrp_prongs: Option<(u64, rrp3::ProngSinCos)>,
    /// `description.is_derived(i)` per DoF, worked out once (it searches a list; `measure`
    /// asks for every DoF every tick).
    derived: [bool; MAX_DOFS],
    reference: [f64; MAX_DOFS],
    reference_velocity: [f64; MAX_DOFS],
    /// What the impedance pulls towards: the reference, except on the primary DoFs of a
    /// resistive exercise (its start posture).
    command_reference: [f64; MAX_DOFS],
    command_velocity: [f64; MAX_DOFS],
    /// Generalized force commanded this tick (see [`Sample::effort`]).
    effort: [f64; MAX_DOFS],
}

impl<H: Hardware> core::fmt::Debug for DeviceRuntime<H> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("DeviceRuntime")
            .field("model", &self.description.model)
            .field("state", &self.state)
            .field("motion", &self.motion)
            .field("exercise", &self.exercise)
            .field("last_now_s", &self.last_now_s)
            .finish_non_exhaustive()
    }
}

impl<H: Hardware> DeviceRuntime<H> {
    /// A runtime in `Idle`; on its first tick it holds (or homes to) the home pose.
    pub fn new(description: DeviceDescription, hardware: H) -> Self {
        let supervisor = Supervisor::new(&description);
        let mut angular = [false; MAX_DOFS];
        for (i, a) in angular.iter_mut().enumerate().take(description.dofs.len()) {
            *a = supervisor.is_angle(i);
        }
        let mut home = [f64::NAN; MAX_DOFS];
        home[..description.home.len()].copy_from_slice(description.home);
        let mut derived = [false; MAX_DOFS];
        for (i, d) in derived.iter_mut().enumerate().take(description.dofs.len()) {
            *d = description.is_derived(i);
        }
        let mut torque_limit_nm = [0.0; MAX_CHANNELS];
        for a in description.limits.actuators {
            torque_limit_nm[a.dof_index] = a.continuous_torque_nm;
        }
        let (controlled, joint_held): (&'static [usize], &'static [usize]) = match description.model
        {
            DeviceModel::AssistOnArm => (&ASSISTON_CONTROLLED, &ASSISTON_JOINT_HELD),
            DeviceModel::Overconstrained5Dof => (&OC5_CONTROLLED, &OC5_CONTROLLED),
        };
        let idle_gains = presets::idle(&description);
        Self {
            estimator: VelocityEstimator::new(description.dofs.len(), angular),
            rrp3: description.geometry.rrp3,
            oc5_model: description
                .geometry
                .oc5
                .and_then(|g| Oc5Model::new(&g).ok()),
            supervisor,
            controlled,
            joint_held,
            home,
            torque_limit_nm,
            idle_gains,
            nominal_arm: SegmentParams::default(),
            description,
            hardware,
            state: DeviceState::Idle,
            motion: Motion::Limp,
            homing: false,
            needs_homing: true,
            exercise: None,
            protective: None,
            hold_bias_nm: [0.0; MAX_DOFS],
            reported_stop: None,
            lowering: false,
            rejoining: false,
            gains: GainBlend {
                from: ImpedanceGains::ZERO,
                to: ImpedanceGains::ZERO,
                t0_s: 0.0,
                duration_s: GAIN_BLEND_S,
            },
            torque_saturated: false,
            ended_this_tick: None,
            frame: SensorFrame::default(),
            out: ActuatorCommand::DISABLED,
            sensors_ok: false,
            ticked: false,
            last_now_s: 0.0,
            late_streak: 0,
            deadman_beat_s: None,
            last_sequence: None,
            stale_frames: 0,
            writes_sent: 0,
            stale_ticks: 0,
            last_interaction: [f64::NAN; 2],
            position: [f64::NAN; MAX_DOFS],
            velocity: [0.0; MAX_DOFS],
            force: [f64::NAN; MAX_FORCES],
            force_tare: [f64::NAN; MAX_FORCES],
            rrp_s_m: [0.0; 3],
            rrp_prongs: None,
            derived,
            reference: [f64::NAN; MAX_DOFS],
            reference_velocity: [0.0; MAX_DOFS],
            command_reference: [f64::NAN; MAX_DOFS],
            command_velocity: [0.0; MAX_DOFS],
            effort: [0.0; MAX_DOFS],
        }
    }

    /// The device description.
    pub fn description(&self) -> &DeviceDescription {
        &self.description
    }

    /// Current state.
    pub fn state(&self) -> DeviceState {
        self.state
    }

    /// The hardware backend (e.g. to inspect a simulator in tests).
    pub fn hardware(&self) -> &H {
        &self.hardware
    }

    /// Mutable access to the hardware backend.
    pub fn hardware_mut(&mut self) -> &mut H {
        &mut self.hardware
    }

    /// Estimated velocity of every DoF after the last tick (SI per second).
    pub fn velocity(&self) -> &[f64; MAX_DOFS] {
        &self.velocity
    }

    /// The protective stop in progress (category 2: decelerating or holding), if any.
    pub fn protective_stop(&self) -> Option<super::ProtectiveStopStatus> {
        self.protective.map(|p| super::ProtectiveStopStatus {
            kind: p.kind,
            category: super::StopCategory::Controlled,
            since_s: p.since_s,
            held: p.held,
            resumable: p.resumable,
        })
    }

    /// Whether the last tick found the device at rest (every DoF below the rest speeds).
    pub fn at_rest(&self) -> bool {
        self.sensors_ok && self.supervisor.at_rest(&self.velocity)
    }

    fn set_state(&mut self, state: DeviceState, events: &mut dyn FnMut(Event)) {
        if self.state != state {
            self.state = state;
            events(Event::StateChanged { state });
        }
        self.report_stop(events);
    }

    /// Reports the protective stop if it changed since the last report.
    fn report_stop(&mut self, events: &mut dyn FnMut(Event)) {
        let stop = self.protective_stop();
        if stop != self.reported_stop {
            self.reported_stop = stop;
            events(Event::ProtectiveStopChanged { stop });
        }
    }

    fn end_exercise(&mut self, outcome: ExerciseOutcome, events: &mut dyn FnMut(Event)) {
        self.deadman_beat_s = None;
        if let Some(ex) = self.exercise.take() {
            self.ended_this_tick =
                Some((ex.token, ex.rep, ex.started_s.unwrap_or(self.last_now_s)));
            events(Event::ExerciseEnded {
                token: ex.token,
                outcome,
            });
        }
    }

    /// Applies a command at once (between ticks); the result is also reported as
    /// [`Event::CommandDone`].
    pub fn command(&mut self, request_id: u64, command: Command, events: &mut dyn FnMut(Event)) {
        let result = self.apply(command, events);
        self.report_stop(events);
        events(Event::CommandDone { request_id, result });
    }

    fn apply(
        &mut self,
        command: Command,
        events: &mut dyn FnMut(Event),
    ) -> Result<(), CommandError> {
        let now_s = self.last_now_s;
        match command {
            Command::Start { token, plan } => {
                match self.state {
                    DeviceState::Idle => {}
                    DeviceState::Running | DeviceState::Paused => return Err(CommandError::Busy),
                    DeviceState::Stopping if self.exercise.is_some() => {
                        return Err(CommandError::Busy);
                    }
                    state => return Err(CommandError::WrongState { state }),
                }
                if token == 0 {
                    return Err(CommandError::NotSafe {
                        reason: "exercise token 0 is reserved for \"no exercise\"",
                    });
                }
                if plan.model() != self.description.model {
                    return Err(CommandError::NotSafe {
                        reason: "the plan was validated for a different device model",
                    });
                }
                if self.homing {
                    return Err(CommandError::NotSafe {
                        reason: "the device is still returning to its home pose",
                    });
                }
                if self.ticked && !self.near_home() {
                    return Err(CommandError::NotSafe {
                        reason: "the device is not at its home pose",
                    });
                }
                self.exercise = Some(ActiveExercise {
                    token,
                    plan,
                    started_s: None,
                    tau_s: 0.0,
                    rate: RateRamp::constant(1.0),
                    stopping: false,
                    rep: 0,
                    phase: Phase::RampIn,
                    level: plan.control().initial_level(),
                    error_sq_sum: 0.0,
                    error_count: 0,
                });
                self.motion = Motion::Exercise;
                self.deadman_beat_s = None;
                self.set_state(DeviceState::Running, events);
                Ok(())
            }
            Command::Heartbeat => {
                if self.exercise.is_some() && self.protective.is_none() {
                    self.deadman_beat_s = Some(now_s);
                }
                Ok(())
            }
            Command::Pause => match self.state {
                DeviceState::Running => {
                    if let Some(ex) = self.exercise.as_mut() {
                        ex.rate = ex.rate.retarget(now_s, 0.0, PAUSE_RAMP_S);
                    }
                    self.set_state(DeviceState::Paused, events);
                    Ok(())
                }
                DeviceState::Paused => Ok(()),
                state => Err(CommandError::WrongState { state }),
            },
            Command::Resume => match self.state {
                DeviceState::Stopping if self.protective.is_some_and(|p| p.resumable) => {
                    self.resume_after_stop(now_s, events)
                }
                DeviceState::Paused => {
                    if let Some(ex) = self.exercise.as_mut() {
                        ex.rate = ex.rate.retarget(now_s, 1.0, PAUSE_RAMP_S);
                    }
                    self.set_state(DeviceState::Running, events);
                    Ok(())
                }
                DeviceState::Running => Ok(()),
                state => Err(CommandError::WrongState { state }),
            },
            Command::Stop => match self.state {
                DeviceState::Running | DeviceState::Paused => {
                    if let Some(ex) = self.exercise.as_mut() {
                        ex.stopping = true;
                        ex.rate = ex.rate.retarget(now_s, 0.0, STOP_DECEL_S);
                    }
                    self.set_state(DeviceState::Stopping, events);
                    Ok(())
                }
                DeviceState::Stopping if self.protective.is_some_and(|p| p.resumable) => {
                    // Held after a deadman stop: the therapist ends the exercise instead of
                    // resuming it; the hold goes on until lowered or released.
                    if let Some(p) = self.protective.as_mut() {
                        p.resumable = false;
                    }
                    self.end_exercise(ExerciseOutcome::Stopped, events);
                    Ok(())
                }
                DeviceState::Stopping if self.exercise.is_some() => Ok(()),
                state => Err(CommandError::WrongState { state }),
            },
            Command::Estop => {
                if self.state == DeviceState::Estop {
                    // Latched already; the drives off once more all the same.
                    self.out = ActuatorCommand::DISABLED;
                    self.hardware.write(now_s, &self.out);
                    self.writes_sent += 1;
                } else {
                    self.drives_off_now(
                        now_s,
                        DeviceState::Estop,
                        SafetyKind::Estop,
                        "emergency stop: drives disabled",
                        events,
                    );
                }
                Ok(())
            }
            Command::LowerToRest => {
                let Some(p) = self.protective else {
                    return Err(self.no_protective_stop());
                };
                if !p.held {
                    return Err(CommandError::NotSafe {
                        reason: "the limb is still being caught; lower it once it is held",
                    });
                }
                self.begin_lowering(now_s, events);
                Ok(())
            }
            Command::Release => {
                if self.protective.is_none() && !self.lowering {
                    return Err(self.no_protective_stop());
                }
                self.drives_off_now(
                    now_s,
                    DeviceState::Fault,
                    SafetyKind::ProtectiveStop,
                    "released by the therapist: drives off, the brakes hold the arm; reset when safe",
                    events,
                );
                Ok(())
            }
            Command::HostFault { kind, detail } => {
                if self.exercise.is_some() && self.protective.is_none() && !self.lowering {
                    self.begin_protective_stop(now_s, Violation::unmeasured(kind, detail), events);
                }
                Ok(())
            }
            Command::Reset => match self.state {
                DeviceState::Estop | DeviceState::Fault => {
                    if !self.sensors_ok {
                        return Err(CommandError::NotSafe {
                            reason: "sensor data are not valid",
                        });
                    }
                    if !self.supervisor.at_rest(&self.velocity) {
                        return Err(CommandError::NotSafe {
                            reason: "the device is still moving; wait until it is at rest",
                        });
                    }
                    self.needs_homing = true;
                    self.set_state(DeviceState::Idle, events);
                    Ok(())
                }
                state => Err(CommandError::WrongState { state }),
            },
        }
    }

    /// The nominal arm's weight as generalized forces at the current pose (index = DoF).
    fn arm_weight(&self) -> [f64; MAX_DOFS] {
        let mut weight = [0.0; MAX_DOFS];
        arm_weight_force(
            self.description.model,
            &self.nominal_arm,
            &self.position,
            &mut weight,
        );
        weight
    }

    /// Category 0 on a command (E-STOP, release): drives off right now, before the next tick
    /// (which keeps them off), latched in `state`, the exercise aborted.
    fn drives_off_now(
        &mut self,
        now_s: f64,
        state: DeviceState,
        kind: SafetyKind,
        detail: &'static str,
        events: &mut dyn FnMut(Event),
    ) {
        self.go_limp();
        self.hardware.write(now_s, &self.out);
        self.writes_sent += 1;
        self.set_state(state, events);
        events(Event::Safety {
            kind,
            detail,
            measured: None,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
    }

    /// Why a command for a protective stop does not apply now.
    fn no_protective_stop(&self) -> CommandError {
        if self.state == DeviceState::Stopping {
            CommandError::NotSafe {
                reason: "no protective stop is holding the limb",
            }
        } else {
            CommandError::WrongState { state: self.state }
        }
    }

    /// "Lower to rest": from the protective hold to the rest pose (home, where the exercise
    /// started), slowly, supervised like homing; Idle there.
    fn begin_lowering(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        self.end_exercise(ExerciseOutcome::Aborted, events);
        self.protective = None;
        self.lowering = true;
        let mut from = self.home;
        for &i in self.controlled {
            from[i] = self.position[i];
        }
        self.motion = Motion::Move(self.quintic_move(
            now_s,
            from,
            self.home,
            (LOWER_TO_REST_SPEED_M_PER_S, LOWER_TO_REST_SPEED_RAD_PER_S),
            (HOMING_MIN_S, LOWER_TO_REST_MAX_S),
        ));
    }

    /// Resume after a resumable protective stop (the deadman): the limb moves from where it
    /// is held back onto the exercise's path at the point where it stopped, then the
    /// exercise clock speeds up again.
    fn resume_after_stop(
        &mut self,
        now_s: f64,
        events: &mut dyn FnMut(Event),
    ) -> Result<(), CommandError> {
        let (Some(p), Some(mut ex)) = (self.protective, self.exercise) else {
            return Err(self.no_protective_stop());
        };
        if !p.held {
            return Err(CommandError::NotSafe {
                reason: "the limb is still being caught; resume once it is held",
            });
        }
        let mut to = self.home;
        let mut velocity = [0.0; MAX_DOFS];
        ex.plan.target(ex.tau_s, &self.home, &mut to, &mut velocity);
        let mut from = to;
        for &i in self.controlled {
            from[i] = self.position[i];
        }
        ex.rate = RateRamp::constant(0.0);
        self.exercise = Some(ex);
        self.motion = Motion::Move(self.quintic_move(
            now_s,
            from,
            to,
            (HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S),
            (HOMING_MIN_S, HOMING_MAX_S),
        ));
        self.protective = None;
        self.rejoining = true;
        // The resuming client is alive: the deadman runs again from now.
        self.deadman_beat_s = Some(now_s);
        self.set_state(DeviceState::Running, events);
        Ok(())
    }

    fn go_limp(&mut self) {
        self.motion = Motion::Limp;
        self.homing = false;
        self.needs_homing = false;
        self.protective = None;
        self.lowering = false;
        self.rejoining = false;
        self.gains.set_zero();
        self.out = ActuatorCommand::DISABLED;
    }

    fn fault(&mut self, violation: Violation, events: &mut dyn FnMut(Event)) {
        self.go_limp();
        self.set_state(DeviceState::Fault, events);
        events(Event::Safety {
            kind: violation.kind,
            detail: violation.detail,
            measured: violation.measured,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
    }

    fn near_home(&self) -> bool {
        self.controlled.iter().all(|&i| {
            let tol = if self.supervisor.is_angle(i) {
                START_TOLERANCE_RAD
            } else {
                START_TOLERANCE_M
            };
            (self.position[i] - self.home[i]).abs() <= tol
        })
    }

    /// One control period: read sensors, estimate velocities, reference, supervisor,
    /// controller, write. Allocation-free.
    pub fn tick(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) -> Sample {
        let clock_went_back = self.ticked && now_s < self.last_now_s;
        let dt_s = if self.ticked && now_s > self.last_now_s {
            now_s - self.last_now_s
        } else {
            0.0
        };
        if !self.ticked || now_s > self.last_now_s {
            self.last_now_s = now_s;
        }
        let first_tick = !self.ticked;
        self.ticked = true;
        self.ended_this_tick = None;

        let previous = self.position;
        self.hardware.read(now_s, &mut self.frame);
        self.sensors_ok = self.measure(dt_s);
        let enabled = !matches!(self.state, DeviceState::Estop | DeviceState::Fault);
        if enabled && let Some(v) = self.bus_fault(clock_went_back) {
            // Time, fresh data or the drives can no longer be trusted: no controlled ramp is
            // possible, so the drives go off at once (the e-stop behaviour).
            self.sensors_ok = false;
            self.fault(v, events);
        } else if !self.sensors_ok && enabled {
            self.fault(
                Violation::unmeasured(SafetyKind::SensorFault, "sensor data missing or not finite"),
                events,
            );
        } else if enabled
            && !first_tick
            && let Some(v) = self
                .supervisor
                .encoder_jump(&previous, &self.position, dt_s)
        {
            // Position data can no longer be trusted for a controlled ramp: go limp.
            self.sensors_ok = false;
            self.fault(v, events);
        }
        if self.sensors_ok && enabled && self.interaction_sensor_stale() {
            self.sensors_ok = false;
            self.fault(
                Violation::unmeasured(
                    SafetyKind::SensorFault,
                    "interaction force sensor reading is frozen (stale data)",
                ),
                events,
            );
        }
        if self.sensors_ok {
            self.update_force_tare(dt_s);
        }
        let period_s = 1.0 / self.description.limits.control_rate_hz;
        self.late_streak = if dt_s > LATE_TICK_PERIODS * period_s {
            self.late_streak.saturating_add(1)
        } else {
            0
        };
        if self.late_streak >= OVERRUN_STREAK_TICKS
            && self.protective.is_none()
            && matches!(
                self.state,
                DeviceState::Running | DeviceState::Paused | DeviceState::Stopping
            )
        {
            self.begin_protective_stop(
                now_s,
                Violation {
                    kind: SafetyKind::LoopOverrun,
                    detail: "the control loop ran late for 10 ticks in a row",
                    measured: Some(Measured {
                        quantity: Quantity::LateTicks,
                        value: f64::from(self.late_streak),
                        limit: f64::from(OVERRUN_STREAK_TICKS),
                    }),
                },
                events,
            );
        }

        if self.sensors_ok
            && self.protective.is_none()
            && !matches!(self.state, DeviceState::Estop | DeviceState::Fault)
            && let Some(v) = self.supervisor.saturation(&self.force)
        {
            self.begin_protective_stop(now_s, v, events);
        }
        if let Some(beat_s) = self.deadman_beat_s
            && now_s - beat_s > DEADMAN_TIMEOUT_S
        {
            self.deadman_beat_s = None;
            if self.exercise.is_some() && self.protective.is_none() {
                self.begin_protective_stop(
                    now_s,
                    Violation {
                        kind: SafetyKind::Deadman,
                        detail: "no heartbeat from the operator's client for 500 ms",
                        measured: Some(Measured {
                            quantity: Quantity::HeartbeatGap,
                            value: now_s - beat_s,
                            limit: DEADMAN_TIMEOUT_S,
                        }),
                    },
                    events,
                );
            }
        }

        if first_tick && self.exercise.is_some() && self.sensors_ok && !self.near_home() {
            // Started before the first tick, but the device turned out not to be at home.
            events(Event::Safety {
                kind: SafetyKind::PositionLimit,
                detail: "the device was not at its home pose when the exercise started",
                measured: None,
            });
            self.end_exercise(ExerciseOutcome::Aborted, events);
            self.set_state(DeviceState::Idle, events);
        }
        if self.state == DeviceState::Idle && self.needs_homing && self.sensors_ok {
            self.begin_homing(now_s);
        }

        self.update_reference(now_s, dt_s, events);
        if !matches!(self.state, DeviceState::Estop | DeviceState::Fault)
            && self.protective.is_none()
        {
            self.supervise(now_s, events);
        }
        self.update_protective(now_s, events);
        self.report_stop(events);
        self.control(now_s, events);
        self.hardware.write(now_s, &self.out);
        self.writes_sent += 1;
        let sample = self.sample(now_s);
        // A simulated patient follows what the therapist's screen shows (a no-op on hardware).
        self.hardware.observe_reference(now_s, &sample.reference);
        sample
    }

    /// Copies the frame, runs the 3RRP forward kinematics, estimates velocities.
    fn measure(&mut self, dt_s: f64) -> bool {
        let count = self.description.dofs.len();
        let ok = self.supervisor.sensors_ok(&self.frame);
        for i in 0..count {
            self.position[i] = if self.derived[i] {
                f64::NAN
            } else {
                self.frame.position[i]
            };
        }
        let forces = self.description.force_channels.len();
        self.force[..forces].copy_from_slice(&self.frame.force[..forces]);
        if !ok {
            return false;
        }
        if let Some(g) = self.rrp3 {
            let q = [
                self.position[assiston::Q1],
                self.position[assiston::Q2],
                self.position[assiston::Q3],
            ];
            match rrp3::forward_with_prongs(&g, q) {
                Ok((pose, s, prongs)) => {
                    self.position[assiston::GH_X] = pose.x_m;
                    self.position[assiston::GH_Z] = pose.z_m;
                    self.position[assiston::FLEXION] = pose.theta_rad;
                    self.rrp_s_m = s;
                    self.rrp_prongs = Some((pose.theta_rad.to_bits(), prongs));
                }
                Err(_) => {
                    self.rrp_prongs = None;
                    return false;
                }
            }
        }
        self.velocity = *self.estimator.update(&self.position, dt_s);
        true
    }

    /// Faults of the clock and the bus, checked right after the read: device time going
    /// backwards, a sensor frame counter that stopped advancing for
    /// [`STALE_FRAME_TICKS`] ticks, drives more than [`MAX_UNACKED_WRITES`] commands behind.
    fn bus_fault(&mut self, clock_went_back: bool) -> Option<Violation> {
        if clock_went_back {
            return Some(Violation::unmeasured(
                SafetyKind::SensorFault,
                "the control clock went backwards",
            ));
        }
        if let Some(seq) = self.frame.sequence {
            self.stale_frames = if self.last_sequence == Some(seq) {
                self.stale_frames.saturating_add(1)
            } else {
                0
            };
            self.last_sequence = Some(seq);
            if self.stale_frames >= STALE_FRAME_TICKS {
                return Some(Violation::unmeasured(
                    SafetyKind::SensorFault,
                    "sensor data stopped refreshing (frozen frame counter)",
                ));
            }
        }
        if let Some(acked) = self.frame.actuator_writes
            && self.writes_sent.saturating_sub(acked) >= MAX_UNACKED_WRITES
        {
            return Some(Violation::unmeasured(
                SafetyKind::ActuatorFault,
                "an actuator is not responding (commands not acknowledged)",
            ));
        }
        None
    }

    /// Counts ticks with a bit-identical interaction force reading; true once the streak
    /// reaches [`STALE_SENSOR_TICKS`].
    fn interaction_sensor_stale(&mut self) -> bool {
        let Some((x, z)) = self.supervisor.interaction_channels() else {
            return false;
        };
        let reading = [self.force[x], self.force[z]];
        self.stale_ticks = if reading == self.last_interaction {
            self.stale_ticks.saturating_add(1)
        } else {
            0
        };
        self.last_interaction = reading;
        self.stale_ticks >= STALE_SENSOR_TICKS
    }

    /// Follows the force sensors with [`FORCE_TARE_TAU_S`] while idle and not homing; the
    /// first reading seeds it. Frozen otherwise (the exercise is supervised against the
    /// limb's resting load).
    fn update_force_tare(&mut self, dt_s: f64) {
        let follow = self.state == DeviceState::Idle && !self.homing;
        let alpha = (dt_s / FORCE_TARE_TAU_S).clamp(0.0, 1.0);
        let n = self.description.force_channels.len();
        for (t, f) in self.force_tare[..n].iter_mut().zip(&self.force[..n]) {
            if !t.is_finite() {
                *t = *f;
            } else if follow {
                *t += alpha * (f - *t);
            }
        }
    }

    fn begin_homing(&mut self, now_s: f64) {
        self.needs_homing = false;
        let mut from = self.home;
        for &i in self.controlled {
            from[i] = self.position[i];
        }
        if matches!(self.motion, Motion::Limp) {
            // Drives coming on (start-up, reset): the reference starts where the limb is, so
            // the hold can take over at once — a slow blend would let a weak arm drop.
            self.gains
                .retarget_over(now_s, self.idle_gains, PROTECTIVE_CATCH_S);
        } else {
            self.gains.retarget(now_s, self.idle_gains);
        }
        if self.near_home_strict() {
            // Already home (e.g. a fresh simulator): hold, no homing move needed.
            self.motion = Motion::Hold(self.home);
            self.homing = false;
            return;
        }
        self.motion = Motion::Move(self.quintic_move(
            now_s,
            from,
            self.home,
            (HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S),
            (HOMING_MIN_S, HOMING_MAX_S),
        ));
        self.homing = true;
    }

    /// A quintic move of the controlled DoFs from `from` to `to` starting now, as fast as
    /// `speeds` (m/s, rad/s peak) allow within `bounds_s` (min, max duration).
    fn quintic_move(
        &self,
        now_s: f64,
        from: [f64; MAX_DOFS],
        to: [f64; MAX_DOFS],
        speeds: (f64, f64),
        bounds_s: (f64, f64),
    ) -> QuinticMove {
        let supervisor = self.supervisor;
        QuinticMove {
            from,
            to,
            t0_s: now_s,
            duration_s: QuinticMove::duration_for(
                &from,
                &to,
                self.controlled,
                |i| supervisor.is_angle(i),
                speeds,
                bounds_s,
            ),
        }
    }

    /// Within a tenth of the start tolerance: close enough to skip a homing move.
    fn near_home_strict(&self) -> bool {
        self.controlled.iter().all(|&i| {
            let tol = 0.1
                * if self.supervisor.is_angle(i) {
                    START_TOLERANCE_RAD
                } else {
                    START_TOLERANCE_M
                };
            (self.position[i] - self.home[i]).abs() <= tol
        })
    }

    fn update_reference(&mut self, now_s: f64, dt_s: f64, events: &mut dyn FnMut(Event)) {
        match self.motion {
            Motion::Limp => {
                self.reference = [f64::NAN; MAX_DOFS];
                self.reference_velocity = [0.0; MAX_DOFS];
            }
            Motion::Hold(pos) => {
                self.reference = pos;
                self.reference_velocity = [0.0; MAX_DOFS];
            }
            Motion::Move(m) => {
                let done = m.sample(now_s, &mut self.reference, &mut self.reference_velocity);
                if done && self.rejoining {
                    // Back on the path: the exercise clock speeds up again (unless paused or
                    // stopped meanwhile), at the exercise's own gains.
                    self.rejoining = false;
                    if let Some(ex) = self.exercise.as_mut() {
                        let rate = if self.state == DeviceState::Running && !ex.stopping {
                            1.0
                        } else {
                            0.0
                        };
                        ex.rate = RateRamp::constant(0.0).retarget(now_s, rate, PAUSE_RAMP_S);
                        let gains = ex.gains(&self.description);
                        self.gains.retarget(now_s, gains);
                    }
                    self.motion = Motion::Exercise;
                } else if done && self.lowering {
                    self.motion = Motion::Hold(m.to);
                    self.lowering = false;
                    self.gains.retarget(now_s, self.idle_gains);
                    self.set_state(DeviceState::Idle, events);
                } else if done {
                    self.motion = Motion::Hold(m.to);
                    self.homing = false;
                    if self.exercise.is_some_and(|e| e.stopping) {
                        self.end_exercise(ExerciseOutcome::Stopped, events);
                        self.gains.retarget(now_s, self.idle_gains);
                        self.set_state(DeviceState::Idle, events);
                    }
                }
            }
            Motion::Exercise => {
                self.exercise_reference(now_s, dt_s, events);
                return;
            }
        }
        self.command_reference = self.reference;
        self.command_velocity = self.reference_velocity;
    }

    fn exercise_reference(&mut self, now_s: f64, dt_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut ex) = self.exercise else {
            self.motion = Motion::Hold(self.home);
            return;
        };
        if ex.started_s.is_none() {
            ex.started_s = Some(now_s);
            ex.rate.t0_s = now_s;
            self.gains.retarget(now_s, ex.gains(&self.description));
        }
        // Mid-point rate: the exercise clock integrates the (smoothly ramping) rate.
        let rate_now = ex.rate.rate(now_s);
        let rate_mid = 0.5 * (ex.rate.rate(now_s - dt_s) + rate_now);
        ex.tau_s += rate_mid * dt_s;

        self.reference = self.home;
        self.reference_velocity = [0.0; MAX_DOFS];
        let progress = ex.plan.target(
            ex.tau_s,
            &self.home,
            &mut self.reference,
            &mut self.reference_velocity,
        );
        for v in self.reference_velocity.iter_mut() {
            *v *= rate_now;
        }
        self.command_reference = self.reference;
        self.command_velocity = self.reference_velocity;
        let law = ex.plan.control().law;
        if matches!(law, ModeLaw::Resistive { .. }) {
            let mut anchor = self.reference;
            let mut anchor_velocity = self.reference_velocity;
            ex.plan
                .anchor(ex.tau_s, &self.home, &mut anchor, &mut anchor_velocity);
            for &i in ex.plan.primary_dofs() {
                self.command_reference[i] = anchor[i];
                self.command_velocity[i] = anchor_velocity[i] * rate_now;
            }
        }
        if let ModeLaw::AssistAsNeeded(aan) = law {
            let scale = ex.plan.amplitude().max(1e-6);
            for &i in ex.plan.primary_dofs() {
                let e = (self.reference[i] - self.position[i]) / scale;
                if e.is_finite() {
                    ex.error_sq_sum += e * e;
                    ex.error_count += 1;
                }
            }
            if progress.rep > ex.rep && ex.error_count > 0 {
                let rms = (ex.error_sq_sum / ex.error_count as f64).sqrt();
                ex.level = aan.next_level(ex.level, rms);
                ex.error_sq_sum = 0.0;
                ex.error_count = 0;
                if !ex.stopping {
                    self.gains.retarget(now_s, ex.gains(&self.description));
                }
            }
        }
        ex.rep = progress.rep;
        ex.phase = progress.phase;
        self.exercise = Some(ex);

        if progress.finished {
            let outcome = if ex.stopping {
                ExerciseOutcome::Stopped
            } else {
                ExerciseOutcome::Completed
            };
            self.end_exercise(outcome, events);
            self.motion = Motion::Hold(self.home);
            self.gains.retarget(now_s, self.idle_gains);
            self.set_state(DeviceState::Idle, events);
            // The patient may have left the path (active, resistive modes): home again
            // along a quintic from where the limb is.
            self.needs_homing = true;
        } else if ex.stopping && ex.rate.done(now_s) {
            // Halted on the path: return home along a quintic, from where the limb is on
            // the DoFs the patient moved, stiffly (the full-support gains).
            let mut from = self.reference;
            if law != ModeLaw::Impedance {
                for &i in ex.plan.primary_dofs() {
                    if self.position[i].is_finite() {
                        from[i] = self.position[i];
                    }
                }
                self.gains
                    .retarget(now_s, ex.plan.full_support_gains(&self.description));
            }
            self.motion = Motion::Move(self.quintic_move(
                now_s,
                from,
                self.home,
                (HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S),
                (0.2, STOP_RETURN_MAX_S),
            ));
        }
    }

    fn supervise(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        let violation = if self.homing || self.lowering {
            self.supervisor
                .tracking(&self.position, &self.reference, self.controlled)
        } else {
            self.supervisor.position(&self.position)
        }
        .or_else(|| self.supervisor.velocity(&self.velocity))
        .or_else(|| {
            let prescribed = self.exercise.and_then(|e| e.plan.max_interaction_force_n());
            let mut change = [0.0; MAX_FORCES];
            for (c, (f, t)) in change
                .iter_mut()
                .zip(self.force.iter().zip(&self.force_tare))
            {
                *c = f - if t.is_finite() { *t } else { 0.0 };
            }
            self.supervisor.force(&change, prescribed)
        });
        if let Some(v) = violation {
            self.begin_protective_stop(now_s, v, events);
        }
    }

    /// Protective stop, category 2: a critically damped catch to rest where the limb is, then
    /// a hold with power on until the therapist decides (`LowerToRest`, `Release`, `Resume`).
    fn begin_protective_stop(
        &mut self,
        now_s: f64,
        violation: Violation,
        events: &mut dyn FnMut(Event),
    ) {
        events(Event::Safety {
            kind: violation.kind,
            detail: violation.detail,
            measured: violation.measured,
        });
        // Catch the limb firmly whatever the mode did to the impedance (transparent,
        // resistive), critically damped for the device *and* the nominal arm's inertia at
        // this pose — quickly: the stop must reach rest within PROTECTIVE_REST_S.
        let mut floor = ImpedanceGains::ZERO;
        for &i in self.controlled {
            let k = if self.supervisor.is_angle(i) {
                PROTECTIVE_STIFFNESS_NM_PER_RAD
            } else {
                PROTECTIVE_STIFFNESS_N_PER_M
            };
            presets::set_dof(&mut floor, &self.description, i, k, None);
        }
        let mut catch = ImpedanceGains::firmer(
            &self.exercise.map_or(self.gains.to, |ex| {
                ex.plan.full_support_gains(&self.description)
            }),
            &floor,
        );
        catch.task.gravity_feedforward_n = self.idle_gains.task.gravity_feedforward_n;
        for k in catch.task.stiffness_n_per_m.iter_mut() {
            *k = k.min(PROTECTIVE_STIFFNESS_N_PER_M);
        }
        // A deadman stop says nothing about the limb: the exercise is kept, held, for the
        // therapist to resume. Every other protective stop ends it.
        let resumable = violation.kind == SafetyKind::Deadman && self.exercise.is_some();
        if resumable {
            self.deadman_beat_s = None;
        } else {
            self.end_exercise(ExerciseOutcome::Aborted, events);
        }
        self.lowering = false;
        self.rejoining = false;
        let mut arm_inertia = [0.0; MAX_DOFS];
        arm_added_inertia(
            self.description.model,
            &self.nominal_arm,
            &self.position,
            &mut arm_inertia,
        );
        // Hold where a critically damped stop from the current speed comes to rest,
        // `x + v/ω` with `ω = √(k/m)`: the limb then decelerates monotonically (speed
        // `v e^{−ωt}`) instead of overshooting a hold at `x` and swinging back.
        let mut omega = [0.0; MAX_DOFS];
        for &i in self.controlled {
            let k = presets::stiffness_of(&catch, &self.description, i);
            let m = presets::inertia_of(&self.description, i) + arm_inertia[i];
            presets::set_dof(
                &mut catch,
                &self.description,
                i,
                k,
                Some(2.0 * (k.max(0.0) * m).sqrt()),
            );
            if k > 0.0 && m > 0.0 {
                omega[i] = (k / m).sqrt();
            }
        }
        let hold = self.protective_hold(&omega);
        let weight = self.arm_weight();
        for &i in self.joint_held {
            self.hold_bias_nm[i] = if self.supervisor.is_angle(i) && self.effort[i].is_finite() {
                let limit = self.torque_limit_nm[i];
                (self.effort[i] + weight[i]).clamp(-limit, limit)
            } else {
                0.0
            };
        }
        self.gains.retarget_over(now_s, catch, PROTECTIVE_CATCH_S);
        self.motion = Motion::Hold(hold);
        self.reference = hold;
        self.reference_velocity = [0.0; MAX_DOFS];
        self.homing = false;
        self.protective = Some(ProtectiveStop {
            kind: violation.kind,
            since_s: now_s,
            rest_since_s: None,
            omega,
            held: false,
            resumable,
        });
        self.set_state(DeviceState::Stopping, events);
    }

    /// The protective hold for the current position and speed (see
    /// [`Self::begin_protective_stop`]).
    fn protective_hold(&self, omega: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        let mut hold = self.home;
        for &i in self.controlled {
            // The prediction ignores the limb's own braking (tissue, the girdle), so it is
            // capped: the catch never chases a far-off point.
            let cap = if self.supervisor.is_angle(i) {
                PROTECTIVE_MAX_LEAD_RAD
            } else {
                PROTECTIVE_MAX_LEAD_M
            };
            let lead = if omega[i] > 0.0 && self.velocity[i].is_finite() {
                (self.velocity[i] / omega[i]).clamp(-cap, cap)
            } else {
                0.0
            };
            let range = &self.description.dofs[i];
            hold[i] = (self.position[i] + lead).clamp(
                range.min.min(self.position[i]),
                range.max.max(self.position[i]),
            );
        }
        hold
    }

    fn update_protective(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut p) = self.protective else { return };
        if now_s > p.since_s && now_s - p.since_s < PROTECTIVE_CATCH_S {
            // While the catch gains blend in, the hold moves with the limb: the spring must
            // not pull it back over ground the weak early catch let it cover.
            let hold = self.protective_hold(&p.omega);
            self.motion = Motion::Hold(hold);
            self.reference = hold;
            self.command_reference = hold;
        }
        if self.supervisor.at_rest(&self.velocity) {
            p.rest_since_s.get_or_insert(now_s);
        } else {
            p.rest_since_s = None;
        }
        self.protective = Some(p);
        let rested = p
            .rest_since_s
            .is_some_and(|t| now_s - t >= PROTECTIVE_REST_S);
        if !p.held && (rested || now_s - p.since_s >= PROTECTIVE_TIMEOUT_S) {
            // Category 2: power stays on, the limb is held where it came to rest.
            p.held = true;
            self.protective = Some(p);
            events(Event::Safety {
                kind: SafetyKind::ProtectiveStop,
                detail: if p.resumable {
                    "protective stop: the arm is held with power on; resume, lower to rest or release"
                } else {
                    "protective stop: the arm is held with power on; lower to rest or release"
                },
                measured: None,
            });
        }
    }

    fn control(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        if matches!(self.state, DeviceState::Estop | DeviceState::Fault)
            || matches!(self.motion, Motion::Limp)
        {
            self.out = ActuatorCommand::DISABLED;
            self.effort = [0.0; MAX_DOFS];
            return;
        }
        let gains = self.gains.current(now_s);
        let mut out = ActuatorCommand {
            motor_torque_nm: [0.0; MAX_CHANNELS],
            enabled: true,
        };
        let mut saturated = false;
        // Feed-forward of the running exercise: arm-weight compensation on the moved DoFs,
        // force perturbation on the GH centre.
        let mut feedforward = [0.0; MAX_DOFS];
        let mut force_feedback_gain = 0.0;
        if let (Some(ex), Motion::Exercise) = (&self.exercise, &self.motion) {
            let spec = ex.plan.control();
            force_feedback_gain = spec.force_feedback_gain;
            if spec.gravity_compensation > 0.0 {
                let weight = self.arm_weight();
                // Joint torques only: on AssistOn-Arm the springs carry the arm's weight on
                // the GH translations.
                for &i in ex.plan.primary_dofs() {
                    if self.supervisor.is_angle(i) {
                        feedforward[i] -= spec.gravity_compensation * weight[i];
                    }
                }
            }
            let push = ex.plan.perturbation_n(ex.tau_s);
            if self.rrp3.is_some() {
                feedforward[assiston::GH_X] += push[0];
                feedforward[assiston::GH_Z] += push[1];
            }
        } else if self.protective.is_some() || self.lowering || self.rejoining {
            // After a protective stop (the hold, lowering to rest, rejoining the path) the
            // patient is strapped in: the device goes on applying what held the limb at the
            // stop, and follows the nominal arm's weight as the pose changes, so a hold is a
            // hold and not a slow sag (on AssistOn-Arm the springs carry the arm on the
            // 3RRP). Idle and homing carry none: the device may be empty.
            let weight = self.arm_weight();
            for &i in self.joint_held {
                if self.supervisor.is_angle(i) {
                    feedforward[i] += self.hold_bias_nm[i] - weight[i];
                }
            }
        }

        if let Some(g) = self.rrp3 {
            let at = |a: &[f64; MAX_DOFS]| {
                Vector3::new(a[assiston::GH_X], a[assiston::GH_Z], a[assiston::FLEXION])
            };
            let pose = at(&self.position);
            let mut wrench = control_law::task_impedance_wrench(
                &gains.task,
                &at(&self.command_reference),
                &at(&self.command_velocity),
                &pose,
                &at(&self.velocity),
            ) + at(&feedforward);
            if force_feedback_gain > 0.0 {
                // Closed-loop impedance (000 Fig. 5.7): the sensor reads the limb's force on
                // the device relative to its resting load, so the force delivered to the limb
                // is its negative; the inner loop drives that towards the desired interaction
                // (the wrench less the end effector's own weight compensation).
                let mut sensed = Vector3::zeros();
                for (k, c) in [assiston::EE_FX, assiston::EE_FZ, assiston::EE_TY]
                    .into_iter()
                    .enumerate()
                {
                    let tare = self.force_tare[c];
                    sensed[k] = self.force[c] - if tare.is_finite() { tare } else { 0.0 };
                }
                let mut desired = wrench;
                desired[1] -= gains.task.gravity_feedforward_n;
                wrench += force_feedback_gain * (desired + sensed);
            }
            let joints = Rrp3Joints {
                q_rad: [
                    self.position[assiston::Q1],
                    self.position[assiston::Q2],
                    self.position[assiston::Q3],
                ],
                s_m: self.rrp_s_m,
            };
            let task_pose = TaskPose::from_vector(&pose);
            // The prong sines and cosines of this tick's forward kinematics, if the pose is
            // still the one it solved (it always is; the check keeps this exact regardless).
            let jacobian = match self.rrp_prongs {
                Some((theta_bits, prongs)) if theta_bits == task_pose.theta_rad.to_bits() => {
                    rrp3::jacobian_at_prongs(&g, &task_pose, &joints, &prongs)
                }
                _ => rrp3::jacobian_at(&g, &task_pose, &joints),
            };
            let Ok(jacobian) = jacobian else {
                self.fault(
                    Violation::unmeasured(
                        SafetyKind::SensorFault,
                        "3RRP configuration is singular",
                    ),
                    events,
                );
                return;
            };
            let mut tau = control_law::joint_torques_for_wrench(&jacobian, &wrench);
            self.effort[assiston::GH_X] = wrench[0];
            self.effort[assiston::GH_Z] = wrench[1];
            self.effort[assiston::FLEXION] = wrench[2];
            let limits = [
                self.torque_limit_nm[assiston::Q1],
                self.torque_limit_nm[assiston::Q2],
                self.torque_limit_nm[assiston::Q3],
            ];
            saturated |= control_law::saturate_uniform(&mut tau, &limits);
            out.motor_torque_nm[assiston::Q1] = tau[0];
            out.motor_torque_nm[assiston::Q2] = tau[1];
            out.motor_torque_nm[assiston::Q3] = tau[2];
        }

        let mut joint_torque = [0.0; MAX_DOFS];
        for &i in self.joint_held {
            joint_torque[i] = control_law::joint_impedance_torque(
                gains.joint_stiffness_nm_per_rad[i],
                gains.joint_damping_nm_s_per_rad[i],
                self.command_reference[i],
                self.command_velocity[i],
                self.position[i],
                self.velocity[i],
            ) + feedforward[i];
        }
        if let Some(model) = &self.oc5_model {
            // The five motors realise the movement-space torque `Q` as `tau = J_a^{-T} Q`:
            // the continuous limits hold per motor, and scaling `Q` as a whole keeps its
            // direction (clipping one motor would turn it — on the 5-DoF device into the
            // internal/external rotation runaway of issue 14).
            match motor_limited_oc5(
                model,
                &self.position,
                &mut joint_torque,
                &self.torque_limit_nm,
            ) {
                Ok(clipped) => saturated |= clipped,
                Err(_) => {
                    self.fault(
                        Violation::unmeasured(
                            SafetyKind::SensorFault,
                            "the 5-DoF mechanism is at a singular configuration",
                        ),
                        events,
                    );
                    return;
                }
            }
            for &i in self.joint_held {
                out.motor_torque_nm[i] = joint_torque[i];
                self.effort[i] = joint_torque[i];
            }
        } else {
            for &i in self.joint_held {
                let limit = self.torque_limit_nm[i];
                saturated |= joint_torque[i].abs() > limit;
                out.motor_torque_nm[i] = joint_torque[i].clamp(-limit, limit);
                self.effort[i] = out.motor_torque_nm[i];
            }
        }

        if saturated && !self.torque_saturated {
            events(Event::Safety {
                kind: SafetyKind::TorqueLimit,
                detail: "commanded motor torque saturated at the continuous limit",
                measured: None,
            });
        }
        self.torque_saturated = saturated;
        self.out = out;
    }

    fn phase(&self) -> Phase {
        match self.state {
            DeviceState::Idle if self.homing => Phase::Homing,
            DeviceState::Idle | DeviceState::Estop | DeviceState::Fault => Phase::Idle,
            DeviceState::Running => self.exercise.map_or(Phase::Idle, |e| e.phase),
            DeviceState::Paused => Phase::Paused,
            DeviceState::Stopping if self.protective.is_some() => Phase::Holding,
            DeviceState::Stopping if self.lowering => Phase::Lowering,
            DeviceState::Stopping => Phase::Stopping,
        }
    }

    fn sample(&self, now_s: f64) -> Sample {
        let mut reference = [f64::NAN; MAX_DOFS];
        if !matches!(self.motion, Motion::Limp)
            && !matches!(self.state, DeviceState::Estop | DeviceState::Fault)
        {
            for &i in self.controlled {
                reference[i] = self.reference[i];
            }
            if let (Some(ex), Motion::Exercise) = (&self.exercise, &self.motion) {
                // Measured-only DoFs an exercise asks the patient to move (on-screen target).
                for &i in ex.plan.primary_dofs() {
                    reference[i] = self.reference[i];
                }
            }
            if let Some(g) = self.rrp3 {
                let pose = TaskPose {
                    x_m: self.reference[assiston::GH_X],
                    z_m: self.reference[assiston::GH_Z],
                    theta_rad: self.reference[assiston::FLEXION],
                };
                if let Ok(j) = rrp3::inverse_reachable(&g, &pose) {
                    reference[assiston::Q1] = j.q_rad[0];
                    reference[assiston::Q2] = j.q_rad[1];
                    reference[assiston::Q3] = j.q_rad[2];
                }
            }
        }
        let mut position = [f64::NAN; MAX_DOFS];
        let count = self.description.dofs.len();
        position[..count].copy_from_slice(&self.position[..count]);
        let mut force = [f64::NAN; MAX_FORCES];
        let forces = self.description.force_channels.len();
        force[..forces].copy_from_slice(&self.force[..forces]);
        let (token, rep, exercise_t_s) = match (&self.exercise, self.ended_this_tick) {
            (Some(ex), _) => (ex.token, ex.rep, ex.started_s.map_or(0.0, |t| now_s - t)),
            (None, Some((token, rep, started_s))) => (token, rep, now_s - started_s),
            (None, None) => (0, 0, 0.0),
        };
        Sample {
            t_s: now_s,
            exercise_t_s,
            exercise_token: token,
            state: self.state,
            phase: self.phase(),
            rep,
            reference,
            position,
            force,
            effort: self.effort,
            assistance: self.exercise.map_or(f64::NAN, |e| e.level),
        }
    }
}

/// Limits the movement-space torque `q_nm` of the 5-DoF device (index = DoF) so that no motor
/// torque `tau = J_a^{-T} Q` exceeds its continuous limit (`limits_nm`, the motors of the
/// actuated joints in DoF order); true if it had to.
///
/// Each DoF's torque is only ever scaled by a factor in `[0, 1]`, never turned: clipping the
/// motors one by one (what the drives do at their peak) mixes the DoFs, and near home, where a
/// newton-metre on the elbow needs up to 39 N·m at two motors, it turned a small elbow command
/// into a large internal/external rotation torque (the runaway of issue 14). The DoF that
/// contributes most to the most overloaded motor gives way first, so a joint the mechanism
/// moves cheaply (shoulder flexion) keeps its torque while a costly one (the elbow) saturates.
fn motor_limited_oc5(
    model: &Oc5Model,
    position: &[f64; MAX_DOFS],
    q_nm: &mut [f64; MAX_DOFS],
    limits_nm: &[f64; MAX_CHANNELS],
) -> Result<bool, KinematicsError> {
    let mut q = [0.0; 5];
    q.copy_from_slice(&position[..5]);
    let ja = actuated_rate_jacobian_with(model, &q)?;
    // tau = A Q with A = J_a^{-T}.
    let a = ja
        .transpose()
        .try_inverse()
        .ok_or(KinematicsError::Singular)?;
    let mut torque = [0.0; 5];
    torque.copy_from_slice(&q_nm[..5]);
    let motor = |torque: &[f64; 5], k: usize| (0..5).map(|j| a[(k, j)] * torque[j]).sum::<f64>();
    let mut clipped = false;
    // Each pass fixes the worst motor or zeroes one DoF's share of it: 5 × 5 passes suffice.
    for _ in 0..25 {
        let Some((k, over)) = (0..5)
            .map(|k| (k, motor(&torque, k).abs() - limits_nm[k]))
            .filter(|(_, over)| *over > 1e-9)
            .max_by(|x, y| x.1.total_cmp(&y.1))
        else {
            break;
        };
        clipped = true;
        let sign = motor(&torque, k).signum();
        // The DoF pushing motor k hardest towards its limit.
        let Some((j, share)) = (0..5)
            .map(|j| (j, a[(k, j)] * torque[j] * sign))
            .filter(|(_, share)| *share > 0.0)
            .max_by(|x, y| x.1.total_cmp(&y.1))
        else {
            break;
        };
        torque[j] *= (share - over).max(0.0) / share;
    }
    // Whatever the passes left over (they cannot, short of NaN): one factor for all.
    let worst = (0..5)
        .map(|k| motor(&torque, k).abs() / limits_nm[k])
        .fold(0.0, f64::max);
    if worst > 1.0 {
        for t in torque.iter_mut() {
            *t /= worst;
        }
    }
    q_nm[..5].copy_from_slice(&torque);
    Ok(clipped)
}
