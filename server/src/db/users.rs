use sqlx::SqlitePool;

use crate::domain::{Password, Role, Username, new_id};
use crate::{auth::password, time_fmt};

#[derive(Debug, Clone, sqlx::FromRow)]
pub struct UserRow {
    pub id: String,
    pub username: String,
    pub role: String,
    pub password_hash: String,
    pub disabled: bool,
}

impl UserRow {
    pub fn role(&self) -> Role {
        // The CHECK constraint admits only the three roles; fall back to the least privilege.
        Role::parse(&self.role).unwrap_or(Role::Clinician)
    }
}

#[derive(Debug, thiserror::Error)]
pub enum CreateUserError {
    #[error("a user named `{0}` already exists")]
    Exists(String),
    #[error(transparent)]
    Other(#[from] anyhow::Error),
}

pub async fn count(pool: &SqlitePool) -> sqlx::Result<i64> {
    sqlx::query_scalar("SELECT COUNT(*) FROM users")
        .fetch_one(pool)
        .await
}

pub async fn create(
    pool: &SqlitePool,
    username: &Username,
    role: Role,
    password: &Password,
) -> Result<UserRow, CreateUserError> {
    let hash = password::hash(password).map_err(CreateUserError::Other)?;
    let id = new_id("usr");
    let result = sqlx::query(
        "INSERT INTO users (id, username, role, password_hash, created_at) VALUES (?, ?, ?, ?, ?)",
    )
    .bind(id.clone())
    .bind(username.as_str().to_owned())
    .bind(role.as_str())
    .bind(hash.clone())
    .bind(time_fmt::now_rfc3339())
    .execute(pool)
    .await;
    match result {
        Ok(_) => Ok(UserRow {
            id,
            username: username.as_str().to_owned(),
            role: role.as_str().to_owned(),
            password_hash: hash,
            disabled: false,
        }),
        Err(sqlx::Error::Database(e)) if e.is_unique_violation() => {
            Err(CreateUserError::Exists(username.as_str().to_owned()))
        }
        Err(e) => Err(CreateUserError::Other(e.into())),
    }
}

pub async fn by_username(pool: &SqlitePool, username: &str) -> sqlx::Result<Option<UserRow>> {
    sqlx::query_as(
        "SELECT id, username, role, password_hash, disabled FROM users WHERE username = ?",
    )
    .bind(username.to_owned())
    .fetch_optional(pool)
    .await
}
