//! The running exercise: its clock (which pauses and stops smoothly), the reference it
//! generates each tick, what the impedance pulls towards in each mode, and the support level
//! assist-as-needed adapts between repetitions (`control_law::assist_as_needed`).

use super::motion::RateRamp;
use crate::control_law::assist_as_needed::{Adaptation, MAX_PRIMARY};
use crate::control_law::mode_law::ModeLaw;
use crate::control_law::{ImpedanceGains, presets};
use crate::device::DeviceDescription;
use crate::exercise::ExercisePlan;
use crate::sample::{MAX_DOFS, Phase};

/// The reference of one tick: the patient's visual target and what the impedance pulls
/// towards (the same, except on the primary DoFs of a resistive exercise: its start posture).
#[derive(Debug, Clone, Copy)]
pub(super) struct Reference {
    pub position: [f64; MAX_DOFS],
    pub velocity: [f64; MAX_DOFS],
    pub command: [f64; MAX_DOFS],
    pub command_velocity: [f64; MAX_DOFS],
}

impl Reference {
    pub const NONE: Reference = Reference {
        position: [f64::NAN; MAX_DOFS],
        velocity: [0.0; MAX_DOFS],
        command: [f64::NAN; MAX_DOFS],
        command_velocity: [0.0; MAX_DOFS],
    };

    /// Position and velocity as they are, commanded as they are.
    pub fn track(&mut self) {
        self.command = self.position;
        self.command_velocity = self.velocity;
    }
}

/// What one tick of the exercise came to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Advance {
    /// The exercise's first tick (its gains blend in now).
    pub started: bool,
    /// Assist-as-needed changed the support level (the gains follow).
    pub level_changed: bool,
    /// The last repetition is done.
    pub finished: bool,
    /// A stop brought the exercise clock to a halt on the path.
    pub halted: bool,
}

#[derive(Debug, Clone, Copy)]
pub(super) struct ActiveExercise {
    pub token: u64,
    pub plan: ExercisePlan,
    /// Device time of the first tick of the exercise.
    pub started_s: Option<f64>,
    /// Exercise clock, s.
    pub tau_s: f64,
    /// Exercise-clock rate (1 running, 0 paused).
    pub rate: RateRamp,
    /// Stop requested.
    pub stopping: bool,
    pub rep: u32,
    pub phase: Phase,
    /// Support level of the mode law (1 passive, adapted for assist-as-needed).
    pub level: f64,
    /// Assist-as-needed's error record and calibration (`None` in the other modes).
    adaptation: Option<Adaptation>,
}

impl ActiveExercise {
    pub fn new(token: u64, plan: ExercisePlan) -> Self {
        Self {
            token,
            plan,
            started_s: None,
            tau_s: 0.0,
            rate: RateRamp::constant(1.0),
            stopping: false,
            rep: 0,
            phase: Phase::RampIn,
            level: plan.control().initial_level(),
            adaptation: match plan.control().law {
                ModeLaw::AssistAsNeeded(law) => Some(Adaptation::new(
                    law,
                    plan.timing().frequency_hz,
                    plan.amplitude(),
                )),
                _ => None,
            },
        }
    }

    /// The exercise's gains at its current support level.
    pub fn gains(&self, description: &DeviceDescription) -> ImpedanceGains {
        presets::with_mode(
            &self.plan.full_support_gains(description),
            description,
            self.plan.primary_dofs(),
            &self.plan.control().law,
            self.level,
        )
    }

    /// Advances the exercise clock to `now_s` and writes the tick's reference from `home`;
    /// `position` is the limb's (assist-as-needed measures the tracking error on it).
    pub fn advance(
        &mut self,
        now_s: f64,
        dt_s: f64,
        home: &[f64; MAX_DOFS],
        position: &[f64; MAX_DOFS],
        r: &mut Reference,
    ) -> Advance {
        let started = self.started_s.is_none();
        if started {
            self.started_s = Some(now_s);
            self.rate.t0_s = now_s;
        }
        // Mid-point rate: the exercise clock integrates the (smoothly ramping) rate.
        let rate_now = self.rate.rate(now_s);
        let rate_mid = 0.5 * (self.rate.rate(now_s - dt_s) + rate_now);
        self.tau_s += rate_mid * dt_s;

        r.position = *home;
        r.velocity = [0.0; MAX_DOFS];
        let progress = self
            .plan
            .target(self.tau_s, home, &mut r.position, &mut r.velocity);
        for v in r.velocity.iter_mut() {
            *v *= rate_now;
        }
        r.track();
        let law = self.plan.control().law;
        if matches!(law, ModeLaw::Resistive { .. }) {
            let mut anchor = r.position;
            let mut anchor_velocity = r.velocity;
            self.plan
                .anchor(self.tau_s, home, &mut anchor, &mut anchor_velocity);
            for &i in self.plan.primary_dofs() {
                r.command[i] = anchor[i];
                r.command_velocity[i] = anchor_velocity[i] * rate_now;
            }
        }
        let mut level_changed = false;
        if let Some(adaptation) = self.adaptation.as_mut() {
            // The primary DoFs' target and limb position, into fixed arrays.
            let primary = self.plan.primary_dofs();
            let n = primary.len().min(MAX_PRIMARY);
            let (mut target, mut limb) = ([0.0; MAX_PRIMARY], [0.0; MAX_PRIMARY]);
            for (k, &i) in primary.iter().take(n).enumerate() {
                target[k] = r.position[i];
                limb[k] = position[i];
            }
            // Only at full speed: a pause or a stop is no repetition to judge.
            let judged = !self.stopping && rate_now >= 1.0 - 1e-9;
            adaptation.push(now_s, &target[..n], &limb[..n], judged);
            if progress.rep > self.rep {
                let next = adaptation.end_repetition(self.level);
                level_changed = next != self.level && !self.stopping;
                self.level = next;
            }
        }
        self.rep = progress.rep;
        self.phase = progress.phase;
        Advance {
            started,
            level_changed,
            finished: progress.finished,
            halted: !progress.finished && self.stopping && self.rate.done(now_s),
        }
    }
}
