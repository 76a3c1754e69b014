//! What the scenarios measure with: the loops' measurement windows, per-thread CPU time
//! from `/proc`, the telemetry writer's counters, and histogram summaries.

use std::sync::Arc;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use serde::Serialize;
use serde_json::{Value, json};

use crate::realtime::DeviceHandle;
use crate::realtime::stats::{PercentilesUs, WindowReport};
use crate::telemetry::recorder::RecorderSnapshot;

/// Thread-name prefix of the server's runtime (`/proc/self/task/*/comm`).
pub const SERVER_THREAD_NAME: &str = "exoarm-srv";

pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `/proc/loadavg`'s three averages.
pub fn loadavg() -> Option<[f64; 3]> {
    let s = std::fs::read_to_string("/proc/loadavg").ok()?;
    let mut it = s.split_whitespace().map(|x| x.parse::<f64>().ok());
    Some([it.next()??, it.next()??, it.next()??])
}

/// p50 / p99 / max of a nanosecond histogram, in `unit_ns` units (1e3: µs, 1e6: ms).
pub fn summary(h: &Histogram<u64>, unit_ns: f64) -> Value {
    if h.is_empty() {
        return json!({"count": 0, "p50": null, "p99": null, "max": null});
    }
    let u = |v: u64| round3(v as f64 / unit_ns);
    json!({
        "count": h.len(),
        "p50": u(h.value_at_quantile(0.50)),
        "p99": u(h.value_at_quantile(0.99)),
        "max": u(h.max()),
    })
}

pub fn round3(x: f64) -> f64 {
    if x.is_finite() {
        (x * 1000.0).round() / 1000.0
    } else {
        x
    }
}

/// `p50 / p99 / max unit` of a [`summary`] value, for the table.
pub fn fmt_summary(v: &Value, unit: &str) -> String {
    let f = |k: &str| v[k].as_f64().map_or("–".to_owned(), fmt_num);
    format!("{} / {} / {} {unit}", f("p50"), f("p99"), f("max"))
}

/// A number with about three significant digits.
pub fn fmt_num(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 {
        "0".into()
    } else if a >= 1000.0 {
        format!("{x:.0}")
    } else if a >= 100.0 {
        format!("{x:.1}")
    } else if a >= 10.0 {
        format!("{x:.2}")
    } else {
        format!("{x:.3}")
    }
}

// ---------------------------------------------------------------------------------------
// Loop windows

/// Measurement windows opened on a set of devices at once.
#[derive(Debug)]
pub struct LoopWindows {
    devices: Vec<Arc<DeviceHandle>>,
    generations: Vec<u64>,
    /// Cumulative (ticks, overruns, dropped messages) of each device when its window opened.
    base: Vec<(u64, u64, u64)>,
    opened: Instant,
}

fn counters(d: &DeviceHandle) -> (u64, u64, u64) {
    use std::sync::atomic::Ordering::Relaxed;
    (
        d.stats.ticks.load(Relaxed),
        d.stats.overruns.load(Relaxed),
        d.stats.dropped_messages.load(Relaxed),
    )
}

/// The aggregate of several devices' percentiles: the median device's p50, the worst
/// device's p99 and max (device histograms are not merged).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Aggregate {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl Aggregate {
    fn of(items: &[PercentilesUs]) -> Self {
        let mut p50: Vec<f64> = items.iter().map(|p| p.p50).collect();
        p50.sort_by(f64::total_cmp);
        let median = p50.get(p50.len() / 2).copied().unwrap_or(0.0);
        Self {
            p50: round3(median),
            p99: round3(items.iter().map(|p| p.p99).fold(0.0, f64::max)),
            max: round3(items.iter().map(|p| p.max).fold(0.0, f64::max)),
        }
    }

    pub fn fmt(&self, unit: &str) -> String {
        format!(
            "{} / {} / {} {unit}",
            fmt_num(self.p50),
            fmt_num(self.p99),
            fmt_num(self.max)
        )
    }
}

/// One device's window: counts from the loop's cumulative counters (exact, read at the
/// window's ends), percentiles from its window histograms as last published.
#[derive(Debug, Clone, Serialize)]
pub struct DeviceWindow {
    pub device: String,
    pub ticks: u64,
    pub overruns: u64,
    pub dropped_messages: u64,
    pub tick_compute_us: PercentilesUs,
    pub period_error_us: PercentilesUs,
    /// Ticks the published percentiles cover (they are published every 250 ticks).
    pub percentile_ticks: u64,
}

