//! Access control (OWASP ASVS level 2): admin user management, login throttling, same-origin
//! checks, security headers and the audit log.

use std::time::Duration;

use exoarm_server::domain::Role;
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{PASSWORD, body, problem, problem_fields, spawn_app};

const NEW_PASSWORD: &str = "another long passphrase";

#[tokio::test]
async fn an_admin_creates_a_user_who_can_then_log_in_with_that_role() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let r = admin
        .post(
            "/api/v1/users",
            &json!({"username": "nora.k", "role": "clinician", "password": NEW_PASSWORD}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let user = body(r).await;
    assert_eq!(user["role"], "clinician");
    assert_eq!(user["disabled"], false);
    assert!(
        user.get("password_hash").is_none(),
        "never the hash: {user}"
    );

    let mut nora = app.anonymous();
    assert_eq!(
        nora.login("nora.k", NEW_PASSWORD).await.status(),
        StatusCode::OK
    );
    assert_eq!(
        body(nora.get("/api/v1/auth/me").await).await["role"],
        "clinician"
    );

    let list = body(admin.get("/api/v1/users").await).await;
    let names: Vec<&str> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|u| u["username"].as_str().unwrap())
        .collect();
    assert!(
        names.contains(&"nora.k") && names.contains(&"admin"),
        "{names:?}"
    );

    let again = admin
        .post(
            "/api/v1/users",
            &json!({"username": "nora.k", "role": "therapist", "password": NEW_PASSWORD}),
        )
        .await;
    assert_eq!(again.status(), StatusCode::CONFLICT);
}

#[tokio::test]
async fn bad_user_fields_are_named_and_create_nothing() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let r = admin
        .post(
            "/api/v1/users",
            &json!({"username": "x y", "role": "root", "password": "short"}),
        )
        .await;
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&p), ["username", "role", "password"]);
    let list = body(admin.get("/api/v1/users").await).await;
    assert_eq!(
        list.as_array().unwrap().len(),
        2,
        "bootstrap admin + this admin: {list}"
    );
}

#[tokio::test]
async fn only_admins_manage_users_and_read_the_audit_log() {
    let app = spawn_app().await;
    for role in [Role::Therapist, Role::Clinician] {
        let c = app.logged_in(role).await;
        for path in ["/api/v1/users", "/api/v1/audit"] {
            assert_eq!(
                c.get(path).await.status(),
                StatusCode::FORBIDDEN,
                "{role:?} {path}"
            );
        }
        let r = c
            .post(
                "/api/v1/users",
                &json!({"username": "sneaky", "role": "admin", "password": NEW_PASSWORD}),
            )
            .await;
        assert_eq!(r.status(), StatusCode::FORBIDDEN);
    }
    let anon = app.anonymous();
    assert_eq!(
        anon.get("/api/v1/users").await.status(),
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        anon.get("/api/v1/audit").await.status(),
        StatusCode::UNAUTHORIZED
    );
}

async fn user_id(admin: &crate::helpers::Client, username: &str) -> String {
    let list = body(admin.get("/api/v1/users").await).await;
    list.as_array()
        .unwrap()
        .iter()
        .find(|u| u["username"] == username)
        .unwrap_or_else(|| panic!("{username} in {list}"))["id"]
        .as_str()
        .unwrap()
        .to_owned()
}

