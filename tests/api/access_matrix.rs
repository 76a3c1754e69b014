//! Deny by default: every operation of the OpenAPI document, called by each role
//! (anonymous, clinician, therapist, admin) with real ids, is refused (401/403) exactly
//! where the access table says so. The table must name every documented operation, and
//! the document must name every route the server's routers register — so a new route
//! without a decided access rule fails here.

use std::collections::BTreeSet;

use exoarm_server::domain::Role;
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{Client, body, spawn_app};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Access {
    /// No login needed.
    Public,
    /// Any logged-in role.
    AnyRole,
    /// Therapists and admins.
    Operator,
    /// Admins only.
    Admin,
}

/// Who may call what. `cheap = false`: the allowed roles' calls would run long work (every
/// characterization experiment), so only the refusals are checked.
const TABLE: &[(&str, &str, Access, bool)] = {
    use Access::*;
    &[
        ("POST", "/auth/login", Public, true),
        ("POST", "/auth/logout", Public, true),
        ("GET", "/auth/me", AnyRole, true),
        ("GET", "/openapi.json", Public, true),
        ("GET", "/devices", AnyRole, true),
        ("GET", "/devices/{id}", AnyRole, true),
        ("POST", "/devices/{id}/estop", Operator, true),
        ("POST", "/devices/{id}/reset", Operator, true),
        ("POST", "/devices/{id}/lower_to_rest", Operator, true),
        ("POST", "/devices/{id}/release", Operator, true),
        ("GET", "/devices/{id}/loop", AnyRole, true),
        ("GET", "/devices/{id}/exercises", AnyRole, true),
        ("POST", "/devices/{id}/kinematics/inverse", AnyRole, true),
        ("POST", "/devices/{id}/kinematics/forward", AnyRole, true),
        ("GET", "/devices/{id}/telemetry", AnyRole, true),
        ("GET", "/patients", AnyRole, true),
        ("POST", "/patients", Operator, true),
        ("GET", "/patients/{id}", AnyRole, true),
        ("PATCH", "/patients/{id}", Operator, true),
        ("GET", "/patients/{id}/sessions", AnyRole, true),
        ("GET", "/patients/{id}/progress", AnyRole, true),
        ("GET", "/patients/{id}/report", AnyRole, true),
        ("POST", "/sessions", Operator, true),
        ("GET", "/sessions/{id}", AnyRole, true),
        ("POST", "/sessions/{id}/close", Operator, true),
        ("POST", "/sessions/{id}/exercises", Operator, true),
        (
            "POST",
            "/sessions/{id}/exercises/{eid}/pause",
            Operator,
            true,
        ),
        (
            "POST",
            "/sessions/{id}/exercises/{eid}/resume",
            Operator,
            true,
        ),
        (
            "POST",
            "/sessions/{id}/exercises/{eid}/stop",
            Operator,
            true,
        ),
        (
            "GET",
            "/sessions/{id}/exercises/{eid}/telemetry.csv",
            AnyRole,
            true,
        ),
        ("POST", "/simulations", AnyRole, true),
        ("GET", "/simulations/{id}", AnyRole, true),
        ("GET", "/simulations/{id}/telemetry.csv", AnyRole, true),
        ("POST", "/characterization/{experiment}", AnyRole, false),
        ("GET", "/characterization/report", AnyRole, false),
        ("POST", "/kinematics/rrp3/inverse", AnyRole, true),
        ("POST", "/kinematics/rrp3/forward", AnyRole, true),
        ("POST", "/kinematics/rrp3/jacobian", AnyRole, true),
        ("POST", "/kinematics/rrp3/workspace", AnyRole, true),
        ("POST", "/kinematics/schmidt/forward", AnyRole, true),
        ("POST", "/kinematics/wrist/forward", AnyRole, true),
        ("POST", "/kinematics/arm/forward", AnyRole, true),
        ("POST", "/kinematics/arm/inverse", AnyRole, true),
        ("POST", "/kinematics/arm/jacobian", AnyRole, true),
        ("POST", "/kinematics/arm/workspace", AnyRole, true),
        ("POST", "/kinematics/oc5/inverse", AnyRole, true),
        ("POST", "/kinematics/oc5/workspace", AnyRole, true),
        ("GET", "/users", Admin, true),
        ("POST", "/users", Admin, true),
        ("PATCH", "/users/{id}", Admin, true),
        ("POST", "/users/{id}/password", Admin, true),
        ("GET", "/audit", Admin, true),
        ("GET", "/settings/retention", Admin, true),
        ("PATCH", "/settings/retention", Admin, true),
        ("POST", "/settings/retention/apply", Admin, true),
        ("GET", "/settings/safety", Admin, true),
        ("PATCH", "/settings/safety", Admin, true),
    ]
};

