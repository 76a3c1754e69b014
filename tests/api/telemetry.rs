use std::time::Duration;

use reqwest::StatusCode;
use serde_json::Value;

use crate::exercises::circle;
use crate::helpers::{body, problem, spawn_app};

/// Column index by header name.
fn column(header: &[&str], name: &str) -> usize {
    header
        .iter()
        .position(|h| *h == name)
        .unwrap_or_else(|| panic!("column {name} in {header:?}"))
}

#[tokio::test]
async fn websocket_frames_arrive_in_sequence_and_the_gh_centre_tracks_its_reference() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;
    let mut ws = client.telemetry_ws(&device, 50).await;
    let first = ws.next_json(Duration::from_secs(2)).await;
    assert_eq!(first["type"], "state");

    let r = client.start_exercise(&session, &circle(0.02, 6.0)).await;
    assert_eq!(r.status(), StatusCode::CREATED);

    let mut last_seq = 0u64;
    let mut tracked: Vec<(f64, f64)> = Vec::new();
    let mut messages = 0;
    let mut assisted = 0;
    let mut largest_gh_effort_n: f64 = 0.0;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(4);
    while tokio::time::Instant::now() < deadline {
        ws.send_json(&serde_json::json!({"type": "heartbeat"}))
            .await;
        let m = ws.next_of_type("telemetry", Duration::from_secs(2)).await;
        let seq = m["seq"].as_u64().unwrap();
        assert!(
            last_seq == 0 || seq == last_seq + 1,
            "seq {seq} after {last_seq}"
        );
        last_seq = seq;
        messages += 1;
        for s in m["samples"].as_array().unwrap() {
            if let (Some(r), Some(p)) = (s["ref"]["gh_x_m"].as_f64(), s["pos"]["gh_x_m"].as_f64()) {
                tracked.push((r, p));
            }
            // A passive exercise gives full support; without an exercise there is none.
            if s["phase"] == "steady" {
                assert_eq!(s["assistance"].as_f64(), Some(1.0), "{s}");
                assisted += 1;
                // What the device applies on the DoFs it drives, none on what it only measures.
                let gh = s["effort"]["gh_x_m"].as_f64().expect("GH effort");
                largest_gh_effort_n = largest_gh_effort_n.max(gh.abs());
                assert!(s["effort"].get("pronation_rad").is_none(), "{s}");
            }
        }
    }
    // At most about 20 messages a second, 50 samples a second.
    assert!((40..=100).contains(&messages), "{messages} messages in 4 s");
    assert!(
        tracked.len() >= 150,
        "{} samples with a reference",
        tracked.len()
    );
    let span = tracked.iter().map(|t| t.0).fold(f64::MIN, f64::max)
        - tracked.iter().map(|t| t.0).fold(f64::MAX, f64::min);
    assert!(span > 0.02, "the reference moved through {span} m");
    let rms =
        (tracked.iter().map(|(r, p)| (r - p).powi(2)).sum::<f64>() / tracked.len() as f64).sqrt();
    assert!(rms < 0.003, "RMS tracking error {rms} m");
    assert!(
        assisted > 0,
        "no steady-phase sample carried the support level"
    );
    // Moving the GH centre 20 mm around its circle against the girdle takes newtons.
    assert!(
        largest_gh_effort_n > 1.0,
        "largest GH effort {largest_gh_effort_n} N"
    );
}