#[tokio::test]
async fn disabling_a_user_ends_their_sessions_and_their_logins() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    app.create_user("tom.t", Role::Therapist).await;
    let mut tom = app.anonymous();
    assert_eq!(tom.login("tom.t", PASSWORD).await.status(), StatusCode::OK);
    let id = user_id(&admin, "tom.t").await;

    let r = admin
        .send(
            Method::PATCH,
            &format!("/api/v1/users/{id}"),
            Some(&json!({"disabled": true})),
            &[],
        )
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["disabled"], true);
    assert_eq!(
        tom.get("/api/v1/auth/me").await.status(),
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        app.anonymous().login("tom.t", PASSWORD).await.status(),
        StatusCode::UNAUTHORIZED
    );

    let r = admin
        .send(
            Method::PATCH,
            &format!("/api/v1/users/{id}"),
            Some(&json!({"disabled": false, "role": "clinician"})),
            &[],
        )
        .await;
    assert_eq!(body(r).await["role"], "clinician");
    let mut tom = app.anonymous();
    assert_eq!(tom.login("tom.t", PASSWORD).await.status(), StatusCode::OK);
    let p = problem(
        tom.post(
            "/api/v1/patients",
            &json!({"display_name": "X", "affected_side": "left"}),
        )
        .await,
        StatusCode::FORBIDDEN,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("clinician"), "{p}");

    let bad = admin
        .send(
            Method::PATCH,
            &format!("/api/v1/users/{id}"),
            Some(&json!({"password": "x"})),
            &[],
        )
        .await;
    assert_eq!(
        problem_fields(&problem(bad, StatusCode::UNPROCESSABLE_ENTITY).await),
        ["password"]
    );
    let missing = admin
        .send(
            Method::PATCH,
            "/api/v1/users/usr_nobody",
            Some(&json!({"disabled": true})),
            &[],
        )
        .await;
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn a_password_reset_revokes_old_sessions_and_the_old_password() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    app.create_user("rita.r", Role::Therapist).await;
    let mut rita = app.anonymous();
    rita.login("rita.r", PASSWORD).await;
    let id = user_id(&admin, "rita.r").await;

    let short = admin
        .post(
            &format!("/api/v1/users/{id}/password"),
            &json!({"password": "eleven char"}),
        )
        .await;
    let p = problem(short, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(
        p["errors"][0]["message"].as_str().unwrap().contains("12"),
        "{p}"
    );
    assert_eq!(
        rita.get("/api/v1/auth/me").await.status(),
        StatusCode::OK,
        "a refused reset changes nothing"
    );

    let r = admin
        .post(
            &format!("/api/v1/users/{id}/password"),
            &json!({"password": NEW_PASSWORD}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::NO_CONTENT);
    assert_eq!(
        rita.get("/api/v1/auth/me").await.status(),
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        app.anonymous().login("rita.r", PASSWORD).await.status(),
        StatusCode::UNAUTHORIZED
    );
    assert_eq!(
        app.anonymous().login("rita.r", NEW_PASSWORD).await.status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn the_last_enabled_admin_cannot_be_disabled_or_demoted() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let me = body(admin.get("/api/v1/auth/me").await).await;
    let my_id = me["id"].as_str().unwrap().to_owned();
    let bootstrap = user_id(&admin, "admin").await;
    // Two admins: the bootstrap one may go.
    let r = admin
        .send(
            Method::PATCH,
            &format!("/api/v1/users/{bootstrap}"),
            Some(&json!({"disabled": true})),
            &[],
        )
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    for change in [json!({"disabled": true}), json!({"role": "therapist"})] {
        let r = admin
            .send(
                Method::PATCH,
                &format!("/api/v1/users/{my_id}"),
                Some(&change),
                &[],
            )
            .await;
        assert_eq!(r.status(), StatusCode::CONFLICT, "{change}");
    }
    assert_eq!(
        body(admin.get("/api/v1/auth/me").await).await["role"],
        "admin"
    );
}

#[tokio::test]
async fn repeated_failed_logins_are_throttled_per_account_even_with_the_right_password() {
    let app = spawn_app().await;
    app.create_user("lena.l", Role::Therapist).await;
    app.create_user("omar.o", Role::Therapist).await;
    for i in 0..5 {
        let r = app.anonymous().login("lena.l", "wrong password here").await;
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED, "failure {i}");
    }
    let r = app.anonymous().login("lena.l", PASSWORD).await;
    assert_eq!(r.status(), StatusCode::TOO_MANY_REQUESTS);
    let retry: u64 = r.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!((800..=900).contains(&retry), "retry after {retry} s");
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    // Another account from the same address is not locked by five failures.
    assert_eq!(
        app.anonymous().login("omar.o", PASSWORD).await.status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn simultaneous_guesses_are_counted_before_any_password_is_checked() {
    let app = spawn_app().await;
    app.create_user("lena.l", Role::Therapist).await;
    let guesses = (0..200).map(|_| {
        let client = app.anonymous();
        async move {
            client
                .clone()
                .login("lena.l", "wrong password here")
                .await
                .status()
        }
    });
    let statuses = futures_util::future::join_all(guesses).await;
    let checked = statuses
        .iter()
        .filter(|s| **s == StatusCode::UNAUTHORIZED)
        .count();
    // Five reach the password check; the rest are refused before it (429), or find the
    // bounded password pool full (503).
    assert!(checked <= 5, "{checked} passwords checked");
    assert!(
        statuses
            .iter()
            .all(|s| [401, 429, 503].contains(&s.as_u16())),
        "{statuses:?}"
    );
}

#[tokio::test]
async fn a_lock_out_holds_for_the_guessing_address_not_for_the_owner_and_an_admin_lifts_it() {
    let app = spawn_app().await;
    app.create_user("lena.l", Role::Therapist).await;
    let guesser: std::net::IpAddr = "127.0.0.7".parse().unwrap();
    for _ in 0..5 {
        let r = app
            .anonymous_from(guesser)
            .login("lena.l", "wrong password here")
            .await;
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED);
    }
    let r = app.anonymous_from(guesser).login("lena.l", PASSWORD).await;
    assert_eq!(r.status(), StatusCode::TOO_MANY_REQUESTS);
    // The owner, from her own tablet, is not locked out by somebody else's guesses.
    assert_eq!(
        app.anonymous().login("lena.l", PASSWORD).await.status(),
        StatusCode::OK
    );
    // An admin's password reset lifts the lock-out everywhere.
    let admin = app.logged_in(Role::Admin).await;
    let users = body(admin.get("/api/v1/users").await).await;
    let id = users
        .as_array()
        .unwrap()
        .iter()
        .find(|u| u["username"] == "lena.l")
        .unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let new_password = "another long password for lena";
    let r = admin
        .post(
            &format!("/api/v1/users/{id}/password"),
            &json!({"password": new_password}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::NO_CONTENT);
    assert_eq!(
        app.anonymous_from(guesser)
            .login("lena.l", new_password)
            .await
            .status(),
        StatusCode::OK
    );
}

#[tokio::test]
async fn revoking_a_login_closes_its_websockets_within_a_second() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let device = admin.device_of("assiston_arm").await;
    // Logout.
    let gone = app.therapist().await;
    let mut ws = gone.telemetry_ws(&device, 10).await;
    assert_eq!(
        ws.closed_within(Duration::from_millis(700)).await,
        None,
        "open while valid"
    );
    let t0 = std::time::Instant::now();
    assert_eq!(gone.post_empty("/api/v1/auth/logout").await.status(), 204);
    assert_eq!(ws.closed_within(Duration::from_secs(1)).await, Some(4001));
    assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
    // An admin disables the account, or changes its role.
    for change in [json!({"disabled": true}), json!({"role": "clinician"})] {
        let user = app.therapist().await;
        let me = body(user.get("/api/v1/auth/me").await).await;
        let mut ws = user.telemetry_ws(&device, 10).await;
        let r = admin
            .send(
                Method::PATCH,
                &format!("/api/v1/users/{}", me["id"].as_str().unwrap()),
                Some(&change),
                &[],
            )
            .await;
        assert_eq!(r.status(), 200, "{change}");
        assert_eq!(
            ws.closed_within(Duration::from_secs(1)).await,
            Some(4001),
            "{change}"
        );
    }
}

#[tokio::test]
async fn long_paths_are_refused_before_the_audit_log_and_its_rows_stay_small() {
    let app = spawn_app().await;
    let rows = |app: &crate::helpers::TestApp| {
        let pool = app.pool.clone();
        async move {
            let (n, longest): (i64, Option<i64>) =
                sqlx::query_as("SELECT count(*), max(length(target)) FROM audit_log")
                    .fetch_one(&pool)
                    .await
                    .unwrap();
            (n, longest.unwrap_or(0))
        }
    };
    let before = rows(&app).await;
    let anonymous = app.anonymous();
    let huge = format!("/api/v1/patients/{}", "x".repeat(60_000));
    for _ in 0..20 {
        let r = anonymous.get(&huge).await;
        assert_eq!(r.status(), 414);
        assert_eq!(r.headers()["content-type"], "application/problem+json");
    }
    assert_eq!(rows(&app).await, before, "nothing audited");
    // Under the limit, an anonymous refusal is audited with its path cut short.
    let long = format!("/api/v1/patients/{}", "y".repeat(1500));
    assert_eq!(anonymous.get(&long).await.status(), 401);
    let (n, longest) = rows(&app).await;
    assert_eq!(n, before.0 + 1);
    assert!(longest <= 260, "{longest} characters");
    // A scripted anonymous client adds at most its budget of refusals a minute.
    for _ in 0..100 {
        assert_eq!(anonymous.get("/api/v1/patients").await.status(), 401);
    }
    let (after, _) = rows(&app).await;
    let limit = i64::from(exoarm_server::audit::MAX_ANONYMOUS_REFUSALS_PER_MINUTE);
    assert_eq!(after, n + limit - 1, "rows added by 100 refusals");
    // Another address has a budget of its own.
    let other = app.anonymous_from("127.0.0.5".parse().unwrap());
    assert_eq!(other.get("/api/v1/patients").await.status(), 401);
    assert_eq!(rows(&app).await.0, after + 1);
}

#[tokio::test]
async fn five_thousand_slow_connections_do_not_keep_the_operator_from_the_estop() {
    use tokio::io::AsyncWriteExt;
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let device = therapist.device_of("assiston_arm").await;
    let server: std::net::SocketAddr = app.address.trim_start_matches("http://").parse().unwrap();
    // An attacker's machine (another loopback address) opens 5 000 connections and trickles
    // a header line now and then, never finishing a request.
    let attacker: std::net::IpAddr = "127.0.0.9".parse().unwrap();
    let mut slow = exoarm_server::bench::open_slow_connections(server, attacker, 5000)
        .await
        .unwrap();
    for c in slow.iter_mut().take(300) {
        let _ = c.write_all(b"X-Slower: 1\r\n").await;
    }
    // The operator's tablet: a new connection, the E-STOP answered at once.
    let mut operator = therapist.clone();
    operator.http = reqwest::Client::builder().build().unwrap();
    let t0 = std::time::Instant::now();
    let r = operator
        .post_empty(&format!("/api/v1/devices/{device}/estop"))
        .await;
    let took = t0.elapsed();
    assert_eq!(r.status(), 200);
    println!("E-STOP behind {} slow connections: {took:?}", slow.len());
    assert!(took < Duration::from_millis(100), "E-STOP took {took:?}");
    assert_eq!(app.anonymous().get("/health").await.status(), 200);
    // The server closed what is over the attacker's address cap (it reads end of stream).
    tokio::time::sleep(Duration::from_millis(300)).await;
    let closed = exoarm_server::bench::closed_by_peer(&slow);
    assert!(
        closed >= slow.len() - exoarm_server::net::MAX_CONNECTIONS_PER_ADDRESS,
        "{closed} of {} closed",
        slow.len()
    );
    drop(slow);
}

#[tokio::test]
async fn usernames_differing_only_in_case_are_one_account() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let new_user =
        |name: &str| json!({"username": name, "role": "therapist", "password": PASSWORD});
    let r = admin.post("/api/v1/users", &new_user("Lena.L")).await;
    assert_eq!(
        r.status(),
        StatusCode::CREATED,
        "{}",
        r.text().await.unwrap()
    );
    for twin in ["lena.l", "LENA.L"] {
        let r = admin.post("/api/v1/users", &new_user(twin)).await;
        assert_eq!(r.status(), StatusCode::CONFLICT, "{twin}");
    }
    let mut c = app.anonymous();
    let r = c.login("LENA.l", PASSWORD).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["user"]["username"], "Lena.L");
}

