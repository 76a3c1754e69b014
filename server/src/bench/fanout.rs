//! `fanout`: M WebSocket clients at 50 Hz on one device running an exercise; the loop's
//! window without clients (baseline) against its window with them.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::time::Duration;

use serde_json::json;
use tokio::sync::watch;

use super::devices::{RATE_HZ, cpu_rows, hold, loop_rows, watch_specs, ws_rows};
use super::harness::{BenchServer, ExerciseKeeper, circle_exercise};
use super::measure::{CpuSample, CpuUsage, LoopWindows, fmt_num};
use super::ws_client;
use super::{Options, Row, ScenarioReport};

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    let clients = o.clients_or(100, 4);
    let seconds = o.seconds_or(60.0, 2.0);
    let baseline_s = (seconds / 3.0).clamp(1.0, 10.0);
    let warmup_s = o.warmup_s();
    let server = BenchServer::start("assiston_arm=1", o).await?;
    let result = measure(&server, clients, seconds, baseline_s, warmup_s).await;
    let stopped = server.stop().await;
    let (metrics, rows, notes) = result?;
    stopped?;
    Ok(ScenarioReport {
        scenario: "fanout",
        settings: json!({
            "devices": 1, "websocket_clients": clients, "websocket_rate_hz": RATE_HZ,
            "seconds": seconds, "baseline_s": baseline_s, "warmup_s": warmup_s,
            "exercise": circle_exercise(seconds + baseline_s + warmup_s + 30.0),
        }),
        metrics,
        notes,
        rows,
        wall_s: 0.0,
    })
}

async fn measure(
    server: &BenchServer,
    clients: usize,
    seconds: f64,
    baseline_s: f64,
    warmup_s: f64,
) -> anyhow::Result<(serde_json::Value, Vec<Row>, Vec<String>)> {
    let sessions = server.sessions().await?;
    let keeper = ExerciseKeeper::start(
        server,
        &sessions,
        circle_exercise(seconds + baseline_s + warmup_s + 30.0),
    )
    .await?;
    let handles = server.handles();
    tokio::time::sleep(Duration::from_secs_f64(warmup_s)).await;

    // Baseline: the same exercise, nobody watching.
    let baseline_windows = LoopWindows::open(&handles).await;
    tokio::time::sleep(Duration::from_secs_f64(baseline_s)).await;
    let baseline = baseline_windows.read();

    let ids: Vec<String> = sessions.iter().map(|(d, _)| d.clone()).collect();
    let measuring = Arc::new(AtomicBool::new(false));
    let connected = Arc::new(AtomicUsize::new(0));
    let specs = watch_specs(server, &ids, RATE_HZ, &measuring, &connected).await?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let fleet = ws_client::spawn_fleet(&specs, clients, &stop_rx);
    let n_connected = ws_client::wait_connected(&connected, clients, Duration::from_secs(20)).await;
    tokio::time::sleep(Duration::from_secs_f64(warmup_s.min(1.0))).await;

    let cpu0 = CpuSample::now();
    let windows = LoopWindows::open(&handles).await;
    measuring.store(true, Relaxed);
    hold("fanout", seconds, &windows).await;
    measuring.store(false, Relaxed);
    let loops = windows.read();
    let cpu1 = CpuSample::now();
    let _ = stop_tx.send(true);
    let fleet = ws_client::join_fleet(fleet).await;
    keeper.stop().await;

    let cpu = CpuUsage::between(&cpu0, &cpu1);
    let ws = fleet.json(loops.window_s, RATE_HZ);
    let mut rows = vec![Row::new(
        "clients × rate × window",
        format!(
            "{clients} × {RATE_HZ} Hz × {} s on one device ({n_connected} connected)",
            fmt_num(loops.window_s)
        ),
    )];
    ws_rows(&ws, &mut rows, true);
    loop_rows("baseline (no clients)", &baseline, &mut rows, false);
    loop_rows("with clients", &loops, &mut rows, false);
    // "No effect": the loop stays within its budget with the clients (zero overruns, period
    // error p99 under 200 µs); the baseline is shown beside it to tell the clients' effect
    // from the machine's.
    let no_effect = loops.overruns == 0 && loops.period_error_us.p99 < 200.0;
    let per_s = |n: u64, s: f64| fmt_num(n as f64 / s.max(1e-9));
    rows.push(
        Row::new(
            "effect on the loop",
            format!(
                "overruns/s {} → {}, period error p99 {} → {} µs",
                per_s(baseline.overruns, baseline.window_s),
                per_s(loops.overruns, loops.window_s),
                fmt_num(baseline.period_error_us.p99),
                fmt_num(loops.period_error_us.p99)
            ),
        )
        .target("none: 0 overruns, p99 < 200 µs", no_effect),
    );
    cpu_rows(&cpu, &mut rows);
    let notes = vec![
        "latency: each sample's arrival (client wall clock) minus its loop time (epoch_unix_ns from \
         GET /devices/{id}/loop + t_s); includes the pump's 5 ms drain interval and the WebSocket \
         batching (about 20 messages/s, so a frame carries 2–3 samples and its oldest has waited \
         up to 40 ms); newest_sample_latency_ms is the freshest sample of each frame"
            .to_owned(),
        "missed samples: decimation slots (1/50 s) without a sample, from gaps in t_s; seq gaps: \
         telemetry messages lost between server and client"
            .to_owned(),
        "the clients parse every frame on the same cores as the server (load generator CPU below)"
            .to_owned(),
    ];
    let metrics = json!({
        "websocket": ws,
        "loop_baseline": baseline,
        "loop": loops,
        "cpu": cpu,
    });
    Ok((metrics, rows, notes))
}
