use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};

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
    Ok(Json(row))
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