#[tokio::test]
async fn one_address_failing_on_many_accounts_is_throttled() {
    let app = spawn_app().await;
    app.create_user("lena.l", Role::Therapist).await;
    for i in 0..20 {
        let r = app
            .anonymous()
            .login(&format!("guess{i}"), "wrong password here")
            .await;
        assert_eq!(r.status(), StatusCode::UNAUTHORIZED, "failure {i}");
    }
    let r = app.anonymous().login("lena.l", PASSWORD).await;
    assert_eq!(r.status(), StatusCode::TOO_MANY_REQUESTS);
}

#[tokio::test]
async fn state_changing_requests_from_another_origin_are_refused_and_change_nothing() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let patient = json!({"display_name": "Cross Site", "affected_side": "left"});
    for headers in [
        vec![("Origin", "https://evil.example")],
        vec![("Origin", "null")],
        vec![("Sec-Fetch-Site", "cross-site")],
        vec![
            ("Sec-Fetch-Site", "cross-site"),
            ("Origin", "https://evil.example"),
        ],
    ] {
        let r = therapist
            .send(Method::POST, "/api/v1/patients", Some(&patient), &headers)
            .await;
        let p = problem(r, StatusCode::FORBIDDEN).await;
        assert!(
            p["detail"].as_str().unwrap().contains("cross-origin"),
            "{p}"
        );
    }
    let devices = therapist.devices().await;
    let device = devices[0]["id"].as_str().unwrap();
    let r = therapist
        .send(
            Method::POST,
            &format!("/api/v1/devices/{device}/estop"),
            None,
            &[("Origin", "https://evil.example")],
        )
        .await;
    assert_eq!(r.status(), StatusCode::FORBIDDEN);
    assert_ne!(therapist.device(device).await["state"], "estop");
    let list = body(therapist.get("/api/v1/patients").await).await;
    assert_eq!(
        list.as_array().unwrap().len(),
        0,
        "nothing was created: {list}"
    );

    // The server's own origin, and fetch metadata saying so, pass.
    let own = app.address.clone();
    let r = therapist
        .send(
            Method::POST,
            "/api/v1/patients",
            Some(&patient),
            &[("Origin", own.as_str())],
        )
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let r = therapist
        .send(
            Method::POST,
            "/api/v1/patients",
            Some(&patient),
            &[("Sec-Fetch-Site", "same-origin")],
        )
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
}

