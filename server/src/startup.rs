//! Building and running the [`Application`]: database, device loops, router, listener.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use exoarm_control::device::DeviceDescription;
use exoarm_control::sim::faults::{FaultSwitch, FaultyHardware};
use exoarm_control::sim::{simulated_hardware, simulated_patient_hardware};
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::configuration::{Settings, TlsMode};
use crate::db;
use crate::domain::{Password, Role, Username};
use crate::net::certificate::{self, ServerCertificate};
use crate::net::{GuardedListener, tls::TlsListener};
use crate::realtime::{DeviceHandle, Devices, SpawnOptions};
use crate::routes;
use crate::state::AppState;
use crate::telemetry::recorder::Recorder;

/// A built, bound, not yet serving application. Tests bind port 0 and read [`Application::port`].
pub struct Application {
    listener: TcpListener,
    /// The certificate served under TLS; `None` for plain HTTP.
    certificate: Option<ServerCertificate>,
    state: AppState,
    writer: JoinHandle<()>,
    shutdown_tx: watch::Sender<bool>,
    admin_password: Option<String>,
}

impl std::fmt::Debug for Application {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Application")
            .field("addr", &self.local_addr())
            .finish_non_exhaustive()
    }
}

/// How long shutdown waits for the telemetry writer to commit what is queued.
const WRITER_DRAIN_TIMEOUT: Duration = Duration::from_secs(10);

impl Application {
    pub async fn build(settings: Settings) -> anyhow::Result<Self> {
        let pool = db::connect(&settings.database_path).await?;
        let (sessions, exercises) = db::sessions::mark_interrupted(&pool).await?;
        if sessions + exercises > 0 {
            tracing::warn!(
                sessions,
                exercises,
                "marked records left open by the last run as interrupted"
            );
        }
        let admin_password = bootstrap_admin(&pool).await?;

        let database_dir = settings
            .database_path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."))
            .to_owned();
        let (recorder, writer) = Recorder::spawn(pool.clone());
        let mut devices = Vec::new();
        let patient = settings.sim_patient.params();
        for (seed, (id, model)) in settings.sim_devices.device_ids().into_iter().enumerate() {
            let description = DeviceDescription::for_model(model);
            let seed = seed as u64 + 1;
            // A simulated patient strapped in (springs preloaded for that arm), or none.
            let hardware = match patient {
                Some(params) => simulated_patient_hardware(&description, params, seed),
                None => simulated_hardware(model, seed),
            };
            tracing::info!(device = %id, patient = %settings.sim_patient, "simulated device");
            // Simulated devices take injected faults (the fault-injection tests).
            let faults = Arc::new(FaultSwitch::default());
            let hardware = FaultyHardware::new(hardware, &description, faults.clone());
            let options = SpawnOptions {
                faults: Some(faults),
                realtime: settings.realtime,
                index: seed as usize - 1,
            };
            let (handle, output) = DeviceHandle::spawn(id, description, hardware, options)
                .context("starting a device loop")?;
            tokio::spawn(crate::telemetry::pump::run(
                handle.clone(),
                output,
                recorder.clone(),
            ));
            devices.push(handle);
        }
        let (shutdown_tx, shutdown_rx) = watch::channel(false);
        let state = AppState {
            pool,
            devices: Arc::new(Devices::new(devices)),
            recorder,
            shutdown: shutdown_rx,
            characterization: Arc::default(),
            login_throttle: Arc::default(),
            refusal_audit: Arc::default(),
            hashing: crate::pool::BoundedPool::passwords(),
            simulations: crate::pool::BoundedPool::simulations(),
            allowed_origins: Arc::new(crate::origin::AllowedOrigins(
                settings.allowed_origins.clone(),
            )),
            database_dir: Some(Arc::from(database_dir.as_path())),
            secure_cookies: settings.secure_cookies || settings.tls.is_on(),
        };
        let certificate = match &settings.tls {
            TlsMode::Off => None,
            TlsMode::Files { cert, key } => Some(ServerCertificate::load(cert, key)?),
            TlsMode::SelfSigned => Some(ServerCertificate::self_signed(
                &database_dir.join(certificate::SELF_SIGNED_DIR),
                &certificate::self_signed_names(settings.bind.ip()),
            )?),
        };
        let listener = TcpListener::bind(settings.bind)
            .await
            .with_context(|| format!("binding {}", settings.bind))?;
        Ok(Self {
            listener,
            certificate,
            state,
            writer,
            shutdown_tx,
            admin_password,
        })
    }

