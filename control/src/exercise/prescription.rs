//! Per-patient prescription limits: for each joint movement, the anatomical range a therapist
//! allows this patient (device-facts.md: "Exercise limits are the intersection of the human
//! range, the device range and the per-patient prescription"). The validators of the exercise
//! modules enforce the first two; [`check_prescription`] the third, on a validated plan.
//!
//! Angles are **anatomical**, whatever the device measures:
//!
//! | movement | 0 | + |
//! | --- | --- | --- |
//! | `shoulder_flexion_extension` | arm hanging at the side | forward flexion |
//! | `shoulder_abduction_adduction` | what that exercise type turns on the device: AssistOn-Arm elevation in the frontal plane (0 = arm hanging); 5-DoF device horizontal abduction (0 = arm in the sagittal plane) | abduction |
//! | `internal_external_rotation` | neutral | as the device's `ie_rotation_rad` |
//! | `elbow_flexion_extension` | elbow extended | flexion |
//! | `pronation_supination` | neutral | pronation |
//!
//! The device DoFs are anatomical already except the 5-DoF device's `shoulder_flexion_rad`
//! (measured above the transverse plane: anatomical = device + 90°), see
//! [`super::joint::anatomical_offset_rad`].
//!
//! A limit must lie within the human range of its movement ([`normative_range`], 000 Tables
//! 4.1/4.2 as in device-facts.md). For `shoulder_abduction_adduction` that is the union of the
//! two movements the key stands for (frontal −30°..180°, the adduction of
//! `joint::FRONTAL_ADDUCTION_RAD` and elevation to overhead; horizontal −50°..120°), so one
//! prescription serves both devices.
//!
//! What is compared ([`ExercisePlan::movement_range`]): the movement the exercise asks of the
//! patient on its moved joint, not the lead-in from the home posture. A joint exercise's
//! reference starts and ends at home and reaches its centre during the first cycle; the home
//! posture is the device's rest pose, allowed whatever the prescription, so only the sine's
//! excursion `centre ± amplitude` is checked ([`ExercisePlan::reference_range`] gives the span
//! including home). The elevation exercises (`sh_rhythm`, the arm raise of
//! `scapular_stabilisation`) lower the arm to hanging in every cycle, so their range is
//! `home .. home + amplitude`.

use core::f64::consts::PI;

use super::{ExercisePlan, ExerciseType, FieldError, PlanDetail, ShMovement, field, joint};
use crate::device::{DeviceDescription, DeviceModel, assiston};

/// The five joint movements a prescription may limit, in contract order (the index of
/// [`Prescription`]'s array).
pub const MOVEMENTS: [ExerciseType; 5] = [
    ExerciseType::ShoulderFlexionExtension,
    ExerciseType::ShoulderAbductionAdduction,
    ExerciseType::InternalExternalRotation,
    ExerciseType::ElbowFlexionExtension,
    ExerciseType::PronationSupination,
];

/// Tolerance of the comparisons, rad (JSON round trips of the same number).
pub const EPSILON_RAD: f64 = 1e-9;

const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// Index of `movement` in [`MOVEMENTS`]; `None` for the GH types.
pub fn movement_index(movement: ExerciseType) -> Option<usize> {
    MOVEMENTS.iter().position(|m| *m == movement)
}

/// Plain-language name of a joint movement (`"elbow flexion/extension"`).
pub fn movement_label(movement: ExerciseType) -> &'static str {
    match movement {
        ExerciseType::ShoulderFlexionExtension => "shoulder flexion/extension",
        ExerciseType::ShoulderAbductionAdduction => "shoulder abduction/adduction",
        ExerciseType::InternalExternalRotation => "internal/external rotation",
        ExerciseType::ElbowFlexionExtension => "elbow flexion/extension",
        ExerciseType::PronationSupination => "pronation/supination",
        other => other.as_str(),
    }
}

/// The human range of a joint movement, anatomical, rad (000 Tables 4.1/4.2 as in
/// device-facts.md): shoulder flexion −50°..180°, shoulder abduction −50°..180° (the union of
/// frontal −30°..180° and horizontal −50°..120°, see the module docs), internal/external
/// rotation −90°..90° (not in the tables; the ±90° `ie_rotation_rad` assumes), elbow 0°..146°,
/// pronation (+) −90°..80°. `None` for the GH types.
pub fn normative_range(movement: ExerciseType) -> Option<(f64, f64)> {
    Some(match movement {
        ExerciseType::ShoulderFlexionExtension => (deg(-50.0), deg(180.0)),
        ExerciseType::ShoulderAbductionAdduction => (deg(-50.0), deg(180.0)),
        ExerciseType::InternalExternalRotation => (deg(-90.0), deg(90.0)),
        ExerciseType::ElbowFlexionExtension => (0.0, deg(146.0)),
        ExerciseType::PronationSupination => (deg(-90.0), deg(80.0)),
        _ => return None,
    })
}

