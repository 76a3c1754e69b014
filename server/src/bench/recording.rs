//! `recording`: full-rate telemetry of N live devices written to SQLite (the real pumps and
//! the one writer), then synthetic chunks replayed through the same writer
//! ([`crate::telemetry::recorder::Recorder::send`], the pumps' path) at a higher offered rate
//! while the live devices go on — N live devices give N × 1000 samples/s, so the writer's
//! headroom is shown by the replay, and reported apart from the live part.

use std::time::{Duration, Instant};

use anyhow::Context;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::{Number as N, Text};
use exoarm_control::exercise::{ExercisePlan, ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::run_exercise;
use serde_json::json;

use super::devices::{cpu_rows, hold, loop_rows};
use super::harness::{BenchServer, ExerciseKeeper, circle_exercise};
use super::measure::{CpuSample, CpuUsage, LoopWindows, fmt_num, recorder_json, round3};
use super::{Options, Row, ScenarioReport};
use crate::db::{self, sessions::NewExercise};
use crate::telemetry::codec;
use crate::telemetry::csv::ChannelLayout;
use crate::telemetry::pump::CHUNK_SAMPLES;
use crate::telemetry::recorder::WriteJob;

/// Samples in a device-hour at 1 kHz.
const SAMPLES_PER_DEVICE_HOUR: f64 = 3_600_000.0;

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    let n = o.devices_or(16, 2);
    let seconds = o.seconds_or(60.0, 2.0);
    let replay_rate = o
        .replay_samples_per_s
        .unwrap_or(if o.quick { 20_000.0 } else { 100_000.0 })
        .max(0.0);
    let warmup_s = o.warmup_s();
    let server = BenchServer::start(&format!("assiston_arm={n}"), o).await?;
    let result = measure(&server, n, seconds, replay_rate, warmup_s).await;
    let stopped = server.stop().await;
    let (metrics, rows, notes) = result?;
    stopped?;
    Ok(ScenarioReport {
        scenario: "recording",
        settings: json!({
            "devices": n, "live_seconds": seconds, "replay_seconds": seconds,
            "replay_offered_samples_per_s": replay_rate, "warmup_s": warmup_s,
            "chunk_samples": CHUNK_SAMPLES, "synchronous": "FULL", "journal": "WAL",
            "exercise": circle_exercise(2.0 * seconds + warmup_s + 60.0),
        }),
        metrics,
        notes,
        rows,
        wall_s: 0.0,
    })
}

