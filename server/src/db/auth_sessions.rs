//! Server-side login sessions keyed by the SHA-256 of the cookie token.

use sqlx::SqlitePool;
use time::OffsetDateTime;

use super::users::UserRow;
use crate::time_fmt::{format_rfc3339, now_rfc3339};

pub async fn insert(
    pool: &SqlitePool,
    token_hash: &str,
    user_id: &str,
    expires_at: OffsetDateTime,
) -> sqlx::Result<()> {
    let now = now_rfc3339();
    sqlx::query(
        "INSERT INTO auth_sessions (token_hash, user_id, created_at, last_seen_at, expires_at) \
         VALUES (?, ?, ?, ?, ?)",
    )
    .bind(token_hash.to_owned())
    .bind(user_id.to_owned())
    .bind(now.clone())
    .bind(now)
    .bind(format_rfc3339(expires_at))
    .execute(pool)
    .await?;
    Ok(())
}

#[derive(Debug, sqlx::FromRow)]
pub struct SessionUser {
    #[sqlx(flatten)]
    pub user: UserRow,
    pub last_seen_at: String,
    pub expires_at: String,
}

pub async fn lookup(pool: &SqlitePool, token_hash: &str) -> sqlx::Result<Option<SessionUser>> {
    sqlx::query_as(
        "SELECT u.id, u.username, u.role, u.password_hash, u.disabled, s.last_seen_at, s.expires_at \
         FROM auth_sessions s JOIN users u ON u.id = s.user_id WHERE s.token_hash = ?",
    )
    .bind(token_hash.to_owned())
    .fetch_optional(pool)
    .await
}

pub async fn touch(pool: &SqlitePool, token_hash: &str) -> sqlx::Result<()> {
    sqlx::query("UPDATE auth_sessions SET last_seen_at = ? WHERE token_hash = ?")
        .bind(now_rfc3339())
        .bind(token_hash.to_owned())
        .execute(pool)
        .await?;
    Ok(())
}

pub async fn delete(pool: &SqlitePool, token_hash: &str) -> sqlx::Result<()> {
    sqlx::query("DELETE FROM auth_sessions WHERE token_hash = ?")
        .bind(token_hash.to_owned())
        .execute(pool)
        .await?;
    Ok(())
}
