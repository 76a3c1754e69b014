//! Therapy exercises: validation of a prescription into a [`ExercisePlan`] (off the loop, may
//! allocate) and the reference each plan generates (in the loop, allocation-free).
//!
//! This step implements `gh_mobilisation` on AssistOn-Arm; the other types are refused with a
//! clear `"type"` error.

pub mod envelope;
pub mod gh_mobilisation;

use crate::device::{DeviceDescription, DeviceModel, assiston};

pub use gh_mobilisation::{GhMobilisationPlan, GhPattern, GhReference, PlanLength};

/// Exercise types of the contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ExerciseType {
    /// GH translations (scapular elevation/depression, protraction/retraction).
    GhMobilisation,
    /// Hold the GH centre against perturbations.
    ScapularStabilisation,
    /// Shoulder elevation with a GH:scapulothoracic ratio.
    ShRhythm,
    /// Sagittal shoulder flexion/extension.
    ShoulderFlexionExtension,
    /// Shoulder abduction/adduction.
    ShoulderAbductionAdduction,
    /// Shoulder internal/external rotation.
    InternalExternalRotation,
    /// Elbow flexion/extension.
    ElbowFlexionExtension,
    /// Forearm pronation/supination.
    PronationSupination,
}

impl ExerciseType {
    /// Every type, in contract order.
    pub const ALL: [ExerciseType; 8] = [
        ExerciseType::GhMobilisation,
        ExerciseType::ScapularStabilisation,
        ExerciseType::ShRhythm,
        ExerciseType::ShoulderFlexionExtension,
        ExerciseType::ShoulderAbductionAdduction,
        ExerciseType::InternalExternalRotation,
        ExerciseType::ElbowFlexionExtension,
        ExerciseType::PronationSupination,
    ];

    /// Contract name.
    pub fn as_str(&self) -> &'static str {
        match self {
            ExerciseType::GhMobilisation => "gh_mobilisation",
            ExerciseType::ScapularStabilisation => "scapular_stabilisation",
            ExerciseType::ShRhythm => "sh_rhythm",
            ExerciseType::ShoulderFlexionExtension => "shoulder_flexion_extension",
            ExerciseType::ShoulderAbductionAdduction => "shoulder_abduction_adduction",
            ExerciseType::InternalExternalRotation => "internal_external_rotation",
            ExerciseType::ElbowFlexionExtension => "elbow_flexion_extension",
            ExerciseType::PronationSupination => "pronation_supination",
        }
    }

    /// Inverse of [`ExerciseType::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.as_str() == s)
    }
}

/// Therapy modes (device-facts.md, "Therapy modes").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Mode {
    /// The device moves the limb.
    Passive,
    /// The device assists as needed.
    ActiveAssisted,
    /// The device is (nearly) transparent; the patient moves.
    Active,
    /// The device opposes motion.
    Resistive,
}

impl Mode {
    /// Every mode, in contract order.
    pub const ALL: [Mode; 4] = [
        Mode::Passive,
        Mode::ActiveAssisted,
        Mode::Active,
        Mode::Resistive,
    ];

    /// Contract name.
    pub fn as_str(&self) -> &'static str {
        match self {
            Mode::Passive => "passive",
            Mode::ActiveAssisted => "active_assisted",
            Mode::Active => "active",
            Mode::Resistive => "resistive",
        }
    }

    /// Inverse of [`Mode::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
}

/// One validation problem, named by its request field (e.g. `"params.amplitude_m"`).
#[derive(Debug, Clone, PartialEq)]
pub struct FieldError {
    /// Request field, e.g. `"params.amplitude_m"` or `"type"`.
    pub field: String,
    /// Why, with numbers and units.
    pub message: String,
}

impl core::fmt::Display for FieldError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.field, self.message)
    }
}

pub(crate) fn field(name: &str, message: String) -> FieldError {
    FieldError {
        field: name.to_string(),
        message,
    }
}

/// Exercise parameters as the server received them (a JSON object); unknown keys are ignored.
pub trait ParamSource {
    /// The number under `key`; `Err` if present but not a number.
    fn number(&self, key: &str) -> Result<Option<f64>, FieldError>;
    /// The string under `key`; `Err` if present but not a string.
    fn text(&self, key: &str) -> Result<Option<&str>, FieldError>;
}

