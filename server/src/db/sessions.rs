//! Therapy sessions and their exercises.

use sqlx::SqlitePool;

use crate::domain::new_id;
use crate::time_fmt::now_rfc3339;

/// Every `sessions.state`: open until closed, or interrupted by a restart.
pub const SESSION_STATES: [&str; 3] = ["open", "closed", "interrupted"];

/// Every `exercises.state`: running, paused or stopping while the device runs it, then how it
/// ended.
pub const EXERCISE_STATES: [&str; 7] = [
    "running",
    "paused",
    "stopping",
    "completed",
    "stopped",
    "aborted",
    "interrupted",
];

#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SessionRow {
    pub id: String,
    pub patient_id: String,
    pub device_id: String,
    pub device_model: String,
    pub state: String,
    pub created_by: String,
    pub started_at: String,
    pub ended_at: Option<String>,
}

#[derive(Debug, Clone, sqlx::FromRow)]
pub struct ExerciseRow {
    pub id: String,
    pub session_id: String,
    pub seq: i64,
    #[sqlx(rename = "type")]
    pub kind: String,
    pub mode: String,
    pub params: String,
    pub state: String,
    pub channels: String,
    pub started_at: String,
    pub ended_at: Option<String>,
    pub metrics: Option<String>,
}

pub async fn insert(
    pool: &SqlitePool,
    patient_id: &str,
    device_id: &str,
    device_model: &str,
    created_by: &str,
) -> sqlx::Result<SessionRow> {
    insert_at(
        pool,
        patient_id,
        device_id,
        device_model,
        created_by,
        &now_rfc3339(),
    )
    .await
}

/// [`insert`] with the start time given (demo data recorded as if in the past), on any
/// executor (a pool or a transaction).
pub async fn insert_at(
    pool: impl sqlx::SqliteExecutor<'_>,
    patient_id: &str,
    device_id: &str,
    device_model: &str,
    created_by: &str,
    started_at: &str,
) -> sqlx::Result<SessionRow> {
    let row = SessionRow {
        id: new_id("ses"),
        patient_id: patient_id.to_owned(),
        device_id: device_id.to_owned(),
        device_model: device_model.to_owned(),
        state: "open".into(),
        created_by: created_by.to_owned(),
        started_at: started_at.to_owned(),
        ended_at: None,
    };
    sqlx::query(
        "INSERT INTO sessions (id, patient_id, device_id, device_model, state, created_by, started_at) \
         VALUES (?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(row.id.clone())
    .bind(row.patient_id.clone())
    .bind(row.device_id.clone())
    .bind(row.device_model.clone())
    .bind(row.state.clone())
    .bind(row.created_by.clone())
    .bind(row.started_at.clone())
    .execute(pool)
    .await?;
    Ok(row)
}

pub async fn by_id(pool: &SqlitePool, id: &str) -> sqlx::Result<Option<SessionRow>> {
    sqlx::query_as(
        "SELECT id, patient_id, device_id, device_model, state, created_by, started_at, ended_at \
         FROM sessions WHERE id = ?",
    )
    .bind(id.to_owned())
    .fetch_optional(pool)
    .await
}

pub async fn list_for_patient(
    pool: &SqlitePool,
    patient_id: &str,
) -> sqlx::Result<Vec<SessionRow>> {
    sqlx::query_as(
        "SELECT id, patient_id, device_id, device_model, state, created_by, started_at, ended_at \
         FROM sessions WHERE patient_id = ? ORDER BY started_at, id",
    )
    .bind(patient_id.to_owned())
    .fetch_all(pool)
    .await
}

pub async fn close(pool: &SqlitePool, id: &str) -> sqlx::Result<()> {
    close_at(pool, id, &now_rfc3339()).await
}

/// [`close`] with the end time given, on any executor.
pub async fn close_at(
    pool: impl sqlx::SqliteExecutor<'_>,
    id: &str,
    ended_at: &str,
) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE sessions SET state = 'closed', ended_at = ? WHERE id = ? AND state = 'open'",
    )
    .bind(ended_at.to_owned())
    .bind(id.to_owned())
    .execute(pool)
    .await?;
    Ok(())
}

/// At start-up: whatever was open or running when the server last stopped is
/// marked `interrupted`; no device is in use and none moves.
pub async fn mark_interrupted(pool: &SqlitePool) -> sqlx::Result<(u64, u64)> {
    let now = now_rfc3339();
    let mut tx = pool.begin().await?;
    let exercises = sqlx::query(
        "UPDATE exercises SET state = 'interrupted', ended_at = COALESCE(ended_at, ?) \
         WHERE state IN ('running', 'paused', 'stopping')",
    )
    .bind(now.clone())
    .execute(&mut *tx)
    .await?
    .rows_affected();
    let sessions = sqlx::query(
        "UPDATE sessions SET state = 'interrupted', ended_at = COALESCE(ended_at, ?) WHERE state = 'open'",
    )
    .bind(now)
    .execute(&mut *tx)
    .await?
    .rows_affected();
    tx.commit().await?;
    Ok((sessions, exercises))
}

