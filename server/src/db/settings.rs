//! Settings an admin changes at run time (`settings`): one JSON value per key.

use sqlx::SqlitePool;

use crate::time_fmt::now_rfc3339;

/// The stored value of `key`, if an admin ever set it.
pub async fn load(pool: &SqlitePool, key: &str) -> sqlx::Result<Option<String>> {
    sqlx::query_scalar("SELECT value FROM settings WHERE key = ?")
        .bind(key)
        .fetch_optional(pool)
        .await
}

pub async fn store(pool: &SqlitePool, key: &str, json: &str, user_id: &str) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO settings (key, value, updated_at, updated_by) VALUES (?1, ?2, ?3, ?4) \
         ON CONFLICT (key) DO UPDATE SET value = ?2, updated_at = ?3, updated_by = ?4",
    )
    .bind(key)
    .bind(json)
    .bind(now_rfc3339())
    .bind(user_id)
    .execute(pool)
    .await?;
    Ok(())
}
