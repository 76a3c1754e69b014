//! The deadman: the login that started an exercise sends `{"type":"heartbeat"}` over the
//! device's telemetry WebSocket; a gap of 500 ms is a protective stop (category 2): the arm is
//! decelerated and held with power on, the exercise kept; it never resumes by itself, only
//! when the therapist who started it resumes it, or ends when the therapist lowers the arm
//! to rest or releases it.

use std::time::{Duration, Instant};

use exoarm_server::domain::Role;
use serde_json::{Value, json};

use crate::exercises::circle;
use crate::helpers::{Ws, body};

const BEAT: Duration = Duration::from_millis(150);

/// Beats for `d`, collecting what the server sends meanwhile.
async fn beat_for(ws: &mut Ws, d: Duration) -> Vec<Value> {
    let end = Instant::now() + d;
    let mut seen = Vec::new();
    while Instant::now() < end {
        ws.send_json(&json!({"type": "heartbeat"})).await;
        seen.extend(ws.drain_for(BEAT).await);
    }
    seen
}

fn deadman_event(messages: &[Value]) -> Option<&Value> {
    messages
        .iter()
        .find(|m| m["type"] == "event" && m["kind"] == "deadman")
}

#[tokio::test]
async fn a_lapsed_heartbeat_holds_the_exercise_and_only_its_therapist_resumes_it() {
    let app = crate::helpers::spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let mut ws = therapist.telemetry_ws(&device, 50).await;
    beat_for(&mut ws, Duration::from_millis(300)).await;

    let r = therapist
        .start_exercise(&session, &circle(0.02, 20.0))
        .await;
    assert_eq!(r.status(), 201);
    let exercise = body(r).await["id"].as_str().unwrap().to_owned();
    let seen = beat_for(&mut ws, Duration::from_millis(1500)).await;
    assert!(deadman_event(&seen).is_none(), "beating: {seen:?}");
    assert_eq!(therapist.device(&device).await["state"], "running");

    // The tablet goes silent (its WebSocket stays open: a frozen page, not a closed one).
    let silent_at = Instant::now();
    let mut seen = Vec::new();
    while deadman_event(&seen).is_none() && silent_at.elapsed() < Duration::from_secs(3) {
        seen.extend(ws.drain_for(Duration::from_millis(20)).await);
    }
    let stopped_after = silent_at.elapsed();
    assert!(deadman_event(&seen).is_some(), "no deadman event: {seen:?}");
    // 500 ms after the last beat, which was up to one beat interval before the silence.
    assert!(
        stopped_after >= Duration::from_millis(500) - BEAT
            && stopped_after <= Duration::from_millis(900),
        "deadman after {stopped_after:?}"
    );
    assert_eq!(therapist.device(&device).await["state"], "stopping");

    // Beating again changes nothing: the arm stays held, the exercise kept, until the
    // therapist decides.
    beat_for(&mut ws, Duration::from_millis(1500)).await;
    let d = therapist.device(&device).await;
    assert_eq!(d["state"], "stopping", "{d}");
    assert_eq!(d["protective_stop"]["kind"], "deadman", "{d}");
    assert_eq!(d["protective_stop"]["stop_category"], 2, "{d}");
    assert_eq!(d["protective_stop"]["held"], true, "{d}");
    assert_eq!(
        d["protective_stop"]["actions"],
        json!(["resume", "lower_to_rest", "release"]),
        "{d}"
    );
    let s = therapist.session(&session).await;
    let kinds: Vec<&str> = s["safety_events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["kind"].as_str())
        .collect();
    assert!(kinds.contains(&"deadman"), "stored events: {kinds:?}");

    // Another therapist cannot resume it; the one who started it can, from a live page.
    let other = app.therapist().await;
    let path = format!("/api/v1/sessions/{session}/exercises/{exercise}/resume");
    let r = other.post_empty(&path).await;
    assert_eq!(r.status(), 409, "{}", r.text().await.unwrap());
    let r = therapist.post_empty(&path).await;
    assert_eq!(r.status(), 200);
    let seen = beat_for(&mut ws, Duration::from_millis(2500)).await;
    assert!(deadman_event(&seen).is_none(), "{seen:?}");
    let d = therapist.device(&device).await;
    assert_eq!(d["state"], "running", "{d}");
    assert_eq!(d["protective_stop"], Value::Null, "{d}");
    assert_eq!(d["exercise_id"], exercise.as_str(), "{d}");
}

/// Degrees of `dof` in a telemetry sample.
fn deg(sample: &Value, dof: &str) -> f64 {
    sample["pos"][dof].as_f64().unwrap().to_degrees()
}

#[tokio::test]
async fn a_deadman_stop_during_flexion_holds_the_elbow_and_lowering_to_rest_is_slow() {
    let app = crate::helpers::spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    let mut ws = therapist.telemetry_ws(&device, 100).await;
    beat_for(&mut ws, Duration::from_millis(300)).await;
    let flexion = json!({"type": "shoulder_flexion_extension", "mode": "passive",
        "params": {"center_rad": 0.8, "amplitude_rad": 0.6, "frequency_hz": 0.2, "duration_s": 60}});
    let r = therapist.start_exercise(&session, &flexion).await;
    assert_eq!(r.status(), 201);
    // Beat until the arm is well up (past 60° of flexion).
    let t0 = Instant::now();
    loop {
        let seen = beat_for(&mut ws, BEAT).await;
        let up = seen
            .iter()
            .filter(|m| m["type"] == "telemetry")
            .flat_map(|m| m["samples"].as_array().unwrap().clone())
            .any(|s| deg(&s, "flexion_rad") > 60.0);
        if up {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(15), "never reached 60°");
    }
    // Silence: the deadman stops it; collect 3 s of what the limb does.
    let seen = ws.drain_for(Duration::from_secs(3)).await;
    assert!(deadman_event(&seen).is_some(), "no deadman event");
    let samples: Vec<Value> = seen
        .iter()
        .filter(|m| m["type"] == "telemetry")
        .flat_map(|m| m["samples"].as_array().unwrap().clone())
        .collect();
    let held: Vec<&Value> = samples.iter().filter(|s| s["phase"] == "holding").collect();
    assert!(held.len() > 100, "{} held samples", held.len());
    // From 200 ms into the hold (the catch decelerates the limb) the elbow and the shoulder
    // stay within 2°.
    let settled = &held[20..];
    for dof in ["elbow_rad", "flexion_rad"] {
        let first = deg(settled[0], dof);
        let moved = settled
            .iter()
            .map(|s| (deg(s, dof) - first).abs())
            .fold(0.0, f64::max);
        assert!(moved <= 2.0, "{dof} moved {moved:.2}° while held");
    }
    let d = therapist.device(&device).await;
    assert_eq!(d["protective_stop"]["held"], true, "{d}");

    // Lower to rest: slowly, to the home pose, then idle.
    let r = therapist
        .post_empty(&format!("/api/v1/devices/{device}/lower_to_rest"))
        .await;
    assert_eq!(r.status(), 200);
    let mut lowering = Vec::new();
    let t0 = Instant::now();
    while therapist.device(&device).await["state"] != "idle" {
        assert!(t0.elapsed() < Duration::from_secs(30), "never came to rest");
        for m in ws.drain_for(Duration::from_millis(200)).await {
            if m["type"] == "telemetry" {
                lowering.extend(m["samples"].as_array().unwrap().clone());
            }
        }
    }
    let lowering: Vec<&Value> = lowering
        .iter()
        .filter(|s| s["phase"] == "lowering")
        .collect();
    assert!(lowering.len() > 100, "{} lowering samples", lowering.len());
    // Speeds over 100 ms (10 samples at 100 Hz).
    let mut peak: f64 = 0.0;
    for w in lowering.windows(11) {
        let dt = w[10]["t_s"].as_f64().unwrap() - w[0]["t_s"].as_f64().unwrap();
        if dt > 0.0 {
            peak = peak.max((deg(w[10], "flexion_rad") - deg(w[0], "flexion_rad")).abs() / dt);
        }
    }
    assert!(peak <= 10.0, "lowered at {peak:.1}°/s");
    assert!(peak > 2.0, "it did move: {peak:.1}°/s");
    let last = lowering.last().unwrap();
    assert!(deg(last, "flexion_rad").abs() < 6.0, "rest: {last}");
    let s = therapist.session(&session).await;
    assert_eq!(s["exercises"][0]["state"], "aborted", "{s}");
}

#[tokio::test]
async fn only_the_starting_logins_heartbeats_keep_an_exercise_alive() {
    let app = crate::helpers::spawn_app().await;
    let starter = app.therapist().await;
    let (session, device) = starter.new_session().await;
    let mut own = starter.telemetry_ws(&device, 50).await;
    beat_for(&mut own, Duration::from_millis(300)).await;
    assert_eq!(
        starter
            .start_exercise(&session, &circle(0.02, 20.0))
            .await
            .status(),
        201
    );
    drop(own);
    // Another therapist's and a clinician's dashboards keep beating: not the starter's.
    let other = app.therapist().await;
    let clinician = app.logged_in(Role::Clinician).await;
    let mut a = other.telemetry_ws(&device, 50).await;
    let mut b = clinician.telemetry_ws(&device, 50).await;
    let mut seen = Vec::new();
    let t0 = Instant::now();
    while deadman_event(&seen).is_none() && t0.elapsed() < Duration::from_secs(3) {
        b.send_json(&json!({"type": "heartbeat"})).await;
        seen.extend(beat_for(&mut a, BEAT).await);
    }
    assert!(deadman_event(&seen).is_some(), "{seen:?}");
}

#[tokio::test]
async fn a_client_that_never_beats_is_not_stopped_by_the_deadman() {
    // REST-only clients (automation, the contract's acceptance tests) send no heartbeats:
    // the deadman arms on the starter's first beat, not before.
    let app = crate::helpers::spawn_app().await;
    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    assert_eq!(
        therapist
            .start_exercise(&session, &circle(0.02, 20.0))
            .await
            .status(),
        201
    );
    tokio::time::sleep(Duration::from_millis(1500)).await;
    assert_eq!(therapist.device(&device).await["state"], "running");
}

#[tokio::test]
async fn a_clinic_that_requires_the_live_connection_starts_no_exercise_without_it() {
    let app = crate::helpers::spawn_app().await;
    let admin = app.logged_in(Role::Admin).await;
    let r = admin
        .send(
            reqwest::Method::PATCH,
            "/api/v1/settings/safety",
            Some(&json!({"require_live_connection": "yes"})),
            &[],
        )
        .await;
    let v = crate::helpers::problem(r, reqwest::StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(
        crate::helpers::problem_fields(&v),
        ["require_live_connection"]
    );
    let r = admin
        .send(
            reqwest::Method::PATCH,
            "/api/v1/settings/safety",
            Some(&json!({"require_live_connection": true})),
            &[],
        )
        .await;
    assert_eq!(body(r).await["require_live_connection"], true);

    let therapist = app.therapist().await;
    let (session, device) = therapist.new_session().await;
    // REST alone: refused, saying what to do.
    let r = therapist
        .start_exercise(&session, &circle(0.02, 20.0))
        .await;
    let v = crate::helpers::problem(r, reqwest::StatusCode::CONFLICT).await;
    assert!(v["detail"].as_str().unwrap().contains("live view"), "{v}");
    assert_eq!(therapist.device(&device).await["state"], "idle");
    // Another login's beats do not count for this one.
    let other = app.therapist().await;
    let mut their_ws = other.telemetry_ws(&device, 50).await;
    beat_for(&mut their_ws, Duration::from_millis(300)).await;
    let r = therapist
        .start_exercise(&session, &circle(0.02, 20.0))
        .await;
    assert_eq!(r.status(), 409);

    // With the dashboard connected and beating: started, and the deadman armed from the
    // first tick — silence stops it.
    let mut ws = therapist.telemetry_ws(&device, 50).await;
    beat_for(&mut ws, Duration::from_millis(300)).await;
    let r = therapist
        .start_exercise(&session, &circle(0.02, 20.0))
        .await;
    assert_eq!(r.status(), 201);
    let silent_at = Instant::now();
    let mut seen = Vec::new();
    while deadman_event(&seen).is_none() && silent_at.elapsed() < Duration::from_secs(3) {
        seen.extend(ws.drain_for(Duration::from_millis(20)).await);
    }
    assert!(deadman_event(&seen).is_some(), "no deadman event: {seen:?}");
}