/// A patient's prescription: per joint movement an optional anatomical range `(min, max)`, rad,
/// `min < max`, both within [`normative_range`]. `Copy`, no allocation; built only through
/// [`Prescription::set`] (which validates), so every value is a valid prescription.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Prescription {
    limits: [Option<(f64, f64)>; 5],
}

impl Prescription {
    /// No limit on any movement.
    pub const NONE: Prescription = Prescription { limits: [None; 5] };

    /// The limit of `movement`, anatomical rad (`None`: no limit, or not a joint movement).
    pub fn limit(&self, movement: ExerciseType) -> Option<(f64, f64)> {
        self.limits[movement_index(movement)?]
    }

    /// Sets the limit of `movement` to `min_rad .. max_rad` (anatomical). `Err` names the field
    /// relative to the prescription object (`elbow_flexion_extension.max_rad`); the prescription
    /// is unchanged then.
    pub fn set(
        &mut self,
        movement: ExerciseType,
        min_rad: f64,
        max_rad: f64,
    ) -> Result<(), FieldError> {
        let (Some(index), Some((lo, hi))) = (movement_index(movement), normative_range(movement))
        else {
            return Err(field(
                movement.as_str(),
                format!(
                    "{} is not a joint movement a prescription may limit",
                    movement.as_str()
                ),
            ));
        };
        let name = movement.as_str();
        for (key, v) in [("min_rad", min_rad), ("max_rad", max_rad)] {
            if !v.is_finite() {
                return Err(field(
                    &format!("{name}.{key}"),
                    "must be a finite number".into(),
                ));
            }
            if v < lo - EPSILON_RAD || v > hi + EPSILON_RAD {
                return Err(field(
                    &format!("{name}.{key}"),
                    format!(
                        "{:.1}° is outside the human range {:.1}° .. {:.1}° of {}",
                        v.to_degrees(),
                        lo.to_degrees(),
                        hi.to_degrees(),
                        movement_label(movement)
                    ),
                ));
            }
        }
        if min_rad >= max_rad {
            return Err(field(
                &format!("{name}.max_rad"),
                format!(
                    "must be greater than the minimum, min_rad ({:.1}° is not above {:.1}°)",
                    max_rad.to_degrees(),
                    min_rad.to_degrees()
                ),
            ));
        }
        self.limits[index] = Some((min_rad, max_rad));
        Ok(())
    }

    /// [`Prescription::set`] on a copy (builder style).
    pub fn with(
        mut self,
        movement: ExerciseType,
        min_rad: f64,
        max_rad: f64,
    ) -> Result<Self, FieldError> {
        self.set(movement, min_rad, max_rad)?;
        Ok(self)
    }

    /// Removes the limit of `movement`.
    pub fn clear(&mut self, movement: ExerciseType) {
        if let Some(i) = movement_index(movement) {
            self.limits[i] = None;
        }
    }

    /// Whether no movement is limited.
    pub fn is_empty(&self) -> bool {
        self.limits.iter().all(Option::is_none)
    }

    /// The limited movements with their ranges, in [`MOVEMENTS`] order.
    pub fn iter(&self) -> impl Iterator<Item = (ExerciseType, f64, f64)> + '_ {
        MOVEMENTS
            .iter()
            .zip(self.limits.iter())
            .filter_map(|(m, l)| l.map(|(lo, hi)| (*m, lo, hi)))
    }
}

/// Shoulder flexion (3RRP theta) of the device's home posture, rad: the elevation exercises
/// raise the arm from there.
fn home_elevation(model: DeviceModel) -> f64 {
    match model {
        DeviceModel::AssistOnArm => DeviceDescription::for_model(model).home[assiston::FLEXION],
        DeviceModel::Overconstrained5Dof => 0.0,
    }
}

