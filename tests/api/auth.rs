use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::{PASSWORD, body, problem, spawn_app};

#[tokio::test]
async fn login_with_the_right_password_sets_an_http_only_cookie() {
    let app = spawn_app().await;
    app.create_user("anna", Role::Therapist).await;
    let mut client = app.anonymous();

    let r = client.login("anna", PASSWORD).await;

    assert_eq!(r.status(), StatusCode::OK);
    let cookie = r.headers()["set-cookie"].to_str().unwrap().to_owned();
    assert!(
        cookie.contains("HttpOnly") && cookie.contains("SameSite=Strict"),
        "{cookie}"
    );
    let v = body(r).await;
    assert_eq!(v["user"]["username"], "anna");
    assert_eq!(v["user"]["role"], "therapist");
    let me = body(client.get("/api/v1/auth/me").await).await;
    assert_eq!(me["username"], "anna");
}

#[tokio::test]
async fn login_with_a_wrong_password_or_unknown_user_is_401() {
    let app = spawn_app().await;
    app.create_user("anna", Role::Therapist).await;
    let mut client = app.anonymous();

    let wrong = client.login("anna", "not the password at all").await;
    problem(wrong, StatusCode::UNAUTHORIZED).await;
    let unknown = client.login("nobody", PASSWORD).await;
    problem(unknown, StatusCode::UNAUTHORIZED).await;
    assert!(client.cookie.is_none());
}

#[tokio::test]
async fn the_bootstrap_admin_can_log_in_with_the_printed_password() {
    let app = spawn_app().await;
    let password = app
        .admin_password
        .clone()
        .expect("a fresh database creates admin");
    let mut client = app.anonymous();
    let r = client.login("admin", &password).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["user"]["role"], "admin");
}

#[tokio::test]
async fn api_endpoints_need_a_session_cookie() {
    let app = spawn_app().await;
    let anon = app.anonymous();
    for path in [
        "/api/v1/auth/me",
        "/api/v1/devices",
        "/api/v1/patients",
        "/api/v1/devices/assiston-arm-1/loop",
    ] {
        problem(anon.get(path).await, StatusCode::UNAUTHORIZED).await;
    }
    let r = anon
        .post(
            "/api/v1/patients",
            &json!({"display_name": "X", "affected_side": "left"}),
        )
        .await;
    problem(r, StatusCode::UNAUTHORIZED).await;
    let r = anon
        .post_empty("/api/v1/devices/assiston-arm-1/estop")
        .await;
    problem(r, StatusCode::UNAUTHORIZED).await;
}

#[tokio::test]
async fn logout_revokes_the_session_server_side() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    assert_eq!(client.get("/api/v1/auth/me").await.status(), StatusCode::OK);

    let r = client.post_empty("/api/v1/auth/logout").await;

    assert_eq!(r.status(), StatusCode::NO_CONTENT);
    // The old cookie value no longer opens anything.
    problem(
        client.get("/api/v1/auth/me").await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
}

#[tokio::test]
async fn a_login_body_without_a_password_is_422_naming_it() {
    let app = spawn_app().await;
    let r = app
        .anonymous()
        .post("/api/v1/auth/login", &json!({"username": "anna"}))
        .await;
    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(crate::helpers::problem_fields(&v), ["password"]);
}
