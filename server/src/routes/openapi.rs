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

/// One problem+json response with its own description.
fn problem_response(description: &str) -> Value {
    json!({"description": description, "content": {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}})
}

fn reason(code: u16) -> &'static str {
    match code {
        400 => "Malformed body (missing, not JSON, not an object)",
        401 => "Not authenticated",
        403 => "Role not allowed",
        404 => "Unknown id",
        409 => "Conflict (device busy, wrong state)",
        413 => "Body too large (over 256 KiB)",
        414 => "Request target too long (over 8192 bytes)",
        415 => "Body not sent as application/json",
        429 => "Too many failed logins (Retry-After says when to try again)",
        422 => "Invalid (out of range, unreachable, unsafe)",
        426 => "Not a WebSocket handshake (the response names Upgrade: websocket)",
        503 => {
            "Unavailable: the device loop did not answer, the database cannot be written, or the server is busy with requests of this kind"
        }
        _ => "Error",
    }
}

/// Every operation answers 414 to a request target over `error::MAX_URI_BYTES` (refused
/// before routing).
fn every_operation_may_refuse_a_long_target(doc: &mut Value) {
    let Some(paths) = doc["paths"].as_object_mut() else {
        return;
    };
    for item in paths.values_mut() {
        let Some(ops) = item.as_object_mut() else {
            continue;
        };
        for (method, op) in ops.iter_mut() {
            if method == "parameters" {
                continue;
            }
            if let Some(responses) = op["responses"].as_object_mut() {
                responses
                    .entry("414")
                    .or_insert_with(|| problem_response(reason(414)));
            }
        }
    }
}

/// A patient's name: no control characters or text-direction overrides anywhere
/// (`DisplayName::parse`).
const NO_CONTROLS: &str =
    "^[^\\u0000-\\u001f\\u007f-\\u009f\\u202a-\\u202e\\u2066-\\u2069\\u200e\\u200f\\u061c]*$";

/// A character that is neither white space nor invisible (zero-width space, joiners, word
/// joiner, BOM): what must be left of a name once its ends are trimmed.
const VISIBLE: &str = "[^\\t\\n\\u000b\\f\\r \\u0085\\u00a0\\u1680\\u2000-\\u200d\\u2028\\u2029\\u202f\\u205f\\u2060\\u3000\\ufeff]";

/// The refusals of every operation with a JSON request body ([`crate::json::JsonObject`]).
const BODY_ERRORS: [u16; 4] = [400, 413, 415, 422];

/// `schema`, or JSON null.
fn or_null(schema: Value) -> Value {
    json!({"anyOf": [schema, {"type": "null"}]})
}

fn accepts_null(schema: &Value) -> bool {
    let typed_null = match &schema["type"] {
        Value::String(t) => t == "null",
        Value::Array(ts) => ts.iter().any(|t| t == "null"),
        _ => false,
    };
    typed_null
        || ["anyOf", "oneOf"]
            .iter()
            .filter_map(|k| schema[*k].as_array())
            .any(|alternatives| alternatives.iter().any(accepts_null))
}

