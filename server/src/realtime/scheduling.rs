//! Real-time scheduling of the loop threads: always the smallest timer slack (Linux
//! `PR_SET_TIMERSLACK`, 1 ns: the kernel's default lets a sleep end up to 50 µs late, to
//! batch wake-ups, and needs no privilege to change for the calling thread); optionally
//! `SCHED_FIFO` at a configured priority and pinning each loop to a core. Both need privileges a plain process usually lacks
//! (`CAP_SYS_NICE` or an `rtprio` limit for FIFO); when refused, the loop runs at normal
//! priority and says so once in the log — the deadline-based sleep keeps it on time on an
//! idle machine either way (see `BENCHMARKS.md`).

use std::num::NonZeroU8;

/// How the loop threads are scheduled (`exoarm serve --rt-priority N --pin-cores`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RealtimeSettings {
    /// `SCHED_FIFO` priority 1..=99; `None`: the normal scheduler.
    pub fifo_priority: Option<NonZeroU8>,
    /// Pin loop `n` to core `n mod cores`.
    pub pin_cores: bool,
}

/// What [`apply`] achieved on this thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Applied {
    pub fifo: bool,
    pub core: Option<usize>,
    /// The thread's timer slack is 1 ns (Linux; `false` elsewhere or when refused).
    pub exact_timers: bool,
}

/// Applies `settings` to the calling thread (the loop thread, before its first tick), for
/// the `index`-th device. Never fails: a refusal is logged and the thread goes on as it was.
pub fn apply(settings: RealtimeSettings, index: usize, device: &str) -> Applied {
    let mut applied = Applied {
        fifo: false,
        core: None,
        exact_timers: false,
    };
    match set_exact_timers() {
        Ok(()) => applied.exact_timers = true,
        Err(e) => tracing::warn!(
            device,
            error = %e,
            "timer slack not reduced: each sleep may end up to 50 µs late (the final spin absorbs it)"
        ),
    }
    if let Some(priority) = settings.fifo_priority {
        match set_fifo(priority.get()) {
            Ok(()) => {
                applied.fifo = true;
                tracing::info!(
                    device,
                    priority = priority.get(),
                    "loop thread on SCHED_FIFO"
                );
            }
            Err(e) => tracing::warn!(
                device,
                priority = priority.get(),
                error = %e,
                "SCHED_FIFO refused (needs CAP_SYS_NICE or an rtprio limit): the loop runs at normal priority"
            ),
        }
    }
    if settings.pin_cores {
        match core_affinity::get_core_ids().filter(|c| !c.is_empty()) {
            Some(cores) => {
                let core = cores[index % cores.len()];
                if core_affinity::set_for_current(core) {
                    applied.core = Some(core.id);
                    tracing::info!(device, core = core.id, "loop thread pinned");
                } else {
                    tracing::warn!(
                        device,
                        core = core.id,
                        "pinning refused: the loop may run on any core"
                    );
                }
            }
            None => tracing::warn!(device, "no core list available: the loop is not pinned"),
        }
    }
    applied
}

#[cfg(target_os = "linux")]
fn set_exact_timers() -> Result<(), String> {
    rustix::thread::set_current_timer_slack(std::num::NonZeroU64::new(1)).map_err(|e| e.to_string())
}

#[cfg(not(target_os = "linux"))]
fn set_exact_timers() -> Result<(), String> {
    Err("timer slack is a Linux setting".into())
}

#[cfg(unix)]
fn set_fifo(priority: u8) -> Result<(), String> {
    use thread_priority::unix::{
        RealtimeThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    use thread_priority::{ThreadPriority, ThreadPriorityValue};
    let value = ThreadPriorityValue::try_from(priority.min(99)).map_err(|e| e.to_string())?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| format!("{e:?}"))
}

#[cfg(not(unix))]
fn set_fifo(_priority: u8) -> Result<(), String> {
    Err("SCHED_FIFO exists on Unix only".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_ask_for_no_privilege_and_reduce_the_timer_slack() {
        // A thread of its own: the changed slack must not leak into the test runner.
        let applied = std::thread::spawn(|| {
            let applied = apply(RealtimeSettings::default(), 0, "test");
            #[cfg(target_os = "linux")]
            assert_eq!(
                rustix::thread::current_timer_slack().expect("PR_GET_TIMERSLACK"),
                1,
                "the thread's timer slack, ns"
            );
            applied
        })
        .join()
        .expect("no panic");
        assert!(!applied.fifo);
        assert_eq!(applied.core, None);
        assert_eq!(
            applied.exact_timers,
            cfg!(target_os = "linux"),
            "PR_SET_TIMERSLACK needs no privilege"
        );
    }

    #[test]
    fn a_refused_or_granted_request_never_fails_and_pinning_picks_a_core_round_robin() {
        // Run on a thread of its own: a granted SCHED_FIFO must not leak into the test runner.
        let settings = RealtimeSettings {
            fifo_priority: NonZeroU8::new(10),
            pin_cores: true,
        };
        let applied = std::thread::spawn(move || apply(settings, 3, "test"))
            .join()
            .expect("no panic");
        if let (Some(core), Some(cores)) = (applied.core, core_affinity::get_core_ids()) {
            assert_eq!(core, cores[3 % cores.len()].id);
        }
    }
}
