//! User administration (admins only): list, create, change role, disable, reset password;
//! and the audit log.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, patch, post};
use axum::{Json, Router};
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

use crate::auth::CurrentUser;
use crate::db::{
    self, audit::EntryRow, users::CreateUserError, users::UpdateError, users::UserSummary,
};
use crate::domain::{Password, Role, Username};
use crate::error::{ApiError, ApiResult};
use crate::json::{Fields, JsonObject, QueryParams};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/users", get(list).post(create))
        .route("/users/{id}", patch(update))
        .route("/users/{id}/password", post(reset_password))
        .route("/audit", get(audit))
}

/// A new user account.
#[derive(Debug, Deserialize, ToSchema)]
#[allow(dead_code)] // the schema of what `create` reads with `Fields`
pub struct NewUser {
    /// 3-64 of letters, digits, `.`, `_`, `-`.
    #[schema(min_length = 3, max_length = 64, pattern = "^[A-Za-z0-9._-]+$")]
    pub username: String,
    #[schema(value_type = Role)]
    pub role: String,
    /// 12-128 characters, stored as argon2id.
    #[schema(min_length = 12, max_length = 128)]
    pub password: String,
}

/// A change of a user: role and/or disabled (true ends every login session of the account).
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // the schema of what `update` reads with `Fields`
pub struct UserPatch {
    #[schema(value_type = Option<Role>)]
    pub role: Option<String>,
    pub disabled: Option<bool>,
}

/// A new password.
#[derive(Debug, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // the schema of what `reset_password` reads with `Fields`
pub struct NewPassword {
    #[schema(min_length = 12, max_length = 128)]
    pub password: String,
}

/// A page of the audit log, newest first.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = AuditPage)]
pub struct AuditPage {
    pub entries: Vec<EntryRow>,
    /// The `before_id` of the next page; null on the last one.
    pub next_before_id: Option<i64>,
}

/// The query of `GET /audit`.
#[derive(Debug, Deserialize, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the schema of what `audit` reads from `QueryParams`
pub struct AuditQuery {
    #[param(minimum = 1, maximum = 1000, default = 100)]
    pub limit: Option<i64>,
    /// page: entries older than this id (the previous page's next_before_id)
    #[param(minimum = 1)]
    pub before_id: Option<i64>,
    pub user_id: Option<String>,
    pub action: Option<String>,
}

fn parse_role(f: &mut Fields<'_>, s: &str) -> Option<Role> {
    let role = Role::parse(s);
    if role.is_none() {
        f.problem("role", "must be \"therapist\", \"clinician\" or \"admin\"");
    }
    role
}

fn parse_password(f: &mut Fields<'_>, s: &str) -> Option<Password> {
    Password::parse(s)
        .map_err(|m| f.problem("password", m))
        .ok()
}

/// Every user account (never a password hash). Admins only.
#[utoipa::path(get, path = "/users",
    responses((status = 200, description = "OK", body = Vec<UserSummary>), (status = 401), (status = 403)))]
pub(super) async fn list(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<Vec<UserSummary>>> {
    user.require_admin("manage users")?;
    Ok(Json(db::users::list(&state.pool).await?))
}

/// Create a user: username (3-64 of letters, digits, . _ -), role, password (12-128 characters, stored as argon2id). Admins only.
#[utoipa::path(post, path = "/users", request_body = NewUser,
    responses((status = 201, description = "OK", body = UserSummary), (status = 401), (status = 403), (status = 409)))]
pub(super) async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<UserSummary>)> {
    user.require_admin("manage users")?;
    let mut f = Fields::new(&body);
    let username = f.required_str("username").and_then(|s| {
        Username::parse(s)
            .map_err(|m| f.problem("username", m))
            .ok()
    });
    let role = f.required_str("role").and_then(|s| parse_role(&mut f, s));
    let password = f
        .required_str("password")
        .and_then(|s| parse_password(&mut f, s));
    let (username, (role, password)) = f.finish(username.zip(role.zip(password)))?;
    let hash = crate::auth::password::hash_off_runtime(password).await?;
    let row = match db::users::create(&state.pool, &username, role, &hash).await {
        Ok(row) => row,
        Err(CreateUserError::Exists(name)) => {
            return Err(ApiError::Conflict(format!(
                "a user named `{name}` already exists"
            )));
        }
        Err(CreateUserError::Other(e)) => return Err(ApiError::Internal(e)),
    };
    let summary = db::users::summary(&state.pool, &row.id)
        .await?
        .ok_or_else(|| ApiError::Internal(anyhow::anyhow!("a created user vanished")))?;
    Ok((StatusCode::CREATED, Json(summary)))
}

