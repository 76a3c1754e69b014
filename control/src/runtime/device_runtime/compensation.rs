//! The runtime's side of the device compensation (`crate::actuation::compensation`): what the
//! running exercise's compensation follows and carries of the limb, the tick's input to it,
//! how a protective stop goes on holding what it carried, and the damping's matched reference
//! velocity.

use super::{DeviceRuntime, LimbLoad, Motion};
use crate::actuation::{Along, Compensation, CompensationInput};
use crate::body::BodyState;
use crate::control_law::ImpedanceGains;
use crate::control_law::mode_law::ModeLaw;
use crate::hardware::Hardware;
use crate::patient::{ForceComponents, PatientParams, arm_added_inertia, arm_weight_force};
use crate::runtime::estimator::VelocityEstimator;
use crate::runtime::exercise_run::ActiveExercise;
use crate::sample::{MAX_DOFS, MAX_FORCES};

impl<H: Hardware> DeviceRuntime<H> {
    /// What the running exercise's device compensation follows: the reference where the
    /// device leads (passive, assist-as-needed), the measured motion where the patient does.
    pub(super) fn compensation_along(law: &ModeLaw) -> Along {
        match law {
            ModeLaw::Impedance | ModeLaw::AssistAsNeeded(_) => Along::Reference,
            ModeLaw::Transparent | ModeLaw::Resistive { .. } => Along::Measured,
        }
    }

