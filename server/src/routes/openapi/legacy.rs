//! The component schemas not yet generated from types (issue 15): the patient progress of
//! `GET /patients/{id}/progress` (which `patient_report::progress` still builds as JSON) and the
//! FHIR bundle of the report. Their operations are generated (`reports.rs`); they name these
//! schemas by reference.

use serde_json::{Value, json};

/// Adds to the generated `doc` every component schema here that it lacks.
pub fn merge_unconverted(doc: &mut Value) {
    if let Some(schemas) = doc
        .pointer_mut("/components/schemas")
        .and_then(Value::as_object_mut)
    {
        for (name, schema) in report_schemas() {
            schemas.entry(name).or_insert(schema);
        }
    }
}

fn r(name: &str) -> Value {
    json!({"$ref": format!("#/components/schemas/{name}")})
}

fn report_schemas() -> Vec<(&'static str, Value)> {
    let s = json!({"type": "string"});
    let n = json!({"type": "number"});
    let nn = json!({"type": ["number", "null"]});
    let point =
        json!({"type": "object", "required": ["at", "value"], "properties": {"at": s, "value": n}});
    vec![
        ("TrendPoint", point),
        (
            "Trend",
            json!({"type": "object", "required": ["n", "first", "latest", "change", "slope_per_week", "best"], "properties": {
                "n": {"type": "integer"}, "first": r("TrendPoint"), "latest": r("TrendPoint"),
                "change": {"type": "number", "description": "latest − first"},
                "slope_per_week": {"type": ["number", "null"], "description": "least-squares slope of value on time, per week (null below two distinct times)"},
                "best": {"oneOf": [r("TrendPoint"), {"type": "null"}], "description": "best point for the direction (null for neutral metrics)"}}}),
        ),
        (
            "ProgressSeries",
            json!({"type": "object", "required": ["exercise_type", "mode", "metric", "dof", "unit", "primary", "direction", "points", "trend"], "properties": {
                "exercise_type": s, "mode": s,
                "metric": {"enum": crate::patient_report::catalogue::METRICS.iter().map(|m| m.name).collect::<Vec<_>>()},
                "dof": {"type": ["string", "null"], "description": "the DoF of a per-DoF metric (range_of_motion, rms_error, max_abs_error, smoothness_sparc)"},
                "unit": {"type": "string", "description": "SI unit of the values: rad, m, s, N, J, 1 (ratio) or count"},
                "primary": {"type": "boolean", "description": "the DoF is one the exercise moves (its primary DoFs), or the metric is not per DoF"},
                "direction": {"enum": ["higher", "lower", "target", null], "description": "which way is better; target: closest to `target`"},
                "target": n,
                "points": {"type": "array", "items": {"type": "object", "required": ["at", "session_id", "exercise_id", "value"], "properties": {
                    "at": s, "session_id": s, "exercise_id": s, "value": n,
                    "prescribed": {"type": "number", "description": "range_of_motion only: the range of the exercise's reference on that DoF (alias of exercise_reference_range, kept for compatibility)"},
                    "exercise_reference_range": {"type": "number", "description": "range_of_motion only: the range of the exercise's reference (the patient's target) on that DoF"}}}},
                "prescription": r("PrescribedLimit"),
                "trend": {"oneOf": [r("Trend"), {"type": "null"}], "description": "with the series' prescription also latest_of_prescription = latest ÷ (prescription max − min)"}}}),
        ),
        (
            "PrescribedLimit",
            json!({"type": "object", "required": ["movement", "min", "max", "range", "unit", "anatomical"], "description": "range_of_motion only, present only when the patient has a prescription for the movement the DoF measures (a joint exercise's moved DoF; the elevation of sh_rhythm and scapular_stabilisation): the patient's current prescription in the DoF's coordinates and unit (anatomical − 90° for the 5-DoF device's shoulder_flexion_rad), the anatomical limits as prescribed",
                "properties": {"movement": s, "label": s, "min": n, "max": n, "range": n, "unit": s,
                    "anatomical": {"type": "object", "properties": {"min_rad": n, "max_rad": n}}, "source": s}}),
        ),
        (
            "Progress",
            json!({"type": "object", "required": ["patient", "period", "dose", "sessions", "series", "range_of_motion", "sh_ratio", "assistance", "safety_events"], "properties": {
                "patient": {"type": "object", "properties": {"id": s, "display_name": s, "affected_side": s,
                    "prescription": {"type": "object", "description": "the patient's current prescription as stored (anatomical rad per movement); absent without one"}}},
                "period": {"type": "object", "properties": {"from": {"type": ["string", "null"]}, "to": {"type": ["string", "null"]},
                    "first_session_at": {"type": ["string", "null"]}, "last_session_at": {"type": ["string", "null"]}}},
                "generated_at": s,
                "dose": {"type": "object", "required": ["sessions", "exercises", "exercise_minutes", "repetitions"], "properties": {
                    "sessions": {"type": "integer"}, "exercises": {"type": "integer"}, "exercise_minutes": n, "repetitions": {"type": "integer"}}},
                "sessions": {"type": "array", "items": {"type": "object"}},
                "series": {"type": "array", "items": r("ProgressSeries")},
                "range_of_motion": {"type": "array", "items": {"type": "object", "required": ["exercise_type", "mode", "dof", "unit", "first", "latest"], "properties": {
                    "exercise_type": s, "mode": s, "dof": s, "unit": s, "first": n, "latest": n, "best": nn, "slope_per_week": nn,
                    "normative": {"type": ["object", "null"], "description": "human range of the movement (device-facts Tables 4.1/4.2), DoF coordinates, SI", "properties": {
                        "movement": s, "min": n, "max": n, "range": n, "source": s}},
                    "latest_of_normative": nn, "latest_prescribed": nn, "latest_of_prescribed": nn,
                    "latest_exercise_reference_range": nn, "latest_of_exercise_reference_range": nn,
                    "prescription": r("PrescribedLimit"),
                    "latest_of_prescription": {"type": ["number", "null"], "description": "latest ÷ (prescription max − min); with prescription only"}}}},
                "sh_ratio": {"type": "object", "properties": {"norm": n, "series": {"type": "array", "items": {"type": "object", "properties": {
                    "exercise_type": s, "mode": s, "points": {"type": "array"}, "first_deviation": nn, "latest_deviation": nn,
                    "trend": {"oneOf": [r("Trend"), {"type": "null"}]}}}}}},
                "assistance": {"type": "object", "properties": {
                    "points": {"type": "array", "items": {"type": "object", "properties": {"at": s, "session_id": s, "exercise_id": s, "exercise_type": s, "mode": s, "mean": nn, "final": nn}}},
                    "trends": {"type": "array"}}},
                "safety_events": {"type": "object", "properties": {"total": {"type": "integer"}, "by_kind": {"type": "object", "additionalProperties": {"type": "integer"}}}}}}),
        ),
        (
            "FhirBundle",
            json!({"type": "object", "required": ["resourceType", "type", "entry"], "description": "FHIR R4 Bundle: the Patient, then one Observation per metric value per exercise (status final, category therapy, code LOINC or https://exoarm.dev/fhir/CodeSystem/exercise-metric, valueQuantity in UCUM: deg, mm, s, N, J, 1, {count}; bodySite = the DoF)",
                "properties": {"resourceType": {"const": "Bundle"}, "type": {"const": "collection"}, "timestamp": s, "entry": {"type": "array", "items": {"type": "object", "properties": {"fullUrl": s, "resource": {"type": "object"}}}}}}),
        ),
    ]
}
