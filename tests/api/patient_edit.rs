//! Editing patients (`PATCH /patients/{id}`), their prescription limits (enforced when an
//! exercise starts and in simulations) and their session history (`GET /patients/{id}/sessions`).

use std::time::Duration;

use exoarm_server::domain::Role;
use reqwest::StatusCode;
use serde_json::{Value, json};

use crate::helpers::{Client, body, problem, problem_fields, spawn_app};

async fn patch(client: &Client, id: &str, b: &Value) -> reqwest::Response {
    let mut rb = client
        .http
        .patch(format!("{}/api/v1/patients/{id}", client.base))
        .json(b);
    if let Some(c) = &client.cookie {
        rb = rb.header(reqwest::header::COOKIE, c);
    }
    rb.send().await.expect("request sent")
}

async fn patient(client: &Client, id: &str) -> Value {
    let r = client.get(&format!("/api/v1/patients/{id}")).await;
    assert_eq!(r.status(), StatusCode::OK);
    body(r).await
}

/// An elbow exercise on the AssistOn-Arm: `center ± amplitude` rad, 0.5 Hz, `reps` cycles.
fn elbow(center: f64, amplitude: f64, reps: u32) -> Value {
    json!({"type": "elbow_flexion_extension", "mode": "passive",
           "params": {"center_rad": center, "amplitude_rad": amplitude, "frequency_hz": 0.5, "repetitions": reps}})
}

/// Starts `exercise` once the device is idle and its simulated arm back at home (a start right
/// after an exercise may meet the arm still settling: 409), within 10 s; returns its id.
async fn start_when_ready(
    client: &Client,
    session: &str,
    device: &str,
    exercise: &Value,
) -> String {
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    loop {
        if client.device(device).await["state"] == "idle" {
            let r = client.start_exercise(session, exercise).await;
            let status = r.status();
            let v = body(r).await;
            if status == StatusCode::CREATED {
                return v["id"].as_str().unwrap().to_owned();
            }
            assert_eq!(status, StatusCode::CONFLICT, "{v}");
        }
        assert!(
            tokio::time::Instant::now() < deadline,
            "the device did not get ready"
        );
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// A patch prescribing 60°..100° of elbow flexion.
fn elbow_60_to_100() -> Value {
    json!({"prescription": {"elbow_flexion_extension": {
        "min_rad": 60f64.to_radians(), "max_rad": 100f64.to_radians()}}})
}

#[tokio::test]
async fn a_patch_updates_and_persists_the_fields_it_names() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let r = client
        .create_patient(&json!({"display_name": "P. Before", "affected_side": "left", "height_m": 1.7, "notes": "first"}))
        .await;
    let created = body(r).await;
    let id = created["id"].as_str().unwrap();
    assert_eq!(created["prescription"], json!({}));
    assert_eq!(created["updated_at"], Value::Null);

    let r = patch(
        &client,
        id,
        &json!({
            "display_name": "P. After",
            "affected_side": "right",
            "mass_kg": 70.5,
            "upper_arm_length_m": 0.3,
            "notes": null,
            "prescription": {"elbow_flexion_extension": {"min_rad": 0.3, "max_rad": 2.0},
                             "shoulder_flexion_extension": {"min_rad": -0.2, "max_rad": 1.4}}
        }),
    )
    .await;

    assert_eq!(r.status(), StatusCode::OK);
    let updated = body(r).await;
    assert_eq!(updated["display_name"], "P. After");
    assert!(updated["updated_at"].is_string());
    let fetched = patient(&client, id).await;
    assert_eq!(fetched, updated, "GET shows what PATCH returned");
    assert_eq!(fetched["affected_side"], "right");
    assert_eq!(fetched["mass_kg"], 70.5);
    assert_eq!(fetched["upper_arm_length_m"], 0.3);
    assert_eq!(fetched["height_m"], 1.7, "a field not named is kept");
    assert_eq!(
        fetched["notes"],
        Value::Null,
        "null clears an optional field"
    );
    assert_eq!(fetched["created_at"], created["created_at"]);
    assert_eq!(
        fetched["prescription"],
        json!({"elbow_flexion_extension": {"min_rad": 0.3, "max_rad": 2.0},
               "shoulder_flexion_extension": {"min_rad": -0.2, "max_rad": 1.4}})
    );
    // The list shows it too.
    let list = body(client.get("/api/v1/patients").await).await;
    assert_eq!(list[0]["prescription"], fetched["prescription"]);

    // The prescription is replaced as a whole; null clears it.
    let r = patch(
        &client,
        id,
        &json!({"prescription": {"pronation_supination": {"min_rad": -0.5, "max_rad": 0.5}}}),
    )
    .await;
    assert_eq!(
        body(r).await["prescription"],
        json!({"pronation_supination": {"min_rad": -0.5, "max_rad": 0.5}})
    );
    let r = patch(&client, id, &json!({"prescription": null})).await;
    assert_eq!(body(r).await["prescription"], json!({}));
    // A patient sent back as read (with its read-only fields) is accepted.
    let mut back = patient(&client, id).await;
    back["display_name"] = json!("P. Again");
    let r = patch(&client, id, &back).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["display_name"], "P. Again");
}

