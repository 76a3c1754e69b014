//! Therapy exercises: validation of a prescription into a [`ExercisePlan`] (off the loop, may
//! allocate) and the reference each plan generates (in the loop, allocation-free).
//!
//! Every type of the contract in every mode, on each device where it makes sense
//! ([`availability`]); [`parameter_specs`] publishes what the validators read.

pub mod envelope;
pub mod gh_mobilisation;
pub mod joint;
pub mod modes;
pub mod prescription;
pub mod scapular;
pub mod schema;
pub mod sh_rhythm;
pub mod timing;

use crate::control_law::{self, ImpedanceGains, presets};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::sample::MAX_DOFS;

pub use gh_mobilisation::{GhMobilisationPlan, GhPattern, GhReference};
pub use joint::JointPlan;
pub use modes::{AssistAsNeeded, ControlSpec, ModeLaw};
pub use prescription::{Prescription, check_prescription};
pub use scapular::ScapularPlan;
pub use schema::{ParamKind, ParamSpec};
pub use sh_rhythm::{ShForm, ShMovement, ShRhythmPlan};
pub use timing::{PlanLength, Progress, Timing};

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
    GhMobilisation(GhMobilisationPlan, ControlSpec),
    /// Hold the GH centre while the arm moves.
    ScapularStabilisation(ScapularPlan),
    /// Elevation with the SH rhythm.
    ShRhythm(ShRhythmPlan),
    /// One of the five joint exercises.
    Joint(JointPlan),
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

/// The `max_interaction_force_n` spec (devices with an interaction force sensor).
fn interaction_force_spec(device: &DeviceDescription) -> Option<ParamSpec> {
    let limit = device.limits.interaction_force_limit_n?;
    Some(
        ParamSpec::number(
            "max_interaction_force_n",
            "N",
            (MIN_INTERACTION_FORCE_LIMIT_N, limit),
            "lowers the device's interaction-force limit for this exercise (never raises it)",
        )
        .or(limit),
    )
}

pub mod dofs {
    //! DoF lists per exercise: recorded (telemetry CSV columns), controlled (tracking
    //! metrics) and primary (where the mode's law acts).
    use crate::device::assiston::*;

