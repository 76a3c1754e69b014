//! The state machine of [`DeviceRuntime`]: commands, the stops the watchdog's verdicts call
//! for, homing, lowering to rest and rejoining an exercise, and the reference each state
//! generates. See the [runtime's module docs](crate::runtime) for the diagram.

use super::{DeviceRuntime, Motion};
use crate::body::Instruction;
use crate::control_law::mode_law::ModeLaw;
use crate::hardware::{ActuatorCommand, Hardware};
use crate::runtime::command::{Command, CommandError};
use crate::runtime::event::Event;
use crate::runtime::exercise_run::ActiveExercise;
use crate::runtime::motion::{QuinticMove, RateRamp};
use crate::runtime::protective::PROTECTIVE_CATCH_S;
use crate::runtime::supervisor::Violation;
use crate::runtime::watchdog::Verdict;
use crate::safety::SafetyKind;
use crate::sample::{DeviceState, ExerciseOutcome, MAX_DOFS};

/// Pause: the exercise clock slows from full speed to a halt over this time, s.
pub const PAUSE_RAMP_S: f64 = 0.5;
/// Stop: the exercise clock slows to a halt over this time, s ...
pub const STOP_DECEL_S: f64 = 0.5;
/// ... then the reference returns home in at most this time, s.
pub const STOP_RETURN_MAX_S: f64 = 2.0;
/// Upper bound from Stop to Idle, s.
pub const STOP_MAX_S: f64 = STOP_DECEL_S + STOP_RETURN_MAX_S;
/// Peak translational speed of homing and stop-return moves, m/s.
pub const HOMING_SPEED_M_PER_S: f64 = 0.03;
/// Peak rotational speed of homing and stop-return moves, rad/s.
pub const HOMING_SPEED_RAD_PER_S: f64 = 0.3;
/// Homing takes at least this long, s.
const HOMING_MIN_S: f64 = 0.5;
/// Homing takes at most this long, s (the farthest 3RRP pose is 0.12 m away: 7.5 s).
const HOMING_MAX_S: f64 = 10.0;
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

impl<H: Hardware> DeviceRuntime<H> {
    pub(super) fn set_state(&mut self, state: DeviceState, events: &mut dyn FnMut(Event)) {
        if self.state != state {
            self.state = state;
            events(Event::StateChanged { state });
        }
        self.report_stop(events);
    }

    /// Reports the protective stop if it changed since the last report.
    pub(super) fn report_stop(&mut self, events: &mut dyn FnMut(Event)) {
        let stop = self.protective_stop();
        if stop != self.reported_stop {
            self.reported_stop = stop;
            events(Event::ProtectiveStopChanged { stop });
        }
    }

