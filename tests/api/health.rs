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

/// The refusals the server makes for every operation are in the document (Schemathesis checks
/// each response against it): a JSON body can be missing or malformed (400), too large (413)
/// or of another media type (415), or well-formed but invalid (422); every error is
/// problem+json, and so documented.
#[tokio::test]
async fn the_openapi_document_lists_every_refusal_as_problem_json() {
    let app = spawn_app().await;
    let doc = body(app.anonymous().get("/api/v1/openapi.json").await).await;
    let mut wrong = Vec::new();
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            if method == "parameters" {
                continue;
            }
            let responses = op["responses"].as_object().unwrap();
            if op.get("requestBody").is_some() {
                for code in ["400", "413", "415", "422"] {
                    if !responses.contains_key(code) {
                        wrong.push(format!("{method} {path}: no {code}"));
                    }
                }
            }
            for (code, response) in responses {
                let error = code.starts_with('4') || code.starts_with('5');
                if error
                    && response["content"]
                        .get("application/problem+json")
                        .is_none()
                {
                    wrong.push(format!("{method} {path}: {code} is not problem+json"));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
    let ws = &doc["paths"]["/devices/{id}/telemetry"]["get"]["responses"];
    for code in ["101", "400", "401", "404", "422", "426"] {
        assert!(
            ws.get(code).is_some(),
            "the telemetry WebSocket documents {code}"
        );
    }
}
