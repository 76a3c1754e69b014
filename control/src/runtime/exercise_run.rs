//! The running exercise: its clock (which pauses and stops smoothly), the reference it
//! generates each tick, what the impedance pulls towards in each mode, and the support level
//! assist-as-needed adapts between repetitions.

use super::motion::RateRamp;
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
    /// Σ (normalised tracking error)² on the primary DoFs over the current repetition.
    error_sq_sum: f64,
    /// Samples in `error_sq_sum`.
    error_count: u32,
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
            error_sq_sum: 0.0,
            error_count: 0,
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
        if let ModeLaw::AssistAsNeeded(aan) = law {
            let scale = self.plan.amplitude().max(1e-6);
            for &i in self.plan.primary_dofs() {
                let e = (r.position[i] - position[i]) / scale;
                if e.is_finite() {
                    self.error_sq_sum += e * e;
                    self.error_count += 1;
                }
            }
            if progress.rep > self.rep && self.error_count > 0 {
                let rms = (self.error_sq_sum / self.error_count as f64).sqrt();
                self.level = aan.next_level(self.level, rms);
                self.error_sq_sum = 0.0;
                self.error_count = 0;
                level_changed = !self.stopping;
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
