//! Schemas the `ToSchema` derive cannot state on its own, built from the tables of the domain
//! and the control core (`#[schema(schema_with = …)]` or `value_type = …` on a field).

use std::borrow::Cow;

use serde_json::Value;
use utoipa::openapi::RefOr;
use utoipa::openapi::schema::{
    AdditionalProperties, AllOfBuilder, ArrayBuilder, ObjectBuilder, Schema, SchemaType, Type,
};

/// `{"type": ty}`.
pub fn typed(ty: Type) -> ObjectBuilder {
    ObjectBuilder::new().schema_type(ty)
}

/// A string schema of these values (`nullable`: or null).
pub fn string_enum<S: Into<Value>>(
    values: impl IntoIterator<Item = S>,
    nullable: bool,
) -> ObjectBuilder {
    let mut values: Vec<Value> = values.into_iter().map(Into::into).collect();
    let ty = if nullable {
        values.push(Value::Null);
        SchemaType::from_iter([Type::String, Type::Null])
    } else {
        SchemaType::new(Type::String)
    };
    ObjectBuilder::new()
        .schema_type(ty)
        .enum_values(Some(values))
}

/// An object with only these properties.
pub fn closed_object() -> ObjectBuilder {
    typed(Type::Object).additional_properties(Some(AdditionalProperties::<Schema>::FreeForm(false)))
}

/// A JSON array of exactly `n` numbers.
pub fn numbers(n: usize) -> ArrayBuilder {
    ArrayBuilder::new()
        .items(typed(Type::Number))
        .min_items(Some(n))
        .max_items(Some(n))
}

/// A `rows × cols` matrix of numbers, row by row.
pub fn matrix(rows: usize, cols: usize) -> RefOr<Schema> {
    ArrayBuilder::new()
        .items(numbers(cols))
        .min_items(Some(rows))
        .max_items(Some(rows))
        .into()
}

/// A patient's name: no control characters or text-direction overrides anywhere
/// (`DisplayName::parse`).
const NO_CONTROLS: &str =
    "^[^\\u0000-\\u001f\\u007f-\\u009f\\u202a-\\u202e\\u2066-\\u2069\\u200e\\u200f\\u061c]*$";

/// A character that is neither white space nor invisible (zero-width space, joiners, word
/// joiner, BOM): what must be left of a name once its ends are trimmed.
const VISIBLE: &str = "[^\\t\\n\\u000b\\f\\r \\u0085\\u00a0\\u1680\\u2000-\\u200d\\u2028\\u2029\\u202f\\u205f\\u2060\\u3000\\ufeff]";

/// `display_name` of a new or edited patient.
pub fn display_name() -> RefOr<Schema> {
    AllOfBuilder::new()
        .item(
            typed(Type::String)
                .min_length(Some(1))
                .max_length(Some(crate::domain::DisplayName::MAX_CHARS)),
        )
        .item(typed(Type::String).pattern(Some(VISIBLE)))
        .item(typed(Type::String).pattern(Some(NO_CONTROLS)))
        .description(Some(
            "leading and trailing white space is dropped; what is left must not be empty",
        ))
        .into()
}

pub fn affected_side() -> RefOr<Schema> {
    string_enum(crate::domain::AffectedSide::ALL.map(|s| s.as_str()), false).into()
}

pub fn sex_or_null() -> RefOr<Schema> {
    string_enum(crate::domain::SEXES, true).into()
}

/// The `Prescription` component: per-movement limits, anatomical angles in rad, each within the
/// human range of the movement (`exercise::prescription::normative_range`).
#[derive(Debug)]
pub struct PrescriptionSchema;

impl utoipa::PartialSchema for PrescriptionSchema {
    fn schema() -> RefOr<Schema> {
        use exoarm_control::exercise::prescription::{MOVEMENTS, movement_label, normative_range};
        let mut prescription = closed_object().description(Some(PRESCRIPTION));
        for m in MOVEMENTS {
            let Some((lo, hi)) = normative_range(m) else {
                continue;
            };
            let bound = || typed(Type::Number).minimum(Some(lo)).maximum(Some(hi));
            prescription = prescription.property(
                m.as_str(),
                closed_object()
                    .property("min_rad", bound())
                    .property("max_rad", bound())
                    .required("min_rad")
                    .required("max_rad")
                    .description(Some(format!(
                        "{}: min_rad < max_rad, both within the human range {:.0}°..{:.0}°",
                        movement_label(m),
                        lo.to_degrees(),
                        hi.to_degrees()
                    ))),
            );
        }
        prescription.into()
    }
}

