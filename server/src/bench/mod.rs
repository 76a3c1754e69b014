//! `exoarm bench`: reproducible load scenarios against a real server, in process.
//!
//! Each scenario builds its own [`crate::Application`] (fresh temporary database unless
//! [`Options::database`]), serves it on `127.0.0.1:0` on a tokio runtime of its own (threads
//! `exoarm-srv`, so the server's CPU time can be told apart from the load generator's), logs
//! in over HTTP as a user it creates, opens sessions and starts exercises through the REST
//! API, watches telemetry over WebSockets and reads the loops' measurement windows
//! ([`crate::realtime::stats::LoopStats::open_window`]) and the telemetry writer's counters
//! ([`crate::telemetry::recorder::RecorderStats`]) in process.
//!
//! Scenarios ([`Scenario`]): `devices` (N devices at 1 kHz, WebSocket watchers, everything
//! recorded), `fanout` (M WebSocket clients on one device), `recording` (live recording of N
//! devices, then synthetic chunks replayed through the same writer at a higher rate), `api`
//! (concurrent REST reads), `simulate` (headless simulation speed-up), `attacks` (issue 21's
//! red-team scenarios: slow connections, a login flood, a simulation flood, a full disk).
//!
//! The load generator (HTTP and WebSocket clients) runs in the same process, on the caller's
//! runtime, and shares the machine's cores with the server: its cost is reported beside the
//! server's (`cpu`), never hidden in it.

mod api;
mod attacks;
pub use attacks::{closed_by_peer, open_slow_connections};
mod devices;
mod fanout;
mod harness;
mod measure;
mod recording;
mod simulate;
mod table;
mod ws_client;

use std::path::PathBuf;
use std::time::Instant;

use serde::Serialize;
use serde_json::{Value, json};

pub use table::render_table;

/// One load scenario.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    Devices,
    Fanout,
    Recording,
    Api,
    Simulate,
    Attacks,
}

impl Scenario {
    pub const ALL: [Scenario; 6] = [
        Scenario::Devices,
        Scenario::Fanout,
        Scenario::Recording,
        Scenario::Api,
        Scenario::Simulate,
        Scenario::Attacks,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Scenario::Devices => "devices",
            Scenario::Fanout => "fanout",
            Scenario::Recording => "recording",
            Scenario::Api => "api",
            Scenario::Simulate => "simulate",
            Scenario::Attacks => "attacks",
        }
    }

    /// A scenario's name (`fan-out` is accepted for `fanout`); `all` is handled by the caller.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "fan-out" => Some(Scenario::Fanout),
            _ => Self::ALL.into_iter().find(|x| x.as_str() == s),
        }
    }
}

/// What to run and how big. `None` fields take the scenario's default: the targets' sizes,
/// or with [`Options::quick`] a few seconds on a few devices (the CI smoke test).
#[derive(Debug, Clone, Default)]
pub struct Options {
    /// Scenarios in order; empty: all of them.
    pub scenarios: Vec<Scenario>,
    /// Simulated devices (`devices`, `recording`).
    pub devices: Option<usize>,
    /// WebSocket clients (`devices`, `fanout`) or concurrent HTTP clients (`api`).
    pub clients: Option<usize>,
    /// Measurement window of each scenario, s (`recording`: of the live part and of the
    /// replay each).
    pub seconds: Option<f64>,
    /// Seconds, not minutes: small sizes for a smoke test.
    pub quick: bool,
    /// Use this database file (kept) instead of a fresh temporary one per scenario.
    pub database: Option<PathBuf>,
    /// Offered rate of the `recording` scenario's synthetic replay, samples/s.
    pub replay_samples_per_s: Option<f64>,
    /// Loop-thread scheduling of the servers under test (as `exoarm serve --rt-priority
    /// --pin-cores`); off by default.
    pub realtime: crate::realtime::RealtimeSettings,
}

impl Options {
    fn seconds_or(&self, full: f64, quick: f64) -> f64 {
        self.seconds
            .unwrap_or(if self.quick { quick } else { full })
            .max(0.1)
    }

    fn devices_or(&self, full: usize, quick: usize) -> usize {
        self.devices
            .unwrap_or(if self.quick { quick } else { full })
            .clamp(1, crate::SimDevicesSpec::MAX_PER_MODEL)
    }

    fn clients_or(&self, full: usize, quick: usize) -> usize {
        self.clients
            .unwrap_or(if self.quick { quick } else { full })
    }

    /// Warm-up before a measurement window opens, s.
    fn warmup_s(&self) -> f64 {
        if self.quick { 0.5 } else { 5.0 }
    }
}

