//! Glenohumeral (GH) mobilisation: the 3RRP moves the GH centre through a small pattern about
//! home while the rotation is held at theta = 0 (000 §1.2, §4.1: GH mobilisation — scapular
//! elevation/depression and protraction/retraction).
//!
//! Reference `p(τ) = E(τ) · A · shape(2π f τ)` about home, with an amplitude envelope `E` that
//! rises over the first cycle and falls over the last with a quintic smoothstep, so position,
//! velocity and acceleration are continuous at start and end and the pattern starts and ends at
//! home. `τ` is the exercise clock (the runtime slows it to a halt for pause and stop).

use core::f64::consts::PI;

use super::modes::{self, ControlSpec, PrimaryUnit};
use super::schema::{ParamSpec, Values, length_specs};
use super::timing::{Timing, parse_length};
use super::{FieldError, ParamSource, field};
use crate::device::{DeviceDescription, assiston};
use crate::sample::Phase;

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
pub use super::timing::{MAX_DURATION_S, MAX_REPETITIONS, PlanLength};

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
    /// Frequency and length.
    pub fn timing(&self) -> Timing {
        Timing {
            frequency_hz: self.frequency_hz,
            length: self.length,
        }
    }

    /// Total length on the exercise clock, s.
    pub fn total_duration_s(&self) -> f64 {
        self.timing().total_duration_s()
    }

    /// Cycles completed when the exercise ends.
    pub fn total_repetitions(&self) -> u32 {
        self.timing().total_repetitions()
    }

    /// Length of the amplitude ramps at each end, s.
    pub fn ramp_duration_s(&self) -> f64 {
        self.timing().ramp_duration_s()
    }

    /// Reference at exercise time `tau_s` (clamped to the exercise; home before and after).
    pub fn reference(&self, tau_s: f64) -> GhReference {
        let timing = self.timing();
        let (e, e_dot) = timing.envelope(tau_s);
        let (u, omega) = timing.cycle_phase(tau_s);
        let (shape, shape_du) = self.pattern.shape(u);
        let a = self.amplitude_m;
        let mut position_m = [0.0; 2];
        let mut velocity_m_per_s = [0.0; 2];
        for i in 0..2 {
            position_m[i] = e * a * shape[i];
            velocity_m_per_s[i] = a * (e_dot * shape[i] + e * omega * shape_du[i]);
        }
        let progress = timing.progress(tau_s);
        GhReference {
            position_m,
            velocity_m_per_s,
            phase: progress.phase,
            rep: progress.rep,
            finished: progress.finished,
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

/// Parameter specs (the amplitude's upper bound depends on the pattern: the validator checks
/// it against the GH range).
pub fn specs(mode: super::Mode) -> Vec<ParamSpec> {
    let mut specs = vec![
        ParamSpec::choice(
            "pattern",
            &["elevation", "protraction", "circle", "figure_eight"],
            "path of the GH centre",
        ),
        ParamSpec::number(
            "amplitude_m",
            "m",
            (MIN_AMPLITUDE_M, 0.030),
            "amplitude of the GH movement (limited per pattern by the human GH range)",
        ),
        super::frequency_spec((MIN_FREQUENCY_HZ, MAX_FREQUENCY_HZ), "cycles per second"),
        ParamSpec::number(
            "stiffness_n_per_m",
            "N/m",
            (MIN_STIFFNESS_N_PER_M, MAX_STIFFNESS_N_PER_M),
            "translational impedance stiffness",
        )
        .or(default_stiffness_n_per_m(mode)),
    ];
    specs.extend(length_specs());
    specs.extend(modes::mode_specs(mode, PrimaryUnit::Translation, true));
    specs
}

/// The mode law of a GH mobilisation (its mode-specific parameters).
pub fn control(
    mode: super::Mode,
    params: &dyn ParamSource,
) -> Result<ControlSpec, Vec<FieldError>> {
    let mut errors = Vec::new();
    let values = Values::parse(
        params,
        &modes::mode_specs(mode, PrimaryUnit::Translation, true),
        &mut errors,
    );
    match modes::control_spec(mode, PrimaryUnit::Translation, &values, &mut errors) {
        Some(c) if errors.is_empty() => Ok(c),
        _ => Err(errors),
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

    let length = parse_length(params, frequency_hz, &mut errors);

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
