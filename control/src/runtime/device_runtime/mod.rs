//! [`DeviceRuntime`]: one device's control loop — measure, one verdict of the watchdog, the
//! reference, the impedance controller, the actuation step — around the state machine of
//! [`transitions`]. Nothing here allocates or blocks: every buffer is a fixed array inside the
//! runtime, events go out through the caller's callback. No device model is named here: what
//! differs between devices is in [`Actuation`] and the [`DeviceDescription`].

mod compensation;
mod stops;
mod transitions;

pub use transitions::{
    HOMING_SPEED_M_PER_S, HOMING_SPEED_RAD_PER_S, LOWER_TO_REST_SPEED_M_PER_S,
    LOWER_TO_REST_SPEED_RAD_PER_S, PAUSE_RAMP_S, START_TOLERANCE_M, START_TOLERANCE_RAD,
    STOP_DECEL_S, STOP_MAX_S, STOP_RETURN_MAX_S,
};

use super::estimator::VelocityEstimator;
use super::event::Event;
use super::exercise_run::{ActiveExercise, Reference};
use super::gains::GainBlend;
use super::motion::QuinticMove;
use super::protective::ProtectiveStop;
use super::supervisor::{Supervisor, Violation};
use super::watchdog::{Supervision, TickView, Verdict, Watchdog};
use crate::actuation::{Actuation, Along, Compensation};
use crate::control_law::{self, ImpedanceGains, presets};
use crate::device::DeviceDescription;
use crate::hardware::{ActuatorCommand, Hardware, MAX_CHANNELS, SensorFrame};
use crate::patient::{Patient, SegmentParams, arm_weight_force};
use crate::safety::{ProtectiveStopStatus, SafetyKind};
use crate::sample::{DeviceState, MAX_DOFS, MAX_FORCES, Phase, Sample};

/// What the compensation carries of the limb: the share of the arm's weight per DoF and the
/// DoFs whose nominal tissue load it carries.
#[derive(Debug, Clone, Copy)]
struct LimbLoad {
    share: [f64; MAX_DOFS],
    tissue: &'static [usize],
}

/// What the reference does.
#[derive(Debug, Clone, Copy)]
enum Motion {
    /// No reference, drives off.
    Limp,
    /// Hold these positions.
    Hold([f64; MAX_DOFS]),
    /// Point-to-point move (homing, return after a stop, lowering, rejoining the path).
    Move(QuinticMove),
    /// The active exercise generates the reference.
    Exercise,
}

