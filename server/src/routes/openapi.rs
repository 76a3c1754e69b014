//! `GET /api/v1/openapi.json`: the OpenAPI 3.1 description of every endpoint.
//!
//! Written by hand next to the routes it describes; the API tests check that every
//! routed path appears here.

use axum::routing::get;
use axum::{Json, Router};
use exoarm_control::characterization::EXPERIMENTS;
use exoarm_control::exercise::ExerciseType;
use serde_json::{Value, json};

use super::exercise_catalog::{new_exercise_branches, params_schema, params_schema_name};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/openapi.json", get(|| async { Json(document()) }))
}

fn problem_responses(codes: &[u16]) -> Value {
    let mut m = serde_json::Map::new();
    for code in codes {
        m.insert(
            code.to_string(),
            json!({"description": reason(*code), "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}}),
        );
    }
    Value::Object(m)
}

fn reason(code: u16) -> &'static str {
    match code {
        400 => "Malformed body",
        401 => "Not authenticated",
        403 => "Role not allowed",
        404 => "Unknown id",
        409 => "Conflict (device busy, wrong state)",
        422 => "Invalid (out of range, unreachable, unsafe)",
        503 => "Device loop unavailable",
        _ => "Error",
    }
}

/// One operation: summary, optional JSON request schema, success status and schema, error codes.
fn op(summary: &str, request: Option<Value>, ok: u16, response: Value, errors: &[u16]) -> Value {
    let mut responses = problem_responses(errors);
    responses[ok.to_string()] = if ok == 204 {
        json!({"description": "No content"})
    } else {
        json!({"description": "OK", "content": {"application/json": {"schema": response}}})
    };
    let mut o = json!({"summary": summary, "responses": responses});
    if let Some(schema) = request {
        o["requestBody"] =
            json!({"required": true, "content": {"application/json": {"schema": schema}}});
    }
    o
}

fn with_params(mut o: Value, names: &[&str]) -> Value {
    o["parameters"] = names
        .iter()
        .map(|n| json!({"name": n, "in": "path", "required": true, "schema": {"type": "string"}}))
        .collect();
    o
}

fn obj() -> Value {
    json!({"type": "object"})
}

fn num() -> Value {
    json!({"type": "number"})
}

fn vecn(n: usize) -> Value {
    json!({"type": "array", "items": num(), "minItems": n, "maxItems": n})
}

fn vec3() -> Value {
    vecn(3)
}

fn mat(rows: usize, cols: usize) -> Value {
    json!({"type": "array", "items": vecn(cols), "minItems": rows, "maxItems": rows})
}

/// A kinematics endpoint: POST JSON, 400 malformed, 401, 422 unreachable/singular/invalid.
fn kin(summary: &str, request: Value, response: Value) -> Value {
    json!({"post": op(summary, Some(request), 200, response, &[400, 401, 422])})
}

fn r(name: &str) -> Value {
    json!({"$ref": format!("#/components/schemas/{name}")})
}

/// The `/kinematics/*` operations (kept apart: one `json!` for the whole document
/// would exceed the macro recursion limit).
fn kinematics_paths() -> Vec<(&'static str, Value)> {
    vec![
        (
            "/kinematics/rrp3/inverse",
            kin(
                "3RRP inverse kinematics (closed form)",
                r("Rrp3Pose"),
                json!({"type": "object", "required": ["q_rad", "s_m"], "properties": {"q_rad": vec3(), "s_m": vec3()}}),
            ),
        ),
        (
            "/kinematics/rrp3/forward",
            kin(
                "3RRP forward kinematics (closed form)",
                json!({"type": "object", "required": ["q_rad"], "properties": {"q_rad": vec3(), "geometry": obj()}}),
                json!({"type": "object", "required": ["x_m", "z_m", "theta_rad", "s_m"], "properties": {"x_m": num(), "z_m": num(), "theta_rad": num(), "s_m": vec3()}}),
            ),
        ),
        (
            "/kinematics/rrp3/jacobian",
            kin(
                "3RRP Jacobian d(x,z,theta)/d(q1..q3), |det J| and singularity distance",
                r("Rrp3Pose"),
                json!({"type": "object", "required": ["jacobian", "manipulability"], "properties": {"jacobian": mat(3, 3), "manipulability": num(), "singularity_distance": num()}}),
            ),
        ),
        (
            "/kinematics/rrp3/workspace",
            kin(
                "3RRP translational workspace and manipulability ratio on a grid (Fig. 4.1a, 4.2)",
                json!({"type": "object", "properties": {"theta_rad": num(), "grid_n": {"type": "integer", "minimum": 3, "maximum": 201}, "geometry": obj()}}),
                obj(),
            ),
        ),
        (
            "/kinematics/schmidt/forward",
            kin(
                "Schmidt coupling: elbow translation and its Jacobian",
                json!({"type": "object", "required": ["sigma_rad", "alpha3_rad"], "properties": {"sigma_rad": vecn(2), "alpha3_rad": num(), "geometry": obj()}}),
                json!({"type": "object", "required": ["y_m", "z_m", "alpha3_rad", "jacobian"], "properties": {"y_m": num(), "z_m": num(), "alpha3_rad": num(), "jacobian": mat(3, 3)}}),
            ),
        ),
        (
            "/kinematics/wrist/forward",
            kin(
                "Forearm–wrist module orientation and Z-Y-X Euler angles",
                json!({"type": "object", "required": ["gamma_rad"], "properties": {"gamma_rad": vec3()}}),
                json!({"type": "object", "required": ["rotation", "euler_zyx_rad"], "properties": {"rotation": mat(3, 3), "euler_zyx_rad": {"type": "object", "properties": {"omega": num(), "epsilon": num(), "phi": num()}}, "angular_velocity_jacobian": mat(3, 3)}}),
            ),
        ),
        (
            "/kinematics/arm/forward",
            kin(
                "Whole AssistOn-Arm chain: hand position and orientation",
                json!({"type": "object", "required": ["joints"], "properties": {"joints": {"type": "object", "additionalProperties": num()}, "geometry": obj()}}),
                r("ArmPose"),
            ),
        ),
        (
            "/kinematics/arm/inverse",
            kin(
                "Whole-arm numeric inverse (damped least squares, joint limits respected)",
                json!({"type": "object", "required": ["position_m", "rotation"], "properties": {"position_m": vec3(), "rotation": mat(3, 3), "seed": {"type": "object", "additionalProperties": num()}, "geometry": obj()}}),
                json!({"type": "object", "required": ["joints", "iterations", "residual"], "properties": {"joints": {"type": "object", "additionalProperties": num()}, "iterations": {"type": "integer"}, "residual": num()}}),
            ),
        ),
        (
            "/kinematics/arm/jacobian",
            kin(
                "Whole-arm 6×11 Jacobian (rows vx vy vz wx wy wz)",
                json!({"type": "object", "required": ["joints"], "properties": {"joints": {"type": "object", "additionalProperties": num()}, "geometry": obj()}}),
                json!({"type": "object", "required": ["jacobian"], "properties": {"jacobian": mat(6, 11), "rows": {"type": "array", "items": {"type": "string"}}, "columns": {"type": "array", "items": {"type": "string"}}}}),
            ),
        ),
        (
            "/kinematics/arm/workspace",
            kin(
                "Hand workspace by sampling joint space",
                json!({"type": "object", "properties": {"samples": {"type": "integer", "minimum": 1, "maximum": 20000}, "seed": {"type": "integer", "minimum": 0}, "geometry": obj()}}),
                obj(),
            ),
        ),
        (
            "/kinematics/oc5/inverse",
            kin(
                "Overconstrained 5-DoF manipulator: inverse kinematics of both spherical manipulators",
                json!({"type": "object", "required": ["upper", "lower"], "properties": {
                "upper": {"type": "object", "required": ["zeta_rad", "psi_rad", "xi_rad"], "properties": {"zeta_rad": num(), "psi_rad": num(), "xi_rad": num()}},
                "lower": {"type": "object", "required": ["varphi_rad", "sigma_rad"], "properties": {"varphi_rad": num(), "sigma_rad": num()}}, "geometry": obj()}}),
                json!({"type": "object", "required": ["upper", "lower", "singular"], "properties": {"upper": obj(), "lower": obj(), "singular": {"type": "boolean"}}}),
            ),
        ),
        (
            "/kinematics/oc5/workspace",
            kin(
                "Overconstrained 5-DoF manipulator: reachable range of each exercise movement",
                json!({"type": "object", "properties": {"step_deg": {"type": "number", "minimum": 0.1, "maximum": 10}, "geometry": obj()}}),
                obj(),
            ),
        ),
    ]
}

/// The `/characterization/*` operations (digital-twin experiments and their report).
fn characterization_paths() -> Vec<(&'static str, Value)> {
    let mut run = op(
        "Run a digital-twin characterization experiment on the simulated device: results table \
         (thesis figure, twin figure, ratio, improved controller) and raw data",
        Some(json!({"type": "object", "additionalProperties": true,
            "description": "Parameters of the experiment (SI units, the unit in each name); missing keys take the thesis's set-up. An empty body means all defaults."})),
        200,
        r("CharacterizationResult"),
        &[400, 401, 404, 422],
    );
    run["requestBody"]["required"] = json!(false);
    run["parameters"] = json!([{"name": "experiment", "in": "path", "required": true,
        "schema": {"enum": EXPERIMENTS}}]);
    let report = json!({
        "summary": "Every experiment with its defaults: a printable HTML page with inline SVG plots, or CSV (one line per table row). An experiment that fails is shown with its error.",
        "parameters": [{"name": "format", "in": "query", "required": false, "schema": {"enum": ["html", "csv"], "default": "html"}}],
        "responses": {
            "200": {"description": "The report", "content": {
                "text/html": {"schema": {"type": "string"}},
                "text/csv": {"schema": {"type": "string", "description": "header experiment,name,unit,thesis,twin,ratio,improved"}}}},
            "401": {"description": "Not authenticated"},
            "422": {"description": "Unknown format"}}
    });
    vec![
        ("/characterization/{experiment}", json!({"post": run})),
        ("/characterization/report", json!({"get": report})),
    ]
}

/// `from` / `to` query parameters of the progress and report endpoints.
fn period_params() -> Vec<Value> {
    ["from", "to"]
        .iter()
        .map(|name| {
            json!({"name": name, "in": "query", "required": false,
                "description": "RFC 3339 timestamp or date YYYY-MM-DD (a `to` date includes its whole day); sessions starting in [from, to]",
                "schema": {"type": "string"}})
        })
        .collect()
}

/// `/patients/{id}/progress` and `/patients/{id}/report` (issue 7).
fn report_paths() -> Vec<(&'static str, Value)> {
    let id = json!({"name": "id", "in": "path", "required": true, "schema": {"type": "string"}});
    let mut progress_params = vec![id.clone()];
    progress_params.extend(period_params());
    let mut progress = op(
        "A patient's progress: every stored exercise metric as a time series across sessions (one series per exercise type, mode, metric and DoF) with trends (first, latest, change, least-squares slope per week, best), range of motion against the human normative range and the prescribed movement, SH ratio against the 2:1 norm, assist-as-needed support over time. Any role.",
        None,
        200,
        r("Progress"),
        &[401, 404, 422],
    );
    progress["parameters"] = Value::Array(progress_params);
    let mut report_params = vec![
        id,
        json!({"name": "format", "in": "query", "required": false, "schema": {"enum": ["html", "pdf", "csv", "fhir"], "default": "html"}}),
    ];
    report_params.extend(period_params());
    let problem = json!({"application/problem+json": {"schema": r("Problem")}});
    let report = json!({
        "summary": "The clinician report from the same data as the progress: printable A4 HTML with inline SVG charts (default), the same content as PDF, CSV (one row per exercise with its metrics), or a FHIR R4 Bundle (type collection) of Observations (one per metric value per exercise, UCUM units). A patient without sessions gets an empty report. Any role.",
        "parameters": report_params,
        "responses": {
            "200": {"description": "The report", "content": {
                "text/html": {"schema": {"type": "string"}},
                "application/pdf": {"schema": {"type": "string", "format": "binary"}},
                "text/csv": {"schema": {"type": "string", "description": "columns session_id, session_started_at, device_id, device_model, exercise_id, seq, type, mode, state, started_at, ended_at, samples, the whole-exercise metrics (SI, unit in the name), safety_event_kinds, then <metric>.<dof> for range_of_motion, rms_error, max_abs_error, smoothness_sparc and prescribed_range"}},
                "application/fhir+json": {"schema": r("FhirBundle")}}},
            "401": {"description": "Not authenticated", "content": problem.clone()},
            "404": {"description": "Unknown patient", "content": problem.clone()},
            "422": {"description": "Unknown format or bad period", "content": problem}}
    });
    vec![
        ("/patients/{id}/progress", json!({"get": progress})),
        ("/patients/{id}/report", json!({"get": report})),
    ]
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
                    "prescribed": {"type": "number", "description": "range_of_motion only: the range of the exercise's reference on that DoF"}}}},
                "trend": {"oneOf": [r("Trend"), {"type": "null"}]}}}),
        ),
        (
            "Progress",
            json!({"type": "object", "required": ["patient", "period", "dose", "sessions", "series", "range_of_motion", "sh_ratio", "assistance", "safety_events"], "properties": {
                "patient": {"type": "object", "properties": {"id": s, "display_name": s, "affected_side": s}},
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
                    "latest_of_normative": nn, "latest_prescribed": nn, "latest_of_prescribed": nn}}},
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

fn characterization_schemas() -> Vec<(&'static str, Value)> {
    let s = json!({"type": "string"});
    let num = json!({"type": "number"});
    let nums = json!({"type": "array", "items": {"type": "number"}});
    vec![
        (
            "CharacterizationRow",
            json!({"type": "object", "required": ["name", "unit", "thesis", "twin", "ratio"], "properties": {
            "name": s, "unit": s,
            "thesis": {"type": ["number", "null"], "description": "the published figure (null where the thesis has none, e.g. a rerun with other parameters)"},
            "twin": num, "ratio": {"type": ["number", "null"], "description": "twin / thesis"},
            "improved": {"type": "number", "description": "our best controller's figure on the same twin, where the experiment has one"}}}),
        ),
        (
            "CharacterizationResult",
            json!({"type": "object", "required": ["experiment", "rows", "data"], "properties": {
            "experiment": {"enum": EXPERIMENTS},
            "rows": {"type": "array", "items": r("CharacterizationRow")},
            "data": {"type": "object", "required": ["params", "plots"], "properties": {
                "params": {"type": "object", "description": "the parameters used, defaults filled in"},
                "plots": {"type": "array", "items": {"type": "object", "required": ["title", "kind", "series"], "properties": {
                    "title": s, "kind": {"enum": ["line", "xy", "scatter"]},
                    "series": {"type": "array", "items": {"type": "object", "required": ["name", "x_unit", "y_unit", "x", "y"], "properties": {
                        "name": s, "x_unit": s, "y_unit": s, "x": nums, "y": nums}}}}}}}}}}),
        ),
    ]
}

pub fn document() -> Value {
    let authed = [401];
    let obj = json!({"type": "object"});
    let exercise_control = |s: &str| {
        with_params(
            json!({"post": op(s, None, 200, r("Exercise"), &[401, 403, 404, 409, 503])}),
            &["id", "eid"],
        )
    };
    let mut doc = json!({
        "openapi": "3.1.0",
        "info": {"title": "exoarm", "version": env!("CARGO_PKG_VERSION"),
                 "description": "Therapy-session server for upper-limb rehabilitation exoskeletons. SI units; the unit is in each field name."},
        "servers": [{"url": "/api/v1"}],
        "security": [{"session": []}],
        "paths": {
            "/auth/login": {"post": {
                "security": [],
                "summary": "Log in; sets the session cookie",
                "requestBody": {"required": true, "content": {"application/json": {"schema": r("Login")}}},
                "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object", "properties": {"user": r("User")}}}}},
                               "400": {"description": "Malformed body"}, "401": {"description": "Wrong username or password"}, "422": {"description": "Missing field"}}}},
            "/auth/logout": {"post": op("Log out (revokes the session server-side)", None, 204, obj.clone(), &[])},
            "/auth/me": {"get": op("The current user", None, 200, r("User"), &authed)},
            "/devices": {"get": op("Hosted devices", None, 200, json!({"type": "array", "items": r("Device")}), &authed)},
            "/devices/{id}": with_params(json!({"get": op("One device with its geometry and limits", None, 200, r("Device"), &[401, 404])}), &["id"]),
            "/devices/{id}/estop": with_params(json!({"post": op("Emergency stop: actuators limp at once, latched", None, 200, r("Device"), &[401, 403, 404, 503])}), &["id"]),
            "/devices/{id}/reset": with_params(json!({"post": op("Leave e-stop or fault back to idle", None, 200, r("Device"), &[401, 403, 404, 409, 503])}), &["id"]),
            "/devices/{id}/loop": with_params(json!({"get": op("Control-loop timing", None, 200, r("LoopReport"), &[401, 404])}), &["id"]),
            "/devices/{id}/exercises": with_params(json!({"get": op("Every exercise type × mode of this device's model: the parameters (unit, range, default) of each available combination, or why it is not available",
                None, 200, r("DeviceExercises"), &[401, 404])}), &["id"]),
            "/devices/{id}/kinematics/inverse": with_params(json!({"post": op("Actuator positions for a DoF pose of this device (DoFs not given keep their home value)",
                Some(json!({"type": "object", "required": ["dofs"], "properties": {"dofs": {"type": "object", "additionalProperties": {"type": "number"}}}})),
                200, json!({"type": "object", "required": ["actuators"], "properties": {"actuators": {"type": "object", "additionalProperties": {"type": "number"}}}}), &[400, 401, 404, 422])}), &["id"]),
            "/devices/{id}/kinematics/forward": with_params(json!({"post": op("The DoF pose for actuator positions (seed: a pose near the answer)",
                Some(json!({"type": "object", "required": ["actuators"], "properties": {"actuators": {"type": "object", "additionalProperties": {"type": "number"}}, "seed": {"type": "object", "additionalProperties": {"type": "number"}}}})),
                200, json!({"type": "object", "required": ["dofs"], "properties": {"dofs": {"type": "object", "additionalProperties": {"type": "number"}}}}), &[400, 401, 404, 422])}), &["id"]),
            "/devices/{id}/telemetry": with_params(json!({"get": {
                "summary": "Live telemetry WebSocket (upgrade); query rate_hz 1..1000, default 50",
                "parameters": [{"name": "rate_hz", "in": "query", "required": false, "schema": {"type": "integer", "minimum": 1, "maximum": 1000}}],
                "responses": {"101": {"description": "Switching protocols"}, "401": {"description": "Not authenticated"}, "404": {"description": "Unknown device"}, "422": {"description": "Bad rate_hz"}}}}), &["id"]),
            "/patients": {
                "get": op("Patients", None, 200, json!({"type": "array", "items": r("Patient")}), &authed),
                "post": op("Create a patient", Some(r("NewPatient")), 201, r("Patient"), &[400, 401, 403, 422]),
            },
            "/patients/{id}": with_params(json!({"get": op("One patient", None, 200, r("Patient"), &[401, 404])}), &["id"]),
            "/sessions": {"post": op("Open a session of a patient on a device", Some(r("NewSession")), 201, r("Session"), &[400, 401, 403, 409, 422])},
            "/sessions/{id}": with_params(json!({"get": op("A session with its exercises and safety events", None, 200, r("Session"), &[401, 404])}), &["id"]),
            "/sessions/{id}/close": with_params(json!({"post": op("Close a session (stops a running exercise)", None, 200, r("Session"), &[401, 403, 404, 409])}), &["id"]),
            "/sessions/{id}/exercises": with_params(json!({"post": op("Start an exercise on the session's device at once", Some(r("NewExercise")), 201, r("Exercise"), &[400, 401, 403, 404, 409, 422, 503])}), &["id"]),
            "/sessions/{id}/exercises/{eid}/pause": exercise_control("Pause (controlled hold)"),
            "/sessions/{id}/exercises/{eid}/resume": exercise_control("Resume"),
            "/sessions/{id}/exercises/{eid}/stop": exercise_control("Stop (controlled ramp to standstill)"),
            "/sessions/{id}/exercises/{eid}/telemetry.csv": with_params(json!({"get": {
                "summary": "Every recorded control-loop sample of the exercise",
                "responses": {"200": {"description": "CSV: t_s, ref.<dof>, pos.<dof>, force.<name>, phase, rep", "content": {"text/csv": {"schema": {"type": "string"}}}},
                               "401": {"description": "Not authenticated"}, "404": {"description": "Unknown id"}}}}), &["id", "eid"]),
            "/simulations": {"post": op("Run an exercise headless against a simulated device, faster than real time (same control code as a session)",
                Some(json!({"type": "object", "required": ["device_model", "exercise"], "properties": {
                    "device_model": {"enum": ["assiston_arm", "overconstrained_5dof"]},
                    "patient": {"type": "object", "properties": {"preset": {"enum": ["healthy", "mild_hemiparesis", "severe_hemiparesis", "spastic"]}}},
                    "exercise": {"$ref": "#/components/schemas/NewExercise"},
                    "seed": {"type": "integer", "minimum": 0}}})),
                200, json!({"type": "object", "required": ["id", "metrics", "samples", "sim_time_s", "wall_time_s"], "properties": {
                    "id": {"type": "string"}, "metrics": {"type": "object"}, "samples": {"type": "integer"}, "sim_time_s": {"type": "number"},
                    "wall_time_s": {"type": "number"}, "speedup": {"type": "number"}, "outcome": {"type": ["string", "null"]}, "events": {"type": "array"}}}),
                &[400, 401, 422])},
            "/simulations/{id}": with_params(json!({"get": op("A stored simulation's request and outcome", None, 200, json!({"type": "object"}), &[401, 404])}), &["id"]),
            "/simulations/{id}/telemetry.csv": with_params(json!({"get": {
                "summary": "Every simulated control-loop sample (same columns as a session's telemetry)",
                "responses": {"200": {"description": "CSV", "content": {"text/csv": {"schema": {"type": "string"}}}},
                               "401": {"description": "Not authenticated"}, "404": {"description": "Unknown id"}}}}), &["id"]),
            "/openapi.json": {"get": {"security": [], "summary": "This document", "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": obj}}}}}},
        },
        "components": {
            "securitySchemes": {"session": {"type": "apiKey", "in": "cookie", "name": "exoarm_session"}},
            "schemas": schemas(),
        }
    });
    if let Some(schemas) = doc["components"]["schemas"].as_object_mut() {
        schemas.extend(
            ExerciseType::ALL
                .into_iter()
                .map(|ty| (params_schema_name(ty), params_schema(ty))),
        );
    }
    if let Some(paths) = doc["paths"].as_object_mut() {
        paths.extend(
            kinematics_paths()
                .into_iter()
                .chain(characterization_paths())
                .chain(report_paths())
                .map(|(k, v)| (k.to_owned(), v)),
        );
    }
    if let Some(schemas) = doc["components"]["schemas"].as_object_mut() {
        schemas.extend(
            characterization_schemas()
                .into_iter()
                .chain(report_schemas())
                .map(|(k, v)| (k.to_owned(), v)),
        );
    }
    doc
}

