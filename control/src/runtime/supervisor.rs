//! Safety supervisor checks run inside every tick (allocation-free): sensor sanity, DoF ranges,
//! speeds and interaction forces, against the limit tables of one device. The watchdog
//! (`watchdog.rs`) runs them and decides the stop. A violation names the DoF or channel by its
//! index in [`Measured`] with the value and the limit; the host words it (the joint's
//! anatomical name, the screen's units), off the loop.

use crate::device::DeviceDescription;
use crate::hardware::SensorFrame;
use crate::safety::{Measured, Quantity, SafetyKind};
use crate::sample::{MAX_DOFS, MAX_FORCES};

/// A violated limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Violation {
    /// Which kind of limit.
    pub kind: SafetyKind,
    /// Human-readable detail (names the DoF or channel).
    pub detail: &'static str,
    /// The value that broke the limit, where the check measured one.
    pub measured: Option<Measured>,
}

impl Violation {
    /// A violation without a measured value (a state, not a reading: the bus, the clock).
    pub const fn unmeasured(kind: SafetyKind, detail: &'static str) -> Self {
        Self {
            kind,
            detail,
            measured: None,
        }
    }
}

fn measured(quantity: Quantity, value: f64, limit: f64) -> Option<Measured> {
    Some(Measured {
        quantity,
        value,
        limit,
    })
}

/// An encoder reading may change by at most this many times the DoF's speed limit × the
/// period in one tick; more is a glitch, not motion (the velocity limit stops real motion
/// long before). Dimensionless, typical 5–20.
pub const ENCODER_JUMP_FACTOR: f64 = 10.0;
/// Smallest jump threshold whatever the period, m and rad (well above one encoder count).
pub const ENCODER_JUMP_FLOOR_M: f64 = 0.002;
/// Same for rotational DoFs, rad.
pub const ENCODER_JUMP_FLOOR_RAD: f64 = 0.01;

/// While homing, a translational DoF may lag its reference by this much before the supervisor
/// gives up, m.
pub const HOMING_TRACKING_LIMIT_M: f64 = 0.02;
/// Same for rotational DoFs, rad.
pub const HOMING_TRACKING_LIMIT_RAD: f64 = 0.2;

/// Pre-computed limit tables for one device.
#[derive(Debug, Clone, Copy)]
pub struct Supervisor {
    count: usize,
    force_count: usize,
    min: [f64; MAX_DOFS],
    max: [f64; MAX_DOFS],
    is_angle: [bool; MAX_DOFS],
    derived: [bool; MAX_DOFS],
    /// Measured-only DoFs (moved by the patient, not the device).
    measured: [bool; MAX_DOFS],
    gh_xz: Option<(usize, usize)>,
    /// Per force channel, the magnitude at which it saturates.
    full_scale: [f64; MAX_FORCES],
    interaction_force: Option<(usize, usize, f64)>,
    interaction_torque: Option<(usize, f64)>,
    max_translation_speed_m_per_s: f64,
    max_rotation_speed_rad_per_s: f64,
    rest_speed_m_per_s: f64,
    rest_speed_rad_per_s: f64,
}

