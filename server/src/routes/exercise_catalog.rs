//! What exercises a device model runs and with which parameters, read from
//! `exoarm_control::exercise::parameter_specs` (the same specs the validator reads):
//! the JSON of `GET /api/v1/devices/{id}/exercises` (the dashboard builds its forms from it)
//! and the per-type parameter schemas of the OpenAPI document.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{ExerciseType, Mode, ParamKind, ParamSpec, parameter_specs};
use serde::Serialize;
use serde_json::{Map, Value, json};
use utoipa::ToSchema;

use crate::routes::schema;

// The fields of the response types are in alphabetical order: the order in which they have
// always been sent.

/// What a device model runs: every exercise type × mode, with the parameters of each available
/// combination, or why it is not available.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct DeviceExercises {
    /// The device asked about (`GET /devices/{id}/exercises`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(required = true, value_type = String)]
    pub device_id: Option<String>,
    pub exercises: Vec<ExerciseEntry>,
    #[schema(schema_with = schema::device_model)]
    pub model: &'static str,
    /// The patient the joint ranges are narrowed to (`?patient_id=`).
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = String)]
    pub patient_id: Option<String>,
}

/// One exercise type on a device model.
#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct ExerciseEntry {
    /// The DoFs the type moves on this model, by name ([`type_dofs`]; empty where the model
    /// runs no mode of it).
    pub dofs: Vec<&'static str>,
    pub modes: Vec<ModeEntry>,
    #[serde(rename = "type")]
    #[schema(schema_with = schema::exercise_type)]
    pub kind: &'static str,
}

/// One mode of an exercise type: its parameters, or why it is not available.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[serde(untagged)]
pub enum ModeEntry {
    Available(AvailableMode),
    Unavailable(UnavailableMode),
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct AvailableMode {
    #[schema(schema_with = schema::const_true)]
    pub available: bool,
    #[schema(schema_with = schema::mode)]
    pub mode: &'static str,
    pub parameters: Vec<Parameter>,
}

#[derive(Debug, Clone, Serialize, ToSchema)]
pub struct UnavailableMode {
    #[schema(schema_with = schema::const_false)]
    pub available: bool,
    /// the request field a start with this combination is refused on (422); params.center_rad only with ?patient_id=, when the patient's prescription leaves no centre this device allows
    #[schema(schema_with = schema::unavailable_field)]
    pub field: String,
    #[schema(schema_with = schema::mode)]
    pub mode: &'static str,
    pub reason: String,
}

/// One parameter as the dashboard reads it: `kind` is `number`, `integer` or `choice`;
/// `options` only for choices; `unit`, `minimum`, `maximum` and `default` are `null` when
/// they do not apply.
#[derive(Debug, Clone, Serialize, ToSchema)]
#[schema(as = ExerciseParameter)]
pub struct Parameter {
    #[schema(schema_with = schema::parameter_default, required = true)]
    pub default: Option<Value>,
    pub description: &'static str,
    #[schema(schema_with = schema::parameter_kind)]
    pub kind: &'static str,
    #[schema(required = true)]
    pub maximum: Option<f64>,
    #[schema(required = true)]
    pub minimum: Option<f64>,
    pub name: &'static str,
    /// the accepted values of a choice
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = Vec<String>)]
    pub options: Option<&'static [&'static str]>,
    /// `center_rad` with `?patient_id=` only: the patient's prescribed range of the movement
    /// (anatomical).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prescribed: Option<Prescribed>,
    /// `repetitions` and `duration_s` are both listed as optional: exactly one of them is required
    pub required: bool,
    /// SI unit (`m`, `rad`, `Hz`, `s`, `N`, `N/m`, `N·m/rad`, `1` for a ratio); null for choices
    #[schema(required = true, value_type = Option<String>)]
    pub unit: Option<&'static str>,
}

