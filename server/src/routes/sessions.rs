use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::runtime::Command;
use serde_json::{Value, json};

use crate::auth::CurrentUser;
use crate::db::{self, sessions::ExerciseRow, sessions::SessionRow};
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/sessions", post(create))
        .route("/sessions/{id}", get(get_one))
        .route("/sessions/{id}/close", post(close))
}

pub fn exercise_json(e: &ExerciseRow) -> Value {
    let parse = |s: &str| serde_json::from_str::<Value>(s).unwrap_or(Value::Null);
    json!({
        "id": e.id,
        "session_id": e.session_id,
        "seq": e.seq,
        "type": e.kind,
        "mode": e.mode,
        "params": parse(&e.params),
        "state": e.state,
        "started_at": e.started_at,
        "ended_at": e.ended_at,
        "metrics": e.metrics.as_deref().map(parse).unwrap_or_else(|| json!({})),
    })
}

fn session_json(s: &SessionRow) -> Value {
    json!({
        "id": s.id,
        "patient_id": s.patient_id,
        "device_id": s.device_id,
        "device_model": s.device_model,
        "state": s.state,
        "created_by": s.created_by,
        "started_at": s.started_at,
        "ended_at": s.ended_at,
    })
}

pub async fn load_session(state: &AppState, id: &str) -> ApiResult<SessionRow> {
    db::sessions::by_id(&state.pool, id)
        .await?
        .ok_or_else(|| ApiError::not_found("session", id))
}

async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<Value>)> {
    user.require_operator("start sessions")?;
    let mut f = Fields::new(&body);
    let patient_id = f.required_str("patient_id");
    let device_id = f.required_str("device_id");
    if let Some(p) = patient_id
        && db::patients::by_id(&state.pool, p).await?.is_none()
    {
        f.problem("patient_id", format!("no patient with id `{p}`"));
    }
    let device = device_id.and_then(|d| {
        let found = state.devices.get(d).cloned();
        if found.is_none() {
            f.problem("device_id", format!("no device with id `{d}`"));
        }
        found
    });
    let (patient_id, device) = f.finish(patient_id.zip(device))?;

    // Reserve the device before the first await so two requests cannot both get it.
    {
        let mut in_use = device.session.lock().unwrap();
        if let Some(other) = in_use.as_ref() {
            return Err(ApiError::Conflict(format!(
                "device `{}` is in use by session `{other}`",
                device.id
            )));
        }
        *in_use = Some(String::from("(opening)"));
    }
    let model = device.description.model.as_str();
    match db::sessions::insert(&state.pool, patient_id, &device.id, model, &user.id).await {
        Ok(row) => {
            *device.session.lock().unwrap() = Some(row.id.clone());
            let mut v = session_json(&row);
            v["exercises"] = json!([]);
            Ok((StatusCode::CREATED, Json(v)))
        }
        Err(e) => {
            *device.session.lock().unwrap() = None;
            Err(e.into())
        }
    }
}

async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    let session = load_session(&state, &id).await?;
    let exercises = db::sessions::exercises(&state.pool, &id).await?;
    let events = db::safety_events::for_session(&state.pool, &id).await?;
    let mut v = session_json(&session);
    v["exercises"] = exercises.iter().map(exercise_json).collect();
    v["safety_events"] = serde_json::to_value(events).unwrap_or_default();
    Ok(Json(v))
}

/// Closes the session; a running exercise is stopped first (controlled ramp).
async fn close(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Value>> {
    user.require_operator("close sessions")?;
    let session = load_session(&state, &id).await?;
    if session.state != "open" {
        return Err(ApiError::Conflict(format!(
            "session `{id}` is already {}",
            session.state
        )));
    }
    if let Some(device) = state.devices.get(&session.device_id) {
        let running = device
            .current
            .lock()
            .unwrap()
            .as_ref()
            .is_some_and(|c| c.session_id == id);
        if running {
            // Refused only when the exercise has already ended: then nothing moves.
            let _ = device.send(Command::Stop).await;
        }
        let mut in_use = device.session.lock().unwrap();
        if in_use.as_deref() == Some(id.as_str()) {
            *in_use = None;
        }
    }
    db::sessions::close(&state.pool, &id).await?;
    let session = load_session(&state, &id).await?;
    Ok(Json(session_json(&session)))
}