impl utoipa::ToSchema for PrescriptionSchema {
    fn name() -> Cow<'static, str> {
        "Prescription".into()
    }
}

const PRESCRIPTION: &str = "Per-movement prescription limits, anatomical angles in rad: shoulder flexion 0 = arm hanging (+ forward; the 5-DoF device's shoulder_flexion_rad is measured above the transverse plane, so anatomical = device + 90°); shoulder abduction = what that exercise type elevates or turns on the device (AssistOn-Arm: elevation in the frontal plane, 0 = hanging; 5-DoF device: horizontal abduction from the sagittal plane), hence its range is the union of both human ranges; elbow 0 = extended; pronation/supination and internal/external rotation 0 = neutral. Any subset of the five movements; {} = no limits. Enforced when an exercise starts (POST /sessions/{id}/exercises) and in a simulation with patient_id: the exercise's movement on its joint (a joint exercise's sine excursion center_rad ± amplitude_rad, not the lead-in from the home posture; sh_rhythm and the arm raise of scapular_stabilisation from the arm hanging to amplitude) must lie within the limit of that movement, else 422 on params.amplitude_rad (params.center_rad when the centre itself is outside).";

/// The states of a session (`sessions.state`).
pub fn session_state() -> RefOr<Schema> {
    string_enum(crate::db::sessions::SESSION_STATES, false).into()
}

/// The states of an exercise (`exercises.state`).
pub fn exercise_state() -> RefOr<Schema> {
    string_enum(crate::db::sessions::EXERCISE_STATES, false).into()
}

/// An exercise type (`ExerciseType::ALL`).
pub fn exercise_type() -> RefOr<Schema> {
    use exoarm_control::exercise::ExerciseType;
    string_enum(ExerciseType::ALL.map(|t| t.as_str()), false).into()
}

/// An exercise mode (`Mode::ALL`).
pub fn mode() -> RefOr<Schema> {
    use exoarm_control::exercise::Mode;
    string_enum(Mode::ALL.map(|m| m.as_str()), false).into()
}

/// A start (and a simulation) that succeeds on either device model: few arbitrary parameter
/// sets pass every rule of an exercise plan.
pub fn exercise_example() -> Value {
    serde_json::json!({"type": "elbow_flexion_extension", "mode": "passive",
        "params": {"center_rad": 1.9, "amplitude_rad": 0.3, "frequency_hz": 0.25, "repetitions": 2}})
}

/// A device model (`DeviceModel::ALL`).
pub fn device_model() -> RefOr<Schema> {
    use exoarm_control::device::DeviceModel;
    string_enum(DeviceModel::ALL.map(|m| m.as_str()), false).into()
}

/// A device's state.
pub fn device_state() -> RefOr<Schema> {
    use exoarm_control::runtime::DeviceState as S;
    let states = [
        S::Idle,
        S::Running,
        S::Paused,
        S::Stopping,
        S::Estop,
        S::Fault,
    ];
    string_enum(states.map(|s| s.as_str()), false).into()
}

/// Whether a DoF is driven or only measured.
pub fn dof_kind() -> RefOr<Schema> {
    use exoarm_control::device::DofKind;
    string_enum(
        [DofKind::Actuated, DofKind::Measured].map(|k| k.as_str()),
        false,
    )
    .into()
}

/// What the therapist may do about a protective stop.
pub fn protective_stop_actions() -> RefOr<Schema> {
    ArrayBuilder::new()
        .items(string_enum(["resume", "lower_to_rest", "release"], false))
        .into()
}

/// The names of the DoFs (`actuators`: of the actuators) of every device model: a device
/// accepts its own (422 on `dofs.<name>` for another's).
fn device_names(actuators: bool) -> Vec<&'static str> {
    use exoarm_control::device::{DeviceDescription, DeviceModel};
    let mut names = Vec::new();
    for model in DeviceModel::ALL {
        let d = DeviceDescription::for_model(model);
        let of_model: Vec<&'static str> = if actuators {
            d.actuator_names().to_vec()
        } else {
            d.dofs.iter().map(|s| s.name).collect()
        };
        for n in of_model {
            if !names.contains(&n) {
                names.push(n);
            }
        }
    }
    names
}

