//! Optional real-time scheduling of the loop threads: `SCHED_FIFO` at a configured priority
//! and pinning each loop to a core. Both need privileges a plain process usually lacks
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
}

/// Applies `settings` to the calling thread (the loop thread, before its first tick), for
/// the `index`-th device. Never fails: a refusal is logged and the thread goes on as it was.
pub fn apply(settings: RealtimeSettings, index: usize, device: &str) -> Applied {
    let mut applied = Applied {
        fifo: false,
        core: None,
    };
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
    fn defaults_change_nothing() {
        let a = apply(RealtimeSettings::default(), 0, "test");
        assert_eq!(
            a,
            Applied {
                fifo: false,
                core: None
            }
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
