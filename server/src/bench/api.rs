//! `api`: K concurrent clients on the read endpoints for T seconds while a device runs an
//! exercise; requests/s and latency, total and per endpoint.

use std::sync::Arc;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use serde_json::{Value, json};

use super::devices::{cpu_rows, loop_rows};
use super::harness::{Api, BenchServer, ExerciseKeeper, circle_exercise};
use super::measure::{CpuSample, CpuUsage, LoopWindows, fmt_num, fmt_summary, round3, summary};
use super::{Options, Row, ScenarioReport};
use crate::realtime::stats::new_histogram;

/// Patients in the database, so that `GET /patients` lists more than one.
const PATIENTS: usize = 20;

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    let clients = o.clients_or(32, 4).max(1);
    let seconds = o.seconds_or(30.0, 2.0);
    let warmup_s = o.warmup_s().min(1.0);
    let server = BenchServer::start("assiston_arm=2", o).await?;
    let result = measure(&server, clients, seconds, warmup_s).await;
    let stopped = server.stop().await;
    let (metrics, rows, notes, endpoints) = result?;
    stopped?;
    Ok(ScenarioReport {
        scenario: "api",
        settings: json!({
            "clients": clients, "seconds": seconds, "warmup_s": warmup_s, "devices": 2,
            "patients": PATIENTS, "endpoints": endpoints,
            "pattern": "each client sends one request at a time, cycling through the endpoints (keep-alive connections)",
        }),
        metrics,
        notes,
        rows,
        wall_s: 0.0,
    })
}

/// One client's tallies per endpoint.
struct Tally {
    latency: Vec<Histogram<u64>>,
    errors: Vec<u64>,
}

async fn client(
    api: Api,
    paths: Arc<Vec<String>>,
    offset: usize,
    measure_from: Instant,
    until: Instant,
) -> Tally {
    let mut tally = Tally {
        latency: paths.iter().map(|_| new_histogram()).collect(),
        errors: vec![0; paths.len()],
    };
    let mut i = offset;
    loop {
        let sent = Instant::now();
        if sent >= until {
            return tally;
        }
        let k = i % paths.len();
        i += 1;
        let ok = match api
            .http
            .get(api.url(&paths[k]))
            .header(reqwest::header::COOKIE, &api.cookie)
            .send()
            .await
        {
            Ok(r) => {
                let status = r.status();
                r.bytes().await.is_ok() && status.is_success()
            }
            Err(_) => false,
        };
        if sent < measure_from {
            continue;
        }
        tally.latency[k].saturating_record(sent.elapsed().as_nanos() as u64);
        if !ok {
            tally.errors[k] += 1;
        }
    }
}

async fn measure(
    server: &BenchServer,
    clients: usize,
    seconds: f64,
    warmup_s: f64,
) -> anyhow::Result<(Value, Vec<Row>, Vec<String>, Vec<String>)> {
    for i in 0..PATIENTS {
        server.api.new_patient(&format!("API Patient {i}")).await?;
    }
    let sessions = server.sessions().await?;
    // An exercise on the first device: its session has an exercise, its loop is busy.
    let keeper = ExerciseKeeper::start(
        server,
        &sessions[..1],
        circle_exercise(seconds + warmup_s + 30.0),
    )
    .await?;
    let (device, session) = &sessions[0];
    let paths = Arc::new(vec![
        "/api/v1/devices".to_owned(),
        format!("/api/v1/devices/{device}"),
        "/api/v1/patients".to_owned(),
        format!("/api/v1/sessions/{session}"),
        format!("/api/v1/devices/{device}/loop"),
    ]);
    let handles = server.handles();

    let begin = Instant::now();
    let measure_from = begin + Duration::from_secs_f64(warmup_s);
    let until = measure_from + Duration::from_secs_f64(seconds);
    let tasks: Vec<_> = (0..clients)
        .map(|c| {
            tokio::spawn(client(
                server.api.clone(),
                paths.clone(),
                c,
                measure_from,
                until,
            ))
        })
        .collect();
    tokio::time::sleep_until(measure_from.into()).await;
    let cpu0 = CpuSample::now();
    let windows = LoopWindows::open(&handles[..1]).await;
    tokio::time::sleep_until(until.into()).await;
    let loops = windows.read();
    let cpu1 = CpuSample::now();
    let mut latency: Vec<Histogram<u64>> = paths.iter().map(|_| new_histogram()).collect();
    let mut errors = vec![0u64; paths.len()];
    for t in tasks {
        let tally = t.await?;
        for k in 0..paths.len() {
            let _ = latency[k].add(&tally.latency[k]);
            errors[k] += tally.errors[k];
        }
    }
    // Requests still in flight at `until` finish after it: time them against the window.
    let window_s = (Instant::now().min(until + Duration::from_secs(5)) - measure_from)
        .as_secs_f64()
        .max(seconds);
    keeper.stop().await;

    let mut all = new_histogram();
    for h in &latency {
        let _ = all.add(h);
    }
    let requests = all.len();
    let error_total: u64 = errors.iter().sum();
    let per_endpoint: Vec<Value> = paths
        .iter()
        .zip(&latency)
        .zip(&errors)
        .map(|((p, h), e)| {
            json!({
                "path": p,
                "requests": h.len(),
                "requests_per_s": round3(h.len() as f64 / window_s),
                "errors": e,
                "latency_ms": summary(h, 1e6),
            })
        })
        .collect();
    let cpu = CpuUsage::between(&cpu0, &cpu1);
    let rps = requests as f64 / window_s;
    let latency_json = summary(&all, 1e6);

    let mut rows = vec![
        Row::new(
            "clients × window",
            format!("{clients} × {} s", fmt_num(window_s)),
        ),
        Row::new(
            "requests/s (total), errors",
            format!("{} ({requests} requests), {error_total}", fmt_num(rps)),
        ),
        Row::new("latency p50/p99/max", fmt_summary(&latency_json, "ms")),
    ];
    for e in &per_endpoint {
        rows.push(Row::new(
            format!("  {}", e["path"].as_str().unwrap_or("")),
            format!(
                "{} req/s, {}",
                fmt_num(e["requests_per_s"].as_f64().unwrap_or(0.0)),
                fmt_summary(&e["latency_ms"], "ms")
            ),
        ));
    }
    loop_rows(
        "loop (device running the exercise)",
        &loops,
        &mut rows,
        false,
    );
    cpu_rows(&cpu, &mut rows);
    let notes = vec![
        "closed loop: each client waits for its response before the next request, so requests/s \
         is what K clients get, not an open-loop arrival rate; every request authenticates its \
         session cookie against SQLite"
            .to_owned(),
        "the clients run in the same process on the same cores (load generator CPU below)"
            .to_owned(),
    ];
    let metrics = json!({
        "requests": requests,
        "requests_per_s": round3(rps),
        "errors": error_total,
        "latency_ms": latency_json,
        "per_endpoint": per_endpoint,
        "loop": loops,
        "cpu": cpu,
    });
    Ok((metrics, rows, notes, paths.to_vec()))
}
