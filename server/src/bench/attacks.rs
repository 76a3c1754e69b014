//! `attacks`: issue 21's red-team scenarios on a real server, with what the operator and the
//! loops see during each. Two AssistOn-Arms: the first runs the operator's exercise, the
//! second stands idle (its E-STOP is what the operator presses).
//!
//! 1. Slow connections: N connections from one attacker address, each a request head never
//!    finished; the operator's E-STOP over a new connection, and how many the server closed.
//! 2. Login flood: correct logins, then wrong passwords for unknown users from 50 addresses,
//!    P in parallel; the process's RSS before, at peak and after (sampled every 20 ms).
//! 3. Simulation flood: S concurrent `POST /simulations`; the loops' period error against
//!    the baseline window, overruns and protective stops.
//! 4. Full disk: SQLite's page quota a few pages above the file during the exercise; time to
//!    the exercise's protective stop, the E-STOP, `/health`, a login, and recovery.
//!
//! The load generator shares the process (RSS includes its sockets and buffers).

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use futures_util::StreamExt;
use reqwest::StatusCode;
use serde_json::{Value, json};

use super::devices::{cpu_rows, loop_rows};
use super::harness::{Api, BenchServer, ExerciseKeeper, PASSWORD, circle_exercise};
use super::measure::{CpuSample, CpuUsage, LoopSummary, LoopWindows, fmt_num, round3};
use super::{Options, Row, ScenarioReport};

/// The sizes of one run.
#[derive(Debug, Clone, Copy)]
struct Sizes {
    slow_connections: usize,
    logins: usize,
    parallel: usize,
    simulations: usize,
    simulation_s: f64,
    baseline_s: f64,
}

impl Sizes {
    fn of(o: &Options) -> Self {
        if o.quick {
            Self {
                slow_connections: 300,
                logins: 40,
                parallel: 10,
                simulations: 8,
                simulation_s: 3.0,
                baseline_s: o.seconds_or(10.0, 1.0),
            }
        } else {
            Self {
                slow_connections: 5000,
                logins: 1000,
                parallel: 50,
                simulations: 40,
                simulation_s: 60.0,
                baseline_s: o.seconds_or(10.0, 1.0),
            }
        }
    }
}

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    let sizes = Sizes::of(o);
    let server = BenchServer::start("assiston_arm=2", o).await?;
    let result = measure(&server, sizes).await;
    let stopped = server.stop().await;
    let (metrics, rows, notes) = result?;
    stopped?;
    Ok(ScenarioReport {
        scenario: "attacks",
        settings: json!({
            "devices": 2,
            "slow_connections": sizes.slow_connections,
            "logins": sizes.logins,
            "parallel": sizes.parallel,
            "simulations": sizes.simulations,
            "simulation_exercise_s": sizes.simulation_s,
            "baseline_s": sizes.baseline_s,
        }),
        metrics,
        notes,
        rows,
        wall_s: 0.0,
    })
}

