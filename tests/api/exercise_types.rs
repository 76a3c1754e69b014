//! The seven exercise types beside GH mobilisation, on the device that runs them; the
//! per-device exercise catalogue (`GET /devices/{id}/exercises`); headless joint exercises.

use std::time::Duration;

use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{Client, TestApp, body, problem, problem_fields, spawn_app};

const ASSISTON: &str = "assiston-arm-1";
const OC5: &str = "overconstrained-5dof-1";

/// A joint exercise's parameters: a sine of `amplitude_rad` about `center_rad`, 2 cycles.
fn joint(center_rad: f64, amplitude_rad: f64) -> Value {
    json!({"center_rad": center_rad, "amplitude_rad": amplitude_rad, "frequency_hz": 0.25, "repetitions": 2})
}

fn exercise(ty: &str, mode: &str, params: Value) -> Value {
    json!({"type": ty, "mode": mode, "params": params})
}

/// A new patient and an open session on `device_id`.
async fn session_on(client: &Client, device_id: &str) -> String {
    let patient = client.new_patient().await;
    let r = client.open_session(&patient, device_id).await;
    assert_eq!(r.status(), StatusCode::CREATED);
    body(r).await["id"].as_str().unwrap().to_owned()
}

/// Polls the device until it is `state` (within 5 s).
async fn wait_device(client: &Client, device_id: &str, state: &str) {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    loop {
        let now = client.device(device_id).await["state"].clone();
        if now == state {
            return;
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "{device_id} still {now}, expected {state}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// Starts `request` on a new session of `device_id` (201, running, the device running), stops
/// it and checks it ends `stopped` with the device back to idle. Returns the running app, the
/// therapist's client, the session and the exercise.
async fn start_then_stop(device_id: &str, request: Value) -> (TestApp, Client, String, String) {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let session = session_on(&client, device_id).await;

    let r = client.start_exercise(&session, &request).await;
    let status = r.status();
    let e = body(r).await;
    assert_eq!(status, StatusCode::CREATED, "{request} -> {e}");
    assert_eq!(e["state"], "running", "{e}");
    assert_eq!(e["type"], request["type"]);
    assert_eq!(e["mode"], request["mode"]);
    let eid = e["id"].as_str().unwrap().to_owned();
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(client.device(device_id).await["state"], "running");

    let r = client
        .post_empty(&format!("/api/v1/sessions/{session}/exercises/{eid}/stop"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let ended = client
        .wait_exercise_ended(&session, &eid, Duration::from_secs(10))
        .await;
    assert_eq!(ended["state"], "stopped", "{ended}");
    wait_device(&client, device_id, "idle").await;
    (app, client, session, eid)
}

#[tokio::test]
async fn scapular_stabilisation_runs_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise(
            "scapular_stabilisation",
            "passive",
            // 5 N / 3000 N/m = 1.7 mm of perturbed GH displacement, under the 10 mm cap.
            json!({"target_x_m": 0.0, "target_z_m": 0.01, "stiffness_n_per_m": 3000,
                   "perturbation_n": 5, "repetitions": 2}),
        ),
    )
    .await;
}

#[tokio::test]
async fn sh_rhythm_runs_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise(
            "sh_rhythm",
            "passive",
            json!({"movement": "flexion", "form": "guided", "amplitude_rad": 0.5,
                   "frequency_hz": 0.2, "repetitions": 2}),
        ),
    )
    .await;
}

#[tokio::test]
async fn shoulder_flexion_extension_runs_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise("shoulder_flexion_extension", "passive", joint(0.5, 0.3)),
    )
    .await;
}

#[tokio::test]
async fn shoulder_abduction_adduction_runs_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise("shoulder_abduction_adduction", "passive", joint(0.5, 0.3)),
    )
    .await;
}

#[tokio::test]
async fn internal_external_rotation_runs_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise("internal_external_rotation", "passive", joint(0.0, 0.3)),
    )
    .await;
}

#[tokio::test]
async fn elbow_flexion_extension_runs_and_stops_on_assiston_with_its_dof_in_the_csv() {
    let (_app, client, session, eid) = start_then_stop(
        ASSISTON,
        exercise("elbow_flexion_extension", "passive", joint(1.3, 0.3)),
    )
    .await;

    let r = client.telemetry_csv(&session, &eid).await;
    assert_eq!(r.status(), StatusCode::OK);
    let text = r.text().await.unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t_s");
    for c in ["ref.elbow_rad", "pos.elbow_rad"] {
        assert!(header.contains(&c), "{c} in {header:?}");
    }
    assert!(lines.count() > 100, "samples were recorded");
}

#[tokio::test]
async fn elbow_flexion_extension_runs_and_stops_on_the_5dof() {
    // The 5-DoF elbow range is 76°..146°: centre 1.9 rad ± 0.3.
    start_then_stop(
        OC5,
        exercise("elbow_flexion_extension", "passive", joint(1.9, 0.3)),
    )
    .await;
}

