//! The pump of one device: drains the loop's ring every few milliseconds, records
//! the samples of the running exercise, computes its metrics, resolves command
//! acknowledgements and fans everything out to WebSocket clients.

use std::sync::Arc;
use std::time::Duration;

use exoarm_control::metrics::MetricsAccumulator;
use exoarm_control::runtime::{DeviceState, Event, ExerciseOutcome, Sample};
use tokio::sync::watch;

use super::codec;
use super::recorder::{Recorder, WriteJob};
use crate::realtime::{DeviceHandle, HubMessage, LoopMessage, RecordingSpec};
use crate::time_fmt::now_rfc3339;

/// How often the ring is drained: the longest a sample waits before WebSocket clients see
/// it (they batch further, to about 20 messages a second: `ws.rs`). 5 ms keeps that wait
/// small beside the batching; 200 wake-ups a second per device cost little.
pub const DRAIN_INTERVAL: Duration = Duration::from_millis(5);
/// Samples per stored chunk: a second at 1 kHz. Codec version 2's adaptive coder learns each
/// chunk afresh and SQLite leaves up to an overflow page's slack per row, so longer chunks
/// store less (BENCHMARKS.md, 2026-12-20); a crash loses at most the chunk being gathered, and
/// the exercise's end stores what is left.
pub const CHUNK_SAMPLES: usize = 1000;

struct ActiveRecording {
    token: u64,
    spec: RecordingSpec,
    buffer: Vec<Sample>,
    chunk_seq: i64,
    metrics: MetricsAccumulator,
}

impl ActiveRecording {
    fn flush(&mut self, recorder: &Recorder) {
        if self.buffer.is_empty() {
            return;
        }
        let data = codec::encode(&self.buffer, &self.spec.dofs, self.spec.n_forces);
        recorder.send(WriteJob::Chunk {
            exercise_id: self.spec.exercise_id.clone(),
            chunk_seq: self.chunk_seq,
            t0_s: self.buffer[0].exercise_t_s,
            n_samples: self.buffer.len() as i64,
            data,
        });
        self.chunk_seq += 1;
        self.buffer.clear();
    }
}

fn outcome_state(outcome: ExerciseOutcome) -> &'static str {
    match outcome {
        ExerciseOutcome::Completed => "completed",
        ExerciseOutcome::Stopped => "stopped",
        ExerciseOutcome::Aborted => "aborted",
    }
}

struct Pump {
    device: Arc<DeviceHandle>,
    state_tx: watch::Sender<DeviceState>,
    recorder: Recorder,
    active: Option<ActiveRecording>,
}

impl Pump {
    fn record(&mut self, sample: &Sample) {
        if sample.exercise_token == 0 {
            return;
        }
        if self.active.as_ref().map(|a| a.token) != Some(sample.exercise_token) {
            let spec = self
                .device
                .recordings
                .lock()
                .unwrap()
                .remove(&sample.exercise_token);
            let Some(spec) = spec else { return };
            let metrics = MetricsAccumulator::new(&self.device.description, &spec.plan);
            if let Some(mut previous) = self.active.take() {
                previous.flush(&self.recorder);
            }
            self.active = Some(ActiveRecording {
                token: sample.exercise_token,
                spec,
                buffer: Vec::with_capacity(CHUNK_SAMPLES),
                chunk_seq: 0,
                metrics,
            });
        }
        if let Some(active) = self.active.as_mut() {
            active.metrics.push(sample);
            active.buffer.push(*sample);
            if active.buffer.len() >= CHUNK_SAMPLES {
                active.flush(&self.recorder);
            }
        }
    }

    fn exercise_ended(&mut self, token: u64, outcome: ExerciseOutcome) {
        let state = outcome_state(outcome);
        let (exercise_id, metrics) = match self.active.take() {
            Some(mut a) if a.token == token => {
                a.flush(&self.recorder);
                let metrics = serde_json::to_value(a.metrics.finish()).unwrap_or_default();
                (a.spec.exercise_id, metrics)
            }
            other => {
                self.active = other;
                // Ended before its first sample reached us (e.g. refused at once).
                match self.device.recordings.lock().unwrap().remove(&token) {
                    Some(spec) => (spec.exercise_id, serde_json::json!({})),
                    None => return,
                }
            }
        };
        {
            let mut current = self.device.current.lock().unwrap();
            if current.as_ref().is_some_and(|c| c.token == token) {
                *current = None;
            }
        }
        self.recorder.send(WriteJob::ExerciseEnded {
            exercise_id: exercise_id.clone(),
            state,
            ended_at: now_rfc3339(),
            metrics,
        });
        let _ = self
            .device
            .hub
            .send(HubMessage::ExerciseEnded { exercise_id, state });
    }

    fn event(&mut self, event: Event) {
        match event {
            Event::StateChanged { state } => {
                self.state_tx.send_replace(state);
                let _ = self.device.hub.send(HubMessage::State(state));
            }
            Event::Safety { kind, detail } => {
                if let Some(active) = self.active.as_mut() {
                    // The exercise being recorded (until its ExerciseEnded, which follows an
                    // event that ends it).
                    active.metrics.push_event(kind);
                }
                let current = self.device.current.lock().unwrap().clone();
                let session = self.device.session.lock().unwrap().clone();
                tracing::warn!(device = %self.device.id, kind = kind.as_str(), detail, "safety event");
                self.recorder.send(WriteJob::SafetyEvent {
                    device_id: self.device.id.clone(),
                    session_id: current.as_ref().map(|c| c.session_id.clone()).or(session),
                    exercise_id: current.map(|c| c.exercise_id),
                    kind: kind.as_str().to_owned(),
                    detail: detail.to_owned(),
                    at: now_rfc3339(),
                });
                let _ = self.device.hub.send(HubMessage::Safety { kind, detail });
            }
            Event::ExerciseEnded { token, outcome } => self.exercise_ended(token, outcome),
            Event::CommandDone { request_id, result } => {
                if let Some(tx) = self.device.pending.lock().unwrap().remove(&request_id) {
                    let _ = tx.send(result);
                }
            }
        }
    }
}

pub async fn run(
    device: Arc<DeviceHandle>,
    mut ring: rtrb::Consumer<LoopMessage>,
    state_tx: watch::Sender<DeviceState>,
    recorder: Recorder,
) {
    let mut pump = Pump {
        device,
        state_tx,
        recorder,
        active: None,
    };
    let mut interval = tokio::time::interval(DRAIN_INTERVAL);
    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    loop {
        interval.tick().await;
        let mut batch: Vec<Sample> = Vec::with_capacity(ring.slots());
        while let Ok(message) = ring.pop() {
            match message {
                LoopMessage::Sample(sample) => {
                    pump.record(&sample);
                    batch.push(sample);
                }
                LoopMessage::Event(event) => {
                    // Keep WebSocket order: samples before the event that followed them.
                    if !batch.is_empty() {
                        let samples = Arc::new(std::mem::take(&mut batch));
                        let _ = pump.device.hub.send(HubMessage::Samples(samples));
                    }
                    pump.event(event);
                }
            }
        }
        if !batch.is_empty() {
            let _ = pump.device.hub.send(HubMessage::Samples(Arc::new(batch)));
        }
        if ring.is_abandoned() && ring.is_empty() {
            // The loop thread has ended (shutdown): store what is left.
            if let Some(mut active) = pump.active.take() {
                active.flush(&pump.recorder);
            }
            return;
        }
    }
}
