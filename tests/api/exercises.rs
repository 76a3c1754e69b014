use std::time::Duration;

use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{body, problem, problem_fields, spawn_app};

pub fn circle(amplitude_m: f64, seconds: f64) -> Value {
    json!({"type": "gh_mobilisation", "mode": "passive",
           "params": {"pattern": "circle", "amplitude_m": amplitude_m, "frequency_hz": 0.5, "duration_s": seconds}})
}

#[tokio::test]
async fn an_exercise_starts_running_at_once() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;

    let r = client.start_exercise(&session, &circle(0.02, 10.0)).await;

    assert_eq!(r.status(), StatusCode::CREATED);
    let e = body(r).await;
    assert_eq!(e["state"], "running");
    assert_eq!(e["type"], "gh_mobilisation");
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(client.device(&device).await["state"], "running");
    // A second exercise on the same device is refused while the first runs.
    problem(
        client.start_exercise(&session, &circle(0.02, 10.0)).await,
        StatusCode::CONFLICT,
    )
    .await;
}

#[tokio::test]
async fn a_clinician_cannot_start_an_exercise() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let clinician = app.logged_in(Role::Clinician).await;

    let r = clinician.start_exercise(&session, &circle(0.02, 5.0)).await;

    problem(r, StatusCode::FORBIDDEN).await;
    assert_eq!(clinician.device(&device).await["state"], "idle");
    assert!(
        clinician.session(&session).await["exercises"]
            .as_array()
            .unwrap()
            .is_empty()
    );
}

#[tokio::test]
async fn an_amplitude_beyond_the_human_range_is_422_and_the_device_does_not_move() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;
    let mut ws = client.telemetry_ws(&device, 50).await;
    // Human scapular protraction/retraction is 25 mm each way (000 Table 4.1).
    let too_far = json!({"type": "gh_mobilisation", "mode": "passive",
        "params": {"pattern": "protraction", "amplitude_m": 0.04, "frequency_hz": 0.2, "repetitions": 3}});

    let r = client.start_exercise(&session, &too_far).await;

    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&v), ["params.amplitude_m"]);
    assert!(
        client.session(&session).await["exercises"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    // Over the next half second the GH centre stays at home (within 1 mm) and the device idle.
    let deadline = tokio::time::Instant::now() + Duration::from_millis(500);
    while tokio::time::Instant::now() < deadline {
        let m = ws.next_of_type("telemetry", Duration::from_secs(2)).await;
        for s in m["samples"].as_array().unwrap() {
            assert!(s["pos"]["gh_x_m"].as_f64().unwrap().abs() < 1e-3, "{s}");
            assert!(s["pos"]["gh_z_m"].as_f64().unwrap().abs() < 1e-3, "{s}");
            assert_eq!(s["state"], "idle");
        }
    }
    assert_eq!(client.device(&device).await["state"], "idle");
}

#[tokio::test]
async fn every_invalid_parameter_is_named() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, _) = client.new_session().await;
    let bad = json!({"type": "gh_mobilisation", "mode": "sideways",
        "params": {"pattern": "circle", "amplitude_m": 0.01, "frequency_hz": 0.5}});

    let v = problem(
        client.start_exercise(&session, &bad).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&v), ["mode"]);

    let bad = json!({"type": "gh_mobilisation", "mode": "passive",
        "params": {"pattern": "zigzag", "amplitude_m": "far", "frequency_hz": 0.5, "repetitions": 2}});
    let v = problem(
        client.start_exercise(&session, &bad).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let fields = problem_fields(&v);
    assert!(fields.contains(&"params.pattern".to_owned()), "{fields:?}");
    assert!(
        fields.contains(&"params.amplitude_m".to_owned()),
        "{fields:?}"
    );
}

#[tokio::test]
async fn gh_mobilisation_is_refused_on_the_5dof_device() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let patient = client.new_patient().await;
    let device = client.device_of("overconstrained_5dof").await;
    let session = body(client.open_session(&patient, &device).await).await["id"]
        .as_str()
        .unwrap()
        .to_owned();

    let v = problem(
        client.start_exercise(&session, &circle(0.02, 5.0)).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&v), ["type"]);
}

#[tokio::test]
async fn a_device_in_use_cannot_get_a_second_session() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (first, device) = client.new_session().await;
    let other_patient = client.new_patient().await;

    problem(
        client.open_session(&other_patient, &device).await,
        StatusCode::CONFLICT,
    )
    .await;

    let r = client
        .post_empty(&format!("/api/v1/sessions/{first}/close"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["state"], "closed");
    assert_eq!(
        client.open_session(&other_patient, &device).await.status(),
        StatusCode::CREATED
    );
}

#[tokio::test]
async fn racing_pauses_and_resumes_never_leave_the_database_contradicting_the_device() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;
    let e = body(client.start_exercise(&session, &circle(0.02, 60.0)).await).await;
    let eid = e["id"].as_str().unwrap().to_owned();
    let path = |action: &str| format!("/api/v1/sessions/{session}/exercises/{eid}/{action}");
    let mut contradictions = Vec::new();
    for round in 0..40 {
        let (a, b) = (client.clone(), client.clone());
        let (pause, resume) = (path("pause"), path("resume"));
        let _ = tokio::join!(a.post_empty(&pause), b.post_empty(&resume));
        let stored = client.session(&session).await["exercises"][0]["state"].clone();
        let live = client.device(&device).await["state"].clone();
        if stored != live {
            contradictions.push(format!("round {round}: stored {stored}, device {live}"));
        }
    }
    assert!(contradictions.is_empty(), "{contradictions:#?}");
}

#[tokio::test]
async fn pause_resume_and_stop_drive_the_device_state() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;
    let e = body(client.start_exercise(&session, &circle(0.02, 30.0)).await).await;
    let eid = e["id"].as_str().unwrap();
    let path = |action: &str| format!("/api/v1/sessions/{session}/exercises/{eid}/{action}");

    tokio::time::sleep(Duration::from_millis(300)).await;
    let r = body(client.post_empty(&path("pause")).await).await;
    assert_eq!(r["state"], "paused");
    assert_eq!(client.device(&device).await["state"], "paused");
    let r = body(client.post_empty(&path("resume")).await).await;
    assert_eq!(r["state"], "running");
    let r = client.post_empty(&path("stop")).await;
    assert_eq!(r.status(), StatusCode::OK);

    let ended = client
        .wait_exercise_ended(&session, eid, Duration::from_secs(10))
        .await;
    assert_eq!(ended["state"], "stopped");
    assert!(ended["ended_at"].is_string());
    assert_eq!(client.device(&device).await["state"], "idle");
    // Stopping an exercise that has ended is a conflict, not a crash.
    problem(client.post_empty(&path("stop")).await, StatusCode::CONFLICT).await;
}