#[tokio::test]
async fn a_stopped_exercise_has_about_1000_csv_rows_per_second() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let (session, device) = client.new_session().await;
    let ticks = |c: &crate::helpers::Client| {
        let c = c.clone();
        let device = device.clone();
        async move {
            let r = body(c.get(&format!("/api/v1/devices/{device}/loop")).await).await;
            (std::time::Instant::now(), r["ticks"].as_f64().unwrap())
        }
    };
    let e = body(client.start_exercise(&session, &circle(0.015, 30.0)).await).await;
    let eid = e["id"].as_str().unwrap().to_owned();
    let (w0, k0) = ticks(&client).await;

    tokio::time::sleep(Duration::from_secs(2)).await;
    // The loop's own rate over the same span: on a loaded machine it falls below 1 kHz (late
    // ticks integrate the longer period), and the telemetry follows it tick for tick.
    let (w1, k1) = ticks(&client).await;
    let loop_rate = (k1 - k0) / (w1 - w0).as_secs_f64();
    let r = client
        .post_empty(&format!("/api/v1/sessions/{session}/exercises/{eid}/stop"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let ended = client
        .wait_exercise_ended(&session, &eid, Duration::from_secs(10))
        .await;

    let r = client.telemetry_csv(&session, &eid).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(
        r.headers()["content-type"]
            .to_str()
            .unwrap()
            .starts_with("text/csv")
    );
    let text = r.text().await.unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "t_s");
    for c in [
        "ref.gh_x_m",
        "pos.gh_x_m",
        "ref.gh_z_m",
        "pos.gh_z_m",
        "force.ee_fx_n",
    ] {
        column(&header, c);
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert!(rows.iter().all(|r| r.len() == header.len()));
    let t: Vec<f64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    let duration_s = t.last().unwrap() - t.first().unwrap();
    assert!(duration_s > 2.0, "recorded {duration_s} s");
    let rate = (rows.len() - 1) as f64 / duration_s;
    // The loop publishes its tick count every 250 ticks, so its rate is known to a few %.
    assert!(loop_rate > 500.0, "the loop ran at {loop_rate} Hz");
    assert!(
        (rate / loop_rate.min(1000.0) - 1.0).abs() < 0.08 && rate <= 1050.0,
        "{} rows over {duration_s} s = {rate}/s, the loop ran at {loop_rate} Hz",
        rows.len()
    );
    let backwards: Vec<_> = t
        .windows(2)
        .enumerate()
        .filter(|(_, w)| w[1] <= w[0])
        .take(3)
        .collect();
    assert!(backwards.is_empty(), "time increases: {backwards:?}");
    // The stored metrics agree with the samples.
    let metrics: &Value = &ended["metrics"];
    assert_eq!(metrics["samples"].as_u64().unwrap() as usize, rows.len());
    // Each sample carries the GH effort (newtons, the 3RRP's task wrench), none on the arm
    // angles the wrench is made of, and full support while the passive circle runs.
    let (effort, arm, support, phase) = (
        column(&header, "effort.gh_x_m"),
        column(&header, "effort.rrp_q1_rad"),
        column(&header, "support"),
        column(&header, "phase"),
    );
    let gh: Vec<f64> = rows
        .iter()
        .filter_map(|r| r[effort].parse::<f64>().ok())
        .collect();
    assert!(
        gh.len() as f64 > 0.99 * rows.len() as f64,
        "{} GH efforts",
        gh.len()
    );
    let peak = gh.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    assert!(peak > 1.0 && peak < 200.0, "peak GH effort {peak} N");
    assert!(rows.iter().all(|r| r[arm].is_empty()));
    let steady: Vec<&Vec<&str>> = rows.iter().filter(|r| r[phase] == "steady").collect();
    assert!(!steady.is_empty());
    assert!(
        steady.iter().all(|r| r[support] == "1"),
        "support in steady phase"
    );
}

#[tokio::test]
async fn a_websocket_without_a_cookie_or_with_a_bad_rate_is_refused() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let device = client.device_of("assiston_arm").await;
    let anon = app.anonymous();
    problem(
        anon.get(&format!("/api/v1/devices/{device}/telemetry"))
            .await,
        StatusCode::UNAUTHORIZED,
    )
    .await;
    let url = format!(
        "ws://127.0.0.1:{}/api/v1/devices/{device}/telemetry",
        app.port
    );
    assert!(tokio_tungstenite::connect_async(url).await.is_err());
    let r = client
        .http
        .get(format!(
            "{}/api/v1/devices/{device}/telemetry?rate_hz=5000",
            client.base
        ))
        .header("cookie", client.cookie.clone().unwrap())
        .header("connection", "upgrade")
        .header("upgrade", "websocket")
        .header("sec-websocket-version", "13")
        .header("sec-websocket-key", "dGhlIHNhbXBsZSBub25jZQ==")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
}

