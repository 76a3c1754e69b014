//! The one database writer for telemetry and exercise outcomes.
//!
//! Pumps send jobs over an unbounded channel (never blocking them); the writer
//! commits whatever has queued up in one transaction, so a burst from many
//! devices costs one fsync, and jobs of one device stay in order.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use hdrhistogram::Histogram;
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
    /// The device's last safety event of `kind` happened again (`count` times in all).
    SafetyEventRepeated {
        device_id: String,
        kind: String,
        count: u32,
        at: String,
    },
}

/// Handle to the writer task; dropping every sender lets it drain and finish.
#[derive(Debug, Clone)]
pub struct Recorder {
    jobs: mpsc::UnboundedSender<(Instant, WriteJob)>,
    stats: Arc<RecorderStats>,
}

/// What the writer has done since it started (read by `exoarm bench`).
#[derive(Debug)]
pub struct RecorderStats {
    pub jobs_queued: AtomicU64,
    pub samples_queued: AtomicU64,
    pub jobs_committed: AtomicU64,
    pub samples_committed: AtomicU64,
    /// Bytes of packed chunk data committed (payload only, no SQLite overhead).
    pub chunk_bytes_committed: AtomicU64,
    pub transactions: AtomicU64,
    pub failed_transactions: AtomicU64,
    /// Why the last write failed, while the database has taken none since (`None`: writes
    /// work).
    write_failure: Mutex<Option<String>>,
    /// ns per transaction, begin to commit (the fsync included).
    commit_ns: Mutex<Histogram<u64>>,
    /// ns per job, handed to [`Recorder::send`] to committed.
    job_latency_ns: Mutex<Histogram<u64>>,
}

impl Default for RecorderStats {
    fn default() -> Self {
        Self {
            jobs_queued: AtomicU64::new(0),
            samples_queued: AtomicU64::new(0),
            jobs_committed: AtomicU64::new(0),
            samples_committed: AtomicU64::new(0),
            chunk_bytes_committed: AtomicU64::new(0),
            transactions: AtomicU64::new(0),
            failed_transactions: AtomicU64::new(0),
            write_failure: Mutex::new(None),
            commit_ns: Mutex::new(crate::realtime::stats::new_histogram()),
            job_latency_ns: Mutex::new(crate::realtime::stats::new_histogram()),
        }
    }
}

/// A copy of [`RecorderStats`] at one moment; [`RecorderSnapshot::since`] gives a window.
#[derive(Debug, Clone)]
pub struct RecorderSnapshot {
    pub jobs_queued: u64,
    pub samples_queued: u64,
    pub jobs_committed: u64,
    pub samples_committed: u64,
    pub chunk_bytes_committed: u64,
    pub transactions: u64,
    pub failed_transactions: u64,
    /// ns per transaction.
    pub commit_ns: Histogram<u64>,
    /// ns per job, queued to committed.
    pub job_latency_ns: Histogram<u64>,
}

impl RecorderStats {
    pub fn snapshot(&self) -> RecorderSnapshot {
        RecorderSnapshot {
            jobs_queued: self.jobs_queued.load(Relaxed),
            samples_queued: self.samples_queued.load(Relaxed),
            jobs_committed: self.jobs_committed.load(Relaxed),
            samples_committed: self.samples_committed.load(Relaxed),
            chunk_bytes_committed: self.chunk_bytes_committed.load(Relaxed),
            transactions: self.transactions.load(Relaxed),
            failed_transactions: self.failed_transactions.load(Relaxed),
            commit_ns: self.commit_ns.lock().unwrap().clone(),
            job_latency_ns: self.job_latency_ns.lock().unwrap().clone(),
        }
    }
}

impl RecorderSnapshot {
    /// What happened between `earlier` and this snapshot (counters and histograms).
    pub fn since(&self, earlier: &RecorderSnapshot) -> RecorderSnapshot {
        let mut commit_ns = self.commit_ns.clone();
        let _ = commit_ns.subtract(&earlier.commit_ns);
        let mut job_latency_ns = self.job_latency_ns.clone();
        let _ = job_latency_ns.subtract(&earlier.job_latency_ns);
        RecorderSnapshot {
            jobs_queued: self.jobs_queued - earlier.jobs_queued,
            samples_queued: self.samples_queued - earlier.samples_queued,
            jobs_committed: self.jobs_committed - earlier.jobs_committed,
            samples_committed: self.samples_committed - earlier.samples_committed,
            chunk_bytes_committed: self.chunk_bytes_committed - earlier.chunk_bytes_committed,
            transactions: self.transactions - earlier.transactions,
            failed_transactions: self.failed_transactions - earlier.failed_transactions,
            commit_ns,
            job_latency_ns,
        }
    }
}

fn samples_of(job: &WriteJob) -> u64 {
    match job {
        WriteJob::Chunk { n_samples, .. } => (*n_samples).max(0) as u64,
        _ => 0,
    }
}

/// Most jobs committed in one transaction.
const MAX_JOBS_PER_TRANSACTION: usize = 256;

