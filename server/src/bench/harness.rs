//! The server under test and the REST side of the load generator: [`BenchServer`] builds
//! an [`Application`] on a runtime of its own and logs in; [`Api`] is a logged-in HTTP
//! client; [`ExerciseKeeper`] keeps an exercise running on each device, restarting it when
//! it ends.

use std::future::Future;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::time::Duration;

use anyhow::{Context, bail};
use exoarm_control::runtime::DeviceState;
use reqwest::StatusCode;
use serde_json::{Value, json};
use tokio::sync::{oneshot, watch};
use tokio::task::JoinHandle;

use crate::configuration::{Settings, SimDevicesSpec, SimPatient};
use crate::domain::{Password, Role, Username};
use crate::realtime::{DeviceHandle, Devices};
use crate::telemetry::recorder::{Recorder, RecorderStats};
use crate::{Application, db};

/// The bench user's password (the account lives in a throw-away database, or is one more
/// therapist in `--database`).
/// The bench user's password.
pub const PASSWORD: &str = "exoarm bench password, not a secret";
/// How long a start refused with 409 (the arm not yet at its home pose after boot or after
/// the previous exercise) is retried.
const START_RETRY_FOR: Duration = Duration::from_secs(30);
const START_RETRY_EVERY: Duration = Duration::from_millis(200);

/// A folder removed on drop.
#[derive(Debug)]
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> anyhow::Result<Self> {
        use std::time::{SystemTime, UNIX_EPOCH};
        static N: AtomicU64 = AtomicU64::new(0);
        let nanos = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let path = std::env::temp_dir().join(format!(
            "exoarm-bench-{}-{nanos}-{}",
            std::process::id(),
            N.fetch_add(1, Relaxed)
        ));
        std::fs::create_dir_all(&path).with_context(|| format!("creating {}", path.display()))?;
        Ok(Self(path))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A logged-in HTTP client of the server under test.
#[derive(Debug, Clone)]
pub struct Api {
    pub http: reqwest::Client,
    pub base: String,
    pub cookie: String,
    /// The bench user it is logged in as ([`PASSWORD`]).
    pub username: String,
}

impl Api {
    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    pub async fn get(&self, path: &str) -> anyhow::Result<(StatusCode, Value)> {
        let r = self
            .http
            .get(self.url(path))
            .header(reqwest::header::COOKIE, &self.cookie)
            .send()
            .await
            .with_context(|| format!("GET {path}"))?;
        let status = r.status();
        let body = r.json::<Value>().await.unwrap_or(Value::Null);
        Ok((status, body))
    }

    pub async fn post(&self, path: &str, body: &Value) -> anyhow::Result<(StatusCode, Value)> {
        let r = self
            .http
            .post(self.url(path))
            .header(reqwest::header::COOKIE, &self.cookie)
            .json(body)
            .send()
            .await
            .with_context(|| format!("POST {path}"))?;
        let status = r.status();
        let body = r.json::<Value>().await.unwrap_or(Value::Null);
        Ok((status, body))
    }

    /// `POST` expecting `want`; the body's `id`.
    async fn create(&self, path: &str, body: &Value, want: StatusCode) -> anyhow::Result<String> {
        let (status, v) = self.post(path, body).await?;
        if status != want {
            bail!("POST {path}: {status}: {v}");
        }
        v["id"]
            .as_str()
            .map(str::to_owned)
            .with_context(|| format!("POST {path}: no id in {v}"))
    }

    pub async fn new_patient(&self, name: &str) -> anyhow::Result<String> {
        self.create(
            "/api/v1/patients",
            &json!({"display_name": name, "affected_side": "left"}),
            StatusCode::CREATED,
        )
        .await
    }

    pub async fn open_session(&self, patient_id: &str, device_id: &str) -> anyhow::Result<String> {
        self.create(
            "/api/v1/sessions",
            &json!({"patient_id": patient_id, "device_id": device_id}),
            StatusCode::CREATED,
        )
        .await
    }

    /// The hosted devices' ids, from `GET /devices`.
    pub async fn device_ids(&self) -> anyhow::Result<Vec<String>> {
        let (status, v) = self.get("/api/v1/devices").await?;
        if status != StatusCode::OK {
            bail!("GET /devices: {status}: {v}");
        }
        Ok(v.as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|d| d["id"].as_str().map(str::to_owned))
                    .collect()
            })
            .unwrap_or_default())
    }

    /// Starts an exercise, retrying while the device refuses with 409 (not yet at its home
    /// pose, or still stopping the previous one); the exercise id.
    pub async fn start_exercise(&self, session_id: &str, body: &Value) -> anyhow::Result<String> {
        let path = format!("/api/v1/sessions/{session_id}/exercises");
        let deadline = tokio::time::Instant::now() + START_RETRY_FOR;
        loop {
            let (status, v) = self.post(&path, body).await?;
            match status {
                StatusCode::CREATED => {
                    return v["id"]
                        .as_str()
                        .map(str::to_owned)
                        .with_context(|| format!("no exercise id in {v}"));
                }
                StatusCode::CONFLICT if tokio::time::Instant::now() < deadline => {
                    tokio::time::sleep(START_RETRY_EVERY).await;
                }
                _ => bail!("POST {path}: {status}: {v}"),
            }
        }
    }

    /// The WebSocket URL of a device's telemetry.
    pub fn telemetry_url(&self, device_id: &str, rate_hz: u32) -> String {
        format!(
            "{}/api/v1/devices/{device_id}/telemetry?rate_hz={rate_hz}",
            self.base.replacen("http", "ws", 1)
        )
    }
}

