//! HTTPS (issue 21): on a network address the server speaks TLS only, with a certificate it
//! generates once and keeps; plain HTTP on the same port is redirected; the session cookie is
//! `Secure`; the telemetry WebSocket works over TLS; a connection that never completes its
//! handshake is closed by the first request's deadline.

use std::sync::Arc;
use std::time::Duration;

use exoarm_server::domain::Role;
use reqwest::StatusCode;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::helpers::{body, spawn_app_tls};

#[tokio::test]
async fn https_serves_the_api_and_sets_a_secure_cookie() {
    let app = spawn_app_tls().await;
    assert!(app.address.starts_with("https://"), "{}", app.address);
    let health = app.anonymous().get("/health").await;
    assert_eq!(health.status(), StatusCode::OK);

    app.create_user("tara.tls", Role::Therapist).await;
    let mut client = app.anonymous();
    let login = client.login("tara.tls", crate::helpers::PASSWORD).await;
    assert_eq!(login.status(), StatusCode::OK);
    let cookie = login.headers()[reqwest::header::SET_COOKIE]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("; Secure"),
        "{cookie}"
    );
    let me = body(client.get("/api/v1/auth/me").await).await;
    assert_eq!(me["username"], "tara.tls");
    let logout = client.post_empty("/api/v1/auth/logout").await;
    let cleared = logout.headers()[reqwest::header::SET_COOKIE]
        .to_str()
        .unwrap();
    assert!(
        cleared.contains("Max-Age=0") && cleared.ends_with("; Secure"),
        "{cleared}"
    );
}

