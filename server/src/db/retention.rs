//! The deletions the retention policy makes: each a bounded
//! batch in its own short statement, so the telemetry writer never waits long behind it.

use sqlx::SqlitePool;

use crate::time_fmt::now_rfc3339;

/// Rows deleted per statement at most.
pub const BATCH: i64 = 2000;
/// Simulations deleted per transaction at most.
const SIMULATIONS_PER_BATCH: i64 = 10;

/// Deletes up to [`BATCH`] audit entries older than `before` (RFC 3339): all of them, or
/// only those of no authenticated user (`anonymous_only`).
pub async fn delete_audit(
    pool: &SqlitePool,
    before: &str,
    anonymous_only: bool,
) -> sqlx::Result<u64> {
    let done = sqlx::query(
        "DELETE FROM audit_log WHERE id IN (SELECT id FROM audit_log \
         WHERE at < ?1 AND (?2 = 0 OR user_id IS NULL) ORDER BY id LIMIT ?3)",
    )
    .bind(before)
    .bind(anonymous_only)
    .bind(BATCH)
    .execute(pool)
    .await?;
    Ok(done.rows_affected())
}

/// Removes up to [`BATCH`] telemetry chunks of the oldest exercise that ended before `before`
/// and still has samples, in one short statement (a long exercise has thousands of chunks:
/// deleting them in one transaction would hold the write lock past the telemetry writer's
/// busy timeout, and a running exercise would stop on "recording failed"). Marks the exercise
/// pruned once its last chunk is gone. Returns (exercises marked, chunks deleted); (0, 0) when
/// nothing is left to prune.
pub async fn prune_telemetry(pool: &SqlitePool, before: &str) -> sqlx::Result<(u64, u64)> {
    let Some(id): Option<String> = sqlx::query_scalar(
        "SELECT id FROM exercises WHERE ended_at IS NOT NULL AND ended_at < ?1 \
         AND telemetry_pruned_at IS NULL ORDER BY ended_at LIMIT 1",
    )
    .bind(before)
    .fetch_optional(pool)
    .await?
    else {
        return Ok((0, 0));
    };
    let chunks = sqlx::query(
        "DELETE FROM telemetry_chunks WHERE exercise_id = ?1 AND chunk_seq IN \
         (SELECT chunk_seq FROM telemetry_chunks WHERE exercise_id = ?1 ORDER BY chunk_seq LIMIT ?2)",
    )
    .bind(&id)
    .bind(BATCH)
    .execute(pool)
    .await?
    .rows_affected();
    if chunks == BATCH as u64 {
        return Ok((0, chunks));
    }
    sqlx::query("UPDATE exercises SET telemetry_pruned_at = ? WHERE id = ?")
        .bind(now_rfc3339())
        .bind(&id)
        .execute(pool)
        .await?;
    Ok((1, chunks))
}

/// Deletes up to [`SIMULATIONS_PER_BATCH`] headless simulations created before `before`,
/// with their samples (at most 300 chunks each: a few thousand rows per transaction).
pub async fn delete_simulations(pool: &SqlitePool, before: &str) -> sqlx::Result<u64> {
    let mut tx = pool.begin().await?;
    let ids: Vec<String> = sqlx::query_scalar(
        "SELECT id FROM simulations WHERE created_at < ?1 ORDER BY created_at LIMIT ?2",
    )
    .bind(before)
    .bind(SIMULATIONS_PER_BATCH)
    .fetch_all(&mut *tx)
    .await?;
    for id in &ids {
        sqlx::query("DELETE FROM simulation_chunks WHERE simulation_id = ?")
            .bind(id)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM simulations WHERE id = ?")
            .bind(id)
            .execute(&mut *tx)
            .await?;
    }
    tx.commit().await?;
    Ok(ids.len() as u64)
}

/// Deletes login sessions that expired before `now` (they can never be used again).
pub async fn delete_expired_logins(pool: &SqlitePool, now: &str) -> sqlx::Result<u64> {
    let done = sqlx::query("DELETE FROM auth_sessions WHERE expires_at < ?")
        .bind(now)
        .execute(pool)
        .await?;
    Ok(done.rows_affected())
}

/// When the exercise's telemetry was removed under the policy, if it was.
pub async fn telemetry_pruned_at(
    pool: &SqlitePool,
    exercise_id: &str,
) -> sqlx::Result<Option<String>> {
    sqlx::query_scalar::<_, Option<String>>(
        "SELECT telemetry_pruned_at FROM exercises WHERE id = ?",
    )
    .bind(exercise_id)
    .fetch_optional(pool)
    .await
    .map(Option::flatten)
}