/// Every optional property of an object schema also accepts null, read as absent — as
/// [`crate::json::Fields`] reads request bodies (`{"seed": null}` is `{}`).
fn optional_nullable(mut schema: Value) -> Value {
    let required: Vec<String> = schema["required"]
        .as_array()
        .map(|r| {
            r.iter()
                .filter_map(|n| n.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default();
    if let Some(properties) = schema.get_mut("properties").and_then(Value::as_object_mut) {
        for (name, property) in properties.iter_mut() {
            if !required.contains(name) && !accepts_null(property) {
                *property = or_null(property.take());
            }
        }
    }
    schema
}

/// The JSON Schema of every override [`crate::json::merge_overrides`] accepts for the default
/// `value`: any subset of its keys (no others), each value of the same shape (numbers,
/// booleans, strings, arrays of the same length); never null.
fn shape_schema(value: &Value) -> Value {
    match value {
        Value::Object(m) => json!({"type": "object", "additionalProperties": false,
            "properties": m.iter().map(|(k, v)| (k.clone(), shape_schema(v))).collect::<serde_json::Map<_, _>>()}),
        Value::Array(items) => {
            let shapes: Vec<Value> = items.iter().map(shape_schema).collect();
            let mut a = json!({"type": "array", "minItems": items.len(), "maxItems": items.len()});
            match shapes.first() {
                Some(first) if shapes.iter().all(|s| s == first) => a["items"] = first.clone(),
                _ => {
                    a["prefixItems"] = Value::Array(shapes);
                    a["items"] = json!(false);
                }
            }
            a
        }
        Value::Number(_) => json!({"type": "number"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Null => json!({"not": {}}),
    }
}

/// The optional `geometry` overrides of a kinematics request, from the mechanism's defaults.
fn geometry_schema<T: serde::Serialize>(default: T) -> Value {
    let mut s = shape_schema(&serde_json::to_value(default).unwrap_or_default());
    s["description"] = json!(
        "overrides of the default geometry (GET /devices/{id} shows it): any subset of its keys, each of the same shape; values are then checked (422 on geometry.<key>)"
    );
    s
}

/// `{"<name>": number}` with only these names.
fn named_numbers(names: &[&str], description: &str) -> Value {
    let properties: serde_json::Map<String, Value> =
        names.iter().map(|n| ((*n).to_owned(), num())).collect();
    json!({"type": "object", "additionalProperties": false, "properties": properties, "description": description})
}

/// The whole-arm joint vector `{"<joint>": value}`: the 11 joints, within the default
/// geometry's joint limits.
fn arm_joints_schema(description: &str) -> Value {
    use exoarm_control::kinematics::arm;
    let limits = arm::joint_limits(&arm::ArmGeometry::default());
    let properties: serde_json::Map<String, Value> = arm::ARM_JOINT_NAMES
        .iter()
        .zip(limits)
        .map(|(n, (lo, hi))| {
            (
                (*n).to_owned(),
                json!({"type": "number", "minimum": lo, "maximum": hi}),
            )
        })
        .collect();
    json!({"type": "object", "additionalProperties": false, "properties": properties,
        "description": format!("{description}; limits of the default geometry (a geometry override of joint_limits moves them)")})
}

/// One operation: summary, optional JSON request schema, success status and schema, error codes
/// (an operation with a request body also answers [`BODY_ERRORS`]).
fn op(summary: &str, request: Option<Value>, ok: u16, response: Value, errors: &[u16]) -> Value {
    let mut codes = errors.to_vec();
    if request.is_some() {
        codes.extend(BODY_ERRORS);
    }
    codes.sort_unstable();
    codes.dedup();
    let mut responses = problem_responses(&codes);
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
    json!({"post": op(summary, Some(optional_nullable(request)), 200, response, &[400, 401, 422])})
}

fn r(name: &str) -> Value {
    json!({"$ref": format!("#/components/schemas/{name}")})
}

/// The `/kinematics/*` operations (kept apart: one `json!` for the whole document
/// would exceed the macro recursion limit).
fn kinematics_paths() -> Vec<(&'static str, Value)> {
    use exoarm_control::kinematics::{arm, oc5, rrp3, schmidt};
    let rrp3_g = geometry_schema(rrp3::Rrp3Geometry::default());
    let schmidt_g = geometry_schema(schmidt::SchmidtGeometry::default());
    let arm_g = geometry_schema(arm::ArmGeometry::default());
    let oc5_g = geometry_schema(oc5::Oc5Geometry::default());
    let joints = arm_joints_schema("joint values by name (a joint not given takes its home value)");
    let seed =
        arm_joints_schema("the start of the iteration (a joint not given takes its home value)");
    let mut paths = vec![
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
                json!({"type": "object", "required": ["q_rad"], "properties": {"q_rad": vec3(), "geometry": rrp3_g}}),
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
                json!({"type": "object", "properties": {"theta_rad": num(), "grid_n": {"type": "integer", "minimum": 3, "maximum": 201}, "geometry": rrp3_g}}),
                obj(),
            ),
        ),
        (
            "/kinematics/schmidt/forward",
            kin(
                "Schmidt coupling: elbow translation and its Jacobian",
                json!({"type": "object", "required": ["sigma_rad", "alpha3_rad"], "properties": {"sigma_rad": vecn(2), "alpha3_rad": num(), "geometry": schmidt_g}}),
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
                json!({"type": "object", "required": ["joints"], "properties": {"joints": joints, "geometry": arm_g}}),
                r("ArmPose"),
            ),
        ),
        (
            "/kinematics/arm/inverse",
            kin(
                "Whole-arm numeric inverse (damped least squares, joint limits respected)",
                json!({"type": "object", "required": ["position_m", "rotation"], "properties": {"position_m": vec3(), "rotation": mat(3, 3), "seed": seed, "geometry": arm_g}}),
                json!({"type": "object", "required": ["joints", "iterations", "residual"], "properties": {"joints": {"type": "object", "additionalProperties": num()}, "iterations": {"type": "integer"}, "residual": num()}}),
            ),
        ),
        (
            "/kinematics/arm/jacobian",
            kin(
                "Whole-arm 6×11 Jacobian (rows vx vy vz wx wy wz)",
                json!({"type": "object", "required": ["joints"], "properties": {"joints": joints, "geometry": arm_g}}),
                json!({"type": "object", "required": ["jacobian"], "properties": {"jacobian": mat(6, 11), "rows": {"type": "array", "items": {"type": "string"}}, "columns": {"type": "array", "items": {"type": "string"}}}}),
            ),
        ),
        (
            "/kinematics/arm/workspace",
            kin(
                "Hand workspace by sampling joint space",
                json!({"type": "object", "properties": {"samples": {"type": "integer", "minimum": 1, "maximum": 20000}, "seed": {"type": "integer", "minimum": 0}, "geometry": arm_g}}),
                obj(),
            ),
        ),
        (
            "/kinematics/oc5/inverse",
            kin(
                "Overconstrained 5-DoF manipulator: inverse kinematics of both spherical manipulators",
                json!({"type": "object", "required": ["upper", "lower"], "properties": {
                "upper": {"type": "object", "required": ["zeta_rad", "psi_rad", "xi_rad"], "properties": {"zeta_rad": num(), "psi_rad": num(), "xi_rad": num()}},
                "lower": {"type": "object", "required": ["varphi_rad", "sigma_rad"], "properties": {"varphi_rad": num(), "sigma_rad": num()}}, "geometry": oc5_g}}),
                json!({"type": "object", "required": ["upper", "lower", "singular"], "properties": {"upper": obj(), "lower": obj(), "singular": {"type": "boolean"}}}),
            ),
        ),
        (
            "/kinematics/oc5/workspace",
            kin(
                "Overconstrained 5-DoF manipulator: reachable range of each exercise movement",
                json!({"type": "object", "properties": {"step_deg": {"type": "number", "minimum": 0.1, "maximum": 10}, "geometry": oc5_g}}),
                obj(),
            ),
        ),
    ];
    for (path, operation) in &mut paths {
        if let Some(example) = kinematics_example(path) {
            operation["post"]["requestBody"]["content"]["application/json"]["example"] = example;
        }
    }
    paths
}

/// A request that succeeds with the default geometry, for the operations where one is rare
/// among arbitrary numbers (most poses are out of reach or singular).
fn kinematics_example(path: &str) -> Option<Value> {
    use exoarm_control::kinematics::{arm, rrp3};
    let centre = json!({"x_m": 0.0, "z_m": 0.0, "theta_rad": 0.0});
    match path {
        "/kinematics/rrp3/inverse" | "/kinematics/rrp3/jacobian" => Some(centre),
        "/kinematics/rrp3/forward" => {
            let g = rrp3::Rrp3Geometry::default();
            let pose = rrp3::TaskPose {
                x_m: 0.0,
                z_m: 0.0,
                theta_rad: 0.0,
            };
            rrp3::inverse(&g, &pose)
                .ok()
                .map(|j| json!({"q_rad": j.q_rad}))
        }
        "/kinematics/schmidt/forward" => Some(json!({"sigma_rad": [0.5, -1.2], "alpha3_rad": 0.4})),
        "/kinematics/arm/inverse" => {
            let g = arm::ArmGeometry::default();
            arm::forward(&g, &arm::home(&g)).ok().map(|p| {
                let r = p.rotation;
                json!({"position_m": [p.position_m.x, p.position_m.y, p.position_m.z],
                       "rotation": (0..3).map(|i| (0..3).map(|j| r[(i, j)]).collect::<Vec<f64>>()).collect::<Vec<_>>()})
            })
        }
        _ => None,
    }
}

/// The `/characterization/*` operations (digital-twin experiments and their report).
fn characterization_paths() -> Vec<(&'static str, Value)> {
    let mut run = op(
        "Run a digital-twin characterization experiment on the simulated device: results table \
         (thesis figure, twin figure, ratio, improved controller) and raw data",
        Some(json!({"type": "object",
            "description": "Parameters of the experiment (SI units, the unit in each name); missing keys take the thesis's set-up. An empty body means all defaults. Each experiment takes its own keys (the result's data.params lists them, defaults filled in): an unknown key or a value out of range is a 422 naming it."})),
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
            "401": problem_response("Not authenticated"),
            "422": problem_response("Unknown format (or a query parameter given twice)"),
            "503": problem_response("The experiments did not finish within the response timeout (60 s)")}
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
                "description": "RFC 3339 timestamp or date YYYY-MM-DD (a `to` date includes its whole day); sessions starting in [from, to]; `to` before `from` is a 422; an empty value is no bound",
                "schema": {"anyOf": [{"type": "string", "format": "date-time"}, {"type": "string", "format": "date"},
                    {"type": "string", "pattern": "^\\s*$", "description": "empty: no bound"}]}})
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

/// `/patients/{id}` (read and edit) and `/patients/{id}/sessions`.
fn patient_paths() -> Vec<(&'static str, Value)> {
    let patch = op(
        "Edit a patient: a partial update of display_name, affected_side, birth_year, sex, height_m, mass_kg, upper_arm_length_m, forearm_length_m, notes and prescription (which replaces the whole object). Absent fields are kept; null clears an optional field (display_name and affected_side cannot be cleared; a null or {} prescription removes every limit). The rules are those of the create; any invalid field is a 422 naming it (e.g. prescription.elbow_flexion_extension.max_rad) and nothing changes. Therapists and admins only. Returns the updated patient.",
        Some(r("PatientPatch")),
        200,
        r("Patient"),
        &[400, 401, 403, 404, 422],
    );
    let sessions = op(
        "A patient's sessions, newest first, each with its number of exercises, their distinct types (in the order first run) and the exercise minutes (sum of the exercises' metrics.duration_s, as the report's therapy dose; a running exercise counts 0). Any role.",
        None,
        200,
        json!({"type": "array", "items": r("PatientSession")}),
        &[401, 404],
    );
    vec![
        (
            "/patients/{id}",
            with_params(
                json!({"get": op("One patient", None, 200, r("Patient"), &[401, 404]), "patch": patch}),
                &["id"],
            ),
        ),
        (
            "/patients/{id}/sessions",
            with_params(json!({"get": sessions}), &["id"]),
        ),
    ]
}

/// `/users*` and `/audit` (administrators only; issue 8).
fn admin_paths() -> Vec<(&'static str, Value)> {
    let admin_errors = [401, 403];
    let list = op(
        "Every user account (never a password hash). Admins only.",
        None,
        200,
        json!({"type": "array", "items": r("UserAccount")}),
        &admin_errors,
    );
    let create = op(
        "Create a user: username (3-64 of letters, digits, . _ -), role, password (12-128 characters, stored as argon2id). Admins only.",
        Some(r("NewUser")),
        201,
        r("UserAccount"),
        &[400, 401, 403, 409, 422],
    );
    let update = op(
        "Change a user's role and/or disable (true: every login session of the account ends at once) or enable them. The last enabled admin cannot be disabled or demoted (409). Admins only.",
        Some(r("UserPatch")),
        200,
        r("UserAccount"),
        &[400, 401, 403, 404, 409, 422],
    );
    let password = op(
        "Set a new password (12-128 characters); every login session of the account ends. Admins only.",
        Some(
            json!({"type": "object", "required": ["password"], "additionalProperties": false,
            "properties": {"password": {"type": "string", "minLength": 12, "maxLength": 128}}}),
        ),
        204,
        obj(),
        &[400, 401, 403, 404, 422],
    );
    let mut audit = op(
        "The audit log, newest first: logins and failures, access denials, reads and writes of patient data, device commands, user administration; with user, time, method, path, status and client address (never a password, token or body). Admins only.",
        None,
        200,
        r("AuditPage"),
        &[401, 403, 422],
    );
    audit["parameters"] = json!([
        {"name": "limit", "in": "query", "required": false, "schema": {"type": "integer", "minimum": 1, "maximum": 1000, "default": 100}},
        {"name": "before_id", "in": "query", "required": false, "description": "page: entries older than this id (the previous page's next_before_id)", "schema": {"type": "integer", "minimum": 1}},
        {"name": "user_id", "in": "query", "required": false, "schema": {"type": "string"}},
        {"name": "action", "in": "query", "required": false, "schema": {"type": "string"}}]);
    vec![
        ("/users", json!({"get": list, "post": create})),
        (
            "/users/{id}",
            with_params(json!({"patch": update}), &["id"]),
        ),
        (
            "/users/{id}/password",
            with_params(json!({"post": password}), &["id"]),
        ),
        ("/audit", json!({"get": audit})),
        (
            "/settings/retention",
            json!({"get": op(
                "The retention policy: days the audit log keeps authenticated users' entries (default 2190) and anonymous ones (default 90), days full-rate telemetry is kept after its exercise ends (null: for ever, the default; exercises, metrics and safety events are never removed), days headless simulations are kept (default 90). Applied at start and hourly. Admins only.",
                None, 200, r("RetentionPolicy"), &admin_errors),
            "patch": op(
                "Change any subset of the retention policy (audit_days 365-36500, anonymous_audit_days 1-365, telemetry_days null or 30-36500, simulation_days 1-36500); 422 names each bad field and changes nothing. Admins only.",
                Some(r("RetentionPatch")), 200, r("RetentionPolicy"), &[400, 401, 403, 415, 422])}),
        ),
        (
            "/settings/safety",
            json!({"get": op(
                "Safety settings: require_live_connection (default false) — when true an exercise starts only for a therapist whose login's telemetry WebSocket sent a heartbeat within the deadman's timeout (else 409), so the deadman is armed from the first tick. Admins only.",
                None, 200, r("SafetySettings"), &admin_errors),
            "patch": op(
                "Change the safety settings; 422 names each bad field and changes nothing. Admins only.",
                Some(r("SafetySettings")), 200, r("SafetySettings"), &[400, 401, 403, 415, 422])}),
        ),
        (
            "/settings/retention/apply",
            json!({"post": op(
                "Apply the retention policy now; what it removed. Admins only.",
                None, 200, r("RetentionApplied"), &admin_errors)}),
        ),
    ]
}

fn admin_schemas() -> Vec<(&'static str, Value)> {
    let s = json!({"type": "string"});
    let ns = json!({"type": ["string", "null"]});
    let role = json!({"enum": ["therapist", "clinician", "admin"]});
    let days = |min: u32| json!({"type": "integer", "minimum": min, "maximum": 36500});
    let count = json!({"type": "integer", "minimum": 0});
    vec![
        (
            "RetentionPolicy",
            json!({"type": "object", "required": ["audit_days", "anonymous_audit_days", "telemetry_days", "simulation_days"],
            "properties": {"audit_days": days(365), "anonymous_audit_days": {"type": "integer", "minimum": 1, "maximum": 365},
            "telemetry_days": {"type": ["integer", "null"], "minimum": 30, "maximum": 36500},
            "simulation_days": days(1)}}),
        ),
        (
            "SafetySettings",
            json!({"type": "object", "additionalProperties": false,
            "properties": {"require_live_connection": {"type": "boolean"}}}),
        ),
        (
            "RetentionPatch",
            json!({"type": "object", "additionalProperties": false,
            "properties": {"audit_days": days(365), "anonymous_audit_days": {"type": "integer", "minimum": 1, "maximum": 365},
            "telemetry_days": {"type": ["integer", "null"], "minimum": 30, "maximum": 36500},
            "simulation_days": days(1)}}),
        ),
        (
            "RetentionApplied",
            json!({"type": "object", "required": ["policy", "removed"], "properties": {
            "policy": r("RetentionPolicy"),
            "removed": {"type": "object", "required": ["audit_entries", "anonymous_audit_entries", "exercises_telemetry_removed", "telemetry_chunks", "simulations", "expired_logins"],
            "properties": {"audit_entries": count, "anonymous_audit_entries": count, "exercises_telemetry_removed": count,
            "telemetry_chunks": count, "simulations": count, "expired_logins": count}}}}),
        ),
        (
            "UserAccount",
            json!({"type": "object", "required": ["id", "username", "role", "disabled", "created_at"],
            "properties": {"id": s, "username": s, "role": role, "disabled": {"type": "boolean"}, "created_at": s}}),
        ),
        (
            "NewUser",
            json!({"type": "object", "required": ["username", "role", "password"], "properties": {
            "username": {"type": "string", "minLength": 3, "maxLength": 64, "pattern": "^[A-Za-z0-9._-]+$"},
            "role": role, "password": {"type": "string", "minLength": 12, "maxLength": 128}}}),
        ),
        (
            "UserPatch",
            json!({"type": "object", "additionalProperties": false, "properties": {
            "role": role, "disabled": {"type": "boolean"}}}),
        ),
        (
            "AuditEntry",
            json!({"type": "object", "required": ["id", "at", "action", "method", "target", "status"], "properties": {
            "id": {"type": "integer"}, "at": s, "user_id": ns, "username": ns, "role": ns, "action": s,
            "method": s, "target": s, "status": {"type": "integer"}, "client": ns, "detail": ns}}),
        ),
        (
            "AuditPage",
            json!({"type": "object", "required": ["entries", "next_before_id"], "properties": {
            "entries": {"type": "array", "items": r("AuditEntry")},
            "next_before_id": {"type": ["integer", "null"]}}}),
        ),
    ]
}

fn patient_schemas() -> Vec<(&'static str, Value)> {
    use exoarm_control::exercise::prescription::{MOVEMENTS, movement_label, normative_range};
    let s = json!({"type": "string"});
    let ns = json!({"type": ["string", "null"]});
    let nn = json!({"type": ["number", "null"]});
    let limits: serde_json::Map<String, Value> = MOVEMENTS
        .iter()
        .filter_map(|m| {
            let (lo, hi) = normative_range(*m)?;
            let bound = json!({"type": "number", "minimum": lo, "maximum": hi});
            Some((
                m.as_str().to_owned(),
                json!({"type": "object", "required": ["min_rad", "max_rad"], "additionalProperties": false,
                       "description": format!("{}: min_rad < max_rad, both within the human range {:.0}°..{:.0}°", movement_label(*m), lo.to_degrees(), hi.to_degrees()),
                       "properties": {"min_rad": bound, "max_rad": bound}}),
            ))
        })
        .collect();
    let prescription = json!({"type": "object", "additionalProperties": false, "properties": limits,
        "description": "Per-movement prescription limits, anatomical angles in rad: shoulder flexion 0 = arm hanging (+ forward; the 5-DoF device's shoulder_flexion_rad is measured above the transverse plane, so anatomical = device + 90°); shoulder abduction = what that exercise type elevates or turns on the device (AssistOn-Arm: elevation in the frontal plane, 0 = hanging; 5-DoF device: horizontal abduction from the sagittal plane), hence its range is the union of both human ranges; elbow 0 = extended; pronation/supination and internal/external rotation 0 = neutral. Any subset of the five movements; {} = no limits. Enforced when an exercise starts (POST /sessions/{id}/exercises) and in a simulation with patient_id: the exercise's movement on its joint (a joint exercise's sine excursion center_rad ± amplitude_rad, not the lead-in from the home posture; sh_rhythm and the arm raise of scapular_stabilisation from the arm hanging to amplitude) must lie within the limit of that movement, else 422 on params.amplitude_rad (params.center_rad when the centre itself is outside)."});
    // The create's field schemas; the optional ones may also be null (cleared).
    let create = schemas()["NewPatient"]["properties"].clone();
    let mut patch_props = serde_json::Map::new();
    for key in crate::domain::PatientPatch::FIELDS {
        let schema = match key {
            "display_name" | "affected_side" => create[key].clone(),
            "prescription" => json!({"oneOf": [r("Prescription"), {"type": "null"}]}),
            _ => json!({"oneOf": [create[key].clone(), {"type": "null"}]}),
        };
        patch_props.insert(key.to_owned(), schema);
    }
    vec![
        ("Prescription", prescription),
        (
            "PatientPatch",
            json!({"type": "object", "description": "Any subset of the patient's editable fields, each with the rules of NewPatient; id, created_at and updated_at are read-only and ignored; other keys are a 422.", "properties": patch_props}),
        ),
        (
            "Patient",
            json!({"type": "object", "required": ["id", "display_name", "affected_side", "created_at", "prescription"], "properties": {
                "id": s, "display_name": s, "affected_side": {"enum": ["left", "right"]}, "birth_year": {"type": ["integer", "null"]}, "sex": ns,
                "height_m": nn, "mass_kg": nn, "upper_arm_length_m": nn, "forearm_length_m": nn, "notes": ns, "created_at": s,
                "prescription": r("Prescription"),
                "updated_at": {"type": ["string", "null"], "description": "last edit (RFC 3339); null if never edited"}}}),
        ),
        (
            "PatientSession",
            json!({"type": "object", "required": ["id", "device_id", "device_model", "state", "started_at", "ended_at", "exercise_count", "exercise_types", "exercise_minutes"], "properties": {
                "id": s, "device_id": s, "device_model": s, "state": {"enum": ["open", "closed", "interrupted"]},
                "started_at": s, "ended_at": ns,
                "exercise_count": {"type": "integer", "description": "exercises run in the session, whatever their end state (a start the device refused, aborted without metrics, is left out)"},
                "exercise_types": {"type": "array", "items": s, "description": "distinct types, in the order first run"},
                "exercise_minutes": {"type": "number", "description": "sum of the exercises' metrics.duration_s / 60"}}}),
        ),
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

/// The body of `POST /simulations`.
fn simulation_request() -> Value {
    use exoarm_control::patient::PatientParams;
    let healthy = PatientParams::preset("healthy")
        .and_then(|p| serde_json::to_value(p).ok())
        .unwrap_or_default();
    let mut patient = shape_schema(&healthy);
    patient["description"] = json!(
        "the simulated patient: a preset (default healthy) and any of its parameters beside it (each of the shape of the preset's; the merged values are then checked, 422 on patient.<key>)"
    );
    let presets: Vec<&str> = PatientParams::PRESETS.to_vec();
    patient["properties"]["preset"] = or_null(json!({"enum": presets}));
    patient["properties"]["patient_id"] = or_null(
        json!({"type": "string", "description": "the same as the top-level patient_id (give one)"}),
    );
    optional_nullable(
        json!({"type": "object", "required": ["device_model", "exercise"], "properties": {
        "device_model": {"enum": ["assiston_arm", "overconstrained_5dof"]},
        "patient": patient,
        "patient_id": {"type": "string", "description": "a stored patient (also accepted as patient.patient_id): the exercise must keep within that patient's prescription limits, as in a live session (422 on exercise.params.amplitude_rad or exercise.params.center_rad otherwise); unknown id: 422 on the field"},
        "exercise": {"$ref": "#/components/schemas/NewExercise"},
        "seed": {"type": "integer", "minimum": 0, "maximum": 9.0e15, "default": 1}}}),
    )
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

pub fn document() -> Value {
    let authed = [401];
    let dev_dofs = named_numbers(
        &device_names(false),
        "DoF values by name (this device's DoFs, each within its min..max of GET /devices/{id}; a DoF not given keeps its home value)",
    );
    let dev_actuators = named_numbers(
        &device_names(true),
        "actuator positions by name (this device's actuators; one not given keeps its home value)",
    );
    let dev_seed = named_numbers(
        &device_names(false),
        "a DoF pose near the answer, by name (this device's DoFs; default home)",
    );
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
                 "description": "Therapy-session server for upper-limb rehabilitation exoskeletons. SI units; the unit is in each field name. Errors are application/problem+json. In a JSON body an optional field given as null is the same as one left out."},
        "servers": [{"url": "/api/v1"}],
        "security": [{"session": []}],
        "paths": {
            "/auth/login": {"post": {
                "security": [],
                "summary": "Log in; sets the session cookie",
                "requestBody": {"required": true, "content": {"application/json": {"schema": r("Login")}}},
                "responses": {"200": {"description": "OK", "content": {"application/json": {"schema": {"type": "object", "required": ["user"], "properties": {"user": r("User")}}}}},
                               "400": problem_response(reason(400)), "401": problem_response("Wrong username or password (or the account is disabled)"),
                               "413": problem_response(reason(413)), "415": problem_response(reason(415)),
                               "422": problem_response("Missing field, or not a string"),
                               "429": problem_response("Too many failed logins for this account from this address (5 in 15 min) or from this address (20); Retry-After gives the seconds to wait"),
                               "503": problem_response("Too many logins at once (the password checks' queue is full), or the database cannot be written; try again")}}},
            "/auth/logout": {"post": {
                "security": [],
                "summary": "Log out: revokes the session of the cookie sent, if any (without one, or with an expired one, there is nothing to revoke: 204 all the same); clears the cookie",
                "responses": {"204": {"description": "No content"}}}},
            "/auth/me": {"get": op("The current user", None, 200, r("User"), &authed)},
            "/devices": {"get": op("Hosted devices", None, 200, json!({"type": "array", "items": r("Device")}), &authed)},
            "/devices/{id}": with_params(json!({"get": op("One device with its geometry and limits", None, 200, r("Device"), &[401, 404])}), &["id"]),
            "/devices/{id}/estop": with_params(json!({"post": op("Emergency stop: actuators limp at once, latched", None, 200, r("Device"), &[401, 403, 404, 503])}), &["id"]),
            "/devices/{id}/reset": with_params(json!({"post": op("Leave e-stop or fault back to idle", None, 200, r("Device"), &[401, 403, 404, 409, 503])}), &["id"]),
            "/devices/{id}/lower_to_rest": with_params(json!({"post": op("After a protective stop, with the arm held: move it slowly (at most 10°/s and 10 mm/s) to the rest pose, then idle there", None, 200, r("Device"), &[401, 403, 404, 409, 503])}), &["id"]),
            "/devices/{id}/release": with_params(json!({"post": op("After a protective stop: drives off, the brakes hold the arm; a reset is needed after", None, 200, r("Device"), &[401, 403, 404, 409, 503])}), &["id"]),
            "/devices/{id}/loop": with_params(json!({"get": op("Control-loop timing", None, 200, r("LoopReport"), &[401, 404])}), &["id"]),
            "/devices/{id}/exercises": with_params(json!({"get": op("Every exercise type × mode of this device's model: the parameters (unit, range, default) of each available combination, or why it is not available",
                None, 200, r("DeviceExercises"), &[401, 404])}), &["id"]),
            "/devices/{id}/kinematics/inverse": with_params(json!({"post": op("Actuator positions for a DoF pose of this device (DoFs not given keep their home value)",
                Some(json!({"type": "object", "required": ["dofs"], "properties": {"dofs": dev_dofs}})),
                200, json!({"type": "object", "required": ["actuators"], "properties": {"actuators": {"type": "object", "additionalProperties": {"type": "number"}}}}), &[400, 401, 404, 422])}), &["id"]),
            "/devices/{id}/kinematics/forward": with_params(json!({"post": op("The DoF pose for actuator positions (seed: a pose near the answer)",
                Some(optional_nullable(json!({"type": "object", "required": ["actuators"], "properties": {"actuators": dev_actuators, "seed": dev_seed}}))),
                200, json!({"type": "object", "required": ["dofs"], "properties": {"dofs": {"type": "object", "additionalProperties": {"type": "number"}}}}), &[400, 401, 404, 422])}), &["id"]),
            "/devices/{id}/telemetry": with_params(json!({"get": {
                "summary": "Live telemetry WebSocket (a GET with the WebSocket handshake headers: Connection: Upgrade, Upgrade: websocket, Sec-WebSocket-Version: 13, Sec-WebSocket-Key); query rate_hz 1..1000, default 50. Checked in this order: login (401), device (404), rate_hz (422), then the handshake: a plain GET is a 426, a handshake without Sec-WebSocket-Key a 400.",
                "parameters": [{"name": "rate_hz", "in": "query", "required": false, "schema": {"type": "integer", "minimum": 1, "maximum": 1000, "default": 50}}],
                "responses": {"101": {"description": "Switching protocols: the telemetry WebSocket"},
                    "400": problem_response("A malformed WebSocket handshake (no Sec-WebSocket-Key)"),
                    "401": problem_response(reason(401)), "404": problem_response("Unknown device"),
                    "422": problem_response("Bad rate_hz (or a query parameter given twice)"),
                    "426": problem_response(reason(426))}}}), &["id"]),
            "/patients": {
                "get": op("Patients", None, 200, json!({"type": "array", "items": r("Patient")}), &authed),
                "post": op("Create a patient", Some(r("NewPatient")), 201, r("Patient"), &[400, 401, 403, 422]),
            },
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
                               "401": problem_response(reason(401)), "404": problem_response("Unknown session, or no such exercise in it"),
                               "410": problem_response("The samples were removed under the retention policy (the exercise and its metrics remain)")}}}), &["id", "eid"]),
            "/simulations": {"post": op("Run an exercise headless against a simulated device, faster than real time (same control code as a session)",
                Some(simulation_request()),
                200, json!({"type": "object", "required": ["id", "metrics", "samples", "sim_time_s", "wall_time_s"], "properties": {
                    "id": {"type": "string"}, "metrics": {"type": "object"}, "samples": {"type": "integer"}, "sim_time_s": {"type": "number"},
                    "wall_time_s": {"type": "number"}, "speedup": {"type": "number"}, "outcome": {"type": ["string", "null"]}, "events": {"type": "array"}}}),
                &[400, 401, 422, 503])},
            "/simulations/{id}": with_params(json!({"get": op("A stored simulation's request and outcome", None, 200, json!({"type": "object"}), &[401, 404])}), &["id"]),
            "/simulations/{id}/telemetry.csv": with_params(json!({"get": {
                "summary": "Every simulated control-loop sample (same columns as a session's telemetry)",
                "responses": {"200": {"description": "CSV", "content": {"text/csv": {"schema": {"type": "string"}}}},
                               "401": problem_response(reason(401)), "404": problem_response("Unknown simulation")}}}), &["id"]),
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
    doc["paths"]["/devices/{id}/exercises"]["get"]["parameters"] = json!([{
        "name": "patient_id", "in": "query", "required": false, "schema": {"type": "string"},
        "description": "narrow each joint exercise's center_rad (and amplitude_rad maximum) to this patient's prescription, converted to the device's DoF; the parameter then also carries `prescribed: {min_rad, max_rad}` (anatomical). 422 on patient_id if there is no such patient."}]);
    if let Some(r422) = doc["paths"]["/devices/{id}/exercises"]["get"]["responses"].as_object_mut()
    {
        r422.extend(
            problem_responses(&[422])
                .as_object()
                .cloned()
                .unwrap_or_default(),
        );
    }
    if let Some(paths) = doc["paths"].as_object_mut() {
        paths.extend(
            kinematics_paths()
                .into_iter()
                .chain(characterization_paths())
                .chain(report_paths())
                .chain(patient_paths())
                .chain(admin_paths())
                .map(|(k, v)| (k.to_owned(), v)),
        );
    }
    if let Some(schemas) = doc["components"]["schemas"].as_object_mut() {
        schemas.extend(
            characterization_schemas()
                .into_iter()
                .chain(report_schemas())
                .chain(patient_schemas())
                .chain(admin_schemas())
                .map(|(k, v)| (k.to_owned(), v)),
        );
    }
    request_bodies_read_null_as_absent(&mut doc);
    every_operation_may_refuse_a_long_target(&mut doc);
    // A start and a simulation that succeed (on either device model): few arbitrary parameter
    // sets pass every rule of an exercise plan.
    let elbow = json!({"type": "elbow_flexion_extension", "mode": "passive",
        "params": {"center_rad": 1.9, "amplitude_rad": 0.3, "frequency_hz": 0.25, "repetitions": 2}});
    doc["paths"]["/sessions/{id}/exercises"]["post"]["requestBody"]["content"]["application/json"]
        ["example"] = elbow.clone();
    doc["paths"]["/simulations"]["post"]["requestBody"]["content"]["application/json"]["example"] =
        json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"}, "exercise": elbow});
    doc
}