/// What the server's runtime hands back once the application is built.
struct Ready {
    port: u16,
    pool: sqlx::SqlitePool,
    devices: Arc<Devices>,
    recorder: Recorder,
}

/// The server under test: an [`Application`] on `127.0.0.1:0`, served on a tokio runtime
/// of its own (worker and blocking threads named `exoarm-srv`), with a logged-in client.
pub struct BenchServer {
    runtime: Option<tokio::runtime::Runtime>,
    pub api: Api,
    pub pool: sqlx::SqlitePool,
    pub devices: Arc<Devices>,
    /// The telemetry writer (for the replay); dropped before the server stops, since the
    /// writer ends only once every sender is gone.
    recorder: Option<Recorder>,
    pub recorder_stats: Arc<RecorderStats>,
    pub db_path: PathBuf,
    stop: Option<oneshot::Sender<()>>,
    server: Option<JoinHandle<anyhow::Result<()>>>,
    _dir: Option<TempDir>,
}

impl std::fmt::Debug for BenchServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BenchServer")
            .field("base", &self.api.base)
            .finish_non_exhaustive()
    }
}

pub use super::measure::SERVER_THREAD_NAME;

impl BenchServer {
    /// Builds and serves an application hosting `sim_devices` (`assiston_arm=N`) with the
    /// default simulated patient, on `options.database` or a fresh temporary database, with
    /// `options.realtime` loop scheduling, and logs in.
    pub async fn start(sim_devices: &str, options: &super::Options) -> anyhow::Result<Self> {
        let (dir, db_path) = match options.database.as_deref() {
            Some(p) => (None, p.to_path_buf()),
            None => {
                let dir = TempDir::new()?;
                let path = dir.0.join("bench.db");
                (Some(dir), path)
            }
        };
        let settings = Settings {
            bind: "127.0.0.1:0".parse().expect("a literal address"),
            database_path: db_path.clone(),
            sim_devices: sim_devices
                .parse::<SimDevicesSpec>()
                .map_err(anyhow::Error::msg)?,
            sim_patient: SimPatient::default(),
            allowed_origins: Vec::new(),
            realtime: options.realtime,
            tls: crate::configuration::TlsMode::Off,
            secure_cookies: false,
        };
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(super::measure::cores())
            .thread_name(SERVER_THREAD_NAME)
            .enable_all()
            .build()
            .context("starting the server's runtime")?;
        let (ready_tx, ready_rx) = oneshot::channel::<Ready>();
        let (stop_tx, stop_rx) = oneshot::channel::<()>();
        let server = runtime.spawn(async move {
            let app = Application::build(settings).await?;
            let state = app.state();
            let _ = ready_tx.send(Ready {
                port: app.port(),
                pool: state.pool.clone(),
                devices: state.devices.clone(),
                recorder: state.recorder.clone(),
            });
            app.run_until_stopped(async {
                let _ = stop_rx.await;
            })
            .await
        });
        let ready = match ready_rx.await {
            Ok(r) => r,
            Err(_) => {
                let outcome = server.await;
                runtime.shutdown_background();
                return Err(match outcome {
                    Ok(Err(e)) => e.context("building the application"),
                    Ok(Ok(())) => anyhow::anyhow!("the application stopped at once"),
                    Err(e) => anyhow::Error::new(e).context("the application panicked"),
                });
            }
        };
        let recorder_stats = ready.recorder.stats().clone();
        let base = format!("http://127.0.0.1:{}", ready.port);
        let mut this = Self {
            runtime: Some(runtime),
            api: Api {
                http: reqwest::Client::new(),
                base,
                cookie: String::new(),
                username: String::new(),
            },
            pool: ready.pool,
            devices: ready.devices,
            recorder: Some(ready.recorder),
            recorder_stats,
            db_path,
            stop: Some(stop_tx),
            server: Some(server),
            _dir: dir,
        };
        this.login().await?;
        Ok(this)
    }

