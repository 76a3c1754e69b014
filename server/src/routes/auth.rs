use std::time::Instant;

use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

use crate::audit::{self, ClientAddr};
use crate::auth::{CurrentUser, password, session};
use crate::db::{self, audit::NewEntry};
use crate::domain::Role;
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/auth/login", post(login))
        .route("/auth/logout", post(logout))
        .route("/auth/me", get(me))
}

/// A login.
#[derive(Debug, Deserialize, ToSchema)]
#[allow(dead_code)] // the schema of what `login` reads with `Fields`
pub struct Login {
    pub username: String,
    pub password: String,
}

/// The user logged in (the fields in alphabetical order, as they have always been sent).
#[derive(Debug, Serialize, ToSchema)]
pub struct LoggedIn {
    pub user: LoggedInUser,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct LoggedInUser {
    pub id: String,
    #[schema(value_type = Role)]
    pub role: &'static str,
    pub username: String,
}

/// An audit entry of a login attempt: the name tried, never the password.
fn login_entry(
    action: &'static str,
    username: &str,
    status: StatusCode,
    client: Option<std::net::IpAddr>,
) -> NewEntry {
    NewEntry {
        username: Some(username.chars().take(64).collect()),
        action,
        method: "POST".into(),
        target: "/api/v1/auth/login".into(),
        status: status.as_u16(),
        client: client.map(|c| c.to_string()),
        ..NewEntry::default()
    }
}

/// Log in; sets the session cookie
#[utoipa::path(post, path = "/auth/login", security(()), request_body = Login,
    responses(
        (status = 200, description = "OK", body = LoggedIn),
        (status = 401, description = "Wrong username or password (or the account is disabled)"),
        (status = 422, description = "Missing field, or not a string"),
        (status = 429, description = "Too many failed logins for this account from this address (5 in 15 min) or from this address (20); Retry-After gives the seconds to wait"),
        (status = 503, description = "Too many logins at once (the password checks' queue is full), or the database cannot be written; try again"),
    ))]
pub(super) async fn login(
    State(state): State<AppState>,
    ClientAddr(client): ClientAddr,
    JsonObject(body): JsonObject,
) -> ApiResult<Response> {
    let mut f = Fields::new(&body);
    let username = f.required_str("username");
    let pw = f.required_str("password");
    let (username, pw) = f.finish(username.zip(pw))?;

    // Counted, or refused, before the password is looked at: a locked-out guesser learns
    // nothing, and simultaneous guesses count one by one.
    let attempt = match state
        .login_throttle
        .attempt(username, client, Instant::now())
    {
        Ok(attempt) => attempt,
        Err(refusal) => {
            let e = ApiError::TooManyRequests {
                retry_after_s: refusal.retry_after_s(),
            };
            let mut entry = login_entry("auth.login_throttled", username, e.status(), client);
            entry.detail = Some(format!("{refusal:?}"));
            audit::write(&state, entry).await;
            return Err(e);
        }
    };
    let user = db::users::by_username(&state.pool, username).await?;
    let stored = user
        .as_ref()
        .map_or(password::dummy_hash(), |u| u.password_hash.as_str())
        .to_owned();
    let candidate = pw.to_owned();
    // argon2 takes tens of milliseconds and 19 MiB: on the bounded password pool.
    let ok = state
        .hashing
        .run(move || password::verify(&candidate, &stored))
        .await
        .map_err(|busy| ApiError::Unavailable(busy.to_string()))?;
    let user = match user {
        Some(u) if ok && !u.disabled => u,
        _ => {
            tracing::info!(username, "failed login");
            let e = ApiError::BadCredentials;
            audit::write(
                &state,
                login_entry("auth.login_failed", username, e.status(), client),
            )
            .await;
            return Err(e);
        }
    };
    state.login_throttle.succeeded(username, client, attempt);
    let token = session::create(&state.pool, &user.id).await?;
    let mut entry = login_entry("auth.login", &user.username, StatusCode::OK, client);
    entry.user_id = Some(user.id.clone());
    entry.role = Some(user.role().as_str());
    audit::write(&state, entry).await;
    let body = LoggedIn {
        user: LoggedInUser {
            id: user.id.clone(),
            role: user.role().as_str(),
            username: user.username.clone(),
        },
    };
    Ok((
        [(
            header::SET_COOKIE,
            session::set_cookie(&token, state.secure_cookies),
        )],
        Json(body),
    )
        .into_response())
}

/// Log out: revokes the session of the cookie sent, if any (without one, or with an expired one, there is nothing to revoke: 204 all the same); clears the cookie
#[utoipa::path(post, path = "/auth/logout", security(()),
    responses((status = 204, description = "No content")))]
pub(super) async fn logout(
    State(state): State<AppState>,
    ClientAddr(client): ClientAddr,
    headers: HeaderMap,
) -> ApiResult<Response> {
    if let Some(token) = session::token_from_headers(&headers) {
        let user = session::authenticate(&state.pool, &token).await?;
        session::revoke(&state.pool, &token).await?;
        if let Some(user) = user {
            audit::write(
                &state,
                NewEntry {
                    user_id: Some(user.id),
                    username: Some(user.username),
                    role: Some(user.role.as_str()),
                    action: "auth.logout",
                    method: "POST".into(),
                    target: "/api/v1/auth/logout".into(),
                    status: StatusCode::NO_CONTENT.as_u16(),
                    client: client.map(|c| c.to_string()),
                    detail: None,
                },
            )
            .await;
        }
    }
    Ok((
        StatusCode::NO_CONTENT,
        [(
            header::SET_COOKIE,
            session::clear_cookie(state.secure_cookies),
        )],
    )
        .into_response())
}

/// The current user
#[utoipa::path(get, path = "/auth/me",
    responses((status = 200, description = "OK", body = CurrentUser), (status = 401)))]
pub(super) async fn me(user: CurrentUser) -> Json<CurrentUser> {
    Json(user)
}
