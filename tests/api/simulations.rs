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
async fn a_flood_of_simulations_is_bounded_and_the_loops_never_stop_for_it() {
    let app = spawn_app().await;
    let clinician = app.logged_in(exoarm_server::domain::Role::Clinician).await;
    let device = clinician.device_of("assiston_arm").await;
    let request = json!({
        "device_model": "assiston_arm",
        "patient": {"preset": "healthy"},
        "exercise": {"type": "shoulder_flexion_extension", "mode": "passive",
                     "params": {"center_rad": 0.6, "amplitude_rad": 0.4, "frequency_hz": 0.25, "duration_s": 60}}
    });
    let flood = (0..40).map(|_| {
        let (c, r) = (clinician.clone(), request.clone());
        async move { c.post("/api/v1/simulations", &r).await.status() }
    });
    let statuses = futures_util::future::join_all(flood).await;
    let ran = statuses.iter().filter(|s| **s == StatusCode::OK).count();
    let refused = statuses
        .iter()
        .filter(|s| **s == StatusCode::SERVICE_UNAVAILABLE)
        .count();
    // One running and four queued at most when forty arrive together; the rest are told to
    // come back, at once.
    assert!((1..=5).contains(&ran), "{statuses:?}");
    assert_eq!(ran + refused, 40, "{statuses:?}");
    let d = clinician.device(&device).await;
    assert_eq!(d["state"], "idle", "no stop of the real device: {d}");
    assert_eq!(d["protective_stop"], serde_json::Value::Null);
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
async fn the_simulated_patient_is_in_the_loop() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    let mut peaks = Vec::new();
    for preset in ["healthy", "severe_hemiparesis", "spastic"] {
        let request = json!({
            "device_model": "assiston_arm",
            "patient": {"preset": preset},
            "exercise": {"type": "gh_mobilisation", "mode": "passive",
                         "params": {"pattern": "elevation", "amplitude_m": 0.02, "frequency_hz": 0.5, "repetitions": 3}}
        });
        let v = body(c.post("/api/v1/simulations", &request).await).await;
        assert_eq!(v["outcome"], "completed", "{preset}: {v}");
        assert_eq!(v["patient"], json!({"preset": preset, "simulated": true}));
        let peak = v["metrics"]["peak_interaction_force_n"].as_f64().unwrap();
        let rms = v["metrics"]["rms_error"]["gh_z_m"].as_f64().unwrap();
        eprintln!(
            "{preset}: peak {peak:.2} N, RMS z {:.3} mm, {:.0}x real time",
            rms * 1000.0,
            v["speedup"].as_f64().unwrap_or(0.0)
        );
        peaks.push(peak);
    }
    // Moving the girdle 20 mm takes tens of newtons, far above the 0.1 N sensor noise
    // of the device alone, and below the 60 N limit.
    assert!(peaks.iter().all(|p| (5.0..60.0).contains(p)), "{peaks:?}");
    assert!(
        (peaks[0] - peaks[1]).abs() > 0.5,
        "presets differ: {peaks:?}"
    );

    let exercise = json!({"type": "gh_mobilisation", "mode": "passive",
        "params": {"pattern": "elevation", "amplitude_m": 0.02, "frequency_hz": 0.5, "repetitions": 1}});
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
