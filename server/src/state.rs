use std::sync::Arc;

use sqlx::SqlitePool;
use tokio::sync::watch;

use crate::audit::RefusalAuditLimit;
use crate::auth::throttle::LoginThrottle;
use crate::characterization_report::ReportCache;
use crate::origin::AllowedOrigins;
use crate::realtime::Devices;
use crate::telemetry::recorder::Recorder;

/// The one state every handler shares.
#[derive(Debug, Clone)]
pub struct AppState {
    pub pool: SqlitePool,
    pub devices: Arc<Devices>,
    pub recorder: Recorder,
    /// Turns true when the server begins to shut down (WebSocket tasks end on it).
    pub shutdown: watch::Receiver<bool>,
    /// The characterization report, computed on first request.
    pub characterization: Arc<ReportCache>,
    /// Failed-login counters per account and client address.
    pub login_throttle: Arc<LoginThrottle>,
    /// How many anonymous refusals each client address may still add to the audit log.
    pub refusal_audit: Arc<RefusalAuditLimit>,
    /// The bounded pool that checks passwords.
    pub hashing: crate::pool::BoundedPool,
    /// The bounded, low-priority pool that runs headless simulations.
    pub simulations: crate::pool::BoundedPool,
    /// Origins besides the server's own allowed to send state-changing requests.
    pub allowed_origins: Arc<AllowedOrigins>,
    /// The folder of the database file (its free space is shown on `/health`).
    pub database_dir: Option<Arc<std::path::Path>>,
    /// The session cookie carries `Secure` (under TLS, or behind an HTTPS proxy).
    pub secure_cookies: bool,
}

/// The origin check's middleware reads only the allowed origins (so `origin` needs no
/// `AppState`).
impl axum::extract::FromRef<AppState> for Arc<AllowedOrigins> {
    fn from_ref(state: &AppState) -> Self {
        state.allowed_origins.clone()
    }
}
