//! [`DeviceRuntime`]: state machine, reference generation, impedance control and safety
//! supervision of one device. Nothing here allocates or blocks: every buffer is a fixed array
//! inside the runtime, events go out through the caller's callback.

use nalgebra::Vector3;

use super::estimator::VelocityEstimator;
use super::motion::{QuinticMove, RateRamp};
use super::supervisor::{Supervisor, Violation};
use super::{
    Command, CommandError, DeviceState, Event, ExerciseOutcome, MAX_DOFS, MAX_FORCES, Phase,
    SafetyKind, Sample,
};
use crate::control_law::{self, ImpedanceGains, presets};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::exercise::envelope::cubic;
use crate::exercise::{ExercisePlan, PlanDetail};
use crate::hardware::{ActuatorCommand, Hardware, MAX_CHANNELS, SensorFrame};
use crate::kinematics::rrp3::{self, Rrp3Geometry, Rrp3Joints, TaskPose};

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
/// Protective stop: once at rest this long, the drives go limp (Fault), s.
pub const PROTECTIVE_REST_S: f64 = 0.2;
/// Protective stop: the drives go limp after this long at the latest, s.
pub const PROTECTIVE_TIMEOUT_S: f64 = 1.0;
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
}

#[derive(Debug, Clone, Copy)]
struct GainBlend {
    from: ImpedanceGains,
    to: ImpedanceGains,
    t0_s: f64,
}

impl GainBlend {
    fn current(&self, now_s: f64) -> ImpedanceGains {
        let mut g = ImpedanceGains::lerp(
            &self.from,
            &self.to,
            cubic((now_s - self.t0_s) / GAIN_BLEND_S),
        );
        // Gravity feed-forward is compensation, not impedance: applying it at once keeps the
        // end effector from sagging while the stiffness fades in (it only cancels the weight).
        g.task.gravity_feedforward_n = self.to.task.gravity_feedforward_n;
        g
    }

    fn retarget(&mut self, now_s: f64, to: ImpedanceGains) {
        self.from = self.current(now_s);
        self.to = to;
        self.t0_s = now_s;
    }

    fn set_zero(&mut self) {
        self.from = ImpedanceGains::ZERO;
        self.to = ImpedanceGains::ZERO;
    }
}

#[derive(Debug, Clone, Copy)]
struct ProtectiveStop {
    since_s: f64,
    rest_since_s: Option<f64>,
}

/// The control loop of one device. See the [module docs](super) for the state machine.
pub struct DeviceRuntime<H: Hardware> {
    description: DeviceDescription,
    hardware: H,
    supervisor: Supervisor,
    rrp3: Option<Rrp3Geometry>,
    controlled: &'static [usize],
    joint_held: &'static [usize],
    home: [f64; MAX_DOFS],
    /// Continuous torque limit per hardware channel, N·m (0 = no motor).
    torque_limit_nm: [f64; MAX_CHANNELS],
    idle_gains: ImpedanceGains,

    state: DeviceState,
    motion: Motion,
    homing: bool,
    needs_homing: bool,
    exercise: Option<ActiveExercise>,
    protective: Option<ProtectiveStop>,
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
    position: [f64; MAX_DOFS],
    velocity: [f64; MAX_DOFS],
    force: [f64; MAX_FORCES],
    /// The interaction channels' reading with the limb at rest (its weight in the cuffs),
    /// followed while idle and frozen during an exercise; supervision acts on the change.
    force_tare: [f64; MAX_FORCES],
    rrp_s_m: [f64; 3],
    reference: [f64; MAX_DOFS],
    reference_velocity: [f64; MAX_DOFS],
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
            supervisor,
            controlled,
            joint_held,
            home,
            torque_limit_nm,
            idle_gains,
            description,
            hardware,
            state: DeviceState::Idle,
            motion: Motion::Limp,
            homing: false,
            needs_homing: true,
            exercise: None,
            protective: None,
            gains: GainBlend {
                from: ImpedanceGains::ZERO,
                to: ImpedanceGains::ZERO,
                t0_s: 0.0,
            },
            torque_saturated: false,
            ended_this_tick: None,
            frame: SensorFrame::default(),
            out: ActuatorCommand::DISABLED,
            sensors_ok: false,
            ticked: false,
            last_now_s: 0.0,
            late_streak: 0,
            position: [f64::NAN; MAX_DOFS],
            velocity: [0.0; MAX_DOFS],
            force: [f64::NAN; MAX_FORCES],
            force_tare: [f64::NAN; MAX_FORCES],
            rrp_s_m: [0.0; 3],
            reference: [f64::NAN; MAX_DOFS],
            reference_velocity: [0.0; MAX_DOFS],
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

    /// Whether the last tick found the device at rest (every DoF below the rest speeds).
    pub fn at_rest(&self) -> bool {
        self.sensors_ok && self.supervisor.at_rest(&self.velocity)
    }