/// The telemetry endpoint answers a request that is not a WebSocket handshake with a 426
/// naming the protocol (problem+json, as documented), after the device and rate checks; a
/// handshake without its key is a 400; a rate given twice a 422.
#[tokio::test]
async fn a_plain_get_of_the_telemetry_websocket_is_426_upgrade_required() {
    let app = spawn_app().await;
    let client = app.therapist().await;
    let device = client.device_of("assiston_arm").await;
    let r = client
        .get(&format!("/api/v1/devices/{device}/telemetry?rate_hz=50"))
        .await;
    assert_eq!(r.headers()["upgrade"], "websocket");
    let p = problem(r, StatusCode::UPGRADE_REQUIRED).await;
    assert!(p["detail"].as_str().unwrap().contains("WebSocket"), "{p}");
    problem(
        client.get("/api/v1/devices/nope/telemetry").await,
        StatusCode::NOT_FOUND,
    )
    .await;
    let p = problem(
        client
            .get(&format!(
                "/api/v1/devices/{device}/telemetry?rate_hz=50&rate_hz=60"
            ))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["errors"][0]["field"], "rate_hz");
    let r = client
        .send(
            reqwest::Method::GET,
            &format!("/api/v1/devices/{device}/telemetry"),
            None,
            &[
                ("connection", "upgrade"),
                ("upgrade", "websocket"),
                ("sec-websocket-version", "13"),
            ],
        )
        .await;
    problem(r, StatusCode::BAD_REQUEST).await;
}

/// The parsed CSV: header and rows of fields.
fn parse_csv(text: &str) -> (Vec<String>, Vec<Vec<String>>) {
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_owned)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect();
    (header, rows)
}

/// The numbers of column `name` (`None` for an empty field).
fn numbers(header: &[String], rows: &[Vec<String>], name: &str) -> Vec<Option<f64>> {
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    let c = column(&h, name);
    rows.iter()
        .map(|r| {
            (!r[c].is_empty()).then(|| {
                r[c].parse()
                    .unwrap_or_else(|e| panic!("{name}: {:?}: {e}", r[c]))
            })
        })
        .collect()
}

