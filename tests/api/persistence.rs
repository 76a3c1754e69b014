use std::time::Duration;

use reqwest::StatusCode;

use crate::exercises::circle;
use crate::helpers::{body, spawn_app};

#[tokio::test]
async fn sessions_and_telemetry_survive_a_restart() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, _) = client.new_session().await;
    let e = body(client.start_exercise(&session, &circle(0.01, 4.0)).await).await;
    let eid = e["id"].as_str().unwrap().to_owned();
    client
        .wait_exercise_ended(&session, &eid, Duration::from_secs(15))
        .await;
    let before = client
        .telemetry_csv(&session, &eid)
        .await
        .text()
        .await
        .unwrap();
    let rows_before = before.lines().count() - 1;
    // Every sample the loop produced is stored (the loop's own count, in the metrics); a
    // loaded machine may run fewer than 1000 ticks a second, never far fewer.
    let session_json = client.session(&session).await;
    let samples = session_json["exercises"][0]["metrics"]["samples"]
        .as_u64()
        .unwrap() as usize;
    assert_eq!(rows_before, samples, "session {session_json}");
    assert!(
        rows_before > 2000,
        "{rows_before} rows; session {session_json}"
    );

    let app = app.restart().await;
    // Server-side sessions are in the database too: the same cookie still works.
    let client = crate::helpers::Client {
        base: app.address.clone(),
        ..client
    };

    let s = client.session(&session).await;
    assert_eq!(
        s["state"], "interrupted",
        "an open session at shutdown is marked interrupted"
    );
    let ex = &s["exercises"][0];
    assert_eq!(ex["id"], eid.as_str());
    assert_eq!(ex["state"], "completed");
    assert_eq!(ex["metrics"]["samples"].as_u64().unwrap() as usize, samples);
    let r = client.telemetry_csv(&session, &eid).await;
    assert_eq!(r.status(), StatusCode::OK);
    let after = r.text().await.unwrap();
    assert_eq!(after, before, "the telemetry reads back identically");
    // The device is free again and idle.
    let device = client.device_of("assiston_arm").await;
    let d = client.device(&device).await;
    assert_eq!(d["state"], "idle");
    assert!(d["session_id"].is_null());
}
