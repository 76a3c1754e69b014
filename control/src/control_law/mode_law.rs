//! The control law an exercise mode applies to the exercised ("primary") DoFs, and how the
//! controller runs one exercise ([`ControlSpec`]).
//!
//! **Assist-as-needed** scales the prescribed impedance on the primary DoFs by a support
//! level `L` (1 = the passive law, 0 = none) that adapts after every repetition from how the
//! limb tracked the reference (the adaptation itself: [`super::assist_as_needed`]):
//!
//! ```text
//! L ← clamp(f·L + g_e·(e − e_tol) + g_s·(s − s_tol), min, max),   s = L·e / (L_c·e_c)
//! ```
//!
//! * `f·L` — forgetting (Emken, Bobrow & Reinkensmeyer 2005, "Robotic movement training as
//!   an optimization problem: designing a controller that assists only as needed", ICORR):
//!   support the limb does not need decays, as in their `F_{i+1} = f·F_i + g·e_i`.
//! * `g_e·(e − e_tol)` — the error term of that update with a tolerance (dead band) on
//!   the error: `e` is the repetition's RMS tracking error on the primary DoFs relative to
//!   the amplitude, *timing-tolerant* — taken against the reference delayed by whatever lag
//!   (0 … 0.5 s, at most a quarter cycle) fits the limb best, since a patient follows an
//!   on-screen target with a visual reaction delay (0.15–0.25 s, longer after stroke) that is
//!   no sign of needing support (the same freedom in timing as the "virtual window" of
//!   Cai et al. 2006, J. Neurosci. 26:10564). Above the tolerance the support grows, below it
//!   it falls faster than by forgetting.
//! * `g_s·(s − s_tol)` — a force criterion, in the spirit of Pehlivan, Losey & O'Malley
//!   2016 ("Minimal assist-as-needed controller for upper limb robotic rehabilitation",
//!   IEEE T-RO 32:113), whose controller estimates the subject's own input without a force
//!   sensor and sets the assistance from it, within bounds on the position error: `s`
//!   is the device's *torque share*, the RMS spring torque it delivered over the repetition
//!   (`∝ L·e`) relative to the calibration repetition's (`L_c·e_c`: the first repetition at
//!   full amplitude, at the initial level — full support by default — so `e_c` is the
//!   patient's own error at that support). A limb that relies on the device keeps `s ≈ 1`
//!   as the support falls: its error grows until the weaker spring delivers the same torque
//!   (a limp arm: `e ∝ 1/L`); a patient who takes the movement over lets `s` fall with `L`.
//!   The calibration is what tells them apart: at one support level a limp arm and an active
//!   patient can track equally badly (in the simulator a limp severe arm at full support and
//!   a healthy one at 30 % support both err by 9 % of the amplitude, timing-tolerant), but
//!   the limp arm's error answers a withdrawal of support in full and the patient's does not.
//!
//! The error term alone cannot tell the two apart near full support, and the torque share
//! alone does not rank patients who take over equally well but err by different amounts
//! (mild and severe hemiparesis in the simulator); together they keep a limp arm supported,
//! withdraw support from an able one within a few repetitions, and rank the others by their
//! error. Simulated elbow flexion (`control/tests/assist_as_needed.rs`): see there.

/// Parameters of assist-as-needed (see the module docs for the law).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssistAsNeeded {
    /// Lowest support level, 0..1.
    pub min_level: f64,
    /// Highest support level, 0..1.
    pub max_level: f64,
    /// Level of the first repetitions (the ramp-in and the calibration repetition).
    pub initial_level: f64,
    /// `g_e`: support added per unit of timing-tolerant RMS error above the tolerance, the
    /// error relative to the amplitude; dimensionless. Typical 5–20 (default 10: 1 % of the
    /// amplitude above the tolerance adds 0.1 of support).
    pub adaptation_gain: f64,
    /// `f`: share of the level kept from one repetition to the next, dimensionless. Typical
    /// 0.7–0.95 (default 0.8).
    pub forgetting_factor: f64,
    /// `e_tol`: timing-tolerant RMS error, relative to the amplitude, that needs no more
    /// support; dimensionless. Typical 0.04–0.1 (default 0.07).
    pub error_tolerance: f64,
    /// `g_s`: support added per unit of torque share above its tolerance; dimensionless.
    /// Typical 0.5–2 (default 1).
    pub torque_share_gain: f64,
    /// `s_tol`: torque share (device spring torque relative to the calibration repetition's)
    /// at which the limb is taken to carry its part; dimensionless. Typical 0.85–0.97
    /// (default 0.9).
    pub torque_share_tolerance: f64,
}

