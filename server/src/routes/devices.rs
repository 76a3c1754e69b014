use axum::extract::{Path, State};
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::runtime::{Command, CommandError};
use serde_json::{Value, json};

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::realtime::DeviceHandle;
use crate::realtime::device::SendError;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/devices", get(list))
        .route("/devices/{id}", get(get_one))
        .route("/devices/{id}/estop", post(estop))
        .route("/devices/{id}/reset", post(reset))
        .route("/devices/{id}/loop", get(loop_stats))
}

pub fn summary(d: &DeviceHandle) -> Value {
    let dofs: Vec<Value> = d
        .description
        .dofs
        .iter()
        .map(|s| json!({"name": s.name, "kind": s.kind.as_str(), "unit": s.unit, "min": s.min, "max": s.max}))
        .collect();
    let current = d.current.lock().unwrap().clone();
    json!({
        "id": d.id,
        "model": d.description.model.as_str(),
        "state": d.state().as_str(),
        "dofs": dofs,
        "session_id": d.session.lock().unwrap().clone(),
        "exercise_id": current.map(|c| c.exercise_id),
    })
}

fn detail(d: &DeviceHandle) -> Value {
    let mut v = summary(d);
    let forces: Vec<Value> = d
        .description
        .force_channels
        .iter()
        .map(|f| json!({"name": f.name, "unit": f.unit}))
        .collect();
    v["force_channels"] = Value::Array(forces);
    v["geometry"] = serde_json::to_value(d.description.geometry).unwrap_or_default();
    v["limits"] = serde_json::to_value(d.description.limits).unwrap_or_default();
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
    d.send(Command::Estop).await.map_err(command_error)?;
    let mut state_rx = d.watch_state();
    let _ = tokio::time::timeout(
        std::time::Duration::from_millis(500),
        state_rx.wait_for(|s| s.as_str() == "estop"),
    )
    .await;
    Ok(Json(summary(d)))
}

async fn reset(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("reset a device")?;
    let d = device(&state, &id)?;
    d.send(Command::Reset).await.map_err(command_error)?;
    let mut state_rx = d.watch_state();
    let _ = tokio::time::timeout(
        std::time::Duration::from_millis(500),
        state_rx.wait_for(|s| s.as_str() == "idle"),
    )
    .await;
    Ok(Json(summary(d)))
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
