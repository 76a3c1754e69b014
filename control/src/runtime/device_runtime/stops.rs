//! The stops of [`DeviceRuntime`]: the one place a verdict (the watchdog's, the host's or the
//! actuation step's) is carried out — category 0 (drives off at once, latched) or category 2
//! (the protective stop: catch the limb, hold it with power on).

use super::{DeviceRuntime, Motion};
use crate::hardware::{ActuatorCommand, Hardware};
use crate::runtime::event::Event;
use crate::runtime::protective::{self, PROTECTIVE_CATCH_S, ProtectiveStop};
use crate::runtime::supervisor::Violation;
use crate::runtime::watchdog::Verdict;
use crate::safety::SafetyKind;
use crate::sample::{DeviceState, ExerciseOutcome, MAX_DOFS};

impl<H: Hardware> DeviceRuntime<H> {
    /// Carries out the watchdog's verdict (or the host's, or the actuation step's): the one
    /// place a stop is begun.
    pub(super) fn act_on(&mut self, now_s: f64, verdict: Verdict, events: &mut dyn FnMut(Event)) {
        match verdict {
            Verdict::Continue => {}
            Verdict::Fault(v) => self.fault(v, events),
            Verdict::ProtectiveStop(v) => self.begin_protective_stop(now_s, v, events),
        }
    }

    /// Category 0 on a command (E-STOP, release): drives off right now, before the next tick
    /// (which keeps them off), latched in `state`, the exercise aborted.
    pub(super) fn drives_off_now(
        &mut self,
        now_s: f64,
        state: DeviceState,
        kind: SafetyKind,
        detail: &'static str,
        events: &mut dyn FnMut(Event),
    ) {
        self.go_limp();
        self.hardware.write(now_s, &self.out);
        self.watchdog.wrote();
        self.set_state(state, events);
        events(Event::Safety {
            kind,
            detail,
            measured: None,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
    }

    pub(super) fn go_limp(&mut self) {
        self.motion = Motion::Limp;
        self.homing = false;
        self.needs_homing = false;
        self.protective = None;
        self.lowering = false;
        self.rejoining = false;
        self.gains.set_zero();
        self.out = ActuatorCommand::DISABLED;
    }

    pub(super) fn fault(&mut self, violation: Violation, events: &mut dyn FnMut(Event)) {
        self.go_limp();
        self.set_state(DeviceState::Fault, events);
        events(Event::Safety {
            kind: violation.kind,
            detail: violation.detail,
            measured: violation.measured,
        });
        self.end_exercise(ExerciseOutcome::Aborted, events);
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
        let exercise_gains = self.exercise.map_or(self.gains.to, |ex| {
            ex.plan.full_support_gains(&self.description)
        });
        // A deadman stop says nothing about the limb: the exercise is kept, held, for the
        // therapist to resume. Every other protective stop ends it.
        self.held_load = self.exercise.map(|ex| self.limb_load(&ex));
        let resumable = violation.kind == SafetyKind::Deadman && self.exercise.is_some();
        if resumable {
            self.watchdog.disarm_deadman();
        } else {
            self.end_exercise(ExerciseOutcome::Aborted, events);
        }
        self.lowering = false;
        self.rejoining = false;
        let controlled = self.actuation.controlled();
        let (catch, omega) = protective::catch_gains(
            &self.description,
            self.limits(),
            controlled,
            &exercise_gains,
            &self.idle_gains,
            &self.nominal_arm,
            &self.position,
        );
        let hold = self.protective_hold(&omega);
        let weight = self.arm_weight();
        for &i in self.actuation.joint_held() {
            self.hold_bias_nm[i] = if self.limits().is_angle(i) && self.effort[i].is_finite() {
                let limit = self.actuation.torque_limit_nm(i);
                (self.effort[i] + weight[i]).clamp(-limit, limit)
            } else {
                0.0
            };
        }
        self.gains.retarget_over(now_s, catch, PROTECTIVE_CATCH_S);
        self.motion = Motion::Hold(hold);
        self.reference.position = hold;
        self.reference.velocity = [0.0; MAX_DOFS];
        self.homing = false;
        self.protective = Some(ProtectiveStop::new(violation.kind, now_s, omega, resumable));
        self.set_state(DeviceState::Stopping, events);
    }

    fn protective_hold(&self, omega: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        protective::hold_pose(
            &self.description,
            self.limits(),
            self.actuation.controlled(),
            &self.home,
            &self.position,
            &self.velocity,
            omega,
        )
    }

    pub(super) fn update_protective(&mut self, now_s: f64, events: &mut dyn FnMut(Event)) {
        let Some(mut p) = self.protective else { return };
        if p.catching(now_s) {
            // While the catch gains blend in, the hold moves with the limb: the spring must
            // not pull it back over ground the weak early catch let it cover.
            let hold = self.protective_hold(&p.omega);
            self.motion = Motion::Hold(hold);
            self.reference.position = hold;
            self.reference.command = hold;
        }
        let just_held = p.update(now_s, self.limits().at_rest(&self.velocity));
        self.protective = Some(p);
        if just_held {
            // Category 2: power stays on, the limb is held where it came to rest.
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
}