#[tokio::test]
async fn invalid_fields_are_422_naming_each_and_change_nothing() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let id = client.new_patient().await;
    let before = patient(&client, &id).await;

    let r = patch(
        &client,
        &id,
        &json!({
            "display_name": "Changed",
            "height_m": 7.0,
            "affected_side": null,
            "prescription": {
                "elbow_flexion_extension": {"min_rad": 0.3, "max_rad": 3.0},
                "pronation_supination": {"min_rad": 0.5, "max_rad": 0.2},
                "shoulder_abduction_adduction": {"min_rad": 0.1},
                "wrist_flexion": {"min_rad": 0.0, "max_rad": 0.1}
            }
        }),
    )
    .await;

    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    let mut fields = problem_fields(&v);
    fields.sort();
    assert_eq!(
        fields,
        [
            "affected_side",
            "height_m",
            "prescription.elbow_flexion_extension.max_rad",
            "prescription.pronation_supination.max_rad",
            "prescription.shoulder_abduction_adduction.max_rad",
            "prescription.wrist_flexion",
        ],
        "{v}"
    );
    let elbow = v["errors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["field"] == "prescription.elbow_flexion_extension.max_rad")
        .unwrap();
    assert!(
        elbow["message"].as_str().unwrap().contains("146.0°"),
        "names the human range: {elbow}"
    );
    assert_eq!(patient(&client, &id).await, before, "nothing changed");

    // min = max is refused too; an unknown field is named.
    let r = patch(
        &client,
        &id,
        &json!({"prescription": {"elbow_flexion_extension": {"min_rad": 1.0, "max_rad": 1.0}}, "heigth_m": 1.7}),
    )
    .await;
    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    let mut fields = problem_fields(&v);
    fields.sort();
    assert_eq!(
        fields,
        ["heigth_m", "prescription.elbow_flexion_extension.max_rad"]
    );
    assert_eq!(patient(&client, &id).await, before);
}

