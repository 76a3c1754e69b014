//! Password checks on a bounded pool of their own: argon2id takes 19 MiB and tens of
//! milliseconds per check, and the login route is reachable without an account, so the work
//! an anonymous flood can cause is bounded here — [`THREADS`] dedicated threads (their
//! allocator arenas are the only ones the hashes ever use, so the memory is bounded and
//! reused, not a new arena per blocking thread) and a queue of [`QUEUE`] checks; beyond
//! it a login is refused at once (503, try again) rather than queued without end.

use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};

use tokio::sync::oneshot;

/// Threads that check passwords (issue 21: "a semaphore of 2").
pub const THREADS: usize = 2;
/// Checks waiting for a thread at most (a second or two of work on two threads).
pub const QUEUE: usize = 32;

type Job = Box<dyn FnOnce() + Send>;

/// The pool; cloning shares it.
#[derive(Debug, Clone)]
pub struct HashingPool {
    jobs: SyncSender<Job>,
}

/// Every thread is busy and the queue is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("too many logins at once; try again in a moment")]
pub struct Busy;

impl Default for HashingPool {
    fn default() -> Self {
        Self::new(THREADS, QUEUE)
    }
}

impl HashingPool {
    /// `threads` workers and a queue of `queue` jobs.
    pub fn new(threads: usize, queue: usize) -> Self {
        let (jobs, rx) = sync_channel::<Job>(queue);
        let rx = Arc::new(Mutex::new(rx));
        for i in 0..threads.max(1) {
            let rx: Arc<Mutex<Receiver<Job>>> = rx.clone();
            std::thread::Builder::new()
                .name(format!("password-{i}"))
                .spawn(move || {
                    loop {
                        // The lock is held only while taking a job, not while running it.
                        let job = rx.lock().unwrap_or_else(|p| p.into_inner()).recv();
                        match job {
                            Ok(job) => job(),
                            Err(_) => return, // the pool was dropped
                        }
                    }
                })
                .expect("spawning a password thread");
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

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::time::Duration;

    #[tokio::test]
    async fn at_most_the_pool_runs_at_once_and_a_full_queue_is_refused() {
        let pool = HashingPool::new(2, 3);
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
