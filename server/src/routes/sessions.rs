use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::runtime::Command;
use serde::Serialize;
use serde_json::{Map, Value};
use utoipa::ToSchema;

use crate::auth::CurrentUser;
use crate::db::{self, safety_events::SafetyEventRow, sessions::ExerciseRow, sessions::SessionRow};
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject};
use crate::routes::schema;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/sessions", post(create))
        .route("/sessions/{id}", get(get_one))
        .route("/sessions/{id}/close", post(close))
}

// The fields of the response types are in alphabetical order: the order in which they have
// always been sent.

/// An exercise of a session.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = Exercise)]
pub struct ExerciseView {
    /// The device's state after an exercise control (pause, resume, stop) only.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = String)]
    pub device_state: Option<&'static str>,
    #[schema(required = true)]
    pub ended_at: Option<String>,
    pub id: String,
    /// The exercise's metrics once it has ended (`{}` until then).
    #[schema(value_type = Object)]
    pub metrics: Value,
    #[schema(schema_with = schema::mode)]
    pub mode: String,
    /// The parameters it was started with, defaults filled in.
    #[schema(value_type = Object)]
    pub params: Value,
    /// Its number in the session, from 1.
    pub seq: i64,
    pub session_id: String,
    pub started_at: String,
    #[schema(schema_with = schema::exercise_state)]
    pub state: String,
    #[serde(rename = "type")]
    #[schema(schema_with = schema::exercise_type)]
    pub kind: String,
}

impl From<&ExerciseRow> for ExerciseView {
    fn from(e: &ExerciseRow) -> Self {
        let parse = |s: &str| serde_json::from_str::<Value>(s).unwrap_or(Value::Null);
        Self {
            device_state: None,
            ended_at: e.ended_at.clone(),
            id: e.id.clone(),
            metrics: e
                .metrics
                .as_deref()
                .map_or_else(|| Value::Object(Map::new()), parse),
            mode: e.mode.clone(),
            params: parse(&e.params),
            seq: e.seq,
            session_id: e.session_id.clone(),
            started_at: e.started_at.clone(),
            state: e.state.clone(),
            kind: e.kind.clone(),
        }
    }
}

/// A therapy session of a patient on a device.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = Session)]
pub struct SessionView {
    pub created_by: String,
    pub device_id: String,
    pub device_model: String,
    #[schema(required = true)]
    pub ended_at: Option<String>,
    /// Its exercises, in order (when opened and with `GET /sessions/{id}`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub exercises: Option<Vec<ExerciseView>>,
    pub id: String,
    pub patient_id: String,
    /// Its safety events (with `GET /sessions/{id}`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety_events: Option<Vec<SafetyEventRow>>,
    pub started_at: String,
    #[schema(schema_with = schema::session_state)]
    pub state: String,
}

impl From<SessionRow> for SessionView {
    fn from(s: SessionRow) -> Self {
        Self {
            created_by: s.created_by,
            device_id: s.device_id,
            device_model: s.device_model,
            ended_at: s.ended_at,
            exercises: None,
            id: s.id,
            patient_id: s.patient_id,
            safety_events: None,
            started_at: s.started_at,
            state: s.state,
        }
    }
}

/// A new session.
#[derive(Debug, ToSchema)]
#[allow(dead_code)] // the schema of what `create` reads with `Fields`
pub struct NewSession {
    pub patient_id: String,
    pub device_id: String,
}

pub async fn load_session(state: &AppState, id: &str) -> ApiResult<SessionRow> {
    db::sessions::by_id(&state.pool, id)
        .await?
        .ok_or_else(|| ApiError::not_found("session", id))
}

/// Open a session of a patient on a device
#[utoipa::path(post, path = "/sessions", request_body = NewSession,
    responses((status = 201, description = "OK", body = SessionView), (status = 401), (status = 403), (status = 409)))]
pub(super) async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<SessionView>)> {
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
            let mut v = SessionView::from(row);
            v.exercises = Some(Vec::new());
            Ok((StatusCode::CREATED, Json(v)))
        }
        Err(e) => {
            *device.session.lock().unwrap() = None;
            Err(e.into())
        }
    }
}

/// A session with its exercises and safety events
#[utoipa::path(get, path = "/sessions/{id}", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = SessionView), (status = 401), (status = 404)))]
pub(super) async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<SessionView>> {
    let session = load_session(&state, &id).await?;
    let exercises = db::sessions::exercises(&state.pool, &id).await?;
    let events = db::safety_events::for_session(&state.pool, &id).await?;
    let mut v = SessionView::from(session);
    v.exercises = Some(exercises.iter().map(ExerciseView::from).collect());
    v.safety_events = Some(events);
    Ok(Json(v))
}

/// Close a session (stops a running exercise)
///
/// A running exercise is stopped first (controlled ramp).
#[utoipa::path(post, path = "/sessions/{id}/close", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = SessionView), (status = 401), (status = 403), (status = 404), (status = 409)))]
pub(super) async fn close(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<SessionView>> {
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
    Ok(Json(SessionView::from(session)))
}