    pub static GH_RECORDED: [usize; 6] = [GH_X, GH_Z, FLEXION, Q1, Q2, Q3];
    pub static GH_XZ: [usize; 2] = [GH_X, GH_Z];
    pub static GH_XZ_THETA: [usize; 3] = [GH_X, GH_Z, FLEXION];
    pub static THETA: [usize; 1] = [FLEXION];
    pub static SH_RECORDED: [usize; 7] = [ABDUCTION, GH_X, GH_Z, FLEXION, Q1, Q2, Q3];
    pub static SH_GUIDED_ABDUCTION: [usize; 4] = [ABDUCTION, GH_X, GH_Z, FLEXION];
    pub static ABDUCTION_THETA: [usize; 2] = [ABDUCTION, FLEXION];
    pub static ASSISTON_SHOULDER_RECORDED: [usize; 7] =
        [ABDUCTION, GH_X, GH_Z, FLEXION, Q1, Q2, Q3];
    pub static IE: [usize; 1] = [IE_ROTATION];
    pub static IE_RECORDED: [usize; 3] = [IE_ROTATION, ELBOW, FLEXION];
    pub static ELBOW_ONLY: [usize; 1] = [ELBOW];
    pub static ELBOW_RECORDED: [usize; 5] = [ELBOW, IE_ROTATION, FLEXION, ELBOW_Y, ELBOW_Z];
    pub static PRONATION_ONLY: [usize; 1] = [PRONATION];
    pub static PRONATION_RECORDED: [usize; 4] = [PRONATION, WRIST_FLEXION, WRIST_DEVIATION, ELBOW];
    pub static OC5_ALL: [usize; 5] = [0, 1, 2, 3, 4];
    pub static OC5_SINGLE: [[usize; 1]; 5] = [[0], [1], [2], [3], [4]];
}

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

    /// How the controller runs the exercise.
    pub fn control(&self) -> &ControlSpec {
        match &self.detail {
            PlanDetail::GhMobilisation(_, c) => c,
            PlanDetail::ScapularStabilisation(p) => &p.control,
            PlanDetail::ShRhythm(p) => &p.control,
            PlanDetail::Joint(p) => &p.control,
        }
    }

    /// Cycle frequency and length (the amplitude envelope's ramps, the phases).
    pub fn timing(&self) -> Timing {
        match &self.detail {
            PlanDetail::GhMobilisation(p, _) => p.timing(),
            PlanDetail::ScapularStabilisation(p) => p.timing,
            PlanDetail::ShRhythm(p) => p.timing,
            PlanDetail::Joint(p) => p.timing,
        }
    }

    /// DoF indices the exercise controls or measures (telemetry CSV columns).
    pub fn recorded_dofs(&self) -> &'static [usize] {
        match &self.detail {
            PlanDetail::GhMobilisation(..) | PlanDetail::ScapularStabilisation(_) => {
                &dofs::GH_RECORDED
            }
            PlanDetail::ShRhythm(_) => &dofs::SH_RECORDED,
            PlanDetail::Joint(p) => match self.model {
                DeviceModel::Overconstrained5Dof => &dofs::OC5_ALL,
                DeviceModel::AssistOnArm => match p.dof {
                    assiston::FLEXION => &dofs::ASSISTON_SHOULDER_RECORDED,
                    assiston::IE_ROTATION => &dofs::IE_RECORDED,
                    assiston::ELBOW => &dofs::ELBOW_RECORDED,
                    _ => &dofs::PRONATION_RECORDED,
                },
            },
        }
    }

    /// DoF indices with a reference whose tracking the metrics report.
    pub fn controlled_dofs(&self) -> &'static [usize] {
        match &self.detail {
            PlanDetail::GhMobilisation(..) | PlanDetail::ScapularStabilisation(_) => {
                &dofs::GH_XZ_THETA
            }
            PlanDetail::ShRhythm(p) => match (p.form, p.movement) {
                (ShForm::Diagnostic, _) => &dofs::THETA,
                (ShForm::Guided, ShMovement::Flexion) => &dofs::GH_XZ_THETA,
                (ShForm::Guided, ShMovement::Abduction) => &dofs::SH_GUIDED_ABDUCTION,
            },
            PlanDetail::Joint(p) if p.posture.is_some() => &dofs::ABDUCTION_THETA,
            PlanDetail::Joint(p) => self.primary_dofs_of(p),
        }
    }

    fn primary_dofs_of(&self, p: &JointPlan) -> &'static [usize] {
        match self.model {
            DeviceModel::Overconstrained5Dof => &dofs::OC5_SINGLE[p.dof.min(4)],
            DeviceModel::AssistOnArm => match p.dof {
                assiston::FLEXION => &dofs::THETA,
                assiston::IE_ROTATION => &dofs::IE,
                assiston::ELBOW => &dofs::ELBOW_ONLY,
                _ => &dofs::PRONATION_ONLY,
            },
        }
    }

    /// DoFs the mode's law acts on (the exercised movement); the others are held.
    pub fn primary_dofs(&self) -> &'static [usize] {
        match &self.detail {
            PlanDetail::GhMobilisation(..) => &dofs::GH_XZ,
            PlanDetail::ScapularStabilisation(_) | PlanDetail::ShRhythm(_) => &dofs::THETA,
            PlanDetail::Joint(p) => self.primary_dofs_of(p),
        }
    }

    /// Scale of the movement on the primary DoFs (amplitude, in their unit): assist-as-needed
    /// normalises the tracking error by it.
    pub fn amplitude(&self) -> f64 {
        match &self.detail {
            PlanDetail::GhMobilisation(p, _) => p.amplitude_m,
            PlanDetail::ScapularStabilisation(p) => p.arm_amplitude_rad.max(0.1),
            PlanDetail::ShRhythm(p) => p.amplitude_rad,
            PlanDetail::Joint(p) => p.amplitude_rad,
        }
    }

    /// Writes the reference (the patient's visual target) of every DoF the exercise moves at
    /// exercise time `tau_s`; the caller pre-fills `position` with home and `velocity` with 0.
    /// Allocation-free.
    pub fn target(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) -> Progress {
        match &self.detail {
            PlanDetail::GhMobilisation(p, _) => {
                let r = p.reference(tau_s);
                for (k, dof) in [assiston::GH_X, assiston::GH_Z].into_iter().enumerate() {
                    position[dof] = home[dof] + r.position_m[k];
                    velocity[dof] = r.velocity_m_per_s[k];
                }
                Progress {
                    phase: r.phase,
                    rep: r.rep,
                    finished: r.finished,
                }
            }
            PlanDetail::ScapularStabilisation(p) => p.target(tau_s, home, position, velocity),
            PlanDetail::ShRhythm(p) => p.target(tau_s, home, position, velocity),
            PlanDetail::Joint(p) => p.target(tau_s, position, velocity),
        }
    }

    /// The start posture the resistive spring pulls the primary DoFs towards (written like
    /// [`ExercisePlan::target`]; only the primary DoFs differ from it).
    pub fn anchor(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) {
        match &self.detail {
            PlanDetail::GhMobilisation(..) => {}
            PlanDetail::ScapularStabilisation(p) => p.anchor(tau_s, home, position, velocity),
            PlanDetail::ShRhythm(p) => p.anchor(tau_s, home, position, velocity),
            PlanDetail::Joint(p) => p.anchor(tau_s, position, velocity),
        }
    }

    /// Feed-forward force perturbation on the GH centre (x, z), N.
    pub fn perturbation_n(&self, tau_s: f64) -> [f64; 2] {
        match &self.detail {
            PlanDetail::ScapularStabilisation(p) => p.perturbation_n(tau_s),
            _ => [0.0; 2],
        }
    }

    /// Gains at full support (the passive law): the prescribed impedance on the moved DoFs,
    /// the exercise's holds elsewhere, the device's idle hold on the rest.
    pub fn full_support_gains(&self, description: &DeviceDescription) -> ImpedanceGains {
        use control_law::presets::set_dof;
        let mut g = presets::idle(description);
        match &self.detail {
            PlanDetail::GhMobilisation(p, _) => {
                g = presets::exercise(description, p.stiffness_n_per_m);
            }
            PlanDetail::ScapularStabilisation(p) => {
                for dof in [assiston::GH_X, assiston::GH_Z] {
                    set_dof(&mut g, description, dof, p.stiffness_n_per_m, None);
                }
                set_dof(
                    &mut g,
                    description,
                    assiston::FLEXION,
                    p.arm_stiffness_nm_per_rad,
                    None,
                );
            }
            PlanDetail::ShRhythm(p) => {
                for dof in [assiston::GH_X, assiston::GH_Z] {
                    set_dof(
                        &mut g,
                        description,
                        dof,
                        p.translation_stiffness_n_per_m,
                        None,
                    );
                }
                set_dof(
                    &mut g,
                    description,
                    assiston::FLEXION,
                    p.stiffness_nm_per_rad,
                    None,
                );
                if p.movement == ShMovement::Abduction {
                    set_dof(
                        &mut g,
                        description,
                        assiston::ABDUCTION,
                        p.stiffness_nm_per_rad,
                        None,
                    );
                }
            }
            PlanDetail::Joint(p) => {
                if description.dofs[p.dof].kind == crate::device::DofKind::Actuated {
                    set_dof(&mut g, description, p.dof, p.stiffness_nm_per_rad, None);
                }
                if p.dof == assiston::FLEXION && self.model == DeviceModel::AssistOnArm {
                    // Self-alignment: the GH centre follows the patient's own rhythm.
                    for dof in [assiston::GH_X, assiston::GH_Z] {
                        set_dof(
                            &mut g,
                            description,
                            dof,
                            joint::COMPLIANT_TRANSLATION_N_PER_M,
                            None,
                        );
                    }
                }
                if let Some((posture, _, _)) = p.posture {
                    set_dof(&mut g, description, posture, p.stiffness_nm_per_rad, None);
                }
            }
        }
        g
    }

    /// Duration on the exercise clock, s (pauses and the stop ramp come on top).
    pub fn expected_duration_s(&self) -> f64 {
        self.timing().total_duration_s()
    }

    /// Cycles completed at the natural end.
    pub fn expected_repetitions(&self) -> u32 {
        self.timing().total_repetitions()
    }
}

