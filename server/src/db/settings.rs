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

/// The stored value of `key` as `T`, or `T::default()` if none was stored (or it no longer
/// parses: a setting of an older shape falls back to the defaults, never to an error).
pub async fn load_or_default<T: serde::de::DeserializeOwned + Default>(
    pool: &SqlitePool,
    key: &str,
) -> sqlx::Result<T> {
    Ok(load(pool, key)
        .await?
        .and_then(|json| serde_json::from_str(&json).ok())
        .unwrap_or_default())
}

/// Stores `value` under `key` as JSON.
pub async fn store_value<T: serde::Serialize>(
    pool: &SqlitePool,
    key: &str,
    value: &T,
    user_id: &str,
) -> sqlx::Result<()> {
    let json = serde_json::to_string(value).unwrap_or_default();
    store(pool, key, &json, user_id).await
}