/// One value of a [`ParamList`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue<'a> {
    /// A JSON number.
    Number(f64),
    /// A JSON string.
    Text(&'a str),
}

/// A [`ParamSource`] over a fixed list of key/value pairs: for headless simulations and tests.
#[derive(Debug, Clone, Copy)]
pub struct ParamList<'a>(pub &'a [(&'a str, ParamValue<'a>)]);

impl ParamSource for ParamList<'_> {
    fn number(&self, key: &str) -> Result<Option<f64>, FieldError> {
        match self.0.iter().find(|(k, _)| *k == key) {
            None => Ok(None),
            Some((_, ParamValue::Number(v))) => Ok(Some(*v)),
            Some((_, ParamValue::Text(_))) => Err(field(
                &format!("params.{key}"),
                "must be a number".to_string(),
            )),
        }
    }

    fn text(&self, key: &str) -> Result<Option<&str>, FieldError> {
        match self.0.iter().find(|(k, _)| *k == key) {
            None => Ok(None),
            Some((_, ParamValue::Text(v))) => Ok(Some(v)),
            Some((_, ParamValue::Number(_))) => Err(field(
                &format!("params.{key}"),
                "must be a string".to_string(),
            )),
        }
    }
}

/// Makes a source's error name the field as `params.<key>` whatever the source wrote.
fn normalise(mut e: FieldError, key: &str) -> FieldError {
    if !e.field.starts_with("params.") {
        e.field = format!("params.{key}");
    }
    e
}

pub(crate) fn optional_number(
    params: &dyn ParamSource,
    key: &str,
    errors: &mut Vec<FieldError>,
) -> Option<f64> {
    match params.number(key) {
        Ok(Some(v)) if v.is_finite() => Some(v),
        Ok(Some(v)) => {
            errors.push(field(
                &format!("params.{key}"),
                format!("must be a finite number (got {v})"),
            ));
            None
        }
        Ok(None) => None,
        Err(e) => {
            errors.push(normalise(e, key));
            None
        }
    }
}

pub(crate) fn required_number(
    params: &dyn ParamSource,
    key: &str,
    errors: &mut Vec<FieldError>,
) -> Option<f64> {
    let present = matches!(params.number(key), Ok(Some(_)) | Err(_));
    let v = optional_number(params, key, errors);
    if !present {
        errors.push(field(
            &format!("params.{key}"),
            format!("{key} is required"),
        ));
    }
    v
}

/// What a validated plan does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlanDetail {
    /// GH mobilisation on the 3RRP.
    GhMobilisation(GhMobilisationPlan),
}

/// A validated exercise: `Copy`, so it crosses the lock-free command queue into the loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExercisePlan {
    model: DeviceModel,
    exercise_type: ExerciseType,
    mode: Mode,
    detail: PlanDetail,
    /// The therapist's interaction-force limit for this exercise, N (only ever below the
    /// device's limit).
    max_interaction_force_n: Option<f64>,
}

/// Lowest interaction-force limit a therapist may prescribe, N: below it sensor noise and
/// the limb's own weight would stop every exercise.
pub const MIN_INTERACTION_FORCE_LIMIT_N: f64 = 10.0;

/// Optional `max_interaction_force_n`, accepted for every exercise type: it may lower the
/// device's interaction-force limit (default 60 N at a cuff), never raise it.
fn interaction_force_limit(
    device: &DeviceDescription,
    params: &dyn ParamSource,
    errors: &mut Vec<FieldError>,
) -> Option<f64> {
    let value = match params.number("max_interaction_force_n") {
        Ok(v) => v?,
        Err(mut e) => {
            e.field = "params.max_interaction_force_n".into();
            errors.push(e);
            return None;
        }
    };
    let Some(device_limit) = device.limits.interaction_force_limit_n else {
        errors.push(field(
            "params.max_interaction_force_n",
            format!(
                "{} has no interaction force sensor to limit",
                device.model.as_str()
            ),
        ));
        return None;
    };
    if !(MIN_INTERACTION_FORCE_LIMIT_N..=device_limit).contains(&value) {
        errors.push(field(
            "params.max_interaction_force_n",
            format!(
                "must be between {MIN_INTERACTION_FORCE_LIMIT_N} N and the device limit of {device_limit} N (a prescription may only lower it; got {value} N)"
            ),
        ));
        return None;
    }
    Some(value)
}

