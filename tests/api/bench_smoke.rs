//! `exoarm bench` in its smallest form: every scenario runs through the library
//! (`exoarm_server::bench::run`) in seconds and reports plausible figures. No timing target is
//! asserted (shared machines are noisy); the full run is `exoarm bench` on an idle machine.

use exoarm_server::bench::{Options, Scenario, run};
use serde_json::Value;

fn number(v: &Value, path: &str) -> f64 {
    let mut at = v;
    for key in path.split('.') {
        at = match key.parse::<usize>() {
            Ok(i) => &at[i],
            Err(_) => &at[key],
        };
    }
    at.as_f64()
        .unwrap_or_else(|| panic!("`{path}` is a number in {v:#}"))
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_bench_scenario_runs_in_seconds_and_reports_plausible_figures() {
    let options = Options {
        quick: true,
        devices: Some(2),
        clients: Some(3),
        seconds: Some(1.0),
        replay_samples_per_s: Some(5_000.0),
        ..Options::default()
    };
    let report = run(options).await.expect("every scenario runs");
    let json = report.to_json();

    assert!(json["machine"]["cores"].as_u64().unwrap() >= 1);
    let scenarios = json["scenarios"].as_array().expect("a list of scenarios");
    let names: Vec<&str> = scenarios
        .iter()
        .map(|s| s["scenario"].as_str().unwrap())
        .collect();
    let expected: Vec<&str> = Scenario::ALL.iter().map(|s| s.as_str()).collect();
    assert_eq!(names, expected);
    for s in scenarios {
        assert!(s["settings"].is_object(), "{s:#}");
        assert!(s["metrics"].is_object(), "{s:#}");
    }
    let m = |name: &str| &report.scenario(name).expect("the scenario ran").metrics;

    let devices = m("devices");
    assert!(number(devices, "loop.ticks") > 0.0);
    assert_eq!(number(devices, "loop.devices"), 2.0);
    assert!(number(devices, "loop.tick_compute_us.p50") > 0.0);
    assert!(number(devices, "websocket.frames") > 0.0);
    assert!(number(devices, "websocket.samples") > 0.0);
    assert!(number(devices, "recording.samples_committed") > 0.0);
    assert!(number(devices, "cpu.window_s") > 0.0);

    let fanout = m("fanout");
    assert!(number(fanout, "websocket.frames") > 0.0);
    assert!(number(fanout, "websocket.latency_ms.p50") > 0.0);
    assert!(number(fanout, "loop.ticks") > 0.0);
    assert!(number(fanout, "loop_baseline.ticks") > 0.0);

    let recording = m("recording");
    assert!(number(recording, "live.writer.samples_committed") > 0.0);
    assert!(number(recording, "live.disk_bytes_per_sample") > 0.0);
    assert!(number(recording, "replay.sent_samples") > 0.0);
    assert!(number(recording, "replay.writer.samples_committed") > 0.0);

    let api = m("api");
    assert!(number(api, "requests") > 0.0);
    assert!(number(api, "requests_per_s") > 0.0);
    assert_eq!(api["per_endpoint"].as_array().unwrap().len(), 5);

    let simulate = m("simulate");
    let models = simulate["models"].as_array().unwrap();
    assert_eq!(models.len(), 2);
    for model in models {
        assert!(number(model, "speedup") > 1.0, "{model:#}");
    }

    let attacks = m("attacks");
    // The E-STOP was answered (a latency, not a failure) under each attack, the login flood
    // was measured, the full disk stopped the exercise with its reason.
    assert!(number(attacks, "slow_connections.estop_ms_max") > 0.0);
    assert!(
        number(attacks, "login_flood.rss_mb_peak") >= number(attacks, "login_flood.rss_mb_before")
    );
    assert!(number(attacks, "full_disk.estop_ms_max") > 0.0);
    assert_eq!(
        attacks["full_disk"]["stop_kind"], "recording_failed",
        "{attacks:#}"
    );
    let login = number(attacks, "full_disk.login_status");
    assert!(login == 200.0 || login == 503.0, "{attacks:#}");
    assert!(number(attacks, "simulation_flood.loops.ticks") > 0.0);

    let table = report.table();
    for name in expected {
        assert!(table.contains(&format!("== {name} ")), "{table}");
    }
}