    pub fn local_addr(&self) -> SocketAddr {
        self.listener
            .local_addr()
            .expect("a bound listener has an address")
    }

    pub fn port(&self) -> u16 {
        self.local_addr().port()
    }

    /// `https` under TLS, else `http`.
    pub fn scheme(&self) -> &'static str {
        if self.certificate.is_some() {
            "https"
        } else {
            "http"
        }
    }

    /// The certificate served under TLS (its source and fingerprint).
    pub fn certificate(&self) -> Option<&ServerCertificate> {
        self.certificate.as_ref()
    }

    /// The bootstrap admin's password, when this start created the account.
    pub fn admin_password(&self) -> Option<&str> {
        self.admin_password.as_deref()
    }

    pub fn state(&self) -> &AppState {
        &self.state
    }

    /// Serves until `signal` completes, then brings every device to rest, commits
    /// the telemetry still queued and closes the database.
    pub async fn run_until_stopped(
        self,
        signal: impl Future<Output = ()> + Send + 'static,
    ) -> anyhow::Result<()> {
        let Self {
            listener,
            certificate,
            state,
            writer,
            shutdown_tx,
            ..
        } = self;
        let router = routes::router(state.clone());
        let pruner = tokio::spawn(crate::retention::run(
            state.pool.clone(),
            state.shutdown.clone(),
        ));
        let shutdown = async move {
            signal.await;
            let _ = shutdown_tx.send(true);
        };
        // Connection caps and header/idle deadlines (`net/`), under TLS or not.
        let guarded = GuardedListener::new(listener);
        match certificate {
            Some(certificate) => {
                let tls = TlsListener::new(guarded, certificate.server_config()?);
                serve_on(tls, router, shutdown).await?;
            }
            None => serve_on(guarded, router, shutdown).await?,
        }

        let devices = state.devices.clone();
        tokio::task::spawn_blocking(move || devices.shutdown()).await?;
        let _ = pruner.await;
        let pool = state.pool.clone();
        drop(state);
        // The writer ends once every pump (and with it every sender) has finished.
        if tokio::time::timeout(WRITER_DRAIN_TIMEOUT, writer)
            .await
            .is_err()
        {
            tracing::error!("the telemetry writer did not finish in time");
        }
        pool.close().await;
        Ok(())
    }
}

/// Serves `router` on `listener` until `shutdown` completes.
async fn serve_on<L>(
    listener: L,
    router: axum::Router,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()>
where
    L: axum::serve::Listener<Addr = SocketAddr>,
    L::Io: Unpin,
{
    // `tap_io` is what lets axum hand the client's address to the handlers through a
    // listener of our own.
    use axum::serve::ListenerExt;
    axum::serve(
        listener.tap_io(|_| {}),
        router.into_make_service_with_connect_info::<SocketAddr>(),
    )
    .with_graceful_shutdown(shutdown)
    .await
    .context("serving HTTP")
}

/// On a database with no users, creates `admin` with a random password and returns it.
async fn bootstrap_admin(pool: &sqlx::SqlitePool) -> anyhow::Result<Option<String>> {
    if db::users::count(pool).await? > 0 {
        return Ok(None);
    }
    let password = crate::auth::password::generate();
    let username = Username::parse("admin").map_err(anyhow::Error::msg)?;
    let parsed = Password::parse(&password).map_err(anyhow::Error::msg)?;
    let hash = crate::auth::password::hash_off_runtime(parsed).await?;
    db::users::create(pool, &username, Role::Admin, &hash).await?;
    Ok(Some(password))
}
