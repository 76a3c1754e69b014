//! Gains that change smoothly: every change of impedance (idle → exercise, the catch of a
//! protective stop, assist-as-needed between repetitions) is a cubic blend, never a step.

use crate::control_law::ImpedanceGains;
use crate::exercise::envelope::cubic;

/// Gains change smoothly over this time (e.g. idle → exercise), s.
pub const GAIN_BLEND_S: f64 = 0.5;

/// A blend from one set of gains to another.
#[derive(Debug, Clone, Copy)]
pub(super) struct GainBlend {
    from: ImpedanceGains,
    /// Where the blend is going.
    pub to: ImpedanceGains,
    t0_s: f64,
    /// Length of the blend, s.
    duration_s: f64,
}

impl GainBlend {
    /// Zero gains.
    pub fn zero() -> Self {
        Self {
            from: ImpedanceGains::ZERO,
            to: ImpedanceGains::ZERO,
            t0_s: 0.0,
            duration_s: GAIN_BLEND_S,
        }
    }

    /// The gains at `now_s`.
    pub fn current(&self, now_s: f64) -> ImpedanceGains {
        let mut g = ImpedanceGains::lerp(
            &self.from,
            &self.to,
            cubic((now_s - self.t0_s) / self.duration_s),
        );
        // Gravity feed-forward is compensation, not impedance: applying it at once keeps the
        // end effector from sagging while the stiffness fades in (it only cancels the weight).
        g.task.gravity_feedforward_n = self.to.task.gravity_feedforward_n;
        g
    }

    /// Blends from the current gains to `to` over [`GAIN_BLEND_S`].
    pub fn retarget(&mut self, now_s: f64, to: ImpedanceGains) {
        self.retarget_over(now_s, to, GAIN_BLEND_S);
    }

    /// Blends from the current gains to `to` over `duration_s`.
    pub fn retarget_over(&mut self, now_s: f64, to: ImpedanceGains, duration_s: f64) {
        self.from = self.current(now_s);
        self.to = to;
        self.t0_s = now_s;
        self.duration_s = duration_s;
    }

    /// Zero gains at once (the drives go off).
    pub fn set_zero(&mut self) {
        self.from = ImpedanceGains::ZERO;
        self.to = ImpedanceGains::ZERO;
    }
}