impl AssistAsNeeded {
    /// The level after a repetition at `level` with timing-tolerant normalised RMS error
    /// `error` and torque share `share` (a non-finite input counts as on target: 0 error
    /// above the tolerance, share at its tolerance).
    pub fn next_level(&self, level: f64, error: f64, share: f64) -> f64 {
        let e = if error.is_finite() {
            error.max(0.0) - self.error_tolerance
        } else {
            0.0
        };
        let s = if share.is_finite() {
            share.max(0.0) - self.torque_share_tolerance
        } else {
            0.0
        };
        (self.forgetting_factor * level + self.adaptation_gain * e + self.torque_share_gain * s)
            .clamp(self.min_level, self.max_level)
    }
}

/// The law applied to the primary DoFs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModeLaw {
    /// `passive`.
    Impedance,
    /// `active_assisted`.
    AssistAsNeeded(AssistAsNeeded),
    /// `active`.
    Transparent,
    /// `resistive`: stiffness (N/m or N·m/rad) and damping (N·s/m or N·m·s/rad) in the unit
    /// of the primary DoFs.
    Resistive {
        /// Spring towards the start posture.
        stiffness: f64,
        /// Damper.
        damping: f64,
    },
}

/// How the controller runs one exercise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlSpec {
    /// Law on the primary DoFs.
    pub law: ModeLaw,
    /// Share of the nominal arm's weight cancelled on the primary DoFs, 0..1.
    pub gravity_compensation: f64,
    /// Inner force-loop gain of closed-loop impedance on the 3RRP, 0 = open loop (000 §5.2,
    /// Fig. 5.7; the thesis uses 0.5).
    pub force_feedback_gain: f64,
}

impl ControlSpec {
    /// Support level the law starts with (1 = full impedance, 0 = none).
    pub fn initial_level(&self) -> f64 {
        match self.law {
            ModeLaw::Impedance => 1.0,
            ModeLaw::AssistAsNeeded(a) => a.initial_level,
            ModeLaw::Transparent | ModeLaw::Resistive { .. } => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law() -> AssistAsNeeded {
        AssistAsNeeded {
            min_level: 0.2,
            max_level: 1.0,
            initial_level: 1.0,
            adaptation_gain: 10.0,
            forgetting_factor: 0.8,
            error_tolerance: 0.07,
            torque_share_gain: 1.0,
            torque_share_tolerance: 0.9,
        }
    }

    #[test]
    fn support_follows_the_error_and_the_torque_share() {
        let a = law();
        // On tolerance on both: forgetting alone.
        approx::assert_abs_diff_eq!(a.next_level(1.0, 0.07, 0.9), 0.8, epsilon = 1e-12);
        // 2 % of the amplitude above the tolerance: +0.2.
        approx::assert_abs_diff_eq!(a.next_level(0.5, 0.09, 0.9), 0.6, epsilon = 1e-12);
        // A limb that still takes the whole torque (share 1): +0.1.
        approx::assert_abs_diff_eq!(a.next_level(0.5, 0.07, 1.0), 0.5, epsilon = 1e-12);
        // Small error and a falling share: down fast, to the floor.
        assert_eq!(a.next_level(0.5, 0.02, 0.6), 0.2);
        // Never above the ceiling.
        assert_eq!(a.next_level(1.0, 0.5, 1.0), 1.0);
        // A limp arm: error ∝ 1/L from 9 % at full support, share 1: the support stays up.
        let mut level = 1.0;
        for _ in 0..20 {
            level = a.next_level(level, 0.09 / level, 1.0);
        }
        assert!(level > 0.95, "{level}");
        // An able patient: error that barely grows as support falls, share ∝ L.
        let mut level = 1.0;
        for _ in 0..5 {
            level = a.next_level(level, 0.04 + 0.02 * (1.0 - level), level);
        }
        assert_eq!(level, 0.2);
        // Nothing measured: forgetting only.
        approx::assert_abs_diff_eq!(a.next_level(0.5, f64::NAN, f64::NAN), 0.4, epsilon = 1e-12);
    }
}
