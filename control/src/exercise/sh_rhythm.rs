//! Scapulohumeral-rhythm exercise (000 §1.2, §5.3, Fig. 5.8).
//!
//! Humeral elevation `theta(τ) = E(τ) (A/2)(1 − cos 2π f τ)` — from the arm hanging up to `A`
//! and back each cycle — in the sagittal plane (`movement = flexion`) or the frontal plane
//! (`movement = abduction`: the abduction joint turns to +90° with the envelope).
//!
//! * `form = guided`: the 3RRP also moves the GH centre along the SH rhythm of the prescribed
//!   GH:scapulothoracic `ratio` (the girdle model of `patient::girdle`: scapular upward
//!   rotation `β = softplus(theta − 30°)/(1 + ratio)` moving the GH centre on a clavicle of
//!   0.15 m), held with `translation_stiffness_n_per_m`; the mode acts on the elevation.
//! * `form = diagnostic`: the rotation is imposed stiffly and the translations are left
//!   compliant (about 10 N/m, thesis 12.5 N/m) so the GH centre follows the patient's own
//!   rhythm; the GH-centre loop and the SH ratio are measured. Passive mode only.

use core::f64::consts::PI;

use super::joint::{FRONTAL_PLANE_RAD, MAX_PEAK_SPEED_RAD_PER_S, STIFFNESS_RANGE_NM_PER_RAD};
use super::modes::{self, ControlSpec, PrimaryUnit};
use super::schema::{ParamSpec, Values, length_specs};
use super::timing::{Progress, Timing, parse_length};
use super::{FieldError, Mode, ParamSource, field};
use crate::device::{DeviceDescription, assiston};
use crate::patient::GirdleParams;
use crate::sample::MAX_DOFS;

/// Plane of the elevation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShMovement {
    /// Sagittal flexion.
    Flexion,
    /// Frontal abduction.
    Abduction,
}

/// Guided or diagnostic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShForm {
    /// The device guides the GH centre along the prescribed rhythm.
    Guided,
    /// The device imposes the rotation and measures the patient's rhythm.
    Diagnostic,
}

/// Highest peak elevation, rad (150°: the 3RRP rotation limit).
pub const MAX_ELEVATION_RAD: f64 = 150.0 * PI / 180.0;
/// Lowest cycle frequency, Hz.
pub const MIN_FREQUENCY_HZ: f64 = 0.05;
/// Highest cycle frequency, Hz.
pub const MAX_FREQUENCY_HZ: f64 = 0.5;
/// Guided GH hold stiffness default, N/m.
pub const GUIDED_TRANSLATION_N_PER_M: f64 = 2000.0;
/// Diagnostic translational stiffness default, N/m (issue: "about 10 N/m").
pub const DIAGNOSTIC_TRANSLATION_N_PER_M: f64 = 10.0;
/// Diagnostic translations may not be stiffer than this, N/m (else they are not compliant).
pub const MAX_DIAGNOSTIC_TRANSLATION_N_PER_M: f64 = 100.0;

/// A validated SH-rhythm exercise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShRhythmPlan {
    /// Plane.
    pub movement: ShMovement,
    /// Form.
    pub form: ShForm,
    /// Peak elevation, rad.
    pub amplitude_rad: f64,
    /// GH:scapulothoracic ratio guided.
    pub ratio: f64,
    /// Elevation stiffness, N·m/rad.
    pub stiffness_nm_per_rad: f64,
    /// GH translational stiffness, N/m.
    pub translation_stiffness_n_per_m: f64,
    /// Cycles and length.
    pub timing: Timing,
    /// Mode law (on the elevation).
    pub control: ControlSpec,
    girdle: GirdleParams,
    /// Girdle set-point at zero elevation (the softplus knee is not exactly 0 there), m.
    girdle_rest_m: [f64; 2],
}

/// Parameter specs.
pub fn specs(mode: Mode) -> Vec<ParamSpec> {
    let mut specs = vec![
        ParamSpec::choice("movement", &["flexion", "abduction"], "plane of elevation"),
        ParamSpec::choice(
            "form",
            &["guided", "diagnostic"],
            "guided: the device moves the GH centre along the prescribed rhythm; diagnostic: the device imposes the rotation and measures the patient's own rhythm",
        ),
        ParamSpec::number(
            "amplitude_rad",
            "rad",
            (0.1, MAX_ELEVATION_RAD),
            "peak humeral elevation (from the arm hanging)",
        ),
        super::frequency_spec(
            (MIN_FREQUENCY_HZ, MAX_FREQUENCY_HZ),
            "elevation cycles per second",
        ),
        ParamSpec::number(
            "ratio",
            "1",
            (0.5, 5.0),
            "GH:scapulothoracic ratio the guided form follows (healthy 2:1)",
        )
        .or(2.0),
        ParamSpec::number(
            "stiffness_nm_per_rad",
            "N·m/rad",
            STIFFNESS_RANGE_NM_PER_RAD,
            "impedance stiffness on the elevation",
        )
        .or(50.0),
        ParamSpec::number(
            "translation_stiffness_n_per_m",
            "N/m",
            (0.0, super::gh_mobilisation::MAX_STIFFNESS_N_PER_M),
            "GH translational stiffness (guided ≥ 100, default 2000; diagnostic ≤ 100, default 10)",
        )
        .optional(),
    ];
    specs.extend(length_specs());
    specs.extend(modes::mode_specs(mode, PrimaryUnit::Rotation, true));
    specs
}

