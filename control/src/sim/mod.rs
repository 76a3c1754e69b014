//! Simulated devices behind the [`Hardware`] trait: deterministic for a seed, time driven by the
//! `now_s` passed to [`Hardware::read`] (fixed ≤ 1 ms substeps).

pub mod adc;
pub mod assiston_plant;
/// The device–limb boundary, under its old path.
pub use crate::body;
pub mod drive;
pub mod faults;
pub use crate::device_gravity as gravity;
pub mod joint_plant;
/// The deterministic generator the simulator and the kinematics' sampling share.
pub use exoarm_kinematics::rng;
pub mod rrp3_plant;

use crate::device::{DeviceDescription, DeviceModel};
use crate::hardware::Hardware;
use crate::patient::{Patient, PatientParams};

pub use assiston_plant::{
    AssistOnArmParams, AssistOnArmSim, ElbowDriveParams, PassiveJointParams, RigidDriveParams,
    StopParams,
};
pub use body::{Body, BodyState, NoBody};
pub use drive::FrictionParams;
pub use gravity::{GravityParams, gravity_compensation_share};
pub use joint_plant::Oc5Sim;
pub use rrp3_plant::Rrp3PlantParams;

/// Longest integration substep of the AssistOn-Arm plant, s (1 kHz, the control rate).
pub const SUBSTEP_S: f64 = 1e-3;

/// Longest integration substep of the 5-DoF plant, s: its Lagrange dynamics (stiff coupling
/// through the overconstrained loop) need half the control period to keep the energy
/// balance of `tests/sim_oc5.rs`.
pub const OC5_SUBSTEP_S: f64 = 0.5e-3;

/// A gap this much (relative) longer than a whole number of substeps is that number: the
/// control period measured as `(t + 1 ms) − t` in floating point is a few ulps over 1 ms, and
/// must not become two half-length substeps on some ticks and one on others.
const SUBSTEP_ROUNDING: f64 = 1e-9;

/// A read that would need more substeps than this skips the excess time instead of stalling the
/// caller (10 s of simulated time).
pub const MAX_SUBSTEPS_PER_READ: usize = 10_000;

/// What the drives of a simulated device do in a substep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveState {
    /// Powered: the motors apply the commanded torques.
    On,
    /// Off, the windings shorted (dynamic braking); the holding brakes not yet gripping.
    Off,
    /// Off, and the holding brakes grip (where fitted).
    Braked,
}

/// When the drives went off, and so what they do at `t_s` (the brakes grip
/// `brake_engage_s` later).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct DriveOffTimer {
    off_since_s: Option<f64>,
}

impl DriveOffTimer {
    /// Notes whether the drives are `enabled` at `t_s` (call once per substep).
    pub(crate) fn update(&mut self, t_s: f64, enabled: bool) {
        if enabled {
            self.off_since_s = None;
        } else {
            self.off_since_s.get_or_insert(t_s);
        }
    }

    /// What a drive whose brake grips `brake_engage_s` after power-off does at `t_s`.
    pub(crate) fn state(&self, t_s: f64, brake_engage_s: f64) -> DriveState {
        match self.off_since_s {
            None => DriveState::On,
            Some(since) if t_s - since >= brake_engage_s => DriveState::Braked,
            Some(_) => DriveState::Off,
        }
    }
}

/// A simulated device of `model`, with sensor noise seeded by `seed`.
pub fn simulated_hardware(model: DeviceModel, seed: u64) -> Box<dyn Hardware + Send> {
    match model {
        DeviceModel::AssistOnArm => Box::new(AssistOnArmSim::new(seed)),
        DeviceModel::Overconstrained5Dof => Box::new(Oc5Sim::new(seed)),
    }
}

/// A simulated device of `model` with `body` strapped in (headless simulation with a patient).
pub fn simulated_hardware_with_body(
    model: DeviceModel,
    seed: u64,
    body: Box<dyn Body + Send>,
) -> Box<dyn Hardware + Send> {
    match model {
        DeviceModel::AssistOnArm => Box::new(AssistOnArmSim::new(seed).with_body(body)),
        DeviceModel::Overconstrained5Dof => Box::new(Oc5Sim::new(seed).with_body(body)),
    }
}

/// A simulated device of `description`'s model with a simulated patient strapped in; on
/// AssistOn-Arm the gravity-compensation springs are preloaded for the patient's arm (as a
/// therapist sets them when fitting the device).
pub fn simulated_patient_hardware(
    description: &DeviceDescription,
    params: PatientParams,
    seed: u64,
) -> Box<dyn Hardware + Send> {
    let arm_mass_kg = params.segments.arm_mass_kg();
    let body = Box::new(Patient::new(description, params, seed));
    match description.model {
        DeviceModel::AssistOnArm => {
            let mut device = AssistOnArmParams::default();
            device.gravity.preload_arm_mass_kg = arm_mass_kg;
            Box::new(AssistOnArmSim::with_device_params(device, seed).with_body(body))
        }
        DeviceModel::Overconstrained5Dof => Box::new(Oc5Sim::new(seed).with_body(body)),
    }
}

