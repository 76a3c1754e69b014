use serde::Serialize;
use sqlx::SqlitePool;

/// A safety event (limit hit, protective stop, e-stop, fault).
#[derive(Debug, Clone, Serialize, sqlx::FromRow, utoipa::ToSchema)]
#[schema(as = SafetyEvent)]
pub struct SafetyEventRow {
    pub device_id: String,
    pub session_id: Option<String>,
    pub exercise_id: Option<String>,
    pub kind: String,
    pub detail: String,
    pub at: String,
    /// How many times it happened in a row (merged repeats); 1 for a single event.
    pub count: i64,
    /// When the last repeat happened (`null` for a single event).
    #[schema(required = true)]
    pub last_at: Option<String>,
}

pub async fn for_session(pool: &SqlitePool, session_id: &str) -> sqlx::Result<Vec<SafetyEventRow>> {
    sqlx::query_as(
        "SELECT device_id, session_id, exercise_id, kind, detail, at, count, last_at FROM safety_events \
         WHERE session_id = ? ORDER BY id",
    )
    .bind(session_id.to_owned())
    .fetch_all(pool)
    .await
}

/// Every safety event recorded in the patient's sessions, in order.
pub async fn for_patient(pool: &SqlitePool, patient_id: &str) -> sqlx::Result<Vec<SafetyEventRow>> {
    sqlx::query_as(
        "SELECT ev.device_id, ev.session_id, ev.exercise_id, ev.kind, ev.detail, ev.at, ev.count, ev.last_at \
         FROM safety_events ev JOIN sessions s ON s.id = ev.session_id \
         WHERE s.patient_id = ? ORDER BY ev.id",
    )
    .bind(patient_id.to_owned())
    .fetch_all(pool)
    .await
}
