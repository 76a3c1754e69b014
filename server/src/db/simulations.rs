use sqlx::SqlitePool;

use crate::time_fmt::now_rfc3339;

#[derive(Debug, Clone, sqlx::FromRow)]
pub struct SimulationRow {
    pub id: String,
    pub created_at: String,
    pub device_model: String,
    pub request: String,
    pub channels: String,
    pub outcome: Option<String>,
    pub metrics: String,
    pub samples: i64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

#[derive(Debug)]
pub struct NewSimulation<'a> {
    pub id: &'a str,
    pub created_by: &'a str,
    pub device_model: &'a str,
    pub request: &'a serde_json::Value,
    pub channels: &'a serde_json::Value,
    pub outcome: Option<&'a str>,
    pub metrics: &'a serde_json::Value,
    pub samples: i64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

/// Stores a finished simulation and its chunks in one transaction.
pub async fn insert(
    pool: &SqlitePool,
    s: NewSimulation<'_>,
    chunks: Vec<(i64, Vec<u8>)>,
) -> sqlx::Result<()> {
    let mut tx = pool.begin().await?;
    sqlx::query(
        "INSERT INTO simulations (id, created_by, created_at, device_model, request, channels, outcome, \
         metrics, samples, sim_time_s, wall_time_s) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(s.id.to_owned())
    .bind(s.created_by.to_owned())
    .bind(now_rfc3339())
    .bind(s.device_model.to_owned())
    .bind(s.request.to_string())
    .bind(s.channels.to_string())
    .bind(s.outcome.map(str::to_owned))
    .bind(s.metrics.to_string())
    .bind(s.samples)
    .bind(s.sim_time_s)
    .bind(s.wall_time_s)
    .execute(&mut *tx)
    .await?;
    for (seq, (n, data)) in chunks.into_iter().enumerate() {
        sqlx::query("INSERT INTO simulation_chunks (simulation_id, chunk_seq, n_samples, data) VALUES (?, ?, ?, ?)")
            .bind(s.id.to_owned())
            .bind(seq as i64)
            .bind(n)
            .bind(data)
            .execute(&mut *tx)
            .await?;
    }
    tx.commit().await
}

pub async fn by_id(pool: &SqlitePool, id: &str) -> sqlx::Result<Option<SimulationRow>> {
    sqlx::query_as(
        "SELECT id, created_at, device_model, request, channels, outcome, metrics, samples, sim_time_s, \
         wall_time_s FROM simulations WHERE id = ?",
    )
    .bind(id.to_owned())
    .fetch_optional(pool)
    .await
}

pub async fn chunks(pool: &SqlitePool, id: &str) -> sqlx::Result<Vec<Vec<u8>>> {
    sqlx::query_scalar(
        "SELECT data FROM simulation_chunks WHERE simulation_id = ? ORDER BY chunk_seq",
    )
    .bind(id.to_owned())
    .fetch_all(pool)
    .await
}
