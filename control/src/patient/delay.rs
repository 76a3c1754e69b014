//! Fixed-size ring buffer of observed targets for the reaction delay (allocated once at
//! construction; pushing and looking up never allocate).

use crate::sample::MAX_DOFS;

/// Entries kept.
pub(crate) const CAPACITY: usize = 1024;

/// Observations closer than this to the newest entry overwrite its values (keeping its time),
/// so the buffer spans at least `CAPACITY × RESOLUTION_S` = 512 ms whatever the call rate;
/// a target change is attributed at most this much too early.
pub(crate) const RESOLUTION_S: f64 = 0.5e-3;

#[derive(Debug, Clone)]
pub(crate) struct TargetBuffer {
    time_s: Box<[f64]>,
    value: Box<[[f64; MAX_DOFS]]>,
    /// Index of the newest entry.
    head: usize,
    len: usize,
}

impl TargetBuffer {
    pub(crate) fn new() -> Self {
        Self {
            time_s: vec![0.0; CAPACITY].into_boxed_slice(),
            value: vec![[f64::NAN; MAX_DOFS]; CAPACITY].into_boxed_slice(),
            head: CAPACITY - 1,
            len: 0,
        }
    }

    /// Records `target` observed at `t_s`. Time going backwards (a restarted simulation)
    /// clears the history.
    pub(crate) fn push(&mut self, t_s: f64, target: &[f64; MAX_DOFS]) {
        if !t_s.is_finite() {
            return;
        }
        if self.len > 0 {
            let newest = self.time_s[self.head];
            if t_s < newest {
                self.len = 0;
            } else if t_s - newest < RESOLUTION_S {
                self.value[self.head] = *target;
                return;
            }
        }
        self.head = (self.head + 1) % CAPACITY;
        self.time_s[self.head] = t_s;
        self.value[self.head] = *target;
        self.len = (self.len + 1).min(CAPACITY);
    }

    /// Physical index of the `k`-th entry, oldest first.
    fn slot(&self, k: usize) -> usize {
        (self.head + CAPACITY + 1 - self.len + k) % CAPACITY
    }

    /// The newest target observed at or before `t_s`; `None` if there is none (yet).
    pub(crate) fn at(&self, t_s: f64) -> Option<&[f64; MAX_DOFS]> {
        self.entry_at(t_s).map(|(_, value)| value)
    }

    /// [`Self::at`] with the time it was observed, s.
    pub(crate) fn entry_at(&self, t_s: f64) -> Option<(f64, &[f64; MAX_DOFS])> {
        if self.len == 0 || t_s.is_nan() || self.time_s[self.slot(0)] > t_s {
            return None;
        }
        // Largest k with time(k) <= t_s: binary search over the chronological order.
        let (mut lo, mut hi) = (0usize, self.len - 1);
        while lo < hi {
            let mid = (lo + hi).div_ceil(2);
            if self.time_s[self.slot(mid)] <= t_s {
                lo = mid;
            } else {
                hi = mid - 1;
            }
        }
        let slot = self.slot(lo);
        Some((self.time_s[slot], &self.value[slot]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup_and_wrap() {
        let mut b = TargetBuffer::new();
        assert!(b.at(0.0).is_none());
        for k in 0..3000 {
            let mut v = [0.0; MAX_DOFS];
            v[0] = k as f64;
            b.push(k as f64 * 1e-3, &v);
        }
        assert_eq!(b.at(2.9995).unwrap()[0], 2999.0);
        assert_eq!(b.at(2.5).unwrap()[0], 2500.0);
        assert_eq!(b.at(2.5004).unwrap()[0], 2500.0);
        // Older than the buffer holds.
        assert!(b.at(1.0).is_none());
        // Sub-resolution observations overwrite the newest entry.
        let mut v = [0.0; MAX_DOFS];
        v[0] = -1.0;
        b.push(2.9993, &v);
        assert_eq!(b.at(2.9993).unwrap()[0], -1.0);
        assert_eq!(b.at(2.9991).unwrap()[0], -1.0, "kept the entry's time");
        // Time going back clears the history.
        v[0] = -2.0;
        b.push(1.5, &v);
        assert_eq!(b.at(1.5).unwrap()[0], -2.0);
        assert!(b.at(1.4999).is_none());
    }
}