/// The control loop of one device. See the [module docs](super) for the state machine.
pub struct DeviceRuntime<H: Hardware> {
    description: DeviceDescription,
    hardware: H,
    watchdog: Watchdog,
    actuation: Actuation,
    home: [f64; MAX_DOFS],
    idle_gains: ImpedanceGains,
    /// Nominal arm (000 Table 4.3) for gravity compensation.
    nominal_arm: SegmentParams,
    /// What the compensation carried of the limb when the last protective stop came.
    held_load: Option<LimbLoad>,
    /// Nominal relaxed limb (the healthy preset, no effort) whose passive tissue and girdle
    /// load the passive mode's compensation carries.
    nominal_limb: Patient,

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
    reported_stop: Option<ProtectiveStopStatus>,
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
    position: [f64; MAX_DOFS],
    velocity: [f64; MAX_DOFS],
    force: [f64; MAX_FORCES],
    /// `description.is_derived(i)` per DoF, worked out once (it searches a list; `measure`
    /// asks for every DoF every tick).
    derived: [bool; MAX_DOFS],
    reference: Reference,
    /// Generalized force commanded this tick (see [`Sample::effort`]).
    effort: [f64; MAX_DOFS],
    /// Its part spent on modelled loads (see [`Sample::modelled_effort`]).
    modelled_effort: [f64; MAX_DOFS],
    /// Its part for the nominal limb (see [`Sample::limb_model_effort`]).
    limb_model_effort: [f64; MAX_DOFS],
    /// That part on the running exercise's first closed-loop tick (the force sensor's tare
    /// holds the resting limb's load of then); `None` until then.
    limb_model_at_tare: Option<[f64; MAX_DOFS]>,
    /// The command reference's velocity of the previous tick (its difference is the
    /// reference acceleration of the compensation).
    previous_command_velocity: [f64; MAX_DOFS],
    /// The command reference's velocity through the velocity estimator's low-pass: the
    /// damping acts on `ṙ_f − q̇_f`, so the estimator's lag (≈ 3 ms) cancels instead of
    /// acting as a spurious torque `D τ q̈` on fast motions (as the twin's improved
    /// controllers do, `characterization::rig::MatchedVelocity`).
    matched_command_velocity: [f64; MAX_DOFS],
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
        let actuation = Actuation::for_device(&description);
        Self {
            estimator: VelocityEstimator::new(description.dofs.len(), angular),
            watchdog: Watchdog::new(supervisor, description.force_channels.len()),
            actuation,
            home,
            idle_gains: presets::idle(&description),
            nominal_arm: SegmentParams::default(),
            held_load: None,
            nominal_limb: Patient::new(&description, Self::relaxed_nominal_limb(), 0),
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
            gains: GainBlend::zero(),
            torque_saturated: false,
            ended_this_tick: None,
            frame: SensorFrame::default(),
            out: ActuatorCommand::DISABLED,
            sensors_ok: false,
            ticked: false,
            last_now_s: 0.0,
            position: [f64::NAN; MAX_DOFS],
            velocity: [0.0; MAX_DOFS],
            force: [f64::NAN; MAX_FORCES],
            derived,
            reference: Reference::NONE,
            effort: actuation.no_effort(),
            modelled_effort: [0.0; MAX_DOFS],
            limb_model_effort: [0.0; MAX_DOFS],
            limb_model_at_tare: None,
            previous_command_velocity: [0.0; MAX_DOFS],
            matched_command_velocity: [0.0; MAX_DOFS],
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
    pub fn protective_stop(&self) -> Option<ProtectiveStopStatus> {
        self.protective.map(|p| p.status())
    }

    /// Whether the last tick found the device at rest (every DoF below the rest speeds).
    pub fn at_rest(&self) -> bool {
        self.sensors_ok && self.limits().at_rest(&self.velocity)
    }

    fn limits(&self) -> &Supervisor {
        self.watchdog.limits()
    }

    /// One control period: read sensors, estimate velocities, the watchdog's verdict, the
    /// reference, the controller, write. Allocation-free.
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
        if first_tick {
            // The patient rests in the device from the start (a no-op on hardware).
            self.hardware
                .observe_instruction(now_s, self.resting_instruction());
        }
        self.ticked = true;
        self.ended_this_tick = None;

        let previous = self.position;
        self.hardware.read(now_s, &mut self.frame);
        let measured_ok = self.measure(dt_s);
        let carried_weight = self.carried_weight_on_sensors();
        let verdict = self.watchdog.verdict(&TickView {
            now_s,
            dt_s,
            clock_went_back,
            first_tick,
            period_s: 1.0 / self.description.limits.control_rate_hz,
            frame: &self.frame,
            measured_ok,
            previous: &previous,
            position: &self.position,
            velocity: &self.velocity,
            force: &self.force,
            reference: &self.reference.position,
            controlled: self.actuation.controlled(),
            supervision: self.supervision(),
            exercise_in_motion: matches!(
                self.state,
                DeviceState::Running | DeviceState::Paused | DeviceState::Stopping
            ),
            exercise_kept: self.exercise.is_some(),
            tare_follows: self.state == DeviceState::Idle && !self.homing,
            carried_weight: &carried_weight,
            prescribed_force_limit_n: self.exercise.and_then(|e| e.plan.max_interaction_force_n()),
        });
        self.sensors_ok = measured_ok && !matches!(verdict, Verdict::Fault(_));
        self.act_on(now_s, verdict, events);

        if first_tick && self.exercise.is_some() && self.sensors_ok && !self.near_home() {
            self.abort_start_away_from_home(events);
        }
        if self.state == DeviceState::Idle && self.needs_homing && self.sensors_ok {
            self.begin_homing(now_s);
        }
        self.update_reference(now_s, dt_s, events);
        self.update_protective(now_s, events);
        self.report_stop(events);
        self.control(now_s, dt_s, events);
        self.hardware.write(now_s, &self.out);
        self.watchdog.wrote();
        let sample = self.sample(now_s);
        // A simulated patient follows what the therapist's screen shows (a no-op on hardware).
        self.hardware.observe_reference(now_s, &sample.reference);
        sample
    }

