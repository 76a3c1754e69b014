//! Crash test: the real `exoarm serve`, SIGKILLed while an exercise records, restarted on the
//! same database again and again (one clinic database surviving many crashes).
//!
//! After every restart: each session so far is `interrupted` with its exercise `interrupted`;
//! every telemetry sample committed before a kill reads back (the CSV parses, `t_s` strictly
//! increases, no partial row, as many rows as the stored chunks hold, and earlier exercises
//! keep exactly what they had); `PRAGMA integrity_check` is `ok`; the device is idle and
//! still. The pump stores a chunk every 1000 samples (`telemetry::pump::CHUNK_SAMPLES`, a
//! second at 1 kHz) and the recorder commits it at once, so a run shorter than that may
//! legitimately leave no sample: only runs of 1400 ms or more must have some.
//!
//! `EXOARM_CRASH_ITERATIONS` (default 20) and `EXOARM_CRASH_SEED` (default: the clock,
//! printed) reproduce a run.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{Context, bail, ensure};
use reqwest::StatusCode;
use serde_json::Value;
use sqlx::ConnectOptions;
use sqlx::sqlite::SqliteConnectOptions;

use crate::binary::{self, Server};
use crate::exercises::circle;
use crate::helpers::{Client, PASSWORD, body};

const USERNAME: &str = "crash-therapist";
/// Runs at least this long must have stored samples (a chunk is 1000 ms of samples).
const MUST_STORE_AFTER_MS: u64 = 1400;
/// "Still": every DoF moves less than this in 100 ms (the killed exercise's circle, 10 mm at
/// 0.5 Hz, moves the GH centre 3 mm in 100 ms).
const STILL_M: f64 = 0.0005;
const STILL_RAD: f64 = 0.01;

/// One killed exercise.
#[derive(Debug)]
struct Crash {
    session: String,
    exercise: String,
    run_ms: u64,
    /// Starts refused (409) before this one was accepted.
    refused: u32,
    /// Size of the WAL the killed server left behind.
    wal_bytes: u64,
    /// Samples stored (known once the next server has started).
    samples: Option<u64>,
}

/// splitmix64: reproducible run lengths without a dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn between(&mut self, lo: u64, hi: u64) -> u64 {
        lo + self.next() % (hi - lo + 1)
    }
}

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().and_then(|v| v.parse().ok())
}

fn log_tail(log: &Path) -> String {
    let text = std::fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(30)..].join("\n")
}

#[tokio::test]
async fn the_database_survives_repeated_sigkills_mid_exercise() {
    let iterations = env_u64("EXOARM_CRASH_ITERATIONS").unwrap_or(20);
    let seed = env_u64("EXOARM_CRASH_SEED").unwrap_or_else(|| {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64)
    });
    let dir = tempfile::tempdir().unwrap();
    let database = dir.path().join("clinic.db");
    let log = dir.path().join("server.log");
    if let Err(e) = run(iterations, seed, &database, &log).await {
        panic!(
            "{e:?}\n(EXOARM_CRASH_SEED={seed})\nlast server log lines:\n{}",
            log_tail(&log)
        );
    }
}

