//! Server settings an admin changes at run time: the retention policy and the safety
//! settings (issue 21).

use axum::extract::State;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::json::JsonObject;
use crate::retention::{self, Pruned, RetentionPolicy};
use crate::safety_settings::{self, SafetySettings};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/settings/retention", get(show).patch(change))
        .route("/settings/retention/apply", post(apply_now))
        .route("/settings/safety", get(show_safety).patch(change_safety))
}

async fn show(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<RetentionPolicy>> {
    user.require_admin("read the retention policy")?;
    Ok(Json(retention::current(&state.pool).await?))
}

/// Any subset of the policy's fields; the new policy applies from the next hourly run (or
/// `POST …/apply`).
async fn change(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(patch): JsonObject,
) -> ApiResult<Json<RetentionPolicy>> {
    user.require_admin("change the retention policy")?;
    let next = retention::current(&state.pool).await?.patched(&patch)?;
    retention::store(&state.pool, &next, &user.id).await?;
    Ok(Json(next))
}

#[derive(Debug, Serialize)]
struct Applied {
    policy: RetentionPolicy,
    removed: Pruned,
}

/// Applies the policy now; what it removed.
async fn apply_now(user: CurrentUser, State(state): State<AppState>) -> ApiResult<Json<Applied>> {
    user.require_admin("apply the retention policy")?;
    let (policy, removed) = retention::apply_current(&state.pool)
        .await
        .map_err(ApiError::from)?;
    Ok(Json(Applied { policy, removed }))
}

async fn show_safety(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<SafetySettings>> {
    user.require_admin("read the safety settings")?;
    Ok(Json(safety_settings::current(&state.pool).await?))
}

async fn change_safety(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(patch): JsonObject,
) -> ApiResult<Json<SafetySettings>> {
    user.require_admin("change the safety settings")?;
    let next = safety_settings::current(&state.pool)
        .await?
        .patched(&patch)?;
    safety_settings::store(&state.pool, &next, &user.id).await?;
    Ok(Json(next))
}