/// The resistive anchor of the shoulder-elevation exercises: the arm hanging (3RRP theta at
/// home, at rest).
fn hang_the_arm(
    home: &[f64; MAX_DOFS],
    position: &mut [f64; MAX_DOFS],
    velocity: &mut [f64; MAX_DOFS],
) {
    position[assiston::FLEXION] = home[assiston::FLEXION];
    velocity[assiston::FLEXION] = 0.0;
}

/// The `frequency_hz` spec of a cyclic exercise.
fn frequency_spec(range: (f64, f64), description: &'static str) -> ParamSpec {
    ParamSpec::number("frequency_hz", "Hz", range, description)
}

/// Why `ty` cannot run on `device` in `mode`, as a field error (`type` or `mode`); `None` if
/// it can (parameters aside).
pub fn availability(
    device: &DeviceDescription,
    ty: ExerciseType,
    mode: Mode,
) -> Option<FieldError> {
    let gh_only = matches!(
        ty,
        ExerciseType::GhMobilisation | ExerciseType::ScapularStabilisation | ExerciseType::ShRhythm
    );
    if gh_only && device.geometry.rrp3.is_none() {
        return Some(field(
            "type",
            format!(
                "exercise type {} is not available on {}: it needs translations of the glenohumeral joint centre, and this device has no GH translation DoF",
                ty.as_str(),
                device.model.as_str()
            ),
        ));
    }
    if let Some((dof, _)) = joint::moved_dof(device.model, ty)
        && device.dofs[dof].kind == crate::device::DofKind::Measured
        && mode != Mode::Active
    {
        return Some(field(
            "mode",
            format!(
                "{} on {} runs only in active mode: {} is measured, not driven (the patient moves it to the on-screen target)",
                ty.as_str(),
                device.model.as_str(),
                device.dofs[dof].name
            ),
        ));
    }
    None
}