impl Recorder {
    pub fn spawn(pool: SqlitePool) -> (Self, JoinHandle<()>) {
        let (jobs, mut rx) = mpsc::unbounded_channel::<(Instant, WriteJob)>();
        let stats = Arc::new(RecorderStats::default());
        let writer_stats = stats.clone();
        let task = tokio::spawn(async move {
            let stats = writer_stats;
            let mut batch = Vec::with_capacity(MAX_JOBS_PER_TRANSACTION);
            // Records (exercise ends, safety events) a failed transaction held, written again
            // once the database takes writes; telemetry chunks of an outage are lost.
            let mut retry: Vec<(Instant, WriteJob)> = Vec::new();
            loop {
                let failing = stats.write_failure().is_some();
                let received = if failing {
                    // Probe at least every PROBE_EVERY, with or without new jobs.
                    tokio::time::timeout(
                        PROBE_EVERY,
                        rx.recv_many(&mut batch, MAX_JOBS_PER_TRANSACTION),
                    )
                    .await
                    .unwrap_or(usize::MAX)
                } else {
                    rx.recv_many(&mut batch, MAX_JOBS_PER_TRANSACTION).await
                };
                if received == 0 {
                    break; // every sender dropped and the queue drained
                }
                let began = Instant::now();
                let result = if failing { probe(&pool).await } else { Ok(()) };
                let result = match result {
                    Ok(()) if !retry.is_empty() => {
                        let kept = std::mem::take(&mut retry);
                        match write_batch(&pool, &kept).await {
                            Ok(()) => {
                                stats.committed(&kept, began);
                                Ok(())
                            }
                            Err(e) => {
                                retry = kept;
                                Err(e)
                            }
                        }
                    }
                    other => other,
                };
                let result = match result {
                    Ok(()) => write_batch(&pool, &batch).await,
                    Err(e) => Err(e),
                };
                match result {
                    Ok(()) => {
                        stats.committed(&batch, began);
                        if failing {
                            tracing::info!("the database takes writes again");
                        }
                        *stats.write_failure.lock().unwrap() = None;
                    }
                    Err(e) => {
                        stats.failed_transactions.fetch_add(1, Relaxed);
                        let why = if crate::db::is_storage_full(&e) {
                            "the database cannot be written: the disk is full"
                        } else {
                            "the database cannot be written"
                        };
                        if !failing {
                            tracing::error!(error = ?e, jobs = batch.len(), "telemetry write failed");
                        }
                        *stats.write_failure.lock().unwrap() = Some(why.to_owned());
                        for job in batch.drain(..) {
                            if !matches!(job.1, WriteJob::Chunk { .. })
                                && retry.len() < MAX_RETRY_JOBS
                            {
                                retry.push(job);
                            }
                        }
                    }
                }
                batch.clear();
            }
        });
        (Self { jobs, stats }, task)
    }

    pub fn send(&self, job: WriteJob) {
        // Counted before it is sent, so `queued - committed` is never negative.
        self.stats.jobs_queued.fetch_add(1, Relaxed);
        self.stats
            .samples_queued
            .fetch_add(samples_of(&job), Relaxed);
        if self.jobs.send((Instant::now(), job)).is_err() {
            tracing::error!("telemetry writer has stopped; a job was dropped");
        }
    }

    /// The writer's counters and latency histograms.
    pub fn stats(&self) -> &Arc<RecorderStats> {
        &self.stats
    }
}

/// While writes fail, the writer tries the database this often.
const PROBE_EVERY: std::time::Duration = std::time::Duration::from_secs(1);
/// Records kept for a retry while writes fail; beyond, the oldest are kept and new ones
/// dropped (the restart's repair marks what stayed open as interrupted).
const MAX_RETRY_JOBS: usize = 10_000;

/// Room the probe asks for, bytes: a few pages, as a telemetry chunk needs.
const PROBE_BYTES: i64 = 16_384;

/// A committed write that needs fresh pages (written and removed in one transaction): does
/// the database take writes again?
async fn probe(pool: &SqlitePool) -> sqlx::Result<()> {
    let mut tx = pool.begin().await?;
    sqlx::query("INSERT INTO write_probe (id, at, room) VALUES (2, ?, zeroblob(?))")
        .bind(crate::time_fmt::now_rfc3339())
        .bind(PROBE_BYTES)
        .execute(&mut *tx)
        .await?;
    sqlx::query("DELETE FROM write_probe WHERE id = 2")
        .execute(&mut *tx)
        .await?;
    tx.commit().await
}

impl RecorderStats {
    /// Why the database does not take writes now, if it does not (the last write failed
    /// and none has succeeded since).
    pub fn write_failure(&self) -> Option<String> {
        self.write_failure.lock().unwrap().clone()
    }

    fn committed(&self, batch: &[(Instant, WriteJob)], began: Instant) {
        let now = Instant::now();
        let mut samples = 0;
        let mut bytes = 0;
        {
            let mut latency = self.job_latency_ns.lock().unwrap();
            for (queued, job) in batch {
                latency.saturating_record(now.duration_since(*queued).as_nanos() as u64);
                samples += samples_of(job);
                if let WriteJob::Chunk { data, .. } = job {
                    bytes += data.len() as u64;
                }
            }
        }
        self.commit_ns
            .lock()
            .unwrap()
            .saturating_record(now.duration_since(began).as_nanos() as u64);
        self.transactions.fetch_add(1, Relaxed);
        self.jobs_committed.fetch_add(batch.len() as u64, Relaxed);
        self.samples_committed.fetch_add(samples, Relaxed);
        self.chunk_bytes_committed.fetch_add(bytes, Relaxed);
    }
}

async fn write_batch(pool: &SqlitePool, jobs: &[(Instant, WriteJob)]) -> sqlx::Result<()> {
    let mut tx = pool.begin().await?;
    for (_, job) in jobs {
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
            WriteJob::SafetyEventRepeated {
                device_id,
                kind,
                count,
                at,
            } => {
                sqlx::query(
                    "UPDATE safety_events SET count = ?, last_at = ? WHERE id = \
                     (SELECT max(id) FROM safety_events WHERE device_id = ? AND kind = ?)",
                )
                .bind(i64::from(*count))
                .bind(at.clone())
                .bind(device_id.clone())
                .bind(kind.clone())
                .execute(&mut *tx)
                .await?;
            }
        }
    }
    tx.commit().await
}
