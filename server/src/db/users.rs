use sqlx::SqlitePool;

use crate::domain::{PasswordHash, Role, Username, new_id};
use crate::time_fmt;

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
    hash: &PasswordHash,
) -> Result<UserRow, CreateUserError> {
    let id = new_id("usr");
    // Usernames are ASCII (`Username::parse`) and compare case-insensitively: `Lena` and
    // `lena` are one account. The check and the insert are one statement.
    let result = sqlx::query(
        "INSERT INTO users (id, username, role, password_hash, created_at) \
         SELECT ?, ?, ?, ?, ? WHERE NOT EXISTS \
         (SELECT 1 FROM users WHERE username = ? COLLATE NOCASE)",
    )
    .bind(id.clone())
    .bind(username.as_str().to_owned())
    .bind(role.as_str())
    .bind(hash.as_str().to_owned())
    .bind(time_fmt::now_rfc3339())
    .bind(username.as_str().to_owned())
    .execute(pool)
    .await;
    match result {
        Ok(done) if done.rows_affected() == 0 => {
            Err(CreateUserError::Exists(username.as_str().to_owned()))
        }
        Ok(_) => Ok(UserRow {
            id,
            username: username.as_str().to_owned(),
            role: role.as_str().to_owned(),
            password_hash: hash.as_str().to_owned(),
            disabled: false,
        }),
        Err(sqlx::Error::Database(e)) if e.is_unique_violation() => {
            Err(CreateUserError::Exists(username.as_str().to_owned()))
        }
        Err(e) => Err(CreateUserError::Other(e.into())),
    }
}

/// The user called `username`, case-insensitively (an exact match first, for a database that
/// holds two names differing only in case from before they were one).
pub async fn by_username(pool: &SqlitePool, username: &str) -> sqlx::Result<Option<UserRow>> {
    sqlx::query_as(
        "SELECT id, username, role, password_hash, disabled FROM users \
         WHERE username = ?1 COLLATE NOCASE ORDER BY username = ?1 DESC LIMIT 1",
    )
    .bind(username.trim().to_owned())
    .fetch_optional(pool)
    .await
}

/// A user as administrators see it: never the password hash.
#[derive(Debug, Clone, serde::Serialize, sqlx::FromRow, utoipa::ToSchema)]
#[schema(as = UserAccount)]
pub struct UserSummary {
    pub id: String,
    pub username: String,
    #[schema(value_type = crate::domain::Role)]
    pub role: String,
    pub disabled: bool,
    pub created_at: String,
}

pub async fn list(pool: &SqlitePool) -> sqlx::Result<Vec<UserSummary>> {
    sqlx::query_as("SELECT id, username, role, disabled, created_at FROM users ORDER BY username")
        .fetch_all(pool)
        .await
}

pub async fn summary(pool: &SqlitePool, id: &str) -> sqlx::Result<Option<UserSummary>> {
    sqlx::query_as("SELECT id, username, role, disabled, created_at FROM users WHERE id = ?")
        .bind(id.to_owned())
        .fetch_optional(pool)
        .await
}

/// Why [`update`] changed nothing.
#[derive(Debug, thiserror::Error)]
pub enum UpdateError {
    #[error("no such user")]
    NotFound,
    #[error("the change would leave no enabled administrator")]
    LastAdmin,
    #[error(transparent)]
    Db(#[from] sqlx::Error),
}

/// Changes role and/or the disabled flag in one transaction; disabling also ends every
/// login session of the account. The write comes first, so the transaction holds SQLite's
/// write lock while it counts the enabled admins left: two concurrent demotions cannot
/// both pass the check.
pub async fn update(
    pool: &SqlitePool,
    id: &str,
    role: Option<Role>,
    disabled: Option<bool>,
) -> Result<UserSummary, UpdateError> {
    let mut tx = pool.begin().await?;
    let found = sqlx::query(
        "UPDATE users SET role = COALESCE(?, role), disabled = COALESCE(?, disabled) WHERE id = ?",
    )
    .bind(role.map(Role::as_str))
    .bind(disabled)
    .bind(id.to_owned())
    .execute(&mut *tx)
    .await?
    .rows_affected()
        > 0;
    if !found {
        return Err(UpdateError::NotFound);
    }
    let admins: i64 =
        sqlx::query_scalar("SELECT COUNT(*) FROM users WHERE role = 'admin' AND disabled = 0")
            .fetch_one(&mut *tx)
            .await?;
    if admins == 0 {
        tx.rollback().await?;
        return Err(UpdateError::LastAdmin);
    }
    if disabled == Some(true) {
        sqlx::query("DELETE FROM auth_sessions WHERE user_id = ?")
            .bind(id.to_owned())
            .execute(&mut *tx)
            .await?;
    }
    let summary =
        sqlx::query_as("SELECT id, username, role, disabled, created_at FROM users WHERE id = ?")
            .bind(id.to_owned())
            .fetch_one(&mut *tx)
            .await?;
    tx.commit().await?;
    Ok(summary)
}

/// Sets a new password and ends every login session of the account; `false` if there is no
/// such user.
pub async fn reset_password(
    pool: &SqlitePool,
    id: &str,
    hash: &PasswordHash,
) -> anyhow::Result<bool> {
    let mut tx = pool.begin().await?;
    let found = sqlx::query("UPDATE users SET password_hash = ? WHERE id = ?")
        .bind(hash.as_str().to_owned())
        .bind(id.to_owned())
        .execute(&mut *tx)
        .await?
        .rows_affected()
        > 0;
    sqlx::query("DELETE FROM auth_sessions WHERE user_id = ?")
        .bind(id.to_owned())
        .execute(&mut *tx)
        .await?;
    tx.commit().await?;
    Ok(found)
}
