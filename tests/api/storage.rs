//! A full disk (issue 21): the database stops taking writes during an exercise. The E-STOP
//! still answers at once, the exercise ends in a protective stop the operator sees
//! ("recording failed"), `/health` says the database cannot be written, new exercises and
//! logins are refused with 503 (not 500), and once writes work again the exercise's row is
//! repaired without a restart.
//!
//! The disk filling up is SQLite's own `SQLITE_FULL`: every connection of the server's pool
//! gets a `max_page_count` a few pages above the database's size (the quota a full disk
//! imposes), then back.

use std::time::{Duration, Instant};

use serde_json::{Value, json};

use crate::helpers::{PASSWORD, TestApp, body, spawn_app};

async fn set_page_quota(app: &TestApp, pages: i64) {
    exoarm_server::db::set_page_quota(&app.pool, pages)
        .await
        .expect("the pragma on every connection");
}

async fn page_count(app: &TestApp) -> i64 {
    exoarm_server::db::page_count(&app.pool).await.unwrap()
}

async fn health(app: &TestApp) -> Value {
    body(app.anonymous().get("/health").await).await
}

#[tokio::test]
async fn a_full_disk_stops_the_exercise_under_control_and_never_the_estop() {
    let app = spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let elbow = json!({"type": "elbow_flexion_extension", "mode": "passive",
        "params": {"center_rad": 1.3, "amplitude_rad": 0.3, "frequency_hz": 0.25, "duration_s": 60}});
    let r = therapist.start_exercise(&session, &elbow).await;
    assert_eq!(r.status(), 201);
    let exercise = body(r).await["id"].as_str().unwrap().to_owned();
    let mut ws = therapist.telemetry_ws(&device, 50).await;
    assert_eq!(health(&app).await["database"]["writable"], true);

    // The disk fills: a few pages of room left, a second or two of telemetry.
    let pages = page_count(&app).await;
    set_page_quota(&app, pages + 4).await;
    let t0 = Instant::now();
    let mut seen = Vec::new();
    let stopped = |seen: &[Value]| {
        seen.iter()
            .any(|m| m["type"] == "event" && m["kind"] == "recording_failed")
    };
    while !stopped(&seen) && t0.elapsed() < Duration::from_secs(10) {
        seen.extend(ws.drain_for(Duration::from_millis(100)).await);
    }
    assert!(stopped(&seen), "no recording_failed event");
    println!(
        "recording failure to protective stop: {:?} after the quota",
        t0.elapsed()
    );
    let event = seen
        .iter()
        .find(|m| m["kind"] == "recording_failed")
        .unwrap();
    let detail = event["detail"].as_str().unwrap();
    assert!(detail.starts_with("Recording failed:"), "{detail}");
    let d = therapist.device(&device).await;
    assert_eq!(d["state"], "stopping", "held, not dropped: {d}");
    assert_eq!(d["protective_stop"]["kind"], "recording_failed", "{d}");

    let h = health(&app).await;
    assert_eq!(h["status"], "degraded", "{h}");
    assert_eq!(h["database"]["writable"], false, "{h}");
    assert!(h["database"]["free_bytes"].as_u64().is_some(), "{h}");

    // The E-STOP needs nothing but memory: it answers at once, and the device latches.
    let t = Instant::now();
    let r = therapist
        .post_empty(&format!("/api/v1/devices/{device}/estop"))
        .await;
    let took = t.elapsed();
    assert_eq!(r.status(), 200, "{}", r.text().await.unwrap());
    println!("E-STOP with the database full: {took:?}");
    assert!(took < Duration::from_millis(500), "{took:?}");
    assert_eq!(therapist.device(&device).await["state"], "estop");

    // Nothing new starts while nothing can be recorded; a login says why (503, not 500).
    let r = therapist.start_exercise(&session, &elbow).await;
    assert_eq!(r.status(), 503);
    let p = body(r).await;
    assert!(p["detail"].as_str().unwrap().contains("disk"), "{p}");
    let mut other = app.anonymous();
    let r = other.login("therapist", PASSWORD).await;
    assert!(r.status() == 503 || r.status() == 401, "{}", r.status());

    // Room again: writes resume by themselves, the exercise's row is closed.
    set_page_quota(&app, 1 << 30).await;
    let t0 = Instant::now();
    while health(&app).await["database"]["writable"] != true {
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "never writable again"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let t0 = Instant::now();
    loop {
        let s = therapist.session(&session).await;
        let row = s["exercises"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == exercise.as_str())
            .unwrap()
            .clone();
        if row["state"] == "aborted" {
            assert!(row["ended_at"].is_string(), "{row}");
            let kinds: Vec<&str> = s["safety_events"]
                .as_array()
                .unwrap()
                .iter()
                .filter_map(|e| e["kind"].as_str())
                .collect();
            assert!(kinds.contains(&"recording_failed"), "{kinds:?}");
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "row still {row}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    assert_eq!(health(&app).await["status"], "ok");
}