#[tokio::test]
async fn plain_http_on_the_tls_port_is_redirected_to_https() {
    let app = spawn_app_tls().await;
    let mut plain = TcpStream::connect(("127.0.0.1", app.port)).await.unwrap();
    let host = format!("127.0.0.1:{}", app.port);
    plain
        .write_all(format!("GET /health?probe=1 HTTP/1.1\r\nHost: {host}\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let mut answer = String::new();
    tokio::time::timeout(Duration::from_secs(5), plain.read_to_string(&mut answer))
        .await
        .expect("answered and closed")
        .unwrap();
    assert!(answer.starts_with("HTTP/1.1 308 "), "{answer}");
    assert!(
        answer.contains(&format!("\r\nLocation: https://{host}/health?probe=1\r\n")),
        "{answer}"
    );
    // Nothing but the redirect: no page, no cookie in clear.
    assert!(
        !answer.to_ascii_lowercase().contains("set-cookie"),
        "{answer}"
    );
}

#[tokio::test]
async fn the_generated_certificate_survives_a_restart() {
    let app = spawn_app_tls().await;
    let fingerprint = app.certificate_fingerprint.clone().unwrap();
    assert_eq!(fingerprint.split(':').count(), 32, "{fingerprint}");
    let pem = app.certificate_pem.clone().unwrap();
    let app = app.restart().await;
    assert_eq!(
        app.certificate_fingerprint.as_deref(),
        Some(fingerprint.as_str())
    );
    assert_eq!(app.certificate_pem.as_deref(), Some(pem.as_slice()));
    assert_eq!(
        app.anonymous().get("/health").await.status(),
        StatusCode::OK
    );
}

/// A TLS client that trusts only the app's certificate.
fn tls_connector(pem: &[u8]) -> tokio_rustls::TlsConnector {
    use rustls::pki_types::CertificateDer;
    use rustls::pki_types::pem::PemObject;
    let mut roots = rustls::RootCertStore::empty();
    for cert in CertificateDer::pem_slice_iter(pem) {
        roots.add(cert.unwrap()).unwrap();
    }
    #[allow(deprecated)] // ring's provider: see `net/certificate.rs`.
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    tokio_rustls::TlsConnector::from(Arc::new(config))
}

#[tokio::test]
async fn the_telemetry_websocket_streams_over_tls() {
    use futures_util::StreamExt;
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let app = spawn_app_tls().await;
    let therapist = app.therapist().await;
    let device = therapist.device_of("assiston_arm").await;
    let tcp = TcpStream::connect(("127.0.0.1", app.port)).await.unwrap();
    let name = rustls::pki_types::ServerName::try_from("127.0.0.1").unwrap();
    let tls = tls_connector(app.certificate_pem.as_deref().unwrap())
        .connect(name, tcp)
        .await
        .expect("the handshake verifies against the generated certificate");
    let mut request = format!(
        "wss://127.0.0.1:{}/api/v1/devices/{device}/telemetry?rate_hz=50",
        app.port
    )
    .into_client_request()
    .unwrap();
    request
        .headers_mut()
        .insert("cookie", therapist.cookie.clone().unwrap().parse().unwrap());
    let (mut ws, _) = tokio_tungstenite::client_async(request, tls)
        .await
        .expect("the WebSocket upgrades over TLS");
    let first = tokio::time::timeout(Duration::from_secs(5), async {
        loop {
            let message = ws.next().await.expect("open").expect("a frame");
            if let Ok(text) = message.to_text()
                && text.contains("\"telemetry\"")
            {
                return serde_json::from_str::<serde_json::Value>(text).unwrap();
            }
        }
    })
    .await
    .expect("telemetry within 5 s");
    assert!(!first["samples"].as_array().unwrap().is_empty(), "{first}");
}

#[tokio::test]
async fn a_connection_that_never_completes_its_handshake_is_closed_by_the_deadline() {
    let app = spawn_app_tls().await;
    let started = tokio::time::Instant::now();
    // A TLS record header, then silence: the handshake waits for the rest.
    let mut stalled = TcpStream::connect(("127.0.0.1", app.port)).await.unwrap();
    stalled.write_all(&[22, 3, 1, 0, 200]).await.unwrap();
    let mut buf = [0u8; 16];
    let read = tokio::time::timeout(Duration::from_secs(15), stalled.read(&mut buf))
        .await
        .expect("closed within 15 s");
    assert!(matches!(read, Ok(0) | Err(_)), "{read:?}");
    let waited = started.elapsed();
    let deadline = exoarm_server::net::HEADER_READ_TIMEOUT;
    assert!(
        waited >= deadline - Duration::from_millis(200)
            && waited < deadline + Duration::from_secs(3),
        "{waited:?}"
    );
    // Meanwhile (and after) the server answers others.
    assert_eq!(
        app.anonymous().get("/health").await.status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn serve_on_a_network_address_speaks_https_and_prints_its_fingerprint() {
    use crate::binary::Server;
    let dir = tempfile::tempdir().unwrap();
    let database = dir.path().join("exoarm.db");
    let log = dir.path().join("serve.log");
    let server = Server::start_with(&database, &log, &["--bind", "0.0.0.0:0"])
        .await
        .unwrap();
    assert!(
        server.base.starts_with("https://0.0.0.0:"),
        "{}",
        server.base
    );
    let printed = server.printed.join("\n");
    let fingerprint = server
        .printed
        .iter()
        .find_map(|l| l.strip_prefix("TLS certificate SHA-256 fingerprint: "))
        .unwrap_or_else(|| panic!("no fingerprint in {printed}"))
        .to_owned();
    assert_eq!(fingerprint.split(':').count(), 32, "{fingerprint}");
    assert!(
        printed.contains("generated a self-signed certificate"),
        "{printed}"
    );
    let cert = dir.path().join("tls/self-signed.crt");
    assert!(cert.is_file());
    server.terminate().await.unwrap();

    // The operator's own certificate instead (here: the one just generated, as files).
    let key = dir.path().join("tls/self-signed.key");
    let server = Server::start_with(
        &database,
        &log,
        &[
            "--bind",
            "0.0.0.0:0",
            "--tls-cert",
            cert.to_str().unwrap(),
            "--tls-key",
            key.to_str().unwrap(),
        ],
    )
    .await
    .unwrap();
    assert!(server.base.starts_with("https://"), "{}", server.base);
    let printed = server.printed.join("\n");
    assert!(
        printed.contains(&format!("fingerprint: {fingerprint}")),
        "{printed}"
    );
    assert!(printed.contains("TLS certificate: "), "{printed}");
    server.terminate().await.unwrap();
}
