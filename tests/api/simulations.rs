use reqwest::StatusCode;
use serde_json::json;

use crate::helpers::{body, problem, problem_fields, spawn_app};

#[tokio::test]
async fn a_headless_simulation_runs_faster_than_real_time_and_keeps_every_sample() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let request = json!({
        "device_model": "assiston_arm",
        "patient": {"preset": "healthy"},
        "exercise": {"type": "gh_mobilisation", "mode": "passive",
                     "params": {"pattern": "circle", "amplitude_m": 0.02, "frequency_hz": 0.5, "repetitions": 4}}
    });

    let r = c.post("/api/v1/simulations", &request).await;

    assert_eq!(r.status(), StatusCode::OK);
    let v = body(r).await;
    assert_eq!(v["outcome"], "completed");
    let sim_time = v["sim_time_s"].as_f64().unwrap();
    assert!(
        (7.9..=8.1).contains(&sim_time),
        "4 cycles at 0.5 Hz: {sim_time} s"
    );
    let wall = v["wall_time_s"].as_f64().unwrap();
    assert!(
        wall < sim_time,
        "faster than real time: {wall} s for {sim_time} s"
    );
    assert_eq!(v["metrics"]["repetitions"], 4);
    let samples = v["samples"].as_u64().unwrap();
    assert!((7990..=8010).contains(&samples), "{samples} samples");

    let id = v["id"].as_str().unwrap();
    let csv = c
        .get(&format!("/api/v1/simulations/{id}/telemetry.csv"))
        .await;
    assert_eq!(csv.status(), StatusCode::OK);
    let text = csv.text().await.unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t_s");
    assert!(header.contains(&"ref.gh_x_m") && header.contains(&"pos.gh_z_m"));
    assert_eq!(lines.count() as u64, samples);
    let stored = body(c.get(&format!("/api/v1/simulations/{id}")).await).await;
    assert_eq!(stored["samples"], samples);
}

#[tokio::test]
async fn a_simulation_request_with_bad_fields_names_each() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let request = json!({
        "device_model": "lokomat",
        "patient": {"preset": "athlete"},
        "exercise": {"type": "gh_mobilisation", "mode": "passive", "params": {}}
    });
    let v = problem(
        c.post("/api/v1/simulations", &request).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let fields = problem_fields(&v);
    assert!(fields.contains(&"device_model".to_owned()), "{fields:?}");
    assert!(fields.contains(&"patient.preset".to_owned()), "{fields:?}");

    let too_long = json!({
        "device_model": "assiston_arm",
        "exercise": {"type": "gh_mobilisation", "mode": "passive",
                     "params": {"pattern": "elevation", "amplitude_m": 0.02, "frequency_hz": 0.2, "duration_s": 900}}
    });
    let v = problem(
        c.post("/api/v1/simulations", &too_long).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&v), ["exercise.params"]);
    problem(
        c.get("/api/v1/simulations/sim_nope/telemetry.csv").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(
        app.anonymous().post("/api/v1/simulations", &request).await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
}

#[tokio::test]
async fn patient_parameters_are_validated_and_reported_as_not_yet_simulated() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let exercise = json!({"type": "gh_mobilisation", "mode": "passive",
        "params": {"pattern": "elevation", "amplitude_m": 0.02, "frequency_hz": 0.5, "repetitions": 1}});
    let ok = json!({"device_model": "assiston_arm", "patient": {"preset": "spastic", "voluntary": {"effort": 0.5}}, "exercise": exercise});
    let v = body(c.post("/api/v1/simulations", &ok).await).await;
    assert_eq!(v["patient"]["preset"], "spastic");
    assert_eq!(
        v["patient"]["simulated"], false,
        "no claim of a patient that is not in the loop"
    );

    let bad = json!({"device_model": "assiston_arm", "patient": {"preset": "healthy", "voluntary": {"effort": 7.0}}, "exercise": exercise});
    let v = problem(
        c.post("/api/v1/simulations", &bad).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert!(
        problem_fields(&v)
            .iter()
            .any(|f| f.starts_with("patient.voluntary")),
        "{v}"
    );
    let unknown = json!({"device_model": "assiston_arm", "patient": {"preset": "healthy", "wings": 2}, "exercise": exercise});
    let v = problem(
        c.post("/api/v1/simulations", &unknown).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&v), ["patient.wings"]);
}