#[tokio::test]
async fn pronation_supination_runs_actively_and_stops_on_assiston() {
    start_then_stop(
        ASSISTON,
        exercise("pronation_supination", "active", joint(0.0, 0.3)),
    )
    .await;
}

#[tokio::test]
async fn pronation_supination_runs_passively_and_stops_on_the_5dof() {
    // The 5-DoF drives pronation (−90°..29°).
    start_then_stop(
        OC5,
        exercise("pronation_supination", "passive", joint(-0.5, 0.3)),
    )
    .await;
}

/// Starts `request` on a fresh session of `device_id`; asserts 422 naming exactly `fields`
/// (one of them when several are acceptable) and that nothing started.
async fn refused(client: &Client, device_id: &str, request: Value, fields: &[&str]) {
    let session = session_on(client, device_id).await;
    let v = problem(
        client.start_exercise(&session, &request).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    let named = problem_fields(&v);
    assert_eq!(named.len(), 1, "{request}: {v}");
    assert!(fields.contains(&named[0].as_str()), "{request}: {v}");
    assert!(
        client.session(&session).await["exercises"]
            .as_array()
            .unwrap()
            .is_empty()
    );
    assert_eq!(client.device(device_id).await["state"], "idle");
    let r = client
        .post_empty(&format!("/api/v1/sessions/{session}/close"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
}

#[tokio::test]
async fn unavailable_or_invalid_exercises_are_422_naming_the_field() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    // The AssistOn-Arm forearm module is measured only: pronation runs only actively.
    refused(
        &client,
        ASSISTON,
        exercise("pronation_supination", "passive", joint(0.0, 0.3)),
        &["mode"],
    )
    .await;
    // The 5-DoF device has no GH translation.
    refused(
        &client,
        OC5,
        exercise(
            "sh_rhythm",
            "passive",
            json!({"movement": "flexion", "form": "guided", "amplitude_rad": 0.5,
                   "frequency_hz": 0.2, "repetitions": 2}),
        ),
        &["type"],
    )
    .await;
    // 2.5 ± 0.3 rad leaves the elbow's 0°..146° (2.548 rad).
    refused(
        &client,
        ASSISTON,
        exercise("elbow_flexion_extension", "passive", joint(2.5, 0.3)),
        &["params.amplitude_rad", "params.center_rad"],
    )
    .await;
    let mut aan = joint(1.3, 0.3);
    aan["min_assistance"] = json!(0.8);
    aan["max_assistance"] = json!(0.5);
    refused(
        &client,
        ASSISTON,
        exercise("elbow_flexion_extension", "active_assisted", aan),
        &["params.max_assistance"],
    )
    .await;
    // The diagnostic form imposes the rotation: passive only.
    refused(
        &client,
        ASSISTON,
        exercise(
            "sh_rhythm",
            "active",
            json!({"movement": "flexion", "form": "diagnostic", "amplitude_rad": 0.5,
                   "frequency_hz": 0.2, "repetitions": 2}),
        ),
        &["mode"],
    )
    .await;
}

fn available_modes(catalog: &Value, ty: &str) -> Vec<String> {
    catalog["exercises"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["type"] == ty)
        .unwrap_or_else(|| panic!("{ty} is listed"))["modes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["available"] == true)
        .map(|m| m["mode"].as_str().unwrap().to_owned())
        .collect()
}

#[tokio::test]
async fn each_device_lists_its_exercises_with_their_parameters() {
    let app = spawn_app().await;
    // Any role may read it (the dashboard builds its forms from it).
    let client = app.logged_in(Role::Clinician).await;
    let all_modes = ["passive", "active_assisted", "active", "resistive"];

    let r = client
        .get(&format!("/api/v1/devices/{ASSISTON}/exercises"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let a = body(r).await;
    assert_eq!(a["device_id"], ASSISTON);
    assert_eq!(a["model"], "assiston_arm");
    let types = a["exercises"].as_array().unwrap();
    assert_eq!(types.len(), 8);
    for t in types {
        let modes: Vec<&str> = t["modes"]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m["mode"].as_str().unwrap())
            .collect();
        assert_eq!(modes, all_modes, "{}", t["type"]);
        let available = available_modes(&a, t["type"].as_str().unwrap());
        if t["type"] == "pronation_supination" {
            assert_eq!(available, ["active"]);
        } else {
            assert_eq!(available, all_modes, "{}", t["type"]);
        }
    }
    let pronation = &types[7]["modes"][0];
    assert_eq!(pronation["available"], false);
    assert!(
        pronation["reason"]
            .as_str()
            .is_some_and(|r| r.contains("active")),
        "{pronation}"
    );

    // The parameters of elbow flexion in passive mode, with units, ranges and defaults.
    let elbow = types
        .iter()
        .find(|t| t["type"] == "elbow_flexion_extension")
        .unwrap();
    let passive = &elbow["modes"][0];
    assert_eq!(passive["mode"], "passive");
    let params = passive["parameters"].as_array().unwrap();
    let param = |name: &str| {
        params
            .iter()
            .find(|p| p["name"] == name)
            .unwrap_or_else(|| panic!("{name} in {passive}"))
    };
    let center = param("center_rad");
    assert_eq!(center["kind"], "number");
    assert_eq!(center["unit"], "rad");
    assert_eq!(center["required"], true);
    assert_eq!(center["minimum"].as_f64(), Some(0.0));
    assert!((center["maximum"].as_f64().unwrap() - 146f64.to_radians()).abs() < 1e-9);
    assert_eq!(param("repetitions")["kind"], "integer");
    assert_eq!(param("repetitions")["required"], false);
    assert_eq!(param("duration_s")["required"], false);
    let stiffness = param("stiffness_nm_per_rad");
    assert_eq!(stiffness["required"], false);
    assert_eq!(stiffness["default"].as_f64(), Some(85.0));
    for p in params {
        assert!(
            p["description"].as_str().is_some_and(|d| !d.is_empty()),
            "{p}"
        );
    }
    // A choice lists its options.
    let gh = &types[0]["modes"][0]["parameters"];
    let pattern = gh
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "pattern")
        .unwrap();
    assert_eq!(pattern["kind"], "choice");
    assert_eq!(
        pattern["options"],
        json!(["elevation", "protraction", "circle", "figure_eight"])
    );

    let o = body(
        client
            .get(&format!("/api/v1/devices/{OC5}/exercises"))
            .await,
    )
    .await;
    assert_eq!(o["model"], "overconstrained_5dof");
    assert_eq!(o["exercises"].as_array().unwrap().len(), 8);
    let runnable: Vec<&str> = o["exercises"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| {
            t["modes"]
                .as_array()
                .unwrap()
                .iter()
                .any(|m| m["available"] == true)
        })
        .map(|t| t["type"].as_str().unwrap())
        .collect();
    assert_eq!(
        runnable,
        [
            "shoulder_flexion_extension",
            "shoulder_abduction_adduction",
            "internal_external_rotation",
            "elbow_flexion_extension",
            "pronation_supination"
        ]
    );
    for ty in ["gh_mobilisation", "scapular_stabilisation", "sh_rhythm"] {
        assert!(available_modes(&o, ty).is_empty(), "{ty}");
    }

    problem(
        client.get("/api/v1/devices/nope-1/exercises").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(
        app.anonymous()
            .get(&format!("/api/v1/devices/{ASSISTON}/exercises"))
            .await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
}

#[tokio::test]
async fn a_headless_passive_elbow_exercise_tracks_on_both_devices() {
    let app = spawn_app().await;
    let c = app.therapist().await;
    // Centres inside each device's elbow range (AssistOn 0°..146°, 5-DoF 76°..146°).
    for (model, center) in [("assiston_arm", 1.3), ("overconstrained_5dof", 1.9)] {
        let request = json!({
            "device_model": model,
            "patient": {"preset": "healthy"},
            "exercise": exercise("elbow_flexion_extension", "passive", joint(center, 0.3)),
        });
        let r = c.post("/api/v1/simulations", &request).await;
        assert_eq!(r.status(), StatusCode::OK);
        let v = body(r).await;
        assert_eq!(v["outcome"], "completed", "{model}: {v}");
        assert_eq!(v["metrics"]["repetitions"], 2, "{model}");
        let rms = v["metrics"]["rms_error"]["elbow_rad"].as_f64().unwrap();
        let rom = v["metrics"]["range_of_motion"]["elbow_rad"]
            .as_f64()
            .unwrap();
        eprintln!("{model}: elbow RMS error {rms:.4} rad, range of motion {rom:.3} rad");
        // Measured (seeds 1..3): RMS 0.039 rad on AssistOn-Arm, 0.027 rad on the 5-DoF, with
        // the thesis stiffness (85 / 50 N·m/rad) against a healthy arm's tissue and weight;
        // 0.05 rad (2.9°) leaves about 25 % margin on AssistOn-Arm.
        assert!(rms < 0.05, "{model}: elbow RMS error {rms} rad");
        // The elbow did move through most of the commanded 0.6 rad (measured 0.49 / 0.57).
        assert!(rom > 0.4, "{model}: elbow range of motion {rom} rad");

        let id = v["id"].as_str().unwrap();
        let csv = c
            .get(&format!("/api/v1/simulations/{id}/telemetry.csv"))
            .await
            .text()
            .await
            .unwrap();
        let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
        assert!(
            header.contains(&"ref.elbow_rad") && header.contains(&"pos.elbow_rad"),
            "{model}: {header:?}"
        );
    }
}
