//! The five joint exercises: a sine about a centre on one DoF,
//! `q(τ) = q_home + E(τ) (c − q_home + A sin 2π f τ)`, with the envelope `E` of
//! [`super::timing`] — the movement starts and ends at the home posture and the centre is
//! approached during the first cycle. A posture DoF (the plane of elevation for frontal
//! abduction on AssistOn-Arm) is turned with the same envelope and held.
//!
//! Which DoF each type moves:
//!
//! | type | AssistOn-Arm | 5-DoF device |
//! | --- | --- | --- |
//! | `shoulder_flexion_extension` | 3RRP rotation `flexion_rad` (0 = arm hanging) | `shoulder_flexion_rad` |
//! | `shoulder_abduction_adduction` | `flexion_rad` as elevation in the frontal plane (`abduction_rad` turned to +90°) | `shoulder_abduction_rad` (horizontal) |
//! | `internal_external_rotation` | `ie_rotation_rad` | `ie_rotation_rad` |
//! | `elbow_flexion_extension` | `elbow_rad` | `elbow_rad` |
//! | `pronation_supination` | `pronation_rad` (measured only: `active` mode, on-screen target) | `pronation_rad` |
//!
//! On AssistOn-Arm the GH translations stay compliant during shoulder movements (thesis
//! 000 Ch. 5: 12.5 N/m while theta is driven) so the self-aligning mechanism follows the
//! patient's own scapulohumeral rhythm.
//!
//! Anatomical angles ([`anatomical_offset_rad`], used by the per-patient prescription of
//! [`super::prescription`]): every DoF of the table is already anatomical (0 = arm hanging,
//! elbow extended, forearm and humeral rotation neutral) except the 5-DoF device's
//! `shoulder_flexion_rad`, measured above the transverse plane (0 = upper arm horizontal =
//! 90° of anatomical flexion): anatomical = device + 90° for that DoF.

use core::f64::consts::FRAC_PI_2;

use super::modes::{self, ControlSpec, PrimaryUnit};
use super::schema::{ParamSpec, Values, length_specs};
use super::timing::{Progress, Timing, parse_length};
use super::{ExerciseType, FieldError, Mode, ParamSource, field};
use crate::device::{DeviceDescription, DeviceModel, assiston, oc5};
use crate::sample::MAX_DOFS;

/// Cap on the steady peak reference speed `A 2π f`, rad/s: half the supervisor's 3 rad/s
/// limit, leaving room for tracking overshoot.
pub const MAX_PEAK_SPEED_RAD_PER_S: f64 = 1.5;
/// Cap on the reference speed added by the envelope while it brings the centre and the
/// posture in (`1.875 |Δ| / ramp`), rad/s.
pub const MAX_LEAD_IN_SPEED_RAD_PER_S: f64 = 1.0;
/// Smallest amplitude, rad (1°).
pub const MIN_AMPLITUDE_RAD: f64 = 0.0175;
/// Accepted joint stiffness, N·m/rad.
pub const STIFFNESS_RANGE_NM_PER_RAD: (f64, f64) = (1.0, 200.0);
/// Lowest cycle frequency, Hz.
pub const MIN_FREQUENCY_HZ: f64 = 0.05;
/// Highest cycle frequency, Hz.
pub const MAX_FREQUENCY_HZ: f64 = 1.5;
/// GH translational stiffness while the shoulder is moved on AssistOn-Arm, N/m (000 Ch. 5).
pub const COMPLIANT_TRANSLATION_N_PER_M: f64 = 12.5;
/// Plane of elevation for frontal abduction on AssistOn-Arm, rad (horizontal abduction
/// +90° from the sagittal plane).
pub const FRONTAL_PLANE_RAD: f64 = FRAC_PI_2;
/// Frontal adduction of the human range, rad (000 Table 4.1: 30°).
const FRONTAL_ADDUCTION_RAD: f64 = 30.0 * core::f64::consts::PI / 180.0;

/// A validated joint exercise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointPlan {
    /// DoF moved.
    pub dof: usize,
    /// Home of that DoF, rad.
    pub home_rad: f64,
    /// Centre of the sine, rad.
    pub center_rad: f64,
    /// Amplitude, rad.
    pub amplitude_rad: f64,
    /// Frequency and length.
    pub timing: Timing,
    /// Impedance stiffness on the moved DoF, N·m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Posture DoF turned in and held, with its home and target, rad.
    pub posture: Option<(usize, f64, f64)>,
    /// Mode law.
    pub control: ControlSpec,
}

