//! Glenohumeral (GH) mobilisation: the 3RRP moves the GH centre through a small pattern about
//! home while the rotation is held at theta = 0 (000 §1.2, §4.1: GH mobilisation — scapular
//! elevation/depression and protraction/retraction).
//!
//! Reference `p(τ) = E(τ) · A · shape(2π f τ)` about home, with an amplitude envelope `E` that
//! rises over the first cycle and falls over the last with a quintic smoothstep, so position,
//! velocity and acceleration are continuous at start and end and the pattern starts and ends at
//! home. `τ` is the exercise clock (the runtime slows it to a halt for pause and stop).

use core::f64::consts::PI;

use super::envelope::{quintic, quintic_derivative};
use super::{FieldError, ParamSource, field};
use crate::device::{DeviceDescription, assiston};
use crate::runtime::Phase;

/// Lowest accepted frequency, Hz (one cycle per 20 s).
pub const MIN_FREQUENCY_HZ: f64 = 0.05;
/// Highest accepted frequency, Hz (faster GH movements are not a mobilisation any more).
pub const MAX_FREQUENCY_HZ: f64 = 1.0;
/// Cap on the steady-state peak speed of the GH centre, m/s. The envelope adds at most
/// `1.875 f A` on top during the first and last cycle (≤ 30 % of `2π f A`); the supervisor's
/// 0.3 m/s limit leaves ample margin.
pub const MAX_PEAK_SPEED_M_PER_S: f64 = 0.1;
/// Accepted translational stiffness, N/m: below 100 N/m friction dominates; 40 000 N/m is
/// above the thesis' 33 N/mm and still stable at 1 kHz.
pub const MIN_STIFFNESS_N_PER_M: f64 = 100.0;
/// Upper stiffness bound, N/m.
pub const MAX_STIFFNESS_N_PER_M: f64 = 40_000.0;
/// Most repetitions in one exercise.
pub const MAX_REPETITIONS: u32 = 200;
/// Longest exercise, s (30 min).
pub const MAX_DURATION_S: f64 = 1800.0;

/// Shape of the GH movement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GhPattern {
    /// Vertical: `z = A sin u` (scapular elevation/depression).
    Elevation,
    /// Horizontal: `x = A sin u` (scapular protraction/retraction).
    Protraction,
    /// Circle of radius A about home: `(x, z) = A (cos u, sin u)`.
    Circle,
    /// Horizontal figure eight (lemniscate of Gerono): `(x, z) = A (sin u, ½ sin 2u)`.
    FigureEight,
}

impl GhPattern {
    /// Every pattern.
    pub const ALL: [GhPattern; 4] = [
        GhPattern::Elevation,
        GhPattern::Protraction,
        GhPattern::Circle,
        GhPattern::FigureEight,
    ];

    /// Contract name.
    pub fn as_str(&self) -> &'static str {
        match self {
            GhPattern::Elevation => "elevation",
            GhPattern::Protraction => "protraction",
            GhPattern::Circle => "circle",
            GhPattern::FigureEight => "figure_eight",
        }
    }

    /// Inverse of [`GhPattern::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|p| p.as_str() == s)
    }

    /// Unit shape and its derivative with respect to the phase `u`.
    fn shape(&self, u: f64) -> ([f64; 2], [f64; 2]) {
        let (s, c) = u.sin_cos();
        match self {
            GhPattern::Elevation => ([0.0, s], [0.0, c]),
            GhPattern::Protraction => ([s, 0.0], [c, 0.0]),
            GhPattern::Circle => ([c, s], [-s, c]),
            GhPattern::FigureEight => {
                let (s2, c2) = (2.0 * u).sin_cos();
                ([s, 0.5 * s2], [c, c2])
            }
        }
    }

    /// Largest |x| and |z| of the unit shape (the pattern's reach per unit amplitude).
    pub fn extent(&self) -> [f64; 2] {
        match self {
            GhPattern::Elevation => [0.0, 1.0],
            GhPattern::Protraction => [1.0, 0.0],
            GhPattern::Circle => [1.0, 1.0],
            GhPattern::FigureEight => [1.0, 0.5],
        }
    }

    /// Largest speed of the unit shape per unit `u̇` (√2 for the figure eight, at its crossing).
    pub fn peak_speed_factor(&self) -> f64 {
        match self {
            GhPattern::FigureEight => 2f64.sqrt(),
            _ => 1.0,
        }
    }
}

/// How long the exercise runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanLength {
    /// A number of full cycles.
    Repetitions(u32),
    /// A duration, s (the envelope still brings it back to home at the end).
    DurationS(f64),
}

/// A validated GH mobilisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GhMobilisationPlan {
    /// Movement shape.
    pub pattern: GhPattern,
    /// Amplitude A, m.
    pub amplitude_m: f64,
    /// Cycle frequency f, Hz.
    pub frequency_hz: f64,
    /// Repetitions or duration.
    pub length: PlanLength,
    /// Translational impedance stiffness, N/m.
    pub stiffness_n_per_m: f64,
}