impl Supervisor {
    /// Tables for `d`.
    pub fn new(d: &DeviceDescription) -> Self {
        let count = d.dofs.len().min(MAX_DOFS);
        let mut s = Self {
            count,
            force_count: d.force_channels.len().min(MAX_FORCES),
            min: [0.0; MAX_DOFS],
            max: [0.0; MAX_DOFS],
            is_angle: [false; MAX_DOFS],
            derived: [false; MAX_DOFS],
            measured: [false; MAX_DOFS],
            gh_xz: None,
            full_scale: [f64::INFINITY; MAX_FORCES],
            interaction_force: None,
            interaction_torque: None,
            max_translation_speed_m_per_s: d
                .limits
                .max_translation_speed_m_per_s
                .unwrap_or(f64::INFINITY),
            max_rotation_speed_rad_per_s: d.limits.max_rotation_speed_rad_per_s,
            rest_speed_m_per_s: d.limits.rest_speed_m_per_s,
            rest_speed_rad_per_s: d.limits.rest_speed_rad_per_s,
        };
        for (i, spec) in d.dofs.iter().take(count).enumerate() {
            s.is_angle[i] = spec.unit == "rad";
            s.measured[i] = matches!(spec.kind, crate::device::DofKind::Measured);
            let margin = if s.is_angle[i] {
                d.limits.position_margin_rad
            } else {
                d.limits.position_margin_m
            };
            s.min[i] = spec.min - margin;
            s.max[i] = spec.max + margin;
            s.derived[i] = d.is_derived(i);
        }
        for (f, spec) in s.full_scale.iter_mut().zip(d.force_channels) {
            *f = spec.full_scale;
        }
        if let (Some(x), Some(z)) = (d.dof_index("gh_x_m"), d.dof_index("gh_z_m")) {
            s.gh_xz = Some((x, z));
        }
        if let (Some(fx), Some(fz), Some(limit)) = (
            d.force_index("ee_fx_n"),
            d.force_index("ee_fz_n"),
            d.limits.interaction_force_limit_n,
        ) {
            s.interaction_force = Some((fx, fz, limit));
        }
        if let (Some(ty), Some(limit)) = (
            d.force_index("ee_ty_nm"),
            d.limits.interaction_torque_limit_nm,
        ) {
            s.interaction_torque = Some((ty, limit));
        }
        s
    }

    /// Whether DoF `i` is an angle.
    pub fn is_angle(&self, i: usize) -> bool {
        self.is_angle[i]
    }

    /// `rad` for an angular DoF `i`, `m` for a translational one (a limit in its unit).
    pub fn by_unit(&self, i: usize, rad: f64, m: f64) -> f64 {
        if self.is_angle[i] { rad } else { m }
    }

    /// Force channels of the interaction force sensor (x, z), if the device has one.
    pub fn interaction_channels(&self) -> Option<(usize, usize)> {
        self.interaction_force.map(|(x, z, _)| (x, z))
    }

    /// The frame is usable: flagged valid, and every non-derived position and every force
    /// channel finite.
    pub fn sensors_ok(&self, frame: &SensorFrame) -> bool {
        frame.valid
            && (0..self.count).all(|i| self.derived[i] || frame.position[i].is_finite())
            && frame.force[..self.force_count]
                .iter()
                .all(|f| f.is_finite())
    }

    /// First DoF outside its range (with the margin of `Limits`).
    pub fn position(&self, position: &[f64; MAX_DOFS]) -> Option<Violation> {
        (0..self.count)
            .find(|&i| !(self.min[i]..=self.max[i]).contains(&position[i]))
            .map(|i| Violation {
                kind: SafetyKind::PositionLimit,
                detail: "a DoF is outside its allowed range",
                measured: measured(
                    Quantity::Position(i as u8),
                    position[i],
                    if position[i] < self.min[i] {
                        self.min[i]
                    } else {
                        self.max[i]
                    },
                ),
            })
    }

    /// First controlled DoF lagging its (homing) reference by more than the homing tolerance.
    pub fn tracking(
        &self,
        position: &[f64; MAX_DOFS],
        reference: &[f64; MAX_DOFS],
        dofs: &[usize],
    ) -> Option<Violation> {
        first_over(
            dofs.iter().copied(),
            |i| {
                let lag = if reference[i].is_finite() {
                    (position[i] - reference[i]).abs()
                } else {
                    f64::NAN
                };
                (
                    lag,
                    self.by_unit(i, HOMING_TRACKING_LIMIT_RAD, HOMING_TRACKING_LIMIT_M),
                )
            },
            SafetyKind::PositionLimit,
            "a DoF does not follow the homing motion",
            Quantity::Tracking,
        )
    }

    /// A measured (non-derived) position that moved farther since the previous tick than
    /// [`ENCODER_JUMP_FACTOR`] × its speed limit × `dt_s` allows: an encoder glitch.
    pub fn encoder_jump(
        &self,
        previous: &[f64; MAX_DOFS],
        position: &[f64; MAX_DOFS],
        dt_s: f64,
    ) -> Option<Violation> {
        if dt_s.is_nan() || dt_s <= 0.0 {
            return None;
        }
        // The two limits (angles, translations) once per tick rather than per DoF: the same
        // expressions, so the same values.
        let angle_limit = (ENCODER_JUMP_FACTOR * self.max_rotation_speed_rad_per_s * dt_s)
            .max(ENCODER_JUMP_FLOOR_RAD);
        let translation_limit = (ENCODER_JUMP_FACTOR * self.max_translation_speed_m_per_s * dt_s)
            .max(ENCODER_JUMP_FLOOR_M);
        first_over(
            (0..self.count).filter(|&i| {
                !self.derived[i] && previous[i].is_finite() && position[i].is_finite()
            }),
            |i| {
                (
                    (position[i] - previous[i]).abs(),
                    self.by_unit(i, angle_limit, translation_limit),
                )
            },
            SafetyKind::SensorFault,
            "an encoder jumped (farther in one tick than the device can move)",
            Quantity::EncoderStep,
        )
    }

