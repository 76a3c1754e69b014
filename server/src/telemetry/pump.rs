//! The pump of one device: drains the loop's ring every few milliseconds, records
//! the samples of the running exercise, computes its metrics, resolves command
//! acknowledgements and fans everything out to WebSocket clients.

use std::sync::Arc;
use std::time::Duration;

use exoarm_control::metrics::MetricsAccumulator;
use exoarm_control::runtime::{
    Command, DeviceState, Event, ExerciseOutcome, Quantity, SafetyKind, Sample,
};
use tokio::sync::watch;

use super::codec;
use super::recorder::{Recorder, WriteJob};
use crate::realtime::{DeviceHandle, HubMessage, LoopMessage, LoopOutput, RecordingSpec};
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
/// A safety event the same as the one before (kind, joint or channel, check) within this
/// long is merged into it with a count, not listed again.
pub const MERGE_WINDOW: Duration = Duration::from_secs(10);

/// Merges a safety event into the one before when it repeats it (same kind, check and joint
/// or channel, within [`MERGE_WINDOW`]).
#[derive(Debug, Default)]
struct EventMerger {
    last: Option<(
        SafetyKind,
        &'static str,
        Option<Quantity>,
        u32,
        std::time::Instant,
    )>,
}

impl EventMerger {
    /// How many times in a row this event has now happened (1: a new one).
    fn offer(
        &mut self,
        kind: SafetyKind,
        detail: &'static str,
        quantity: Option<Quantity>,
        now: std::time::Instant,
    ) -> u32 {
        let count = match self.last {
            Some((k, d, q, n, at))
                if k == kind
                    && d == detail
                    && q == quantity
                    && now.duration_since(at) < MERGE_WINDOW =>
            {
                n + 1
            }
            _ => 1,
        };
        self.last = Some((kind, detail, quantity, count, now));
        count
    }
}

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
    events: EventMerger,
    /// The exercise token a recording failure has already stopped.
    stopped_for_recording: Option<u64>,
}

impl Pump {
    fn record(&mut self, sample: &Sample) {
        if sample.exercise_token == 0 {
            return;
        }
        if self.active.as_ref().map(|a| a.token) != Some(sample.exercise_token) {
            let spec = self.device.take_recording(sample.exercise_token);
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

    /// An exercise whose samples cannot be stored (the database takes no writes: a full
    /// disk) ends in a protective stop: the therapist and the report need what is being lost.
    fn stop_if_not_recording(&mut self) {
        let Some(token) = self.active.as_ref().map(|a| a.token) else {
            return;
        };
        if self.stopped_for_recording == Some(token)
            || self.recorder.stats().write_failure().is_none()
        {
            return;
        }
        self.stopped_for_recording = Some(token);
        tracing::error!(device = %self.device.id, "recording failed: stopping the exercise");
        self.device.fire(Command::HostFault {
            kind: SafetyKind::RecordingFailed,
            detail: "the exercise cannot be recorded (the database takes no writes: is the disk full?); the arm is held",
        });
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
                match self.device.take_recording(token) {
                    Some(spec) => (spec.exercise_id, serde_json::json!({})),
                    None => return,
                }
            }
        };
        self.device.exercise_ended(token);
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
                self.device.publish(HubMessage::State(state));
            }
            Event::Safety {
                kind,
                detail,
                measured,
            } => {
                if let Some(active) = self.active.as_mut() {
                    // The exercise being recorded (until its ExerciseEnded, which follows an
                    // event that ends it).
                    active.metrics.push_event(kind);
                }
                let text = super::safety_text::describe(
                    &self.device.description,
                    kind,
                    detail,
                    measured.as_ref(),
                );
                let count = self.events.offer(
                    kind,
                    detail,
                    measured.map(|m| m.quantity),
                    std::time::Instant::now(),
                );
                self.device.publish(HubMessage::Safety {
                    kind,
                    detail: text.clone(),
                    count,
                });
                if count > 1 {
                    self.recorder.send(WriteJob::SafetyEventRepeated {
                        device_id: self.device.id.clone(),
                        kind: kind.as_str().to_owned(),
                        count,
                        at: now_rfc3339(),
                    });
                    return;
                }
                let (session_id, exercise_id) = self.device.event_context();
                tracing::warn!(device = %self.device.id, kind = kind.as_str(), detail = %text, "safety event");
                self.recorder.send(WriteJob::SafetyEvent {
                    device_id: self.device.id.clone(),
                    session_id,
                    exercise_id,
                    kind: kind.as_str().to_owned(),
                    detail: text,
                    at: now_rfc3339(),
                });
            }
            Event::ExerciseEnded { token, outcome } => self.exercise_ended(token, outcome),
            Event::ProtectiveStopChanged { stop } => {
                self.device.set_protective_stop(stop);
                self.device.publish(HubMessage::ProtectiveStop(stop));
            }
            Event::CommandDone { request_id, result } => {
                self.device.resolve_command(request_id, result);
            }
        }
    }
}

/// Drains `output` of `device`'s loop until the loop ends. Reads nothing of the handle's
/// internals: it publishes, hands over recordings and answers commands through its methods.
pub async fn run(device: Arc<DeviceHandle>, output: LoopOutput, recorder: Recorder) {
    let LoopOutput {
        mut ring,
        state: state_tx,
    } = output;
    let mut pump = Pump {
        device,
        state_tx,
        recorder,
        active: None,
        events: EventMerger::default(),
        stopped_for_recording: None,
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
                        pump.device.publish(HubMessage::Samples(samples));
                    }
                    pump.event(event);
                }
            }
        }
        if !batch.is_empty() {
            pump.device.publish(HubMessage::Samples(Arc::new(batch)));
        }
        pump.stop_if_not_recording();
        if ring.is_abandoned() && ring.is_empty() {
            // The loop thread has ended (shutdown): store what is left.
            if let Some(mut active) = pump.active.take() {
                active.flush(&pump.recorder);
            }
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    #[test]
    fn repeats_of_the_same_check_on_the_same_joint_merge_and_others_do_not() {
        let mut m = EventMerger::default();
        let t0 = Instant::now();
        let speed = Some(Quantity::Speed(9));
        let limit = SafetyKind::VelocityLimit;
        assert_eq!(m.offer(limit, "too fast", speed, t0), 1);
        assert_eq!(
            m.offer(limit, "too fast", speed, t0 + Duration::from_secs(1)),
            2
        );
        assert_eq!(
            m.offer(limit, "too fast", speed, t0 + Duration::from_secs(2)),
            3
        );
        // Another joint, then the first again: new events.
        assert_eq!(m.offer(limit, "too fast", Some(Quantity::Speed(4)), t0), 1);
        assert_eq!(
            m.offer(limit, "too fast", speed, t0 + Duration::from_secs(3)),
            1
        );
        // The same after the window: a new event.
        assert_eq!(
            m.offer(limit, "too fast", speed, t0 + Duration::from_secs(30)),
            1
        );
        assert_eq!(m.offer(SafetyKind::TorqueLimit, "too fast", speed, t0), 1);
    }
}