/// The reference at one instant of the exercise clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GhReference {
    /// GH position (x m, z m) relative to home.
    pub position_m: [f64; 2],
    /// GH velocity (m/s) with respect to the exercise clock.
    pub velocity_m_per_s: [f64; 2],
    /// Ramp-in, steady or ramp-out.
    pub phase: Phase,
    /// Completed cycles.
    pub rep: u32,
    /// The exercise clock reached the end.
    pub finished: bool,
}

impl GhMobilisationPlan {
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

    /// Envelope E and dE/dτ.
    fn envelope(&self, tau_s: f64) -> (f64, f64) {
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

    /// Reference at exercise time `tau_s` (clamped to the exercise; home before and after).
    pub fn reference(&self, tau_s: f64) -> GhReference {
        let total = self.total_duration_s();
        let omega = 2.0 * PI * self.frequency_hz;
        let (e, e_dot) = self.envelope(tau_s);
        let (shape, shape_du) = self.pattern.shape(omega * tau_s.clamp(0.0, total));
        let a = self.amplitude_m;
        let mut position_m = [0.0; 2];
        let mut velocity_m_per_s = [0.0; 2];
        for i in 0..2 {
            position_m[i] = e * a * shape[i];
            velocity_m_per_s[i] = a * (e_dot * shape[i] + e * omega * shape_du[i]);
        }
        let ramp = self.ramp_duration_s();
        let phase = if tau_s < ramp {
            Phase::RampIn
        } else if tau_s > total - ramp {
            Phase::RampOut
        } else {
            Phase::Steady
        };
        let cycles = (tau_s.max(0.0) * self.frequency_hz + 1e-9).floor();
        let rep = (cycles as u32).min(self.total_repetitions());
        GhReference {
            position_m,
            velocity_m_per_s,
            phase,
            rep,
            finished: tau_s >= total,
        }
    }
}

/// Smallest prescribable amplitude, m: below the 3RRP's tracking error and the
/// scale a therapist can see, a smaller motion is no exercise (assumed, 1 mm).
pub const MIN_AMPLITUDE_M: f64 = 0.001;

/// Default translational stiffness per mode, N/m. Until the mode-specific laws land (next
/// issue) every mode runs the same task-space impedance and differs only in this default:
/// passive is stiff (the device moves the limb), the others progressively softer so the
/// patient's own effort shows.
pub fn default_stiffness_n_per_m(mode: super::Mode) -> f64 {
    match mode {
        super::Mode::Passive => 20_000.0,
        super::Mode::ActiveAssisted => 4_000.0,
        super::Mode::Resistive => 2_000.0,
        super::Mode::Active => 500.0,
    }
}

fn mm(m: f64) -> f64 {
    m * 1000.0
}

/// Validates the GH mobilisation parameters against the device's GH ranges (human ∩ device,
/// `DeviceDescription::dofs`), the speed cap and the frequency / length bounds. Collects every
/// error.
pub fn plan(
    description: &DeviceDescription,
    mode: super::Mode,
    params: &dyn ParamSource,
) -> Result<GhMobilisationPlan, Vec<FieldError>> {
    let mut errors = Vec::new();

    let pattern = match params.text("pattern") {
        Ok(Some(s)) => match GhPattern::parse(s) {
            Some(p) => Some(p),
            None => {
                errors.push(field(
                    "params.pattern",
                    format!("unknown pattern \"{s}\"; expected one of elevation, protraction, circle, figure_eight"),
                ));
                None
            }
        },
        Ok(None) => {
            errors.push(field(
                "params.pattern",
                "pattern is required: one of elevation, protraction, circle, figure_eight"
                    .to_string(),
            ));
            None
        }
        Err(e) => {
            errors.push(e);
            None
        }
    };

    let amplitude_m = super::required_number(params, "amplitude_m", &mut errors).and_then(|a| {
        if a >= MIN_AMPLITUDE_M {
            Some(a)
        } else {
            errors.push(field(
                "params.amplitude_m",
                format!(
                    "amplitude must be at least {:.0} mm (got {:.1} mm)",
                    mm(MIN_AMPLITUDE_M),
                    mm(a)
                ),
            ));
            None
        }
    });

    let frequency_hz = super::required_number(params, "frequency_hz", &mut errors).and_then(|f| {
        if (MIN_FREQUENCY_HZ..=MAX_FREQUENCY_HZ).contains(&f) {
            Some(f)
        } else {
            errors.push(field(
                "params.frequency_hz",
                format!("frequency {f} Hz is outside {MIN_FREQUENCY_HZ} .. {MAX_FREQUENCY_HZ} Hz"),
            ));
            None
        }
    });

    // GH reach allowed by the device description (human ∩ device): symmetric patterns need the
    // smaller side of each range.
    let half_range = |i: usize| {
        let d = &description.dofs[i];
        d.max.min(-d.min)
    };
    let reach = [half_range(assiston::GH_X), half_range(assiston::GH_Z)];
    if let (Some(p), Some(a)) = (pattern, amplitude_m) {
        let ext = p.extent();
        let mut allowed = f64::INFINITY;
        for i in 0..2 {
            if ext[i] > 0.0 {
                allowed = allowed.min(reach[i] / ext[i]);
            }
        }
        if a > allowed + 1e-12 {
            let why = match p {
                GhPattern::Elevation => {
                    "scapular elevation/depression is 30 mm up / 50 mm down in the human range (AssistOn-Arm thesis, Table 4.1)"
                }
                GhPattern::Protraction => {
                    "scapular protraction/retraction is 25 mm / 25 mm in the human range (AssistOn-Arm thesis, Table 4.1)"
                }
                GhPattern::Circle | GhPattern::FigureEight => {
                    "the pattern reaches ±A horizontally and protraction/retraction is 25 mm / 25 mm in the human range (AssistOn-Arm thesis, Table 4.1)"
                }
            };
            errors.push(field(
                "params.amplitude_m",
                format!(
                    "amplitude {:.1} mm exceeds the {:.1} mm allowed for the {} pattern: {why}",
                    mm(a),
                    mm(allowed),
                    p.as_str()
                ),
            ));
        }
        if let Some(r) = description.geometry.rrp3.map(|g| g.workspace_radius_m) {
            // Never binding with the human ranges above, kept so a wider prescription cannot
            // leave the device disc.
            let radius = a * ext[0].hypot(ext[1]);
            if radius > r {
                errors.push(field(
                    "params.amplitude_m",
                    format!("the pattern reaches {:.1} mm from home, beyond the {:.1} mm workspace disc", mm(radius), mm(r)),
                ));
            }
        }
    }

    if let (Some(p), Some(a), Some(f)) = (pattern, amplitude_m, frequency_hz) {
        let peak = 2.0 * PI * f * a * p.peak_speed_factor();
        if peak > MAX_PEAK_SPEED_M_PER_S + 1e-12 {
            errors.push(field(
                "params.frequency_hz",
                format!(
                    "peak GH speed would be {:.1} mm/s ({} pattern, {:.1} mm at {f} Hz), above the {:.0} mm/s limit; lower the frequency or the amplitude",
                    mm(peak),
                    p.as_str(),
                    mm(a),
                    mm(MAX_PEAK_SPEED_M_PER_S)
                ),
            ));
        }
    }

    let repetitions = super::optional_number(params, "repetitions", &mut errors);
    let duration_s = super::optional_number(params, "duration_s", &mut errors);
    let length = match (repetitions, duration_s) {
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
            if n.fract() != 0.0 || n < 1.0 || n > MAX_REPETITIONS as f64 {
                errors.push(field(
                    "params.repetitions",
                    format!(
                        "repetitions must be a whole number from 1 to {MAX_REPETITIONS} (got {n})"
                    ),
                ));
                None
            } else {
                let n = n as u32;
                if let Some(f) = frequency_hz
                    && n as f64 / f > MAX_DURATION_S
                {
                    errors.push(field(
                        "params.repetitions",
                        format!("{n} repetitions at {f} Hz take {:.0} s, longer than the {MAX_DURATION_S:.0} s limit", n as f64 / f),
                    ));
                }
                Some(PlanLength::Repetitions(n))
            }
        }
        (None, Some(d)) => {
            let min = frequency_hz.map_or(0.0, |f| 1.0 / f);
            if d.is_nan() || d <= 0.0 || d > MAX_DURATION_S {
                errors.push(field(
                    "params.duration_s",
                    format!("duration must be greater than 0 s and at most {MAX_DURATION_S:.0} s (got {d} s)"),
                ));
                None
            } else if d + 1e-9 < min {
                errors.push(field(
                    "params.duration_s",
                    format!("duration {d} s is shorter than one cycle ({min:.2} s at the given frequency)"),
                ));
                None
            } else {
                Some(PlanLength::DurationS(d))
            }
        }
    };

    let stiffness_n_per_m = match super::optional_number(params, "stiffness_n_per_m", &mut errors) {
        None => Some(default_stiffness_n_per_m(mode)),
        Some(k) if (MIN_STIFFNESS_N_PER_M..=MAX_STIFFNESS_N_PER_M).contains(&k) => Some(k),
        Some(k) => {
            errors.push(field(
                "params.stiffness_n_per_m",
                format!("stiffness {k} N/m is outside {MIN_STIFFNESS_N_PER_M:.0} .. {MAX_STIFFNESS_N_PER_M:.0} N/m"),
            ));
            None
        }
    };

    match (
        pattern,
        amplitude_m,
        frequency_hz,
        length,
        stiffness_n_per_m,
    ) {
        (
            Some(pattern),
            Some(amplitude_m),
            Some(frequency_hz),
            Some(length),
            Some(stiffness_n_per_m),
        ) if errors.is_empty() => Ok(GhMobilisationPlan {
            pattern,
            amplitude_m,
            frequency_hz,
            length,
            stiffness_n_per_m,
        }),
        _ => Err(errors),
    }
}