    fn set_state(&mut self, state: DeviceState, events: &mut dyn FnMut(Event)) {
        if self.state != state {
            self.state = state;
            events(Event::StateChanged { state });
        }
    }

    fn end_exercise(&mut self, outcome: ExerciseOutcome, events: &mut dyn FnMut(Event)) {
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
                });
                self.motion = Motion::Exercise;
                self.set_state(DeviceState::Running, events);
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
                DeviceState::Stopping if self.exercise.is_some() => Ok(()),
                state => Err(CommandError::WrongState { state }),
            },
            Command::Estop => {
                // Drives off right now, before the next tick; the tick keeps them off.
                self.out = ActuatorCommand::DISABLED;
                self.hardware.write(now_s, &self.out);
                if self.state != DeviceState::Estop {
                    self.go_limp();
                    self.set_state(DeviceState::Estop, events);
                    events(Event::Safety {
                        kind: SafetyKind::Estop,
                        detail: "emergency stop: drives disabled",
                    });
                    self.end_exercise(ExerciseOutcome::Aborted, events);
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

    fn go_limp(&mut self) {
        self.motion = Motion::Limp;
        self.homing = false;
        self.needs_homing = false;
        self.protective = None;
        self.gains.set_zero();
        self.out = ActuatorCommand::DISABLED;
    }

    fn fault(&mut self, violation: Violation, events: &mut dyn FnMut(Event)) {
        self.go_limp();
        self.set_state(DeviceState::Fault, events);
        events(Event::Safety {
            kind: violation.kind,
            detail: violation.detail,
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
        if !self.sensors_ok && enabled {
            self.fault(
                Violation {
                    kind: SafetyKind::SensorFault,
                    detail: "sensor data missing or not finite",
                },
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
                },
                events,
            );
        }

        if first_tick && self.exercise.is_some() && self.sensors_ok && !self.near_home() {
            // Started before the first tick, but the device turned out not to be at home.
            events(Event::Safety {
                kind: SafetyKind::PositionLimit,
                detail: "the device was not at its home pose when the exercise started",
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
        self.control(now_s, events);
        self.hardware.write(now_s, &self.out);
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
            self.position[i] = if self.description.is_derived(i) {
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
            match rrp3::forward(&g, q) {
                Ok((pose, s)) => {
                    self.position[assiston::GH_X] = pose.x_m;
                    self.position[assiston::GH_Z] = pose.z_m;
                    self.position[assiston::FLEXION] = pose.theta_rad;
                    self.rrp_s_m = s;
                }
                Err(_) => return false,
            }
        }
        self.velocity = *self.estimator.update(&self.position, dt_s);
        true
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
        self.gains.retarget(now_s, self.idle_gains);
        if self.near_home_strict() {
            // Already home (e.g. a fresh simulator): hold, no homing move needed.
            self.motion = Motion::Hold(self.home);
            self.homing = false;
            return;
        }
        let supervisor = self.supervisor;
        let duration_s = QuinticMove::duration_for(
            &from,
            &self.home,
            self.controlled,
            |i| supervisor.is_angle(i),
            (HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S),
            (HOMING_MIN_S, HOMING_MAX_S),
        );
        self.motion = Motion::Move(QuinticMove {
            from,
            to: self.home,
            t0_s: now_s,
            duration_s,
        });
        self.homing = true;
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
                if done {
                    self.motion = Motion::Hold(m.to);
                    self.homing = false;
                    if self.exercise.is_some_and(|e| e.stopping) {
                        self.end_exercise(ExerciseOutcome::Stopped, events);
                        self.gains.retarget(now_s, self.idle_gains);
                        self.set_state(DeviceState::Idle, events);
                    }
                }
            }
            Motion::Exercise => self.exercise_reference(now_s, dt_s, events),
        }
    }

    fn exercise_reference(&mut self, now_s: f64, dt_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut ex) = self.exercise else {
            self.motion = Motion::Hold(self.home);
            return;
        };
        if ex.started_s.is_none() {
            ex.started_s = Some(now_s);
            ex.rate.t0_s = now_s;
            self.gains.retarget(
                now_s,
                presets::exercise(&self.description, ex.plan.stiffness_n_per_m()),
            );
        }
        // Mid-point rate: the exercise clock integrates the (smoothly ramping) rate.
        let rate_now = ex.rate.rate(now_s);
        let rate_mid = 0.5 * (ex.rate.rate(now_s - dt_s) + rate_now);
        ex.tau_s += rate_mid * dt_s;

        self.reference = self.home;
        self.reference_velocity = [0.0; MAX_DOFS];
        let finished = match ex.plan.detail() {
            PlanDetail::GhMobilisation(p) => {
                let r = p.reference(ex.tau_s);
                self.reference[assiston::GH_X] = self.home[assiston::GH_X] + r.position_m[0];
                self.reference[assiston::GH_Z] = self.home[assiston::GH_Z] + r.position_m[1];
                self.reference_velocity[assiston::GH_X] = r.velocity_m_per_s[0] * rate_now;
                self.reference_velocity[assiston::GH_Z] = r.velocity_m_per_s[1] * rate_now;
                ex.rep = r.rep;
                ex.phase = r.phase;
                r.finished
            }
        };
        self.exercise = Some(ex);

        if finished {
            let outcome = if ex.stopping {
                ExerciseOutcome::Stopped
            } else {
                ExerciseOutcome::Completed
            };
            self.end_exercise(outcome, events);
            self.motion = Motion::Hold(self.home);
            self.gains.retarget(now_s, self.idle_gains);
            self.set_state(DeviceState::Idle, events);
        } else if ex.stopping && ex.rate.done(now_s) {
            // Halted on the path: return home along a quintic.
            let from = self.reference;
            let supervisor = self.supervisor;
            let duration_s = QuinticMove::duration_for(
                &from,
                &self.home,
                self.controlled,
                |i| supervisor.is_angle(i),
                (HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S),
                (0.2, STOP_RETURN_MAX_S),
            );
            self.motion = Motion::Move(QuinticMove {
                from,
                to: self.home,
                t0_s: now_s,
                duration_s,
            });
        }
    }

    fn supervise(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        let violation = if self.homing {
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

    /// Controlled ramp to rest where the device is, then limp (Fault).
    fn begin_protective_stop(
        &mut self,
        now_s: f64,
        violation: Violation,
        events: &mut dyn FnMut(Event),
    ) {
        events(Event::Safety {
            kind: violation.kind,
            detail: violation.detail,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
        let mut hold = self.home;
        for &i in self.controlled {
            hold[i] = self.position[i];
        }
        self.motion = Motion::Hold(hold);
        self.reference = hold;
        self.reference_velocity = [0.0; MAX_DOFS];
        self.homing = false;
        self.protective = Some(ProtectiveStop {
            since_s: now_s,
            rest_since_s: None,
        });
        self.set_state(DeviceState::Stopping, events);
    }

    fn update_protective(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut p) = self.protective else { return };
        if self.supervisor.at_rest(&self.velocity) {
            p.rest_since_s.get_or_insert(now_s);
        } else {
            p.rest_since_s = None;
        }
        self.protective = Some(p);
        let rested = p
            .rest_since_s
            .is_some_and(|t| now_s - t >= PROTECTIVE_REST_S);
        if rested || now_s - p.since_s >= PROTECTIVE_TIMEOUT_S {
            self.go_limp();
            self.set_state(DeviceState::Fault, events);
            events(Event::Safety {
                kind: SafetyKind::ProtectiveStop,
                detail: "protective stop complete: drives disabled; reset when safe",
            });
        }
    }

    fn control(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        if matches!(self.state, DeviceState::Estop | DeviceState::Fault)
            || matches!(self.motion, Motion::Limp)
        {
            self.out = ActuatorCommand::DISABLED;
            return;
        }
        let gains = self.gains.current(now_s);
        let mut out = ActuatorCommand {
            motor_torque_nm: [0.0; MAX_CHANNELS],
            enabled: true,
        };
        let mut saturated = false;

        if let Some(g) = self.rrp3 {
            let at = |a: &[f64; MAX_DOFS]| {
                Vector3::new(a[assiston::GH_X], a[assiston::GH_Z], a[assiston::FLEXION])
            };
            let pose = at(&self.position);
            let wrench = control_law::task_impedance_wrench(
                &gains.task,
                &at(&self.reference),
                &at(&self.reference_velocity),
                &pose,
                &at(&self.velocity),
            );
            let joints = Rrp3Joints {
                q_rad: [
                    self.position[assiston::Q1],
                    self.position[assiston::Q2],
                    self.position[assiston::Q3],
                ],
                s_m: self.rrp_s_m,
            };
            let Ok(jacobian) = rrp3::jacobian_at(&g, &TaskPose::from_vector(&pose), &joints) else {
                self.fault(
                    Violation {
                        kind: SafetyKind::SensorFault,
                        detail: "3RRP configuration is singular",
                    },
                    events,
                );
                return;
            };
            let mut tau = control_law::joint_torques_for_wrench(&jacobian, &wrench);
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

        for &i in self.joint_held {
            let t = control_law::joint_impedance_torque(
                gains.joint_stiffness_nm_per_rad[i],
                gains.joint_damping_nm_s_per_rad[i],
                self.reference[i],
                self.reference_velocity[i],
                self.position[i],
                self.velocity[i],
            );
            let limit = self.torque_limit_nm[i];
            saturated |= t.abs() > limit;
            out.motor_torque_nm[i] = t.clamp(-limit, limit);
        }

        if saturated && !self.torque_saturated {
            events(Event::Safety {
                kind: SafetyKind::TorqueLimit,
                detail: "commanded joint torque saturated at the continuous limit",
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
        }
    }
}
