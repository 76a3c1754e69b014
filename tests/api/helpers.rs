//! `spawn_app`: the real server on port 0 with a fresh database, plus typed request helpers.

use std::time::Duration;

use exoarm_server::configuration::TlsMode;
use exoarm_server::domain::{Password, Role, Username};
use exoarm_server::{Application, Settings, SimDevicesSpec, SimPatient, db};
use reqwest::StatusCode;
use serde_json::{Value, json};
use tempfile::TempDir;
use tokio::sync::{oneshot, watch};
use tokio::task::JoinHandle;

pub const PASSWORD: &str = "a therapist's long password";

pub struct TestApp {
    pub address: String,
    pub port: u16,
    pub pool: sqlx::SqlitePool,
    pub admin_password: Option<String>,
    /// The server's devices, in process (fault injection, loop statistics).
    pub devices: std::sync::Arc<exoarm_server::realtime::Devices>,
    dir: TempDir,
    /// Under TLS: the server's self-signed certificate (PEM), which this app's clients trust.
    pub certificate_pem: Option<Vec<u8>>,
    /// Under TLS: its SHA-256 fingerprint, as `serve` prints it.
    pub certificate_fingerprint: Option<String>,
    /// Turns true once the simulated patients' arms have settled ([`wait_until_settled`]).
    settled: watch::Receiver<bool>,
    shutdown: Option<oneshot::Sender<()>>,
    server: Option<JoinHandle<anyhow::Result<()>>>,
}

/// A logged-in (or anonymous) HTTP client with its session cookie.
#[derive(Clone)]
pub struct Client {
    pub http: reqwest::Client,
    pub base: String,
    pub cookie: Option<String>,
    /// `start_exercise` waits for it (see [`wait_until_settled`]).
    pub settled: Option<watch::Receiver<bool>>,
}

pub async fn spawn_app() -> TestApp {
    spawn_app_with("assiston_arm=1,overconstrained_5dof=1").await
}

pub async fn spawn_app_with(devices: &str) -> TestApp {
    let dir = tempfile::tempdir().expect("a temporary folder");
    start(dir, devices, TlsMode::Off).await
}

/// The server over HTTPS with a self-signed certificate generated in its folder (what
/// `serve` does on a network address); the app's clients trust that certificate.
pub async fn spawn_app_tls() -> TestApp {
    let dir = tempfile::tempdir().expect("a temporary folder");
    start(dir, "assiston_arm=1", TlsMode::SelfSigned).await
}

async fn start(dir: TempDir, devices: &str, tls: TlsMode) -> TestApp {
    let db_path = dir.path().join("exoarm.db");
    let settings = Settings {
        bind: "127.0.0.1:0".parse().unwrap(),
        database_path: db_path.clone(),
        sim_devices: devices.parse::<SimDevicesSpec>().unwrap(),
        sim_patient: SimPatient::default(),
        allowed_origins: Vec::new(),
        realtime: Default::default(),
        tls: tls.clone(),
        secure_cookies: false,
    };
    let app = Application::build(settings)
        .await
        .expect("the application builds");
    let (settled_tx, settled) = watch::channel(false);
    let devices = app.state().devices.clone();
    let hosted = devices.clone();
    tokio::spawn(async move {
        wait_until_settled(&devices).await;
        let _ = settled_tx.send(true);
    });
    let port = app.port();
    let scheme = app.scheme();
    let certificate_fingerprint = app.certificate().map(|c| c.fingerprint_sha256());
    let certificate_pem = tls.is_on().then(|| {
        std::fs::read(dir.path().join("tls/self-signed.crt")).expect("the generated certificate")
    });
    let admin_password = app.admin_password().map(str::to_owned);
    let pool = app.state().pool.clone();
    let (tx, rx) = oneshot::channel::<()>();
    let server = tokio::spawn(app.run_until_stopped(async {
        let _ = rx.await;
    }));
    TestApp {
        address: format!("{scheme}://127.0.0.1:{port}"),
        port,
        pool,
        admin_password,
        devices: hosted,
        dir,
        certificate_pem,
        certificate_fingerprint,
        settled,
        shutdown: Some(tx),
        server: Some(server),
    }
}