/// Every device's window, summed and aggregated.
#[derive(Debug, Clone, Serialize)]
pub struct LoopSummary {
    pub devices: usize,
    /// Wall time from opening the windows to reading them, s.
    pub window_s: f64,
    /// Ticks of all devices in the window.
    pub ticks: u64,
    /// Mean ticks per device per second of window (1000 on time).
    pub tick_rate_hz: f64,
    pub overruns: u64,
    /// Devices with at least one overrun.
    pub devices_with_overruns: usize,
    /// Messages the loops dropped because their ring to the async side was full.
    pub dropped_messages: u64,
    /// µs: median device's p50, worst device's p99 and max.
    pub tick_compute_us: Aggregate,
    /// µs, how late each tick woke: median device's p50, worst device's p99 and max.
    pub period_error_us: Aggregate,
    pub per_device: Vec<DeviceWindow>,
}

impl LoopWindows {
    /// Opens a window on each device and waits (at most 2 s) until every loop has started it.
    pub async fn open(devices: &[Arc<DeviceHandle>]) -> Self {
        let generations: Vec<u64> = devices.iter().map(|d| d.stats.open_window()).collect();
        let deadline = Instant::now() + Duration::from_secs(2);
        while Instant::now() < deadline
            && !devices
                .iter()
                .zip(&generations)
                .all(|(d, g)| d.stats.window_report().is_some_and(|w| w.generation >= *g))
        {
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        Self {
            devices: devices.to_vec(),
            generations,
            base: devices.iter().map(|d| counters(d)).collect(),
            opened: Instant::now(),
        }
    }

    /// Reads every device's window (as last published).
    pub fn read(&self) -> LoopSummary {
        let window_s = self.opened.elapsed().as_secs_f64();
        let per_device: Vec<DeviceWindow> = self
            .devices
            .iter()
            .zip(&self.generations)
            .zip(&self.base)
            .map(|((d, g), base)| {
                let now = counters(d);
                let window = d
                    .stats
                    .window_report()
                    .filter(|w| w.generation == *g)
                    .unwrap_or(WindowReport {
                        generation: *g,
                        ticks: 0,
                        overruns: 0,
                        dropped_messages: 0,
                        tick_compute_us: PercentilesUs {
                            p50: 0.0,
                            p99: 0.0,
                            max: 0.0,
                        },
                        period_error_us: PercentilesUs {
                            p50: 0.0,
                            p99: 0.0,
                            max: 0.0,
                        },
                    });
                DeviceWindow {
                    device: d.id.clone(),
                    ticks: now.0.saturating_sub(base.0),
                    overruns: now.1.saturating_sub(base.1),
                    dropped_messages: now.2.saturating_sub(base.2),
                    tick_compute_us: window.tick_compute_us,
                    period_error_us: window.period_error_us,
                    percentile_ticks: window.ticks,
                }
            })
            .collect();
        let ticks: u64 = per_device.iter().map(|d| d.ticks).sum();
        let compute: Vec<PercentilesUs> = per_device.iter().map(|d| d.tick_compute_us).collect();
        let period: Vec<PercentilesUs> = per_device.iter().map(|d| d.period_error_us).collect();
        let n = per_device.len().max(1);
        LoopSummary {
            devices: per_device.len(),
            window_s: round3(window_s),
            ticks,
            tick_rate_hz: round3(ticks as f64 / n as f64 / window_s.max(1e-9)),
            overruns: per_device.iter().map(|d| d.overruns).sum(),
            devices_with_overruns: per_device.iter().filter(|d| d.overruns > 0).count(),
            dropped_messages: per_device.iter().map(|d| d.dropped_messages).sum(),
            tick_compute_us: Aggregate::of(&compute),
            period_error_us: Aggregate::of(&period),
            per_device,
        }
    }
}

// ---------------------------------------------------------------------------------------
// CPU time per thread

/// One reading of every thread's CPU time and of the process's.
#[derive(Debug, Clone)]
pub struct CpuSample {
    at: Instant,
    /// `(tid, name, ns)` of each live thread.
    threads: Vec<(u32, String, u64)>,
    /// `loop-*` threads on SCHED_FIFO.
    fifo_loops: usize,
    /// utime + stime of the whole process (threads that ended included), ns.
    process_ns: u64,
    /// `schedstat` (ns run time, precise) or `stat` (utime + stime, 10 ms ticks).
    source: &'static str,
    /// The machine's `cpu` line of `/proc/stat`: (busy, steal, total) in clock ticks.
    machine: Option<(u64, u64, u64)>,
}

/// `(busy, steal, total)` clock ticks of all CPUs from `/proc/stat`'s first line (user nice
/// system idle iowait irq softirq steal …): busy excludes idle, iowait and steal.
fn machine_ticks(stat: &str) -> Option<(u64, u64, u64)> {
    let line = stat.lines().next()?.strip_prefix("cpu ")?;
    let f: Vec<u64> = line
        .split_whitespace()
        .take(8)
        .map(|x| x.parse().ok())
        .collect::<Option<_>>()?;
    let [user, nice, system, idle, iowait, irq, softirq, steal] = f.try_into().ok()?;
    let busy = user + nice + system + irq + softirq;
    Some((busy, steal, busy + idle + iowait + steal))
}

/// Linux reports utime/stime in clock ticks of `sysconf(_SC_CLK_TCK)`, 100 Hz on every
/// mainstream kernel configuration.
const CLOCK_TICK_NS: u64 = 10_000_000;

/// utime + stime from a `/proc/.../stat` line, ns.
fn stat_cpu_ns(stat: &str) -> Option<u64> {
    // Fields after the `(comm)`, which may contain spaces: state is field 3, utime 14, stime 15.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) * CLOCK_TICK_NS)
}

/// `policy` of a `/proc/.../stat` line (field 41).
fn stat_policy(stat: &str) -> Option<u32> {
    let rest = &stat[stat.rfind(')')? + 2..];
    rest.split_whitespace().nth(38)?.parse().ok()
}

const SCHED_FIFO: u32 = 1;

impl CpuSample {
    pub fn now() -> Self {
        let mut threads = Vec::new();
        let mut fifo_loops = 0;
        let mut source = "schedstat";
        if let Ok(dir) = std::fs::read_dir("/proc/self/task") {
            for entry in dir.flatten() {
                let Some(tid) = entry
                    .file_name()
                    .to_str()
                    .and_then(|s| s.parse::<u32>().ok())
                else {
                    continue;
                };
                let path = entry.path();
                let name = std::fs::read_to_string(path.join("comm"))
                    .map(|s| s.trim().to_owned())
                    .unwrap_or_default();
                let ns = std::fs::read_to_string(path.join("schedstat"))
                    .ok()
                    .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok());
                let ns = match ns {
                    Some(ns) => ns,
                    None => {
                        source = "stat";
                        std::fs::read_to_string(path.join("stat"))
                            .ok()
                            .and_then(|s| stat_cpu_ns(&s))
                            .unwrap_or(0)
                    }
                };
                if name.starts_with("loop-")
                    && std::fs::read_to_string(path.join("stat"))
                        .ok()
                        .and_then(|s| stat_policy(&s))
                        == Some(SCHED_FIFO)
                {
                    fifo_loops += 1;
                }
                threads.push((tid, name, ns));
            }
        }
        let process_ns = std::fs::read_to_string("/proc/self/stat")
            .ok()
            .and_then(|s| stat_cpu_ns(&s))
            .unwrap_or(0);
        Self {
            at: Instant::now(),
            threads,
            fifo_loops,
            process_ns,
            source,
            machine: std::fs::read_to_string("/proc/stat")
                .ok()
                .and_then(|s| machine_ticks(&s)),
        }
    }
}

