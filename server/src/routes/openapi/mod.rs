//! `GET /api/v1/openapi.json`: the OpenAPI 3.1 description of every endpoint.
//!
//! Generated: utoipa reads each handler's `#[utoipa::path]` and the request and response
//! types of the route modules (their doc comments are the descriptions); the exercise
//! parameter schemas come from the core's `ParamSpec`s ([`super::exercise_catalog`]). This
//! module only adds what every operation shares: the `Problem` body of every refusal, the
//! refusals of every JSON body (400, 413, 415, 422) and of every request target (414), and the
//! session cookie. The API tests check that every routed path appears here.

pub(crate) mod schema;

use axum::routing::get;
use axum::{Json, Router};
use exoarm_control::exercise::ExerciseType;
use serde_json::{Map, Value, json};
use utoipa::OpenApi;

use super::exercise_catalog::{new_exercise_branches, params_schema, params_schema_name};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/openapi.json", get(openapi_json))
}

/// This document.
#[utoipa::path(get, path = "/openapi.json", security(()),
    responses((status = 200, description = "OK", body = Object)))]
async fn openapi_json() -> Json<Value> {
    Json(document())
}

#[derive(OpenApi)]
#[openapi(
    info(
        title = "exoarm",
        description = "Therapy-session server for upper-limb rehabilitation exoskeletons. SI units; the unit is in each field name. Errors are application/problem+json. In a JSON body an optional field given as null is the same as one left out."
    ),
    servers((url = "/api/v1")),
    security(("session" = [])),
    paths(
        openapi_json,
        super::auth::login,
        super::auth::logout,
        super::auth::me,
        super::settings::show,
        super::settings::change,
        super::settings::apply_now,
        super::settings::show_safety,
        super::settings::change_safety,
        super::users::list,
        super::users::create,
        super::users::update,
        super::users::reset_password,
        super::users::audit,
        super::patients::create,
        super::patients::list,
        super::patients::get_one,
        super::patients::update,
        super::patients::sessions,
        super::sessions::create,
        super::sessions::get_one,
        super::sessions::close,
        super::exercises::start,
        super::exercises::pause,
        super::exercises::resume,
        super::exercises::stop,
        super::devices::list,
        super::devices::get_one,
        super::devices::estop,
        super::devices::reset,
        super::devices::lower_to_rest,
        super::devices::release,
        super::devices::loop_stats,
        super::devices::exercises,
        super::devices::kinematics_inverse,
        super::devices::kinematics_forward,
        super::telemetry::telemetry_csv,
        super::telemetry::telemetry_ws,
        super::simulations::create,
        super::simulations::get_one,
        super::simulations::telemetry_csv,
        super::characterization::run_one,
        super::characterization::report,
        super::kinematics::rrp3_inverse,
        super::kinematics::rrp3_forward,
        super::kinematics::rrp3_jacobian,
        super::kinematics::rrp3_workspace,
        super::kinematics::schmidt_forward,
        super::kinematics::wrist_forward,
        super::kinematics::arm_forward,
        super::kinematics::arm_jacobian,
        super::kinematics::arm_inverse,
        super::kinematics::arm_workspace,
        super::kinematics::oc5_inverse,
        super::kinematics::oc5_workspace,
        super::reports::progress,
        super::reports::report,
    ),
    components(schemas(crate::error::Problem))
)]
struct ApiDoc;

/// Why an operation refuses with `code`, where its `#[utoipa::path]` gives no description.
fn reason(code: &str) -> &'static str {
    match code {
        "400" => "Malformed body (missing, not JSON, not an object)",
        "401" => "Not authenticated",
        "403" => "Role not allowed",
        "404" => "Unknown id",
        "409" => "Conflict (device busy, wrong state)",
        "413" => "Body too large (over 256 KiB)",
        "414" => "Request target too long (over 8192 bytes)",
        "415" => "Body not sent as application/json",
        "429" => "Too many failed logins (Retry-After says when to try again)",
        "422" => "Invalid (out of range, unreachable, unsafe)",
        "426" => "Not a WebSocket handshake (the response names Upgrade: websocket)",
        "503" => {
            "Unavailable: the device loop did not answer, the database cannot be written, or the server is busy with requests of this kind"
        }
        _ => "Error",
    }
}

