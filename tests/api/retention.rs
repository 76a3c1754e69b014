//! The retention policy (issue 21): an admin setting; applied, it removes old audit entries
//! (anonymous ones sooner), the samples of long-ended exercises (never the exercise, its
//! metrics or the report) and old simulations, and nothing younger.

use exoarm_server::domain::Role;
use reqwest::{Method, StatusCode};
use serde_json::{Value, json};

use crate::helpers::{Client, TestApp, body, problem, problem_fields, spawn_app_with};

async fn patch_policy(admin: &Client, patch: &Value) -> reqwest::Response {
    admin
        .send(
            Method::PATCH,
            "/api/v1/settings/retention",
            Some(patch),
            &[],
        )
        .await
}

async fn count(app: &TestApp, sql: String) -> i64 {
    sqlx::query_scalar(sqlx::AssertSqlSafe(sql))
        .fetch_one(&app.pool)
        .await
        .unwrap()
}

#[tokio::test]
async fn the_policy_is_an_admin_setting_and_bad_periods_change_nothing() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let admin = app.logged_in(Role::Admin).await;
    let policy = body(admin.get("/api/v1/settings/retention").await).await;
    assert_eq!(
        policy,
        json!({"audit_days": 2190, "anonymous_audit_days": 90, "telemetry_days": null, "simulation_days": 90})
    );
    let v = problem(
        patch_policy(
            &admin,
            &json!({"audit_days": 7, "telemetry_days": 2.5, "forever": true}),
        )
        .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let mut fields = problem_fields(&v);
    fields.sort();
    assert_eq!(fields, ["audit_days", "forever", "telemetry_days"]);
    assert_eq!(
        body(admin.get("/api/v1/settings/retention").await).await,
        policy
    );

    let changed = body(patch_policy(&admin, &json!({"telemetry_days": 365})).await).await;
    assert_eq!(changed["telemetry_days"], 365);
    assert_eq!(changed["audit_days"], 2190);
    // Stored, not just echoed: a restart keeps it.
    let app = app.restart().await;
    let admin = app.logged_in(Role::Admin).await;
    assert_eq!(
        body(admin.get("/api/v1/settings/retention").await).await["telemetry_days"],
        365
    );
    let therapist = app.therapist().await;
    assert_eq!(
        patch_policy(&therapist, &json!({"telemetry_days": null}))
            .await
            .status(),
        StatusCode::FORBIDDEN
    );
}

