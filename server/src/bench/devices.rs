//! `devices`: N simulated AssistOn-Arms at 1 kHz, each running an exercise (recorded, as
//! every exercise is), watched by M WebSocket clients spread over them.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::time::Duration;

use serde_json::json;
use tokio::sync::watch;

use super::harness::{BenchServer, ExerciseKeeper, circle_exercise};
use super::measure::{CpuSample, CpuUsage, LoopSummary, LoopWindows, fmt_num, recorder_json};
use super::ws_client::{self, WallClock, WatchSpec};
use super::{Options, Row, ScenarioReport};

/// WebSocket clients ask for the dashboard's rate.
pub const RATE_HZ: u32 = 50;

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    let n = o.devices_or(16, 2);
    let clients = o.clients_or(64, 4);
    let seconds = o.seconds_or(600.0, 2.0);
    let warmup_s = o.warmup_s();
    let server = BenchServer::start(&format!("assiston_arm={n}"), o).await?;
    let result = measure(&server, n, clients, seconds, warmup_s).await;
    let stopped = server.stop().await;
    let (metrics, rows, notes) = result?;
    stopped?;
    Ok(ScenarioReport {
        scenario: "devices",
        settings: json!({
            "devices": n, "model": "assiston_arm", "loop_rate_hz": 1000,
            "websocket_clients": clients, "websocket_rate_hz": RATE_HZ,
            "seconds": seconds, "warmup_s": warmup_s, "recording": true,
            "exercise": circle_exercise(seconds + warmup_s + 30.0),
            "sim_patient": crate::SimPatient::default().to_string(),
        }),
        metrics,
        notes,
        rows,
        wall_s: 0.0,
    })
}

/// A WebSocket spec per device (through `GET /devices/{id}/loop` for the loop's epoch).
pub async fn watch_specs(
    server: &BenchServer,
    device_ids: &[String],
    rate_hz: u32,
    measuring: &Arc<AtomicBool>,
    connected: &Arc<AtomicUsize>,
) -> anyhow::Result<Vec<WatchSpec>> {
    let clock = WallClock::new();
    let mut specs = Vec::new();
    for id in device_ids {
        let (status, v) = server
            .api
            .get(&format!("/api/v1/devices/{id}/loop"))
            .await?;
        anyhow::ensure!(status.is_success(), "GET /devices/{id}/loop: {status}");
        let epoch_unix_ns = v["epoch_unix_ns"].as_u64().unwrap_or(0);
        specs.push(WatchSpec {
            url: server.api.telemetry_url(id, rate_hz),
            cookie: server.api.cookie.clone(),
            rate_hz,
            epoch_unix_ns,
            clock,
            measuring: measuring.clone(),
            connected: connected.clone(),
        });
    }
    Ok(specs)
}

/// Sleeps `seconds`, printing progress (and overruns so far) every minute on long runs.
pub async fn hold(label: &str, seconds: f64, windows: &LoopWindows) {
    let total = Duration::from_secs_f64(seconds);
    let started = tokio::time::Instant::now();
    let step = Duration::from_secs(60);
    loop {
        let left = total.saturating_sub(started.elapsed());
        if left.is_zero() {
            return;
        }
        tokio::time::sleep(left.min(step)).await;
        if !total.saturating_sub(started.elapsed()).is_zero() {
            let s = windows.read();
            eprintln!(
                "bench: {label}: {:.0}/{seconds:.0} s, overruns so far {}, period error p99 {} µs",
                started.elapsed().as_secs_f64(),
                s.overruns,
                fmt_num(s.period_error_us.p99)
            );
        }
    }
}