impl ExercisePlan {
    /// The anatomical range (rad) the plan's reference asks of the patient on its moved joint
    /// movement, and which movement that is: what [`check_prescription`] compares.
    ///
    /// * the five joint exercises: the sine's excursion `centre ± amplitude` (plus the
    ///   anatomical offset of the DoF); the lead-in from and back to the home posture is not
    ///   included (see [`ExercisePlan::reference_range`]);
    /// * `sh_rhythm`: the elevation from home (the arm hanging) to `home + amplitude`, as
    ///   shoulder flexion or (frontal) abduction per its `movement`;
    /// * `scapular_stabilisation`: the arm raise `home .. home + arm_amplitude_rad` as shoulder
    ///   flexion; `None` when the arm does not move (`arm_amplitude_rad = 0`);
    /// * `gh_mobilisation`: `None` (GH translations, no joint movement).
    pub fn movement_range(&self) -> Option<(ExerciseType, f64, f64)> {
        match &self.detail {
            PlanDetail::GhMobilisation(..) => None,
            PlanDetail::ScapularStabilisation(p) => {
                if p.arm_amplitude_rad <= 0.0 {
                    return None;
                }
                let movement = ExerciseType::ShoulderFlexionExtension;
                let h =
                    home_elevation(self.model) + joint::anatomical_offset_rad(self.model, movement);
                Some((movement, h, h + p.arm_amplitude_rad))
            }
            PlanDetail::ShRhythm(p) => {
                let movement = match p.movement {
                    ShMovement::Flexion => ExerciseType::ShoulderFlexionExtension,
                    ShMovement::Abduction => ExerciseType::ShoulderAbductionAdduction,
                };
                let h =
                    home_elevation(self.model) + joint::anatomical_offset_rad(self.model, movement);
                Some((movement, h, h + p.amplitude_rad))
            }
            PlanDetail::Joint(p) => {
                let off = joint::anatomical_offset_rad(self.model, self.exercise_type);
                Some((
                    self.exercise_type,
                    p.center_rad - p.amplitude_rad + off,
                    p.center_rad + p.amplitude_rad + off,
                ))
            }
        }
    }

    /// Like [`ExercisePlan::movement_range`], but the whole span the reference covers on that
    /// movement: for a joint exercise also the home posture it starts from and returns to
    /// (`min(home, centre − amplitude) .. max(home, centre + amplitude)`); the elevation
    /// exercises start at home already, so it is their movement range.
    pub fn reference_range(&self) -> Option<(ExerciseType, f64, f64)> {
        let (movement, lo, hi) = self.movement_range()?;
        match &self.detail {
            PlanDetail::Joint(p) => {
                let home = p.home_rad + joint::anatomical_offset_rad(self.model, movement);
                Some((movement, lo.min(home), hi.max(home)))
            }
            _ => Some((movement, lo, hi)),
        }
    }
}

/// The request field to blame for a plan leaving its prescription: the centre when it lies
/// outside the prescribed range itself, else the amplitude.
fn blamed_field(plan: &ExercisePlan, lo: f64, hi: f64) -> &'static str {
    match plan.detail() {
        PlanDetail::Joint(p) => {
            let c = p.center_rad + joint::anatomical_offset_rad(plan.model(), plan.exercise_type());
            if c < lo - EPSILON_RAD || c > hi + EPSILON_RAD {
                "params.center_rad"
            } else {
                "params.amplitude_rad"
            }
        }
        PlanDetail::ScapularStabilisation(_) => "params.arm_amplitude_rad",
        _ => "params.amplitude_rad",
    }
}