/// A prescribed range, anatomical angles in rad.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
pub struct Prescribed {
    pub max_rad: f64,
    pub min_rad: f64,
}

impl From<&ParamSpec> for Parameter {
    fn from(spec: &ParamSpec) -> Self {
        let (kind, options) = match spec.kind {
            ParamKind::Number => ("number", None),
            ParamKind::Integer => ("integer", None),
            ParamKind::Choice(options) => ("choice", Some(options)),
        };
        let default = match (spec.default, spec.default_choice) {
            (Some(v), _) => Some(Value::from(v)),
            (None, Some(c)) => Some(Value::from(c)),
            (None, None) => None,
        };
        Self {
            default,
            description: spec.description,
            kind,
            maximum: spec.maximum,
            minimum: spec.minimum,
            name: spec.name,
            options,
            prescribed: None,
            required: spec.required,
            unit: (!spec.unit.is_empty()).then_some(spec.unit),
        }
    }
}

/// The DoFs `ty` moves on `description`'s model, by name (what the dashboard charts until an
/// exercise's metrics name its controlled DoFs), from the core's tables: a joint exercise's
/// moved DoF and the posture DoF it turns in and holds (`joint::moved_dof`); the glenohumeral
/// translation of `gh_mobilisation`, with the arm's elevation for `scapular_stabilisation`,
/// and with the abduction too for `sh_rhythm` (AssistOn-Arm only: `exercise::dofs`). Empty
/// where the model has no such DoFs.
pub fn type_dofs(description: &DeviceDescription, ty: ExerciseType) -> Vec<&'static str> {
    use exoarm_control::exercise::{dofs, joint};
    let shoulder_girdle = description.model == DeviceModel::AssistOnArm;
    let indices: Vec<usize> = match ty {
        ExerciseType::GhMobilisation if shoulder_girdle => dofs::GH_XZ.to_vec(),
        ExerciseType::ScapularStabilisation if shoulder_girdle => dofs::GH_XZ_THETA.to_vec(),
        ExerciseType::ShRhythm if shoulder_girdle => dofs::SH_GUIDED_ABDUCTION.to_vec(),
        _ => joint::moved_dof(description.model, ty)
            .map(|(dof, posture)| std::iter::once(dof).chain(posture.map(|p| p.0)).collect())
            .unwrap_or_default(),
    };
    indices
        .into_iter()
        .filter_map(|i| description.dofs.get(i).map(|d| d.name))
        .collect()
}

/// Every exercise type × mode on `description`'s model: the DoFs it moves ([`type_dofs`]), the
/// parameters of each available combination, or why it is not available.
pub fn exercises_of(description: &DeviceDescription) -> DeviceExercises {
    let exercises = ExerciseType::ALL
        .iter()
        .map(|&ty| {
            let modes = Mode::ALL
                .iter()
                .map(|&mode| match parameter_specs(description, ty, mode) {
                    Ok(specs) => ModeEntry::Available(AvailableMode {
                        available: true,
                        mode: mode.as_str(),
                        parameters: specs.iter().map(Parameter::from).collect(),
                    }),
                    Err(e) => ModeEntry::Unavailable(UnavailableMode {
                        available: false,
                        field: e.field,
                        mode: mode.as_str(),
                        reason: e.message,
                    }),
                })
                .collect();
            ExerciseEntry {
                dofs: type_dofs(description, ty),
                modes,
                kind: ty.as_str(),
            }
        })
        .collect();
    DeviceExercises {
        device_id: None,
        exercises,
        model: description.model.as_str(),
        patient_id: None,
    }
}

