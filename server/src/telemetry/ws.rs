//! One WebSocket client of a device's telemetry.
//!
//! Each client subscribes to the device's broadcast hub, keeps every sample
//! whose time has reached its next decimation slot (`rate_hz`), and sends what
//! it kept at most [`MAX_MESSAGES_PER_S`] times a second. A client that falls
//! behind the hub loses the oldest batches (`Lagged`), never slows the loop or
//! the other clients.
//!
//! Client → server: `{"type":"heartbeat"}`. A therapist's or admin's heartbeats feed the
//! deadman of the exercise their login started (see `DeviceHandle::heartbeat`).

use std::fmt::Write;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::ws::{Message, WebSocket};
use exoarm_control::runtime::{MAX_DOFS, Sample};
use futures_util::{SinkExt, StreamExt};
use tokio::sync::{broadcast, watch};
use tokio::time::Instant;

use crate::realtime::{DeviceHandle, HubMessage};

pub const DEFAULT_RATE_HZ: u32 = 50;
/// Telemetry messages per second at most (contract: about 20).
pub const MAX_MESSAGES_PER_S: u32 = 20;
/// How early before its grid slot a message may go: kept samples come on their own grid
/// (every 20 ms at 50 Hz), so without it a sample landing just before a slot would wait a
/// whole sample interval. The average stays `MAX_MESSAGES_PER_S`.
const EARLY: Duration = Duration::from_millis(10);

/// Keeps samples at `rate_hz` of device time.
#[derive(Debug)]
pub struct Decimator {
    interval_s: f64,
    next_t_s: f64,
}

impl Decimator {
    pub fn new(rate_hz: u32) -> Self {
        Self {
            interval_s: 1.0 / f64::from(rate_hz.max(1)),
            next_t_s: f64::NEG_INFINITY,
        }
    }

    pub fn keep(&mut self, t_s: f64) -> bool {
        if t_s + 1e-9 < self.next_t_s {
            return false;
        }
        // Slots advance on a fixed grid; after a gap, restart from this sample.
        self.next_t_s = if t_s - self.next_t_s > self.interval_s {
            t_s + self.interval_s
        } else {
            self.next_t_s + self.interval_s
        };
        true
    }
}

/// `"key":{"name":value,...}` for the finite values only (JSON has no NaN).
fn write_named_values<'a>(
    out: &mut String,
    key: &str,
    names: impl Iterator<Item = &'a str>,
    values: &[f64],
) {
    let _ = write!(out, "\"{key}\":{{");
    let mut first = true;
    for (name, v) in names.zip(values) {
        if v.is_finite() {
            if !first {
                out.push(',');
            }
            first = false;
            let _ = write!(out, "\"{name}\":{v}");
        }
    }
    out.push('}');
}

fn write_sample(out: &mut String, device: &DeviceHandle, s: &Sample) {
    let d = &device.description;
    let _ = write!(
        out,
        "{{\"t_s\":{},\"exercise_t_s\":{},",
        s.t_s, s.exercise_t_s
    );
    write_named_values(out, "ref", d.dofs.iter().map(|x| x.name), &s.reference);
    out.push(',');
    write_named_values(out, "pos", d.dofs.iter().map(|x| x.name), &s.position);
    out.push(',');
    write_named_values(
        out,
        "force",
        d.force_channels.iter().map(|x| x.name),
        &s.force,
    );
    // The generalized force the device commands on each DoF it drives towards a reference
    // (N or N·m; the 3RRP's task wrench on `gh_x_m`, `gh_z_m`, `flexion_rad`).
    let effort: [f64; MAX_DOFS] = std::array::from_fn(|i| s.commanded_effort(i));
    out.push(',');
    write_named_values(out, "effort", d.dofs.iter().map(|x| x.name), &effort);
    let _ = write!(
        out,
        ",\"phase\":\"{}\",\"rep\":{},\"state\":\"{}\"",
        s.phase.as_str(),
        s.rep,
        s.state.as_str()
    );
    // The running exercise's support level (0..1); null without an exercise.
    if s.assistance.is_finite() {
        let _ = write!(out, ",\"assistance\":{}}}", s.assistance);
    } else {
        out.push_str(",\"assistance\":null}");
    }
}

fn telemetry_message(seq: u64, device: &DeviceHandle, samples: &[Sample]) -> String {
    let mut out = String::with_capacity(64 + samples.len() * 400);
    let _ = write!(out, "{{\"type\":\"telemetry\",\"seq\":{seq},\"samples\":[");
    for (i, s) in samples.iter().enumerate() {
        if i > 0 {
            out.push(',');
        }
        write_sample(&mut out, device, s);
    }
    out.push_str("]}");
    out
}

fn hub_text(msg: &HubMessage) -> Option<String> {
    let v = match msg {
        HubMessage::Samples(_) => return None,
        HubMessage::State(state) => serde_json::json!({"type": "state", "state": state.as_str()}),
        HubMessage::Safety {
            kind,
            detail,
            count,
        } => {
            serde_json::json!({"type": "event", "kind": kind.as_str(), "detail": detail, "count": count})
        }
        HubMessage::ExerciseEnded { exercise_id, state } => {
            serde_json::json!({"type": "exercise", "exercise_id": exercise_id, "state": state})
        }
        HubMessage::ProtectiveStop(stop) => serde_json::json!({
            "type": "protective_stop",
            "stop": crate::routes::devices::protective_stop_json(stop.as_ref()),
        }),
    };
    Some(v.to_string())
}

