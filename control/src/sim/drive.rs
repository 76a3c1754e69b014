//! Joint-level building blocks of the simulated drives: stick–slip friction, the torque of an
//! actuator, end stops, the backlash dead band. Everything here is plain arithmetic on `f64`
//! (no allocation), so the plants can call it inside their substeps.

/// Friction of one joint, expressed on its joint side (N·m and rad, or N and m for sliders).
///
/// Model (Karnopp-style stiction state machine with a Stribeck curve, allocation-free):
///
/// * **stuck** (`v == 0`): the joint stays put while the net applied load `|tau| ≤ static`;
///   the friction then balances the load exactly. Above `static` it breaks away, opposed by
///   the static level.
/// * **slipping**: `f = −(kinetic + (static − kinetic)·exp(−(v/v_s)²))·sign(v) − viscous·v`.
///   If friction alone would reverse the velocity within a substep, the joint sticks (`v = 0`)
///   — this is what makes `static > kinetic` produce stick–slip, and it only ever removes
///   kinetic energy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrictionParams {
    /// Breakaway (static) friction, N·m or N.
    pub static_nm: f64,
    /// Kinetic (Coulomb) friction while sliding, N·m or N (≤ `static_nm`).
    pub kinetic_nm: f64,
    /// Stribeck velocity: the friction falls from static to kinetic over about this speed,
    /// rad/s or m/s.
    pub stribeck_rad_per_s: f64,
    /// Viscous friction, N·m·s/rad or N·s/m.
    pub viscous_nm_s_per_rad: f64,
}

impl FrictionParams {
    /// No friction at all (energy tests).
    pub const NONE: FrictionParams = FrictionParams {
        static_nm: 0.0,
        kinetic_nm: 0.0,
        stribeck_rad_per_s: 1.0,
        viscous_nm_s_per_rad: 0.0,
    };

    /// Friction level at sliding speed `v` (without viscous), N·m.
    pub fn coulomb_level(&self, v: f64) -> f64 {
        let vs = self.stribeck_rad_per_s.max(1e-9);
        self.kinetic_nm + (self.static_nm - self.kinetic_nm) * (-(v / vs) * (v / vs)).exp()
    }
}

impl FrictionParams {
    /// This friction plus what holds the axis with its drive off (`drives`): the shorted
    /// windings' damping once off, the brake's dry friction once it grips (it slips, like any
    /// dry friction, above its holding torque).
    pub fn with_power_off(
        &self,
        drives: super::DriveState,
        braking: &crate::device::PowerOffBraking,
    ) -> FrictionParams {
        let mut f = *self;
        if drives != super::DriveState::On {
            f.viscous_nm_s_per_rad += braking.dynamic_braking_nm_s_per_rad;
        }
        if drives == super::DriveState::Braked {
            f.static_nm += braking.holding_brake_nm;
            f.kinetic_nm += braking.holding_brake_nm;
        }
        f
    }
}

/// One semi-implicit Euler velocity update of a joint of `inertia` under the net non-friction
/// load `tau` with friction `f`: returns `(v_next, friction)`.
pub fn friction_step(v: f64, tau: f64, inertia: f64, h: f64, f: &FrictionParams) -> (f64, f64) {
    if v == 0.0 {
        if tau.abs() <= f.static_nm {
            return (0.0, -tau);
        }
        let fr = -f.static_nm * tau.signum();
        return (h * (tau + fr) / inertia, fr);
    }
    let s = v.signum();
    let fr = -f.coulomb_level(v) * s - f.viscous_nm_s_per_rad * v;
    let v_next = v + h * (tau + fr) / inertia;
    let v_free = v + h * tau / inertia;
    if v_next * s <= 0.0 && v_free * s > 0.0 {
        // Friction would reverse the motion: it stops the joint instead.
        return (0.0, -(inertia * v / h) - tau);
    }
    (v_next, fr)
}

/// Actuator torque after enable and saturation at the peak limit (non-finite commands → 0).
pub fn saturate(command: f64, enabled: bool, peak: f64) -> f64 {
    if enabled && command.is_finite() {
        command.clamp(-peak, peak)
    } else {
        0.0
    }
}

/// Mechanical end stop of a joint (stiff spring–damper outside `[lo, hi]`, push only).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EndStop {
    /// Lower stop, rad or m.
    pub lo: f64,
    /// Upper stop, rad or m.
    pub hi: f64,
    /// Stiffness, N·m/rad or N/m.
    pub stiffness: f64,
    /// Damping, N·m·s/rad or N·s/m.
    pub damping: f64,
}

impl EndStop {
    /// Restoring force at `q`, `v`.
    pub fn force(&self, q: f64, v: f64) -> f64 {
        if q < self.lo {
            (self.stiffness * (self.lo - q) - self.damping * v).max(0.0)
        } else if q > self.hi {
            -(self.stiffness * (q - self.hi) + self.damping * v).max(0.0)
        } else {
            0.0
        }
    }

    /// Potential energy of the stop spring, J.
    pub fn energy_j(&self, q: f64) -> f64 {
        let d = if q < self.lo {
            self.lo - q
        } else if q > self.hi {
            q - self.hi
        } else {
            0.0
        };
        0.5 * self.stiffness * d * d
    }
}

/// Dead band of width `width`: the cable stretch `x − clamp(x, −w/2, w/2)` (0 inside).
pub fn dead_band(x: f64, width: f64) -> f64 {
    let half = 0.5 * width;
    if x > half {
        x - half
    } else if x < -half {
        x + half
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: FrictionParams = FrictionParams {
        static_nm: 2.0,
        kinetic_nm: 1.0,
        stribeck_rad_per_s: 0.01,
        viscous_nm_s_per_rad: 0.0,
    };

    #[test]
    fn sticks_below_breakaway_and_slips_above() {
        assert_eq!(friction_step(0.0, 1.99, 0.1, 1e-3, &F), (0.0, -1.99));
        let (v, fr) = friction_step(0.0, 2.5, 0.1, 1e-3, &F);
        assert!((v - 0.5e-3 / 0.1).abs() < 1e-12 && fr == -2.0);
        // Sliding fast: kinetic level.
        let (_, fr) = friction_step(1.0, 0.0, 0.1, 1e-3, &F);
        assert!((fr + 1.0).abs() < 1e-9);
        // Slow and unloaded: friction stops it (no reversal).
        assert_eq!(friction_step(1e-3, 0.0, 0.1, 1e-3, &F).0, 0.0);
    }

    #[test]
    fn dead_band_and_stop() {
        assert_eq!(dead_band(0.004, 0.01), 0.0);
        assert!((dead_band(0.007, 0.01) - 0.002).abs() < 1e-15);
        assert!((dead_band(-0.007, 0.01) + 0.002).abs() < 1e-15);
        let s = EndStop {
            lo: -1.0,
            hi: 1.0,
            stiffness: 100.0,
            damping: 0.0,
        };
        assert_eq!(s.force(0.5, 3.0), 0.0);
        assert!((s.force(1.1, 0.0) + 10.0).abs() < 1e-9);
        assert!((s.energy_j(-1.1) - 0.5).abs() < 1e-9);
    }
}
