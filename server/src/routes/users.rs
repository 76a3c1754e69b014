//! User administration (admins only): list, create, change role, disable, reset password;
//! and the audit log.

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::{get, patch, post};
use axum::{Json, Router};
use serde_json::{Value, json};

use crate::auth::CurrentUser;
use crate::db::{self, users::CreateUserError, users::UpdateError, users::UserSummary};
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

async fn list(
    user: CurrentUser,
    State(state): State<AppState>,
) -> ApiResult<Json<Vec<UserSummary>>> {
    user.require_admin("manage users")?;
    Ok(Json(db::users::list(&state.pool).await?))
}

async fn create(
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

async fn update(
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

async fn reset_password(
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

/// The newest entries first, `limit` (1..=1000, default 100) at a time; page with
/// `before_id` = the last entry's id.
async fn audit(
    user: CurrentUser,
    State(state): State<AppState>,
    q: QueryParams,
) -> ApiResult<Json<Value>> {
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
    Ok(Json(json!({"entries": entries, "next_before_id": next})))
}