/// `{"type":"heartbeat"}` (contract), with any whitespace or extra fields.
fn is_heartbeat(text: &str) -> bool {
    text.len() <= 1024
        && serde_json::from_str::<serde_json::Value>(text)
            .is_ok_and(|v| v.get("type").and_then(|t| t.as_str()) == Some("heartbeat"))
}

/// The login a socket rides on, re-checked every [`REVALIDATE_EVERY`]: a logout, an expiry
/// or an admin disabling the account or changing its role closes the socket (and with it its
/// heartbeats) within that time.
#[derive(Debug, Clone)]
pub struct SocketLogin {
    pub pool: sqlx::SqlitePool,
    /// The login's token hash ([`crate::auth::CurrentUser::login`]).
    pub hash: String,
    pub role: crate::domain::Role,
}

/// How often a socket's login is re-checked (issue 21: revocation within 1 s).
pub const REVALIDATE_EVERY: Duration = Duration::from_millis(500);
/// A ping every this many re-checks (20 s), well inside `net::IDLE_TIMEOUT`.
const PING_EVERY_TICKS: u64 = 40;
/// Close code of a socket whose login ended (an application code: 4000–4999).
pub const CLOSE_LOGIN_ENDED: u16 = 4001;

pub async fn serve(
    socket: WebSocket,
    device: Arc<DeviceHandle>,
    rate_hz: u32,
    login: SocketLogin,
    mut shutdown: watch::Receiver<bool>,
) {
    // Heartbeats count for the deadman only from logins that may operate the device.
    let beats_for = login.role.can_operate().then(|| login.hash.clone());
    let mut revalidate = tokio::time::interval(REVALIDATE_EVERY);
    revalidate.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut ticks: u64 = 0;
    let (mut tx, mut rx) = socket.split();
    let mut hub = device.hub.subscribe();
    let mut decimator = Decimator::new(rate_hz);
    let flush_every = Duration::from_secs(1) / MAX_MESSAGES_PER_S;
    let mut pending: Vec<Sample> = Vec::new();
    // Messages go out on a grid of `flush_every`, each up to `EARLY` before its slot, and only
    // when a batch has just added a kept sample: the message then ends with a fresh sample,
    // and its oldest is at most one grid step older (at 50 Hz: 40 ms, messages of 3 and 2
    // samples alternating). Flushing at the slot itself would send samples that waited for
    // it. On average `MAX_MESSAGES_PER_S`.
    let mut next_flush = Instant::now();
    let mut seq: u64 = 0;

    let hello = serde_json::json!({"type": "state", "state": device.state().as_str()}).to_string();
    if tx.send(Message::Text(hello.into())).await.is_err() {
        return;
    }
    loop {
        tokio::select! {
            msg = hub.recv() => match msg {
                Ok(HubMessage::Samples(batch)) => {
                    let before = pending.len();
                    pending.extend(batch.iter().filter(|s| decimator.keep(s.t_s)).copied());
                    let now = Instant::now();
                    if pending.len() > before && now + EARLY >= next_flush {
                        seq += 1;
                        let text = telemetry_message(seq, &device, &pending);
                        pending.clear();
                        next_flush += flush_every;
                        if next_flush + flush_every < now {
                            // After a quiet spell (no samples), restart the grid from now.
                            next_flush = now + flush_every;
                        }
                        if tx.send(Message::Text(text.into())).await.is_err() {
                            return;
                        }
                    }
                }
                Ok(other) => {
                    if let Some(text) = hub_text(&other)
                        && tx.send(Message::Text(text.into())).await.is_err()
                    {
                        return;
                    }
                }
                Err(broadcast::error::RecvError::Lagged(missed)) => {
                    tracing::debug!(device = %device.id, missed, "slow telemetry client skipped batches");
                }
                Err(broadcast::error::RecvError::Closed) => return,
            },
            incoming = rx.next() => match incoming {
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(Message::Text(text))) => {
                    if let Some(login) = &beats_for
                        && is_heartbeat(&text)
                    {
                        device.heartbeat(login);
                    }
                }
                Some(Ok(_)) => {}
            },
            _ = revalidate.tick() => {
                ticks += 1;
                // A client that only listens still answers pings: its connection is never
                // idle to the listener's timeout (`net::IDLE_TIMEOUT`).
                if ticks.is_multiple_of(PING_EVERY_TICKS)
                    && tx.send(Message::Ping(Vec::new().into())).await.is_err()
                {
                    return;
                }
                if !crate::auth::session::still_valid(&login.pool, &login.hash, login.role).await {
                    let frame = axum::extract::ws::CloseFrame {
                        code: CLOSE_LOGIN_ENDED,
                        reason: "the login has ended".into(),
                    };
                    let _ = tx.send(Message::Close(Some(frame))).await;
                    return;
                }
            }
            _ = shutdown.changed() => {
                let _ = tx.send(Message::Close(None)).await;
                return;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Decimator;

    #[test]
    fn decimation_keeps_the_requested_rate() {
        let mut d = Decimator::new(50);
        let kept = (0..1000).filter(|i| d.keep(f64::from(*i) * 0.001)).count();
        assert_eq!(kept, 50);
    }

    #[test]
    fn full_rate_keeps_every_sample() {
        let mut d = Decimator::new(1000);
        let kept = (0..1000).filter(|i| d.keep(f64::from(*i) * 0.001)).count();
        assert_eq!(kept, 1000);
    }
}
