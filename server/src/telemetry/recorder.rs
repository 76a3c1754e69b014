//! The one database writer for telemetry and exercise outcomes.
//!
//! Pumps send jobs over an unbounded channel (never blocking them); the writer
//! commits whatever has queued up in one transaction, so a burst from many
//! devices costs one fsync, and jobs of one device stay in order.

use sqlx::SqlitePool;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

#[derive(Debug)]
pub enum WriteJob {
    Chunk {
        exercise_id: String,
        chunk_seq: i64,
        t0_s: f64,
        n_samples: i64,
        data: Vec<u8>,
    },
    ExerciseEnded {
        exercise_id: String,
        state: &'static str,
        ended_at: String,
        metrics: serde_json::Value,
    },
    SafetyEvent {
        device_id: String,
        session_id: Option<String>,
        exercise_id: Option<String>,
        kind: String,
        detail: String,
        at: String,
    },
}

/// Handle to the writer task; dropping every sender lets it drain and finish.
#[derive(Debug, Clone)]
pub struct Recorder {
    jobs: mpsc::UnboundedSender<WriteJob>,
}

/// Most jobs committed in one transaction.
const MAX_JOBS_PER_TRANSACTION: usize = 256;

impl Recorder {
    pub fn spawn(pool: SqlitePool) -> (Self, JoinHandle<()>) {
        let (jobs, mut rx) = mpsc::unbounded_channel::<WriteJob>();
        let task = tokio::spawn(async move {
            let mut batch = Vec::with_capacity(MAX_JOBS_PER_TRANSACTION);
            while rx.recv_many(&mut batch, MAX_JOBS_PER_TRANSACTION).await > 0 {
                if let Err(e) = write_batch(&pool, &batch).await {
                    tracing::error!(error = ?e, jobs = batch.len(), "telemetry write failed");
                }
                batch.clear();
            }
        });
        (Self { jobs }, task)
    }

    pub fn send(&self, job: WriteJob) {
        if self.jobs.send(job).is_err() {
            tracing::error!("telemetry writer has stopped; a job was dropped");
        }
    }
}

async fn write_batch(pool: &SqlitePool, jobs: &[WriteJob]) -> sqlx::Result<()> {
    let mut tx = pool.begin().await?;
    for job in jobs {
        match job {
            WriteJob::Chunk {
                exercise_id,
                chunk_seq,
                t0_s,
                n_samples,
                data,
            } => {
                sqlx::query(
                    "INSERT INTO telemetry_chunks (exercise_id, chunk_seq, t0_s, n_samples, data) \
                     VALUES (?, ?, ?, ?, ?)",
                )
                .bind(exercise_id.clone())
                .bind(*chunk_seq)
                .bind(*t0_s)
                .bind(*n_samples)
                .bind(data.clone())
                .execute(&mut *tx)
                .await?;
            }
            WriteJob::ExerciseEnded {
                exercise_id,
                state,
                ended_at,
                metrics,
            } => {
                sqlx::query(
                    "UPDATE exercises SET state = ?, ended_at = ?, metrics = ? WHERE id = ?",
                )
                .bind(*state)
                .bind(ended_at.clone())
                .bind(metrics.to_string())
                .bind(exercise_id.clone())
                .execute(&mut *tx)
                .await?;
            }
            WriteJob::SafetyEvent {
                device_id,
                session_id,
                exercise_id,
                kind,
                detail,
                at,
            } => {
                sqlx::query(
                    "INSERT INTO safety_events (device_id, session_id, exercise_id, kind, detail, at) \
                     VALUES (?, ?, ?, ?, ?, ?)",
                )
                .bind(device_id.clone())
                .bind(session_id.clone())
                .bind(exercise_id.clone())
                .bind(kind.clone())
                .bind(detail.clone())
                .bind(at.clone())
                .execute(&mut *tx)
                .await?;
            }
        }
    }
    tx.commit().await
}