#[tokio::test]
async fn a_telemetry_websocket_from_another_origin_is_refused() {
    use tokio_tungstenite::tungstenite::client::IntoClientRequest;
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let device = therapist.devices().await[0]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    let url = format!(
        "ws://127.0.0.1:{}/api/v1/devices/{device}/telemetry?rate_hz=50",
        app.port
    );
    let connect = |origin: &'static str| {
        let mut request = url.clone().into_client_request().unwrap();
        request
            .headers_mut()
            .insert("cookie", therapist.cookie.clone().unwrap().parse().unwrap());
        request
            .headers_mut()
            .insert("origin", origin.parse().unwrap());
        tokio_tungstenite::connect_async(request)
    };
    match connect("https://evil.example").await {
        Err(tokio_tungstenite::tungstenite::Error::Http(r)) => {
            assert_eq!(r.status(), StatusCode::FORBIDDEN.as_u16())
        }
        other => panic!("expected a 403 handshake, got {:?}", other.map(|_| ())),
    }
    let own: &'static str = Box::leak(app.address.clone().into_boxed_str());
    assert!(
        connect(own).await.is_ok(),
        "the server's own origin connects"
    );
}

#[tokio::test]
async fn every_response_carries_the_security_headers() {
    let app = spawn_app().await;
    let anon = app.anonymous();
    for path in ["/", "/app.js", "/health", "/api/v1/devices"] {
        let r = anon.get(path).await;
        let h = r.headers();
        let csp = h["content-security-policy"].to_str().unwrap();
        assert!(csp.contains("frame-ancestors 'none'"), "{path}: {csp}");
        assert!(
            csp.contains("script-src 'self'") && !csp.contains("script-src 'self' 'unsafe-inline'"),
            "{path}: {csp}"
        );
        assert_eq!(h["x-content-type-options"], "nosniff", "{path}");
        assert_eq!(h["referrer-policy"], "no-referrer", "{path}");
    }
}

