//! The control law an exercise mode applies to the exercised ("primary") DoFs, and how the
//! controller runs one exercise ([`ControlSpec`]).
//!
//! Assist-as-needed (error-based with forgetting, Emken, Bobrow & Reinkensmeyer 2005,
//! "Robotic movement training as an optimization problem", with a dead band): after
//! repetition `k`, `level ← clamp(f · level + g · max(0, e_k − e_tol), min, max)` with `e_k`
//! the RMS tracking error of that repetition divided by the exercise amplitude. The support
//! fades by the forgetting factor `f` as long as the patient keeps the error within the
//! tolerance `e_tol` by their own effort; a patient who falls behind gets it back. The dead band
//! matters: at full support the device tracks well by itself (10–15 % of the amplitude in
//! the simulator), so error alone would never tell a working patient from a limp one, but as
//! the support fades only the patient's own effort keeps the error down.

/// Parameters of assist-as-needed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssistAsNeeded {
    /// Lowest support level, 0..1.
    pub min_level: f64,
    /// Highest support level, 0..1.
    pub max_level: f64,
    /// Level of the first repetition.
    pub initial_level: f64,
    /// Support added per unit of normalised RMS error, dimensionless (typical 1–3).
    pub adaptation_gain: f64,
    /// Share of the level kept from one repetition to the next, dimensionless (typical 0.8–0.95).
    pub forgetting_factor: f64,
    /// Normalised RMS error that needs no more support, dimensionless (typical 0.1–0.3).
    pub error_tolerance: f64,
}

impl AssistAsNeeded {
    /// The level after a repetition with normalised RMS error `error`.
    pub fn next_level(&self, level: f64, error: f64) -> f64 {
        let e = if error.is_finite() {
            error.max(0.0)
        } else {
            0.0
        };
        (self.forgetting_factor * level
            + self.adaptation_gain * (e - self.error_tolerance).max(0.0))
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

    #[test]
    fn assistance_fades_with_good_tracking_and_returns_with_errors() {
        let a = AssistAsNeeded {
            min_level: 0.2,
            max_level: 1.0,
            initial_level: 1.0,
            adaptation_gain: 2.0,
            forgetting_factor: 0.9,
            error_tolerance: 0.0,
        };
        let mut level = a.initial_level;
        for _ in 0..5 {
            level = a.next_level(level, 0.0);
        }
        approx::assert_abs_diff_eq!(level, 0.9f64.powi(5), epsilon = 1e-12);
        for _ in 0..50 {
            level = a.next_level(level, 0.0);
        }
        assert_eq!(level, 0.2);
        // 10 % error: equilibrium level g e / (1 − f) = 2.
        let mut level = 0.5;
        for _ in 0..50 {
            level = a.next_level(level, 0.1);
        }
        assert_eq!(level, 1.0);
        // 1 % error: equilibrium 0.2.
        let mut level = 1.0;
        for _ in 0..200 {
            level = a.next_level(level, 0.01);
        }
        approx::assert_abs_diff_eq!(level, 0.2, epsilon = 1e-6);
        assert_eq!(a.next_level(0.5, f64::NAN), 0.45);
    }
}