/// With a simulated patient strapped in, the arm sags into the idle hold after start-up: on
/// AssistOn-Arm the elbow dips about 0.14 rad below home (beyond the 0.1 rad start tolerance)
/// within 0.2 s, then settles about 0.07 rad below it by 0.7 s; a start before then is refused
/// (409 "the device is not at its home pose"). A therapist waits for the arm to rest; so do
/// the tests (in the background from start-up; `start_exercise` waits for it): until every
/// idle device has stayed within the start tolerance of its hold and nearly still (under a
/// fifth of the tolerance) for 0.2 s, at most 5 s. A device that is not idle (e.g.
/// faulted) is not waited for: its tests see its state.
async fn wait_until_settled(devices: &exoarm_server::realtime::Devices) {
    use exoarm_control::runtime::{DeviceState, START_TOLERANCE_M, START_TOLERANCE_RAD};
    use exoarm_server::realtime::HubMessage;
    const WINDOW_S: f64 = 0.2;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    for device in devices.all() {
        let units: Vec<&str> = device.description.dofs.iter().map(|d| d.unit).collect();
        let tolerance = |i: usize| {
            if units[i] == "m" {
                START_TOLERANCE_M
            } else {
                START_TOLERANCE_RAD
            }
        };
        let mut rx = device.hub.subscribe();
        // Start of the current still window: time and positions.
        let mut anchor: Option<(f64, Vec<f64>)> = None;
        'device: loop {
            let message = match tokio::time::timeout_at(deadline, rx.recv()).await {
                Ok(Ok(m)) => m,
                Ok(Err(tokio::sync::broadcast::error::RecvError::Lagged(_))) => continue,
                Ok(Err(_)) | Err(_) => break,
            };
            let HubMessage::Samples(batch) = message else {
                continue;
            };
            for s in batch.iter() {
                if s.state != DeviceState::Idle {
                    break 'device;
                }
                let held = (0..units.len()).all(|i| {
                    !s.reference[i].is_finite()
                        || (s.position[i] - s.reference[i]).abs() <= tolerance(i)
                });
                let still = anchor.as_ref().is_some_and(|(_, p0)| {
                    (0..units.len()).all(|i| {
                        !p0[i].is_finite() || (s.position[i] - p0[i]).abs() <= 0.2 * tolerance(i)
                    })
                });
                match (&anchor, held && still) {
                    (Some((t0, _)), true) if s.t_s - t0 >= WINDOW_S => break 'device,
                    (Some(_), true) => {}
                    _ if held => anchor = Some((s.t_s, s.position[..units.len()].to_vec())),
                    _ => anchor = None,
                }
            }
        }
    }
}

impl TestApp {
    /// Graceful shutdown, then a new server on the same database file.
    pub async fn restart(mut self) -> TestApp {
        self.stop().await;
        let dir = std::mem::replace(&mut self.dir, tempfile::tempdir().unwrap());
        match self.certificate_pem {
            Some(_) => start(dir, "assiston_arm=1", TlsMode::SelfSigned).await,
            None => start(dir, "assiston_arm=1,overconstrained_5dof=1", TlsMode::Off).await,
        }
    }

    pub async fn stop(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        if let Some(server) = self.server.take() {
            tokio::time::timeout(Duration::from_secs(20), server)
                .await
                .expect("the server stops within 20 s")
                .expect("the server task does not panic")
                .expect("the server stops cleanly");
        }
    }

    /// The in-process handle of a hosted device (fault injection, loop statistics).
    pub fn device_handle(&self, id: &str) -> std::sync::Arc<exoarm_server::realtime::DeviceHandle> {
        self.devices
            .get(id)
            .cloned()
            .unwrap_or_else(|| panic!("device {id} is hosted"))
    }

    pub fn anonymous(&self) -> Client {
        self.anonymous_from(std::net::Ipv4Addr::LOCALHOST.into())
    }

    /// An anonymous client whose connections come from `address` (any of 127.0.0.0/8 on
    /// Linux): another machine, as far as the server's per-address rules can tell.
    pub fn anonymous_from(&self, address: std::net::IpAddr) -> Client {
        let mut builder = reqwest::Client::builder().local_address(address);
        if let Some(pem) = &self.certificate_pem {
            builder = builder
                .use_rustls_tls()
                .add_root_certificate(reqwest::Certificate::from_pem(pem).unwrap());
        }
        Client {
            http: builder.build().unwrap(),
            base: self.address.clone(),
            cookie: None,
            settled: Some(self.settled.clone()),
        }
    }

