//! A telemetry WebSocket client that measures what it receives: frames, samples, missing
//! decimation slots, and each sample's age on arrival (sample-to-client latency).
//!
//! Latency: a sample's wall time is the loop's `epoch_unix_ns` (`GET /devices/{id}/loop`,
//! captured once when the loop started) plus its `t_s`; its arrival time is read from a
//! [`WallClock`] (a wall-clock anchor plus a monotonic delta, so both ends count monotonic
//! time from a wall-clock reading taken once).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering::Relaxed};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use futures_util::StreamExt;
use hdrhistogram::Histogram;
use serde::Deserialize;
use tokio::sync::watch;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

use crate::realtime::stats::new_histogram;

/// Wall-clock time without re-reading the wall clock: one anchor, then monotonic time.
#[derive(Debug, Clone, Copy)]
pub struct WallClock {
    unix0_ns: u64,
    instant0: Instant,
}

impl WallClock {
    pub fn new() -> Self {
        Self {
            unix0_ns: SystemTime::now()
                .duration_since(UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos() as u64),
            instant0: Instant::now(),
        }
    }

    pub fn now_unix_ns(&self) -> u64 {
        self.unix0_ns + self.instant0.elapsed().as_nanos() as u64
    }
}

/// What one client saw while measuring.
#[derive(Debug, Clone)]
pub struct WatchStats {
    pub connected: bool,
    pub error: Option<String>,
    /// Text messages of every type.
    pub messages: u64,
    /// `telemetry` messages.
    pub frames: u64,
    pub samples: u64,
    pub bytes: u64,
    /// Jumps in a telemetry message's `seq` (messages lost between server and client).
    pub seq_gaps: u64,
    /// Decimation slots with no sample (gaps in `t_s` longer than one slot): batches the
    /// server skipped for this client (lagging behind the hub) or the loop dropped.
    pub missed_slots: u64,
    /// Age of every sample on arrival, ns.
    pub latency_ns: Histogram<u64>,
    /// Age of the newest sample of each frame on arrival, ns (how fresh the view is).
    pub newest_latency_ns: Histogram<u64>,
    /// Samples that seemed to arrive before they were taken (clock anchors disagree).
    pub negative_latencies: u64,
    /// Device time covered while measuring, s (last − first sample).
    pub span_s: f64,
}

impl WatchStats {
    fn new() -> Self {
        Self {
            connected: false,
            error: None,
            messages: 0,
            frames: 0,
            samples: 0,
            bytes: 0,
            seq_gaps: 0,
            missed_slots: 0,
            latency_ns: new_histogram(),
            newest_latency_ns: new_histogram(),
            negative_latencies: 0,
            span_s: 0.0,
        }
    }
}

#[derive(Deserialize)]
struct Frame {
    #[serde(rename = "type")]
    kind: String,
    #[serde(default)]
    seq: Option<u64>,
    #[serde(default)]
    samples: Vec<FrameSample>,
}

#[derive(Deserialize)]
struct FrameSample {
    t_s: f64,
}

/// How one client connects and measures.
#[derive(Debug, Clone)]
pub struct WatchSpec {
    pub url: String,
    pub cookie: String,
    pub rate_hz: u32,
    /// The device loop's epoch, ns since the Unix epoch.
    pub epoch_unix_ns: u64,
    pub clock: WallClock,
    /// Counts only while true (warm-up and cool-down are read and ignored).
    pub measuring: Arc<AtomicBool>,
    /// Incremented once connected.
    pub connected: Arc<AtomicUsize>,
}

/// Connects, then reads until `stop` turns true or the server closes.
pub async fn watch(spec: WatchSpec, mut stop: watch::Receiver<bool>) -> WatchStats {
    let mut stats = WatchStats::new();
    let mut request = match spec.url.as_str().into_client_request() {
        Ok(r) => r,
        Err(e) => {
            stats.error = Some(e.to_string());
            return stats;
        }
    };
    if let Ok(v) = spec.cookie.parse() {
        request.headers_mut().insert("cookie", v);
    }
    let mut stream = match tokio_tungstenite::connect_async(request).await {
        Ok((s, _)) => s,
        Err(e) => {
            stats.error = Some(e.to_string());
            return stats;
        }
    };
    stats.connected = true;
    spec.connected.fetch_add(1, Relaxed);
    let slot_s = 1.0 / f64::from(spec.rate_hz.max(1));
    let mut last_seq: Option<u64> = None;
    let mut last_t: Option<f64> = None;
    let mut first_t: Option<f64> = None;
    loop {
        let msg = tokio::select! {
            m = stream.next() => m,
            _ = stop.changed() => break,
        };
        let text = match msg {
            Some(Ok(Message::Text(t))) => t,
            Some(Ok(Message::Close(_))) | None => break,
            Some(Ok(_)) => continue,
            Some(Err(e)) => {
                stats.error = Some(e.to_string());
                break;
            }
        };
        let now_ns = spec.clock.now_unix_ns();
        if !spec.measuring.load(Relaxed) {
            last_seq = None;
            last_t = None;
            continue;
        }
        stats.messages += 1;
        stats.bytes += text.len() as u64;
        let Ok(frame) = serde_json::from_str::<Frame>(text.as_str()) else {
            continue;
        };
        if frame.kind != "telemetry" {
            continue;
        }
        stats.frames += 1;
        if let (Some(prev), Some(seq)) = (last_seq, frame.seq)
            && seq > prev + 1
        {
            stats.seq_gaps += seq - prev - 1;
        }
        last_seq = frame.seq.or(last_seq);
        let mut newest: Option<f64> = None;
        for s in &frame.samples {
            stats.samples += 1;
            if let Some(prev) = last_t {
                let slots = ((s.t_s - prev) / slot_s).round();
                if slots > 1.0 {
                    stats.missed_slots += slots as u64 - 1;
                }
            }
            last_t = Some(s.t_s);
            first_t.get_or_insert(s.t_s);
            newest = Some(newest.map_or(s.t_s, |n: f64| n.max(s.t_s)));
            let taken_ns = spec.epoch_unix_ns as f64 + s.t_s * 1e9;
            let age = now_ns as f64 - taken_ns;
            if age < 0.0 {
                stats.negative_latencies += 1;
            }
            stats.latency_ns.saturating_record(age.max(1.0) as u64);
        }
        if let Some(t) = newest {
            let age = now_ns as f64 - (spec.epoch_unix_ns as f64 + t * 1e9);
            stats
                .newest_latency_ns
                .saturating_record(age.max(1.0) as u64);
        }
        if let (Some(a), Some(b)) = (first_t, last_t) {
            stats.span_s = b - a;
        }
    }
    let _ = stream.close(None).await;
    stats
}