#[derive(Debug)]
pub struct NewExercise<'a> {
    pub session_id: &'a str,
    pub kind: &'a str,
    pub mode: &'a str,
    pub params: &'a serde_json::Value,
    pub channels: &'a serde_json::Value,
}

pub async fn insert_exercise(pool: &SqlitePool, e: NewExercise<'_>) -> sqlx::Result<ExerciseRow> {
    insert_exercise_at(pool, e, &now_rfc3339()).await
}

/// [`insert_exercise`] with the start time given, on any executor.
pub async fn insert_exercise_at(
    pool: impl sqlx::SqliteExecutor<'_>,
    e: NewExercise<'_>,
    started_at: &str,
) -> sqlx::Result<ExerciseRow> {
    let mut row = ExerciseRow {
        id: new_id("exr"),
        session_id: e.session_id.to_owned(),
        seq: 0,
        kind: e.kind.to_owned(),
        mode: e.mode.to_owned(),
        params: e.params.to_string(),
        state: "running".into(),
        channels: e.channels.to_string(),
        started_at: started_at.to_owned(),
        ended_at: None,
        metrics: None,
    };
    // One statement: the next sequence number is read and written under the same write lock
    // (a read-then-write transaction fails with SQLITE_BUSY when the telemetry writer commits
    // in between, in WAL mode).
    row.seq = sqlx::query_scalar(
        "INSERT INTO exercises (id, session_id, seq, type, mode, params, state, channels, started_at) \
         VALUES (?, ?, (SELECT COALESCE(MAX(seq), 0) + 1 FROM exercises WHERE session_id = ?), ?, ?, ?, ?, ?, ?) \
         RETURNING seq",
    )
    .bind(row.id.clone())
    .bind(row.session_id.clone())
    .bind(row.session_id.clone())
    .bind(row.kind.clone())
    .bind(row.mode.clone())
    .bind(row.params.clone())
    .bind(row.state.clone())
    .bind(row.channels.clone())
    .bind(row.started_at.clone())
    .fetch_one(pool)
    .await?;
    Ok(row)
}

const EXERCISE_COLUMNS: &str =
    "id, session_id, seq, type, mode, params, state, channels, started_at, ended_at, metrics";

pub async fn exercises(pool: &SqlitePool, session_id: &str) -> sqlx::Result<Vec<ExerciseRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {EXERCISE_COLUMNS} FROM exercises WHERE session_id = ? ORDER BY seq"
    )))
    .bind(session_id.to_owned())
    .fetch_all(pool)
    .await
}

pub async fn exercise(
    pool: &SqlitePool,
    session_id: &str,
    exercise_id: &str,
) -> sqlx::Result<Option<ExerciseRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {EXERCISE_COLUMNS} FROM exercises WHERE session_id = ? AND id = ?"
    )))
    .bind(session_id.to_owned())
    .bind(exercise_id.to_owned())
    .fetch_optional(pool)
    .await
}

/// A live state change (paused, running, stopping) of an exercise still in progress.
/// Moves a live exercise to `state`; a terminal state (completed, stopped, aborted,
/// interrupted) also sets `ended_at`.
pub async fn set_exercise_state(pool: &SqlitePool, id: &str, state: &str) -> sqlx::Result<()> {
    sqlx::query(
        "UPDATE exercises SET state = ?1, \
         ended_at = CASE WHEN ?1 IN ('completed', 'stopped', 'aborted', 'interrupted') THEN ?2 ELSE ended_at END \
         WHERE id = ?3 AND state IN ('running', 'paused', 'stopping')",
    )
    .bind(state.to_owned())
    .bind(now_rfc3339())
    .bind(id.to_owned())
    .execute(pool)
    .await?;
    Ok(())
}

/// Every exercise of the patient's sessions, in session then sequence order (one query for a
/// report).
pub async fn exercises_for_patient(
    pool: &SqlitePool,
    patient_id: &str,
) -> sqlx::Result<Vec<ExerciseRow>> {
    sqlx::query_as(
        "SELECT e.id, e.session_id, e.seq, e.type, e.mode, e.params, e.state, e.channels, \
         e.started_at, e.ended_at, e.metrics FROM exercises e JOIN sessions s ON s.id = e.session_id \
         WHERE s.patient_id = ? ORDER BY s.started_at, s.id, e.seq",
    )
    .bind(patient_id.to_owned())
    .fetch_all(pool)
    .await
}