/// Narrows a catalogue ([`exercises_of`]) to a patient's prescription: for each joint type
/// with a limit, `center_rad` to the prescribed range (converted from anatomical angles to the
/// device's DoF) and `amplitude_rad` to half its width, both within the device's own ranges;
/// a mode whose centre range becomes empty is marked unavailable on `params.center_rad`. The
/// validator does not read this: a start is checked against the prescription itself
/// (`check_prescription`), this only keeps the dashboard's form within it.
pub fn narrow_to_prescription(
    catalogue: &mut DeviceExercises,
    description: &DeviceDescription,
    prescription: &exoarm_control::exercise::Prescription,
) {
    use exoarm_control::exercise::{joint, prescription::movement_label};
    for exercise in &mut catalogue.exercises {
        let Some(ty) = ExerciseType::parse(exercise.kind) else {
            continue;
        };
        let Some((min, max)) = prescription.limit(ty) else {
            continue;
        };
        if joint::moved_dof(description.model, ty).is_none() {
            continue;
        }
        let off = joint::anatomical_offset_rad(description.model, ty);
        let (lo, hi) = (min - off, max - off);
        for entry in &mut exercise.modes {
            let ModeEntry::Available(mode) = entry else {
                continue;
            };
            let params = &mut mode.parameters;
            let Some(center) = params.iter_mut().find(|p| p.name == "center_rad") else {
                continue;
            };
            let (Some(cmin), Some(cmax)) = (center.minimum, center.maximum) else {
                continue;
            };
            let (nmin, nmax) = (cmin.max(lo), cmax.min(hi));
            if nmin >= nmax {
                *entry = ModeEntry::Unavailable(UnavailableMode {
                    available: false,
                    field: "params.center_rad".into(),
                    mode: mode.mode,
                    reason: format!(
                        "the patient's prescribed range {:.1}° .. {:.1}° of {} does not overlap what this device allows ({:.1}° .. {:.1}°, anatomical)",
                        min.to_degrees(),
                        max.to_degrees(),
                        movement_label(ty),
                        (cmin + off).to_degrees(),
                        (cmax + off).to_degrees()
                    ),
                });
                continue;
            }
            center.minimum = Some(nmin);
            center.maximum = Some(nmax);
            center.prescribed = Some(Prescribed {
                max_rad: max,
                min_rad: min,
            });
            if let Some(amplitude) = params.iter_mut().find(|p| p.name == "amplitude_rad")
                && let Some(amax) = amplitude.maximum
            {
                amplitude.maximum = Some(amax.min(0.5 * (nmax - nmin)));
            }
        }
    }
}

/// Name of the OpenAPI component holding the parameters of `ty`.
pub fn params_schema_name(ty: ExerciseType) -> String {
    format!("Params_{}", ty.as_str())
}

/// One accepted occurrence of a parameter: on which device, in which mode.
struct Occurrence {
    model: DeviceModel,
    mode: Mode,
    spec: ParamSpec,
}

/// A number for a description: at most 4 decimals, no trailing zeros.
fn fmt_num(v: f64) -> String {
    let r = (v * 1e4).round() / 1e4;
    format!("{r}")
}

fn with_unit(v: f64, unit: &str) -> String {
    if unit.is_empty() || unit == "1" {
        fmt_num(v)
    } else {
        format!("{} {unit}", fmt_num(v))
    }
}