    /// First DoF over its speed limit (the GH translation counts as one 2-D speed).
    pub fn velocity(&self, velocity: &[f64; MAX_DOFS]) -> Option<Violation> {
        if let Some((x, z)) = self.gh_xz
            && let Some(v) = planar_over(
                (velocity[x], velocity[z]),
                self.max_translation_speed_m_per_s,
                SafetyKind::VelocityLimit,
                "GH translation faster than its speed limit",
                Quantity::GhSpeed,
            )
        {
            return Some(v);
        }
        // The device limits the speed of what it drives; measured-only DoFs (forearm, wrist,
        // passive sliders) move at the patient's own speed.
        first_over(
            (0..self.count).filter(|&i| !self.measured[i]),
            |i| {
                (
                    velocity[i].abs(),
                    self.by_unit(
                        i,
                        self.max_rotation_speed_rad_per_s,
                        self.max_translation_speed_m_per_s,
                    ),
                )
            },
            SafetyKind::VelocityLimit,
            "a DoF moves faster than its speed limit",
            Quantity::Speed,
        )
    }

    /// Interaction force and torque against the device limits; `lowered_force_limit_n`
    /// (a therapist's prescription for this exercise) can only lower the force limit.
    pub fn force(
        &self,
        force: &[f64; MAX_FORCES],
        lowered_force_limit_n: Option<f64>,
    ) -> Option<Violation> {
        if let Some((fx, fz, limit)) = self.interaction_force {
            let limit = lowered_force_limit_n.map_or(limit, |l| l.min(limit));
            if let Some(v) = planar_over(
                (force[fx], force[fz]),
                limit,
                SafetyKind::ForceLimit,
                "interaction force at the shoulder above its limit",
                Quantity::InteractionForce,
            ) {
                return Some(v);
            }
        }
        if let Some((ty, limit)) = self.interaction_torque
            && force[ty].abs() > limit
        {
            return Some(Violation {
                kind: SafetyKind::ForceLimit,
                detail: "interaction torque at the shoulder above its limit",
                measured: measured(Quantity::InteractionTorque, force[ty].abs(), limit),
            });
        }
        None
    }

    /// A force/torque channel reading at (or beyond) its full scale: the true value is
    /// unknown, so the interaction can no longer be supervised.
    pub fn saturation(&self, force: &[f64; MAX_FORCES]) -> Option<Violation> {
        force
            .iter()
            .zip(&self.full_scale)
            .take(self.force_count)
            .position(|(f, full)| f.abs() >= *full)
            .map(|c| Violation {
                kind: SafetyKind::SensorFault,
                detail: "a force/torque sensor is saturated (reading at its full scale)",
                measured: measured(
                    Quantity::ForceChannel(c as u8),
                    force[c].abs(),
                    self.full_scale[c],
                ),
            })
    }

    /// Every DoF slower than the rest speeds of `Limits`.
    pub fn at_rest(&self, velocity: &[f64; MAX_DOFS]) -> bool {
        (0..self.count).all(|i| {
            let limit = self.by_unit(i, self.rest_speed_rad_per_s, self.rest_speed_m_per_s);
            velocity[i].abs() < limit
        })
    }
}

/// The first of `dofs` whose measured value is over its limit (`value_and_limit`, in the
/// DoF's unit; a NaN value is never over), as a violation naming the DoF by its index.
#[inline]
fn first_over(
    mut dofs: impl Iterator<Item = usize>,
    value_and_limit: impl Fn(usize) -> (f64, f64),
    kind: SafetyKind,
    detail: &'static str,
    quantity: fn(u8) -> Quantity,
) -> Option<Violation> {
    dofs.find_map(|i| {
        let (value, limit) = value_and_limit(i);
        (value > limit).then(|| Violation {
            kind,
            detail,
            measured: measured(quantity(i as u8), value, limit),
        })
    })
}