    /// Creates a user directly in the database (the admin API is a later step).
    pub async fn create_user(&self, username: &str, role: Role) {
        db::users::create(
            &self.pool,
            &Username::parse(username).unwrap(),
            role,
            &exoarm_server::auth::password::hash(&Password::parse(PASSWORD).unwrap()).unwrap(),
        )
        .await
        .expect("user created");
    }

    /// A client logged in as a new user with `role`.
    pub async fn logged_in(&self, role: Role) -> Client {
        let username = format!("{}-{}", role.as_str(), rand_suffix());
        self.create_user(&username, role).await;
        let mut client = self.anonymous();
        let response = client.login(&username, PASSWORD).await;
        assert_eq!(response.status(), StatusCode::OK, "login as {username}");
        client
    }

    pub async fn therapist(&self) -> Client {
        self.logged_in(Role::Therapist).await
    }

    /// Stores `sessions` weekly demo sessions of demo patient `demo` (an index into
    /// `exoarm_server::demo::PATIENTS`) for `patient_id`: [`Self::seed_sessions_of`].
    pub async fn seed_demo_sessions(
        &self,
        patient_id: &str,
        demo: usize,
        sessions: u32,
    ) -> exoarm_server::demo::SeededPatient {
        self.seed_sessions_of(patient_id, &exoarm_server::demo::PATIENTS[demo], sessions)
            .await
    }

    /// Stores `sessions` weekly sessions of `demo` (any demo patient, e.g. one that does not
    /// recover) for `patient_id`, through the same code path as `exoarm demo seed` (headless
    /// simulator, the telemetry recorder), the first on 2026-01-05. Returns what was stored.
    pub async fn seed_sessions_of(
        &self,
        patient_id: &str,
        demo: &exoarm_server::demo::DemoPatient,
        sessions: u32,
    ) -> exoarm_server::demo::SeededPatient {
        use exoarm_server::demo::{DemoPlan, seed_sessions};
        use exoarm_server::telemetry::recorder::Recorder;
        let username = format!("seeder-{}", rand_suffix());
        self.create_user(&username, Role::Therapist).await;
        let user = db::users::by_username(&self.pool, &username)
            .await
            .unwrap()
            .expect("the seeding user exists");
        let plan = DemoPlan {
            weeks: sessions,
            sessions_per_week: 1,
            start: exoarm_server::time_fmt::parse_rfc3339("2026-01-05T00:00:00Z").unwrap(),
            seed: 7,
            // The measured exercises only: the report tests read their trends, not hours of
            // elbow training.
            exercise_minutes: (0.0, 0.0),
        };
        let (recorder, writer) = Recorder::spawn(self.pool.clone());
        let seeded = seed_sessions(&self.pool, &recorder, patient_id, &user.id, demo, &plan, 0)
            .await
            .expect("demo sessions are seeded");
        drop(recorder);
        writer.await.expect("the recorder finishes");
        seeded
    }
}

fn rand_suffix() -> String {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    format!("{}", N.fetch_add(1, Ordering::Relaxed))
}

impl Client {
    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    fn with_cookie(&self, rb: reqwest::RequestBuilder) -> reqwest::RequestBuilder {
        match &self.cookie {
            Some(c) => rb.header(reqwest::header::COOKIE, c),
            None => rb,
        }
    }

    pub async fn get(&self, path: &str) -> reqwest::Response {
        self.with_cookie(self.http.get(self.url(path)))
            .send()
            .await
            .expect("request sent")
    }

    pub async fn post(&self, path: &str, body: &Value) -> reqwest::Response {
        self.with_cookie(self.http.post(self.url(path)).json(body))
            .send()
            .await
            .expect("request sent")
    }

    /// Any method, an optional JSON body and extra headers (e.g. `Origin`).
    pub async fn send(
        &self,
        method: reqwest::Method,
        path: &str,
        body: Option<&Value>,
        headers: &[(&str, &str)],
    ) -> reqwest::Response {
        let mut rb = self.with_cookie(self.http.request(method, self.url(path)));
        if let Some(b) = body {
            rb = rb.json(b);
        }
        for (k, v) in headers {
            rb = rb.header(*k, *v);
        }
        rb.send().await.expect("request sent")
    }

    pub async fn post_empty(&self, path: &str) -> reqwest::Response {
        self.with_cookie(self.http.post(self.url(path)))
            .send()
            .await
            .expect("request sent")
    }

