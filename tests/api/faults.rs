//! Fault injection end to end: on a real server, each fault injected into a simulated device
//! during a running exercise ends it safely, shows up as an event on the telemetry
//! WebSocket and in the stored session, and the loop keeps running (no panic). One test per
//! fault, each on both devices. The tick-level matrix (stop time in ticks) is
//! `control/tests/faults.rs`.

use std::time::{Duration, Instant};

use exoarm_control::sim::faults::Fault;
use serde_json::{Value, json};

use crate::helpers::{TestApp, body, spawn_app};

fn elbow(model: &str) -> Value {
    let center = if model == "assiston_arm" { 1.3 } else { 1.9 };
    json!({"type": "elbow_flexion_extension", "mode": "passive",
           "params": {"center_rad": center, "amplitude_rad": 0.3, "frequency_hz": 0.25, "duration_s": 20}})
}

async fn check(app: &TestApp, fault: Fault, model: &str, expected_kind: &str) {
    let therapist = app.therapist().await;
    let patient = therapist.new_patient().await;
    let device = therapist.device_of(model).await;
    let r = therapist.open_session(&patient, &device).await;
    assert_eq!(r.status(), 201);
    let session = body(r).await["id"].as_str().unwrap().to_owned();
    let r = therapist.start_exercise(&session, &elbow(model)).await;
    assert_eq!(r.status(), 201, "{model}");
    let exercise = body(r).await["id"].as_str().unwrap().to_owned();
    let mut ws = therapist.telemetry_ws(&device, 50).await;
    ws.drain_for(Duration::from_millis(300)).await;

    let handle = app.device_handle(&device);
    let ticks_before = handle
        .stats
        .ticks
        .load(std::sync::atomic::Ordering::Relaxed);
    assert!(handle.inject_fault(fault));
    let t0 = Instant::now();
    let mut seen = Vec::new();
    let has_event = |seen: &[Value]| {
        seen.iter()
            .any(|m| m["type"] == "event" && expected_kind.split('|').any(|k| m["kind"] == k))
    };
    while !has_event(&seen) && t0.elapsed() < Duration::from_secs(3) {
        seen.extend(ws.drain_for(Duration::from_millis(50)).await);
    }
    handle.inject_fault(Fault::None);
    assert!(
        has_event(&seen),
        "{fault:?} on {model}: no `{expected_kind}` event in {:?}",
        seen.iter()
            .filter(|m| m["type"] != "telemetry")
            .collect::<Vec<_>>()
    );
    // The therapist reads what happened, not a code name (`elbow_rad`, `ee_fx_n`).
    for m in seen.iter().filter(|m| m["type"] == "event") {
        let detail = m["detail"].as_str().unwrap();
        assert!(!detail.contains('_'), "{fault:?} on {model}: {detail}");
        assert!(m["count"].as_u64().is_some_and(|c| c >= 1), "{m}");
    }
    let state = therapist.device(&device).await["state"].clone();
    assert!(
        state == "stopping" || state == "fault",
        "{fault:?} on {model}: device {state}"
    );
    // Stored: the exercise aborted, the event with the session.
    let deadline = Instant::now() + Duration::from_secs(3);
    loop {
        let s = therapist.session(&session).await;
        let ex_state = s["exercises"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == exercise.as_str())
            .map(|e| e["state"].clone());
        let stored = s["safety_events"]
            .as_array()
            .unwrap()
            .iter()
            .any(|e| expected_kind.split('|').any(|k| e["kind"] == k));
        if stored && ex_state == Some(json!("aborted")) {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "{fault:?} on {model}: stored {s:#}"
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    // No panic: the loop thread still ticks.
    tokio::time::sleep(Duration::from_millis(100)).await;
    let ticks_after = handle
        .stats
        .ticks
        .load(std::sync::atomic::Ordering::Relaxed);
    assert!(
        ticks_after > ticks_before + 50,
        "{fault:?} on {model}: loop stalled"
    );
}

async fn both_devices(fault: Fault, expected_kind: &str) {
    let app = spawn_app().await;
    for model in ["assiston_arm", "overconstrained_5dof"] {
        check(&app, fault, model, expected_kind).await;
    }
}

#[tokio::test]
async fn sensor_dropout_ends_safe_on_both_devices() {
    both_devices(Fault::SensorDropout, "sensor_fault").await;
}

#[tokio::test]
async fn a_frozen_sensor_frame_ends_safe_on_both_devices() {
    both_devices(Fault::FrozenValue, "sensor_fault").await;
}

#[tokio::test]
async fn a_nan_reading_ends_safe_on_both_devices() {
    both_devices(Fault::Nan, "sensor_fault").await;
}

#[tokio::test]
async fn an_encoder_jump_ends_safe_on_both_devices() {
    // A late tick (a loaded machine) stretches the period the jump limit allows for, and the
    // supervisor's speed check, evaluated on the same tick, may name the jump first: either
    // way the protective stop follows (the control-level fault matrix pins `sensor_fault`).
    both_devices(Fault::EncoderJump, "sensor_fault|velocity_limit").await;
}

#[tokio::test]
async fn a_saturated_force_sensor_ends_safe_on_both_devices() {
    both_devices(Fault::ForceSaturation, "sensor_fault").await;
}

#[tokio::test]
async fn an_actuator_not_responding_ends_safe_on_both_devices() {
    both_devices(Fault::ActuatorNotResponding, "actuator_fault").await;
}

#[tokio::test]
async fn a_streak_of_loop_overruns_ends_safe_on_both_devices() {
    both_devices(Fault::LoopOverrun, "loop_overrun").await;
}

#[tokio::test]
async fn a_clock_going_backwards_ends_safe_on_both_devices() {
    both_devices(Fault::ClockBackwards, "sensor_fault").await;
}