async fn measure(
    server: &BenchServer,
    sizes: Sizes,
) -> anyhow::Result<(Value, Vec<Row>, Vec<String>)> {
    let sessions = server.sessions().await?;
    anyhow::ensure!(sessions.len() == 2, "two devices expected");
    let running = sessions[0].0.clone();
    let idle = sessions[1].0.clone();
    let keeper = ExerciseKeeper::start(server, &sessions[..1], circle_exercise(1800.0)).await?;
    let handles = server.handles();
    let mut rows = Vec::new();
    let mut notes = Vec::new();

    let windows = LoopWindows::open(&handles).await;
    tokio::time::sleep(Duration::from_secs_f64(sizes.baseline_s)).await;
    let baseline = windows.read();
    loop_rows("baseline (exercise + idle)", &baseline, &mut rows, false);

    let slow = slow_connections(server, &idle, sizes.slow_connections).await?;
    rows.push(
        Row::new(
            format!(
                "{} slow connections: E-STOP over a new connection (median, max)",
                sizes.slow_connections
            ),
            format!(
                "{} / {} ms; {} closed by the server at once",
                fmt_num(slow.estop_ms.0),
                fmt_num(slow.estop_ms.1),
                slow.closed
            ),
        )
        .target("max < 100 ms", slow.estop_ms.1 < 100.0),
    );

    let logins = login_flood(&server.api, sizes).await?;
    rows.push(
        Row::new(
            format!(
                "{} logins + {} wrong passwords: RSS before / peak / after",
                sizes.logins, sizes.logins
            ),
            format!(
                "{} / {} / {} MB",
                fmt_num(logins.rss_mb.0),
                fmt_num(logins.rss_mb.1),
                fmt_num(logins.rss_mb.2)
            ),
        )
        .target("peak < 256 MB", logins.rss_mb.1 < 256.0),
    );
    rows.push(Row::new(
        "  login answers (correct; wrong)",
        format!("{}; {}", statuses(&logins.good), statuses(&logins.wrong)),
    ));

    let resets_before = keeper.counts.resets.load(Ordering::Relaxed);
    let restarts_before = keeper.counts.restarts.load(Ordering::Relaxed);
    let flood = simulation_flood(server, &handles, sizes).await?;
    let stops = keeper.counts.resets.load(Ordering::Relaxed) - resets_before;
    let ended = keeper.counts.restarts.load(Ordering::Relaxed) - restarts_before;
    loop_rows(
        &format!("{} concurrent simulations", sizes.simulations),
        &flood.loops,
        &mut rows,
        false,
    );
    let ratio = flood.loops.period_error_us.p99 / baseline.period_error_us.p99.max(1.0);
    rows.push(
        Row::new(
            "  loop period error p99 vs baseline; protective stops",
            format!(
                "{}×; {stops} (exercise ended early: {ended})",
                fmt_num(ratio)
            ),
        )
        .target("≤ 2×, 0 stops", ratio <= 2.0 && stops == 0),
    );
    cpu_rows(&flood.cpu, &mut rows);
    rows.push(Row::new(
        "  simulation answers",
        format!(
            "{} in {} s",
            statuses(&flood.answers),
            fmt_num(flood.wall_s)
        ),
    ));

    keeper.stop().await;
    let disk = full_disk(server, &running, &idle).await?;
    rows.push(
        Row::new(
            "full disk: E-STOP (median, max); login; /health",
            format!(
                "{} / {} ms; {}; writable {}",
                fmt_num(disk.estop_ms.0),
                fmt_num(disk.estop_ms.1),
                disk.login_status,
                disk.health_writable
            ),
        )
        // A login needs a row of `auth_sessions`: it succeeds while the last free pages hold
        // one and is refused with 503 after; never a 500.
        .target(
            "max < 100 ms, login 200 or 503",
            disk.estop_ms.1 < 100.0 && matches!(disk.login_status, 200 | 503),
        ),
    );
    rows.push(
        Row::new(
            "  the exercise's protective stop after the quota; recovery after it is lifted",
            format!(
                "{} ({}); {}",
                disk.stop_after_s
                    .map_or_else(|| "none".to_owned(), |s| format!("{} s", fmt_num(s))),
                disk.stop_kind.as_deref().unwrap_or("-"),
                disk.recovered_after_s.map_or_else(
                    || "not within 30 s".to_owned(),
                    |s| format!("{} s", fmt_num(s))
                ),
            ),
        )
        .target(
            "a stop within 10 s",
            disk.stop_after_s.is_some_and(|s| s < 10.0),
        ),
    );
    notes.push("RSS is the whole process: server, loops and the load generator's clients".into());
    notes.push(
        "the full disk is SQLite's page quota (max_page_count) a few pages above the file on \
         every pooled connection, as tests/api/storage.rs does"
            .into(),
    );
    let metrics = json!({
        "baseline_loops": baseline,
        "slow_connections": {"estop_ms_median": slow.estop_ms.0, "estop_ms_max": slow.estop_ms.1, "closed_at_once": slow.closed},
        "login_flood": {"rss_mb_before": logins.rss_mb.0, "rss_mb_peak": logins.rss_mb.1, "rss_mb_after": logins.rss_mb.2,
                        "correct": logins.good, "wrong": logins.wrong},
        "simulation_flood": {"loops": flood.loops, "p99_vs_baseline": round3(ratio), "protective_stops": stops,
                             "answers": flood.answers, "wall_s": round3(flood.wall_s)},
        "full_disk": {"estop_ms_median": disk.estop_ms.0, "estop_ms_max": disk.estop_ms.1, "login_status": disk.login_status,
                      "health_writable": disk.health_writable, "stop_after_s": disk.stop_after_s, "stop_kind": disk.stop_kind,
                      "recovered_after_s": disk.recovered_after_s},
    });
    Ok((metrics, rows, notes))
}