/// Number of substeps of at most `max_substep_s` (within [`SUBSTEP_ROUNDING`]) and their
/// length to cover `gap_s`.
pub(crate) fn substeps(gap_s: f64, max_substep_s: f64) -> (usize, f64) {
    if gap_s.is_nan() || gap_s <= 0.0 || !gap_s.is_finite() {
        return (0, 0.0);
    }
    let n = ((gap_s / max_substep_s - SUBSTEP_ROUNDING).ceil() as usize).max(1);
    if n > MAX_SUBSTEPS_PER_READ {
        (MAX_SUBSTEPS_PER_READ, max_substep_s)
    } else {
        (n, gap_s / n as f64)
    }
}

/// Rounds `value_rad` to the encoder grid of `counts_per_rev`.
pub(crate) fn quantize_angle(value_rad: f64, counts_per_rev: f64) -> f64 {
    let step = 2.0 * core::f64::consts::PI / counts_per_rev;
    round(value_rad / step) * step
}

/// `f64::round` (half away from zero), bit for bit, without its library call: on the baseline
/// x86-64 target (no SSE4.1 `roundsd`) `round` is a software routine of a few dozen
/// instructions, and every encoder channel of every sensor read goes through it. Truncation
/// by the hardware conversion to `i64` is exact below 2⁵² (where every `f64` with a
/// fraction lies), so is `x − trunc(x)`; `copysign` keeps `round`'s signed zeros
/// (`round(−0.3) = −0.0`). NaN, infinities and integers from 2⁵² on are returned as they are,
/// as `round` does.
#[inline]
pub(crate) fn round(x: f64) -> f64 {
    const INTEGRAL_FROM: f64 = 4_503_599_627_370_496.0; // 2^52
    if x.abs() < INTEGRAL_FROM {
        let t = x as i64 as f64;
        let fraction = x - t;
        let r = if fraction >= 0.5 {
            t + 1.0
        } else if fraction <= -0.5 {
            t - 1.0
        } else {
            t
        };
        r.copysign(x)
    } else {
        x
    }
}

/// Smooth Coulomb + viscous friction torque opposing `velocity`: `tanh` instead of `sign` so the
/// explicit integrator does not chatter around zero velocity.
pub(crate) fn friction(velocity: f64, viscous: f64, coulomb: f64, smoothing_velocity: f64) -> f64 {
    -(viscous * velocity + coulomb * (velocity / smoothing_velocity).tanh())
}

#[cfg(test)]
mod tests {
    #[test]
    fn round_is_f64_round_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            0.5000000000000001,
            4503599627370495.5,
            -4503599627370495.5,
            4503599627370496.0,
            4503599627370497.0,
            2251799813685247.5,
            -2251799813685247.5,
            1e300,
            -1e300,
            5e-324,
            -5e-324,
            f64::MIN_POSITIVE,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MAX,
            f64::MIN,
        ];
        let mut state = 0x9e37_79b9_7f4a_7c15_u64;
        for _ in 0..200_000 {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            // Random bit patterns (every exponent) and values near the halves of small
            // integers (encoder counts).
            values.push(f64::from_bits(state));
            let k = (state >> 11) as f64 / (1u64 << 53) as f64 * 4e6 - 2e6;
            values.push(k);
            values.push(k.trunc() + 0.5);
            values.push(f64::from_bits((k.trunc() + 0.5).to_bits() + 1));
            values.push(f64::from_bits((k.trunc() + 0.5).to_bits() - 1));
        }
        for x in values {
            let (a, b) = (super::round(x), x.round());
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{x:e}: {a:e} vs {b:e}"
            );
        }
    }

    use super::*;

    #[test]
    fn substeps_cover_the_gap() {
        let (n, h) = substeps(0.0035, SUBSTEP_S);
        assert_eq!(n, 4);
        approx::assert_abs_diff_eq!(n as f64 * h, 0.0035, epsilon = 1e-15);
        assert_eq!(substeps(0.0035, OC5_SUBSTEP_S).0, 7);
        assert_eq!(substeps(-1.0, SUBSTEP_S).0, 0);
        assert_eq!(substeps(f64::NAN, SUBSTEP_S).0, 0);
        assert_eq!(substeps(1e6, SUBSTEP_S).0, MAX_SUBSTEPS_PER_READ);
    }

    #[test]
    fn a_control_period_with_rounding_error_is_one_substep_and_a_late_tick_two() {
        // 1 ms after 7.7 s of device time, as the headless run computes it.
        let t = 7.7_f64;
        let gap = (t + 1e-3) - t;
        assert!(gap > 1e-3, "the floating-point gap is a little over 1 ms");
        assert_eq!(substeps(gap, SUBSTEP_S), (1, gap));
        assert_eq!(substeps(gap, OC5_SUBSTEP_S).0, 2);
        assert_eq!(substeps(1.2e-3, SUBSTEP_S).0, 2);
    }

    #[test]
    fn quantization_step() {
        let step = 2.0 * core::f64::consts::PI / 220_000.0;
        let q = quantize_angle(1.0, 220_000.0);
        assert!((q - 1.0).abs() <= step / 2.0 + 1e-15);
        approx::assert_abs_diff_eq!((q / step).round() * step, q, epsilon = 1e-15);
    }
}