/// The parameters `ty` accepts on `device` in `mode`, with units, ranges and defaults (the
/// same specs the validator reads); `Err` if the combination is not available.
pub fn parameter_specs(
    device: &DeviceDescription,
    ty: ExerciseType,
    mode: Mode,
) -> Result<Vec<ParamSpec>, FieldError> {
    if let Some(e) = availability(device, ty, mode) {
        return Err(e);
    }
    let mut specs = match ty {
        ExerciseType::GhMobilisation => gh_mobilisation::specs(mode),
        ExerciseType::ScapularStabilisation => scapular::specs(device, mode),
        ExerciseType::ShRhythm => sh_rhythm::specs(mode),
        _ => joint::specs(device, ty, mode),
    };
    specs.extend(interaction_force_spec(device));
    Ok(specs)
}

/// Validates a prescription for `device`. Every problem is reported, each naming its field.
pub fn plan_exercise(
    device: &DeviceDescription,
    ty: ExerciseType,
    mode: Mode,
    params: &dyn ParamSource,
) -> Result<ExercisePlan, Vec<FieldError>> {
    if let Some(e) = availability(device, ty, mode) {
        return Err(vec![e]);
    }
    let mut errors = Vec::new();
    let limit = interaction_force_limit(device, params, &mut errors);
    let closed_loop_possible = match ty {
        ExerciseType::GhMobilisation
        | ExerciseType::ScapularStabilisation
        | ExerciseType::ShRhythm => true,
        _ => joint::uses_rrp3(device.model, ty),
    };
    if !closed_loop_possible && !matches!(params.number("force_feedback_gain"), Ok(None)) {
        errors.push(field(
            "params.force_feedback_gain",
            format!(
                "closed-loop impedance needs the 3RRP force/torque sensor: {} on {} does not use it",
                ty.as_str(),
                device.model.as_str()
            ),
        ));
    }
    let detail = match ty {
        ExerciseType::GhMobilisation => {
            match (
                gh_mobilisation::plan(device, mode, params),
                gh_mobilisation::control(mode, params),
            ) {
                (Ok(p), Ok(c)) => Ok(PlanDetail::GhMobilisation(p, c)),
                (Err(mut a), Err(b)) => {
                    a.extend(b);
                    Err(a)
                }
                (Err(e), _) | (_, Err(e)) => Err(e),
            }
        }
        ExerciseType::ScapularStabilisation => {
            scapular::plan(device, mode, params).map(PlanDetail::ScapularStabilisation)
        }
        ExerciseType::ShRhythm => sh_rhythm::plan(device, mode, params).map(PlanDetail::ShRhythm),
        _ => joint::plan(device, ty, mode, params).map(PlanDetail::Joint),
    };
    match detail {
        Ok(detail) if errors.is_empty() => Ok(ExercisePlan {
            model: device.model,
            exercise_type: ty,
            mode,
            detail,
            max_interaction_force_n: limit,
        }),
        Ok(_) => Err(errors),
        Err(mut more) => {
            more.extend(errors);
            Err(more)
        }
    }
}

#[cfg(test)]
mod tests;