    /// What the running exercise's compensation carries of the limb.
    pub(super) fn limb_load(&self, ex: &ActiveExercise) -> LimbLoad {
        let spec = ex.plan.control();
        // Passive: the device carries the whole arm on the exercised joints, and their
        // nominal tissue load; otherwise the prescribed share (`gravity_compensation`).
        let tissue: &'static [usize] = match spec.law {
            ModeLaw::Impedance => ex.plan.primary_dofs(),
            _ => &[],
        };
        let carried = match spec.law {
            ModeLaw::Impedance => 1.0,
            _ => spec.gravity_compensation,
        };
        let mut share = [0.0; MAX_DOFS];
        for &i in ex.plan.primary_dofs() {
            if self.limits().is_angle(i) {
                share[i] = carried;
            }
        }
        LimbLoad { share, tissue }
    }

    /// What the weight of the arm the device carries explains of each interface sensor's
    /// reading at the measured pose: the nominal arm's weight on each task DoF times the
    /// share the exercise (or the stop that holds it) carries; 0 elsewhere. The sensor reads
    /// the limb's load on the device, so a relaxed arm's weight appears on it as it is lifted.
    pub(super) fn carried_weight_on_sensors(&self) -> [f64; MAX_FORCES] {
        let mut out = [0.0; MAX_FORCES];
        let holding = self.protective.is_some() || self.lowering || self.rejoining;
        let share = match (&self.exercise, &self.motion) {
            (Some(ex), Motion::Exercise) => self.limb_load(ex).share,
            _ => match self.held_load {
                Some(load) if holding => load.share,
                _ => return out,
            },
        };
        let Some(task) = self.actuation.task() else {
            return out;
        };
        let weight = self.arm_weight();
        for (&dof, &channel) in task.dofs.iter().zip(&task.sensor) {
            if let Some(w) = out.get_mut(channel) {
                *w = share[dof] * weight[dof];
            }
        }
        out
    }

    /// The device compensation ([`crate::actuation::compensation`]) of the running exercise,
    /// faded with the exercise clock's rate so a pause or a stop takes it out as the reference
    /// comes to rest. From a protective stop on (the catch, the hold, lowering to rest,
    /// rejoining the path) its static part on the task mechanism at the hold's reference,
    /// with the stopped exercise's share of the arm's weight — not the tissue, which would
    /// slow the catch (213 ms to rest after a shove instead of 184 ms) —, so the limb is held
    /// as it was carried, without a step; the moves after it start from the hold's reference
    /// (`start_at_hold`), so nothing it carried is let go either (the joint-held DoFs keep
    /// what held them, [`Self::feedforward`]). None otherwise (homing, idle: the device may be
    /// empty).
    pub(super) fn compensation(
        &mut self,
        now_s: f64,
        dt_s: f64,
        gains: &ImpedanceGains,
    ) -> Compensation {
        let holding = self.protective.is_some() || self.lowering || self.rejoining;
        let (along, load, fade) = match (&self.exercise, &self.motion) {
            // Assist-as-needed is not compensated: its adaptation reads the patient's share
            // from the impedance's torque, and a feed-forward that carries a limp arm reads as
            // the patient's own work (the limp arm's support then falls to 0.70 in 20
            // repetitions instead of staying at 1.0).
            (Some(ex), Motion::Exercise)
                if matches!(ex.plan.control().law, ModeLaw::AssistAsNeeded(_)) =>
            {
                return Compensation::NONE;
            }
            (Some(ex), Motion::Exercise) => (
                Self::compensation_along(&ex.plan.control().law),
                self.limb_load(ex),
                ex.rate.rate(now_s).clamp(0.0, 1.0),
            ),
            // After a protective stop: the weight it carried, not the tissue (the catch must
            // stop the limb), at the hold's reference.
            _ => match self.held_load {
                Some(load) if holding => (
                    Along::Reference,
                    LimbLoad {
                        tissue: &[],
                        ..load
                    },
                    1.0,
                ),
                _ => return Compensation::NONE,
            },
        };
        let r = &self.reference;
        let mut acceleration = [0.0; MAX_DOFS];
        let reference_velocity = if holding {
            [0.0; MAX_DOFS]
        } else {
            r.command_velocity
        };
        if dt_s > 0.0 && !holding {
            for &i in self.actuation.controlled() {
                acceleration[i] =
                    (r.command_velocity[i] - self.previous_command_velocity[i]) / dt_s;
            }
        }
        // The arm model at the pose compensated: the reference on the driven DoFs.
        let mut pose = self.position;
        if along == Along::Reference {
            for &i in self.actuation.controlled() {
                if r.command[i].is_finite() {
                    pose[i] = r.command[i];
                }
            }
        }
        let (mut arm_weight, mut arm_inertia) = ([0.0; MAX_DOFS], [0.0; MAX_DOFS]);
        arm_weight_force(
            self.description.model,
            &self.nominal_arm,
            &pose,
            &mut arm_weight,
        );
        arm_added_inertia(
            self.description.model,
            &self.nominal_arm,
            &pose,
            &mut arm_inertia,
        );
        let mut limb = ForceComponents::default();
        if !load.tissue.is_empty() {
            let mut velocity = self.velocity;
            for &i in self.actuation.controlled() {
                velocity[i] = reference_velocity[i];
            }
            let state = BodyState {
                t_s: now_s,
                position: pose,
                velocity,
            };
            self.nominal_limb.components(&state, &mut limb);
            // On the moved DoFs only: a held DoF's tissue load is the hold's.
            for (i, p) in limb.passive.iter_mut().enumerate() {
                if !load.tissue.contains(&i) {
                    *p = 0.0;
                }
            }
        }
        let r = &self.reference;
        let input = CompensationInput {
            limb_passive: &limb.passive,
            along,
            position: &self.position,
            velocity: &self.velocity,
            reference: &r.command,
            reference_velocity: &reference_velocity,
            reference_acceleration: &acceleration,
            arm_inertia: &arm_inertia,
            arm_weight: &arm_weight,
            arm_weight_share: &load.share,
            joint_stiffness_nm_per_rad: &gains.joint_stiffness_nm_per_rad,
        };
        let Ok(mut c) = self.actuation.compensation(&input) else {
            return Compensation::NONE;
        };
        if holding {
            // The joint-held DoFs keep what held them ([`Self::feedforward`]).
            for &i in self.actuation.joint_held() {
                c.demand.joint_nm[i] = 0.0;
                c.device_effort[i] = 0.0;
                c.modelled_effort[i] = 0.0;
                c.limb_model_effort[i] = 0.0;
            }
        }
        // The modelled loads are reported in full while the compensation fades in or out:
        // whoever carries them (the feed-forward or the impedance), they are not the limb's
        // resistance.
        let (modelled, limb) = (c.modelled_effort, c.limb_model_effort);
        let mut c = c.scaled(fade);
        c.modelled_effort = modelled;
        c.limb_model_effort = limb;
        c
    }

    /// Updates [`Self::matched_command_velocity`]: filtered while the exercise runs (its
    /// reference is smooth), equal to the command velocity otherwise (a hold or a move starts
    /// from the reference as it is).
    pub(super) fn match_command_velocity(&mut self, dt_s: f64) {
        let v = &self.reference.command_velocity;
        if !matches!(self.motion, Motion::Exercise) || dt_s <= 0.0 {
            self.matched_command_velocity = *v;
            return;
        }
        let alpha = VelocityEstimator::smoothing(dt_s);
        for (m, v) in self.matched_command_velocity.iter_mut().zip(v) {
            *m += alpha * (v - *m);
        }
    }

    /// The runtime's nominal limb: the healthy preset, relaxed.
    pub(super) fn relaxed_nominal_limb() -> PatientParams {
        let mut p = PatientParams::default();
        p.voluntary.effort = 0.0;
        p
    }
}