    /// Runs `future` on the server's runtime (database work belongs there).
    pub async fn on_server<F>(&self, future: F) -> anyhow::Result<F::Output>
    where
        F: Future + Send + 'static,
        F::Output: Send + 'static,
    {
        let runtime = self.runtime.as_ref().context("the server has stopped")?;
        runtime
            .spawn(future)
            .await
            .context("a task on the server's runtime")
    }

    /// Creates a therapist in the database and logs in over HTTP.
    async fn login(&mut self) -> anyhow::Result<()> {
        use std::time::{SystemTime, UNIX_EPOCH};
        let suffix = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() % 1_000_000_000_000);
        let username = format!("bench-{suffix}");
        let pool = self.pool.clone();
        let name = username.clone();
        self.on_server(async move {
            db::users::create(
                &pool,
                &Username::parse(&name).map_err(anyhow::Error::msg)?,
                Role::Therapist,
                &crate::auth::password::hash(
                    &Password::parse(PASSWORD).map_err(anyhow::Error::msg)?,
                )?,
            )
            .await
            .context("creating the bench user")
        })
        .await??;
        let r = self
            .api
            .http
            .post(self.api.url("/api/v1/auth/login"))
            .json(&json!({"username": username, "password": PASSWORD}))
            .send()
            .await
            .context("logging in")?;
        if r.status() != StatusCode::OK {
            bail!("login: {}", r.status());
        }
        let cookie = r
            .headers()
            .get(reqwest::header::SET_COOKIE)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.split(';').next())
            .context("login: no session cookie")?
            .to_owned();
        self.api.cookie = cookie;
        self.api.username = username;
        Ok(())
    }

    /// The hosted devices' handles, in `GET /devices` order.
    pub fn handles(&self) -> Vec<Arc<DeviceHandle>> {
        self.devices.all().to_vec()
    }

    /// The telemetry writer, while the server runs.
    pub fn recorder(&self) -> Option<&Recorder> {
        self.recorder.as_ref()
    }

    /// One patient and one open session per device: `(device id, session id)`.
    pub async fn sessions(&self) -> anyhow::Result<Vec<(String, String)>> {
        let mut out = Vec::new();
        for (i, device) in self.api.device_ids().await?.into_iter().enumerate() {
            let patient = self.api.new_patient(&format!("Bench Patient {i}")).await?;
            let session = self.api.open_session(&patient, &device).await?;
            out.push((device, session));
        }
        Ok(out)
    }

    /// Moves everything the writer has committed into the main database file
    /// (`wal_checkpoint(TRUNCATE)`) and returns the size of the database and its WAL, bytes.
    pub async fn checkpoint_and_size(&self) -> anyhow::Result<u64> {
        let pool = self.pool.clone();
        self.on_server(async move {
            sqlx::query("PRAGMA wal_checkpoint(TRUNCATE)")
                .execute(&pool)
                .await
        })
        .await?
        .context("checkpointing the database")?;
        Ok(self.file_bytes())
    }

    /// Database file plus its WAL, bytes.
    pub fn file_bytes(&self) -> u64 {
        let size = |p: &Path| std::fs::metadata(p).map_or(0, |m| m.len());
        let mut wal = self.db_path.clone().into_os_string();
        wal.push("-wal");
        size(&self.db_path) + size(Path::new(&wal))
    }

    /// Graceful shutdown (devices to rest, telemetry drained), then the runtime ends.
    pub async fn stop(mut self) -> anyhow::Result<()> {
        self.recorder = None;
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        let outcome = match self.server.take() {
            Some(server) => match tokio::time::timeout(Duration::from_secs(30), server).await {
                Ok(Ok(r)) => r,
                Ok(Err(e)) => Err(anyhow::Error::new(e).context("the server panicked")),
                Err(_) => Err(anyhow::anyhow!("the server did not stop within 30 s")),
            },
            None => Ok(()),
        };
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
        outcome
    }
}

impl Drop for BenchServer {
    fn drop(&mut self) {
        // Without `stop` (an error path): end the runtime without blocking the caller's.
        if let Some(rt) = self.runtime.take() {
            rt.shutdown_background();
        }
    }
}