/// Issue 16: the stored telemetry carries, per sample, the effort the device commands and the
/// limb's interaction on each DoF it exercises, and the support level — from the same mapping
/// as the exercise's metrics.
#[tokio::test]
async fn a_passive_elbow_run_stores_effort_interaction_and_full_support_per_sample() {
    use exoarm_control::device::{DeviceDescription, DeviceModel};
    use exoarm_control::metrics::power::TARE_SETTLE_S;

    let app = spawn_app().await;
    let client = app.therapist().await;
    let request = serde_json::json!({
        "device_model": "assiston_arm",
        "patient": {"preset": "healthy"},
        "seed": 1,
        "exercise": {"type": "elbow_flexion_extension", "mode": "passive",
                     "params": {"center_rad": 1.3, "amplitude_rad": 0.3,
                                "frequency_hz": 0.25, "repetitions": 1}},
    });
    let r = client.post("/api/v1/simulations", &request).await;
    assert_eq!(r.status(), StatusCode::OK);
    let v = body(r).await;
    assert_eq!(v["outcome"], "completed", "{v}");
    let id = v["id"].as_str().unwrap();
    let r = client
        .get(&format!("/api/v1/simulations/{id}/telemetry.csv"))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let (header, rows) = parse_csv(&r.text().await.unwrap());
    assert!(rows.len() > 3000, "{} rows", rows.len());
    assert!(rows.iter().all(|r| r.len() == header.len()));
    // The contract's columns are where they were: the new ones come after `rep`.
    let h: Vec<&str> = header.iter().map(String::as_str).collect();
    assert_eq!(h[..3], ["t_s", "ref.elbow_rad", "pos.elbow_rad"]);
    assert!(column(&h, "rep") < column(&h, "effort.elbow_rad"));
    assert_eq!(h.last(), Some(&"support"));

    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let limit_nm = d
        .limits
        .actuators
        .iter()
        .find(|a| a.dof == "elbow_rad")
        .unwrap()
        .continuous_torque_nm;
    let effort = numbers(&header, &rows, "effort.elbow_rad");
    let interaction = numbers(&header, &rows, "interaction.elbow_rad");
    let reference = numbers(&header, &rows, "ref.elbow_rad");
    let (mut peak, mut sq_sum, mut effort_sq_sum): (f64, f64, f64) = (0.0, 0.0, 0.0);
    let mut largest_model: f64 = 0.0;
    for (i, ((e, f), r)) in effort.iter().zip(&interaction).zip(&reference).enumerate() {
        // Every sample with a reference has both; the elbow has no torque sensor, so the
        // interaction is minus the commanded torque beyond the modelled loads (the drive's
        // friction, inertia, backlash, the relaxed nominal forearm's weight and tissue).
        assert_eq!(e.is_some(), r.is_some(), "row {i}");
        let (Some(e), Some(f)) = (e, f) else {
            assert!(f.is_none(), "row {i}");
            continue;
        };
        assert!(e.abs() < limit_nm, "row {i}: {e} N·m beyond {limit_nm}");
        largest_model = largest_model.max((f + e).abs());
        peak = peak.max(f.abs());
        sq_sum += f * f;
        effort_sq_sum += e * e;
    }
    let finite = effort.iter().flatten().count();
    let rms = (sq_sum / finite as f64).sqrt();
    let effort_rms = (effort_sq_sum / finite as f64).sqrt();
    eprintln!(
        "elbow: effort RMS {effort_rms:.3} N·m; interaction peak {peak:.3}, RMS {rms:.3} N·m; \
         largest modelled load {largest_model:.3} N·m (limit {limit_nm} N·m)"
    );
    assert!(finite as f64 > 0.99 * rows.len() as f64, "{finite} efforts");
    // The model carries the drive's friction (about 2.4 N·m of Coulomb) and the forearm.
    assert!(largest_model > 2.0, "modelled load {largest_model} N·m");
    // A relaxed healthy forearm resists little beyond the model: the interaction is a small
    // share of the torque the drive commands.
    assert!(
        rms < 0.3 * effort_rms,
        "RMS {rms} vs effort {effort_rms} N·m"
    );
    assert!(peak < 0.5 * limit_nm, "peak {peak} N·m");
    // The metrics map the same samples the same way: to the stored 1 mN·m and f32.
    let metrics = &v["metrics"];
    let stored_peak = metrics["peak_interaction"]["elbow_rad"].as_f64().unwrap();
    let stored_rms = metrics["rms_interaction"]["elbow_rad"].as_f64().unwrap();
    assert!((peak - stored_peak).abs() < 1e-3, "{peak} vs {stored_peak}");
    assert!((rms - stored_rms).abs() < 1e-3, "{rms} vs {stored_rms}");

    // The flexion DoF is held on the 3RRP, its interaction read by the end effector's
    // torque sensor from its reading once the limb settled in the exercise (none before).
    let flexion = numbers(&header, &rows, "interaction.flexion_rad");
    let time = numbers(&header, &rows, "t_s");
    let settled = time
        .iter()
        .position(|t| t.is_some_and(|t| t >= TARE_SETTLE_S))
        .unwrap();
    assert!(flexion[..settled].iter().all(Option::is_none));
    assert_eq!(flexion[settled], Some(0.0));
    assert!(numbers(&header, &rows, "effort.flexion_rad")[0].is_some());
    // A DoF the device only measures has neither.
    for name in ["effort.elbow_y_m", "interaction.elbow_y_m"] {
        let values = numbers(&header, &rows, name);
        assert!(values.iter().all(Option::is_none), "{name} has values");
    }
    // Passive mode: full support on every sample of the exercise but the one that ends it.
    let support = numbers(&header, &rows, "support");
    assert!(support.iter().flatten().all(|s| *s == 1.0));
    assert!(support.iter().flatten().count() >= rows.len() - 1);
}
