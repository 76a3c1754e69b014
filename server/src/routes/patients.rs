use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::get;
use axum::{Json, Router};

use crate::auth::CurrentUser;
use crate::db::{self, patients::PatientRow};
use crate::domain::NewPatient;
use crate::error::{ApiError, ApiResult};
use crate::json::JsonObject;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients", get(list).post(create))
        .route("/patients/{id}", get(get_one))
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