/// The exercise the bench runs: a passive glenohumeral circle (20 mm, 0.5 Hz) lasting
/// `seconds` (at most the 1800 s a prescription allows; the keeper restarts it after).
pub fn circle_exercise(seconds: f64) -> Value {
    json!({"type": "gh_mobilisation", "mode": "passive",
           "params": {"pattern": "circle", "amplitude_m": 0.02, "frequency_hz": 0.5,
                      "duration_s": seconds.clamp(5.0, exoarm_control::exercise::timing::MAX_DURATION_S)}})
}

/// Counters of an [`ExerciseKeeper`].
#[derive(Debug, Default)]
pub struct KeeperCounts {
    pub starts: AtomicU64,
    /// Exercises that ended before the bench stopped them, and so were restarted.
    pub restarts: AtomicU64,
    /// Resets after a protective stop or fault.
    pub resets: AtomicU64,
    pub errors: AtomicU64,
}

/// Keeps one exercise running on each device: starts it over the REST API (retrying 409s),
/// watches the device's state in process, and restarts it when it ends.
#[derive(Debug)]
pub struct ExerciseKeeper {
    stop: watch::Sender<bool>,
    tasks: Vec<JoinHandle<()>>,
    pub counts: Arc<KeeperCounts>,
}

impl ExerciseKeeper {
    /// Starts the exercise on every `(device, session)` and returns once each has started
    /// once (or failed to).
    pub async fn start(
        server: &BenchServer,
        sessions: &[(String, String)],
        exercise: Value,
    ) -> anyhow::Result<Self> {
        let (stop, stop_rx) = watch::channel(false);
        let counts = Arc::new(KeeperCounts::default());
        let mut tasks = Vec::new();
        let mut first = Vec::new();
        for (device_id, session_id) in sessions {
            let handle = server
                .devices
                .get(device_id)
                .cloned()
                .with_context(|| format!("device {device_id} is hosted"))?;
            let (started_tx, started_rx) = oneshot::channel::<anyhow::Result<()>>();
            first.push(started_rx);
            tasks.push(tokio::spawn(keep(
                server.api.clone(),
                handle,
                session_id.clone(),
                exercise.clone(),
                counts.clone(),
                stop_rx.clone(),
                started_tx,
            )));
        }
        let keeper = Self {
            stop,
            tasks,
            counts,
        };
        for rx in first {
            rx.await
                .unwrap_or_else(|_| Err(anyhow::anyhow!("the keeper ended")))?;
        }
        Ok(keeper)
    }

    /// Stops restarting (the running exercises go on until the server shuts down).
    pub async fn stop(self) {
        let _ = self.stop.send(true);
        for t in self.tasks {
            let _ = t.await;
        }
    }
}

fn active(state: DeviceState) -> bool {
    matches!(
        state,
        DeviceState::Running | DeviceState::Paused | DeviceState::Stopping
    )
}

async fn keep(
    api: Api,
    device: Arc<DeviceHandle>,
    session_id: String,
    exercise: Value,
    counts: Arc<KeeperCounts>,
    mut stop: watch::Receiver<bool>,
    started: oneshot::Sender<anyhow::Result<()>>,
) {
    let mut started = Some(started);
    let mut state = device.watch_state();
    loop {
        if *stop.borrow() {
            return;
        }
        match api.start_exercise(&session_id, &exercise).await {
            Ok(_) => {
                counts.starts.fetch_add(1, Relaxed);
                if let Some(tx) = started.take() {
                    let _ = tx.send(Ok(()));
                }
            }
            Err(e) => {
                counts.errors.fetch_add(1, Relaxed);
                match started.take() {
                    Some(tx) => {
                        let _ = tx.send(Err(e));
                        return;
                    }
                    None => {
                        tracing::warn!(device = %device.id, error = %e, "bench: restarting the exercise failed");
                        tokio::select! {
                            _ = tokio::time::sleep(Duration::from_secs(1)) => continue,
                            _ = stop.changed() => return,
                        }
                    }
                }
            }
        }
        // The start was acknowledged; the state change may reach the pump a moment later.
        let _ = tokio::time::timeout(Duration::from_secs(2), state.wait_for(|s| active(*s))).await;
        tokio::select! {
            _ = state.wait_for(|s| !active(*s)) => {}
            _ = stop.changed() => return,
        }
        counts.restarts.fetch_add(1, Relaxed);
        let now = *state.borrow();
        if matches!(now, DeviceState::Estop | DeviceState::Fault) {
            counts.resets.fetch_add(1, Relaxed);
            let path = format!("/api/v1/devices/{}/reset", device.id);
            if let Err(e) = api.post(&path, &json!({})).await {
                tracing::warn!(device = %device.id, error = %e, "bench: reset failed");
            }
        }
    }
}
