use axum::extract::{Path, State};
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::runtime::{Command, CommandError, DeviceState, ProtectiveStopStatus};
use serde_json::{Value, json};

use super::exercise_catalog::{exercises_json, narrow_to_prescription};
use super::kinematics::kin_error;
use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject, QueryParams};
use crate::realtime::DeviceHandle;
use crate::realtime::device::SendError;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/devices", get(list))
        .route("/devices/{id}", get(get_one))
        .route("/devices/{id}/estop", post(estop))
        .route("/devices/{id}/reset", post(reset))
        .route("/devices/{id}/lower_to_rest", post(lower_to_rest))
        .route("/devices/{id}/release", post(release))
        .route("/devices/{id}/loop", get(loop_stats))
        .route("/devices/{id}/exercises", get(exercises))
        .route("/devices/{id}/kinematics/inverse", post(kinematics_inverse))
        .route("/devices/{id}/kinematics/forward", post(kinematics_forward))
}

pub fn summary(d: &DeviceHandle) -> Value {
    let dofs: Vec<Value> = d
        .description
        .dofs
        .iter()
        .map(|s| json!({"name": s.name, "kind": s.kind.as_str(), "unit": s.unit, "min": s.min, "max": s.max}))
        .collect();
    let current = d.current.lock().unwrap().clone();
    let stop = *d.protective_stop.lock().unwrap();
    json!({
        "id": d.id,
        "model": d.description.model.as_str(),
        "state": d.state().as_str(),
        "dofs": dofs,
        "session_id": d.session.lock().unwrap().clone(),
        "exercise_id": current.map(|c| c.exercise_id),
        "protective_stop": protective_stop_json(stop.as_ref()),
    })
}

/// A protective stop in progress (IEC 60204-1 category 2: the limb decelerated, then held
/// with power on) and what the therapist may do about it; `null` without one.
pub fn protective_stop_json(stop: Option<&ProtectiveStopStatus>) -> Value {
    let Some(stop) = stop else {
        return Value::Null;
    };
    let mut actions = Vec::new();
    if stop.held {
        if stop.resumable {
            actions.push("resume");
        }
        actions.push("lower_to_rest");
    }
    actions.push("release");
    json!({
        "kind": stop.kind.as_str(),
        "stop_category": stop.category.number(),
        "held": stop.held,
        "resumable": stop.resumable,
        "actions": actions,
    })
}

/// What holds each motor's axis while its drive is off (E-STOP, category-0 faults, release).
fn power_off_json(d: &DeviceHandle) -> Value {
    let axes: Vec<Value> = d
        .description
        .limits
        .actuators
        .iter()
        .map(|a| {
            json!({
                "dof": a.dof,
                "dynamic_braking": a.power_off.dynamic_braking_nm_s_per_rad > 0.0,
                "dynamic_braking_nm_s_per_rad": a.power_off.dynamic_braking_nm_s_per_rad,
                "holding_brake": a.power_off.has_holding_brake(),
                "holding_brake_nm": a.power_off.holding_brake_nm,
                "brake_engage_s": a.power_off.brake_engage_s,
            })
        })
        .collect();
    Value::Array(axes)
}

fn detail(d: &DeviceHandle) -> Value {
    let mut v = summary(d);
    let forces: Vec<Value> = d
        .description
        .force_channels
        .iter()
        .map(|f| json!({"name": f.name, "unit": f.unit, "resolution": f.resolution, "full_scale": f.full_scale}))
        .collect();
    v["force_channels"] = Value::Array(forces);
    v["geometry"] = serde_json::to_value(d.description.geometry).unwrap_or_default();
    v["limits"] = serde_json::to_value(d.description.limits).unwrap_or_default();
    v["power_off_braking"] = power_off_json(d);
    v
}

pub fn device<'a>(state: &'a AppState, id: &str) -> ApiResult<&'a std::sync::Arc<DeviceHandle>> {
    state
        .devices
        .get(id)
        .ok_or_else(|| ApiError::not_found("device", id))
}

/// Maps a loop's answer to the contract's status codes.
pub fn command_error(e: SendError) -> ApiError {
    match e {
        SendError::Refused(CommandError::NotSafe { reason }) => {
            ApiError::Conflict(format!("not safe: {reason}"))
        }
        SendError::Refused(e) => ApiError::Conflict(e.to_string()),
        SendError::Timeout | SendError::QueueFull => ApiError::Unavailable(e.to_string()),
    }
}

/// Sends `command`, then waits (briefly) until the published state is `state`, so the
/// response shows the state the command led to.
async fn command_and_await(
    d: &DeviceHandle,
    command: Command,
    state: DeviceState,
) -> ApiResult<Json<Value>> {
    d.send(command).await.map_err(command_error)?;
    let mut state_rx = d.watch_state();
    let _ = tokio::time::timeout(
        std::time::Duration::from_millis(500),
        state_rx.wait_for(|s| *s == state),
    )
    .await;
    Ok(Json(summary(d)))
}

async fn list(_user: CurrentUser, State(state): State<AppState>) -> Json<Vec<Value>> {
    Json(state.devices.all().iter().map(|d| summary(d)).collect())
}

async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    Ok(Json(detail(device(&state, &id)?)))
}