    pub async fn login(&mut self, username: &str, password: &str) -> reqwest::Response {
        let response = self
            .http
            .post(self.url("/api/v1/auth/login"))
            .json(&json!({"username": username, "password": password}))
            .send()
            .await
            .expect("request sent");
        if let Some(set_cookie) = response.headers().get(reqwest::header::SET_COOKIE) {
            let pair = set_cookie
                .to_str()
                .unwrap()
                .split(';')
                .next()
                .unwrap()
                .to_owned();
            self.cookie = Some(pair);
        }
        response
    }

    pub async fn create_patient(&self, body: &Value) -> reqwest::Response {
        self.post("/api/v1/patients", body).await
    }

    pub async fn new_patient(&self) -> String {
        let r = self
            .create_patient(&json!({"display_name": "Test Patient", "affected_side": "left"}))
            .await;
        assert_eq!(r.status(), StatusCode::CREATED);
        body(r).await["id"].as_str().unwrap().to_owned()
    }

    pub async fn devices(&self) -> Vec<Value> {
        let r = self.get("/api/v1/devices").await;
        assert_eq!(r.status(), StatusCode::OK);
        body(r).await.as_array().unwrap().clone()
    }

    pub async fn device(&self, id: &str) -> Value {
        let r = self.get(&format!("/api/v1/devices/{id}")).await;
        assert_eq!(r.status(), StatusCode::OK);
        body(r).await
    }

    /// The id of the first device of `model`.
    pub async fn device_of(&self, model: &str) -> String {
        self.devices()
            .await
            .iter()
            .find(|d| d["model"] == model)
            .and_then(|d| d["id"].as_str())
            .expect("a device of that model")
            .to_owned()
    }

    pub async fn open_session(&self, patient_id: &str, device_id: &str) -> reqwest::Response {
        self.post(
            "/api/v1/sessions",
            &json!({"patient_id": patient_id, "device_id": device_id}),
        )
        .await
    }

    /// A new patient and an open session on the AssistOn-Arm: (session id, device id).
    pub async fn new_session(&self) -> (String, String) {
        let patient = self.new_patient().await;
        let device = self.device_of("assiston_arm").await;
        let r = self.open_session(&patient, &device).await;
        assert_eq!(r.status(), StatusCode::CREATED);
        (body(r).await["id"].as_str().unwrap().to_owned(), device)
    }

    /// Starts an exercise, once the device's simulated patient has settled.
    pub async fn start_exercise(&self, session_id: &str, body: &Value) -> reqwest::Response {
        if let Some(mut settled) = self.settled.clone() {
            // An error means the app has stopped: let the request show what happens.
            let _ = settled.wait_for(|s| *s).await;
        }
        self.post(&format!("/api/v1/sessions/{session_id}/exercises"), body)
            .await
    }

    pub async fn session(&self, session_id: &str) -> Value {
        let r = self.get(&format!("/api/v1/sessions/{session_id}")).await;
        assert_eq!(r.status(), StatusCode::OK);
        body(r).await
    }

    /// Polls until the exercise has ended (completed, stopped, aborted); returns it.
    pub async fn wait_exercise_ended(
        &self,
        session_id: &str,
        exercise_id: &str,
        timeout: Duration,
    ) -> Value {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let s = self.session(session_id).await;
            let e = s["exercises"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["id"] == exercise_id)
                .cloned()
                .expect("the exercise is listed");
            if matches!(
                e["state"].as_str(),
                Some("completed" | "stopped" | "aborted")
            ) {
                return e;
            }
            assert!(
                tokio::time::Instant::now() < deadline,
                "exercise still {} after {timeout:?}",
                e["state"]
            );
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }

    /// `GET /patients/{id}/report` with `query` (e.g. `format=pdf`).
    pub async fn report(&self, patient_id: &str, query: &str) -> reqwest::Response {
        self.get(&format!("/api/v1/patients/{patient_id}/report?{query}"))
            .await
    }

    /// `GET /patients/{id}/progress` with `query`, asserting 200.
    pub async fn progress(&self, patient_id: &str, query: &str) -> Value {
        let r = self
            .get(&format!("/api/v1/patients/{patient_id}/progress?{query}"))
            .await;
        assert_eq!(r.status(), StatusCode::OK);
        body(r).await
    }