/// `(method, path)` of every operation in the OpenAPI document.
fn documented(doc: &Value) -> BTreeSet<(String, String)> {
    let mut ops = BTreeSet::new();
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for method in ["get", "post", "put", "patch", "delete"] {
            if item.get(method).is_some() {
                ops.insert((method.to_uppercase(), path.clone()));
            }
        }
    }
    ops
}

/// Every path literal passed to `.route(` in the server's routers (under `/api/v1`, so the
/// root-level health check and the dashboard's asset routes are left out).
fn registered_paths() -> BTreeSet<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../server/src/routes");
    let mut paths = BTreeSet::new();
    for entry in std::fs::read_dir(&dir).expect("the routes folder") {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if matches!(name.as_str(), "mod.rs" | "health.rs") || !name.ends_with(".rs") {
            continue;
        }
        let src = std::fs::read_to_string(&path).unwrap();
        let mut rest = src.as_str();
        while let Some(i) = rest.find(".route(") {
            rest = &rest[i + ".route(".len()..];
            let start = rest.find('"').unwrap() + 1;
            let end = start + rest[start..].find('"').unwrap();
            paths.insert(rest[start..end].to_owned());
            rest = &rest[end..];
        }
    }
    paths
}

struct Fixture {
    device: String,
    patient: String,
    session: String,
    exercise: String,
    simulation: String,
    user: String,
}

impl Fixture {
    fn fill(&self, template: &str) -> String {
        template
            .replace("{eid}", &self.exercise)
            .replace(
                "{id}",
                match template {
                    t if t.starts_with("/devices") => &self.device,
                    t if t.starts_with("/patients") => &self.patient,
                    t if t.starts_with("/sessions") => &self.session,
                    t if t.starts_with("/simulations") => &self.simulation,
                    t if t.starts_with("/users") => &self.user,
                    _ => "x",
                },
            )
            .replace("{experiment}", "backdrivability")
    }
}

async fn fixture(app: &crate::helpers::TestApp) -> Fixture {
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let patient =
        body(therapist.get(&format!("/api/v1/sessions/{session}")).await).await["patient_id"]
            .as_str()
            .unwrap()
            .to_owned();
    let r = therapist
        .start_exercise(&session, &crate::exercises::circle(0.01, 2.0))
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    let exercise = body(r).await["id"].as_str().unwrap().to_owned();
    let sim = therapist
        .post(
            "/api/v1/simulations",
            &json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"},
                    "exercise": {"type": "elbow_flexion_extension", "mode": "passive",
                    "params": {"center_rad": 1.3, "amplitude_rad": 0.2, "frequency_hz": 0.5, "repetitions": 1}}}),
        )
        .await;
    assert_eq!(sim.status(), StatusCode::OK);
    let simulation = body(sim).await["id"].as_str().unwrap().to_owned();
    app.create_user("matrix.target", Role::Clinician).await;
    let admin = app.logged_in(Role::Admin).await;
    let users = body(admin.get("/api/v1/users").await).await;
    let user = users
        .as_array()
        .unwrap()
        .iter()
        .find(|u| u["username"] == "matrix.target")
        .unwrap()["id"]
        .as_str()
        .unwrap()
        .to_owned();
    Fixture {
        device,
        patient,
        session,
        exercise,
        simulation,
        user,
    }
}

async fn call(client: &Client, method: &str, path: &str) -> StatusCode {
    let method = Method::from_bytes(method.as_bytes()).unwrap();
    let body = (method != Method::GET).then(|| json!({}));
    client
        .send(method, &format!("/api/v1{path}"), body.as_ref(), &[])
        .await
        .status()
}

#[tokio::test]
async fn every_route_is_documented_and_every_documented_operation_has_an_access_rule() {
    let app = spawn_app().await;
    let doc = body(app.anonymous().get("/api/v1/openapi.json").await).await;
    let ops = documented(&doc);
    let table: BTreeSet<(String, String)> = TABLE
        .iter()
        .map(|(m, p, _, _)| (m.to_string(), p.to_string()))
        .collect();
    let undecided: Vec<_> = ops.difference(&table).collect();
    assert!(
        undecided.is_empty(),
        "documented without an access rule: {undecided:?}"
    );
    let undocumented: Vec<_> = table.difference(&ops).collect();
    assert!(
        undocumented.is_empty(),
        "in the table, not in the document: {undocumented:?}"
    );
    let documented_paths: BTreeSet<String> = ops.iter().map(|(_, p)| p.clone()).collect();
    let missing: Vec<_> = registered_paths()
        .into_iter()
        .filter(|p| !documented_paths.contains(p))
        .collect();
    assert!(
        missing.is_empty(),
        "routes missing from the OpenAPI document: {missing:?}"
    );
}

