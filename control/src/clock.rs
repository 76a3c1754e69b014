//! Time sources. The control library never reads the system clock: the loop host passes time in.

/// A monotonic device clock, seconds.
pub trait Clock {
    /// Current device time, s.
    fn now_s(&self) -> f64;
}

/// A clock that only moves when told to: for faster-than-real-time runs and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimClock {
    now_s: f64,
}

impl SimClock {
    /// A clock at t = 0 s.
    pub fn new() -> Self {
        Self { now_s: 0.0 }
    }

    /// Moves time forward by `dt_s` (negative or non-finite steps are ignored: time is monotonic).
    pub fn advance(&mut self, dt_s: f64) {
        if dt_s.is_finite() && dt_s > 0.0 {
            self.now_s += dt_s;
        }
    }
}

impl Clock for SimClock {
    fn now_s(&self) -> f64 {
        self.now_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advances_monotonically() {
        let mut c = SimClock::new();
        c.advance(0.5);
        c.advance(-1.0);
        c.advance(f64::NAN);
        c.advance(0.25);
        approx::assert_abs_diff_eq!(c.now_s(), 0.75, epsilon = 1e-15);
    }
}