fn schemas() -> Value {
    let num = json!({"type": "number"});
    let s = json!({"type": "string"});
    let ns = json!({"type": ["string", "null"]});
    let nn = json!({"type": ["number", "null"]});
    json!({
        "Problem": {"type": "object", "required": ["type", "title", "status", "detail"], "properties": {
            "type": s, "title": s, "status": {"type": "integer"}, "detail": s,
            "errors": {"type": "array", "items": {"type": "object", "required": ["field", "message"], "properties": {"field": s, "message": s}}}}},
        "Rrp3Pose": {"type": "object", "required": ["x_m", "z_m", "theta_rad"], "properties": {"x_m": num, "z_m": num, "theta_rad": num, "geometry": {"type": "object"}}},
        "ArmPose": {"type": "object", "required": ["position_m", "rotation"], "properties": {"position_m": {"type": "array", "items": num, "minItems": 3, "maxItems": 3}, "rotation": {"type": "array", "items": {"type": "array", "items": num}}}},
        "Login": {"type": "object", "required": ["username", "password"], "properties": {"username": s, "password": s}},
        "User": {"type": "object", "required": ["id", "username", "role"], "properties": {"id": s, "username": s, "role": {"enum": ["therapist", "clinician", "admin"]}}},
        "Dof": {"type": "object", "required": ["name", "kind", "unit", "min", "max"], "properties": {"name": s, "kind": {"enum": ["actuated", "measured"]}, "unit": s, "min": num, "max": num}},
        "Device": {"type": "object", "required": ["id", "model", "state", "dofs"], "properties": {
            "id": s, "model": {"enum": ["assiston_arm", "overconstrained_5dof"]},
            "state": {"enum": ["idle", "running", "paused", "stopping", "estop", "fault"]},
            "dofs": {"type": "array", "items": {"$ref": "#/components/schemas/Dof"}},
            "session_id": ns, "exercise_id": ns, "geometry": {"type": "object"}, "limits": {"type": "object"},
            "force_channels": {"type": "array", "items": {"type": "object", "properties": {"name": s, "unit": s}}}}},
        "LoopReport": {"type": "object", "required": ["rate_hz", "ticks", "overruns", "tick_compute_us", "period_error_us"], "properties": {
            "rate_hz": {"type": "integer"}, "ticks": {"type": "integer"}, "overruns": {"type": "integer"}, "dropped_messages": {"type": "integer"},
            "tick_compute_us": {"$ref": "#/components/schemas/Percentiles"}, "period_error_us": {"$ref": "#/components/schemas/Percentiles"}}},
        "Percentiles": {"type": "object", "required": ["p50", "p99", "max"], "properties": {"p50": num, "p99": num, "max": num}},
        "NewPatient": {"type": "object", "required": ["display_name", "affected_side"], "properties": {
            "display_name": {"type": "string", "minLength": 1, "maxLength": 100}, "affected_side": {"enum": ["left", "right"]},
            "birth_year": {"type": "integer", "minimum": 1900, "maximum": 2026}, "sex": {"enum": ["female", "male", "other"]},
            "height_m": {"type": "number", "minimum": 1.0, "maximum": 2.3}, "mass_kg": {"type": "number", "minimum": 25, "maximum": 250},
            "upper_arm_length_m": {"type": "number", "minimum": 0.155, "maximum": 0.465}, "forearm_length_m": {"type": "number", "minimum": 0.2, "maximum": 0.31},
            "notes": {"type": "string", "maxLength": 2000}}},
        "Patient": {"type": "object", "required": ["id", "display_name", "affected_side", "created_at"], "properties": {
            "id": s, "display_name": s, "affected_side": {"enum": ["left", "right"]}, "birth_year": {"type": ["integer", "null"]}, "sex": ns,
            "height_m": nn, "mass_kg": nn, "upper_arm_length_m": nn, "forearm_length_m": nn, "notes": ns, "created_at": s}},
        "NewSession": {"type": "object", "required": ["patient_id", "device_id"], "properties": {"patient_id": s, "device_id": s}},
        "Session": {"type": "object", "required": ["id", "patient_id", "device_id", "state", "started_at"], "properties": {
            "id": s, "patient_id": s, "device_id": s, "device_model": s, "state": {"enum": ["open", "closed", "interrupted"]},
            "created_by": s, "started_at": s, "ended_at": ns,
            "exercises": {"type": "array", "items": {"$ref": "#/components/schemas/Exercise"}},
            "safety_events": {"type": "array", "items": {"type": "object"}}}},
        "NewExercise": {"type": "object", "required": ["type", "mode"],
            "description": "The `params` of each type are described by `Params_<type>`, selected by `type` (the `oneOf` below).",
            "properties": {
            "type": {"enum": ["gh_mobilisation", "scapular_stabilisation", "sh_rhythm", "shoulder_flexion_extension", "shoulder_abduction_adduction", "internal_external_rotation", "elbow_flexion_extension", "pronation_supination"]},
            "mode": {"enum": ["passive", "active_assisted", "active", "resistive"]},
            "params": {"type": "object", "description": "Parameters of the exercise type: see `Params_<type>` (e.g. `Params_gh_mobilisation`); unknown keys are ignored."}},
            "oneOf": new_exercise_branches()},
        "Exercise": {"type": "object", "required": ["id", "type", "mode", "params", "state", "started_at"], "properties": {
            "id": s, "session_id": s, "seq": {"type": "integer"}, "type": s, "mode": s, "params": {"type": "object"},
            "state": {"enum": ["running", "paused", "stopping", "completed", "stopped", "aborted", "interrupted"]},
            "started_at": s, "ended_at": ns, "metrics": {"type": "object"}, "device_state": s}},
        "ExerciseParameter": {"type": "object", "required": ["name", "kind", "unit", "minimum", "maximum", "default", "required", "description"], "properties": {
            "name": s, "kind": {"enum": ["number", "integer", "choice"]},
            "unit": {"type": ["string", "null"], "description": "SI unit (`m`, `rad`, `Hz`, `s`, `N`, `N/m`, `N·m/rad`, `1` for a ratio); null for choices"},
            "minimum": nn, "maximum": nn, "default": {"type": ["number", "string", "null"]},
            "options": {"type": "array", "items": s, "description": "the accepted values of a choice"},
            "required": {"type": "boolean", "description": "`repetitions` and `duration_s` are both listed as optional: exactly one of them is required"},
            "description": s}},
        "DeviceExercises": {"type": "object", "required": ["device_id", "model", "exercises"], "properties": {
            "device_id": s, "model": {"enum": ["assiston_arm", "overconstrained_5dof"]},
            "exercises": {"type": "array", "items": {"type": "object", "required": ["type", "modes"], "properties": {
                "type": s,
                "modes": {"type": "array", "items": {"oneOf": [
                    {"type": "object", "required": ["mode", "available", "parameters"], "properties": {
                        "mode": s, "available": {"const": true},
                        "parameters": {"type": "array", "items": {"$ref": "#/components/schemas/ExerciseParameter"}}}},
                    {"type": "object", "required": ["mode", "available", "reason"], "properties": {
                        "mode": s, "available": {"const": false},
                        "field": {"enum": ["type", "mode"], "description": "the request field a start with this combination is refused on (422)"},
                        "reason": s}}]}}}}}}},
    })
}
