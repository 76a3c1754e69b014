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
    /// Wall-clock time (ns since the Unix epoch) of the loop's epoch, the instant its
    /// samples' `t_s` counts from; set once before the first tick (0 before the loop starts).
    pub epoch_unix_ns: AtomicU64,
    compute: Percentiles,
    period_error: Percentiles,
    /// Measurement windows ([`LoopStats::open_window`], `exoarm bench`).
    window: WindowStats,
}

/// A measurement window: the loop resets a second pair of (preallocated) histograms when a
/// new window is asked for and publishes them with the cumulative ones.
#[derive(Debug, Default)]
struct WindowStats {
    /// The window asked for (incremented by [`LoopStats::open_window`]).
    requested: AtomicU64,
    /// The window the published figures below belong to (0: none yet).
    generation: AtomicU64,
    ticks: AtomicU64,
    overruns: AtomicU64,
    dropped_messages: AtomicU64,
    compute: Percentiles,
    period_error: Percentiles,
}

/// The loop's figures since a window opened, as last published (every few hundred ticks).
#[derive(Debug, Clone, Serialize)]
pub struct WindowReport {
    /// Which window these figures belong to (the value [`LoopStats::open_window`] returned).
    pub generation: u64,
    pub ticks: u64,
    pub overruns: u64,
    pub dropped_messages: u64,
    pub tick_compute_us: PercentilesUs,
    pub period_error_us: PercentilesUs,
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
    /// Wall-clock time of the loop's epoch (ns since the Unix epoch): a sample's wall time
    /// is `epoch_unix_ns + t_s·10⁹`.
    pub epoch_unix_ns: u64,
}

impl LoopStats {
    /// Asks the loop to start a new measurement window (its histograms reset at the end of
    /// its current tick); returns the window's generation, which [`Self::window_report`]
    /// carries once the loop has published figures for it.
    pub fn open_window(&self) -> u64 {
        self.window.requested.fetch_add(1, Relaxed) + 1
    }

    /// The window last asked for (read by the loop once per tick: one atomic load).
    pub fn window_requested(&self) -> u64 {
        self.window.requested.load(Relaxed)
    }

    /// Called by the loop with its window histograms and counters.
    pub fn publish_window(
        &self,
        generation: u64,
        counters: (u64, u64, u64),
        compute: &Histogram<u64>,
        period_error: &Histogram<u64>,
    ) {
        let (ticks, overruns, dropped) = counters;
        // Generation last, so a reader that sees it also sees its figures (Relaxed is enough
        // on the x86 and ARM machines this runs on for a benchmark's purpose; the figures
        // are re-published every few hundred ticks anyway).
        self.window.ticks.store(ticks, Relaxed);
        self.window.overruns.store(overruns, Relaxed);
        self.window.dropped_messages.store(dropped, Relaxed);
        self.window.compute.publish(compute);
        self.window.period_error.publish(period_error);
        self.window.generation.store(generation, Relaxed);
    }

    /// The figures of the current window as last published; `None` before any window.
    pub fn window_report(&self) -> Option<WindowReport> {
        let generation = self.window.generation.load(Relaxed);
        (generation > 0).then(|| WindowReport {
            generation,
            ticks: self.window.ticks.load(Relaxed),
            overruns: self.window.overruns.load(Relaxed),
            dropped_messages: self.window.dropped_messages.load(Relaxed),
            tick_compute_us: self.window.compute.snapshot_us(),
            period_error_us: self.window.period_error.snapshot_us(),
        })
    }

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
            epoch_unix_ns: self.epoch_unix_ns.load(Relaxed),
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

    #[test]
    fn a_window_reports_nothing_until_the_loop_publishes_it() {
        let stats = LoopStats::default();
        assert!(stats.window_report().is_none());
        let generation = stats.open_window();
        assert_eq!(stats.window_requested(), generation);
        assert!(stats.window_report().is_none());
        let mut h = new_histogram();
        h.record(2_000).unwrap();
        stats.publish_window(generation, (10, 1, 0), &h, &h);
        let w = stats.window_report().unwrap();
        assert_eq!((w.generation, w.ticks, w.overruns), (generation, 10, 1));
        assert_relative_eq!(w.tick_compute_us.max, 2.0, max_relative = 0.01);
    }
}
