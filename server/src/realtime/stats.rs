//! Loop timing figures, written by the loop thread and read by `GET /devices/{id}/loop`.
//!
//! The loop keeps its own histograms (no allocation after start) and publishes
//! percentiles into atomics a few times a second; readers never touch the loop.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

use hdrhistogram::Histogram;
use serde::Serialize;

/// Nanosecond histogram, 1 ns .. 10 s, 3 significant digits.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 10_000_000_000, 3).expect("valid static histogram bounds")
}

#[derive(Debug, Default)]
struct Percentiles {
    p50_ns: AtomicU64,
    p99_ns: AtomicU64,
    max_ns: AtomicU64,
}

impl Percentiles {
    fn publish(&self, h: &Histogram<u64>) {
        self.p50_ns.store(h.value_at_quantile(0.50), Relaxed);
        self.p99_ns.store(h.value_at_quantile(0.99), Relaxed);
        self.max_ns.store(h.max(), Relaxed);
    }

    fn snapshot_us(&self) -> PercentilesUs {
        let us = |a: &AtomicU64| a.load(Relaxed) as f64 / 1000.0;
        PercentilesUs {
            p50: us(&self.p50_ns),
            p99: us(&self.p99_ns),
            max: us(&self.max_ns),
        }
    }
}

#[derive(Debug, Default)]
pub struct LoopStats {
    pub rate_hz: AtomicU64,
    pub ticks: AtomicU64,
    pub overruns: AtomicU64,
    /// Samples the loop could not hand over because the queue to the async side was full.
    pub dropped_messages: AtomicU64,
    compute: Percentiles,
    period_error: Percentiles,
}

#[derive(Debug, Clone, Copy, Serialize)]
pub struct PercentilesUs {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

/// The contract's `GET /devices/{id}/loop` body (plus `dropped_messages`).
#[derive(Debug, Clone, Serialize)]
pub struct LoopReport {
    pub rate_hz: u64,
    pub ticks: u64,
    pub overruns: u64,
    pub dropped_messages: u64,
    pub tick_compute_us: PercentilesUs,
    pub period_error_us: PercentilesUs,
}

impl LoopStats {
    pub fn publish(&self, compute: &Histogram<u64>, period_error: &Histogram<u64>) {
        self.compute.publish(compute);
        self.period_error.publish(period_error);
    }

    pub fn report(&self) -> LoopReport {
        LoopReport {
            rate_hz: self.rate_hz.load(Relaxed),
            ticks: self.ticks.load(Relaxed),
            overruns: self.overruns.load(Relaxed),
            dropped_messages: self.dropped_messages.load(Relaxed),
            tick_compute_us: self.compute.snapshot_us(),
            period_error_us: self.period_error.snapshot_us(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn published_percentiles_read_back_in_microseconds() {
        let stats = LoopStats::default();
        let mut h = new_histogram();
        for ns in 1..=1000u64 {
            h.record(ns * 1000).unwrap();
        }
        stats.publish(&h, &h);
        let r = stats.report();
        assert_relative_eq!(r.tick_compute_us.p50, 500.0, max_relative = 0.01);
        assert_relative_eq!(r.tick_compute_us.p99, 990.0, max_relative = 0.01);
        assert_relative_eq!(r.period_error_us.max, 1000.0, max_relative = 0.01);
    }
}
