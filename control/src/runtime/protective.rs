//! The protective stop (IEC 60204-1 category 2) as the runtime applies it: a critically
//! damped catch to rest where the limb is, then a hold with power on until the therapist
//! decides (lower to rest, release, or — after a deadman stop — resume).

use super::supervisor::Supervisor;
use crate::control_law::{ImpedanceGains, presets};
use crate::device::DeviceDescription;
use crate::patient::{SegmentParams, arm_added_inertia};
use crate::safety::{ProtectiveStopStatus, SafetyKind, StopCategory};
use crate::sample::MAX_DOFS;

/// The exercise's full-support gains are blended in over this time, s (short, so a
/// transparent or resistive exercise is caught at once; long enough that the torque does not
/// step).
pub const PROTECTIVE_CATCH_S: f64 = 0.02;
/// The catch holds the GH translations with this stiffness, N/m — raised to it from a softer
/// exercise (the idle hold's 2000 N/m yields 10 mm to the patient's own girdle after a shove)
/// and lowered to it from a stiffer one (20 N/mm with the assembled device's 4.8–6.5 kg rings
/// against the velocity filter and takes 224 ms to settle instead of 184 ms). Typical
/// 5000–15 000.
pub const PROTECTIVE_STIFFNESS_N_PER_M: f64 = 10_000.0;
/// The hold leads the position by at most this much on a translation, m.
pub const PROTECTIVE_MAX_LEAD_M: f64 = 0.005;
/// The hold leads the position by at most this much on a rotation, rad.
pub const PROTECTIVE_MAX_LEAD_RAD: f64 = 0.05;
/// The catch holds rotations at least this stiffly, N·m/rad (a limb held at 50 N·m/rad still
/// creeps at 3–5°/s towards its loaded equilibrium for a few hundred ms; typical 100–300).
pub const PROTECTIVE_STIFFNESS_NM_PER_RAD: f64 = 150.0;
/// Once at rest this long, the limb counts as held, s.
pub const PROTECTIVE_REST_S: f64 = 0.2;
/// The limb counts as held after this long at the latest (a spastic limb may never be quite
/// still; the hold goes on regardless), s.
pub const PROTECTIVE_TIMEOUT_S: f64 = 1.0;

/// A protective stop in progress.
#[derive(Debug, Clone, Copy)]
pub(super) struct ProtectiveStop {
    pub kind: SafetyKind,
    pub since_s: f64,
    rest_since_s: Option<f64>,
    /// `√(k/m)` of the catch per controlled DoF, rad/s (0: no lead).
    pub omega: [f64; MAX_DOFS],
    /// Decelerated: the limb is held.
    pub held: bool,
    /// The exercise is kept (a deadman stop) and may resume.
    pub resumable: bool,
}

impl ProtectiveStop {
    pub fn new(kind: SafetyKind, since_s: f64, omega: [f64; MAX_DOFS], resumable: bool) -> Self {
        Self {
            kind,
            since_s,
            rest_since_s: None,
            omega,
            held: false,
            resumable,
        }
    }

    /// As the host sees it.
    pub fn status(&self) -> ProtectiveStopStatus {
        ProtectiveStopStatus {
            kind: self.kind,
            category: StopCategory::Controlled,
            since_s: self.since_s,
            held: self.held,
            resumable: self.resumable,
        }
    }

    /// While the catch gains blend in (after the stop's own tick).
    pub fn catching(&self, now_s: f64) -> bool {
        now_s > self.since_s && now_s - self.since_s < PROTECTIVE_CATCH_S
    }

    /// Follows the limb's rest; true in the tick it comes to be held (at rest for
    /// [`PROTECTIVE_REST_S`], or [`PROTECTIVE_TIMEOUT_S`] after the stop).
    pub fn update(&mut self, now_s: f64, at_rest: bool) -> bool {
        if at_rest {
            self.rest_since_s.get_or_insert(now_s);
        } else {
            self.rest_since_s = None;
        }
        let rested = self
            .rest_since_s
            .is_some_and(|t| now_s - t >= PROTECTIVE_REST_S);
        if !self.held && (rested || now_s - self.since_s >= PROTECTIVE_TIMEOUT_S) {
            self.held = true;
            return true;
        }
        false
    }
}

/// The gains of the catch and their `ω = √(k/m)` per controlled DoF: at least the protective
/// stiffness whatever the mode did to the impedance (transparent, resistive), translations at
/// most [`PROTECTIVE_STIFFNESS_N_PER_M`], critically damped for the device *and* the nominal
/// arm's inertia at `position` — so the stop reaches rest within [`PROTECTIVE_REST_S`].
pub(super) fn catch_gains(
    description: &DeviceDescription,
    limits: &Supervisor,
    controlled: &[usize],
    exercise_gains: &ImpedanceGains,
    idle_gains: &ImpedanceGains,
    nominal_arm: &SegmentParams,
    position: &[f64; MAX_DOFS],
) -> (ImpedanceGains, [f64; MAX_DOFS]) {
    let mut floor = ImpedanceGains::ZERO;
    for &i in controlled {
        let k = if limits.is_angle(i) {
            PROTECTIVE_STIFFNESS_NM_PER_RAD
        } else {
            PROTECTIVE_STIFFNESS_N_PER_M
        };
        presets::set_dof(&mut floor, description, i, k, None);
    }
    let mut catch = ImpedanceGains::firmer(exercise_gains, &floor);
    catch.task.gravity_feedforward_n = idle_gains.task.gravity_feedforward_n;
    for k in catch.task.stiffness_n_per_m.iter_mut() {
        *k = k.min(PROTECTIVE_STIFFNESS_N_PER_M);
    }
    let mut arm_inertia = [0.0; MAX_DOFS];
    arm_added_inertia(description.model, nominal_arm, position, &mut arm_inertia);
    let mut omega = [0.0; MAX_DOFS];
    for &i in controlled {
        let k = presets::stiffness_of(&catch, description, i);
        let m = presets::inertia_of(description, i) + arm_inertia[i];
        presets::set_dof(
            &mut catch,
            description,
            i,
            k,
            Some(2.0 * (k.max(0.0) * m).sqrt()),
        );
        if k > 0.0 && m > 0.0 {
            omega[i] = (k / m).sqrt();
        }
    }
    (catch, omega)
}

/// Where to hold: where a critically damped stop from the current speed comes to rest,
/// `x + v/ω` — the limb then decelerates monotonically (speed `v e^{−ωt}`) instead of
/// overshooting a hold at `x` and swinging back — kept within the DoF's range (or where the
/// limb already is beyond it). `home` fills the DoFs not controlled.
pub(super) fn hold_pose(
    description: &DeviceDescription,
    limits: &Supervisor,
    controlled: &[usize],
    home: &[f64; MAX_DOFS],
    position: &[f64; MAX_DOFS],
    velocity: &[f64; MAX_DOFS],
    omega: &[f64; MAX_DOFS],
) -> [f64; MAX_DOFS] {
    let mut hold = *home;
    for &i in controlled {
        // The prediction ignores the limb's own braking (tissue, the girdle), so it is
        // capped: the catch never chases a far-off point.
        let cap = if limits.is_angle(i) {
            PROTECTIVE_MAX_LEAD_RAD
        } else {
            PROTECTIVE_MAX_LEAD_M
        };
        let lead = if omega[i] > 0.0 && velocity[i].is_finite() {
            (velocity[i] / omega[i]).clamp(-cap, cap)
        } else {
            0.0
        };
        let range = &description.dofs[i];
        hold[i] =
            (position[i] + lead).clamp(range.min.min(position[i]), range.max.max(position[i]));
    }
    hold
}