/// The DoF a joint exercise moves on `model`, and its posture DoF (index, target).
pub fn moved_dof(model: DeviceModel, ty: ExerciseType) -> Option<(usize, Option<(usize, f64)>)> {
    use ExerciseType as T;
    Some(match (model, ty) {
        (DeviceModel::AssistOnArm, T::ShoulderFlexionExtension) => (assiston::FLEXION, None),
        (DeviceModel::AssistOnArm, T::ShoulderAbductionAdduction) => (
            assiston::FLEXION,
            Some((assiston::ABDUCTION, FRONTAL_PLANE_RAD)),
        ),
        (DeviceModel::AssistOnArm, T::InternalExternalRotation) => (assiston::IE_ROTATION, None),
        (DeviceModel::AssistOnArm, T::ElbowFlexionExtension) => (assiston::ELBOW, None),
        (DeviceModel::AssistOnArm, T::PronationSupination) => (assiston::PRONATION, None),
        (DeviceModel::Overconstrained5Dof, T::ShoulderFlexionExtension) => {
            (oc5::SHOULDER_FLEXION, None)
        }
        (DeviceModel::Overconstrained5Dof, T::ShoulderAbductionAdduction) => {
            (oc5::SHOULDER_ABDUCTION, None)
        }
        (DeviceModel::Overconstrained5Dof, T::InternalExternalRotation) => (oc5::IE_ROTATION, None),
        (DeviceModel::Overconstrained5Dof, T::ElbowFlexionExtension) => (oc5::ELBOW, None),
        (DeviceModel::Overconstrained5Dof, T::PronationSupination) => (oc5::PRONATION, None),
        _ => return None,
    })
}

/// What to add to the moved DoF's value of `ty` on `model` to get the anatomical angle of the
/// movement, rad (see the module docs): `π/2` for the 5-DoF device's shoulder flexion (measured
/// above the transverse plane), 0 for every other joint exercise.
pub fn anatomical_offset_rad(model: DeviceModel, ty: ExerciseType) -> f64 {
    match (model, ty) {
        (DeviceModel::Overconstrained5Dof, ExerciseType::ShoulderFlexionExtension) => FRAC_PI_2,
        _ => 0.0,
    }
}

/// Allowed range of the moved DoF, rad: the device description (human ∩ device), narrowed to
/// the human frontal adduction for frontal abduction.
pub fn allowed_range(description: &DeviceDescription, ty: ExerciseType) -> Option<(f64, f64)> {
    let (dof, _) = moved_dof(description.model, ty)?;
    let d = &description.dofs[dof];
    if description.model == DeviceModel::AssistOnArm
        && ty == ExerciseType::ShoulderAbductionAdduction
    {
        return Some((d.min.max(-FRONTAL_ADDUCTION_RAD), d.max));
    }
    Some((d.min, d.max))
}

/// Default stiffness of the moved DoF, N·m/rad (thesis 000 Ch. 5: 50 for the shoulder
/// joints, 100 internal/external rotation, 85 elbow).
pub fn default_stiffness_nm_per_rad(model: DeviceModel, dof: usize) -> f64 {
    match (model, dof) {
        (DeviceModel::AssistOnArm, assiston::IE_ROTATION) => 100.0,
        (DeviceModel::AssistOnArm, assiston::ELBOW) => 85.0,
        _ => 50.0,
    }
}

/// Whether the exercise drives the 3RRP (so it may use the force-feedback loop).
pub fn uses_rrp3(model: DeviceModel, ty: ExerciseType) -> bool {
    model == DeviceModel::AssistOnArm
        && matches!(
            ty,
            ExerciseType::ShoulderFlexionExtension | ExerciseType::ShoulderAbductionAdduction
        )
}

fn deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Parameter specs of a joint exercise on `description` in `mode`.
pub fn specs(description: &DeviceDescription, ty: ExerciseType, mode: Mode) -> Vec<ParamSpec> {
    let Some((lo, hi)) = allowed_range(description, ty) else {
        return Vec::new();
    };
    let (dof, _) = moved_dof(description.model, ty).expect("range implies a DoF");
    let mut specs = vec![
        ParamSpec::number(
            "center_rad",
            "rad",
            (lo, hi),
            "centre of the movement (the range comes from the human range and the device range)",
        ),
        ParamSpec::number(
            "amplitude_rad",
            "rad",
            (MIN_AMPLITUDE_RAD, 0.5 * (hi - lo)),
            "amplitude of the sine about the centre",
        ),
        super::frequency_spec((MIN_FREQUENCY_HZ, MAX_FREQUENCY_HZ), "cycles per second"),
        ParamSpec::number(
            "stiffness_nm_per_rad",
            "N·m/rad",
            STIFFNESS_RANGE_NM_PER_RAD,
            "impedance stiffness on the moved joint",
        )
        .or(default_stiffness_nm_per_rad(description.model, dof)),
    ];
    specs.extend(length_specs());
    specs.extend(modes::mode_specs(
        mode,
        PrimaryUnit::Rotation,
        uses_rrp3(description.model, ty),
    ));
    specs
}