/// Table lines common to every scenario that reports loop windows.
pub fn loop_rows(label: &str, s: &LoopSummary, rows: &mut Vec<Row>, targets: bool) {
    let p = if label.is_empty() {
        String::new()
    } else {
        format!("{label}: ")
    };
    let mut overruns = Row::new(
        format!("{p}overruns"),
        format!(
            "{} in {} ticks ({} devices at {} Hz)",
            s.overruns,
            s.ticks,
            s.devices,
            fmt_num(s.tick_rate_hz)
        ),
    );
    if targets {
        overruns = overruns.target("0", s.overruns == 0);
    }
    rows.push(overruns);
    rows.push(Row::new(
        format!("{p}tick compute p50/p99/max"),
        s.tick_compute_us.fmt("µs"),
    ));
    let mut period = Row::new(
        format!("{p}period error p50/p99/max"),
        s.period_error_us.fmt("µs"),
    );
    if targets {
        period = period.target("p99 < 200 µs", s.period_error_us.p99 < 200.0);
    }
    rows.push(period);
    if s.dropped_messages > 0 {
        rows.push(Row::new(
            format!("{p}dropped loop messages"),
            s.dropped_messages.to_string(),
        ));
    }
}

pub fn cpu_rows(cpu: &CpuUsage, rows: &mut Vec<Row>) {
    rows.push(Row::new(
        "CPU per device (loop thread)",
        format!(
            "{} % of a core ({} loop threads, {} on SCHED_FIFO; {})",
            fmt_num(cpu.per_device_percent_of_core),
            cpu.loop_threads,
            cpu.loop_threads_fifo,
            cpu.source
        ),
    ));
    rows.push(Row::new(
        "CPU loops / server / load generator",
        format!(
            "{} / {} / {} cores (process {})",
            fmt_num(cpu.loops_cores),
            fmt_num(cpu.server_cores),
            fmt_num(cpu.load_generator_cores),
            fmt_num(cpu.process_cores)
        ),
    ));
    if let (Some(other), Some(steal)) = (cpu.other_processes_cores, cpu.steal_percent) {
        rows.push(Row::new(
            "machine: other processes, hypervisor steal",
            format!("{} cores, {} % of CPU time", fmt_num(other), fmt_num(steal)),
        ));
    }
}

pub fn ws_rows(ws: &serde_json::Value, rows: &mut Vec<Row>, latency_target: bool) {
    rows.push(Row::new(
        "WebSocket clients connected",
        format!("{} of {}", ws["connected"], ws["clients"]),
    ));
    rows.push(Row::new(
        "per client frames/s, samples/s (min / mean)",
        format!(
            "{} / {}, {} / {}",
            fmt_num(ws["frames_per_s_per_client"]["min"].as_f64().unwrap_or(0.0)),
            fmt_num(
                ws["frames_per_s_per_client"]["mean"]
                    .as_f64()
                    .unwrap_or(0.0)
            ),
            fmt_num(
                ws["samples_per_s_per_client"]["min"]
                    .as_f64()
                    .unwrap_or(0.0)
            ),
            fmt_num(
                ws["samples_per_s_per_client"]["mean"]
                    .as_f64()
                    .unwrap_or(0.0)
            ),
        ),
    ));
    let mut latency = Row::new(
        "sample-to-client latency p50/p99/max",
        super::measure::fmt_summary(&ws["latency_ms"], "ms"),
    );
    if latency_target {
        let p99 = ws["latency_ms"]["p99"].as_f64().unwrap_or(f64::INFINITY);
        latency = latency.target("p99 < 50 ms", p99 < 50.0);
    }
    rows.push(latency);
    rows.push(Row::new(
        "newest sample of a frame: latency p50/p99/max",
        super::measure::fmt_summary(&ws["newest_sample_latency_ms"], "ms"),
    ));
    rows.push(Row::new(
        "missed samples (t_s gaps), seq gaps",
        format!(
            "{} ({} %), {}",
            ws["missed_slots"],
            fmt_num(100.0 * ws["missed_fraction"].as_f64().unwrap_or(0.0)),
            ws["seq_gaps"]
        ),
    ));
}