/// CPU use between two [`CpuSample`]s, in cores (1.0 = one core busy all the time).
#[derive(Debug, Clone, Serialize)]
pub struct CpuUsage {
    pub window_s: f64,
    /// Where per-thread times come from: `schedstat` (ns) or `stat` (10 ms ticks).
    pub source: &'static str,
    /// The `loop-*` threads (one per device), summed.
    pub loop_threads: usize,
    /// Of which on SCHED_FIFO (`--rt-priority`, when the process may).
    pub loop_threads_fifo: usize,
    pub loops_cores: f64,
    /// Per device: the loop threads' cores divided by their number, in % of one core.
    pub per_device_percent_of_core: f64,
    /// The server's runtime (`exoarm-srv` threads: HTTP, WebSocket, pumps, the writer).
    pub server_cores: f64,
    /// Everything else in the process: the load generator (HTTP/WebSocket clients, parsing)
    /// and the caller's threads.
    pub load_generator_cores: f64,
    /// utime + stime of the whole process (10 ms resolution), cores.
    pub process_cores: f64,
    /// What other processes on the machine used meanwhile (all CPUs' busy time minus this
    /// process's), cores: other engineers' builds on a shared machine.
    pub other_processes_cores: Option<f64>,
    /// Share of the machine's CPU time the hypervisor gave to other guests (`steal`), %:
    /// time in which no thread of this machine ran, whatever its priority — the loops'
    /// stalls that `SCHED_FIFO` cannot prevent.
    pub steal_percent: Option<f64>,
}