#[tokio::test]
async fn only_therapists_and_admins_edit_patients() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let id = therapist.new_patient().await;
    let before = patient(&therapist, &id).await;

    let clinician = app.logged_in(Role::Clinician).await;
    problem(
        patch(&clinician, &id, &json!({"display_name": "Clinician"})).await,
        StatusCode::FORBIDDEN,
    )
    .await;
    problem(
        patch(&app.anonymous(), &id, &json!({"display_name": "Nobody"})).await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    assert_eq!(patient(&therapist, &id).await, before);
    let admin = app.logged_in(Role::Admin).await;
    let r = patch(&admin, &id, &json!({"display_name": "Admin edit"})).await;
    assert_eq!(r.status(), StatusCode::OK);
    problem(
        patch(&therapist, "pat_nope", &json!({"display_name": "X"})).await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(
        therapist.get("/api/v1/patients/pat_nope/sessions").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(
        app.anonymous()
            .get(&format!("/api/v1/patients/{id}/sessions"))
            .await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
}

#[tokio::test]
async fn the_session_history_lists_sessions_newest_first_with_exercise_counts_and_minutes() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let patient_id = client.new_patient().await;
    let device = client.device_of("assiston_arm").await;
    let empty = body(
        client
            .get(&format!("/api/v1/patients/{patient_id}/sessions"))
            .await,
    )
    .await;
    assert_eq!(empty, json!([]));

    // A first session without exercises, closed.
    let first = body(client.open_session(&patient_id, &device).await).await;
    let first_id = first["id"].as_str().unwrap().to_owned();
    client
        .post_empty(&format!("/api/v1/sessions/{first_id}/close"))
        .await;
    // A second with two short exercises (2 cycles at 0.5 Hz: 4 s each).
    let second = body(client.open_session(&patient_id, &device).await).await;
    let session = second["id"].as_str().unwrap().to_owned();
    let ie = json!({"type": "internal_external_rotation", "mode": "passive",
                    "params": {"center_rad": 0.0, "amplitude_rad": 0.2, "frequency_hz": 0.5, "repetitions": 2}});
    for exercise in [elbow(1.3, 0.2, 2), ie] {
        let eid = start_when_ready(&client, &session, &device, &exercise).await;
        let ended = client
            .wait_exercise_ended(&session, &eid, Duration::from_secs(20))
            .await;
        assert_eq!(ended["state"], "completed");
    }
    // The metrics are stored when the exercise has ended.
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    let history = loop {
        let h = body(
            client
                .get(&format!("/api/v1/patients/{patient_id}/sessions"))
                .await,
        )
        .await;
        if h[0]["exercise_minutes"].as_f64().unwrap() > 7.5 / 60.0
            || tokio::time::Instant::now() > deadline
        {
            break h;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    };

    let list = history.as_array().unwrap();
    assert_eq!(list.len(), 2, "{history}");
    let newest = &list[0];
    assert_eq!(newest["id"], session.as_str());
    assert_eq!(newest["device_id"], device.as_str());
    assert_eq!(newest["device_model"], "assiston_arm");
    assert_eq!(newest["state"], "open");
    assert!(newest["started_at"].is_string());
    assert_eq!(newest["ended_at"], Value::Null);
    assert_eq!(newest["exercise_count"], 2);
    assert_eq!(
        newest["exercise_types"],
        json!(["elbow_flexion_extension", "internal_external_rotation"])
    );
    let minutes = newest["exercise_minutes"].as_f64().unwrap();
    assert!(
        (7.5 / 60.0..=9.0 / 60.0).contains(&minutes),
        "two 4 s exercises: {minutes} min"
    );
    let older = &list[1];
    assert_eq!(older["id"], first_id.as_str());
    assert_eq!(older["state"], "closed");
    assert!(older["ended_at"].is_string());
    assert_eq!(older["exercise_count"], 0);
    assert_eq!(older["exercise_types"], json!([]));
    assert_eq!(older["exercise_minutes"], 0.0);
    // Any role reads it.
    let clinician = app.logged_in(Role::Clinician).await;
    let r = clinician
        .get(&format!("/api/v1/patients/{patient_id}/sessions"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
}

#[tokio::test]
async fn an_exercise_leaving_the_prescription_is_422_and_the_device_stays_idle() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let patient_id = client.new_patient().await;
    // Elbow 60°..100°.
    let r = patch(&client, &patient_id, &elbow_60_to_100()).await;
    assert_eq!(r.status(), StatusCode::OK);
    let device = client.device_of("assiston_arm").await;
    let session = body(client.open_session(&patient_id, &device).await).await["id"]
        .as_str()
        .unwrap()
        .to_owned();

    // 1.3 ± 0.4 rad = 51.6°..97.4°: inside the device range, outside the prescription.
    let r = client.start_exercise(&session, &elbow(1.3, 0.4, 2)).await;

    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&v), ["params.amplitude_rad"]);
    let message = v["errors"][0]["message"].as_str().unwrap();
    assert!(
        message.contains("prescribed range 60.0° .. 100.0°")
            && message.contains("elbow flexion/extension"),
        "{message}"
    );
    // A centre outside the prescription is blamed on the centre.
    let r = client.start_exercise(&session, &elbow(0.9, 0.05, 2)).await;
    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&v), ["params.center_rad"]);
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(client.device(&device).await["state"], "idle");
    assert!(
        client.session(&session).await["exercises"]
            .as_array()
            .unwrap()
            .is_empty(),
        "nothing was started or recorded"
    );
    // Within the prescription it runs (the home posture at 90° is not checked).
    let r = client.start_exercise(&session, &elbow(1.3, 0.2, 1)).await;
    assert_eq!(r.status(), StatusCode::CREATED);
    // Other movements are not limited.
    let eid = body(r).await["id"].as_str().unwrap().to_owned();
    client
        .wait_exercise_ended(&session, &eid, Duration::from_secs(20))
        .await;
}

