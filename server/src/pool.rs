//! Bounded pools of dedicated threads for work a client can ask for at will: password checks
//! (argon2id takes 19 MiB and tens of milliseconds, and the login route is reachable without
//! an account) and headless simulations (seconds of CPU each). A pool has a fixed number of
//! threads and a bounded queue; beyond it a request is refused at once (503, try again)
//! rather than queued without end. The simulation pool's threads run under `SCHED_IDLE`: the
//! control loops never wait for them.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};

use tokio::sync::oneshot;

/// Threads that check passwords (issue 21: "a semaphore of 2").
pub const PASSWORD_THREADS: usize = 2;
/// Checks waiting for a thread at most (a second or two of work on two threads).
pub const PASSWORD_QUEUE: usize = 32;
/// Threads that run headless simulations (one: the machine's other core is the loops').
pub const SIMULATION_THREADS: usize = 1;
/// Simulations waiting at most (a 300 s simulation takes about a second and a half).
pub const SIMULATION_QUEUE: usize = 4;

type Job = Box<dyn FnOnce() + Send>;

/// A pool; cloning shares it.
#[derive(Debug, Clone)]
pub struct BoundedPool {
    jobs: SyncSender<Job>,
}

/// Every thread is busy and the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("the server is busy with requests of this kind; try again in a moment")]
pub struct Busy;

/// How a pool's threads are scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Priority {
    /// As any other thread.
    Normal,
    /// `SCHED_IDLE`: only when a core has nothing else to run.
    Idle,
}

impl BoundedPool {
    /// The password checks' pool.
    pub fn passwords() -> Self {
        Self::new(
            "password",
            PASSWORD_THREADS,
            PASSWORD_QUEUE,
            Priority::Normal,
        )
    }

    /// The headless simulations' pool.
    pub fn simulations() -> Self {
        Self::new(
            "simulation",
            SIMULATION_THREADS,
            SIMULATION_QUEUE,
            Priority::Idle,
        )
    }

    /// `threads` workers called `name-N` and a queue of `queue` jobs.
    pub fn new(name: &str, threads: usize, queue: usize, priority: Priority) -> Self {
        let (jobs, rx) = sync_channel::<Job>(queue);
        let rx = Arc::new(Mutex::new(rx));
        for i in 0..threads.max(1) {
            let rx: Arc<Mutex<Receiver<Job>>> = rx.clone();
            std::thread::Builder::new()
                .name(format!("{name}-{i}"))
                .spawn(move || {
                    if priority == Priority::Idle {
                        lower_this_thread();
                    }
                    loop {
                        // The lock is held only while taking a job, not while running it.
                        let job = rx.lock().unwrap_or_else(|p| p.into_inner()).recv();
                        match job {
                            Ok(job) => job(),
                            Err(_) => return, // the pool was dropped
                        }
                    }
                })
                .expect("spawning a pool thread");
        }
        Self { jobs }
    }

    /// Runs `work` on the pool and waits for its result; `Err(Busy)` at once when full.
    pub async fn run<T: Send + 'static>(
        &self,
        work: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, Busy> {
        let (tx, rx) = oneshot::channel();
        let job: Job = Box::new(move || {
            let _ = tx.send(work());
        });
        match self.jobs.try_send(job) {
            Ok(()) => rx.await.map_err(|_| Busy),
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => Err(Busy),
        }
    }
}

/// Paces a long computation on a pool thread: after [`IdlePacer::WORK`] of work it sleeps
/// [`IdlePacer::REST`], so a core is never held busy for long even by a `SCHED_IDLE`
/// thread. Why: on the 2-vCPU VM a saturated vCPU still delayed the device loops' wake-ups
/// by milliseconds (`exoarm bench attacks`), scheduling class notwithstanding; a few idle
/// gaps cost the simulation a sixth of its speed.
#[derive(Debug)]
pub struct IdlePacer {
    slice_start: std::time::Instant,
    steps: u32,
}

impl Default for IdlePacer {
    fn default() -> Self {
        Self {
            slice_start: std::time::Instant::now(),
            steps: 0,
        }
    }
}

impl IdlePacer {
    /// Work between rests.
    pub const WORK: std::time::Duration = std::time::Duration::from_millis(5);
    /// Each rest.
    pub const REST: std::time::Duration = std::time::Duration::from_millis(1);
    /// Steps between looks at the clock (a simulated tick takes a few µs).
    const CHECK_EVERY: u32 = 128;

    /// One step of the computation (e.g. a simulated tick).
    pub fn step(&mut self) {
        self.steps += 1;
        if !self.steps.is_multiple_of(Self::CHECK_EVERY) {
            return;
        }
        if self.slice_start.elapsed() >= Self::WORK {
            std::thread::sleep(Self::REST);
            self.slice_start = std::time::Instant::now();
        }
    }
}

/// `SCHED_IDLE` for the calling thread (lowering needs no privilege; a failure is logged).
fn lower_this_thread() {
    use thread_priority::unix::{
        NormalThreadSchedulePolicy, ThreadSchedulePolicy, set_thread_priority_and_policy,
        thread_native_id,
    };
    if let Err(e) = set_thread_priority_and_policy(
        thread_native_id(),
        thread_priority::ThreadPriority::Min,
        ThreadSchedulePolicy::Normal(NormalThreadSchedulePolicy::Idle),
    ) {
        tracing::warn!(error = ?e, "could not lower a pool thread to SCHED_IDLE");
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[tokio::test]
    async fn at_most_the_pool_runs_at_once_and_a_full_queue_is_refused() {
        let pool = BoundedPool::new("test", 2, 3, Priority::Idle);
        let running = Arc::new(AtomicUsize::new(0));
        let most = Arc::new(AtomicUsize::new(0));
        let mut tasks = Vec::new();
        for _ in 0..10 {
            let (pool, running, most) = (pool.clone(), running.clone(), most.clone());
            tasks.push(tokio::spawn(async move {
                pool.run(move || {
                    let now = running.fetch_add(1, Ordering::SeqCst) + 1;
                    most.fetch_max(now, Ordering::SeqCst);
                    std::thread::sleep(Duration::from_millis(50));
                    running.fetch_sub(1, Ordering::SeqCst);
                })
                .await
            }));
        }
        let mut done = 0;
        let mut busy = 0;
        for t in tasks {
            match t.await.unwrap() {
                Ok(()) => done += 1,
                Err(Busy) => busy += 1,
            }
        }
        assert!(
            most.load(Ordering::SeqCst) <= 2,
            "{}",
            most.load(Ordering::SeqCst)
        );
        // Two running and three queued at most when the ten arrive together.
        assert!(done >= 2 && busy >= 1, "done {done}, busy {busy}");
        assert_eq!(done + busy, 10);
    }
}