/// `{"<name>": number}` with only these names.
pub fn named_numbers(names: &[&str], description: &str) -> ObjectBuilder {
    names
        .iter()
        .fold(closed_object(), |o, n| o.property(*n, typed(Type::Number)))
        .description(Some(description))
}

pub fn device_dofs() -> RefOr<Schema> {
    named_numbers(
        &device_names(false),
        "DoF values by name (this device's DoFs, each within its min..max of GET /devices/{id}; a DoF not given keeps its home value)",
    )
    .into()
}

pub fn device_actuators() -> RefOr<Schema> {
    named_numbers(
        &device_names(true),
        "actuator positions by name (this device's actuators; one not given keeps its home value)",
    )
    .into()
}

/// The optional `seed` of a device's forward kinematics (null: home).
pub fn device_seed() -> RefOr<Schema> {
    named_numbers(
        &device_names(false),
        "a DoF pose near the answer, by name (this device's DoFs; default home)",
    )
    .schema_type(SchemaType::from_iter([Type::Object, Type::Null]))
    .into()
}

/// `true`, only.
pub fn const_true() -> RefOr<Schema> {
    typed(Type::Boolean).enum_values(Some([true])).into()
}

/// `false`, only.
pub fn const_false() -> RefOr<Schema> {
    typed(Type::Boolean).enum_values(Some([false])).into()
}

/// The field an unavailable combination is refused on.
pub fn unavailable_field() -> RefOr<Schema> {
    string_enum(["type", "mode", "params.center_rad"], false).into()
}

/// A parameter's kind in the catalogue.
pub fn parameter_kind() -> RefOr<Schema> {
    string_enum(["number", "integer", "choice"], false).into()
}

/// A parameter's default: a number, a choice, or null.
pub fn parameter_default() -> RefOr<Schema> {
    ObjectBuilder::new()
        .schema_type(SchemaType::from_iter([
            Type::Number,
            Type::String,
            Type::Null,
        ]))
        .into()
}

/// The JSON Schema of every override [`crate::json::merge_overrides`] accepts for the default
/// `value`: any subset of its keys (no others), each value of the same shape (numbers,
/// booleans, strings, arrays of the same length); never null.
pub fn shape_schema(value: &Value) -> RefOr<Schema> {
    use utoipa::openapi::schema::ArrayItems;
    match value {
        Value::Object(m) => m
            .iter()
            .fold(closed_object(), |o, (k, v)| o.property(k, shape_schema(v)))
            .into(),
        Value::Array(items) => {
            let shapes: Vec<RefOr<Schema>> = items.iter().map(shape_schema).collect();
            let a = ArrayBuilder::new()
                .min_items(Some(items.len()))
                .max_items(Some(items.len()));
            match shapes.first() {
                Some(first) if shapes.iter().all(|s| s == first) => a.items(first.clone()).into(),
                _ => a.prefix_items(shapes).items(ArrayItems::False).into(),
            }
        }
        Value::Number(_) => typed(Type::Number).into(),
        Value::Bool(_) => typed(Type::Boolean).into(),
        Value::String(_) => typed(Type::String).into(),
        Value::Null => typed(Type::Null).into(),
    }
}

/// `schema` with `description`, where it is an object schema.
fn described(schema: RefOr<Schema>, description: &str) -> RefOr<Schema> {
    match schema {
        RefOr::T(Schema::Object(mut o)) => {
            o.description = Some(description.to_owned());
            RefOr::T(Schema::Object(o))
        }
        other => other,
    }
}

/// The optional `geometry` overrides of a kinematics request, from the mechanism's defaults.
pub fn geometry_schema<T: serde::Serialize>(default: T) -> RefOr<Schema> {
    described(
        shape_schema(&serde_json::to_value(default).unwrap_or_default()),
        "overrides of the default geometry (GET /devices/{id} shows it): any subset of its keys, each of the same shape; values are then checked (422 on geometry.<key>)",
    )
}

