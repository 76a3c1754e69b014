use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};
use exoarm_control::exercise::check_prescription;
use exoarm_control::runtime::{Command, SafetyKind};

use crate::auth::CurrentUser;
use crate::db::{
    self,
    patients::{PatientRow, SessionSummaryRow},
};
use crate::domain::{NewPatient, PatientPatch};
use crate::error::{ApiError, ApiResult};
use crate::json::JsonObject;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list).post(create))
        .route("/patients/{id}", get(get_one).patch(update))
        .route("/patients/{id}/sessions", get(sessions))
}

async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<PatientRow>)> {
    user.require_operator("create patients")?;
    let patient = NewPatient::parse(&body)?;
    let row = db::patients::insert(&state.pool, &patient, &user.id).await?;
    Ok((StatusCode::CREATED, Json(row)))
}

async fn list(
    _user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<Vec<PatientRow>>> {
    Ok(Json(db::patients::list(&state.pool).await?))
}

async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<PatientRow>> {
    db::patients::by_id(&state.pool, &id)
        .await?
        .map(Json)
        .ok_or_else(|| ApiError::not_found("patient", id))
}

/// `PATCH /patients/{id}`: a partial update with the create's field rules; nothing changes
/// unless every field is valid.
async fn update(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<PatientRow>> {
    user.require_operator("edit patients")?;
    if db::patients::by_id(&state.pool, &id).await?.is_none() {
        return Err(ApiError::not_found("patient", id));
    }
    let patch = PatientPatch::parse(&body)?;
    let row = db::patients::update(&state.pool, &id, &patch)
        .await?
        .ok_or_else(|| ApiError::not_found("patient", &id))?;
    tracing::info!(patient = %id, by = %user.id, "patient updated");
    stop_exercises_outside(&state, &row).await?;
    Ok(Json(row))
}

/// A prescription changed during an exercise applies at once: a running exercise of the
/// patient that now leaves the prescribed range ends in a protective stop (held, with an
/// event the operator sees).
async fn stop_exercises_outside(state: &AppState, patient: &PatientRow) -> ApiResult<()> {
    let limits = patient.prescription_limits()?;
    for device in state.devices.all() {
        let Some(current) = device.current.lock().unwrap().clone() else {
            continue;
        };
        let Some(session) = db::sessions::by_id(&state.pool, &current.session_id).await? else {
            continue;
        };
        if session.patient_id == patient.id
            && check_prescription(&current.plan, limits.prescription()).is_err()
        {
            tracing::warn!(device = %device.id, patient = %patient.id, "prescription narrowed during an exercise: stopping it");
            device.fire(Command::HostFault {
                kind: SafetyKind::PositionLimit,
                detail: "the patient's prescription was narrowed during the exercise and its movement now leaves the prescribed range; the arm is held",
            });
        }
    }
    Ok(())
}

/// `GET /patients/{id}/sessions`: the patient's sessions, newest first, with exercise counts,
/// types and minutes.
async fn sessions(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<Vec<SessionSummaryRow>>> {
    if db::patients::by_id(&state.pool, &id).await?.is_none() {
        return Err(ApiError::not_found("patient", id));
    }
    Ok(Json(db::patients::session_history(&state.pool, &id).await?))
}