/// Validates a joint exercise. Every problem is reported, each naming its field.
pub fn plan(
    description: &DeviceDescription,
    ty: ExerciseType,
    mode: Mode,
    params: &dyn ParamSource,
) -> Result<JointPlan, Vec<FieldError>> {
    let Some((dof, posture)) = moved_dof(description.model, ty) else {
        return Err(vec![field(
            "type",
            format!("{} is not a joint exercise", ty.as_str()),
        )]);
    };
    let mut errors = Vec::new();
    if let Some(e) = super::availability(description, ty, mode) {
        errors.push(e);
    }
    let specs = specs(description, ty, mode);
    let values = Values::parse(params, &specs, &mut errors);
    let (lo, hi) = allowed_range(description, ty).expect("joint exercise has a range");
    let center = values.number("center_rad");
    let amplitude = values.number("amplitude_rad");
    let frequency = values.number("frequency_hz");
    if let (Some(c), Some(a)) = (center, amplitude)
        && (c - a < lo - 1e-12 || c + a > hi + 1e-12)
    {
        errors.push(field(
            "params.amplitude_rad",
            format!(
                "the movement {:.1}° .. {:.1}° leaves the allowed range {:.1}° .. {:.1}° of {} (human range ∩ device range)",
                deg(c - a),
                deg(c + a),
                deg(lo),
                deg(hi),
                description.dofs[dof].name
            ),
        ));
    }
    let length = parse_length(params, frequency, &mut errors);
    let home_rad = description.home[dof];
    if let (Some(c), Some(a), Some(f), Some(length)) = (center, amplitude, frequency, length) {
        let timing = Timing {
            frequency_hz: f,
            length,
        };
        let peak = a * 2.0 * core::f64::consts::PI * f;
        if peak > MAX_PEAK_SPEED_RAD_PER_S + 1e-12 {
            errors.push(field(
                "params.frequency_hz",
                format!(
                    "peak speed would be {:.0}°/s ({:.1}° at {f} Hz), above the {:.0}°/s limit; lower the frequency or the amplitude",
                    deg(peak),
                    deg(a),
                    deg(MAX_PEAK_SPEED_RAD_PER_S)
                ),
            ));
        }
        let ramp = timing.ramp_duration_s();
        let mut lead_in = (c - home_rad).abs() + a;
        if let Some((p, target)) = posture {
            lead_in = lead_in.max((target - description.home[p]).abs());
        }
        let lead_in_speed = 1.875 * lead_in / ramp;
        if lead_in_speed > MAX_LEAD_IN_SPEED_RAD_PER_S + 1e-12 {
            errors.push(field(
                "params.frequency_hz",
                format!(
                    "moving from the home posture to the exercise during the first cycle ({ramp:.1} s) would reach {:.0}°/s, above {:.0}°/s; lower the frequency or choose a centre closer to {:.0}°",
                    deg(lead_in_speed),
                    deg(MAX_LEAD_IN_SPEED_RAD_PER_S),
                    deg(home_rad)
                ),
            ));
        }
    }
    let control = modes::control_spec(mode, PrimaryUnit::Rotation, &values, &mut errors);
    match (
        center,
        amplitude,
        frequency,
        length,
        values.number("stiffness_nm_per_rad"),
        control,
    ) {
        (
            Some(center_rad),
            Some(amplitude_rad),
            Some(frequency_hz),
            Some(length),
            Some(k),
            Some(control),
        ) if errors.is_empty() => Ok(JointPlan {
            dof,
            home_rad,
            center_rad,
            amplitude_rad,
            timing: Timing {
                frequency_hz,
                length,
            },
            stiffness_nm_per_rad: k,
            posture: posture.map(|(p, target)| (p, description.home[p], target)),
            control,
        }),
        _ => Err(errors),
    }
}

impl JointPlan {
    /// Writes the reference of the moved DoF (and the posture DoF) at `tau_s`.
    pub fn target(
        &self,
        tau_s: f64,
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) -> Progress {
        let (e, e_dot) = self.timing.envelope(tau_s);
        let (u, omega) = self.timing.cycle_phase(tau_s);
        let (s, c) = u.sin_cos();
        let offset = self.center_rad - self.home_rad + self.amplitude_rad * s;
        position[self.dof] = self.home_rad + e * offset;
        velocity[self.dof] = e_dot * offset + e * self.amplitude_rad * omega * c;
        self.posture_target(tau_s, position, velocity);
        self.timing.progress(tau_s)
    }

    /// The start posture the resistive spring pulls towards: the centre, brought in with the
    /// envelope.
    pub fn anchor(
        &self,
        tau_s: f64,
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) {
        let (e, e_dot) = self.timing.envelope(tau_s);
        let offset = self.center_rad - self.home_rad;
        position[self.dof] = self.home_rad + e * offset;
        velocity[self.dof] = e_dot * offset;
        self.posture_target(tau_s, position, velocity);
    }

    fn posture_target(
        &self,
        tau_s: f64,
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) {
        if let Some((p, home, target)) = self.posture {
            let (e, e_dot) = self.timing.envelope(tau_s);
            position[p] = home + e * (target - home);
            velocity[p] = e_dot * (target - home);
        }
    }
}