async fn measure(
    server: &BenchServer,
    n: usize,
    clients: usize,
    seconds: f64,
    warmup_s: f64,
) -> anyhow::Result<(serde_json::Value, Vec<Row>, Vec<String>)> {
    let sessions = server.sessions().await?;
    let keeper = ExerciseKeeper::start(
        server,
        &sessions,
        circle_exercise(seconds + warmup_s + 30.0),
    )
    .await?;
    let ids: Vec<String> = sessions.iter().map(|(d, _)| d.clone()).collect();
    let measuring = Arc::new(AtomicBool::new(false));
    let connected = Arc::new(AtomicUsize::new(0));
    let specs = watch_specs(server, &ids, RATE_HZ, &measuring, &connected).await?;
    let (stop_tx, stop_rx) = watch::channel(false);
    let fleet = ws_client::spawn_fleet(&specs, clients, &stop_rx);
    ws_client::wait_connected(&connected, clients, Duration::from_secs(10)).await;
    tokio::time::sleep(Duration::from_secs_f64(warmup_s)).await;

    let handles = server.handles();
    let rec0 = server.recorder_stats.snapshot();
    let cpu0 = CpuSample::now();
    let windows = LoopWindows::open(&handles).await;
    measuring.store(true, Relaxed);
    hold("devices", seconds, &windows).await;
    measuring.store(false, Relaxed);
    let loops = windows.read();
    let cpu1 = CpuSample::now();
    let rec1 = server.recorder_stats.snapshot();
    let window_s = loops.window_s;

    let _ = stop_tx.send(true);
    let fleet = ws_client::join_fleet(fleet).await;
    let starts = keeper.counts.starts.load(Relaxed);
    let restarts = keeper.counts.restarts.load(Relaxed);
    let resets = keeper.counts.resets.load(Relaxed);
    let errors = keeper.counts.errors.load(Relaxed);
    keeper.stop().await;

    let cpu = CpuUsage::between(&cpu0, &cpu1);
    let ws = fleet.json(window_s, RATE_HZ);
    let rec = rec1.since(&rec0);
    let backlog = rec1.samples_queued.saturating_sub(rec1.samples_committed);
    let recording = recorder_json(&rec, window_s, backlog);
    let expected = n as f64 * 1000.0;

    let mut rows = vec![Row::new(
        "devices × loop rate × window",
        format!("{n} × 1000 Hz × {} s", fmt_num(window_s)),
    )];
    loop_rows("", &loops, &mut rows, true);
    cpu_rows(&cpu, &mut rows);
    ws_rows(&ws, &mut rows, false);
    rows.push(Row::new(
        "recorded samples/s",
        format!(
            "{} (devices × 1000 = {}), backlog at end {}",
            fmt_num(recording["samples_per_s"].as_f64().unwrap_or(0.0)),
            fmt_num(expected),
            backlog
        ),
    ));
    rows.push(Row::new(
        "commit latency p50/p99/max",
        super::measure::fmt_summary(&recording["commit_ms"], "ms"),
    ));
    let mut notes = vec![
        "loop figures: each device's measurement window (LoopStats::open_window), opened after the warm-up; \
         p50 is the median device's, p99 and max the worst device's (histograms are per device)"
            .to_owned(),
        "CPU: per-thread run time from /proc/self/task/*/schedstat over the window; 'per device' = loop threads' \
         CPU / number of loops (it includes spin_sleep's busy-wait before each deadline, up to \
         125 µs a tick by default, not only the tick's compute); the load generator runs in \
         the same process and shares the cores"
            .to_owned(),
    ];
    if n < 16 || clients < 64 || seconds < 600.0 {
        notes.push(format!(
            "smaller than the target run (16 devices, 64 clients, 600 s): {n} devices, {clients} clients, {seconds} s"
        ));
    }
    if restarts > 0 || errors > 0 {
        notes.push(format!(
            "{restarts} exercises ended during the run and were restarted ({resets} resets, {errors} start errors)"
        ));
    }
    let metrics = json!({
        "loop": loops,
        "cpu": cpu,
        "websocket": ws,
        "recording": recording,
        "exercises": {"starts": starts, "restarts": restarts, "resets": resets, "start_errors": errors},
    });
    Ok((metrics, rows, notes))
}