/// What the document promises about logins is what the server does (Schemathesis'
/// `ignored_auth` relies on it): the public operations of the table, and only they, declare
/// `security: []`; every other one inherits the document's session cookie requirement.
#[tokio::test]
async fn the_document_declares_a_login_exactly_where_the_table_requires_one() {
    let app = spawn_app().await;
    let doc = body(app.anonymous().get("/api/v1/openapi.json").await).await;
    assert_eq!(doc["security"], json!([{"session": []}]));
    assert_eq!(
        doc["components"]["securitySchemes"]["session"],
        json!({"type": "apiKey", "in": "cookie", "name": "exoarm_session"})
    );
    let mut wrong = Vec::new();
    for (method, path, access, _) in TABLE {
        let op = &doc["paths"][*path][method.to_lowercase()];
        let public = op.get("security") == Some(&json!([]));
        if public != (*access == Access::Public) || (!public && op.get("security").is_some()) {
            wrong.push(format!(
                "{method} {path}: {access:?}, security {}",
                op["security"]
            ));
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

#[tokio::test]
async fn each_role_is_refused_exactly_where_the_table_says() {
    let app = spawn_app().await;
    let f = fixture(&app).await;
    let anonymous = app.anonymous();
    let clinician = app.logged_in(Role::Clinician).await;
    let therapist = app.therapist().await;
    let admin = app.logged_in(Role::Admin).await;
    let mut wrong = Vec::new();
    // Refusals first (they change nothing), then the allowed calls; destructive ones
    // (close, e-stop, stop) run last so that earlier calls see live resources.
    let destructive =
        |p: &str| p.ends_with("/close") || p.ends_with("/estop") || p.ends_with("/stop");
    let mut order: Vec<_> = TABLE.iter().collect();
    order.sort_by_key(|(_, p, _, _)| destructive(p));
    for pass in ["refused", "allowed"] {
        for (method, template, access, cheap) in &order {
            if *method == "POST" && *template == "/auth/logout" {
                continue; // would log the client out of the rest of the run
            }
            let path = f.fill(template);
            for (who, client, role) in [
                ("anonymous", &anonymous, None),
                ("clinician", &clinician, Some(Role::Clinician)),
                ("therapist", &therapist, Some(Role::Therapist)),
                ("admin", &admin, Some(Role::Admin)),
            ] {
                let allowed = match (access, role) {
                    (Access::Public, _) => true,
                    (_, None) => false,
                    (Access::AnyRole, Some(_)) => true,
                    (Access::Operator, Some(r)) => r != Role::Clinician,
                    (Access::Admin, Some(r)) => r == Role::Admin,
                };
                if (pass == "allowed") != allowed || (allowed && !cheap) {
                    continue;
                }
                let status = call(client, method, &path).await;
                let refused = status == StatusCode::UNAUTHORIZED || status == StatusCode::FORBIDDEN;
                let expected_refusal = if role.is_none() {
                    StatusCode::UNAUTHORIZED
                } else {
                    StatusCode::FORBIDDEN
                };
                let ok = if allowed {
                    !refused && status != StatusCode::METHOD_NOT_ALLOWED
                } else {
                    status == expected_refusal
                };
                if !ok {
                    wrong.push(format!("{who} {method} {path}: {status}"));
                }
            }
        }
    }
    assert!(wrong.is_empty(), "{wrong:#?}");
}

#[tokio::test]
async fn ids_of_one_resource_do_not_reach_another() {
    let app = spawn_app().await;
    let f = fixture(&app).await;
    let therapist = app.therapist().await;
    // A second session (on the other device) for the same patient.
    let other_device = therapist.device_of("overconstrained_5dof").await;
    let r = therapist.open_session(&f.patient, &other_device).await;
    let other_session = body(r).await["id"].as_str().unwrap().to_owned();
    for path in [
        format!(
            "/api/v1/sessions/{other_session}/exercises/{}/stop",
            f.exercise
        ),
        format!(
            "/api/v1/sessions/{other_session}/exercises/{}/pause",
            f.exercise
        ),
    ] {
        assert_eq!(
            therapist.post_empty(&path).await.status(),
            StatusCode::NOT_FOUND,
            "{path}"
        );
    }
    let csv = therapist
        .get(&format!(
            "/api/v1/sessions/{other_session}/exercises/{}/telemetry.csv",
            f.exercise
        ))
        .await;
    assert_eq!(csv.status(), StatusCode::NOT_FOUND);
    // The exercise still runs on its own session.
    let s = therapist.session(&f.session).await;
    assert_eq!(s["exercises"][0]["id"], f.exercise.as_str());
    for path in [
        "/api/v1/patients/pat_nobody".to_owned(),
        "/api/v1/sessions/ses_nobody".to_owned(),
        "/api/v1/simulations/sim_nobody".to_owned(),
        format!("/api/v1/patients/{}/report", f.session),
    ] {
        assert_eq!(
            therapist.get(&path).await.status(),
            StatusCode::NOT_FOUND,
            "{path}"
        );
    }
}
