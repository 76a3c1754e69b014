//! Reference motions the runtime generates itself: point-to-point moves (homing, return after a
//! stop) and the exercise-clock rate ramps used for pause and stop.

use super::MAX_DOFS;
use crate::exercise::envelope::{cubic, quintic, quintic_derivative};

/// Quintic point-to-point move of every DoF: zero velocity and acceleration at both ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuinticMove {
    /// Start positions.
    pub from: [f64; MAX_DOFS],
    /// End positions.
    pub to: [f64; MAX_DOFS],
    /// Start time, s.
    pub t0_s: f64,
    /// Duration, s (> 0).
    pub duration_s: f64,
}

impl QuinticMove {
    /// Position and velocity at `now_s`, and whether the move is over.
    pub fn sample(&self, now_s: f64, pos: &mut [f64; MAX_DOFS], vel: &mut [f64; MAX_DOFS]) -> bool {
        let u = (now_s - self.t0_s) / self.duration_s;
        let s = quintic(u);
        let ds = quintic_derivative(u) / self.duration_s;
        for i in 0..MAX_DOFS {
            let d = self.to[i] - self.from[i];
            pos[i] = self.from[i] + s * d;
            vel[i] = ds * d;
        }
        u >= 1.0
    }

    /// Shortest duration whose peak speed (1.875 d / T) stays below `speeds` = (m/s, rad/s) on
    /// the listed DoFs, clamped to `bounds_s` = (min s, max s).
    pub fn duration_for(
        from: &[f64; MAX_DOFS],
        to: &[f64; MAX_DOFS],
        dofs: &[usize],
        is_angle: impl Fn(usize) -> bool,
        speeds: (f64, f64),
        bounds_s: (f64, f64),
    ) -> f64 {
        let (speed_m_per_s, speed_rad_per_s) = speeds;
        let (min_s, max_s) = bounds_s;
        let mut t: f64 = min_s;
        for &i in dofs {
            let v = if is_angle(i) {
                speed_rad_per_s
            } else {
                speed_m_per_s
            };
            let d = (to[i] - from[i]).abs();
            if d.is_finite() {
                t = t.max(1.875 * d / v);
            }
        }
        t.min(max_s)
    }
}

/// Smooth change of the exercise-clock rate `r` (1 = normal speed, 0 = halted): a cubic
/// smoothstep, so the reference acceleration `a(τ) r² + v(τ) ṙ` has no step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateRamp {
    /// Rate at the start of the ramp.
    pub from: f64,
    /// Rate at its end.
    pub to: f64,
    /// Start time, s.
    pub t0_s: f64,
    /// Duration, s (> 0).
    pub duration_s: f64,
}

impl RateRamp {
    /// Constant rate `r`.
    pub fn constant(r: f64) -> Self {
        Self {
            from: r,
            to: r,
            t0_s: 0.0,
            duration_s: 1.0,
        }
    }

    /// Rate at `now_s`.
    pub fn rate(&self, now_s: f64) -> f64 {
        self.from + (self.to - self.from) * cubic((now_s - self.t0_s) / self.duration_s)
    }

    /// Whether the ramp is over at `now_s`.
    pub fn done(&self, now_s: f64) -> bool {
        now_s >= self.t0_s + self.duration_s
    }

    /// A ramp from the current rate at `now_s` to `to` over `duration_s`.
    pub fn retarget(&self, now_s: f64, to: f64, duration_s: f64) -> Self {
        Self {
            from: self.rate(now_s),
            to,
            t0_s: now_s,
            duration_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn move_ends_exactly() {
        let mut from = [0.0; MAX_DOFS];
        let mut to = [0.0; MAX_DOFS];
        from[2] = 0.01;
        to[2] = -0.02;
        let m = QuinticMove {
            from,
            to,
            t0_s: 1.0,
            duration_s: 2.0,
        };
        let (mut p, mut v) = ([0.0; MAX_DOFS], [0.0; MAX_DOFS]);
        assert!(!m.sample(1.0, &mut p, &mut v));
        assert_abs_diff_eq!(p[2], 0.01, epsilon = 1e-15);
        assert!(!m.sample(2.0, &mut p, &mut v));
        assert_abs_diff_eq!(v[2], 1.875 * -0.03 / 2.0, epsilon = 1e-12);
        assert!(m.sample(3.0, &mut p, &mut v));
        assert_abs_diff_eq!(p[2], -0.02, epsilon = 1e-15);
        assert_abs_diff_eq!(v[2], 0.0, epsilon = 1e-15);
        let t = QuinticMove::duration_for(&from, &to, &[2], |_| false, (0.05, 0.5), (0.5, 10.0));
        assert_abs_diff_eq!(t, 1.875 * 0.03 / 0.05, epsilon = 1e-12);
    }

    #[test]
    fn ramp_retargets_from_where_it_is() {
        let r = RateRamp::constant(1.0).retarget(0.0, 0.0, 0.5);
        assert_abs_diff_eq!(r.rate(0.25), 0.5, epsilon = 1e-12);
        let back = r.retarget(0.25, 1.0, 0.5);
        assert_abs_diff_eq!(back.rate(0.25), 0.5, epsilon = 1e-12);
        assert_abs_diff_eq!(back.rate(0.75), 1.0, epsilon = 1e-12);
        assert!(back.done(0.75));
    }
}