fn statuses(counts: &BTreeMap<u16, u64>) -> String {
    counts
        .iter()
        .map(|(s, n)| format!("{n} × {s}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The operator's E-STOP of `device` over a fresh connection, `times` times (the device reset
/// between); (median, max) ms.
async fn estop_latency(api: &Api, device: &str, times: usize) -> anyhow::Result<(f64, f64)> {
    let mut ms = Vec::new();
    for _ in 0..times {
        let fresh = reqwest::Client::builder()
            .pool_max_idle_per_host(0)
            .build()?;
        let t0 = Instant::now();
        let r = fresh
            .post(api.url(&format!("/api/v1/devices/{device}/estop")))
            .header(reqwest::header::COOKIE, &api.cookie)
            .send()
            .await?;
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
        anyhow::ensure!(
            r.status() == StatusCode::OK,
            "E-STOP answered {}",
            r.status()
        );
        tokio::time::sleep(Duration::from_millis(100)).await;
        let _ = api
            .post(&format!("/api/v1/devices/{device}/reset"), &json!({}))
            .await;
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
    ms.sort_by(f64::total_cmp);
    Ok((round3(ms[ms.len() / 2]), round3(ms[ms.len() - 1])))
}

struct Slow {
    estop_ms: (f64, f64),
    closed: usize,
}

async fn slow_connections(server: &BenchServer, device: &str, n: usize) -> anyhow::Result<Slow> {
    let address: SocketAddr = server.api.base.trim_start_matches("http://").parse()?;
    let attacker: IpAddr = "127.0.0.9".parse()?;
    let open = open_slow_connections(address, attacker, n).await?;
    let estop_ms = estop_latency(&server.api, device, 5).await?;
    let closed = closed_by_peer(&open);
    drop(open);
    Ok(Slow { estop_ms, closed })
}

/// `n` connections to `server` from `attacker` (a local address), each sending the start of
/// a request head it never finishes (slowloris); those the server refuses at once are kept
/// too, to be counted by [`closed_by_peer`].
pub async fn open_slow_connections(
    server: SocketAddr,
    attacker: IpAddr,
    n: usize,
) -> std::io::Result<Vec<tokio::net::TcpStream>> {
    use tokio::io::AsyncWriteExt;
    let mut open = Vec::with_capacity(n);
    for _ in 0..n {
        let socket = tokio::net::TcpSocket::new_v4()?;
        socket.bind((attacker, 0).into())?;
        if let Ok(mut c) = socket.connect(server).await {
            let _ = c.write_all(b"GET /health HTTP/1.1\r\nX-Slow: 1\r\n").await;
            open.push(c);
        }
    }
    Ok(open)
}

/// How many of `streams` the server has closed (a read gives end of stream or an error).
pub fn closed_by_peer(streams: &[tokio::net::TcpStream]) -> usize {
    let mut buf = [0u8; 16];
    streams
        .iter()
        .filter(|c| match c.try_read(&mut buf) {
            Ok(0) => true,
            Ok(_) => false,
            Err(e) => e.kind() != std::io::ErrorKind::WouldBlock,
        })
        .count()
}

fn rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmRSS:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| round3(kb / 1024.0))
}

struct Logins {
    rss_mb: (f64, f64, f64),
    good: BTreeMap<u16, u64>,
    wrong: BTreeMap<u16, u64>,
}

async fn login_flood(api: &Api, sizes: Sizes) -> anyhow::Result<Logins> {
    let before = rss_mb();
    let peak_kb = Arc::new(AtomicU64::new((before * 1024.0) as u64));
    let done = Arc::new(AtomicBool::new(false));
    let sampler = tokio::spawn({
        let (peak_kb, done) = (peak_kb.clone(), done.clone());
        async move {
            while !done.load(Ordering::Relaxed) {
                peak_kb.fetch_max((rss_mb() * 1024.0) as u64, Ordering::Relaxed);
                tokio::time::sleep(Duration::from_millis(20)).await;
            }
        }
    });
    let url = api.url("/api/v1/auth/login");
    let one = reqwest::Client::new();
    let good = tally(
        (0..sizes.logins).map(|_| {
            one.post(&url)
                .json(&json!({"username": api.username, "password": PASSWORD}))
        }),
        sizes.parallel,
    )
    .await;
    let addresses: Vec<reqwest::Client> = (1..=50u8)
        .map(|i| {
            reqwest::Client::builder()
                .local_address(IpAddr::from([127, 0, 1, i]))
                .build()
        })
        .collect::<Result<_, _>>()?;
    let wrong = tally(
        (0..sizes.logins).map(|i| {
            addresses[i % addresses.len()].post(&url).json(
                &json!({"username": format!("nobody-{i}"), "password": "not the password at all"}),
            )
        }),
        sizes.parallel,
    )
    .await;
    done.store(true, Ordering::Relaxed);
    let _ = sampler.await;
    // Let the pools return what they took.
    tokio::time::sleep(Duration::from_secs(2)).await;
    let peak = peak_kb.load(Ordering::Relaxed) as f64 / 1024.0;
    Ok(Logins {
        // The peak is over the flood including its start (the sampler's KiB floor must not put
        // it below the reading it started from).
        rss_mb: (round3(before), round3(peak.max(before)), round3(rss_mb())),
        good,
        wrong,
    })
}

/// Sends every request, `parallel` at a time; answers by status (0: no answer).
async fn tally(
    requests: impl Iterator<Item = reqwest::RequestBuilder>,
    parallel: usize,
) -> BTreeMap<u16, u64> {
    let answers: Vec<u16> = futures_util::stream::iter(requests)
        .map(|rb| async move { rb.send().await.map_or(0, |r| r.status().as_u16()) })
        .buffer_unordered(parallel.max(1))
        .collect()
        .await;
    let mut counts = BTreeMap::new();
    for s in answers {
        *counts.entry(s).or_insert(0) += 1;
    }
    counts
}

struct Flood {
    loops: LoopSummary,
    /// The simulation pool's thread counts as "load generator" (not `exoarm-srv`).
    cpu: CpuUsage,
    answers: BTreeMap<u16, u64>,
    wall_s: f64,
}

async fn simulation_flood(
    server: &BenchServer,
    handles: &[Arc<crate::realtime::DeviceHandle>],
    sizes: Sizes,
) -> anyhow::Result<Flood> {
    let body = json!({"device_model": "assiston_arm", "patient": {"preset": "healthy"},
        "exercise": circle_exercise(sizes.simulation_s)});
    let url = server.api.url("/api/v1/simulations");
    let client = reqwest::Client::new();
    let windows = LoopWindows::open(handles).await;
    let cpu0 = CpuSample::now();
    let began = Instant::now();
    let answers = tally(
        (0..sizes.simulations).map(|_| {
            client
                .post(&url)
                .header(reqwest::header::COOKIE, &server.api.cookie)
                .json(&body)
        }),
        sizes.simulations,
    )
    .await;
    let wall_s = began.elapsed().as_secs_f64();
    let loops = windows.read();
    Ok(Flood {
        loops,
        answers,
        wall_s,
        cpu: CpuUsage::between(&cpu0, &CpuSample::now()),
    })
}

struct Disk {
    estop_ms: (f64, f64),
    login_status: u16,
    health_writable: bool,
    stop_after_s: Option<f64>,
    stop_kind: Option<String>,
    recovered_after_s: Option<f64>,
}

async fn full_disk(server: &BenchServer, running: &str, idle: &str) -> anyhow::Result<Disk> {
    let pool = server.pool.clone();
    let pages = server
        .on_server(async move { crate::db::page_count(&pool).await })
        .await??;
    let pool = server.pool.clone();
    server
        .on_server(async move { crate::db::set_page_quota(&pool, pages + 4).await })
        .await??;
    let quota_at = Instant::now();
    let mut stop_after_s = None;
    let mut stop_kind = None;
    while quota_at.elapsed() < Duration::from_secs(20) {
        let (_, device) = server
            .api
            .get(&format!("/api/v1/devices/{running}"))
            .await?;
        if let Some(kind) = device["protective_stop"]["kind"].as_str() {
            stop_after_s = Some(round3(quota_at.elapsed().as_secs_f64()));
            stop_kind = Some(kind.to_owned());
            break;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let estop_ms = estop_latency(&server.api, idle, 5).await?;
    let login_status = reqwest::Client::new()
        .post(server.api.url("/api/v1/auth/login"))
        .json(&json!({"username": server.api.username, "password": PASSWORD}))
        .send()
        .await?
        .status()
        .as_u16();
    let (_, health) = server.api.get("/health").await?;
    let health_writable = health["database"]["writable"].as_bool().unwrap_or(true);
    let pool = server.pool.clone();
    server
        .on_server(async move { crate::db::set_page_quota(&pool, 1 << 30).await })
        .await??;
    let lifted = Instant::now();
    let mut recovered_after_s = None;
    while lifted.elapsed() < Duration::from_secs(30) {
        let (_, health) = server.api.get("/health").await?;
        if health["database"]["writable"].as_bool() == Some(true) {
            recovered_after_s = Some(round3(lifted.elapsed().as_secs_f64()));
            break;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    Ok(Disk {
        estop_ms,
        login_status,
        health_writable,
        stop_after_s,
        stop_kind,
        recovered_after_s,
    })
}