/// Change a user's role and/or disable (true: every login session of the account ends at once) or enable them. The last enabled admin cannot be disabled or demoted (409). Admins only.
#[utoipa::path(patch, path = "/users/{id}", params(("id" = String, Path)), request_body = UserPatch,
    responses((status = 200, description = "OK", body = UserSummary), (status = 401), (status = 403), (status = 404), (status = 409)))]
pub(super) async fn update(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<UserSummary>> {
    user.require_admin("manage users")?;
    let mut f = Fields::new(&body);
    for key in body.keys() {
        if !matches!(key.as_str(), "role" | "disabled") {
            f.problem(
                key,
                "is not a field of a user that can be changed here (role, disabled)",
            );
        }
    }
    let role = f.optional_str("role").and_then(|s| parse_role(&mut f, s));
    let disabled = f.optional_bool("disabled");
    let (role, disabled) = f.finish(Some((role, disabled)))?;
    match db::users::update(&state.pool, &id, role, disabled).await {
        Ok(user) => {
            if disabled == Some(false) {
                // Re-enabled by an admin: its lock-outs end too.
                state.login_throttle.unlock(&user.username);
            }
            Ok(Json(user))
        }
        Err(UpdateError::NotFound) => Err(ApiError::not_found("user", id)),
        // Never leave the server without an enabled administrator.
        Err(UpdateError::LastAdmin) => Err(ApiError::Conflict(
            "this is the last enabled administrator: create or enable another admin first".into(),
        )),
        Err(UpdateError::Db(e)) => Err(e.into()),
    }
}

/// Set a new password (12-128 characters); every login session of the account ends. Admins only.
#[utoipa::path(post, path = "/users/{id}/password", params(("id" = String, Path)), request_body = NewPassword,
    responses((status = 204, description = "No content"), (status = 401), (status = 403), (status = 404)))]
pub(super) async fn reset_password(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<StatusCode> {
    user.require_admin("manage users")?;
    let mut f = Fields::new(&body);
    for key in body.keys().filter(|k| k.as_str() != "password") {
        f.problem(key, "is not a field of a password reset (password)");
    }
    let password = f
        .required_str("password")
        .and_then(|s| parse_password(&mut f, s));
    let password = f.finish(password)?;
    let hash = crate::auth::password::hash_off_runtime(password).await?;
    let found = db::users::reset_password(&state.pool, &id, &hash).await?;
    if found {
        // A new password from an admin ends the account's lock-outs everywhere.
        if let Some(u) = db::users::summary(&state.pool, &id).await? {
            state.login_throttle.unlock(&u.username);
        }
        Ok(StatusCode::NO_CONTENT)
    } else {
        Err(ApiError::not_found("user", id))
    }
}

/// The audit log, newest first: logins and failures, access denials, reads and writes of patient data, device commands, user administration; with user, time, method, path, status and client address (never a password, token or body). Admins only.
///
/// `limit` (1..=1000, default 100) at a time; page with `before_id` = the last entry's id.
#[utoipa::path(get, path = "/audit", params(AuditQuery),
    responses((status = 200, description = "OK", body = AuditPage), (status = 401), (status = 403), (status = 422)))]
pub(super) async fn audit(
    user: CurrentUser,
    State(state): State<AppState>,
    q: QueryParams,
) -> ApiResult<Json<AuditPage>> {
    user.require_admin("read the audit log")?;
    let mut problems = Vec::new();
    let mut int = |name: &str, v: Option<&str>, lo: i64, hi: i64| -> Option<i64> {
        let s = v?;
        match s.parse::<i64>() {
            Ok(n) if (lo..=hi).contains(&n) => Some(n),
            _ => {
                problems.push(crate::error::FieldProblem::new(
                    name,
                    format!("must be a whole number from {lo} to {hi}"),
                ));
                None
            }
        }
    };
    let limit = int("limit", q.get("limit"), 1, 1000).unwrap_or(100);
    let before_id = int("before_id", q.get("before_id"), 1, i64::MAX);
    if !problems.is_empty() {
        return Err(ApiError::Validation(problems));
    }
    let entries = db::audit::list(
        &state.pool,
        &db::audit::Filter {
            before_id,
            user_id: q.get("user_id").map(str::to_owned),
            action: q.get("action").map(str::to_owned),
            limit,
        },
    )
    .await?;
    let next = (entries.len() as i64 == limit)
        .then(|| entries.last().map(|e| e.id))
        .flatten();
    Ok(Json(AuditPage {
        entries,
        next_before_id: next,
    }))
}
