//! Server settings an admin changes at run time: the retention policy and the safety
//! settings (issue 21).

use axum::extract::State;
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::Serialize;
use utoipa::ToSchema;

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::json::JsonObject;
use crate::retention::{self, Pruned, RetentionPatch, RetentionPolicy};
use crate::safety_settings::{self, SafetyPatch, SafetySettings};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/settings/retention", get(show).patch(change))
        .route("/settings/retention/apply", post(apply_now))
        .route("/settings/safety", get(show_safety).patch(change_safety))
}

/// The retention policy: days the audit log keeps authenticated users' entries (default 2190) and anonymous ones (default 90), days full-rate telemetry is kept after its exercise ends (null: for ever, the default; exercises, metrics and safety events are never removed), days headless simulations are kept (default 90). Applied at start and hourly. Admins only.
#[utoipa::path(get, path = "/settings/retention",
    responses((status = 200, description = "OK", body = RetentionPolicy), (status = 401), (status = 403)))]
pub(super) async fn show(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<RetentionPolicy>> {
    user.require_admin("read the retention policy")?;
    Ok(Json(retention::current(&state.pool).await?))
}

/// Change any subset of the retention policy (audit_days 365-36500, anonymous_audit_days 1-365, telemetry_days null or 30-36500, simulation_days 1-36500); 422 names each bad field and changes nothing. Admins only.
///
/// The new policy applies from the next hourly run (or `POST …/apply`).
#[utoipa::path(patch, path = "/settings/retention", request_body = RetentionPatch,
    responses((status = 200, description = "OK", body = RetentionPolicy), (status = 401), (status = 403)))]
pub(super) async fn change(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(patch): JsonObject,
) -> ApiResult<Json<RetentionPolicy>> {
    user.require_admin("change the retention policy")?;
    let next = retention::current(&state.pool).await?.patched(&patch)?;
    retention::store(&state.pool, &next, &user.id).await?;
    Ok(Json(next))
}

/// The policy applied, and what it removed.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = RetentionApplied)]
pub struct Applied {
    policy: RetentionPolicy,
    removed: Pruned,
}

/// Apply the retention policy now; what it removed. Admins only.
#[utoipa::path(post, path = "/settings/retention/apply",
    responses((status = 200, description = "OK", body = Applied), (status = 401), (status = 403)))]
pub(super) async fn apply_now(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<Applied>> {
    user.require_admin("apply the retention policy")?;
    let (policy, removed) = retention::apply_current(&state.pool)
        .await
        .map_err(ApiError::from)?;
    Ok(Json(Applied { policy, removed }))
}

/// Safety settings: require_live_connection (default false) — when true an exercise starts only for a therapist whose login's telemetry WebSocket sent a heartbeat within the deadman's timeout (else 409), so the deadman is armed from the first tick. Admins only.
#[utoipa::path(get, path = "/settings/safety",
    responses((status = 200, description = "OK", body = SafetySettings), (status = 401), (status = 403)))]
pub(super) async fn show_safety(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<SafetySettings>> {
    user.require_admin("read the safety settings")?;
    Ok(Json(safety_settings::current(&state.pool).await?))
}

/// Change the safety settings; 422 names each bad field and changes nothing. Admins only.
#[utoipa::path(patch, path = "/settings/safety", request_body = SafetyPatch,
    responses((status = 200, description = "OK", body = SafetySettings), (status = 401), (status = 403)))]
pub(super) async fn change_safety(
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
