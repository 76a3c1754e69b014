//! The append-only audit log (`audit_log`).

use serde::Serialize;
use sqlx::SqlitePool;

use crate::time_fmt::now_rfc3339;

/// One entry to write. Never a password, a token, a body or a header: only who, what,
/// which path and how it ended.
#[derive(Debug, Clone, Default)]
pub struct NewEntry {
    pub user_id: Option<String>,
    pub username: Option<String>,
    pub role: Option<&'static str>,
    pub action: &'static str,
    pub method: String,
    pub target: String,
    pub status: u16,
    pub client: Option<String>,
    pub detail: Option<String>,
}

pub async fn insert(pool: &SqlitePool, e: &NewEntry) -> sqlx::Result<()> {
    sqlx::query(
        "INSERT INTO audit_log (at, user_id, username, role, action, method, target, status, client, detail) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(now_rfc3339())
    .bind(e.user_id.clone())
    .bind(e.username.clone())
    .bind(e.role)
    .bind(e.action)
    .bind(e.method.clone())
    .bind(e.target.clone())
    .bind(i64::from(e.status))
    .bind(e.client.clone())
    .bind(e.detail.clone())
    .execute(pool)
    .await?;
    Ok(())
}

/// One audit entry.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, utoipa::ToSchema)]
#[schema(as = AuditEntry)]
pub struct EntryRow {
    // In alphabetical order: the order in which entries have always been sent.
    pub action: String,
    pub at: String,
    pub client: Option<String>,
    pub detail: Option<String>,
    pub id: i64,
    pub method: String,
    pub role: Option<String>,
    pub status: i64,
    pub target: String,
    pub user_id: Option<String>,
    pub username: Option<String>,
}

/// Filters of a listing; newest first.
#[derive(Debug, Clone, Default)]
pub struct Filter {
    pub before_id: Option<i64>,
    pub user_id: Option<String>,
    pub action: Option<String>,
    pub limit: i64,
}

pub async fn list(pool: &SqlitePool, f: &Filter) -> sqlx::Result<Vec<EntryRow>> {
    sqlx::query_as(
        "SELECT id, at, user_id, username, role, action, method, target, status, client, detail \
         FROM audit_log \
         WHERE (?1 IS NULL OR id < ?1) AND (?2 IS NULL OR user_id = ?2) AND (?3 IS NULL OR action = ?3) \
         ORDER BY id DESC LIMIT ?4",
    )
    .bind(f.before_id)
    .bind(f.user_id.clone())
    .bind(f.action.clone())
    .bind(f.limit)
    .fetch_all(pool)
    .await
}