/// The e-stop is never refused to an operator: it latches whatever the state.
async fn estop(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("trigger an e-stop")?;
    let d = device(&state, &id)?;
    tracing::warn!(device = %d.id, user = %user.username, "e-stop requested");
    command_and_await(d, Command::Estop, DeviceState::Estop).await
}

async fn reset(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("reset a device")?;
    let d = device(&state, &id)?;
    command_and_await(d, Command::Reset, DeviceState::Idle).await
}

/// After a protective stop, with the limb held: move it slowly (≤ 10°/s, ≤ 10 mm/s) to the
/// rest pose, then idle there. 409 without a held protective stop.
async fn lower_to_rest(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("lower the arm to rest")?;
    let d = device(&state, &id)?;
    d.send(Command::LowerToRest).await.map_err(command_error)?;
    Ok(Json(summary(d)))
}

/// After a protective stop: drives off, the brakes hold the arm (a reset is needed after).
async fn release(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("release the arm")?;
    let d = device(&state, &id)?;
    command_and_await(d, Command::Release, DeviceState::Fault).await
}

async fn loop_stats(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let d = device(&state, &id)?;
    Ok(Json(
        serde_json::to_value(d.stats.report()).map_err(|e| ApiError::Internal(e.into()))?,
    ))
}

/// Every exercise type × mode this device's model runs, with each parameter's unit, range
/// and default (the dashboard builds its forms from it), or why it is not available.
///
/// `?patient_id=` narrows the joint exercises' `center_rad` and `amplitude_rad` ranges to that
/// patient's prescription (422 on `patient_id` if there is no such patient).
async fn exercises(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: QueryParams,
) -> ApiResult<Json<Value>> {
    let d = device(&state, &id)?;
    let mut v = exercises_json(&d.description);
    if let Some(patient_id) = query.get("patient_id") {
        let patient = crate::db::patients::by_id(&state.pool, patient_id)
            .await?
            .ok_or_else(|| {
                ApiError::field("patient_id", format!("no patient with id `{patient_id}`"))
            })?;
        let limits = patient.prescription_limits()?;
        narrow_to_prescription(&mut v, &d.description, limits.prescription());
        v["patient_id"] = json!(patient_id);
    }
    v["device_id"] = json!(d.id);
    Ok(Json(v))
}

/// `{"name": value}` over `names` → a vector starting from `defaults`; unknown names and
/// non-numbers are problems on `key.name`.
fn named_values(
    f: &mut Fields<'_>,
    key: &str,
    names: &[&str],
    defaults: &[f64],
    required: bool,
) -> Option<Vec<f64>> {
    let mut out = defaults.to_vec();
    let Some(map) = f.optional_object(key) else {
        if required {
            f.problem(key, "is required");
            return None;
        }
        return Some(out);
    };
    let mut ok = true;
    for (name, value) in map {
        let field = format!("{key}.{name}");
        match (
            names.iter().position(|n| n == name),
            value.as_f64().filter(|v| v.is_finite()),
        ) {
            (Some(i), Some(v)) => out[i] = v,
            (None, _) => {
                f.problem(&field, format!("unknown name; one of {}", names.join(", ")));
                ok = false;
            }
            (Some(_), None) => {
                f.problem(&field, "must be a finite number");
                ok = false;
            }
        }
    }
    ok.then_some(out)
}

fn names_to_json(names: &[&str], values: &[f64]) -> Value {
    Value::Object(
        names
            .iter()
            .zip(values)
            .map(|(n, v)| ((*n).to_owned(), json!(v)))
            .collect(),
    )
}

/// Actuator positions for a DoF pose of this device (DoFs not given keep their home value);
/// 422 outside the workspace, unreachable or near a singularity.
async fn kinematics_inverse(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Value>> {
    let d = &device(&state, &id)?.description;
    let names: Vec<&str> = d.dofs.iter().map(|s| s.name).collect();
    let mut f = Fields::new(&body);
    let dofs = named_values(&mut f, "dofs", &names, d.home, true);
    let dofs = f.finish(dofs)?;
    for (spec, v) in d.dofs.iter().zip(&dofs) {
        if !(spec.min..=spec.max).contains(v) {
            return Err(ApiError::field(
                format!("dofs.{}", spec.name),
                format!("must be within {} .. {} {}", spec.min, spec.max, spec.unit),
            ));
        }
    }
    let actuators = d.dofs_to_actuators(&dofs).map_err(kin_error)?;
    let n = d.actuator_names().len();
    Ok(Json(
        json!({"actuators": names_to_json(d.actuator_names(), &actuators[..n])}),
    ))
}

/// The DoF pose for actuator positions (`seed`: a DoF pose near the answer, default home).
async fn kinematics_forward(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Value>> {
    let d = &device(&state, &id)?.description;
    let names: Vec<&str> = d.dofs.iter().map(|s| s.name).collect();
    let mut f = Fields::new(&body);
    let home_actuators = d.dofs_to_actuators(d.home).map_err(kin_error)?;
    let n = d.actuator_names().len();
    let actuators = named_values(
        &mut f,
        "actuators",
        d.actuator_names(),
        &home_actuators[..n],
        true,
    );
    let seed = named_values(&mut f, "seed", &names, d.home, false);
    let (actuators, seed) = f.finish(actuators.zip(seed))?;
    let dofs = d.actuators_to_dofs(&actuators, &seed).map_err(kin_error)?;
    Ok(Json(
        json!({"dofs": names_to_json(&names, &dofs[..names.len()])}),
    ))
}