/// Whether `plan` keeps within the patient's prescription `p` ([`ExercisePlan::movement_range`]
/// inside the limit of its movement, within [`EPSILON_RAD`]). A movement without a limit, or a
/// plan without a joint movement, passes. The error names `params.amplitude_rad` (or
/// `params.center_rad` when the centre itself is outside; `params.arm_amplitude_rad` for
/// scapular stabilisation).
pub fn check_prescription(plan: &ExercisePlan, p: &Prescription) -> Result<(), FieldError> {
    let Some((movement, lo, hi)) = plan.movement_range() else {
        return Ok(());
    };
    let Some((min, max)) = p.limit(movement) else {
        return Ok(());
    };
    if lo >= min - EPSILON_RAD && hi <= max + EPSILON_RAD {
        return Ok(());
    }
    let off = match plan.detail() {
        PlanDetail::Joint(_) => joint::anatomical_offset_rad(plan.model(), movement),
        _ => 0.0,
    };
    let convention = if off != 0.0 {
        format!(
            " (anatomical angles: this device's 0° is {:.0}° of anatomical flexion)",
            off.to_degrees()
        )
    } else {
        String::new()
    };
    Err(field(
        blamed_field(plan, min, max),
        format!(
            "the movement {:.1}° .. {:.1}° leaves the patient's prescribed range {:.1}° .. {:.1}° for {}{convention}",
            lo.to_degrees(),
            hi.to_degrees(),
            min.to_degrees(),
            max.to_degrees(),
            movement_label(movement)
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exercise::ParamValue::{Number as N, Text as T};
    use crate::exercise::{Mode, ParamList, ParamValue, plan_exercise};
    use approx::assert_abs_diff_eq;
    use proptest::prelude::*;

    const EPS: f64 = 1e-12;

    fn desc(model: DeviceModel) -> DeviceDescription {
        DeviceDescription::for_model(model)
    }

    fn joint_plan(
        model: DeviceModel,
        ty: ExerciseType,
        center: f64,
        amplitude: f64,
    ) -> ExercisePlan {
        let mode = if model == DeviceModel::AssistOnArm && ty == ExerciseType::PronationSupination {
            Mode::Active
        } else {
            Mode::Passive
        };
        plan_exercise(
            &desc(model),
            ty,
            mode,
            &ParamList(&[
                ("center_rad", N(center)),
                ("amplitude_rad", N(amplitude)),
                ("frequency_hz", N(0.1)),
                ("repetitions", N(2.0)),
            ]),
        )
        .expect("a valid joint plan")
    }

    fn sh(movement: &str, amplitude: f64) -> ExercisePlan {
        plan_exercise(
            &desc(DeviceModel::AssistOnArm),
            ExerciseType::ShRhythm,
            Mode::Passive,
            &ParamList(&[
                ("movement", T(movement)),
                ("form", T("guided")),
                ("amplitude_rad", N(amplitude)),
                ("frequency_hz", N(0.1)),
                ("repetitions", N(2.0)),
            ]),
        )
        .expect("a valid sh_rhythm plan")
    }

    fn elbow_limit(lo_deg: f64, hi_deg: f64) -> Prescription {
        Prescription::NONE
            .with(
                ExerciseType::ElbowFlexionExtension,
                lo_deg.to_radians(),
                hi_deg.to_radians(),
            )
            .unwrap()
    }

    #[test]
    fn none_limits_nothing() {
        assert!(Prescription::NONE.is_empty());
        assert_eq!(Prescription::default(), Prescription::NONE);
        for m in MOVEMENTS {
            assert_eq!(Prescription::NONE.limit(m), None);
        }
        let plan = joint_plan(
            DeviceModel::AssistOnArm,
            ExerciseType::ElbowFlexionExtension,
            1.3,
            0.3,
        );
        assert!(check_prescription(&plan, &Prescription::NONE).is_ok());
    }

    #[test]
    fn set_validates_and_names_the_field() {
        let mut p = Prescription::NONE;
        let e = p
            .set(ExerciseType::ElbowFlexionExtension, 0.3, 3.0)
            .unwrap_err();
        assert_eq!(e.field, "elbow_flexion_extension.max_rad");
        assert!(e.message.contains("146.0°"), "{}", e.message);
        let e = p
            .set(ExerciseType::ElbowFlexionExtension, 1.0, 0.5)
            .unwrap_err();
        assert_eq!(e.field, "elbow_flexion_extension.max_rad");
        let e = p
            .set(ExerciseType::ElbowFlexionExtension, 1.0, 1.0)
            .unwrap_err();
        assert_eq!(e.field, "elbow_flexion_extension.max_rad");
        let e = p
            .set(ExerciseType::PronationSupination, -2.0, 0.5)
            .unwrap_err();
        assert_eq!(e.field, "pronation_supination.min_rad");
        let e = p
            .set(ExerciseType::ShoulderFlexionExtension, f64::NAN, 0.5)
            .unwrap_err();
        assert_eq!(e.field, "shoulder_flexion_extension.min_rad");
        assert!(
            p.set(ExerciseType::GhMobilisation, 0.0, 0.1).is_err(),
            "GH types are not joint movements"
        );
        assert!(p.is_empty(), "a refused limit changes nothing");
        p.set(ExerciseType::ElbowFlexionExtension, 0.3, 2.0)
            .unwrap();
        p.set(ExerciseType::ShoulderFlexionExtension, -0.2, 1.4)
            .unwrap();
        let all: Vec<_> = p.iter().collect();
        assert_eq!(
            all,
            [
                (ExerciseType::ShoulderFlexionExtension, -0.2, 1.4),
                (ExerciseType::ElbowFlexionExtension, 0.3, 2.0)
            ]
        );
        p.clear(ExerciseType::ElbowFlexionExtension);
        assert_eq!(p.limit(ExerciseType::ElbowFlexionExtension), None);
        // The frontal and horizontal abduction ranges together.
        p.set(
            ExerciseType::ShoulderAbductionAdduction,
            (-50.0f64).to_radians(),
            (180.0f64).to_radians(),
        )
        .unwrap();
    }

    #[test]
    fn a_joint_movement_range_is_the_sine_excursion() {
        let plan = joint_plan(
            DeviceModel::AssistOnArm,
            ExerciseType::ElbowFlexionExtension,
            1.0,
            0.3,
        );
        let (m, lo, hi) = plan.movement_range().unwrap();
        assert_eq!(m, ExerciseType::ElbowFlexionExtension);
        assert_abs_diff_eq!(lo, 0.7, epsilon = EPS);
        assert_abs_diff_eq!(hi, 1.3, epsilon = EPS);
        // The reference starts at home (90°), above the excursion.
        let (_, rlo, rhi) = plan.reference_range().unwrap();
        assert_abs_diff_eq!(rlo, 0.7, epsilon = EPS);
        assert_abs_diff_eq!(rhi, 90f64.to_radians(), epsilon = EPS);
    }

    #[test]
    fn the_5dof_shoulder_flexion_is_anatomical_plus_90_degrees() {
        let plan = joint_plan(
            DeviceModel::Overconstrained5Dof,
            ExerciseType::ShoulderFlexionExtension,
            0.3,
            0.2,
        );
        let (m, lo, hi) = plan.movement_range().unwrap();
        assert_eq!(m, ExerciseType::ShoulderFlexionExtension);
        assert_abs_diff_eq!(lo, 0.1 + core::f64::consts::FRAC_PI_2, epsilon = EPS);
        assert_abs_diff_eq!(hi, 0.5 + core::f64::consts::FRAC_PI_2, epsilon = EPS);
        // A prescription of 0°..90° anatomical flexion refuses it, naming the centre.
        let p = Prescription::NONE
            .with(
                ExerciseType::ShoulderFlexionExtension,
                0.0,
                core::f64::consts::FRAC_PI_2,
            )
            .unwrap();
        let e = check_prescription(&plan, &p).unwrap_err();
        assert_eq!(e.field, "params.center_rad");
        assert!(e.message.contains("anatomical"), "{}", e.message);
        // The AssistOn-Arm measures flexion from the arm hanging: the same numbers pass.
        let arm = joint_plan(
            DeviceModel::AssistOnArm,
            ExerciseType::ShoulderFlexionExtension,
            0.3,
            0.2,
        );
        assert!(check_prescription(&arm, &p).is_ok());
    }

    #[test]
    fn the_amplitude_is_blamed_when_the_centre_is_inside() {
        // Elbow 10°..80° against 5°..60°.
        let plan = joint_plan(
            DeviceModel::AssistOnArm,
            ExerciseType::ElbowFlexionExtension,
            45f64.to_radians(),
            35f64.to_radians(),
        );
        let e = check_prescription(&plan, &elbow_limit(5.0, 60.0)).unwrap_err();
        assert_eq!(e.field, "params.amplitude_rad");
        assert_eq!(
            e.message,
            "the movement 10.0° .. 80.0° leaves the patient's prescribed range 5.0° .. 60.0° for elbow flexion/extension"
        );
        // The centre outside: the centre is blamed.
        let e = check_prescription(&plan, &elbow_limit(50.0, 100.0)).unwrap_err();
        assert_eq!(e.field, "params.center_rad");
        // Exactly the prescribed range passes; other movements' limits do not matter.
        assert!(check_prescription(&plan, &elbow_limit(10.0, 80.0)).is_ok());
        let other = Prescription::NONE
            .with(ExerciseType::PronationSupination, -0.1, 0.1)
            .unwrap();
        assert!(check_prescription(&plan, &other).is_ok());
    }

    #[test]
    fn the_home_posture_is_not_checked() {
        // Home is 90° of elbow flexion; the excursion 40°..60° is inside 30°..70°.
        let plan = joint_plan(
            DeviceModel::AssistOnArm,
            ExerciseType::ElbowFlexionExtension,
            50f64.to_radians(),
            10f64.to_radians(),
        );
        assert!(check_prescription(&plan, &elbow_limit(30.0, 70.0)).is_ok());
    }

    #[test]
    fn sh_rhythm_maps_its_elevation_to_flexion_or_abduction() {
        let flexion = sh("flexion", 1.2);
        let (m, lo, hi) = flexion.movement_range().unwrap();
        assert_eq!(m, ExerciseType::ShoulderFlexionExtension);
        assert_abs_diff_eq!(lo, 0.0, epsilon = EPS);
        assert_abs_diff_eq!(hi, 1.2, epsilon = EPS);
        let abduction = sh("abduction", 1.0);
        let (m, _, hi) = abduction.movement_range().unwrap();
        assert_eq!(m, ExerciseType::ShoulderAbductionAdduction);
        assert_abs_diff_eq!(hi, 1.0, epsilon = EPS);
        let p = Prescription::NONE
            .with(ExerciseType::ShoulderAbductionAdduction, 0.0, 0.8)
            .unwrap();
        assert!(check_prescription(&flexion, &p).is_ok());
        let e = check_prescription(&abduction, &p).unwrap_err();
        assert_eq!(e.field, "params.amplitude_rad");
        assert!(e.message.contains("57.3°"), "{}", e.message);
        assert!(e.message.contains("shoulder abduction/adduction"));
    }

    #[test]
    fn scapular_and_gh_ranges() {
        let d = desc(DeviceModel::AssistOnArm);
        let scap = |a: f64| {
            plan_exercise(
                &d,
                ExerciseType::ScapularStabilisation,
                Mode::Passive,
                &ParamList(&[
                    ("target_x_m", N(0.0)),
                    ("target_z_m", N(0.0)),
                    ("stiffness_n_per_m", N(1000.0)),
                    ("arm_amplitude_rad", N(a)),
                    ("frequency_hz", N(0.1)),
                    ("repetitions", N(2.0)),
                ]),
            )
            .expect("a valid scapular plan")
        };
        let (m, lo, hi) = scap(0.6).movement_range().unwrap();
        assert_eq!(m, ExerciseType::ShoulderFlexionExtension);
        assert_abs_diff_eq!(lo, 0.0, epsilon = EPS);
        assert_abs_diff_eq!(hi, 0.6, epsilon = EPS);
        let p = Prescription::NONE
            .with(ExerciseType::ShoulderFlexionExtension, 0.0, 0.5)
            .unwrap();
        assert_eq!(
            check_prescription(&scap(0.6), &p).unwrap_err().field,
            "params.arm_amplitude_rad"
        );
        assert_eq!(scap(0.0).movement_range(), None);
        let gh = plan_exercise(
            &d,
            ExerciseType::GhMobilisation,
            Mode::Passive,
            &ParamList(&[
                ("pattern", T("circle")),
                ("amplitude_m", N(0.01)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(2.0)),
            ]),
        )
        .unwrap();
        assert_eq!(gh.movement_range(), None);
        assert!(check_prescription(&gh, &p).is_ok());
    }

    fn home_array(home: &[f64]) -> [f64; crate::sample::MAX_DOFS] {
        let mut a = [0.0; crate::sample::MAX_DOFS];
        a[..home.len()].copy_from_slice(home);
        a
    }

    fn any_prescription() -> impl Strategy<Value = Prescription> {
        proptest::collection::vec(proptest::option::of((0.0..1.0f64, 0.0..1.0f64)), 5).prop_map(
            |limits| {
                let mut p = Prescription::NONE;
                for (m, l) in MOVEMENTS.into_iter().zip(limits) {
                    if let Some((a, b)) = l {
                        let (lo, hi) = normative_range(m).unwrap();
                        let (a, b) = (a.min(b), a.max(b));
                        let min = lo + a * (hi - lo);
                        let max = lo + b * (hi - lo);
                        if min < max {
                            p.set(m, min, max).expect("inside the human range");
                        }
                    }
                }
                p
            },
        )
    }

    /// An accepted plan from random parameters (joint exercises on both devices, both
    /// elevation exercises), or `None` when the validators refuse them.
    fn any_plan() -> impl Strategy<Value = Option<ExercisePlan>> {
        (
            0usize..7,
            0.0..1.0f64,
            0.0..1.0f64,
            0.05..0.3f64,
            any::<bool>(),
        )
            .prop_map(|(k, u, v, f, oc5)| {
                let model = if oc5 {
                    DeviceModel::Overconstrained5Dof
                } else {
                    DeviceModel::AssistOnArm
                };
                let d = desc(model);
                let length: (&str, ParamValue<'_>) = ("repetitions", N(4.0));
                match k {
                    0..=4 => {
                        let ty = MOVEMENTS[k];
                        let (lo, hi) = joint::allowed_range(&d, ty)?;
                        let c = lo + u * (hi - lo);
                        let a = 0.0175 + v * 0.5 * (hi - lo);
                        let mode = if d.dofs[joint::moved_dof(model, ty)?.0].kind
                            == crate::device::DofKind::Measured
                        {
                            Mode::Active
                        } else {
                            Mode::Passive
                        };
                        plan_exercise(
                            &d,
                            ty,
                            mode,
                            &ParamList(&[
                                ("center_rad", N(c)),
                                ("amplitude_rad", N(a)),
                                ("frequency_hz", N(f)),
                                length,
                            ]),
                        )
                        .ok()
                    }
                    5 => plan_exercise(
                        &desc(DeviceModel::AssistOnArm),
                        ExerciseType::ShRhythm,
                        Mode::Passive,
                        &ParamList(&[
                            ("movement", T(if oc5 { "abduction" } else { "flexion" })),
                            ("form", T("guided")),
                            ("amplitude_rad", N(0.1 + u * 2.5)),
                            ("frequency_hz", N(f)),
                            length,
                        ]),
                    )
                    .ok(),
                    _ => plan_exercise(
                        &desc(DeviceModel::AssistOnArm),
                        ExerciseType::ScapularStabilisation,
                        Mode::Passive,
                        &ParamList(&[
                            ("target_x_m", N(0.0)),
                            ("target_z_m", N(0.0)),
                            ("stiffness_n_per_m", N(1000.0)),
                            ("arm_amplitude_rad", N(u * 1.5)),
                            ("frequency_hz", N(f)),
                            length,
                        ]),
                    )
                    .ok(),
                }
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        /// Accepted by the prescription ⇒ the exercised movement lies within it.
        #[test]
        fn an_accepted_plan_stays_within_the_prescription(plan in any_plan(), p in any_prescription()) {
            let Some(plan) = plan else { return Ok(()); };
            let ok = check_prescription(&plan, &p).is_ok();
            let Some((movement, lo, hi)) = plan.movement_range() else {
                prop_assert!(ok);
                return Ok(());
            };
            // The range is what the reference does: the sine about the centre, where the
            // envelope is full.
            if let PlanDetail::Joint(j) = plan.detail() {
                let off = joint::anatomical_offset_rad(plan.model(), movement);
                prop_assert!((lo - (j.center_rad - j.amplitude_rad + off)).abs() < EPS);
                prop_assert!((hi - (j.center_rad + j.amplitude_rad + off)).abs() < EPS);
                let home = desc(plan.model()).home;
                let mut position = [0.0; crate::sample::MAX_DOFS];
                position[..home.len()].copy_from_slice(home);
                let mut velocity = [0.0; crate::sample::MAX_DOFS];
                let ramp = j.timing.ramp_duration_s();
                let total = j.timing.total_duration_s();
                for k in 0..=20 {
                    let tau = ramp + (total - 2.0 * ramp) * f64::from(k) / 20.0;
                    if j.timing.envelope(tau).0 < 1.0 {
                        continue;
                    }
                    plan.target(tau, &home_array(home), &mut position, &mut velocity);
                    let q = position[j.dof] + off;
                    prop_assert!(lo - EPS <= q && q <= hi + EPS, "{q} outside {lo} .. {hi}");
                    if ok && let Some((min, max)) = p.limit(movement) {
                        prop_assert!(min - EPSILON_RAD - EPS <= q && q <= max + EPSILON_RAD + EPS);
                    }
                }
            }
            match p.limit(movement) {
                None => prop_assert!(ok),
                Some((min, max)) => {
                    let inside = lo >= min - EPSILON_RAD && hi <= max + EPSILON_RAD;
                    prop_assert_eq!(ok, inside);
                    if ok {
                        prop_assert!(min - EPSILON_RAD <= lo && hi <= max + EPSILON_RAD);
                    }
                }
            }
        }
    }
}