    pub async fn telemetry_csv(&self, session_id: &str, exercise_id: &str) -> reqwest::Response {
        self.get(&format!(
            "/api/v1/sessions/{session_id}/exercises/{exercise_id}/telemetry.csv"
        ))
        .await
    }

    /// Opens the telemetry WebSocket of a device with this client's cookie.
    pub async fn telemetry_ws(&self, device_id: &str, rate_hz: u32) -> Ws {
        use tokio_tungstenite::tungstenite::client::IntoClientRequest;
        let url = format!(
            "{}/api/v1/devices/{device_id}/telemetry?rate_hz={rate_hz}",
            self.base.replacen("http", "ws", 1)
        );
        let mut request = url.into_client_request().unwrap();
        if let Some(c) = &self.cookie {
            request.headers_mut().insert("cookie", c.parse().unwrap());
        }
        let (stream, _) = tokio_tungstenite::connect_async(request)
            .await
            .expect("WebSocket connects");
        Ws { stream }
    }
}

pub struct Ws {
    stream: tokio_tungstenite::WebSocketStream<
        tokio_tungstenite::MaybeTlsStream<tokio::net::TcpStream>,
    >,
}

impl Ws {
    /// The next JSON text message, within `timeout`.
    pub async fn next_json(&mut self, timeout: Duration) -> Value {
        use futures_util::StreamExt;
        use tokio_tungstenite::tungstenite::Message;
        loop {
            let msg = tokio::time::timeout(timeout, self.stream.next())
                .await
                .expect("a WebSocket message in time")
                .expect("the stream is open")
                .expect("a valid frame");
            if let Message::Text(t) = msg {
                return serde_json::from_str(&t).expect("JSON text");
            }
        }
    }

    /// The next message of `type`.
    pub async fn next_of_type(&mut self, kind: &str, timeout: Duration) -> Value {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            let v = self.next_json(left).await;
            if v["type"] == kind {
                return v;
            }
        }
    }

    /// Every JSON text message that arrives within `d` (none is an empty list, not a panic).
    pub async fn drain_for(&mut self, d: Duration) -> Vec<Value> {
        use futures_util::StreamExt;
        use tokio_tungstenite::tungstenite::Message;
        let deadline = tokio::time::Instant::now() + d;
        let mut out = Vec::new();
        while let Ok(Some(Ok(msg))) = tokio::time::timeout_at(deadline, self.stream.next()).await {
            if let Message::Text(t) = msg {
                out.push(serde_json::from_str(&t).expect("JSON text"));
            }
        }
        out
    }

    /// Waits (at most `timeout`) for the server to close the socket: its close code, or
    /// `None` if it is still open then.
    pub async fn closed_within(&mut self, timeout: Duration) -> Option<u16> {
        use futures_util::StreamExt;
        use tokio_tungstenite::tungstenite::Message;
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            match tokio::time::timeout_at(deadline, self.stream.next()).await {
                Err(_) => return None,
                Ok(Some(Ok(Message::Close(frame)))) => {
                    return Some(frame.map_or(1005, |f| u16::from(f.code)));
                }
                Ok(None | Some(Err(_))) => return Some(1006),
                Ok(Some(Ok(_))) => {}
            }
        }
    }

    pub async fn send_json(&mut self, v: &Value) {
        use futures_util::SinkExt;
        self.stream
            .send(tokio_tungstenite::tungstenite::Message::Text(
                v.to_string().into(),
            ))
            .await
            .expect("sent");
    }
}

pub async fn body(r: reqwest::Response) -> Value {
    let text = r.text().await.expect("a body");
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("JSON body ({e}): {text}"))
}

/// Asserts a problem+json response with `status` and returns its body.
pub async fn problem(r: reqwest::Response, status: StatusCode) -> Value {
    assert_eq!(r.status(), status);
    let ct = r
        .headers()
        .get("content-type")
        .unwrap()
        .to_str()
        .unwrap()
        .to_owned();
    assert_eq!(ct, "application/problem+json");
    let v = body(r).await;
    assert_eq!(v["status"], status.as_u16());
    assert!(v["detail"].as_str().is_some_and(|d| !d.is_empty()));
    v
}

/// The field names of a validation problem.
pub fn problem_fields(v: &Value) -> Vec<String> {
    v["errors"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|e| e["field"].as_str().unwrap().to_owned())
                .collect()
        })
        .unwrap_or_default()
}
