use reqwest::StatusCode;

use crate::helpers::{body, spawn_app};

#[tokio::test]
async fn health_answers_without_auth() {
    let app = spawn_app().await;
    let r = app.anonymous().get("/health").await;
    assert_eq!(r.status(), StatusCode::OK);
    let v = body(r).await;
    assert_eq!(v["status"], "ok");
    assert!(v["version"].as_str().is_some_and(|s| !s.is_empty()));
}

#[tokio::test]
async fn the_dashboard_is_served_at_the_root_with_security_headers() {
    let app = spawn_app().await;
    let r = app.anonymous().get("/").await;
    assert_eq!(r.status(), StatusCode::OK);
    let csp = r.headers()["content-security-policy"]
        .to_str()
        .unwrap()
        .to_owned();
    assert!(csp.contains("script-src 'self'") && csp.contains("frame-ancestors 'none'"));
    assert_eq!(r.headers()["x-content-type-options"], "nosniff");
    let html = r.text().await.unwrap();
    assert!(html.contains("<html"), "the page is HTML");
    let js = app.anonymous().get("/vendor/uplot/uPlot.esm.js").await;
    assert_eq!(js.status(), StatusCode::OK);
    assert!(
        js.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/javascript")
    );
    let missing = app.anonymous().get("/no/such/file.js").await;
    assert_eq!(missing.status(), StatusCode::NOT_FOUND);
}

#[tokio::test]
async fn the_openapi_document_names_every_contract_path() {
    let app = spawn_app().await;
    let r = app.anonymous().get("/api/v1/openapi.json").await;
    assert_eq!(r.status(), StatusCode::OK);
    let doc = body(r).await;
    assert_eq!(doc["openapi"], "3.1.0");
    for path in [
        "/auth/login",
        "/auth/logout",
        "/auth/me",
        "/devices",
        "/devices/{id}",
        "/devices/{id}/estop",
        "/devices/{id}/reset",
        "/devices/{id}/loop",
        "/devices/{id}/exercises",
        "/devices/{id}/telemetry",
        "/patients",
        "/patients/{id}",
        "/sessions",
        "/sessions/{id}",
        "/sessions/{id}/close",
        "/sessions/{id}/exercises",
        "/sessions/{id}/exercises/{eid}/pause",
        "/sessions/{id}/exercises/{eid}/resume",
        "/sessions/{id}/exercises/{eid}/stop",
        "/sessions/{id}/exercises/{eid}/telemetry.csv",
        "/kinematics/rrp3/inverse",
        "/kinematics/rrp3/forward",
        "/kinematics/rrp3/jacobian",
        "/kinematics/schmidt/forward",
        "/kinematics/wrist/forward",
        "/kinematics/arm/forward",
        "/kinematics/arm/inverse",
        "/kinematics/arm/jacobian",
        "/kinematics/oc5/inverse",
        "/simulations",
        "/simulations/{id}/telemetry.csv",
        "/patients/{id}/progress",
        "/patients/{id}/report",
    ] {
        assert!(doc["paths"].get(path).is_some(), "{path} is described");
    }
}