/// The simulated patient of `POST /simulations`: a preset and any of its parameters beside it,
/// from the `healthy` preset's shape; or null (healthy).
pub fn simulated_patient() -> RefOr<Schema> {
    use exoarm_control::patient::PatientParams;
    let healthy = PatientParams::preset("healthy")
        .and_then(|p| serde_json::to_value(p).ok())
        .unwrap_or_default();
    let RefOr::T(Schema::Object(mut patient)) = shape_schema(&healthy) else {
        return typed(Type::Object).into();
    };
    patient.description = Some("the simulated patient: a preset (default healthy) and any of its parameters beside it (each of the shape of the preset's; the merged values are then checked, 422 on patient.<key>)".into());
    patient.schema_type = SchemaType::from_iter([Type::Object, Type::Null]);
    patient.properties.insert(
        "preset".into(),
        string_enum(PatientParams::PRESETS, true).into(),
    );
    patient.properties.insert(
        "patient_id".into(),
        ObjectBuilder::new()
            .schema_type(SchemaType::from_iter([Type::String, Type::Null]))
            .description(Some("the same as the top-level patient_id (give one)"))
            .into(),
    );
    Schema::Object(patient).into()
}

/// A simulation that succeeds (on either device model).
pub fn simulation_example() -> Value {
    serde_json::json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"},
        "exercise": exercise_example()})
}

/// A characterization experiment (`characterization::EXPERIMENTS`).
pub fn experiment() -> RefOr<Schema> {
    string_enum(exoarm_control::characterization::EXPERIMENTS, false).into()
}

/// A plot's kind.
pub fn plot_kind() -> RefOr<Schema> {
    string_enum(["line", "xy", "scatter"], false).into()
}

/// `format` of a report that is HTML (the default) or CSV.
pub fn html_or_csv() -> RefOr<Schema> {
    string_enum(["html", "csv"], false)
        .default(Some("html".into()))
        .into()
}

pub fn vec2() -> RefOr<Schema> {
    numbers(2).into()
}

pub fn vec3() -> RefOr<Schema> {
    numbers(3).into()
}

pub fn matrix3() -> RefOr<Schema> {
    matrix(3, 3)
}

/// The whole arm's 6×11 Jacobian.
pub fn arm_jacobian() -> RefOr<Schema> {
    use exoarm_control::kinematics::arm;
    matrix(6, arm::ARM_JOINTS)
}

/// `schema`, or null.
fn or_null(schema: RefOr<Schema>) -> RefOr<Schema> {
    match schema {
        RefOr::T(Schema::Object(mut o)) => {
            o.schema_type = match o.schema_type {
                SchemaType::Type(t) => SchemaType::from_iter([t, Type::Null]),
                other => other,
            };
            RefOr::T(Schema::Object(o))
        }
        other => other,
    }
}

pub fn rrp3_geometry() -> RefOr<Schema> {
    or_null(geometry_schema(
        exoarm_control::kinematics::rrp3::Rrp3Geometry::default(),
    ))
}

pub fn schmidt_geometry() -> RefOr<Schema> {
    or_null(geometry_schema(
        exoarm_control::kinematics::schmidt::SchmidtGeometry::default(),
    ))
}

pub fn arm_geometry() -> RefOr<Schema> {
    or_null(geometry_schema(
        exoarm_control::kinematics::arm::ArmGeometry::default(),
    ))
}

pub fn oc5_geometry() -> RefOr<Schema> {
    or_null(geometry_schema(
        exoarm_control::kinematics::oc5::Oc5Geometry::default(),
    ))
}

/// The whole-arm joint vector `{"<joint>": value}`: the 11 joints, within the default
/// geometry's joint limits.
fn arm_joints_schema(description: &str) -> ObjectBuilder {
    use exoarm_control::kinematics::arm;
    let limits = arm::joint_limits(&arm::ArmGeometry::default());
    arm::ARM_JOINT_NAMES
        .iter()
        .zip(limits)
        .fold(closed_object(), |o, (n, (lo, hi))| {
            o.property(*n, typed(Type::Number).minimum(Some(lo)).maximum(Some(hi)))
        })
        .description(Some(format!("{description}; limits of the default geometry (a geometry override of joint_limits moves them)")))
}

