use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde_json::json;

use crate::auth::{CurrentUser, password, session};
use crate::db;
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/auth/login", post(login))
        .route("/auth/logout", post(logout))
        .route("/auth/me", get(me))
}

async fn login(State(state): State<AppState>, JsonObject(body): JsonObject) -> ApiResult<Response> {
    let mut f = Fields::new(&body);
    let username = f.required_str("username");
    let pw = f.required_str("password");
    let (username, pw) = f.finish(username.zip(pw))?;

    let user = db::users::by_username(&state.pool, username).await?;
    let stored = user
        .as_ref()
        .map_or(password::dummy_hash(), |u| u.password_hash.as_str())
        .to_owned();
    let candidate = pw.to_owned();
    // argon2 takes tens of milliseconds of CPU: keep it off the async workers.
    let ok = tokio::task::spawn_blocking(move || password::verify(&candidate, &stored))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?;
    let user = match user {
        Some(u) if ok && !u.disabled => u,
        _ => {
            tracing::info!(username, "failed login");
            return Err(ApiError::BadCredentials);
        }
    };
    let token = session::create(&state.pool, &user.id).await?;
    let body =
        json!({"user": {"id": user.id, "username": user.username, "role": user.role().as_str()}});
    Ok((
        [(header::SET_COOKIE, session::set_cookie(&token))],
        Json(body),
    )
        .into_response())
}

async fn logout(State(state): State<AppState>, headers: HeaderMap) -> ApiResult<Response> {
    if let Some(token) = session::token_from_headers(&headers) {
        session::revoke(&state.pool, &token).await?;
    }
    Ok((
        StatusCode::NO_CONTENT,
        [(header::SET_COOKIE, session::clear_cookie())],
    )
        .into_response())
}

async fn me(user: CurrentUser) -> Json<CurrentUser> {
    Json(user)
}