#[tokio::test]
async fn oversized_bodies_are_refused_before_any_handler() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let big = json!({"display_name": "x".repeat(300 * 1024), "affected_side": "left"});
    let r = therapist.post("/api/v1/patients", &big).await;
    problem(r, StatusCode::PAYLOAD_TOO_LARGE).await;

    // Without a Content-Length the limit is found while the body is read: 413 all the same.
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut tcp = tokio::net::TcpStream::connect(("127.0.0.1", app.port))
        .await
        .unwrap();
    let head = format!(
        "POST /api/v1/patients HTTP/1.1\r\nHost: 127.0.0.1\r\nCookie: {}\r\n\
         Content-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n",
        therapist.cookie.as_deref().unwrap()
    );
    tcp.write_all(head.as_bytes()).await.unwrap();
    let chunk = "x".repeat(64 * 1024);
    for _ in 0..5 {
        let framed = format!("{:x}\r\n{chunk}\r\n", chunk.len());
        if tcp.write_all(framed.as_bytes()).await.is_err() {
            break; // the server may answer and close before the last chunk
        }
    }
    let _ = tcp.write_all(b"0\r\n\r\n").await;
    let mut response = String::new();
    let _ = tcp.read_to_string(&mut response).await;
    assert!(response.starts_with("HTTP/1.1 413"), "{response}");
    assert!(
        response
            .to_ascii_lowercase()
            .contains("content-type: application/problem+json"),
        "{response}"
    );
}

