//! Login throttling (OWASP ASVS 2.2.1): after a bounded number of failed logins within a
//! sliding window, further attempts are refused with 429 before any password is checked —
//! per account name *from one client address* (against guessing one user's password; not
//! per account alone, so an anonymous client cannot lock a therapist out everywhere) and per
//! client address (against spraying many accounts from one machine).
//!
//! An attempt counts when it begins, under the lock, before the password is hashed: 200
//! simultaneous guesses see the limit as 5 sequential ones would. A correct password takes
//! its own attempt back and clears that account's failures from that address; an admin's
//! password reset or re-enabling clears them from every address.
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

    /// Takes back the failure recorded at `at` for `key` (an attempt that succeeded).
    fn forget(&mut self, key: &K, at: Instant) {
        if let Some(times) = self.by_key.get_mut(key) {
            if let Some(i) = times.iter().rposition(|t| *t == at) {
                times.remove(i);
            }
            if times.is_empty() {
                self.by_key.remove(key);
            }
        }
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

/// An account name from one client address.
type AccountKey = (String, Option<IpAddr>);

/// The shared login throttle of the server.
#[derive(Debug)]
pub struct LoginThrottle {
    inner: Mutex<(Failures<AccountKey>, Failures<IpAddr>)>,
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
fn account_key(username: &str, client: Option<IpAddr>) -> AccountKey {
    (username.trim().to_lowercase(), client)
}

/// An attempt the throttle let through, counted as a failure until [`LoginThrottle::succeeded`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use = "a successful login must take its attempt back"]
pub struct Attempt {
    at: Instant,
}

impl LoginThrottle {
    /// Counts an attempt, or refuses it (`Err`) without the password being checked.
    pub fn attempt(
        &self,
        username: &str,
        client: Option<IpAddr>,
        now: Instant,
    ) -> Result<Attempt, Refusal> {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let (accounts, clients) = &mut *guard;
        if let Some(d) = client.and_then(|c| clients.locked_for(&c, now)) {
            return Err(Refusal::Client(d));
        }
        let key = account_key(username, client);
        if let Some(d) = accounts.locked_for(&key, now) {
            return Err(Refusal::Account(d));
        }
        accounts.record(key, now);
        if let Some(c) = client {
            clients.record(c, now);
        }
        Ok(Attempt { at: now })
    }

    /// The attempt's password was right: it takes its attempt back and clears the account's
    /// failures from this address (not the address's: one good password must not reset a
    /// spray from the same machine).
    pub fn succeeded(&self, username: &str, client: Option<IpAddr>, attempt: Attempt) {
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let (accounts, clients) = &mut *guard;
        accounts.by_key.remove(&account_key(username, client));
        if let Some(c) = client {
            clients.forget(&c, attempt.at);
        }
    }

    /// An admin reset the account's password or re-enabled it: its failures from every
    /// address are forgotten.
    pub fn unlock(&self, username: &str) {
        let name = username.trim().to_lowercase();
        let mut guard = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        guard.0.by_key.retain(|(account, _), _| *account != name);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 1));
    const B: IpAddr = IpAddr::V4(std::net::Ipv4Addr::new(10, 0, 0, 2));

    fn fail(t: &LoginThrottle, name: &str, client: Option<IpAddr>, at: Instant) {
        let _counted = t.attempt(name, client, at).expect("let through");
    }

    #[test]
    fn an_account_locks_from_one_address_and_unlocks_with_the_window() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_FAILURES_PER_ACCOUNT {
            fail(&t, "anna", Some(A), t0 + Duration::from_secs(i as u64));
        }
        let now = t0 + Duration::from_secs(10);
        let refusal = t.attempt("ANNA", Some(A), now).unwrap_err();
        // Unlocked when the first failure (at t0) leaves the 15 min window.
        assert_eq!(refusal, Refusal::Account(WINDOW - Duration::from_secs(10)));
        assert_eq!(refusal.retry_after_s(), 890);
        // Not locked for everyone: the owner from another address, other accounts.
        assert!(t.attempt("anna", Some(B), now).is_ok());
        assert!(t.attempt("bert", Some(A), now).is_ok());
        assert!(t.attempt("anna", Some(A), t0 + WINDOW).is_ok());
    }

    #[test]
    fn simultaneous_attempts_count_before_any_password_is_checked() {
        // 200 guesses arriving together: each counts as it begins, so 5 get through.
        let t = std::sync::Arc::new(LoginThrottle::default());
        let t0 = Instant::now();
        let through: usize = std::thread::scope(|s| {
            let handles: Vec<_> = (0..200)
                .map(|_| {
                    let t = t.clone();
                    s.spawn(move || t.attempt("anna", Some(A), t0).is_ok() as usize)
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).sum()
        });
        assert_eq!(through, MAX_FAILURES_PER_ACCOUNT);
    }

    #[test]
    fn one_address_spraying_many_accounts_is_refused() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_FAILURES_PER_CLIENT {
            fail(&t, &format!("user{i}"), Some(A), t0);
        }
        assert!(matches!(
            t.attempt("someone-new", Some(A), t0),
            Err(Refusal::Client(_))
        ));
        assert!(t.attempt("someone-new", Some(B), t0).is_ok());
    }

    #[test]
    fn success_takes_its_attempt_back_and_clears_the_account_but_not_the_address() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for _ in 0..MAX_FAILURES_PER_ACCOUNT - 1 {
            fail(&t, "anna", Some(A), t0);
        }
        let ok = t
            .attempt("anna", Some(A), t0 + Duration::from_secs(1))
            .unwrap();
        t.succeeded("anna", Some(A), ok);
        fail(&t, "anna", Some(A), t0);
        assert!(t.attempt("anna", Some(A), t0).is_ok());
        let guard = t.inner.lock().unwrap();
        // The 4 failures and the 2 later attempts; the good one taken back.
        assert_eq!(guard.1.by_key[&A].len(), MAX_FAILURES_PER_ACCOUNT + 1);
    }

    #[test]
    fn an_admin_unlock_frees_the_account_from_every_address() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for client in [Some(A), Some(B)] {
            for _ in 0..MAX_FAILURES_PER_ACCOUNT {
                fail(&t, "anna", client, t0);
            }
        }
        assert!(t.attempt("anna", Some(A), t0).is_err());
        t.unlock("Anna");
        assert!(t.attempt("anna", Some(A), t0).is_ok());
        assert!(t.attempt("anna", Some(B), t0).is_ok());
    }

    #[test]
    fn memory_stays_bounded_under_a_flood_of_names() {
        let t = LoginThrottle::default();
        let t0 = Instant::now();
        for i in 0..MAX_KEYS + 500 {
            fail(&t, &format!("n{i}"), None, t0);
        }
        assert!(t.inner.lock().unwrap().0.by_key.len() <= MAX_KEYS);
    }
}