/// One table line: what, the measured value, and the target it is held against (if any).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    pub label: String,
    pub value: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub target: Option<String>,
    /// Whether the value meets the target (`None`: no target, or not judged).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub met: Option<bool>,
}

impl Row {
    fn new(label: impl Into<String>, value: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            value: value.into(),
            target: None,
            met: None,
        }
    }

    fn target(mut self, target: impl Into<String>, met: bool) -> Self {
        self.target = Some(target.into());
        self.met = Some(met);
        self
    }
}

/// One scenario's result: the settings it ran with, its metrics, notes on what was
/// measured and how, and its table lines.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioReport {
    pub scenario: &'static str,
    pub settings: Value,
    pub metrics: Value,
    pub notes: Vec<String>,
    pub rows: Vec<Row>,
    /// Wall time of the whole scenario (start-up, warm-up, measurement, shutdown), s.
    pub wall_s: f64,
}

/// Facts about the machine and the build the figures came from.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// `std::thread::available_parallelism`.
    pub cores: usize,
    /// `model name` from `/proc/cpuinfo`, if readable.
    pub cpu_model: Option<String>,
    /// `/proc/sys/kernel/osrelease`, if readable.
    pub kernel: Option<String>,
    /// `/proc/loadavg` (1, 5, 15 min) before the first scenario and after the last.
    pub loadavg_before: Option<[f64; 3]>,
    pub loadavg_after: Option<[f64; 3]>,
    /// `debug` or `release` (figures from a debug build say little).
    pub profile: &'static str,
    pub exoarm_version: &'static str,
    /// RFC 3339, UTC, when the run began.
    pub date: String,
}

impl Machine {
    fn now() -> Self {
        Self {
            cores: measure::cores(),
            cpu_model: std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
                s.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_owned())
            }),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .ok()
                .map(|s| s.trim().to_owned()),
            loadavg_before: measure::loadavg(),
            loadavg_after: None,
            profile: if cfg!(debug_assertions) {
                "debug"
            } else {
                "release"
            },
            exoarm_version: env!("CARGO_PKG_VERSION"),
            date: crate::time_fmt::now_rfc3339(),
        }
    }
}

/// Everything a run measured.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    pub machine: Machine,
    pub quick: bool,
    /// What the loops were asked for (`--rt-priority`, `--pin-cores`); whether SCHED_FIFO
    /// was granted is each scenario's `cpu.loop_threads_fifo`.
    pub loop_scheduling: Value,
    pub scenarios: Vec<ScenarioReport>,
    pub wall_s: f64,
}

impl Report {
    /// The JSON document: machine facts, then one object per scenario (settings, metrics,
    /// notes; the table lines under `rows`).
    pub fn to_json(&self) -> Value {
        serde_json::to_value(self).unwrap_or_else(|e| json!({"error": e.to_string()}))
    }

    /// The scenario named `name`, if it ran.
    pub fn scenario(&self, name: &str) -> Option<&ScenarioReport> {
        self.scenarios.iter().find(|s| s.scenario == name)
    }

    /// The human table.
    pub fn table(&self) -> String {
        render_table(self)
    }
}

/// Runs the scenarios of `options` one after another (each on its own server) and returns
/// what they measured. Progress goes to stderr.
pub async fn run(options: Options) -> anyhow::Result<Report> {
    let began = Instant::now();
    let mut machine = Machine::now();
    let scenarios = if options.scenarios.is_empty() {
        Scenario::ALL.to_vec()
    } else {
        options.scenarios.clone()
    };
    let mut reports = Vec::new();
    for scenario in scenarios {
        eprintln!("bench: {} …", scenario.as_str());
        let started = Instant::now();
        let mut report = match scenario {
            Scenario::Devices => devices::run(&options).await,
            Scenario::Fanout => fanout::run(&options).await,
            Scenario::Recording => recording::run(&options).await,
            Scenario::Api => api::run(&options).await,
            Scenario::Simulate => simulate::run(&options).await,
            Scenario::Attacks => attacks::run(&options).await,
        }
        .map_err(|e| e.context(format!("bench scenario `{}`", scenario.as_str())))?;
        report.wall_s = started.elapsed().as_secs_f64();
        eprintln!(
            "bench: {} done in {:.1} s",
            scenario.as_str(),
            report.wall_s
        );
        reports.push(report);
    }
    machine.loadavg_after = measure::loadavg();
    Ok(Report {
        machine,
        quick: options.quick,
        loop_scheduling: json!({
            "fifo_priority": options.realtime.fifo_priority.map(|p| p.get()),
            "pin_cores": options.realtime.pin_cores,
        }),
        scenarios: reports,
        wall_s: began.elapsed().as_secs_f64(),
    })
}