    /// What the watchdog checks this tick besides the sensors.
    fn supervision(&self) -> Supervision {
        if matches!(self.state, DeviceState::Estop | DeviceState::Fault) {
            Supervision::Disabled
        } else if self.protective.is_some() {
            Supervision::Holding
        } else if self.homing || self.lowering {
            Supervision::Tracking
        } else if self.needs_homing && self.state == DeviceState::Idle {
            Supervision::Rehoming
        } else {
            Supervision::Ranges
        }
    }

    /// Copies the frame, solves the derived DoFs, estimates velocities; false if the frame is
    /// not usable or the derived DoFs cannot be solved.
    fn measure(&mut self, dt_s: f64) -> bool {
        let count = self.description.dofs.len();
        let ok = self.limits().sensors_ok(&self.frame);
        for i in 0..count {
            self.position[i] = if self.derived[i] {
                f64::NAN
            } else {
                self.frame.position[i]
            };
        }
        let forces = self.description.force_channels.len();
        self.force[..forces].copy_from_slice(&self.frame.force[..forces]);
        if !ok || self.actuation.sense(&mut self.position).is_err() {
            return false;
        }
        self.velocity = *self.estimator.update(&self.position, dt_s);
        true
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

    /// Feed-forward per DoF: the running exercise's arm-weight support on its moved joints
    /// where the patient leads (where the device leads it is part of the compensation) and
    /// force perturbation on the task; after a protective stop, what held the limb.
    fn feedforward(&self) -> [f64; MAX_DOFS] {
        let mut feedforward = [0.0; MAX_DOFS];
        if let (Some(ex), Motion::Exercise) = (&self.exercise, &self.motion) {
            let spec = ex.plan.control();
            let patient_leads = Self::compensation_along(&spec.law) == Along::Measured;
            if patient_leads && spec.gravity_compensation > 0.0 {
                let weight = self.arm_weight();
                // Joint torques only: on AssistOn-Arm the springs carry the arm's weight on
                // the GH translations.
                for &i in ex.plan.primary_dofs() {
                    if self.limits().is_angle(i) {
                        feedforward[i] -= spec.gravity_compensation * weight[i];
                    }
                }
            }
            if let Some(task) = self.actuation.task() {
                let push = ex.plan.perturbation_n(ex.tau_s);
                feedforward[task.dofs[0]] += push[0];
                feedforward[task.dofs[1]] += push[1];
            }
        } else if self.protective.is_some() || self.lowering || self.rejoining {
            // After a protective stop (the hold, lowering to rest, rejoining the path) the
            // patient is strapped in: the device goes on applying what held the limb at the
            // stop, and follows the nominal arm's weight as the pose changes, so a hold is a
            // hold and not a slow sag (on AssistOn-Arm the springs carry the arm on the
            // 3RRP). Idle and homing carry none: the device may be empty.
            let weight = self.arm_weight();
            for &i in self.actuation.joint_held() {
                if self.limits().is_angle(i) {
                    feedforward[i] += self.hold_bias_nm[i] - weight[i];
                }
            }
        }
        feedforward
    }

    /// The impedance controller: the task wrench and joint torques towards the command
    /// reference, through the actuation step into the motor command.
    fn control(&mut self, now_s: f64, dt_s: f64, events: &mut dyn FnMut(Event)) {
        let compensation_velocity = self.reference.command_velocity;
        let compensation = self.control_with_compensation(now_s, dt_s, events);
        self.modelled_effort = compensation.modelled_effort;
        self.limb_model_effort = compensation.limb_model_effort;
        self.previous_command_velocity = compensation_velocity;
    }

    /// [`Self::control`]'s work; returns the compensation it applied.
    fn control_with_compensation(
        &mut self,
        now_s: f64,
        dt_s: f64,
        events: &mut dyn FnMut(Event),
    ) -> Compensation {
        if matches!(self.state, DeviceState::Estop | DeviceState::Fault)
            || matches!(self.motion, Motion::Limp)
        {
            self.out = ActuatorCommand::DISABLED;
            self.effort = self.actuation.no_effort();
            return Compensation::NONE;
        }
        let gains = self.gains.current(now_s);
        let feedforward = self.feedforward();
        let compensation = self.compensation(now_s, dt_s, &gains);
        self.match_command_velocity(dt_s);
        let force_feedback_gain = match (&self.exercise, &self.motion) {
            (Some(ex), Motion::Exercise) => ex.plan.control().force_feedback_gain,
            _ => 0.0,
        };
        let r = &self.reference;
        let mut demand = compensation.demand;
        if let Some(task) = self.actuation.task() {
            demand.wrench += control_law::task_impedance_wrench(
                &gains.task,
                &task.of(&r.command),
                &task.of(&self.matched_command_velocity),
                &task.of(&self.position),
                &task.of(&self.velocity),
            ) + task.of(&feedforward);
            if force_feedback_gain > 0.0 {
                // Closed-loop impedance (000 Fig. 5.7): the sensor reads the limb's force on
                // the device relative to its resting load, so the force delivered to the limb
                // is its negative; the inner loop drives that towards the desired interaction
                // (the wrench less the end effector's own weight compensation and less what the
                // compensation spends on the device itself: the sensor does not see that).
                // The sensor's tare holds the limb's resting load at the start (a relaxed arm
                // rests on the device): the desired interaction is counted from the limb
                // model's load there too.
                let change = self.watchdog.force_change(&self.force);
                let sensed = nalgebra::Vector3::from(task.sensor.map(|c| change[c]));
                let at_tare = *self
                    .limb_model_at_tare
                    .get_or_insert(compensation.limb_model_effort);
                let mut desired =
                    demand.wrench - task.of(&compensation.device_effort) - task.of(&at_tare);
                desired[1] -= gains.task.gravity_feedforward_n;
                demand.wrench += force_feedback_gain * (desired + sensed);
            }
        }
        for &i in self.actuation.joint_held() {
            demand.joint_nm[i] += control_law::joint_impedance_torque(
                gains.joint_stiffness_nm_per_rad[i],
                gains.joint_damping_nm_s_per_rad[i],
                r.command[i],
                self.matched_command_velocity[i],
                self.position[i],
                self.velocity[i],
            ) + feedforward[i];
        }
        let mut out = ActuatorCommand {
            motor_torque_nm: [0.0; MAX_CHANNELS],
            enabled: true,
        };
        let saturated = match self.actuation.actuate(
            &self.position,
            &demand,
            &mut out.motor_torque_nm,
            &mut self.effort,
        ) {
            Ok(saturated) => saturated,
            Err(_) => {
                self.act_on(
                    now_s,
                    Verdict::Fault(Violation::unmeasured(
                        SafetyKind::SensorFault,
                        "the mechanism is at a singular configuration",
                    )),
                    events,
                );
                return Compensation::NONE;
            }
        };
        if saturated && !self.torque_saturated {
            events(Event::Safety {
                kind: SafetyKind::TorqueLimit,
                detail: "commanded motor torque saturated at the continuous limit",
                measured: None,
            });
        }
        self.torque_saturated = saturated;
        self.out = out;
        compensation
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
            for &i in self.actuation.controlled() {
                reference[i] = self.reference.position[i];
            }
            if let (Some(ex), Motion::Exercise) = (&self.exercise, &self.motion) {
                // Measured-only DoFs an exercise asks the patient to move (on-screen target).
                for &i in ex.plan.primary_dofs() {
                    reference[i] = self.reference.position[i];
                }
            }
            self.actuation.reference_joints(&mut reference);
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
            modelled_effort: self.modelled_effort,
            limb_model_effort: self.limb_model_effort,
            assistance: self.exercise.map_or(f64::NAN, |e| e.level),
        }
    }
}