/// The plan the live devices run, for the replay's chunks and channel layout.
fn circle_plan(d: &DeviceDescription) -> anyhow::Result<ExercisePlan> {
    let list = [
        ("pattern", Text("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("duration_s", N(4.0)),
    ];
    plan_exercise(
        d,
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(&list),
    )
    .map_err(|e| anyhow::anyhow!("planning the replay's exercise: {e:?}"))
}

/// Real chunks to replay: a headless run of the live exercise, encoded as the pump does.
fn replay_chunks(d: &DeviceDescription, plan: ExercisePlan, n_forces: usize) -> Vec<Vec<u8>> {
    let patient = PatientParams::preset(crate::SimPatient::DEFAULT).unwrap_or_default();
    let hardware = simulated_patient_hardware(d, patient, 1);
    let mut samples = Vec::new();
    let _ = run_exercise(d.clone(), hardware, plan, &mut |s| samples.push(*s));
    samples
        .chunks_exact(CHUNK_SAMPLES)
        .map(|c| codec::encode(c, plan.recorded_dofs(), n_forces))
        .collect()
}

/// Waits until the writer has committed everything queued so far (at most `timeout`); s.
async fn drain(server: &BenchServer, timeout: Duration) -> f64 {
    let began = Instant::now();
    let target = server.recorder_stats.snapshot().samples_queued;
    while server.recorder_stats.snapshot().samples_committed < target && began.elapsed() < timeout {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    began.elapsed().as_secs_f64()
}

async fn measure(
    server: &BenchServer,
    n: usize,
    seconds: f64,
    replay_rate: f64,
    warmup_s: f64,
) -> anyhow::Result<(serde_json::Value, Vec<Row>, Vec<String>)> {
    let sessions = server.sessions().await?;
    let keeper = ExerciseKeeper::start(
        server,
        &sessions,
        circle_exercise(2.0 * seconds + warmup_s + 60.0),
    )
    .await?;
    let handles = server.handles();
    tokio::time::sleep(Duration::from_secs_f64(warmup_s)).await;

    // Live: the devices' own telemetry only.
    let size_a = server.checkpoint_and_size().await?;
    let rec_a = server.recorder_stats.snapshot();
    let cpu0 = CpuSample::now();
    let windows = LoopWindows::open(&handles).await;
    hold("recording (live)", seconds, &windows).await;
    let live_loops = windows.read();
    let cpu1 = CpuSample::now();
    let rec_b = server.recorder_stats.snapshot();
    let size_b = server.checkpoint_and_size().await?;
    let rec_b2 = server.recorder_stats.snapshot();
    let live_window_s = live_loops.window_s;
    let live = rec_b.since(&rec_a);
    let live_backlog = rec_b.samples_queued.saturating_sub(rec_b.samples_committed);
    let live_disk_samples = rec_b2.samples_committed - rec_a.samples_committed;
    let live_bytes_per_sample =
        size_b.saturating_sub(size_a) as f64 / live_disk_samples.max(1) as f64;
    let live_cpu = CpuUsage::between(&cpu0, &cpu1);

    // Replay: synthetic chunks of a synthetic exercise row, on top of the live devices.
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let plan = circle_plan(&d)?;
    let layout = ChannelLayout::for_plan(&d, &plan);
    let n_forces = layout.forces.len();
    let chunk_desc = d.clone();
    let chunks = tokio::task::spawn_blocking(move || replay_chunks(&chunk_desc, plan, n_forces))
        .await
        .context("encoding the replay's chunks")?;
    anyhow::ensure!(
        !chunks.is_empty(),
        "the headless run gave no chunk to replay"
    );
    let pool = server.pool.clone();
    let session_id = sessions[0].1.clone();
    let channels = serde_json::to_value(&layout)?;
    let row = server
        .on_server(async move {
            db::sessions::insert_exercise(
                &pool,
                NewExercise {
                    session_id: &session_id,
                    kind: "gh_mobilisation",
                    mode: "passive",
                    params: &json!({"bench_replay": true}),
                    channels: &channels,
                },
            )
            .await
        })
        .await??;
    let recorder = server.recorder().context("the writer is running")?.clone();

    let size_c = server.checkpoint_and_size().await?;
    let rec_c = server.recorder_stats.snapshot();
    let cpu2 = CpuSample::now();
    let windows = LoopWindows::open(&handles).await;
    let started = Instant::now();
    let mut sent_chunks: u64 = 0;
    let per_chunk = CHUNK_SAMPLES as f64;
    while started.elapsed().as_secs_f64() < seconds {
        let due = (started.elapsed().as_secs_f64() * replay_rate / per_chunk).floor() as u64;
        while sent_chunks < due {
            let data = chunks[(sent_chunks as usize) % chunks.len()].clone();
            recorder.send(WriteJob::Chunk {
                exercise_id: row.id.clone(),
                chunk_seq: sent_chunks as i64,
                t0_s: sent_chunks as f64 * per_chunk / 1000.0,
                n_samples: CHUNK_SAMPLES as i64,
                data,
            });
            sent_chunks += 1;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let replay_window_s = started.elapsed().as_secs_f64();
    let replay_loops = windows.read();
    let cpu3 = CpuSample::now();
    let rec_d = server.recorder_stats.snapshot();
    let backlog = rec_d.samples_queued.saturating_sub(rec_d.samples_committed);
    let drain_s = drain(server, Duration::from_secs(120)).await;
    drop(recorder);
    let size_d = server.checkpoint_and_size().await?;
    let rec_d2 = server.recorder_stats.snapshot();
    keeper.stop().await;
    let pool = server.pool.clone();
    let id = row.id.clone();
    server
        .on_server(async move { db::sessions::set_exercise_state(&pool, &id, "stopped").await })
        .await??;

    let replay = rec_d.since(&rec_c);
    let replay_cpu = CpuUsage::between(&cpu2, &cpu3);
    let replay_disk_samples = rec_d2.samples_committed - rec_c.samples_committed;
    let replay_bytes_per_sample =
        size_d.saturating_sub(size_c) as f64 / replay_disk_samples.max(1) as f64;
    let offered = sent_chunks as f64 * per_chunk / replay_window_s.max(1e-9);
    let committed_per_s = replay.samples_committed as f64 / replay_window_s.max(1e-9);
    let live_rate = n as f64 * 1000.0;
    // Kept up: what was still queued at the end is under a second of the offered load.
    let kept_up = (backlog as f64) <= offered + live_rate;
    let mb_per_device_hour = live_bytes_per_sample * SAMPLES_PER_DEVICE_HOUR / 1e6;

    let live_json = json!({
        "devices": n,
        "expected_samples_per_s": live_rate,
        "writer": recorder_json(&live, live_window_s, live_backlog),
        "disk_bytes_growth": size_b.saturating_sub(size_a),
        "disk_bytes_per_sample": round3(live_bytes_per_sample),
        "disk_mb_per_device_hour": round3(mb_per_device_hour),
        "loop": live_loops,
        "cpu": live_cpu,
    });
    let replay_json = json!({
        "offered_samples_per_s": round3(offered),
        "sent_samples": sent_chunks * CHUNK_SAMPLES as u64,
        "window_s": round3(replay_window_s),
        "committed_samples_per_s": round3(committed_per_s),
        "committed_includes_live_samples_per_s": live_rate,
        "backlog_samples_at_end": backlog,
        "kept_up": kept_up,
        "drain_s": round3(drain_s),
        "writer": recorder_json(&replay, replay_window_s, backlog),
        "disk_bytes_per_sample": round3(replay_bytes_per_sample),
        "loop": replay_loops,
        "cpu": replay_cpu,
    });

    let live_rec = &live_json["writer"];
    let replay_rec = &replay_json["writer"];
    let mut rows = vec![Row::new(
        "live: devices × window",
        format!("{n} × {} s", fmt_num(live_window_s)),
    )];
    rows.push(Row::new(
        "live: samples committed/s",
        format!(
            "{} (expected {}), backlog at end {live_backlog}",
            fmt_num(live_rec["samples_per_s"].as_f64().unwrap_or(0.0)),
            fmt_num(live_rate)
        ),
    ));
    rows.push(Row::new(
        "live: transactions/s, commit p50/p99/max",
        format!(
            "{}, {}",
            fmt_num(live_rec["transactions_per_s"].as_f64().unwrap_or(0.0)),
            super::measure::fmt_summary(&live_rec["commit_ms"], "ms")
        ),
    ));
    rows.push(Row::new(
        "live: queued→committed p50/p99/max",
        super::measure::fmt_summary(&live_rec["queued_to_committed_ms"], "ms"),
    ));
    rows.push(
        Row::new(
            "disk per device-hour",
            format!(
                "{} MB ({} B/sample on disk, {} B/sample payload)",
                fmt_num(mb_per_device_hour),
                fmt_num(live_bytes_per_sample),
                fmt_num(live_rec["payload_bytes_per_sample"].as_f64().unwrap_or(0.0))
            ),
        )
        .target("< 100 MB", mb_per_device_hour < 100.0),
    );
    loop_rows("live", &live_loops, &mut rows, true);
    rows.push(
        Row::new(
            "replay + live: samples committed/s",
            format!(
                "{} (offered {} replay + {} live), backlog at end {backlog}, drained in {} s",
                fmt_num(committed_per_s),
                fmt_num(offered),
                fmt_num(live_rate),
                fmt_num(drain_s)
            ),
        )
        .target("≥ 50 000 sustained", kept_up && committed_per_s >= 50_000.0),
    );
    rows.push(Row::new(
        "replay: commit p50/p99/max",
        super::measure::fmt_summary(&replay_rec["commit_ms"], "ms"),
    ));
    rows.push(Row::new(
        "replay: queued→committed p50/p99/max",
        super::measure::fmt_summary(&replay_rec["queued_to_committed_ms"], "ms"),
    ));
    loop_rows("during replay", &replay_loops, &mut rows, true);
    cpu_rows(&replay_cpu, &mut rows);
    let notes = vec![
        "live: the devices' own exercises, recorded by their pumps through the one writer \
         (a transaction per batch, synchronous=FULL, WAL)"
            .to_owned(),
        "replay: synthetic — chunks of a headless run of the same exercise, encoded like the \
         pumps', sent through Recorder::send for a synthetic exercise row at the offered rate \
         while the live devices go on; committed samples/s counts both"
            .to_owned(),
        "disk: database + WAL size after wal_checkpoint(TRUNCATE), growth divided by the samples \
         committed between the two checkpoints, × 3.6 M samples per device-hour; on a --database \
         with free pages the growth understates the cost"
            .to_owned(),
        "kept up: the backlog at the end of the replay is under one second of the offered load"
            .to_owned(),
    ];
    let metrics = json!({"live": live_json, "replay": replay_json});
    Ok((metrics, rows, notes))
}
