use std::time::Duration;

use approx::assert_relative_eq;
use exoarm_server::domain::Role;
use reqwest::StatusCode;

use crate::helpers::{body, problem, spawn_app};

const ASSISTON_DOFS: [&str; 15] = [
    "abduction_rad",
    "slider_m",
    "gh_x_m",
    "gh_z_m",
    "flexion_rad",
    "rrp_q1_rad",
    "rrp_q2_rad",
    "rrp_q3_rad",
    "ie_rotation_rad",
    "elbow_rad",
    "elbow_y_m",
    "elbow_z_m",
    "pronation_rad",
    "wrist_flexion_rad",
    "wrist_deviation_rad",
];

#[tokio::test]
async fn one_simulated_device_of_each_model_is_listed_idle() {
    let app = spawn_app().await;
    let client = app.therapist().await;

    let devices = client.devices().await;

    let models: Vec<_> = devices
        .iter()
        .map(|d| d["model"].as_str().unwrap())
        .collect();
    assert_eq!(models, ["assiston_arm", "overconstrained_5dof"]);
    for d in &devices {
        assert_eq!(d["state"], "idle");
        for dof in d["dofs"].as_array().unwrap() {
            let (min, max) = (dof["min"].as_f64().unwrap(), dof["max"].as_f64().unwrap());
            assert!(min < max, "{dof}");
            assert!(matches!(
                dof["kind"].as_str(),
                Some("actuated" | "measured")
            ));
        }
    }
    let names: Vec<_> = devices[0]["dofs"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ASSISTON_DOFS);
}

#[tokio::test]
async fn a_device_reports_its_geometry_and_limits() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let id = client.device_of("assiston_arm").await;

    let d = client.device(&id).await;

    let arms = d["geometry"]["rrp3"]["arm_lengths_m"].as_array().unwrap();
    assert_eq!(arms.len(), 3);
    for l in arms {
        assert_relative_eq!(l.as_f64().unwrap(), 0.20, epsilon = 1e-12);
    }
    assert!(d["limits"].is_object());
    // Every mechanism in use reports its parameters.
    assert!(
        d["geometry"]["schmidt"]["c3_m"].is_number(),
        "{}",
        d["geometry"]
    );
    assert!(d["geometry"]["arm"].is_object(), "{}", d["geometry"]);
    let oc5 = client
        .device(&client.device_of("overconstrained_5dof").await)
        .await;
    assert!(
        oc5["geometry"]["oc5"]["bottom_kappa_rad"].is_array(),
        "{}",
        oc5["geometry"]
    );
    assert!(oc5["geometry"].get("rrp3").is_none());
    // Each force channel says how finely it reads and where it saturates (device-facts:
    // the F/T sensor's 0.1 N precision).
    let fx = d["force_channels"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == "ee_fx_n")
        .expect("the F/T sensor's x force");
    assert_eq!(fx["unit"], "n");
    assert_relative_eq!(fx["resolution"].as_f64().unwrap(), 0.1, epsilon = 1e-12);
    assert_relative_eq!(fx["full_scale"].as_f64().unwrap(), 270.0, epsilon = 1e-9);
    problem(
        client.get("/api/v1/devices/no-such-device").await,
        StatusCode::NOT_FOUND,
    )
    .await;
}

#[tokio::test]
async fn estop_latches_and_reset_returns_to_idle() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let id = client.device_of("assiston_arm").await;

    let r = client
        .post_empty(&format!("/api/v1/devices/{id}/estop"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["state"], "estop");
    // Latched: still estop a moment later.
    tokio::time::sleep(Duration::from_millis(100)).await;
    assert_eq!(client.device(&id).await["state"], "estop");

    // Limp device, gravity on the moving mass: give it time to come to rest.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        let r = client
            .post_empty(&format!("/api/v1/devices/{id}/reset"))
            .await;
        if r.status() == StatusCode::OK {
            assert_eq!(body(r).await["state"], "idle");
            break;
        }
        problem(r, StatusCode::CONFLICT).await;
        assert!(
            tokio::time::Instant::now() < deadline,
            "reset never became safe"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test]
async fn reset_of_an_idle_device_is_409() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let id = client.device_of("assiston_arm").await;
    problem(
        client
            .post_empty(&format!("/api/v1/devices/{id}/reset"))
            .await,
        StatusCode::CONFLICT,
    )
    .await;
}

#[tokio::test]
async fn clinicians_cannot_command_devices() {
    let app = spawn_app().await;
    let clinician = app.logged_in(Role::Clinician).await;
    let id = clinician.device_of("assiston_arm").await;
    problem(
        clinician
            .post_empty(&format!("/api/v1/devices/{id}/estop"))
            .await,
        StatusCode::FORBIDDEN,
    )
    .await;
    assert_eq!(clinician.device(&id).await["state"], "idle");
}

#[tokio::test]
async fn the_loop_runs_at_1_khz_and_reports_its_timing() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let id = client.device_of("assiston_arm").await;

    tokio::time::sleep(Duration::from_millis(1500)).await;
    let v = body(client.get(&format!("/api/v1/devices/{id}/loop")).await).await;

    assert_eq!(v["rate_hz"], 1000);
    let ticks = v["ticks"].as_u64().unwrap();
    // 1.5 s at 1 kHz, with generous slack for a loaded test machine.
    assert!((1000..=2000).contains(&ticks), "ticks = {ticks}");
    let compute = &v["tick_compute_us"];
    assert!(compute["p50"].as_f64().unwrap() > 0.0);
    assert!(compute["p50"].as_f64().unwrap() <= compute["p99"].as_f64().unwrap());
    assert!(compute["p99"].as_f64().unwrap() <= compute["max"].as_f64().unwrap());
    assert!(v["period_error_us"]["p50"].as_f64().unwrap() >= 0.0);
    assert!(v["overruns"].as_u64().is_some());
}
