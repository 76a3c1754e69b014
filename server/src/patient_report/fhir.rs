//! The report as a FHIR R4 `Bundle` (type `collection`) for hospital systems: the `Patient`
//! and one `Observation` per metric value per exercise (per DoF for per-DoF metrics, the DoF
//! in `bodySite`), status `final`, category `therapy`, coded with LOINC where a code fits
//! (exercise duration: 101691-4 "Duration of physical activity") and the project's CodeSystem
//! otherwise, `valueQuantity` in UCUM (`deg` for angles, `mm` for translations, `s`, `N`, `J`,
//! `1` for ratios, `{count}` for counts), `effectiveDateTime` the exercise's start.
//!
//! FHIR ids allow `[A-Za-z0-9-.]` only: the server's ids map `_` to `-`; the original ids are
//! kept as identifiers.

use serde_json::{Value, json};

use super::catalogue::{self, METRICS, dof_label};
use super::{ExerciseRecord, ReportData, SessionRecord};

/// UCUM.
pub const UCUM: &str = "http://unitsofmeasure.org";
/// Identifier systems for the server's own ids.
pub const PATIENT_ID_SYSTEM: &str = "https://exoarm.dev/fhir/id/patient";
pub const OBSERVATION_ID_SYSTEM: &str = "https://exoarm.dev/fhir/id/exercise-metric";
/// CodeSystem of the DoFs (movements) in `bodySite`.
pub const DOF_SYSTEM: &str = "https://exoarm.dev/fhir/CodeSystem/dof";

fn fhir_id(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                c
            } else {
                '-'
            }
        })
        .take(64)
        .collect()
}

/// UCUM unit and display for a metric's SI unit (`unit` is the shown one).
fn quantity(value_si: f64, si_unit: &str) -> Value {
    let d = catalogue::display(si_unit);
    let unit = match d.unit {
        "deg" => "°",
        "{count}" => "count",
        u => u,
    };
    json!({"value": value_si * d.factor, "unit": unit, "system": UCUM, "code": d.unit})
}

fn observation(
    data: &ReportData,
    session: &SessionRecord,
    exercise: &ExerciseRecord,
    n: usize,
    metric: &catalogue::Metric,
    dof: Option<&str>,
    value: f64,
) -> Value {
    let (system, code, display) = metric.code;
    let patient_ref = format!("Patient/{}", fhir_id(&data.patient.id));
    let local = match dof {
        Some(d) => format!("{}/{}/{}", exercise.row.id, metric.name, d),
        None => format!("{}/{}", exercise.row.id, metric.name),
    };
    let mut o = json!({
        "resourceType": "Observation",
        "id": fhir_id(&format!("{}-{n}", exercise.row.id)),
        "identifier": [{"system": OBSERVATION_ID_SYSTEM, "value": local}],
        "status": "final",
        "category": [{"coding": [{"system": "http://terminology.hl7.org/CodeSystem/observation-category", "code": "therapy", "display": "Therapy"}]}],
        "code": {"coding": [{"system": system, "code": code, "display": display}], "text": metric.label},
        "subject": {"reference": patient_ref, "display": data.patient.display_name},
        "effectiveDateTime": exercise.row.started_at,
        "issued": data.generated_at,
        "valueQuantity": quantity(value, metric.unit_for(dof)),
        "device": {"display": format!("{} ({})", session.row.device_id, session.row.device_model)},
        "note": [{"text": format!("{} exercise, {} mode, session {}", exercise.row.kind, exercise.row.mode, session.row.id)}],
    });
    if let Some(d) = dof {
        o["bodySite"] = json!({"coding": [{"system": DOF_SYSTEM, "code": d, "display": dof_label(d)}], "text": dof_label(d)});
    }
    o
}

pub fn render(data: &ReportData) -> Value {
    let p = &data.patient;
    let base = "https://exoarm.dev/fhir";
    let patient = json!({
        "resourceType": "Patient",
        "id": fhir_id(&p.id),
        "identifier": [{"system": PATIENT_ID_SYSTEM, "value": p.id}],
        "name": [{"text": p.display_name}],
    });
    let mut entries =
        vec![json!({"fullUrl": format!("{base}/Patient/{}", fhir_id(&p.id)), "resource": patient})];
    for (session, exercise) in data.exercises() {
        let mut n = 0;
        for metric in &METRICS {
            for (dof, value) in metric.values(&exercise.metrics) {
                n += 1;
                let o = observation(data, session, exercise, n, metric, dof, value);
                let url = format!(
                    "{base}/Observation/{}",
                    o["id"].as_str().unwrap_or_default()
                );
                entries.push(json!({"fullUrl": url, "resource": o}));
            }
        }
    }
    let mut bundle = json!({
        "resourceType": "Bundle",
        "id": fhir_id(&format!("report-{}", p.id)),
        "type": "collection",
        "timestamp": data.generated_at,
        "entry": entries,
    });
    valid_fhir_strings(&mut bundle);
    bundle
}

/// FHIR's `string` admits no control characters but tab, CR and LF (R4 §2.24.0.1): a name or
/// note stored before names were checked must not make the whole export invalid, so every
/// string of the bundle drops them.
fn valid_fhir_strings(v: &mut Value) {
    match v {
        Value::String(s) => s.retain(|c| !c.is_control() || matches!(c, '\t' | '\r' | '\n')),
        Value::Array(items) => items.iter_mut().for_each(valid_fhir_strings),
        Value::Object(m) => m.values_mut().for_each(valid_fhir_strings),
        _ => {}
    }
}

#[cfg(test)]
mod string_tests {
    use super::*;

    #[test]
    fn control_characters_leave_every_string_of_the_bundle() {
        let mut v = json!({"name": [{"text": "Ada\u{0000}\u{0007} Love\nlace\t"}], "n": 3});
        valid_fhir_strings(&mut v);
        assert_eq!(v["name"][0]["text"], "Ada Love\nlace\t");
        assert_eq!(v["n"], 3);
    }
}
