use sqlx::SqlitePool;

#[derive(Debug, sqlx::FromRow)]
pub struct ChunkRow {
    pub chunk_seq: i64,
    pub n_samples: i64,
    pub data: Vec<u8>,
}

/// Chunks of one exercise in recording order.
pub async fn chunks(pool: &SqlitePool, exercise_id: &str) -> sqlx::Result<Vec<ChunkRow>> {
    sqlx::query_as(
        "SELECT chunk_seq, n_samples, data FROM telemetry_chunks WHERE exercise_id = ? ORDER BY chunk_seq",
    )
    .bind(exercise_id.to_owned())
    .fetch_all(pool)
    .await
}

pub async fn sample_count(pool: &SqlitePool, exercise_id: &str) -> sqlx::Result<i64> {
    sqlx::query_scalar(
        "SELECT COALESCE(SUM(n_samples), 0) FROM telemetry_chunks WHERE exercise_id = ?",
    )
    .bind(exercise_id.to_owned())
    .fetch_one(pool)
    .await
}
