use axum::extract::State;
use axum::routing::get;
use axum::{Json, Router};
use serde_json::{Value, json};

use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/health", get(health))
}

/// `status` is `ok`, or `degraded` while the database takes no writes (exercises are then
/// refused); `database` says whether it is writable and how much room its disk has left.
async fn health(State(state): State<AppState>) -> Json<Value> {
    let failure = state.recorder.stats().write_failure();
    let free = state
        .database_dir
        .as_deref()
        .and_then(|dir| rustix::fs::statvfs(dir).ok())
        .map(|s| s.f_bavail.saturating_mul(s.f_frsize));
    Json(json!({
        "status": if failure.is_some() { "degraded" } else { "ok" },
        "version": env!("CARGO_PKG_VERSION"),
        "database": {
            "writable": failure.is_none(),
            "error": failure,
            "free_bytes": free,
        },
    }))
}
