//! What exercises a device model runs and with which parameters, read from
//! `exoarm_control::exercise::parameter_specs` (the same specs the validator reads):
//! the JSON of `GET /api/v1/devices/{id}/exercises` (the dashboard builds its forms from it)
//! and the per-type parameter schemas of the OpenAPI document.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{ExerciseType, Mode, ParamKind, ParamSpec, parameter_specs};
use serde_json::{Map, Value, json};

/// One parameter as the dashboard reads it: `kind` is `number`, `integer` or `choice`;
/// `options` only for choices; `unit`, `minimum`, `maximum` and `default` are `null` when
/// they do not apply.
pub fn parameter_json(spec: &ParamSpec) -> Value {
    let (kind, options) = match spec.kind {
        ParamKind::Number => ("number", None),
        ParamKind::Integer => ("integer", None),
        ParamKind::Choice(options) => ("choice", Some(options)),
    };
    let default = match (spec.default, spec.default_choice) {
        (Some(v), _) => json!(v),
        (None, Some(c)) => json!(c),
        (None, None) => Value::Null,
    };
    let mut v = json!({
        "name": spec.name,
        "kind": kind,
        "unit": (!spec.unit.is_empty()).then_some(spec.unit),
        "minimum": spec.minimum,
        "maximum": spec.maximum,
        "default": default,
        "required": spec.required,
        "description": spec.description,
    });
    if let Some(options) = options {
        v["options"] = json!(options);
    }
    v
}

/// Every exercise type × mode on `description`'s model: the parameters of each available
/// combination, or why it is not available.
pub fn exercises_json(description: &DeviceDescription) -> Value {
    let exercises: Vec<Value> = ExerciseType::ALL
        .iter()
        .map(|&ty| {
            let modes: Vec<Value> = Mode::ALL
                .iter()
                .map(|&mode| match parameter_specs(description, ty, mode) {
                    Ok(specs) => json!({
                        "mode": mode.as_str(),
                        "available": true,
                        "parameters": specs.iter().map(parameter_json).collect::<Vec<_>>(),
                    }),
                    Err(e) => json!({
                        "mode": mode.as_str(),
                        "available": false,
                        "field": e.field,
                        "reason": e.message,
                    }),
                })
                .collect();
            json!({"type": ty.as_str(), "modes": modes})
        })
        .collect();
    json!({"model": description.model.as_str(), "exercises": exercises})
}

/// Narrows a catalogue ([`exercises_json`]) to a patient's prescription: for each joint type
/// with a limit, `center_rad` to the prescribed range (converted from anatomical angles to the
/// device's DoF) and `amplitude_rad` to half its width, both within the device's own ranges;
/// a mode whose centre range becomes empty is marked unavailable on `params.center_rad`. The
/// validator does not read this: a start is checked against the prescription itself
/// (`check_prescription`), this only keeps the dashboard's form within it.
pub fn narrow_to_prescription(
    catalogue: &mut Value,
    description: &DeviceDescription,
    prescription: &exoarm_control::exercise::Prescription,
) {
    use exoarm_control::exercise::{joint, prescription::movement_label};
    let Some(exercises) = catalogue["exercises"].as_array_mut() else {
        return;
    };
    for exercise in exercises {
        let Some(ty) = exercise["type"].as_str().and_then(ExerciseType::parse) else {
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
        let Some(modes) = exercise["modes"].as_array_mut() else {
            continue;
        };
        for mode in modes.iter_mut().filter(|m| m["available"] == true) {
            let Some(params) = mode["parameters"].as_array_mut() else {
                continue;
            };
            let bound = |p: &Value, k: &str| p[k].as_f64();
            let center = params.iter_mut().find(|p| p["name"] == "center_rad");
            let Some(center) = center else { continue };
            let (Some(cmin), Some(cmax)) = (bound(center, "minimum"), bound(center, "maximum"))
            else {
                continue;
            };
            let (nmin, nmax) = (cmin.max(lo), cmax.min(hi));
            if nmin >= nmax {
                *mode = json!({
                    "mode": mode["mode"],
                    "available": false,
                    "field": "params.center_rad",
                    "reason": format!(
                        "the patient's prescribed range {:.1}° .. {:.1}° of {} does not overlap what this device allows ({:.1}° .. {:.1}°, anatomical)",
                        min.to_degrees(), max.to_degrees(), movement_label(ty), (cmin + off).to_degrees(), (cmax + off).to_degrees()
                    ),
                });
                continue;
            }
            center["minimum"] = json!(nmin);
            center["maximum"] = json!(nmax);
            center["prescribed"] = json!({"min_rad": min, "max_rad": max});
            if let Some(amplitude) = params.iter_mut().find(|p| p["name"] == "amplitude_rad")
                && let Some(amax) = bound(amplitude, "maximum")
            {
                amplitude["maximum"] = json!(amax.min(0.5 * (nmax - nmin)));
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
        let v = exercises_json(&d);
        let exercises = v["exercises"].as_array().unwrap();
        assert_eq!(exercises.len(), 8);
        for e in exercises {
            assert_eq!(e["modes"].as_array().unwrap().len(), 4);
        }
    }
}