/// DoFs GH mobilisation controls (references) or measures (telemetry columns).
static GH_RECORDED: [usize; 6] = [
    assiston::GH_X,
    assiston::GH_Z,
    assiston::FLEXION,
    assiston::Q1,
    assiston::Q2,
    assiston::Q3,
];
/// DoFs with a reference whose tracking the metrics report.
static GH_CONTROLLED: [usize; 3] = [assiston::GH_X, assiston::GH_Z, assiston::FLEXION];

impl ExercisePlan {
    /// The therapist's interaction-force limit for this exercise, if lower than the device's.
    pub fn max_interaction_force_n(&self) -> Option<f64> {
        self.max_interaction_force_n
    }

    /// Exercise type.
    pub fn exercise_type(&self) -> ExerciseType {
        self.exercise_type
    }

    /// Therapy mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Device model the plan was validated for.
    pub fn model(&self) -> DeviceModel {
        self.model
    }

    /// Type-specific content.
    pub fn detail(&self) -> &PlanDetail {
        &self.detail
    }

    /// DoF indices the exercise controls or measures (telemetry CSV columns).
    pub fn recorded_dofs(&self) -> &'static [usize] {
        match self.detail {
            PlanDetail::GhMobilisation(_) => &GH_RECORDED,
        }
    }

    /// DoF indices with a reference (tracking metrics).
    pub fn controlled_dofs(&self) -> &'static [usize] {
        match self.detail {
            PlanDetail::GhMobilisation(_) => &GH_CONTROLLED,
        }
    }

    /// Duration on the exercise clock, s (pauses and the stop ramp come on top).
    pub fn expected_duration_s(&self) -> f64 {
        match &self.detail {
            PlanDetail::GhMobilisation(p) => p.total_duration_s(),
        }
    }

    /// Cycles completed at the natural end.
    pub fn expected_repetitions(&self) -> u32 {
        match &self.detail {
            PlanDetail::GhMobilisation(p) => p.total_repetitions(),
        }
    }

    /// Translational stiffness of the impedance controller, N/m.
    pub fn stiffness_n_per_m(&self) -> f64 {
        match &self.detail {
            PlanDetail::GhMobilisation(p) => p.stiffness_n_per_m,
        }
    }
}

/// Validates a prescription for `device`. Every problem is reported, each naming its field.
pub fn plan_exercise(
    device: &DeviceDescription,
    ty: ExerciseType,
    mode: Mode,
    params: &dyn ParamSource,
) -> Result<ExercisePlan, Vec<FieldError>> {
    match (ty, device.model) {
        (ExerciseType::GhMobilisation, DeviceModel::AssistOnArm) => {
            let mut errors = Vec::new();
            let limit = interaction_force_limit(device, params, &mut errors);
            let p = match gh_mobilisation::plan(device, mode, params) {
                Ok(p) if errors.is_empty() => p,
                Ok(_) => return Err(errors),
                Err(mut more) => {
                    more.extend(errors);
                    return Err(more);
                }
            };
            Ok(ExercisePlan {
                model: device.model,
                exercise_type: ty,
                mode,
                detail: PlanDetail::GhMobilisation(p),
                max_interaction_force_n: limit,
            })
        }
        (ExerciseType::GhMobilisation, DeviceModel::Overconstrained5Dof) => Err(vec![field(
            "type",
            format!(
                "exercise type gh_mobilisation is not available on {}: it needs translations of the glenohumeral joint centre, and this device has no GH translation DoF",
                device.model.as_str()
            ),
        )]),
        (ty, model) => Err(vec![field(
            "type",
            format!(
                "exercise type {} is not available on {} in this version",
                ty.as_str(),
                model.as_str()
            ),
        )]),
    }
}

#[cfg(test)]
mod tests;
