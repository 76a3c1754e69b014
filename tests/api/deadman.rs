//! The deadman: the login that started an exercise sends `{"type":"heartbeat"}` over the
//! device's telemetry WebSocket; a gap of 500 ms ends the exercise in a protective stop that
//! never resumes by itself.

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
async fn a_lapsed_heartbeat_stops_the_exercise_and_it_never_resumes_by_itself() {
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
    let state = therapist.device(&device).await["state"].clone();
    assert!(state == "stopping" || state == "fault", "{state}");

    // Beating again changes nothing: the stop ends limp, latched, until a reset.
    beat_for(&mut ws, Duration::from_millis(1500)).await;
    assert_eq!(therapist.device(&device).await["state"], "fault");
    let s = therapist.session(&session).await;
    let stored = s["exercises"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == exercise.as_str())
        .unwrap()
        .clone();
    assert_eq!(stored["state"], "aborted", "{stored}");
    let kinds: Vec<&str> = s["safety_events"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|e| e["kind"].as_str())
        .collect();
    assert!(kinds.contains(&"deadman"), "stored events: {kinds:?}");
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