#[tokio::test]
async fn applying_it_removes_what_is_older_and_keeps_the_clinical_record() {
    let app = spawn_app_with("assiston_arm=0,overconstrained_5dof=0").await;
    let admin = app.logged_in(Role::Admin).await;
    let therapist = app.therapist().await;
    let patient = therapist.new_patient().await;
    // Two sessions in January 2026 (the seeding plan's start), real samples and metrics.
    app.seed_demo_sessions(&patient, 0, 2).await;
    let exercises: Vec<(String, String)> =
        sqlx::query_as("SELECT e.id, e.session_id FROM exercises e ORDER BY e.started_at")
            .fetch_all(&app.pool)
            .await
            .unwrap();
    assert!(exercises.len() >= 2);
    // One of them ended a week ago: younger than any telemetry period.
    let (recent, recent_session) = exercises.last().unwrap().clone();
    sqlx::query("UPDATE exercises SET ended_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-7 days') WHERE id = ?")
        .bind(&recent)
        .execute(&app.pool)
        .await
        .unwrap();
    let (old, old_session) = exercises[0].clone();
    let metrics_before = body(
        therapist
            .get(&format!("/api/v1/sessions/{old_session}"))
            .await,
    )
    .await;

    // Audit entries: anonymous 100 days ago (past 90), a user's 100 days ago (kept), a
    // user's 7 years ago (past 6).
    for (age_days, user) in [
        (100, None),
        (100, Some("someone")),
        (7 * 365, Some("someone")),
    ] {
        sqlx::query(
            "INSERT INTO audit_log (at, user_id, action, method, target, status) \
             VALUES (strftime('%Y-%m-%dT%H:%M:%fZ', 'now', ?), ?, 'patient.read', 'GET', '/x', 200)",
        )
        .bind(format!("-{age_days} days"))
        .bind(user)
        .execute(&app.pool)
        .await
        .unwrap();
    }
    let old_chunks = count(
        &app,
        format!("SELECT COUNT(*) FROM telemetry_chunks WHERE exercise_id = '{old}'"),
    )
    .await;
    let recent_chunks = count(
        &app,
        format!("SELECT COUNT(*) FROM telemetry_chunks WHERE exercise_id = '{recent}'"),
    )
    .await;
    assert!(old_chunks > 0 && recent_chunks > 0);

    // A headless simulation from 100 days ago (past the default 90) and one from today.
    let mut simulations = Vec::new();
    for _ in 0..2 {
        let exercise = json!({"type": "gh_mobilisation", "mode": "passive",
            "params": {"pattern": "elevation", "amplitude_m": 0.01, "frequency_hz": 1.0, "repetitions": 1}});
        let request = json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"}, "exercise": exercise});
        let r = therapist.post("/api/v1/simulations", &request).await;
        assert_eq!(r.status(), StatusCode::OK);
        simulations.push(body(r).await["id"].as_str().unwrap().to_owned());
    }
    sqlx::query("UPDATE simulations SET created_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now', '-100 days') WHERE id = ?")
        .bind(&simulations[0])
        .execute(&app.pool)
        .await
        .unwrap();

    patch_policy(&admin, &json!({"telemetry_days": 60})).await;
    let applied = body(admin.post_empty("/api/v1/settings/retention/apply").await).await;
    let removed = &applied["removed"];
    assert_eq!(removed["audit_entries"], 1, "{applied}");
    assert_eq!(removed["anonymous_audit_entries"], 1, "{applied}");
    assert_eq!(
        removed["exercises_telemetry_removed"].as_u64().unwrap() as usize,
        exercises.len() - 1,
        "{applied}"
    );
    assert!(
        removed["telemetry_chunks"].as_i64().unwrap() >= old_chunks,
        "{applied}"
    );
    assert_eq!(
        count(
            &app,
            "SELECT COUNT(*) FROM audit_log WHERE target = '/x'".into()
        )
        .await,
        1,
        "the user's 100-day-old entry stays"
    );
    assert_eq!(
        count(
            &app,
            format!("SELECT COUNT(*) FROM telemetry_chunks WHERE exercise_id = '{recent}'")
        )
        .await,
        recent_chunks
    );

    // The old exercise's samples are gone, said so in the units of the policy...
    let csv = therapist.telemetry_csv(&old_session, &old).await;
    let v = problem(csv, StatusCode::GONE).await;
    assert!(v["detail"].as_str().unwrap().contains("60 days"), "{v}");
    // ...while its session, metrics and the report remain.
    let metrics_after = body(
        therapist
            .get(&format!("/api/v1/sessions/{old_session}"))
            .await,
    )
    .await;
    assert_eq!(metrics_after["exercises"], metrics_before["exercises"]);
    assert_eq!(
        therapist.report(&patient, "format=csv").await.status(),
        StatusCode::OK
    );
    let recent_csv = therapist.telemetry_csv(&recent_session, &recent).await;
    assert_eq!(recent_csv.status(), StatusCode::OK);
    assert_eq!(removed["simulations"], 1, "{applied}");
    let gone = therapist
        .get(&format!("/api/v1/simulations/{}", simulations[0]))
        .await;
    assert_eq!(gone.status(), StatusCode::NOT_FOUND);
    let kept = therapist
        .get(&format!("/api/v1/simulations/{}", simulations[1]))
        .await;
    assert_eq!(kept.status(), StatusCode::OK);
    // The deletion itself is audited.
    let audit = body(admin.get("/api/v1/audit?action=retention.applied").await).await;
    assert_eq!(audit["entries"].as_array().unwrap().len(), 1, "{audit}");

    // Applying again removes nothing more.
    let again = body(admin.post_empty("/api/v1/settings/retention/apply").await).await;
    assert_eq!(again["removed"]["telemetry_chunks"], 0, "{again}");
    assert_eq!(again["removed"]["audit_entries"], 0, "{again}");
}