/// Several clients' figures together.
#[derive(Debug)]
pub struct Fleet {
    pub clients: Vec<WatchStats>,
}

impl Fleet {
    /// The fleet's figures over a window of `window_s` seconds at `rate_hz`.
    pub fn json(&self, window_s: f64, rate_hz: u32) -> serde_json::Value {
        use super::measure::{round3, summary};
        let connected: Vec<&WatchStats> = self.clients.iter().filter(|c| c.connected).collect();
        let mut latency = new_histogram();
        let mut newest = new_histogram();
        for c in &connected {
            let _ = latency.add(&c.latency_ns);
            let _ = newest.add(&c.newest_latency_ns);
        }
        let per_client = |f: &dyn Fn(&WatchStats) -> f64| {
            let v: Vec<f64> = connected.iter().map(|c| f(c)).collect();
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
            serde_json::json!({
                "min": if v.is_empty() { 0.0 } else { round3(min) },
                "mean": round3(mean),
            })
        };
        let w = window_s.max(1e-9);
        let errors: Vec<&str> = self
            .clients
            .iter()
            .filter_map(|c| c.error.as_deref())
            .take(3)
            .collect();
        let missed: u64 = connected.iter().map(|c| c.missed_slots).sum();
        let got: u64 = connected.iter().map(|c| c.samples).sum();
        let missed_fraction = round3(missed as f64 / (missed + got).max(1) as f64);
        serde_json::json!({
            "clients": self.clients.len(),
            "connected": connected.len(),
            "rate_hz_requested": rate_hz,
            "frames": connected.iter().map(|c| c.frames).sum::<u64>(),
            "samples": connected.iter().map(|c| c.samples).sum::<u64>(),
            "bytes": connected.iter().map(|c| c.bytes).sum::<u64>(),
            "frames_per_s_per_client": per_client(&|c| c.frames as f64 / w),
            "samples_per_s_per_client": per_client(&|c| c.samples as f64 / w),
            "seq_gaps": connected.iter().map(|c| c.seq_gaps).sum::<u64>(),
            "missed_slots": connected.iter().map(|c| c.missed_slots).sum::<u64>(),
            "missed_fraction": missed_fraction,
            "latency_ms": summary(&latency, 1e6),
            "newest_sample_latency_ms": summary(&newest, 1e6),
            "negative_latencies": connected.iter().map(|c| c.negative_latencies).sum::<u64>(),
            "errors": errors,
        })
    }
}

/// Starts `n` clients spread over `specs` (round robin); returns their join handles.
pub fn spawn_fleet(
    specs: &[WatchSpec],
    n: usize,
    stop: &watch::Receiver<bool>,
) -> Vec<tokio::task::JoinHandle<WatchStats>> {
    (0..n)
        .filter_map(|i| specs.get(i % specs.len().max(1)).cloned())
        .map(|spec| tokio::spawn(watch(spec, stop.clone())))
        .collect()
}

/// Waits until `n` clients have connected (or `timeout` passed); how many did.
pub async fn wait_connected(
    connected: &AtomicUsize,
    n: usize,
    timeout: std::time::Duration,
) -> usize {
    let deadline = tokio::time::Instant::now() + timeout;
    while connected.load(Relaxed) < n && tokio::time::Instant::now() < deadline {
        tokio::time::sleep(std::time::Duration::from_millis(20)).await;
    }
    connected.load(Relaxed)
}

/// Waits for every client to end.
pub async fn join_fleet(handles: Vec<tokio::task::JoinHandle<WatchStats>>) -> Fleet {
    let mut clients = Vec::new();
    for h in handles {
        if let Ok(s) = h.await {
            clients.push(s);
        }
    }
    Fleet { clients }
}
