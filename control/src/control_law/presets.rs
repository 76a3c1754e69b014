//! Gain presets per device and situation. Damping is set from a damping ratio and the nominal
//! inertia (`DeviceDescription::dynamics`), so only stiffnesses are chosen here.

use super::{ImpedanceGains, TaskImpedanceGains};
use crate::device::{DeviceDescription, DofKind};

/// Damping ratio of every preset (dimensionless). 0.8: well damped without sluggish tracking,
/// and robust to the phase lag of the velocity filter.
pub const DAMPING_RATIO: f64 = 0.8;

/// Idle hold of the 3RRP translations, N/m. Gentle (a patient displaces it by 10 mm with 20 N)
/// yet well above the ~3.5 N Coulomb friction (≤ 2 mm hold error).
pub const IDLE_STIFFNESS_N_PER_M: f64 = 2000.0;

/// Idle hold of the 3RRP rotation, N·m/rad (≈ 2° hold error against 1 N·m friction).
pub const IDLE_STIFFNESS_NM_PER_RAD: f64 = 30.0;

/// Rotation held at theta = 0 during GH mobilisation, N·m/rad (000 Ch. 5: 50 N·m/rad).
pub const EXERCISE_STIFFNESS_NM_PER_RAD: f64 = 50.0;

/// Hold of every joint-space actuated joint, N·m/rad (gentle; thesis experiments use 50–100).
pub const JOINT_HOLD_STIFFNESS_NM_PER_RAD: f64 = 20.0;

fn with_task(description: &DeviceDescription, k_trans: f64, k_rot: f64) -> ImpedanceGains {
    let mut gains = ImpedanceGains::ZERO;
    if let Some(inertia) = description.dynamics.rrp3_task_inertia {
        gains.task = TaskImpedanceGains::with_damping_ratio(
            k_trans,
            k_rot,
            inertia,
            DAMPING_RATIO,
            description.dynamics.rrp3_gravity_load_n.unwrap_or(0.0),
        );
    }
    for a in description.limits.actuators {
        let i = a.dof_index;
        // The 3RRP arm joints are driven through the task-space law, not held one by one.
        if description.geometry.rrp3.is_some() && description.dofs[i].name.starts_with("rrp_q") {
            continue;
        }
        if description.dofs[i].kind != DofKind::Actuated {
            continue;
        }
        let inertia = description.dynamics.joint_inertia_kgm2[i];
        gains.joint_stiffness_nm_per_rad[i] = JOINT_HOLD_STIFFNESS_NM_PER_RAD;
        gains.joint_damping_nm_s_per_rad[i] =
            2.0 * DAMPING_RATIO * (JOINT_HOLD_STIFFNESS_NM_PER_RAD * inertia).sqrt();
    }
    gains
}

/// Gains of the idle hold at home.
pub fn idle(description: &DeviceDescription) -> ImpedanceGains {
    with_task(
        description,
        IDLE_STIFFNESS_N_PER_M,
        IDLE_STIFFNESS_NM_PER_RAD,
    )
}

/// Gains while an exercise runs with translational stiffness `stiffness_n_per_m`.
pub fn exercise(description: &DeviceDescription, stiffness_n_per_m: f64) -> ImpedanceGains {
    with_task(
        description,
        stiffness_n_per_m,
        EXERCISE_STIFFNESS_NM_PER_RAD,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::{DeviceModel, assiston, oc5};

    #[test]
    fn assiston_idle_holds_task_and_joints() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let g = idle(&d);
        assert_eq!(g.task.stiffness_n_per_m, [IDLE_STIFFNESS_N_PER_M; 2]);
        // ζ = 0.8, m = 2 kg: d = 1.6 √(2000·2) = 101.2 N·s/m.
        approx::assert_abs_diff_eq!(
            g.task.damping_n_s_per_m[0],
            1.6 * 4000f64.sqrt(),
            epsilon = 1e-9
        );
        assert!(g.joint_stiffness_nm_per_rad[assiston::ELBOW] > 0.0);
        assert_eq!(g.joint_stiffness_nm_per_rad[assiston::Q1], 0.0);
        assert_eq!(g.joint_stiffness_nm_per_rad[assiston::PRONATION], 0.0);
    }

    #[test]
    fn oc5_holds_every_joint() {
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        let g = idle(&d);
        for j in 0..oc5::DOF_COUNT {
            assert!(g.joint_stiffness_nm_per_rad[j] > 0.0);
        }
        assert_eq!(g.task, TaskImpedanceGains::ZERO);
    }
}