pub fn arm_joints() -> RefOr<Schema> {
    arm_joints_schema("joint values by name (a joint not given takes its home value)").into()
}

pub fn arm_seed() -> RefOr<Schema> {
    or_null(
        arm_joints_schema("the start of the iteration (a joint not given takes its home value)")
            .into(),
    )
}

/// Joint values by name.
pub fn number_map() -> RefOr<Schema> {
    typed(Type::Object)
        .additional_properties(Some(typed(Type::Number)))
        .into()
}

/// A request that succeeds with the default geometry, for the operations where one is rare
/// among arbitrary numbers (most poses are out of reach or singular).
pub fn kinematics_example(operation: &str) -> Value {
    use exoarm_control::kinematics::{arm, rrp3};
    use serde_json::json;
    match operation {
        "rrp3/forward" => {
            let pose = rrp3::TaskPose {
                x_m: 0.0,
                z_m: 0.0,
                theta_rad: 0.0,
            };
            rrp3::inverse(&rrp3::Rrp3Geometry::default(), &pose)
                .map_or(Value::Null, |j| json!({"q_rad": j.q_rad}))
        }
        "schmidt/forward" => json!({"sigma_rad": [0.5, -1.2], "alpha3_rad": 0.4}),
        "arm/inverse" => {
            let g = arm::ArmGeometry::default();
            arm::forward(&g, &arm::home(&g)).map_or(Value::Null, |p| {
                let r = p.rotation;
                json!({"position_m": [p.position_m.x, p.position_m.y, p.position_m.z],
                       "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>()})
            })
        }
        // rrp3/inverse, rrp3/jacobian: the centre of the workspace.
        _ => json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0}),
    }
}

/// A `from` or `to` bound of a period: an RFC 3339 timestamp, a date, or empty (no bound).
pub fn period_bound() -> RefOr<Schema> {
    use utoipa::openapi::schema::{AnyOfBuilder, KnownFormat, SchemaFormat};
    AnyOfBuilder::new()
        .item(typed(Type::String).format(Some(SchemaFormat::KnownFormat(KnownFormat::DateTime))))
        .item(typed(Type::String).format(Some(SchemaFormat::KnownFormat(KnownFormat::Date))))
        .item(
            typed(Type::String)
                .pattern(Some("^\\s*$"))
                .description(Some("empty: no bound")),
        )
        .into()
}

/// A patient report as CSV.
#[derive(Debug)]
pub struct ReportCsv;

impl utoipa::PartialSchema for ReportCsv {
    fn schema() -> RefOr<Schema> {
        typed(Type::String)
            .description(Some("columns session_id, session_started_at, device_id, device_model, exercise_id, seq, type, mode, state, started_at, ended_at, samples, the whole-exercise metrics (SI, unit in the name), safety_event_kinds, then <metric>.<dof> for range_of_motion, rms_error, max_abs_error, smoothness_sparc and prescribed_range"))
            .into()
    }
}

impl utoipa::ToSchema for ReportCsv {}

/// A patient report as PDF.
#[derive(Debug)]
pub struct ReportPdf;

impl utoipa::PartialSchema for ReportPdf {
    fn schema() -> RefOr<Schema> {
        use utoipa::openapi::schema::{KnownFormat, SchemaFormat};
        typed(Type::String)
            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Binary)))
            .into()
    }
}

impl utoipa::ToSchema for ReportPdf {}

/// A metric of the progress (`patient_report::catalogue::METRICS`).
pub fn metric() -> RefOr<Schema> {
    string_enum(
        crate::patient_report::catalogue::METRICS
            .iter()
            .map(|m| m.name),
        false,
    )
    .into()
}

/// Which way a metric is better (`Direction::as_str`; null for neutral metrics).
pub fn metric_direction() -> RefOr<Schema> {
    string_enum(["higher", "lower", "target"], true).into()
}

/// `"Bundle"`, only.
pub fn fhir_bundle() -> RefOr<Schema> {
    string_enum(["Bundle"], false).into()
}

/// `"collection"`, only.
pub fn fhir_collection() -> RefOr<Schema> {
    string_enum(["collection"], false).into()
}
