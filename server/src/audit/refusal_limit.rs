//! How many anonymous refusals one client address may add to the audit log: kept apart from
//! the middleware so the shared state can hold it without importing the middleware.

/// Anonymous refusals (401/403 without a login) audited per client address and minute at
/// most: a scripted client cannot grow the audit table at will (issue 21); beyond it they
/// are counted in the log instead.
pub const MAX_ANONYMOUS_REFUSALS_PER_MINUTE: u32 = 20;
/// Client addresses the limiter remembers at most (the stalest window is dropped first).
const MAX_LIMITED_ADDRESSES: usize = 10_000;

/// The per-address budget of audited anonymous refusals.
#[derive(Debug, Default)]
pub struct RefusalAuditLimit {
    windows: std::sync::Mutex<std::collections::HashMap<Option<String>, (std::time::Instant, u32)>>,
}

impl RefusalAuditLimit {
    /// Whether one more anonymous refusal from `client` is written to the audit log now.
    pub fn allow(&self, client: Option<&str>, now: std::time::Instant) -> bool {
        let minute = std::time::Duration::from_secs(60);
        let mut w = self.windows.lock().unwrap_or_else(|p| p.into_inner());
        if w.len() >= MAX_LIMITED_ADDRESSES && !w.contains_key(&client.map(str::to_owned)) {
            w.retain(|_, (start, _)| now.duration_since(*start) < minute);
            if w.len() >= MAX_LIMITED_ADDRESSES
                && let Some(stalest) = w
                    .iter()
                    .min_by_key(|(_, (t, _))| *t)
                    .map(|(k, _)| k.clone())
            {
                w.remove(&stalest);
            }
        }
        let entry = w.entry(client.map(str::to_owned)).or_insert((now, 0));
        if now.duration_since(entry.0) >= minute {
            *entry = (now, 0);
        }
        entry.1 += 1;
        entry.1 <= MAX_ANONYMOUS_REFUSALS_PER_MINUTE
    }
}
