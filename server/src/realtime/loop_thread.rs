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
use exoarm_control::sim::faults::{CLOCK_BACKWARDS_S, Fault, FaultSwitch};
use hdrhistogram::Histogram;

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
/// How long an injected [`Fault::LoopOverrun`] keeps each tick busy: past
/// `LATE_TICK_PERIODS` periods, so every tick is late.
const INJECTED_OVERRUN: Duration = Duration::from_millis(6);
/// Events one tick may emit before extra ones are dropped (and counted).
const MAX_EVENTS_PER_TICK: usize = 8;

/// Everything the loop thread owns.
pub struct LoopParts<H: Hardware> {
    pub runtime: DeviceRuntime<H>,
    pub commands: rtrb::Consumer<(u64, Command)>,
    pub out: rtrb::Producer<LoopMessage>,
    pub stats: Arc<LoopStats>,
    pub shutdown: Arc<AtomicBool>,
    /// Fault injection (simulated devices): the host faults (clock, overruns) act here.
    pub faults: Option<Arc<FaultSwitch>>,
    /// How long before each deadline the sleep stops trusting the OS and spins,
    /// ns. Spinning buys precision with CPU: on SCHED_FIFO the OS wakes the thread on time
    /// and a short spin suffices ([`SPIN_FIFO_NS`]); on the normal scheduler
    /// [`SPIN_NORMAL_NS`].
    pub spin_ns: u32,
    /// Where in each period this loop's deadlines fall ([`phase_for`]): loops of several
    /// devices spread over the period instead of all waking at once on a small server.
    pub phase: Duration,
}

/// The deadline phase of the `index`-th device's loop: `index · φ⁻¹` of a period, modulo
/// one period (φ the golden ratio), which keeps any number of loops well apart — the first
/// 16 all at least 1/30 of a period (34 µs) from their nearest neighbour.
pub fn phase_for(index: usize) -> Duration {
    const INVERSE_GOLDEN_RATIO: f64 = 0.618_033_988_749_895;
    let fraction = (index as f64 * INVERSE_GOLDEN_RATIO).fract();
    PERIOD.mul_f64(fraction)
}

/// The instant all loops' deadline grids count from (the first loop's start), so that
/// their phases are relative to one another.
fn schedule_origin() -> Instant {
    static ORIGIN: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    *ORIGIN.get_or_init(Instant::now)
}

/// The first deadline at or after `now` on the grid `origin + phase + k·PERIOD`.
fn first_deadline(origin: Instant, phase: Duration, now: Instant) -> Instant {
    let start = origin + phase;
    if now <= start {
        return start;
    }
    let periods = now
        .duration_since(start)
        .as_nanos()
        .div_ceil(PERIOD.as_nanos());
    start + PERIOD * u32::try_from(periods).unwrap_or(u32::MAX)
}

/// Spin before a deadline on SCHED_FIFO, ns. A FIFO thread wakes 40–50 µs after its timer on
/// the Firecracker VMs this was measured on (timer interrupts pass through the hypervisor):
/// with 20 µs the median tick was 25 µs late, with 60 µs 0.5 µs (BENCHMARKS.md, 2026-12-20).
pub const SPIN_FIFO_NS: u32 = 60_000;
/// Spin before a deadline on the normal scheduler, ns (spin_sleep's own default is 125 µs;
/// 16 loops × 12.5 % of a core each would fill a 2-core server with spinning).
pub const SPIN_NORMAL_NS: u32 = 60_000;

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

/// The current measurement window ([`LoopStats::open_window`], `exoarm bench`): a second
/// pair of histograms, allocated at start and reset (zeroed, no allocation) when a new
/// window is asked for.
struct Window {
    generation: u64,
    compute: Histogram<u64>,
    period_error: Histogram<u64>,
    ticks: u64,
    overruns: u64,
    dropped_base: u64,
}

impl Window {
    fn new() -> Self {
        Self {
            generation: 0,
            compute: new_histogram(),
            period_error: new_histogram(),
            ticks: 0,
            overruns: 0,
            dropped_base: 0,
        }
    }

    /// Opens the window last asked for, if it is a new one; `true` if it did (zeroing the
    /// histograms takes a few tens of microseconds).
    fn poll(&mut self, stats: &LoopStats) -> bool {
        let requested = stats.window_requested();
        if requested == self.generation {
            return false;
        }
        self.compute.reset();
        self.period_error.reset();
        self.ticks = 0;
        self.overruns = 0;
        self.dropped_base = stats.dropped_messages.load(Relaxed);
        self.generation = requested;
        self.publish(stats);
        true
    }