/// The component schemas of request bodies, as the handlers read them: an optional field given
/// as null is absent ([`optional_nullable`]); `params` of a new exercise is required when
/// every type has required parameters; `Rrp3Pose.geometry` overrides the 3RRP defaults.
fn request_bodies_read_null_as_absent(doc: &mut Value) {
    let Some(schemas) = doc["components"]["schemas"].as_object_mut() else {
        return;
    };
    let every_type_needs_params = ExerciseType::ALL.into_iter().all(|ty| {
        schemas
            .get(&params_schema_name(ty))
            .and_then(|s| s["required"].as_array())
            .is_some_and(|r| !r.is_empty())
    });
    if every_type_needs_params
        && let Some(required) = schemas
            .get_mut("NewExercise")
            .and_then(|s| s["required"].as_array_mut())
    {
        required.push(json!("params"));
    }
    if let Some(pose) = schemas.get_mut("Rrp3Pose") {
        pose["properties"]["geometry"] =
            geometry_schema(exoarm_control::kinematics::rrp3::Rrp3Geometry::default());
    }
    let names: Vec<String> = ["Rrp3Pose", "NewPatient", "UserPatch", "NewExercise"]
        .into_iter()
        .map(str::to_owned)
        .chain(ExerciseType::ALL.into_iter().map(params_schema_name))
        .collect();
    for name in names {
        if let Some(schema) = schemas.get_mut(&name) {
            *schema = optional_nullable(schema.take());
        }
    }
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
            "protective_stop": {"oneOf": [{"type": "null"}, {"type": "object", "required": ["kind", "stop_category", "held", "resumable", "actions"], "properties": {
                "kind": s, "stop_category": {"const": 2, "description": "IEC 60204-1 stop category: 2, decelerated and held with power on"},
                "held": {"type": "boolean", "description": "the arm has come to rest and is held (false while it is being caught)"},
                "resumable": {"type": "boolean", "description": "a deadman stop: the exercise is kept and its therapist may resume it"},
                "actions": {"type": "array", "items": {"enum": ["resume", "lower_to_rest", "release"]}}}}],
                "description": "the protective stop in progress, or null"},
            "power_off_braking": {"type": "array", "description": "what holds each motor's axis while its drive is off (e-stop, faults, release)", "items": {"type": "object",
                "required": ["dof", "dynamic_braking", "dynamic_braking_nm_s_per_rad", "holding_brake", "holding_brake_nm", "brake_engage_s"], "properties": {
                "dof": s, "dynamic_braking": {"type": "boolean"}, "dynamic_braking_nm_s_per_rad": num, "holding_brake": {"type": "boolean"}, "holding_brake_nm": num, "brake_engage_s": num}}},
            "force_channels": {"type": "array", "items": {"type": "object", "required": ["name", "unit", "resolution", "full_scale"], "properties": {"name": s, "unit": s,
                "resolution": {"type": "number", "exclusiveMinimum": 0, "description": "a reading's step, in `unit`"},
                "full_scale": {"type": "number", "exclusiveMinimum": 0, "description": "magnitude at which the channel saturates, in `unit`"}}}}}},
        "LoopReport": {"type": "object", "required": ["rate_hz", "ticks", "overruns", "tick_compute_us", "period_error_us"], "properties": {
            "rate_hz": {"type": "integer"}, "ticks": {"type": "integer"}, "overruns": {"type": "integer"}, "dropped_messages": {"type": "integer"},
            "tick_compute_us": {"$ref": "#/components/schemas/Percentiles"}, "period_error_us": {"$ref": "#/components/schemas/Percentiles"},
            "epoch_unix_ns": {"type": "integer", "minimum": 0, "description": "wall-clock time of the loop's epoch, ns since the Unix epoch: a sample's wall time is epoch_unix_ns + t_s·10⁹"}}},
        "Percentiles": {"type": "object", "required": ["p50", "p99", "max"], "properties": {"p50": num, "p99": num, "max": num}},
        "NewPatient": {"type": "object", "required": ["display_name", "affected_side"], "properties": {
            "display_name": {"type": "string", "minLength": 1, "maxLength": 100, "allOf": [{"pattern": VISIBLE}, {"pattern": NO_CONTROLS}],
                "description": "leading and trailing white space is dropped; what is left must not be empty"}, "affected_side": {"enum": ["left", "right"]},
            "birth_year": {"type": "integer", "minimum": 1900, "maximum": 2026}, "sex": {"enum": ["female", "male", "other"]},
            "height_m": {"type": "number", "minimum": 1.0, "maximum": 2.3}, "mass_kg": {"type": "number", "minimum": 25, "maximum": 250},
            "upper_arm_length_m": {"type": "number", "minimum": 0.155, "maximum": 0.465}, "forearm_length_m": {"type": "number", "minimum": 0.2, "maximum": 0.31},
            "notes": {"type": "string", "maxLength": 2000}}},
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
                        "field": {"enum": ["type", "mode", "params.center_rad"], "description": "the request field a start with this combination is refused on (422); params.center_rad only with ?patient_id=, when the patient's prescription leaves no centre this device allows"},
                        "reason": s}}]}}}}}}},
    })
}