    pub(super) fn end_exercise(&mut self, outcome: ExerciseOutcome, events: &mut dyn FnMut(Event)) {
        self.watchdog.disarm_deadman();
        if let Some(ex) = self.exercise.take() {
            self.hardware
                .observe_instruction(self.last_now_s, self.resting_instruction());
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
            Command::Start { token, plan } => self.start(token, plan, events),
            Command::Heartbeat => {
                if self.exercise.is_some() && self.protective.is_none() {
                    self.watchdog.heartbeat(now_s);
                }
                Ok(())
            }
            Command::Pause => self.ramp_exercise_clock(
                now_s,
                DeviceState::Running,
                DeviceState::Paused,
                0.0,
                events,
            ),
            Command::Resume
                if self.state == DeviceState::Stopping
                    && self.protective.is_some_and(|p| p.resumable) =>
            {
                self.resume_after_stop(now_s, events)
            }
            Command::Resume => self.ramp_exercise_clock(
                now_s,
                DeviceState::Paused,
                DeviceState::Running,
                1.0,
                events,
            ),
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
                    self.watchdog.wrote();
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
                    self.act_on(
                        now_s,
                        Verdict::ProtectiveStop(Violation::unmeasured(kind, detail)),
                        events,
                    );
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
                    if !self.limits().at_rest(&self.velocity) {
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

    /// Pause (`Running` → `Paused`, rate 0) or resume (`Paused` → `Running`, rate 1): the
    /// exercise clock's rate ramps over [`PAUSE_RAMP_S`]; already in `to`, nothing to do.
    fn ramp_exercise_clock(
        &mut self,
        now_s: f64,
        from: DeviceState,
        to: DeviceState,
        rate: f64,
        events: &mut dyn FnMut(Event),
    ) -> Result<(), CommandError> {
        match self.state {
            state if state == from => {
                if let Some(ex) = self.exercise.as_mut() {
                    ex.rate = ex.rate.retarget(now_s, rate, PAUSE_RAMP_S);
                }
                self.set_state(to, events);
                Ok(())
            }
            state if state == to => Ok(()),
            state => Err(CommandError::WrongState { state }),
        }
    }

    fn start(
        &mut self,
        token: u64,
        plan: crate::exercise::ExercisePlan,
        events: &mut dyn FnMut(Event),
    ) -> Result<(), CommandError> {
        match self.state {
            DeviceState::Idle => {}
            DeviceState::Running | DeviceState::Paused => return Err(CommandError::Busy),
            DeviceState::Stopping if self.exercise.is_some() => return Err(CommandError::Busy),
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
        self.exercise = Some(ActiveExercise::new(token, plan));
        self.motion = Motion::Exercise;
        self.watchdog.disarm_deadman();
        self.set_state(DeviceState::Running, events);
        Ok(())
    }

    /// Started before the first tick, but the device turned out not to be at home.
    pub(super) fn abort_start_away_from_home(&mut self, events: &mut dyn FnMut(Event)) {
        events(Event::Safety {
            kind: SafetyKind::PositionLimit,
            detail: "the device was not at its home pose when the exercise started",
            measured: None,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
        self.set_state(DeviceState::Idle, events);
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
        let from = self.start_at_hold(&self.home);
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
        let from = self.start_at_hold(&to);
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
        self.watchdog.heartbeat(now_s);
        self.set_state(DeviceState::Running, events);
        Ok(())
    }

    /// Every controlled DoF within `scale` × the start tolerance of home.
    fn within_of_home(&self, scale: f64) -> bool {
        self.actuation.controlled().iter().all(|&i| {
            let tol = scale
                * if self.limits().is_angle(i) {
                    START_TOLERANCE_RAD
                } else {
                    START_TOLERANCE_M
                };
            (self.position[i] - self.home[i]).abs() <= tol
        })
    }

    /// What the patient is asked between exercises and in passive mode
    /// ([`Instruction::resting_on`]).
    pub(super) fn resting_instruction(&self) -> Instruction {
        Instruction::resting_on(&self.description)
    }

    pub(super) fn near_home(&self) -> bool {
        self.within_of_home(1.0)
    }

    /// `target` with the controlled DoFs where the limb is now (a move's start).
    pub(super) fn start_at_limb(&self, target: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        let mut from = *target;
        for &i in self.actuation.controlled() {
            from[i] = self.position[i];
        }
        from
    }

    /// `target` with the controlled DoFs where the hold holds them (a move's start after a
    /// protective stop): the hold's reference, not the limb's position — the impedance goes on
    /// pulling where it pulled, so no load it carried is let go as the move begins (the limb
    /// where the reference is unknown).
    fn start_at_hold(&self, target: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        let mut from = self.start_at_limb(target);
        for &i in self.actuation.controlled() {
            if self.reference.command[i].is_finite() {
                from[i] = self.reference.command[i];
            }
        }
        from
    }

    pub(super) fn begin_homing(&mut self, now_s: f64) {
        self.needs_homing = false;
        let from = self.start_at_limb(&self.home);
        if matches!(self.motion, Motion::Limp) {
            // Drives coming on (start-up, reset): the reference starts where the limb is, so
            // the hold can take over at once — a slow blend would let a weak arm drop.
            self.gains
                .retarget_over(now_s, self.idle_gains, PROTECTIVE_CATCH_S);
        } else {
            self.gains.retarget(now_s, self.idle_gains);
        }
        // Within a tenth of the start tolerance (e.g. a fresh simulator): hold, no move.
        if self.within_of_home(0.1) {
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
    pub(super) fn quintic_move(
        &self,
        now_s: f64,
        from: [f64; MAX_DOFS],
        to: [f64; MAX_DOFS],
        speeds: (f64, f64),
        bounds_s: (f64, f64),
    ) -> QuinticMove {
        let limits = *self.limits();
        QuinticMove {
            from,
            to,
            t0_s: now_s,
            duration_s: QuinticMove::duration_for(
                &from,
                &to,
                self.actuation.controlled(),
                |i| limits.is_angle(i),
                speeds,
                bounds_s,
            ),
        }
    }

    pub(super) fn update_reference(
        &mut self,
        now_s: f64,
        dt_s: f64,
        events: &mut dyn FnMut(Event),
    ) {
        match self.motion {
            Motion::Limp => {
                self.reference.position = [f64::NAN; MAX_DOFS];
                self.reference.velocity = [0.0; MAX_DOFS];
            }
            Motion::Hold(pos) => {
                self.reference.position = pos;
                self.reference.velocity = [0.0; MAX_DOFS];
            }
            Motion::Move(m) => {
                let done = m.sample(
                    now_s,
                    &mut self.reference.position,
                    &mut self.reference.velocity,
                );
                if done {
                    self.move_done(now_s, m.to, events);
                }
            }
            Motion::Exercise => {
                self.exercise_reference(now_s, dt_s, events);
                return;
            }
        }
        self.reference.track();
    }

    /// A point-to-point move arrived at `to`.
    fn move_done(&mut self, now_s: f64, to: [f64; MAX_DOFS], events: &mut dyn FnMut(Event)) {
        if self.rejoining {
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
        } else if self.lowering {
            self.motion = Motion::Hold(to);
            self.lowering = false;
            self.gains.retarget(now_s, self.idle_gains);
            self.set_state(DeviceState::Idle, events);
        } else {
            self.motion = Motion::Hold(to);
            self.homing = false;
            if self.exercise.is_some_and(|e| e.stopping) {
                self.end_exercise(ExerciseOutcome::Stopped, events);
                self.gains.retarget(now_s, self.idle_gains);
                self.set_state(DeviceState::Idle, events);
            }
        }
    }

    fn exercise_reference(&mut self, now_s: f64, dt_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut ex) = self.exercise else {
            self.motion = Motion::Hold(self.home);
            return;
        };
        let step = ex.advance(now_s, dt_s, &self.home, &self.position, &mut self.reference);
        if step.started || step.level_changed {
            self.gains.retarget(now_s, ex.gains(&self.description));
        }
        if step.started {
            self.limb_model_at_tare = None;
            // The therapist's instruction: rest when the device moves you, move otherwise.
            let instruction = match ex.plan.control().law {
                ModeLaw::Impedance => self.resting_instruction(),
                _ => Instruction::Follow,
            };
            self.hardware.observe_instruction(now_s, instruction);
        }
        self.exercise = Some(ex);
        let law = ex.plan.control().law;
        if step.finished {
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
        } else if step.halted {
            // Halted on the path: return home along a quintic, from where the limb is on
            // the DoFs the patient moved, stiffly (the full-support gains).
            let mut from = self.reference.position;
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
}
