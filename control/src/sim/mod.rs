//! Simulated devices behind the [`Hardware`] trait: deterministic for a seed, time driven by the
//! `now_s` passed to [`Hardware::read`] (fixed ≤ 1 ms substeps).

pub mod assiston_plant;
pub mod body;
pub mod drive;
pub mod faults;
pub mod gravity;
pub mod joint_plant;
pub mod rng;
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

/// Integration substep, s (1 kHz, the control rate).
pub const SUBSTEP_S: f64 = 1e-3;

/// A read that would need more substeps than this skips the excess time instead of stalling the
/// caller (10 s of simulated time).
pub const MAX_SUBSTEPS_PER_READ: usize = 10_000;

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

/// Number of substeps and their length to cover `gap_s`.
pub(crate) fn substeps(gap_s: f64) -> (usize, f64) {
    if gap_s.is_nan() || gap_s <= 0.0 || !gap_s.is_finite() {
        return (0, 0.0);
    }
    let n = ((gap_s / SUBSTEP_S).ceil() as usize).max(1);
    if n > MAX_SUBSTEPS_PER_READ {
        (MAX_SUBSTEPS_PER_READ, SUBSTEP_S)
    } else {
        (n, gap_s / n as f64)
    }
}

/// Rounds `value_rad` to the encoder grid of `counts_per_rev`.
pub(crate) fn quantize_angle(value_rad: f64, counts_per_rev: f64) -> f64 {
    let step = 2.0 * core::f64::consts::PI / counts_per_rev;
    (value_rad / step).round() * step
}

/// Smooth Coulomb + viscous friction torque opposing `velocity`: `tanh` instead of `sign` so the
/// explicit integrator does not chatter around zero velocity.
pub(crate) fn friction(velocity: f64, viscous: f64, coulomb: f64, smoothing_velocity: f64) -> f64 {
    -(viscous * velocity + coulomb * (velocity / smoothing_velocity).tanh())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn substeps_cover_the_gap() {
        let (n, h) = substeps(0.0035);
        assert_eq!(n, 4);
        approx::assert_abs_diff_eq!(n as f64 * h, 0.0035, epsilon = 1e-15);
        assert_eq!(substeps(-1.0).0, 0);
        assert_eq!(substeps(f64::NAN).0, 0);
        assert_eq!(substeps(1e6).0, MAX_SUBSTEPS_PER_READ);
    }

    #[test]
    fn quantization_step() {
        let step = 2.0 * core::f64::consts::PI / 220_000.0;
        let q = quantize_angle(1.0, 220_000.0);
        assert!((q - 1.0).abs() <= step / 2.0 + 1e-15);
        approx::assert_abs_diff_eq!((q / step).round() * step, q, epsilon = 1e-15);
    }
}
