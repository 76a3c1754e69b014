//! Gain presets per device and situation. Damping is set from a damping ratio and the nominal
//! inertia (`DeviceDescription::dynamics`), so only stiffnesses are chosen here.

use super::mode_law::ModeLaw;
use super::{ImpedanceGains, TaskImpedanceGains};
use crate::device::{DeviceDescription, DofKind, assiston};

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

/// Hold of every joint-space actuated joint, N·m/rad (thesis experiments use 50–100). 50:
/// a limp 3.5 kg arm held 30° above the horizontal in the 5-DoF device sags by 10°, where
/// 20 N·m/rad let it fall 26° onto the range limit.
pub const JOINT_HOLD_STIFFNESS_NM_PER_RAD: f64 = 50.0;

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

/// Axis of `dof` in the 3RRP task law (0 = x, 1 = z, 2 = theta), if the device has a 3RRP
/// and `dof` is one of its task coordinates.
fn task_axis(description: &DeviceDescription, dof: usize) -> Option<usize> {
    description.geometry.rrp3?;
    match dof {
        assiston::GH_X => Some(0),
        assiston::GH_Z => Some(1),
        assiston::FLEXION => Some(2),
        _ => None,
    }
}

/// Sets stiffness `k` (N/m or N·m/rad) on `dof` — a 3RRP task axis or a joint — with damping
/// `d` (N·s/m or N·m·s/rad), or `2 ζ √(k m)` from the nominal inertia when `d` is `None`.
pub fn set_dof(
    gains: &mut ImpedanceGains,
    description: &DeviceDescription,
    dof: usize,
    k: f64,
    d: Option<f64>,
) {
    let critical = |m: f64| 2.0 * DAMPING_RATIO * (k.max(0.0) * m).sqrt();
    match task_axis(description, dof) {
        Some(axis) => {
            let m = description.dynamics.rrp3_task_inertia.unwrap_or([1.0; 3])[axis];
            let d = d.unwrap_or_else(|| critical(m));
            if axis == 2 {
                gains.task.stiffness_nm_per_rad = k;
                gains.task.damping_nm_s_per_rad = d;
            } else {
                gains.task.stiffness_n_per_m[axis] = k;
                gains.task.damping_n_s_per_m[axis] = d;
            }
        }
        None => {
            let d = d.unwrap_or_else(|| critical(description.dynamics.joint_inertia_kgm2[dof]));
            gains.joint_stiffness_nm_per_rad[dof] = k;
            gains.joint_damping_nm_s_per_rad[dof] = d;
        }
    }
}

/// Nominal inertia of `dof` (kg on a 3RRP translation, kg·m² otherwise), from the device
/// description.
pub fn inertia_of(description: &DeviceDescription, dof: usize) -> f64 {
    match task_axis(description, dof) {
        Some(axis) => description.dynamics.rrp3_task_inertia.unwrap_or([1.0; 3])[axis],
        None => description.dynamics.joint_inertia_kgm2[dof],
    }
}

/// Stiffness on `dof` (see [`set_dof`]).
pub fn stiffness_of(gains: &ImpedanceGains, description: &DeviceDescription, dof: usize) -> f64 {
    match task_axis(description, dof) {
        Some(2) => gains.task.stiffness_nm_per_rad,
        Some(axis) => gains.task.stiffness_n_per_m[axis],
        None => gains.joint_stiffness_nm_per_rad[dof],
    }
}

/// The running exercise's gains: `full` (the passive law) with the mode's law applied on the
/// `primary` DoFs at support `level` (assist-as-needed scales the stiffness by the level and
/// keeps the damping ratio; transparent zeroes both; resistive sets its own spring and
/// damper). Allocation-free.
pub fn with_mode(
    full: &ImpedanceGains,
    description: &DeviceDescription,
    primary: &[usize],
    law: &ModeLaw,
    level: f64,
) -> ImpedanceGains {
    let mut g = *full;
    for &dof in primary {
        match *law {
            ModeLaw::Impedance => {}
            ModeLaw::AssistAsNeeded(_) => {
                let k = stiffness_of(full, description, dof) * level.clamp(0.0, 1.0);
                set_dof(&mut g, description, dof, k, None);
            }
            ModeLaw::Transparent => set_dof(&mut g, description, dof, 0.0, Some(0.0)),
            ModeLaw::Resistive { stiffness, damping } => {
                set_dof(&mut g, description, dof, stiffness, Some(damping));
            }
        }
    }
    g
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
        // ζ = 0.8, m = 4.8 kg (the assembled device, horizontal): d = 1.6 √(2000·4.8)
        // = 156.8 N·s/m.
        approx::assert_abs_diff_eq!(
            g.task.damping_n_s_per_m[0],
            1.6 * (2000.0f64 * 4.8).sqrt(),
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