/// Validates an SH-rhythm exercise on AssistOn-Arm.
pub fn plan(
    _description: &DeviceDescription,
    mode: Mode,
    params: &dyn ParamSource,
) -> Result<ShRhythmPlan, Vec<FieldError>> {
    let mut errors = Vec::new();
    let values = Values::parse(params, &specs(mode), &mut errors);
    let movement = values.choice("movement").map(|m| match m {
        "abduction" => ShMovement::Abduction,
        _ => ShMovement::Flexion,
    });
    let form = values.choice("form").map(|f| match f {
        "diagnostic" => ShForm::Diagnostic,
        _ => ShForm::Guided,
    });
    if form == Some(ShForm::Diagnostic) && mode != Mode::Passive {
        errors.push(field(
            "mode",
            "the diagnostic form of sh_rhythm imposes the rotation and measures the patient's rhythm: it runs in passive mode only".to_string(),
        ));
    }
    let translation = form.and_then(|form| {
        let given = values.number("translation_stiffness_n_per_m");
        match (form, given) {
            (ShForm::Guided, None) => Some(GUIDED_TRANSLATION_N_PER_M),
            (ShForm::Diagnostic, None) => Some(DIAGNOSTIC_TRANSLATION_N_PER_M),
            (ShForm::Guided, Some(k)) if k < super::gh_mobilisation::MIN_STIFFNESS_N_PER_M => {
                errors.push(field(
                    "params.translation_stiffness_n_per_m",
                    format!(
                        "the guided form holds the GH centre on the rhythm: at least {} N/m (got {k} N/m)",
                        super::gh_mobilisation::MIN_STIFFNESS_N_PER_M
                    ),
                ));
                None
            }
            (ShForm::Diagnostic, Some(k)) if k > MAX_DIAGNOSTIC_TRANSLATION_N_PER_M => {
                errors.push(field(
                    "params.translation_stiffness_n_per_m",
                    format!(
                        "the diagnostic form leaves the translations compliant: at most {MAX_DIAGNOSTIC_TRANSLATION_N_PER_M} N/m (got {k} N/m)"
                    ),
                ));
                None
            }
            (_, Some(k)) => Some(k),
        }
    });
    let amplitude = values.number("amplitude_rad");
    let frequency = values.number("frequency_hz");
    let length = parse_length(params, frequency, &mut errors);
    if let (Some(a), Some(f), Some(length)) = (amplitude, frequency, length) {
        let timing = Timing {
            frequency_hz: f,
            length,
        };
        let ramp = timing.ramp_duration_s();
        let speed = 0.5 * a * 2.0 * PI * f + 1.875 * a / ramp;
        let plane_speed = if movement == Some(ShMovement::Abduction) {
            1.875 * FRONTAL_PLANE_RAD / ramp
        } else {
            0.0
        };
        if speed.max(plane_speed) > MAX_PEAK_SPEED_RAD_PER_S {
            errors.push(field(
                "params.frequency_hz",
                format!(
                    "the elevation would move at up to {:.0}°/s, above {:.0}°/s; lower the frequency or the amplitude",
                    speed.max(plane_speed).to_degrees(),
                    MAX_PEAK_SPEED_RAD_PER_S.to_degrees()
                ),
            ));
        }
    }
    let control = modes::control_spec(mode, PrimaryUnit::Rotation, &values, &mut errors);
    match (
        movement,
        form,
        amplitude,
        frequency,
        length,
        values.number("ratio"),
        values.number("stiffness_nm_per_rad"),
        translation,
        control,
    ) {
        (
            Some(movement),
            Some(form),
            Some(amplitude_rad),
            Some(frequency_hz),
            Some(length),
            Some(ratio),
            Some(k),
            Some(kt),
            Some(control),
        ) if errors.is_empty() => {
            let girdle = GirdleParams {
                sh_ratio: ratio,
                ..GirdleParams::default()
            };
            let (girdle_rest_m, _) = crate::patient::girdle_set_point(&girdle, 0.0);
            Ok(ShRhythmPlan {
                movement,
                form,
                amplitude_rad,
                ratio,
                stiffness_nm_per_rad: k,
                translation_stiffness_n_per_m: kt,
                timing: Timing {
                    frequency_hz,
                    length,
                },
                control,
                girdle,
                girdle_rest_m,
            })
        }
        _ => Err(errors),
    }
}

impl ShRhythmPlan {
    /// Writes the elevation, the plane (abduction) and, guided, the GH centre at `tau_s`.
    pub fn target(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) -> Progress {
        let (e, e_dot) = self.timing.envelope(tau_s);
        let (theta, theta_dot) = self.timing.raise_and_lower(tau_s, self.amplitude_rad);
        position[assiston::FLEXION] = home[assiston::FLEXION] + theta;
        velocity[assiston::FLEXION] = theta_dot;
        if self.movement == ShMovement::Abduction {
            let a0 = home[assiston::ABDUCTION];
            position[assiston::ABDUCTION] = a0 + e * (FRONTAL_PLANE_RAD - a0);
            velocity[assiston::ABDUCTION] = e_dot * (FRONTAL_PLANE_RAD - a0);
        }
        if self.form == ShForm::Guided {
            let (p, dp) = crate::patient::girdle_set_point(&self.girdle, theta);
            for (k, dof) in [assiston::GH_X, assiston::GH_Z].into_iter().enumerate() {
                position[dof] = home[dof] + p[k] - self.girdle_rest_m[k];
                velocity[dof] = dp[k] * theta_dot;
            }
        }
        self.timing.progress(tau_s)
    }

    /// The resistive anchor: the arm hanging (the plane still turned for abduction).
    pub fn anchor(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) {
        self.target(tau_s, home, position, velocity);
        super::hang_the_arm(home, position, velocity);
    }
}
