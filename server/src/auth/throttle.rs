//! Login throttling (OWASP ASVS 2.2.1): after a bounded number of failed logins within a
//! sliding window, further attempts are refused with 429 before any password is checked —
//! per account name (against guessing one user's password) and per client address (against
//! spraying many accounts from one machine).
//!
//! The counters live in memory: a restart forgets them, which only ever lets an attacker
//! try again after a restart they cannot cause. Behind a reverse proxy every client has the
//! proxy's address, so the per-address limit then throttles the whole clinic together.

use std::collections::{HashMap, VecDeque};
use std::hash::Hash;
use std::net::IpAddr;
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// The window over which failures are counted.
pub const WINDOW: Duration = Duration::from_secs(15 * 60);
/// Failed logins of one account name within [`WINDOW`] after which it is refused.
pub const MAX_FAILURES_PER_ACCOUNT: usize = 5;
/// Failed logins from one client address within [`WINDOW`] after which it is refused.
pub const MAX_FAILURES_PER_CLIENT: usize = 20;
/// Keys kept per table at most; beyond it the stalest keys are forgotten first, so a flood
/// of invented names cannot exhaust memory.
const MAX_KEYS: usize = 10_000;

/// Failure times per key, oldest first.
#[derive(Debug)]
struct Failures<K> {
    by_key: HashMap<K, VecDeque<Instant>>,
    max: usize,
}

impl<K: Hash + Eq + Clone> Failures<K> {
    fn new(max: usize) -> Self {
        Self {
            by_key: HashMap::new(),
            max,
        }
    }

    fn prune(&mut self, key: &K, now: Instant) {
        if let Some(times) = self.by_key.get_mut(key) {
            while times
                .front()
                .is_some_and(|t| now.duration_since(*t) >= WINDOW)
            {
                times.pop_front();
            }
            if times.is_empty() {
                self.by_key.remove(key);
            }
        }
    }

    /// How long until `key` may try again, if it is locked out now.
    fn locked_for(&mut self, key: &K, now: Instant) -> Option<Duration> {
        self.prune(key, now);
        let times = self.by_key.get(key)?;
        if times.len() < self.max {
            return None;
        }
        // Unlocked once enough of the failures have left the window.
        let unlock_at = times[times.len() - self.max] + WINDOW;
        Some(unlock_at.saturating_duration_since(now))
    }

    fn record(&mut self, key: K, now: Instant) {
        if self.by_key.len() >= MAX_KEYS && !self.by_key.contains_key(&key) {
            self.by_key.retain(|_, times| {
                times
                    .back()
                    .is_some_and(|t| now.duration_since(*t) < WINDOW)
            });
            if self.by_key.len() >= MAX_KEYS {
                let stalest = self
                    .by_key
                    .iter()
                    .min_by_key(|(_, times)| times.back().copied())
                    .map(|(k, _)| k.clone());
                if let Some(k) = stalest {
                    self.by_key.remove(&k);
                }
            }
        }
        let times = self.by_key.entry(key).or_default();
        times.push_back(now);
        // Only the newest `max` failures matter for the lock-out.
        while times.len() > self.max {
            times.pop_front();
        }
    }
}

/// Which limit refused an attempt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    Account(Duration),
    Client(Duration),
}

impl Refusal {
    /// Whole seconds to wait, at least 1.
    pub fn retry_after_s(self) -> u64 {
        let (Self::Account(d) | Self::Client(d)) = self;
        d.as_secs_f64().ceil().max(1.0) as u64
    }
}

/// The shared login throttle of the server.
#[derive(Debug)]
pub struct LoginThrottle {
    inner: Mutex<(Failures<String>, Failures<IpAddr>)>,
}

impl Default for LoginThrottle {
    fn default() -> Self {
        Self {
            inner: Mutex::new((
                Failures::new(MAX_FAILURES_PER_ACCOUNT),
                Failures::new(MAX_FAILURES_PER_CLIENT),
            )),
        }
    }
}

/// Account names compare case-insensitively here, so `Admin` and `admin` share a counter.
fn account_key(username: &str) -> String {
    username.trim().to_lowercase()
}

impl LoginThrottle {
    /// `Err` if this attempt must be refused without checking the password.
    pub fn check(
        &self,
        username: &str,
        client: Option<IpAddr>,
        now: Instant,
    ) -> Result<(), Refusal> {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let (accounts, clients) = &mut *guard;
        if let Some(d) = client.and_then(|c| clients.locked_for(&c, now)) {
            return Err(Refusal::Client(d));
        }
        match accounts.locked_for(&account_key(username), now) {
            Some(d) => Err(Refusal::Account(d)),
            None => Ok(()),
        }
    }

    /// A wrong password (or unknown or disabled account).
    pub fn failed(&self, username: &str, client: Option<IpAddr>, now: Instant) {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let (accounts, clients) = &mut *guard;
        accounts.record(account_key(username), now);
        if let Some(c) = client {
            clients.record(c, now);
        }
    }

    /// A successful login clears its account's failures (not its address's: one good
    /// password must not reset a spray from the same machine).
    pub fn succeeded(&self, username: &str) {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        guard.0.by_key.remove(&account_key(username));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 1));
    const B: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 2));

    #[test]
    fn an_account_locks_after_its_bounded_failures_and_unlocks_with_the_window() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_FAILURES_PER_ACCOUNT {
            assert_eq!(t.check("anna", Some(A), t0), Ok(()), "attempt {i}");
            t.failed("anna", Some(A), t0 + Duration::from_secs(i as u64));
        }
        let now = t0 + Duration::from_secs(10);
        let refusal = t.check("ANNA", Some(B), now).unwrap_err();
        // Unlocked when the first failure (at t0) leaves the 15 min window.
        assert_eq!(refusal, Refusal::Account(WINDOW - Duration::from_secs(10)));
        assert_eq!(refusal.retry_after_s(), 890);
        assert_eq!(
            t.check("bert", Some(A), now),
            Ok(()),
            "other accounts are free"
        );
        assert_eq!(t.check("anna", Some(A), t0 + WINDOW), Ok(()));
    }

    #[test]
    fn one_address_spraying_many_accounts_is_refused() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_FAILURES_PER_CLIENT {
            t.failed(&format!("user{i}"), Some(A), t0);
        }
        assert!(matches!(
            t.check("someone-new", Some(A), t0),
            Err(Refusal::Client(_))
        ));
        assert_eq!(t.check("someone-new", Some(B), t0), Ok(()));
    }

    #[test]
    fn success_clears_the_account_but_not_the_address() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for _ in 0..MAX_FAILURES_PER_ACCOUNT - 1 {
            t.failed("anna", Some(A), t0);
        }
        t.succeeded("anna");
        t.failed("anna", Some(A), t0);
        assert_eq!(t.check("anna", Some(A), t0), Ok(()));
        let guard = t.inner.lock().unwrap();
        assert_eq!(guard.1.by_key[&A].len(), MAX_FAILURES_PER_ACCOUNT);
    }

    #[test]
    fn memory_stays_bounded_under_a_flood_of_names() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_KEYS + 500 {
            t.failed(&format!("n{i}"), None, t0);
        }
        assert!(t.inner.lock().unwrap().0.by_key.len() <= MAX_KEYS);
    }
}