fn mode_list(modes: &[Mode]) -> String {
    modes
        .iter()
        .map(|m| m.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// The available modes of `ty` on each model.
fn available_modes(ty: ExerciseType) -> Vec<(DeviceModel, Vec<Mode>)> {
    DeviceModel::ALL
        .iter()
        .map(|&model| {
            let d = DeviceDescription::for_model(model);
            let modes = Mode::ALL
                .into_iter()
                .filter(|&m| parameter_specs(&d, ty, m).is_ok())
                .collect();
            (model, modes)
        })
        .collect()
}

/// Where a group of occurrences applies, in words: `in active_assisted` when it is the same
/// modes on every device that runs the type, `on assiston_arm` when it covers every available
/// mode of that model, else `on assiston_arm in passive, active`, `;`-separated.
fn scope(group: &[&Occurrence], available: &[(DeviceModel, Vec<Mode>)]) -> String {
    let per_model: Vec<(DeviceModel, Vec<Mode>, bool)> = available
        .iter()
        .filter(|(_, modes)| !modes.is_empty())
        .map(|(model, modes)| {
            let here: Vec<Mode> = modes
                .iter()
                .copied()
                .filter(|m| group.iter().any(|o| o.model == *model && o.mode == *m))
                .collect();
            let full = here.len() == modes.len();
            (*model, here, full)
        })
        .collect();
    if let Some((_, first, _)) = per_model.first()
        && !first.is_empty()
        && per_model.iter().all(|(_, here, _)| here == first)
        && per_model.iter().any(|(_, _, full)| !full)
    {
        return format!("in {}", mode_list(first));
    }
    per_model
        .iter()
        .filter(|(_, here, _)| !here.is_empty())
        .map(|(model, here, full)| {
            if *full {
                format!("on {}", model.as_str())
            } else {
                format!("on {} in {}", model.as_str(), mode_list(here))
            }
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Groups `occurrences` by `key` (first-seen order) and renders `value (scope)` for each
/// group, or `None` when every occurrence has the same key.
fn differing<K: PartialEq + Clone>(
    occurrences: &[&Occurrence],
    available: &[(DeviceModel, Vec<Mode>)],
    key: impl Fn(&Occurrence) -> K,
    render: impl Fn(&K) -> String,
) -> Option<String> {
    let mut groups: Vec<(K, Vec<&Occurrence>)> = Vec::new();
    for o in occurrences {
        let k = key(o);
        match groups.iter_mut().find(|(g, _)| *g == k) {
            Some((_, members)) => members.push(o),
            None => groups.push((k, vec![o])),
        }
    }
    (groups.len() > 1).then(|| {
        groups
            .iter()
            .map(|(k, members)| format!("{} ({})", render(k), scope(members, available)))
            .collect::<Vec<_>>()
            .join(", ")
    })
}

/// The JSON schema of one parameter over all its occurrences: the loosest range (so that
/// a request valid on either device validates), a default only where it is the same
/// everywhere, and a description saying where the parameter is accepted and where its
/// range, default or requirement differ.
fn property_schema(occurrences: &[&Occurrence], available: &[(DeviceModel, Vec<Mode>)]) -> Value {
    let first = &occurrences[0].spec;
    let mut p = Map::new();
    match first.kind {
        ParamKind::Choice(options) => {
            p.insert("type".into(), json!("string"));
            p.insert("enum".into(), json!(options));
        }
        ParamKind::Integer
            if occurrences
                .iter()
                .all(|o| o.spec.kind == ParamKind::Integer) =>
        {
            p.insert("type".into(), json!("integer"));
        }
        _ => {
            p.insert("type".into(), json!("number"));
        }
    }
    let unit = first.unit;
    let mins: Vec<f64> = occurrences.iter().filter_map(|o| o.spec.minimum).collect();
    let maxs: Vec<f64> = occurrences.iter().filter_map(|o| o.spec.maximum).collect();
    if mins.len() == occurrences.len() {
        let min = mins.iter().copied().fold(f64::INFINITY, f64::min);
        // The validator refuses a zero duration (0 < duration_s); every other minimum is
        // inclusive.
        let key = if first.name == "duration_s" && min == 0.0 {
            "exclusiveMinimum"
        } else {
            "minimum"
        };
        p.insert(key.into(), json!(min));
    }
    if maxs.len() == occurrences.len() {
        p.insert(
            "maximum".into(),
            json!(maxs.iter().copied().fold(f64::NEG_INFINITY, f64::max)),
        );
    }

    let mut text = first.description.to_owned();
    if !unit.is_empty() {
        text.push_str(&format!(" [{unit}]"));
    }
    text.push('.');
    let all: usize = available.iter().map(|(_, m)| m.len()).sum();
    if occurrences.len() < all {
        text.push_str(&format!(
            " Accepted only {}.",
            scope(occurrences, available)
        ));
    }
    if let Some(ranges) = differing(
        occurrences,
        available,
        |o| (o.spec.minimum, o.spec.maximum),
        |(lo, hi)| match (lo, hi) {
            (Some(lo), Some(hi)) => format!("{} .. {}", with_unit(*lo, unit), with_unit(*hi, unit)),
            _ => "unbounded".to_owned(),
        },
    ) {
        text.push_str(&format!(" Range: {ranges}."));
    }
    let default_of = |o: &Occurrence| match (o.spec.default, o.spec.default_choice) {
        (Some(v), _) => Some(json!(v)),
        (None, Some(c)) => Some(json!(c)),
        (None, None) => None,
    };
    match differing(occurrences, available, default_of, |d| match d {
        Some(Value::Number(n)) => with_unit(n.as_f64().unwrap_or(f64::NAN), unit),
        Some(v) => v.to_string(),
        None => "none".to_owned(),
    }) {
        Some(defaults) => text.push_str(&format!(" Default: {defaults}.")),
        None => {
            if let Some(d) = default_of(occurrences[0]) {
                p.insert("default".into(), d);
            }
        }
    }
    if let Some(required) = differing(
        occurrences,
        available,
        |o| o.spec.required,
        |r| if *r { "required" } else { "optional" }.to_owned(),
    ) {
        text.push_str(&format!(" {required}."));
    }
    p.insert("description".into(), json!(text));
    Value::Object(p)
}

/// The JSON schema of `params` for `ty`, generated from `parameter_specs` for AssistOn-Arm
/// in every mode it runs, with the overconstrained 5-DoF device's differences noted (its
/// parameters are included: the schema validates a request for either device).
/// Unknown keys are allowed (the server ignores them).
pub fn params_schema(ty: ExerciseType) -> Value {
    let available = available_modes(ty);
    let mut occurrences: Vec<Occurrence> = Vec::new();
    for (model, modes) in &available {
        let d = DeviceDescription::for_model(*model);
        for &mode in modes {
            for spec in parameter_specs(&d, ty, mode).unwrap_or_default() {
                occurrences.push(Occurrence {
                    model: *model,
                    mode,
                    spec,
                });
            }
        }
    }
    let mut names: Vec<&'static str> = Vec::new();
    for o in &occurrences {
        if !names.contains(&o.spec.name) {
            names.push(o.spec.name);
        }
    }
    let all: usize = available.iter().map(|(_, m)| m.len()).sum();
    let mut properties = Map::new();
    let mut required = Vec::new();
    for name in names {
        let of_name: Vec<&Occurrence> =
            occurrences.iter().filter(|o| o.spec.name == name).collect();
        if of_name.len() == all && of_name.iter().all(|o| o.spec.required) {
            required.push(name);
        }
        properties.insert(name.to_owned(), property_schema(&of_name, &available));
    }

    let mut description = format!("Parameters of `{}`.", ty.as_str());
    for (model, modes) in &available {
        let d = DeviceDescription::for_model(*model);
        if modes.is_empty() {
            let reason = parameter_specs(&d, ty, Mode::Passive)
                .err()
                .map(|e| e.message)
                .unwrap_or_default();
            description.push_str(&format!(
                " Not available on {} (422 on `type`): {reason}.",
                model.as_str()
            ));
        } else if modes.len() < Mode::ALL.len() {
            let refused: Vec<Mode> = Mode::ALL
                .into_iter()
                .filter(|m| !modes.contains(m))
                .collect();
            description.push_str(&format!(
                " On {} only in {} (422 on `mode` for {}).",
                model.as_str(),
                mode_list(modes),
                mode_list(&refused)
            ));
        }
    }
    description.push_str(
        " Give exactly one of `repetitions` or `duration_s`. Ranges here are the loosest over both \
         devices; `GET /devices/{id}/exercises` gives the exact ones for one device and mode.",
    );
    let mut schema = json!({
        "type": "object",
        "description": description,
        "properties": properties,
        "oneOf": [{"required": ["repetitions"]}, {"required": ["duration_s"]}],
    });
    if !required.is_empty() {
        schema["required"] = json!(required);
    }
    schema
}

/// The `oneOf` of `NewExercise`: one branch per type, selected by the `type` constant,
/// validating `params` against that type's schema.
pub fn new_exercise_branches() -> Vec<Value> {
    ExerciseType::ALL
        .iter()
        .map(|&ty| {
            json!({
                "properties": {
                    "type": {"const": ty.as_str()},
                    "params": {"$ref": format!("#/components/schemas/{}", params_schema_name(ty))},
                },
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_has_a_params_schema_with_its_contract_parameters() {
        for ty in ExerciseType::ALL {
            let s = params_schema(ty);
            let props = s["properties"].as_object().unwrap();
            assert!(props.contains_key("repetitions") && props.contains_key("duration_s"));
            assert!(props.contains_key("max_interaction_force_n"), "{ty:?}");
        }
        let gh = params_schema(ExerciseType::GhMobilisation);
        assert_eq!(
            gh["required"],
            json!(["pattern", "amplitude_m", "frequency_hz"])
        );
        assert!(
            gh["description"]
                .as_str()
                .unwrap()
                .contains("Not available on overconstrained_5dof")
        );
        let elbow = params_schema(ExerciseType::ElbowFlexionExtension);
        let force = elbow["properties"]["max_interaction_force_n"]["description"]
            .as_str()
            .unwrap();
        assert!(force.contains("Accepted only on assiston_arm."), "{force}");
        let aan = elbow["properties"]["min_assistance"]["description"]
            .as_str()
            .unwrap();
        assert!(aan.contains("Accepted only in active_assisted."), "{aan}");
        let center = elbow["properties"]["center_rad"]["description"]
            .as_str()
            .unwrap();
        assert!(
            center.contains("(on assiston_arm)") && center.contains("(on overconstrained_5dof)"),
            "{center}"
        );
    }

    #[test]
    fn the_catalog_lists_every_type_and_mode() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let v = serde_json::to_value(exercises_of(&d)).unwrap();
        let exercises = v["exercises"].as_array().unwrap();
        assert_eq!(exercises.len(), 8);
        for e in exercises {
            assert_eq!(e["modes"].as_array().unwrap().len(), 4);
        }
    }

    #[test]
    fn each_type_names_the_dofs_it_moves_on_each_model() {
        let arm = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let oc5 = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        assert_eq!(
            type_dofs(&arm, ExerciseType::GhMobilisation),
            ["gh_x_m", "gh_z_m"]
        );
        assert_eq!(
            type_dofs(&arm, ExerciseType::ScapularStabilisation),
            ["gh_x_m", "gh_z_m", "flexion_rad"]
        );
        assert_eq!(
            type_dofs(&arm, ExerciseType::ElbowFlexionExtension),
            ["elbow_rad"]
        );
        assert_eq!(
            type_dofs(&arm, ExerciseType::ShoulderAbductionAdduction),
            ["flexion_rad", "abduction_rad"]
        );
        assert!(type_dofs(&oc5, ExerciseType::GhMobilisation).is_empty());
        assert_eq!(
            type_dofs(&oc5, ExerciseType::ShoulderFlexionExtension),
            ["shoulder_flexion_rad"]
        );
        for ty in ExerciseType::ALL {
            for d in [&arm, &oc5] {
                let runs = Mode::ALL
                    .into_iter()
                    .any(|m| parameter_specs(d, ty, m).is_ok());
                assert_eq!(
                    runs,
                    !type_dofs(d, ty).is_empty(),
                    "{ty:?} on {:?}",
                    d.model
                );
            }
        }
    }
}
