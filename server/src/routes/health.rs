use axum::extract::State;
use axum::routing::get;
use axum::{Json, Router};
use serde::Serialize;

use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/health", get(health))
}

// The fields are in alphabetical order: the order in which they have always been sent.

/// The server's health (`GET /health`, outside `/api/v1`, no login).
#[derive(Debug, Serialize)]
pub struct Health {
    pub database: DatabaseHealth,
    /// `ok`, or `degraded` while the database takes no writes (exercises are then refused).
    pub status: &'static str,
    pub version: &'static str,
}

/// Whether the database is writable and how much room its disk has left.
#[derive(Debug, Serialize)]
pub struct DatabaseHealth {
    /// Why the last write failed, while writes fail.
    pub error: Option<String>,
    /// Bytes free on the database's disk (null when unknown, e.g. in memory).
    pub free_bytes: Option<u64>,
    pub writable: bool,
}

async fn health(State(state): State<AppState>) -> Json<Health> {
    let failure = state.recorder.stats().write_failure();
    let free = state
        .database_dir
        .as_deref()
        .and_then(|dir| rustix::fs::statvfs(dir).ok())
        .map(|s| s.f_bavail.saturating_mul(s.f_frsize));
    Json(Health {
        status: if failure.is_some() { "degraded" } else { "ok" },
        version: env!("CARGO_PKG_VERSION"),
        database: DatabaseHealth {
            writable: failure.is_none(),
            error: failure,
            free_bytes: free,
        },
    })
}