#[tokio::test]
async fn a_simulation_with_patient_id_obeys_the_prescription() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let patient_id = client.new_patient().await;
    let r = patch(&client, &patient_id, &elbow_60_to_100()).await;
    assert_eq!(r.status(), StatusCode::OK);
    let too_wide = elbow(1.3, 0.4, 2);
    let request = |patient: Value, top: Option<&str>| {
        let mut v =
            json!({"device_model": "assiston_arm", "patient": patient, "exercise": too_wide});
        if let Some(id) = top {
            v["patient_id"] = json!(id);
        }
        v
    };

    // Without a patient the device range is all that limits it.
    let r = client
        .post(
            "/api/v1/simulations",
            &request(json!({"preset": "healthy"}), None),
        )
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    // With the patient, at the top level or inside `patient`, the prescription applies.
    for (patient, top) in [
        (json!({"preset": "healthy"}), Some(patient_id.as_str())),
        (json!({"preset": "healthy", "patient_id": patient_id}), None),
    ] {
        let r = client
            .post("/api/v1/simulations", &request(patient, top))
            .await;
        let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
        assert_eq!(problem_fields(&v), ["exercise.params.amplitude_rad"]);
    }
    // Within it the simulation runs and says for whom.
    let r = client
        .post(
            "/api/v1/simulations",
            &json!({"device_model": "assiston_arm", "patient_id": patient_id, "exercise": elbow(1.3, 0.2, 2)}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(body(r).await["patient"]["patient_id"], patient_id.as_str());
    // An unknown patient is named.
    let r = client
        .post(
            "/api/v1/simulations",
            &request(json!({"preset": "healthy"}), Some("pat_nope")),
        )
        .await;
    let v = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(problem_fields(&v), ["patient_id"]);
}

#[tokio::test]
async fn the_catalogue_narrows_joint_exercises_to_a_patients_prescription() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let patient_id = client.new_patient().await;
    // Elbow 60°..100°; shoulder flexion 0°..80° (anatomical: below the 5-DoF device's 90°..130°).
    let r = patch(
        &client,
        &patient_id,
        &json!({"prescription": {
            "elbow_flexion_extension": {"min_rad": 60f64.to_radians(), "max_rad": 100f64.to_radians()},
            "shoulder_flexion_extension": {"min_rad": 0.0, "max_rad": 80f64.to_radians()}}}),
    )
    .await;
    assert_eq!(r.status(), StatusCode::OK);
    let param = |catalogue: &Value, ty: &str, mode: &str, name: &str| -> Value {
        let exercise = catalogue["exercises"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["type"] == ty)
            .unwrap()
            .clone();
        let mode = exercise["modes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["mode"] == mode)
            .unwrap()
            .clone();
        if name.is_empty() {
            return mode;
        }
        mode["parameters"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["name"] == name)
            .unwrap()
            .clone()
    };

    let arm = client.device_of("assiston_arm").await;
    let plain = body(
        client
            .get(&format!("/api/v1/devices/{arm}/exercises"))
            .await,
    )
    .await;
    let narrowed = body(
        client
            .get(&format!(
                "/api/v1/devices/{arm}/exercises?patient_id={patient_id}"
            ))
            .await,
    )
    .await;
    let center = param(
        &narrowed,
        "elbow_flexion_extension",
        "passive",
        "center_rad",
    );
    let close = |v: &Value, deg: f64| (v.as_f64().unwrap() - deg.to_radians()).abs() < 1e-9;
    assert!(
        close(&center["minimum"], 60.0) && close(&center["maximum"], 100.0),
        "{center}"
    );
    let amplitude = param(
        &narrowed,
        "elbow_flexion_extension",
        "passive",
        "amplitude_rad",
    );
    assert!(close(&amplitude["maximum"], 20.0), "{amplitude}");
    // Movements without a limit are as without a patient.
    assert_eq!(
        param(
            &narrowed,
            "internal_external_rotation",
            "passive",
            "center_rad"
        ),
        param(
            &plain,
            "internal_external_rotation",
            "passive",
            "center_rad"
        )
    );
    // On the 5-DoF device shoulder flexion is measured above the transverse plane (+90°):
    // nothing it allows lies within 0°..80°.
    let oc5 = client.device_of("overconstrained_5dof").await;
    let narrowed = body(
        client
            .get(&format!(
                "/api/v1/devices/{oc5}/exercises?patient_id={patient_id}"
            ))
            .await,
    )
    .await;
    let mode = param(&narrowed, "shoulder_flexion_extension", "passive", "");
    assert_eq!(mode["available"], false, "{mode}");
    assert_eq!(mode["field"], "params.center_rad");
    let v = problem(
        client
            .get(&format!(
                "/api/v1/devices/{arm}/exercises?patient_id=pat_nope"
            ))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(problem_fields(&v), ["patient_id"]);
}

#[tokio::test]
async fn a_prescription_narrowed_during_an_exercise_holds_it_at_once_and_a_wider_one_does_not() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let patient_id = therapist.session(&session).await["patient_id"]
        .as_str()
        .unwrap()
        .to_owned();
    // 1.0 .. 1.6 rad of elbow flexion, for a while.
    let r = therapist
        .start_exercise(&session, &elbow(1.3, 0.3, 20))
        .await;
    assert_eq!(r.status(), StatusCode::CREATED);
    tokio::time::sleep(Duration::from_millis(500)).await;
    // Wider than the movement: nothing changes.
    let wide =
        json!({"prescription": {"elbow_flexion_extension": {"min_rad": 0.5, "max_rad": 2.0}}});
    assert_eq!(
        patch(&therapist, &patient_id, &wide).await.status(),
        StatusCode::OK
    );
    tokio::time::sleep(Duration::from_millis(500)).await;
    assert_eq!(therapist.device(&device).await["state"], "running");
    // Narrower: the running exercise is held.
    let narrow =
        json!({"prescription": {"elbow_flexion_extension": {"min_rad": 1.2, "max_rad": 2.0}}});
    assert_eq!(
        patch(&therapist, &patient_id, &narrow).await.status(),
        StatusCode::OK
    );
    let t0 = std::time::Instant::now();
    loop {
        let d = therapist.device(&device).await;
        if d["protective_stop"]["kind"] == "position_limit" {
            assert_eq!(d["state"], "stopping", "{d}");
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(2), "{d}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // The event is stored by the recorder after the tick that raised it.
    let t0 = std::time::Instant::now();
    loop {
        let events = therapist.session(&session).await["safety_events"].clone();
        if events.as_array().unwrap().iter().any(|e| {
            e["detail"]
                .as_str()
                .unwrap_or("")
                .contains("prescription was narrowed")
        }) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "{events}");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}