    fn publish(&self, stats: &LoopStats) {
        if self.generation > 0 {
            let dropped = stats
                .dropped_messages
                .load(Relaxed)
                .saturating_sub(self.dropped_base);
            stats.publish_window(
                self.generation,
                (self.ticks, self.overruns, dropped),
                &self.compute,
                &self.period_error,
            );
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
        faults,
        spin_ns,
        phase,
    } = parts;
    stats
        .rate_hz
        .store((1.0 / PERIOD.as_secs_f64()).round() as u64, Relaxed);
    // Spin on the CPU's pause hint, not `sched_yield` (spin_sleep's default on Unix): a yield
    // hands the core to any runnable thread — the SCHED_IDLE simulation pool's included —
    // which then keeps it until the next scheduler tick, 2–4 ms late (`exoarm bench attacks`:
    // period error p99 2.4 ms under a simulation flood with yielding, BENCHMARKS.md).
    let sleeper = spin_sleep::SpinSleeper::new(spin_ns)
        .with_spin_strategy(spin_sleep::SpinStrategy::SpinLoopHint);
    let mut compute_hist = new_histogram();
    let mut period_hist = new_histogram();
    let mut tick_events = TickEvents::new();
    let mut window = Window::new();

    // Device time starts at the loop's first deadline (on its phase of the shared grid).
    let epoch = first_deadline(schedule_origin(), phase, Instant::now());
    sleeper.sleep(epoch.saturating_duration_since(Instant::now()));
    let epoch_unix_ns = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    stats.epoch_unix_ns.store(epoch_unix_ns, Relaxed);
    let mut deadline = epoch;
    let mut ticks: u64 = 0;
    let mut shutdown_started: Option<Instant> = None;
    // An injected backwards clock moves device time back once per activation.
    let mut clock_offset_s = 0.0;
    let mut clock_moved_back = false;

    loop {
        let start = Instant::now();
        let late_ns = start.saturating_duration_since(deadline).as_nanos() as u64;
        period_hist.saturating_record(late_ns);
        window.period_error.saturating_record(late_ns);

        while let Ok((request_id, command)) = commands.pop() {
            runtime.command(request_id, command, &mut |e| {
                send(&mut out, &stats, LoopMessage::Event(e))
            });
        }

        let host_fault = faults.as_ref().map_or(Fault::None, |f| f.get());
        if host_fault == Fault::ClockBackwards {
            if !clock_moved_back {
                clock_offset_s -= CLOCK_BACKWARDS_S;
                clock_moved_back = true;
            }
        } else {
            clock_moved_back = false;
        }
        let now_s = start.duration_since(epoch).as_secs_f64() + clock_offset_s;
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

        if host_fault == Fault::LoopOverrun {
            sleeper.sleep(INJECTED_OVERRUN);
        }
        let compute_ns = start.elapsed().as_nanos() as u64;
        compute_hist.saturating_record(compute_ns);
        window.compute.saturating_record(compute_ns);
        ticks += 1;
        window.ticks += 1;
        stats.ticks.store(ticks, Relaxed);
        if ticks.is_multiple_of(PUBLISH_EVERY_TICKS) {
            stats.publish(&compute_hist, &period_hist);
            window.publish(&stats);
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
                window.publish(&stats);
                return;
            }
        }

        deadline += PERIOD;
        let now = Instant::now();
        if now >= deadline {
            stats.overruns.fetch_add(1, Relaxed);
            window.overruns += 1;
            if now.duration_since(deadline) > PERIOD * MAX_CATCH_UP_PERIODS {
                deadline = now;
            }
            window.poll(&stats);
        } else if window.poll(&stats) {
            // A new window was opened: the reset took time, sleep only what is left.
            let now = Instant::now();
            if now < deadline {
                sleeper.sleep(deadline - now);
            }
        } else {
            sleeper.sleep(deadline - now);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn phases_stay_within_a_period_and_sixteen_loops_stay_apart() {
        let mut phases: Vec<u128> = (0..16).map(|i| phase_for(i).as_nanos()).collect();
        assert_eq!(phases[0], 0);
        assert!(phases.iter().all(|&p| p < PERIOD.as_nanos()));
        phases.sort_unstable();
        let mut gaps: Vec<u128> = phases.windows(2).map(|w| w[1] - w[0]).collect();
        gaps.push(PERIOD.as_nanos() + phases[0] - phases[15]);
        let smallest = *gaps.iter().min().unwrap();
        assert!(
            smallest >= PERIOD.as_nanos() / 30,
            "the closest two of 16 loops are {smallest} ns apart"
        );
    }

    #[test]
    fn the_first_deadline_is_the_next_point_of_the_grid() {
        let origin = Instant::now();
        let phase = Duration::from_micros(300);
        assert_eq!(first_deadline(origin, phase, origin), origin + phase);
        let now = origin + Duration::from_micros(2_450);
        assert_eq!(
            first_deadline(origin, phase, now),
            origin + Duration::from_micros(3_300)
        );
        let on_grid = origin + Duration::from_micros(1_300);
        assert_eq!(first_deadline(origin, phase, on_grid), on_grid);
    }
}