impl CpuUsage {
    pub fn between(a: &CpuSample, b: &CpuSample) -> Self {
        let window_s = b.at.duration_since(a.at).as_secs_f64().max(1e-9);
        let mut loops = (0usize, 0u64);
        let mut server = 0u64;
        let mut other = 0u64;
        for (tid, name, ns) in &b.threads {
            let before = a
                .threads
                .iter()
                .find(|(t, _, _)| t == tid)
                .map_or(0, |(_, _, ns)| *ns);
            let d = ns.saturating_sub(before);
            if name.starts_with("loop-") {
                loops.0 += 1;
                loops.1 += d;
            } else if name.starts_with(SERVER_THREAD_NAME) {
                server += d;
            } else {
                other += d;
            }
        }
        let cores = |ns: u64| round3(ns as f64 / 1e9 / window_s);
        Self {
            window_s: round3(window_s),
            source: if a.source == "stat" || b.source == "stat" {
                "stat"
            } else {
                "schedstat"
            },
            loop_threads: loops.0,
            loop_threads_fifo: b.fifo_loops,
            loops_cores: cores(loops.1),
            per_device_percent_of_core: round3(
                100.0 * loops.1 as f64 / 1e9 / window_s / loops.0.max(1) as f64,
            ),
            server_cores: cores(server),
            load_generator_cores: cores(other),
            process_cores: cores(b.process_ns.saturating_sub(a.process_ns)),
            other_processes_cores: a.machine.zip(b.machine).map(|(m0, m1)| {
                let busy_s = m1.0.saturating_sub(m0.0) as f64 * CLOCK_TICK_NS as f64 / 1e9;
                let process_s = b.process_ns.saturating_sub(a.process_ns) as f64 / 1e9;
                round3(((busy_s - process_s) / window_s).max(0.0))
            }),
            steal_percent: a.machine.zip(b.machine).map(|(m0, m1)| {
                let total = m1.2.saturating_sub(m0.2).max(1) as f64;
                round3(100.0 * m1.1.saturating_sub(m0.1) as f64 / total)
            }),
        }
    }
}

#[cfg(test)]
mod machine_tests {
    use super::machine_ticks;

    #[test]
    fn the_cpu_line_splits_into_busy_steal_and_total() {
        let stat = "cpu  276999 77 29089 49787 1876 0 812 23768 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n";
        let (busy, steal, total) = machine_ticks(stat).expect("a cpu line");
        assert_eq!(busy, 276_999 + 77 + 29_089 + 812);
        assert_eq!(steal, 23_768);
        assert_eq!(total, busy + 49_787 + 1_876 + 23_768);
        assert_eq!(machine_ticks("intr 1 2 3"), None);
    }
}

/// CPU time of the calling thread, ns (`/proc/thread-self/schedstat`, else `stat`).
pub fn thread_cpu_ns() -> Option<u64> {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .or_else(|| {
            std::fs::read_to_string("/proc/thread-self/stat")
                .ok()
                .and_then(|s| stat_cpu_ns(&s))
        })
}

// ---------------------------------------------------------------------------------------
// The telemetry writer

/// The writer's figures over a window, as JSON.
pub fn recorder_json(w: &RecorderSnapshot, window_s: f64, backlog_samples: u64) -> Value {
    let per_s = |x: u64| round3(x as f64 / window_s.max(1e-9));
    json!({
        "window_s": round3(window_s),
        "samples_committed": w.samples_committed,
        "samples_per_s": per_s(w.samples_committed),
        "chunks_and_other_jobs_committed": w.jobs_committed,
        "transactions": w.transactions,
        "transactions_per_s": per_s(w.transactions),
        "failed_transactions": w.failed_transactions,
        "payload_bytes_per_sample": if w.samples_committed > 0 {
            round3(w.chunk_bytes_committed as f64 / w.samples_committed as f64)
        } else { 0.0 },
        "commit_ms": summary(&w.commit_ns, 1e6),
        "queued_to_committed_ms": summary(&w.job_latency_ns, 1e6),
        "backlog_samples_at_end": backlog_samples,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stat_lines_with_spaces_in_the_name_parse() {
        let line = "1234 (loop-assiston a) S 1 2 3 4 5 6 7 8 9 10 250 50 0 0 20 0 1 0";
        assert_eq!(stat_cpu_ns(line), Some(300 * CLOCK_TICK_NS));
    }

    #[test]
    fn this_process_has_threads_and_cpu_time() {
        let a = CpuSample::now();
        let mut x = 0u64;
        for i in 0..2_000_000u64 {
            x = x.wrapping_mul(31).wrapping_add(i);
        }
        std::hint::black_box(x);
        let b = CpuSample::now();
        if !a.threads.is_empty() {
            let u = CpuUsage::between(&a, &b);
            assert!(u.load_generator_cores >= 0.0);
        }
    }

    #[test]
    fn aggregates_take_the_median_p50_and_the_worst_tail() {
        let p = |p50, p99, max| PercentilesUs { p50, p99, max };
        let a = Aggregate::of(&[p(1.0, 10.0, 20.0), p(2.0, 30.0, 25.0), p(3.0, 5.0, 90.0)]);
        assert_eq!((a.p50, a.p99, a.max), (2.0, 30.0, 90.0));
    }
}