/// A body that is not JSON is a 415 (it has content or names another media type), a missing
/// body a 400; neither reaches a handler.
#[tokio::test]
async fn a_body_of_another_media_type_is_415_and_a_missing_one_400() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let send = |content_type: Option<&'static str>, body: &'static str| {
        let mut rb = therapist
            .http
            .post(format!("{}/api/v1/patients", therapist.base))
            .header("cookie", therapist.cookie.clone().unwrap())
            .body(body);
        if let Some(ct) = content_type {
            rb = rb.header("content-type", ct);
        }
        rb.send()
    };
    let json = r#"{"display_name": "Ann", "affected_side": "left"}"#;
    for (ct, body) in [
        (Some("text/plain"), json),
        (None, json),
        (Some("text/plain"), ""),
    ] {
        let r = send(ct, body).await.unwrap();
        let p = problem(r, StatusCode::UNSUPPORTED_MEDIA_TYPE).await;
        assert!(
            p["detail"].as_str().unwrap().contains("application/json"),
            "{p}"
        );
    }
    problem(send(None, "").await.unwrap(), StatusCode::BAD_REQUEST).await;
    let r = send(Some("application/json; charset=utf-8"), json)
        .await
        .unwrap();
    assert_eq!(
        r.status(),
        StatusCode::CREATED,
        "JSON with a charset is JSON"
    );
    assert!(
        body(therapist.get("/api/v1/patients").await)
            .await
            .as_array()
            .unwrap()
            .len()
            == 1,
        "only the JSON body created a patient"
    );
}

/// The refusals axum and tower-http write themselves (405, a path that does not parse, an
/// unknown API path) are problem+json like every API error, headers kept.
#[tokio::test]
async fn every_api_error_is_problem_json() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let r = therapist
        .send(Method::DELETE, "/api/v1/devices", None, &[])
        .await;
    assert_eq!(r.headers()["allow"], "GET,HEAD");
    problem(r, StatusCode::METHOD_NOT_ALLOWED).await;
    problem(
        therapist.get("/api/v1/sessions/%FF").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    problem(
        therapist.get("/api/v1/no/such/thing").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    // Outside the API the dashboard's own 404 stays as it is.
    let r = therapist.get("/no/such/file.js").await;
    assert_eq!(r.status(), StatusCode::NOT_FOUND);
    assert_ne!(r.headers()["content-type"], "application/problem+json");
}

#[tokio::test]
async fn a_password_reset_takes_only_a_password_and_audit_parameters_once() {
    let app = spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    app.create_user("sami.s", Role::Therapist).await;
    let id = user_id(&admin, "sami.s").await;
    let p = problem(
        admin
            .post(
                &format!("/api/v1/users/{id}/password"),
                &json!({"password": NEW_PASSWORD, "role": "admin"}),
            )
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["role"]);
    assert_eq!(
        app.anonymous().login("sami.s", PASSWORD).await.status(),
        StatusCode::OK,
        "a refused reset changes nothing"
    );

    let p = problem(
        admin.get("/api/v1/audit?limit=5&limit=6").await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&p), ["limit"]);
    assert!(
        p["detail"].as_str().unwrap().contains("more than once"),
        "{p}"
    );
    let r = admin.get("/api/v1/audit?limit=5&action=auth.login").await;
    assert_eq!(r.status(), StatusCode::OK);
}

