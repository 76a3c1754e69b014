//! Velocity estimation from encoder positions: backward difference, first-order low-pass.
//!
//! Encoder quantisation is ~6 µm of GH travel (2000 counts/rev quadrature × 27.5), i.e. up to
//! ~6 mm/s of noise in a raw 1 ms difference; a 50 Hz low-pass cuts that by about three while
//! adding only ~18° of phase at the 16 Hz bandwidth of the stiffest impedance.

use super::MAX_DOFS;
use crate::kinematics::wrap_pi;

/// Cut-off of the velocity low-pass, Hz (typical 30 .. 100).
pub const VELOCITY_FILTER_HZ: f64 = 50.0;

/// Filtered finite-difference velocity of every DoF.
#[derive(Debug, Clone, Copy)]
pub struct VelocityEstimator {
    previous: [f64; MAX_DOFS],
    velocity: [f64; MAX_DOFS],
    /// Which DoFs are angles (differences wrapped to (−π, π] so a branch wrap is no jump).
    angular: [bool; MAX_DOFS],
    count: usize,
    initialised: bool,
}

impl VelocityEstimator {
    /// Estimator for `count` DoFs, `angular[i]` true for angles.
    pub fn new(count: usize, angular: [bool; MAX_DOFS]) -> Self {
        Self {
            previous: [0.0; MAX_DOFS],
            velocity: [0.0; MAX_DOFS],
            angular,
            count: count.min(MAX_DOFS),
            initialised: false,
        }
    }

    /// Feeds positions measured `dt_s` after the previous ones; returns the velocities.
    /// `dt_s <= 0` (first tick, repeated time) keeps the last estimate.
    pub fn update(&mut self, position: &[f64; MAX_DOFS], dt_s: f64) -> &[f64; MAX_DOFS] {
        if !self.initialised {
            self.previous = *position;
            self.velocity = [0.0; MAX_DOFS];
            self.initialised = true;
            return &self.velocity;
        }
        if dt_s > 0.0 {
            let alpha = Self::smoothing(dt_s);
            for i in 0..self.count {
                let mut d = position[i] - self.previous[i];
                if self.angular[i] {
                    d = wrap_pi(d);
                }
                let raw = d / dt_s;
                self.velocity[i] += alpha * (raw - self.velocity[i]);
            }
            self.previous = *position;
        }
        &self.velocity
    }

    /// The low-pass's smoothing factor for a step of `dt_s` (> 0): `dt / (dt + τ)`.
    pub fn smoothing(dt_s: f64) -> f64 {
        let tau = 1.0 / (2.0 * core::f64::consts::PI * VELOCITY_FILTER_HZ);
        dt_s / (dt_s + tau)
    }

    /// Last estimate.
    pub fn velocity(&self) -> &[f64; MAX_DOFS] {
        &self.velocity
    }

    /// Forgets the history (next update starts from zero velocity).
    pub fn reset(&mut self) {
        self.initialised = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn converges_to_a_constant_velocity() {
        let mut e = VelocityEstimator::new(
            2,
            [
                false, true, false, false, false, false, false, false, false, false, false, false,
                false, false, false, false,
            ],
        );
        let mut p = [0.0; MAX_DOFS];
        for k in 0..200 {
            p[0] = 0.05 * k as f64 * 1e-3;
            // Angle wrapping through ±π at 1 rad/s.
            p[1] = wrap_pi(3.0 + k as f64 * 1e-3);
            e.update(&p, 1e-3);
        }
        approx::assert_abs_diff_eq!(e.velocity()[0], 0.05, epsilon = 1e-6);
        approx::assert_abs_diff_eq!(e.velocity()[1], 1.0, epsilon = 1e-6);
    }
}