/// The magnitude of a planar quantity `(a, b)` over `limit`, as a violation.
#[inline]
fn planar_over(
    (a, b): (f64, f64),
    limit: f64,
    kind: SafetyKind,
    detail: &'static str,
    quantity: Quantity,
) -> Option<Violation> {
    exceeds_hypot(a, b, limit).then(|| Violation {
        kind,
        detail,
        measured: measured(quantity, a.hypot(b), limit),
    })
}

/// `a.hypot(b) > limit`, with the `hypot` (a slow libm routine) skipped where it cannot
/// decide: `hypot(a, b) <= √2 · max(|a|, |b|)`, so with `1.5 · max(|a|, |b|) < limit` (room
/// for far more than `hypot`'s sub-ulp error) it is below the limit. Same answer for every
/// input: NaN in `a` or `b` makes `max` take the other (and `hypot` gives NaN, not above the
/// limit, unless the other is infinite, which fails the fast test); a NaN `limit` fails it.
#[inline]
fn exceeds_hypot(a: f64, b: f64, limit: f64) -> bool {
    if 1.5 * a.abs().max(b.abs()) < limit {
        return false;
    }
    a.hypot(b) > limit
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::{DeviceModel, assiston};

    #[test]
    fn exceeds_hypot_is_hypot_above_the_limit() {
        let values = [
            0.0,
            -0.0,
            1e-300,
            0.3,
            -0.7,
            1.0,
            41.9,
            42.0,
            -59.99,
            60.0,
            60.000001,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
        ];
        for &a in &values {
            for &b in &values {
                for limit in [0.0, 0.25, 1.0, 60.0, f64::INFINITY, f64::NAN] {
                    assert_eq!(
                        exceeds_hypot(a, b, limit),
                        a.hypot(b) > limit,
                        "{a} {b} {limit}"
                    );
                }
            }
        }
        // Around the circle of radius 60 (the exact boundary decides by `hypot` itself).
        for k in 0..2000 {
            let phi = k as f64 * 1e-3;
            for r in [59.999999, 60.0, 60.000001] {
                let (a, b) = (r * phi.cos(), r * phi.sin());
                assert_eq!(exceeds_hypot(a, b, 60.0), a.hypot(b) > 60.0);
            }
        }
    }

    #[test]
    fn violations_carry_the_dof_index_and_values() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let s = Supervisor::new(&d);
        let mut p = [0.0; MAX_DOFS];
        p[..d.home.len()].copy_from_slice(d.home);
        assert_eq!(s.position(&p), None);
        p[assiston::GH_Z] = -0.056;
        let m = s.position(&p).unwrap().measured.unwrap();
        assert_eq!(m.quantity, Quantity::Position(assiston::GH_Z as u8));
        approx::assert_abs_diff_eq!(m.value, -0.056, epsilon = 1e-12);
        // The range's lower edge less the 5 mm margin.
        approx::assert_abs_diff_eq!(m.limit, d.dofs[assiston::GH_Z].min - 0.005, epsilon = 1e-12);
        p[assiston::GH_Z] = -0.054; // within the 5 mm margin
        assert_eq!(s.position(&p), None);
        let mut v = [0.0; MAX_DOFS];
        v[assiston::GH_X] = 0.25;
        v[assiston::GH_Z] = 0.25;
        assert_eq!(s.velocity(&v).unwrap().kind, SafetyKind::VelocityLimit);
        let mut v = [0.0; MAX_DOFS];
        v[assiston::ELBOW] = 3.5;
        let m = s.velocity(&v).unwrap().measured.unwrap();
        assert_eq!(m.quantity, Quantity::Speed(assiston::ELBOW as u8));
        approx::assert_abs_diff_eq!(m.limit, 3.0, epsilon = 1e-12);
        let mut f = [0.0; MAX_FORCES];
        f[assiston::EE_FX] = 61.0;
        assert_eq!(s.force(&f, None).unwrap().kind, SafetyKind::ForceLimit);
    }
}