async fn run(iterations: u64, seed: u64, database: &Path, log: &Path) -> anyhow::Result<()> {
    let started = Instant::now();
    let mut rng = Rng(seed);
    println!("crash test: {iterations} iterations, EXOARM_CRASH_SEED={seed}");
    create_therapist(database).await?;
    let mut crashes: Vec<Crash> = Vec::new();
    for i in 0..=iterations {
        let iteration = Instant::now();
        let server = Server::start(database, log).await?;
        let boot_ms = server.started.elapsed().as_millis();
        let mut client = Client {
            http: reqwest::Client::new(),
            base: server.base.clone(),
            cookie: None,
            settled: None,
        };
        let r = client.login(USERNAME, PASSWORD).await;
        ensure!(r.status() == StatusCode::OK, "login: {}", r.status());

        // What the last run left, and everything before it.
        check_history(&client, database, &mut crashes)
            .await
            .with_context(|| format!("after crash {i}"))?;
        let device = client.device_of("assiston_arm").await;
        check_idle_and_still(&client, &device)
            .await
            .with_context(|| format!("the device after crash {i}"))?;
        if let Some(last) = crashes.last() {
            println!(
                "crash {:2}: ran {:4} ms ({} starts refused first), killed leaving a {:6} B WAL, \
                 {:4} samples stored; restarted in {boot_ms} ms, {} sessions checked at {} ms",
                crashes.len(),
                last.run_ms,
                last.refused,
                last.wal_bytes,
                last.samples.unwrap_or(0),
                crashes.len(),
                iteration.elapsed().as_millis()
            );
        }
        if i == iterations {
            server.terminate().await?;
            break;
        }

        let patient = client.new_patient().await;
        let r = client.open_session(&patient, &device).await;
        ensure!(
            r.status() == StatusCode::CREATED,
            "open session: {}",
            r.status()
        );
        let session = body(r).await["id"].as_str().unwrap().to_owned();
        let (exercise, refused) = start_exercise(&client, &session).await?;
        let running = Instant::now();
        // Up to two chunks and a bit: runs that stored none, one or two chunks.
        let planned_ms = rng.between(200, 2400);
        tokio::time::sleep(Duration::from_millis(planned_ms)).await;
        let s = client.session(&session).await;
        ensure!(
            s["exercises"][0]["state"] == "running",
            "the exercise is still running before the kill: {s}"
        );
        server.kill().await?;
        let run_ms = running.elapsed().as_millis() as u64;
        let wal = std::path::PathBuf::from(format!("{}-wal", database.display()));
        crashes.push(Crash {
            session,
            exercise,
            run_ms,
            refused,
            wal_bytes: std::fs::metadata(wal).map_or(0, |m| m.len()),
            samples: None,
        });
    }

    // The database after the last (graceful) stop, on a connection of its own.
    let mut conn = read_only(database).await?;
    let problems: Vec<String> = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_all(&mut conn)
        .await?;
    ensure!(problems == ["ok"], "integrity check: {problems:?}");
    let open: i64 = sqlx::query_scalar(
        "SELECT COUNT(*) FROM sessions WHERE state = 'open' OR id IN \
         (SELECT session_id FROM exercises WHERE state IN ('running', 'paused', 'stopping'))",
    )
    .fetch_one(&mut conn)
    .await?;
    ensure!(open == 0, "{open} sessions left open");
    sqlx::Connection::close(conn).await?;

    let samples: u64 = crashes.iter().filter_map(|c| c.samples).sum();
    let run_ms: u64 = crashes.iter().map(|c| c.run_ms).sum();
    let empty = crashes.iter().filter(|c| c.samples == Some(0)).count();
    println!(
        "crash test: {} SIGKILLs mid-exercise, {run_ms} ms of exercise, {samples} samples stored \
         and read back ({empty} runs under a chunk stored none); every session interrupted, \
         integrity ok, in {:.1} s",
        crashes.len(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `exoarm user add`, before the first start (so no bootstrap admin is created).
async fn create_therapist(database: &Path) -> anyhow::Result<()> {
    use tokio::io::AsyncWriteExt;
    let mut child = tokio::process::Command::new(binary::exoarm())
        .args(["user", "add", "--username", USERNAME, "--role", "therapist"])
        .arg("--password-stdin")
        .arg("--database")
        .arg(database)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()?;
    let mut stdin = child.stdin.take().unwrap();
    stdin.write_all(format!("{PASSWORD}\n").as_bytes()).await?;
    drop(stdin);
    let out = child.wait_with_output().await?;
    ensure!(
        out.status.success(),
        "exoarm user add: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    Ok(())
}

/// Starts a long passive circle; a start right after boot may find the arm still settling
/// into its hold (409 "not at its home pose"): retried for up to 2.5 s.
async fn start_exercise(client: &Client, session: &str) -> anyhow::Result<(String, u32)> {
    let deadline = Instant::now() + Duration::from_millis(2500);
    let mut refused = 0;
    loop {
        let r = client
            .post(
                &format!("/api/v1/sessions/{session}/exercises"),
                &circle(0.01, 30.0),
            )
            .await;
        let status = r.status();
        let v = body(r).await;
        if status == StatusCode::CREATED {
            return Ok((v["id"].as_str().unwrap().to_owned(), refused));
        }
        refused += 1;
        if status != StatusCode::CONFLICT || Instant::now() >= deadline {
            bail!("starting the exercise: {status} {v}");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

async fn read_only(database: &Path) -> anyhow::Result<sqlx::SqliteConnection> {
    Ok(SqliteConnectOptions::new()
        .filename(database)
        .read_only(true)
        .connect()
        .await?)
}

/// Every crash so far, through the API of the restarted server and a read-only connection
/// of the test's own.
async fn check_history(
    client: &Client,
    database: &Path,
    crashes: &mut [Crash],
) -> anyhow::Result<()> {
    let mut conn = read_only(database).await?;
    let problems: Vec<String> = sqlx::query_scalar("PRAGMA integrity_check")
        .fetch_all(&mut conn)
        .await?;
    ensure!(problems == ["ok"], "integrity check: {problems:?}");
    for (n, crash) in crashes.iter_mut().enumerate() {
        let what = || format!("crash {} (session {})", n + 1, crash.session);
        let s = client.session(&crash.session).await;
        ensure!(s["state"] == "interrupted", "{}: session {s}", what());
        ensure!(s["ended_at"].is_string(), "{}: session {s}", what());
        let exercises = s["exercises"].as_array().context("exercises")?;
        ensure!(exercises.len() == 1, "{}: session {s}", what());
        ensure!(
            exercises[0]["id"] == crash.exercise.as_str()
                && exercises[0]["state"] == "interrupted"
                && exercises[0]["ended_at"].is_string(),
            "{}: exercise {}",
            what(),
            exercises[0]
        );

        let (chunks, samples, max_seq): (i64, i64, Option<i64>) = sqlx::query_as(
            "SELECT COUNT(*), COALESCE(SUM(n_samples), 0), MAX(chunk_seq) \
             FROM telemetry_chunks WHERE exercise_id = ?",
        )
        .bind(crash.exercise.clone())
        .fetch_one(&mut conn)
        .await?;
        ensure!(
            max_seq.map_or(0, |m| m + 1) == chunks,
            "{}: chunks 0..{max_seq:?} are not all there ({chunks})",
            what()
        );
        let r = client.telemetry_csv(&crash.session, &crash.exercise).await;
        ensure!(
            r.status() == StatusCode::OK,
            "{}: CSV {}",
            what(),
            r.status()
        );
        let csv = r.text().await?;
        let rows = csv_rows(&csv).with_context(what)?;
        ensure!(
            rows == samples as u64,
            "{}: {rows} CSV rows, {samples} samples stored",
            what()
        );
        match crash.samples {
            // Stored before the kill: unchanged by every later crash.
            Some(before) => ensure!(
                before == rows,
                "{}: {rows} samples now, {before} after its own crash",
                what()
            ),
            None => {
                ensure!(
                    rows > 0 || crash.run_ms < MUST_STORE_AFTER_MS,
                    "{}: nothing stored after {} ms of exercise",
                    what(),
                    crash.run_ms
                );
                crash.samples = Some(rows);
            }
        }
    }
    sqlx::Connection::close(conn).await?;
    Ok(())
}

/// Parses a telemetry CSV: a header starting `t_s`, then whole rows of as many fields,
/// `t_s` strictly increasing, the last row ended. Returns the number of rows.
fn csv_rows(csv: &str) -> anyhow::Result<u64> {
    ensure!(csv.ends_with('\n'), "the CSV ends in a partial row");
    let mut lines = csv.lines();
    let header = lines.next().context("no CSV header")?;
    ensure!(header.starts_with("t_s,"), "CSV header {header}");
    let columns = header.split(',').count();
    let mut last_t = f64::NEG_INFINITY;
    let mut rows = 0;
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        ensure!(fields.len() == columns, "row {rows}: {line}");
        let t: f64 = fields[0]
            .parse()
            .with_context(|| format!("row {rows}: t_s `{}`", fields[0]))?;
        ensure!(t > last_t, "row {rows}: t_s {t} after {last_t}");
        last_t = t;
        rows += 1;
    }
    Ok(rows)
}

/// The restarted device is idle, free, and once its arm has settled into the hold it stays
/// still: two telemetry samples 100 ms apart differ by under [`STILL_M`] / [`STILL_RAD`] in
/// every DoF (within 3 s; the arm sags into the hold for about 0.7 s after boot).
async fn check_idle_and_still(client: &Client, device: &str) -> anyhow::Result<()> {
    let d = client.device(device).await;
    ensure!(d["state"] == "idle", "device {d}");
    ensure!(
        d["session_id"].is_null() && d["exercise_id"].is_null(),
        "device {d}"
    );
    let units: Vec<(String, String)> = d["dofs"]
        .as_array()
        .context("dofs")?
        .iter()
        .map(|x| {
            (
                x["name"].as_str().unwrap_or_default().to_owned(),
                x["unit"].as_str().unwrap_or_default().to_owned(),
            )
        })
        .collect();
    let still = |a: &Value, b: &Value| {
        units.iter().all(|(name, unit)| {
            let tolerance = if unit == "m" { STILL_M } else { STILL_RAD };
            match (a["pos"][name].as_f64(), b["pos"][name].as_f64()) {
                (Some(x), Some(y)) => (x - y).abs() < tolerance,
                _ => true,
            }
        })
    };
    let mut ws = client.telemetry_ws(device, 50).await;
    let deadline = tokio::time::Instant::now() + Duration::from_secs(3);
    let mut window: Vec<Value> = Vec::new();
    loop {
        ensure!(
            tokio::time::Instant::now() < deadline,
            "not still within 3 s: {:?}",
            window.last()
        );
        let m = ws.next_of_type("telemetry", Duration::from_secs(2)).await;
        for s in m["samples"].as_array().context("samples")? {
            ensure!(s["state"] == "idle", "sample {s}");
            window.push(s.clone());
        }
        let Some(last) = window.last() else { continue };
        let t = last["t_s"].as_f64().unwrap_or(0.0);
        let earlier = window
            .iter()
            .rev()
            .find(|s| s["t_s"].as_f64().is_some_and(|t0| t - t0 >= 0.1));
        if earlier.is_some_and(|e| still(e, last)) {
            return Ok(());
        }
        window.retain(|s| s["t_s"].as_f64().is_some_and(|t0| t - t0 < 0.3));
    }
}
