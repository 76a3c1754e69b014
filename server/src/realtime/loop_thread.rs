//! The control-loop thread of one device.
//!
//! Deadline-based: each tick is scheduled at `epoch + n·period`; the thread sleeps
//! to the deadline with `spin_sleep` (OS sleep, then a short spin), measures how
//! late it woke (period error) and how long the tick took (compute), and counts an
//! overrun when a tick ends past the next deadline. The time handed to the
//! runtime is the measured time, so the simulation integrates the real period.
//!
//! Inside the loop: no allocation, no lock, no await. Commands arrive and
//! messages leave through `rtrb` ring buffers; when the outgoing ring is full the
//! message is dropped and counted, never waited for.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
use std::time::{Duration, Instant};

use exoarm_control::hardware::Hardware;
use exoarm_control::runtime::{Command, DeviceRuntime, DeviceState, Event, Sample};

use super::stats::{LoopStats, new_histogram};

/// What the loop hands to the async side, in the order it happened.
#[derive(Debug, Clone, Copy)]
// Samples travel inline: the ring's slots are allocated once at start-up, and
// boxing them would allocate on every tick.
#[allow(clippy::large_enum_variant)]
pub enum LoopMessage {
    Sample(Sample),
    Event(Event),
}

/// Control period: 1 kHz (000 §3.3: control above 1 kHz on EtherCAT).
pub const PERIOD: Duration = Duration::from_millis(1);
/// How many ticks between two publications of the timing percentiles.
const PUBLISH_EVERY_TICKS: u64 = 250;
/// After a stall longer than this many periods the schedule is re-based instead
/// of running a burst of catch-up ticks.
const MAX_CATCH_UP_PERIODS: u32 = 10;
/// How long a shutdown waits for a running exercise to ramp to rest.
const SHUTDOWN_RAMP: Duration = Duration::from_secs(3);
/// Events one tick may emit before extra ones are dropped (and counted).
const MAX_EVENTS_PER_TICK: usize = 8;

/// Everything the loop thread owns.
pub struct LoopParts<H: Hardware> {
    pub runtime: DeviceRuntime<H>,
    pub commands: rtrb::Consumer<(u64, Command)>,
    pub out: rtrb::Producer<LoopMessage>,
    pub stats: Arc<LoopStats>,
    pub shutdown: Arc<AtomicBool>,
}

impl<H: Hardware> std::fmt::Debug for LoopParts<H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LoopParts")
            .field("state", &self.runtime.state())
            .finish_non_exhaustive()
    }
}

/// Fixed-capacity event buffer so events reach the queue after their tick's sample.
struct TickEvents {
    events: [Option<Event>; MAX_EVENTS_PER_TICK],
    len: usize,
    overflow: u64,
}

impl TickEvents {
    fn new() -> Self {
        Self {
            events: [None; MAX_EVENTS_PER_TICK],
            len: 0,
            overflow: 0,
        }
    }

    fn push(&mut self, e: Event) {
        if self.len < MAX_EVENTS_PER_TICK {
            self.events[self.len] = Some(e);
            self.len += 1;
        } else {
            self.overflow += 1;
        }
    }
}

fn send(out: &mut rtrb::Producer<LoopMessage>, stats: &LoopStats, msg: LoopMessage) {
    if out.push(msg).is_err() {
        stats.dropped_messages.fetch_add(1, Relaxed);
    }
}

/// Runs until `shutdown` is set; then ramps any exercise to rest, leaves the
/// actuators disabled and returns.
pub fn run<H: Hardware>(parts: LoopParts<H>) {
    let LoopParts {
        mut runtime,
        mut commands,
        mut out,
        stats,
        shutdown,
    } = parts;
    stats
        .rate_hz
        .store((1.0 / PERIOD.as_secs_f64()).round() as u64, Relaxed);
    let sleeper = spin_sleep::SpinSleeper::default();
    let mut compute_hist = new_histogram();
    let mut period_hist = new_histogram();
    let mut tick_events = TickEvents::new();

    let epoch = Instant::now();
    let mut deadline = epoch;
    let mut ticks: u64 = 0;
    let mut shutdown_started: Option<Instant> = None;

    loop {
        let start = Instant::now();
        period_hist.saturating_record(start.saturating_duration_since(deadline).as_nanos() as u64);

        while let Ok((request_id, command)) = commands.pop() {
            runtime.command(request_id, command, &mut |e| {
                send(&mut out, &stats, LoopMessage::Event(e))
            });
        }

        let now_s = start.duration_since(epoch).as_secs_f64();
        let sample = runtime.tick(now_s, &mut |e| tick_events.push(e));
        send(&mut out, &stats, LoopMessage::Sample(sample));
        for slot in tick_events.events.iter_mut().take(tick_events.len) {
            if let Some(e) = slot.take() {
                send(&mut out, &stats, LoopMessage::Event(e));
            }
        }
        tick_events.len = 0;
        if tick_events.overflow > 0 {
            stats
                .dropped_messages
                .fetch_add(tick_events.overflow, Relaxed);
            tick_events.overflow = 0;
        }

        compute_hist.saturating_record(start.elapsed().as_nanos() as u64);
        ticks += 1;
        stats.ticks.store(ticks, Relaxed);
        if ticks.is_multiple_of(PUBLISH_EVERY_TICKS) {
            stats.publish(&compute_hist, &period_hist);
        }

        // The async side is gone (server stopped without a clean shutdown, e.g. a dropped
        // runtime): nobody can command or watch this device, so bring it to rest and stop.
        if shutdown.load(Relaxed) || out.is_abandoned() {
            let began = *shutdown_started.get_or_insert_with(|| {
                runtime.command(0, Command::Stop, &mut |_| {});
                start
            });
            let at_rest = matches!(
                runtime.state(),
                DeviceState::Idle | DeviceState::Estop | DeviceState::Fault
            );
            if at_rest || start.duration_since(began) > SHUTDOWN_RAMP {
                // Leave the device limp: the e-stop path writes zero torque on its tick.
                runtime.command(0, Command::Estop, &mut |_| {});
                let _ = runtime.tick(start.elapsed().as_secs_f64() + now_s, &mut |_| {});
                stats.publish(&compute_hist, &period_hist);
                return;
            }
        }

        deadline += PERIOD;
        let now = Instant::now();
        if now >= deadline {
            stats.overruns.fetch_add(1, Relaxed);
            if now.duration_since(deadline) > PERIOD * MAX_CATCH_UP_PERIODS {
                deadline = now;
            }
        } else {
            sleeper.sleep(deadline - now);
        }
    }
}
