//! Timing shared by every cyclic exercise: cycle frequency, length (repetitions or duration),
//! and the amplitude envelope `E(τ)` that rises over the first cycle and falls over the last
//! with a quintic smoothstep — so every reference starts and ends at its start posture with
//! no step in position, velocity or acceleration. `τ` is the exercise clock (the runtime slows
//! it to a halt for pause and stop).

use super::envelope::{quintic, quintic_derivative};
use super::{FieldError, ParamSource, field};
use crate::sample::Phase;

/// Most repetitions in one exercise.
pub const MAX_REPETITIONS: u32 = 200;
/// Longest exercise, s (30 min).
pub const MAX_DURATION_S: f64 = 1800.0;

/// How long the exercise runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanLength {
    /// A number of full cycles.
    Repetitions(u32),
    /// A duration, s (the envelope still brings it back to the start posture at the end).
    DurationS(f64),
}

/// Cycle frequency and length of an exercise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Cycle frequency, Hz.
    pub frequency_hz: f64,
    /// Repetitions or duration.
    pub length: PlanLength,
}

/// Where an exercise is at one instant of its clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Ramp-in, steady or ramp-out.
    pub phase: Phase,
    /// Completed cycles.
    pub rep: u32,
    /// The exercise clock reached the end.
    pub finished: bool,
}

impl Timing {
    /// Total length on the exercise clock, s.
    pub fn total_duration_s(&self) -> f64 {
        match self.length {
            PlanLength::Repetitions(n) => n as f64 / self.frequency_hz,
            PlanLength::DurationS(d) => d,
        }
    }

    /// Cycles completed when the exercise ends.
    pub fn total_repetitions(&self) -> u32 {
        match self.length {
            PlanLength::Repetitions(n) => n,
            PlanLength::DurationS(d) => (d * self.frequency_hz + 1e-9).floor() as u32,
        }
    }

    /// Length of the amplitude ramps at each end, s: one cycle, or half the exercise if shorter.
    pub fn ramp_duration_s(&self) -> f64 {
        (1.0 / self.frequency_hz).min(0.5 * self.total_duration_s())
    }

    /// Envelope `E(τ)` and `dE/dτ` (0 before the start and after the end).
    pub fn envelope(&self, tau_s: f64) -> (f64, f64) {
        let total = self.total_duration_s();
        let ramp = self.ramp_duration_s();
        if tau_s <= 0.0 || tau_s >= total {
            (0.0, 0.0)
        } else if tau_s < ramp {
            (
                quintic(tau_s / ramp),
                quintic_derivative(tau_s / ramp) / ramp,
            )
        } else if tau_s > total - ramp {
            let u = (total - tau_s) / ramp;
            (quintic(u), -quintic_derivative(u) / ramp)
        } else {
            (1.0, 0.0)
        }
    }

    /// Cycle phase `u = 2π f τ` (τ clamped to the exercise) and `du/dτ`.
    pub fn cycle_phase(&self, tau_s: f64) -> (f64, f64) {
        let omega = 2.0 * core::f64::consts::PI * self.frequency_hz;
        (omega * tau_s.clamp(0.0, self.total_duration_s()), omega)
    }

    /// Raise-and-lower profile `E(τ) (A/2)(1 − cos 2π f τ)` — from 0 up to `amplitude` and
    /// back each cycle — and its rate.
    pub fn raise_and_lower(&self, tau_s: f64, amplitude: f64) -> (f64, f64) {
        let (e, e_dot) = self.envelope(tau_s);
        let (u, omega) = self.cycle_phase(tau_s);
        let (s, c) = u.sin_cos();
        let half = 0.5 * amplitude;
        (
            e * half * (1.0 - c),
            e_dot * half * (1.0 - c) + e * half * omega * s,
        )
    }

    /// Phase, completed cycles and end flag at `tau_s`.
    pub fn progress(&self, tau_s: f64) -> Progress {
        let total = self.total_duration_s();
        let ramp = self.ramp_duration_s();
        let phase = if tau_s < ramp {
            Phase::RampIn
        } else if tau_s > total - ramp {
            Phase::RampOut
        } else {
            Phase::Steady
        };
        let cycles = (tau_s.max(0.0) * self.frequency_hz + 1e-9).floor();
        Progress {
            phase,
            rep: (cycles as u32).min(self.total_repetitions()),
            finished: tau_s >= total,
        }
    }
}

/// Reads `repetitions` or `duration_s` (exactly one) against the bounds above and the cycle
/// frequency (when it is valid). Every problem goes to `errors`.
pub fn parse_length(
    params: &dyn ParamSource,
    frequency_hz: Option<f64>,
    errors: &mut Vec<FieldError>,
) -> Option<PlanLength> {
    let repetitions = super::optional_number(params, "repetitions", errors);
    let duration_s = super::optional_number(params, "duration_s", errors);
    match (repetitions, duration_s) {
        (Some(_), Some(_)) => {
            errors.push(field(
                "params.duration_s",
                "give either repetitions or duration_s, not both".to_string(),
            ));
            None
        }
        (None, None) => {
            errors.push(field(
                "params.repetitions",
                "either repetitions (whole number ≥ 1) or duration_s is required".to_string(),
            ));
            None
        }
        (Some(n), None) => {
            if n.fract() != 0.0 || !(1.0..=MAX_REPETITIONS as f64).contains(&n) {
                errors.push(field(
                    "params.repetitions",
                    format!(
                        "repetitions must be a whole number from 1 to {MAX_REPETITIONS} (got {n})"
                    ),
                ));
                return None;
            }
            let n = n as u32;
            if let Some(f) = frequency_hz
                && n as f64 / f > MAX_DURATION_S
            {
                errors.push(field(
                    "params.repetitions",
                    format!(
                        "{n} repetitions at {f} Hz take {:.0} s, longer than the {MAX_DURATION_S:.0} s limit",
                        n as f64 / f
                    ),
                ));
            }
            Some(PlanLength::Repetitions(n))
        }
        (None, Some(d)) => {
            let min = frequency_hz.map_or(0.0, |f| 1.0 / f);
            if d.is_nan() || d <= 0.0 || d > MAX_DURATION_S {
                errors.push(field(
                    "params.duration_s",
                    format!(
                        "duration must be greater than 0 s and at most {MAX_DURATION_S:.0} s (got {d} s)"
                    ),
                ));
                None
            } else if d + 1e-9 < min {
                errors.push(field(
                    "params.duration_s",
                    format!(
                        "duration {d} s is shorter than one cycle ({min:.2} s at the given frequency)"
                    ),
                ));
                None
            } else {
                Some(PlanLength::DurationS(d))
            }
        }
    }
}