fn entries(v: &Value) -> &Vec<Value> {
    v["entries"].as_array().unwrap()
}

#[tokio::test]
async fn the_audit_log_records_logins_denials_patient_data_and_device_commands_never_secrets() {
    let app = spawn_app().await;
    let mut therapist = app.anonymous();
    app.create_user("ada.a", Role::Therapist).await;
    assert_eq!(
        app.anonymous()
            .login("ada.a", "not the password!")
            .await
            .status(),
        StatusCode::UNAUTHORIZED
    );
    therapist.login("ada.a", PASSWORD).await;
    let patient = therapist.new_patient().await;
    therapist.get(&format!("/api/v1/patients/{patient}")).await;
    let device = therapist.devices().await[0]["id"]
        .as_str()
        .unwrap()
        .to_owned();
    therapist
        .post_empty(&format!("/api/v1/devices/{device}/estop"))
        .await;
    let clinician = app.logged_in(Role::Clinician).await;
    clinician
        .post_empty(&format!("/api/v1/devices/{device}/reset"))
        .await;

    let admin = app.logged_in(Role::Admin).await;
    let log = body(admin.get("/api/v1/audit?limit=1000").await).await;
    let find = |action: &str, target_end: &str| -> Value {
        entries(&log)
            .iter()
            .find(|e| e["action"] == action && e["target"].as_str().unwrap().ends_with(target_end))
            .unwrap_or_else(|| panic!("{action} {target_end} in {log:#}"))
            .clone()
    };
    let failed = find("auth.login_failed", "/auth/login");
    assert_eq!(failed["username"], "ada.a");
    assert_eq!(failed["status"], 401);
    assert_eq!(failed["client"], "127.0.0.1");
    assert!(
        entries(&log)
            .iter()
            .any(|e| e["action"] == "auth.login" && e["username"] == "ada.a" && e["status"] == 200),
        "{log:#}"
    );
    let write = find("patient.write", "/patients");
    assert_eq!(
        (write["method"].as_str(), write["username"].as_str()),
        (Some("POST"), Some("ada.a"))
    );
    assert_eq!(
        find("patient.read", &format!("/patients/{patient}"))["role"],
        "therapist"
    );
    let estop = find("device.command", &format!("/devices/{device}/estop"));
    assert_eq!(estop["status"], 200);
    let denied = find("access.denied", &format!("/devices/{device}/reset"));
    assert_eq!(
        (denied["status"].as_i64(), denied["role"].as_str()),
        (Some(403), Some("clinician"))
    );
    assert!(
        entries(&log)
            .iter()
            .all(|e| e["at"].as_str().is_some_and(|t| t.ends_with('Z')))
    );

    let text = log.to_string();
    assert!(
        !text.contains(PASSWORD) && !text.contains("not the password!"),
        "no passwords"
    );
    let token = therapist
        .cookie
        .as_ref()
        .unwrap()
        .split_once('=')
        .unwrap()
        .1;
    assert!(!text.contains(token), "no session tokens");

    // Filters and paging.
    let only = body(admin.get("/api/v1/audit?action=device.command").await).await;
    assert!(!entries(&only).is_empty());
    assert!(
        entries(&only)
            .iter()
            .all(|e| e["action"] == "device.command")
    );
    let page = body(admin.get("/api/v1/audit?limit=2").await).await;
    assert_eq!(entries(&page).len(), 2);
    let before = page["next_before_id"].as_i64().unwrap();
    let next = body(
        admin
            .get(&format!("/api/v1/audit?limit=2&before_id={before}"))
            .await,
    )
    .await;
    assert!(
        entries(&next)
            .iter()
            .all(|e| e["id"].as_i64().unwrap() < before)
    );
    let bad = admin.get("/api/v1/audit?limit=0").await;
    assert_eq!(
        problem_fields(&problem(bad, StatusCode::UNPROCESSABLE_ENTITY).await),
        ["limit"]
    );
}