/// The refusals of every operation with a JSON request body ([`crate::json::JsonObject`]).
const BODY_ERRORS: [&str; 4] = ["400", "413", "415", "422"];

pub fn document() -> Value {
    let mut doc = serde_json::to_value(ApiDoc::openapi()).unwrap_or_default();
    let components = doc["components"]
        .as_object_mut()
        .expect("the generated document has components");
    components.insert(
        "securitySchemes".into(),
        json!({"session": {"type": "apiKey", "in": "cookie", "name": "exoarm_session"}}),
    );
    if let Some(schemas) = components.get_mut("schemas").and_then(Value::as_object_mut) {
        schemas.extend(
            ExerciseType::ALL
                .into_iter()
                .map(|ty| (params_schema_name(ty), params_schema(ty))),
        );
        if let Some(new_exercise) = schemas.get_mut("NewExercise") {
            new_exercise["oneOf"] = Value::Array(new_exercise_branches());
        }
    }
    if let Some(paths) = doc["paths"].as_object_mut() {
        for item in paths.values_mut().filter_map(Value::as_object_mut) {
            for (method, op) in item.iter_mut() {
                if method != "parameters" {
                    finish_operation(op);
                }
            }
        }
    }
    doc
}

/// The rules every operation shares: a refusal is problem+json (described by its status where
/// the handler gives no description); a JSON body may be refused 400, 413, 415 or 422; any
/// request target over `error::MAX_URI_BYTES` is refused 414 before routing; `security(())`
/// (public) is `security: []`; a path parameter is required; an optional body (`Option<T>`)
/// is absent or a `T`, not JSON null. utoipa's operation ids (the handlers' names, not unique
/// across modules) and tags are left out.
fn finish_operation(op: &mut Value) {
    let Some(op) = op.as_object_mut() else {
        return;
    };
    op.remove("operationId");
    op.remove("tags");
    if op.get("security") == Some(&json!([{}])) {
        op.insert("security".into(), json!([]));
    }
    for parameter in op
        .get_mut("parameters")
        .and_then(Value::as_array_mut)
        .into_iter()
        .flatten()
    {
        if parameter["in"] == "path" {
            parameter["required"] = json!(true);
        }
    }
    if let Some(body) = op.get_mut("requestBody")
        && body.get("required").is_none()
        && let Some(content) = body.get_mut("content").and_then(Value::as_object_mut)
    {
        for media in content.values_mut() {
            let schema = &mut media["schema"];
            if let Some([some, null]) = schema["oneOf"].as_array().map(Vec::as_slice)
                && null == &json!({"type": "null"})
            {
                *schema = some.clone();
            }
        }
    }
    let has_body = op.contains_key("requestBody");
    let responses = op
        .entry("responses")
        .or_insert_with(|| Value::Object(Map::new()));
    let Some(responses) = responses.as_object_mut() else {
        return;
    };
    let mut refusals: Vec<&str> = vec!["414"];
    if has_body {
        refusals.extend(BODY_ERRORS);
    }
    for code in refusals {
        responses
            .entry(code)
            .or_insert_with(|| json!({"description": ""}));
    }
    for (code, response) in responses.iter_mut() {
        if !(code.starts_with('4') || code.starts_with('5')) {
            continue;
        }
        if response["description"].as_str().is_none_or(str::is_empty) {
            response["description"] = json!(reason(code));
        }
        response["content"] = json!({"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}});
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_operation_may_refuse_a_long_target_and_has_no_operation_id() {
        let doc = document();
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                assert!(op.get("operationId").is_none(), "{method} {path}");
                assert!(op["responses"].get("414").is_some(), "{method} {path}");
            }
        }
    }
}
