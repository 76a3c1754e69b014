//! Impedance controllers (000 §5.2, Fig. 5.6: open-loop impedance control).
//!
//! * Task-space impedance for the 3RRP: `F = K (X_ref − X) + D (Ẋ_ref − Ẋ) + G`, mapped to the
//!   joint torques by `tau = Jᵀ F` (J = dX/dq, so power `tau·q̇ = F·Ẋ`; the thesis writes
//!   `T = J⁻ᵀ F` with its Jacobian defined the other way round).
//! * Joint-space impedance for single joints: `tau = k (q_ref − q) + d (q̇_ref − q̇)`.
//! * Saturation at the continuous torque limit.
//!
//! All functions are allocation-free and work on fixed-size values.

pub mod assist_as_needed;
pub mod mode_law;
pub mod presets;

use nalgebra::{Matrix3, Vector3};

use crate::sample::MAX_DOFS;

/// Gains of the 3RRP task-space impedance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskImpedanceGains {
    /// Translational stiffness (x, z), N/m. Typical 500 (transparent-ish) .. 40 000 (stiff);
    /// the thesis tracks a circle at 33 000 N/m (000 Ch. 5).
    pub stiffness_n_per_m: [f64; 2],
    /// Rotational stiffness about theta, N·m/rad. Typical 10 .. 100 (thesis: 50).
    pub stiffness_nm_per_rad: f64,
    /// Translational damping (x, z), N·s/m. Typical 2·ζ·√(k m), ζ ≈ 0.8, m ≈ 2 kg: 60 .. 500.
    pub damping_n_s_per_m: [f64; 2],
    /// Rotational damping, N·m·s/rad. Typical 1 .. 6.
    pub damping_nm_s_per_rad: f64,
    /// Gravity feed-forward along +z, N (weight of the moving end effector). 0 disables it.
    pub gravity_feedforward_n: f64,
}

impl TaskImpedanceGains {
    /// Zero gains (no force).
    pub const ZERO: TaskImpedanceGains = TaskImpedanceGains {
        stiffness_n_per_m: [0.0; 2],
        stiffness_nm_per_rad: 0.0,
        damping_n_s_per_m: [0.0; 2],
        damping_nm_s_per_rad: 0.0,
        gravity_feedforward_n: 0.0,
    };

    /// Gains with damping `2 ζ √(k m)` for the given stiffnesses and task inertia
    /// `[m_x kg, m_z kg, I_theta kg·m²]`.
    pub fn with_damping_ratio(
        stiffness_n_per_m: f64,
        stiffness_nm_per_rad: f64,
        task_inertia: [f64; 3],
        damping_ratio: f64,
        gravity_feedforward_n: f64,
    ) -> Self {
        let d = |k: f64, m: f64| 2.0 * damping_ratio * (k * m).sqrt();
        Self {
            stiffness_n_per_m: [stiffness_n_per_m; 2],
            stiffness_nm_per_rad,
            damping_n_s_per_m: [
                d(stiffness_n_per_m, task_inertia[0]),
                d(stiffness_n_per_m, task_inertia[1]),
            ],
            damping_nm_s_per_rad: d(stiffness_nm_per_rad, task_inertia[2]),
            gravity_feedforward_n,
        }
    }
}

/// Every gain the runtime applies in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceGains {
    /// 3RRP task-space gains (ignored on devices without a 3RRP).
    pub task: TaskImpedanceGains,
    /// Joint-space stiffness per DoF, N·m/rad (0 where not held in joint space).
    /// Typical 10 .. 100 (thesis: abduction 50, internal/external 100, elbow 85).
    pub joint_stiffness_nm_per_rad: [f64; MAX_DOFS],
    /// Joint-space damping per DoF, N·m·s/rad. Typical 2·ζ·√(k I): 0.5 .. 10.
    pub joint_damping_nm_s_per_rad: [f64; MAX_DOFS],
}

impl ImpedanceGains {
    /// Zero gains: the actuators produce no torque.
    pub const ZERO: ImpedanceGains = ImpedanceGains {
        task: TaskImpedanceGains::ZERO,
        joint_stiffness_nm_per_rad: [0.0; MAX_DOFS],
        joint_damping_nm_s_per_rad: [0.0; MAX_DOFS],
    };

    /// Component-wise larger stiffness and damping of `a` and `b` (gravity feed-forward of
    /// `a`): the firmer of two holds.
    pub fn firmer(a: &Self, b: &Self) -> Self {
        let mut out = *a;
        for i in 0..2 {
            out.task.stiffness_n_per_m[i] =
                a.task.stiffness_n_per_m[i].max(b.task.stiffness_n_per_m[i]);
            out.task.damping_n_s_per_m[i] =
                a.task.damping_n_s_per_m[i].max(b.task.damping_n_s_per_m[i]);
        }
        out.task.stiffness_nm_per_rad =
            a.task.stiffness_nm_per_rad.max(b.task.stiffness_nm_per_rad);
        out.task.damping_nm_s_per_rad =
            a.task.damping_nm_s_per_rad.max(b.task.damping_nm_s_per_rad);
        for i in 0..MAX_DOFS {
            out.joint_stiffness_nm_per_rad[i] =
                a.joint_stiffness_nm_per_rad[i].max(b.joint_stiffness_nm_per_rad[i]);
            out.joint_damping_nm_s_per_rad[i] =
                a.joint_damping_nm_s_per_rad[i].max(b.joint_damping_nm_s_per_rad[i]);
        }
        out
    }

    /// Component-wise `a + s (b − a)`, `s ∈ [0, 1]`: used to change gains smoothly.
    pub fn lerp(a: &Self, b: &Self, s: f64) -> Self {
        let l = |x: f64, y: f64| x + s * (y - x);
        let mut out = *a;
        for i in 0..2 {
            out.task.stiffness_n_per_m[i] =
                l(a.task.stiffness_n_per_m[i], b.task.stiffness_n_per_m[i]);
            out.task.damping_n_s_per_m[i] =
                l(a.task.damping_n_s_per_m[i], b.task.damping_n_s_per_m[i]);
        }
        out.task.stiffness_nm_per_rad = l(a.task.stiffness_nm_per_rad, b.task.stiffness_nm_per_rad);
        out.task.damping_nm_s_per_rad = l(a.task.damping_nm_s_per_rad, b.task.damping_nm_s_per_rad);
        out.task.gravity_feedforward_n =
            l(a.task.gravity_feedforward_n, b.task.gravity_feedforward_n);
        for i in 0..MAX_DOFS {
            out.joint_stiffness_nm_per_rad[i] = l(
                a.joint_stiffness_nm_per_rad[i],
                b.joint_stiffness_nm_per_rad[i],
            );
            out.joint_damping_nm_s_per_rad[i] = l(
                a.joint_damping_nm_s_per_rad[i],
                b.joint_damping_nm_s_per_rad[i],
            );
        }
        out
    }
}

/// Task-space impedance wrench `(F_x N, F_z N, T_theta N·m)`.
pub fn task_impedance_wrench(
    gains: &TaskImpedanceGains,
    reference: &Vector3<f64>,
    reference_velocity: &Vector3<f64>,
    pose: &Vector3<f64>,
    velocity: &Vector3<f64>,
) -> Vector3<f64> {
    let e = reference - pose;
    let e_dot = reference_velocity - velocity;
    Vector3::new(
        gains.stiffness_n_per_m[0] * e[0] + gains.damping_n_s_per_m[0] * e_dot[0],
        gains.stiffness_n_per_m[1] * e[1]
            + gains.damping_n_s_per_m[1] * e_dot[1]
            + gains.gravity_feedforward_n,
        gains.stiffness_nm_per_rad * e[2] + gains.damping_nm_s_per_rad * e_dot[2],
    )
}

/// Joint torques that produce `wrench` at the end effector: `tau = Jᵀ F`.
pub fn joint_torques_for_wrench(jacobian: &Matrix3<f64>, wrench: &Vector3<f64>) -> [f64; 3] {
    let tau = jacobian.transpose() * wrench;
    [tau[0], tau[1], tau[2]]
}

/// Joint-space impedance torque, N·m.
pub fn joint_impedance_torque(
    stiffness_nm_per_rad: f64,
    damping_nm_s_per_rad: f64,
    reference_rad: f64,
    reference_velocity_rad_per_s: f64,
    position_rad: f64,
    velocity_rad_per_s: f64,
) -> f64 {
    stiffness_nm_per_rad * (reference_rad - position_rad)
        + damping_nm_s_per_rad * (reference_velocity_rad_per_s - velocity_rad_per_s)
}

/// Scales `torques` uniformly so no entry exceeds its `limits` magnitude; returns whether it
/// had to. Uniform scaling keeps the direction of the task wrench (per-joint clipping would
/// rotate it and push the end effector sideways).
pub fn saturate_uniform<const N: usize>(torques: &mut [f64; N], limits: &[f64; N]) -> bool {
    let mut scale: f64 = 1.0;
    for i in 0..N {
        let t = torques[i].abs();
        if t > limits[i] {
            scale = scale.min(limits[i] / t);
        }
    }
    if scale < 1.0 {
        for t in torques.iter_mut() {
            *t *= scale;
        }
        true
    } else {
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn wrench_is_spring_damper_plus_gravity() {
        let g = TaskImpedanceGains {
            stiffness_n_per_m: [1000.0, 2000.0],
            stiffness_nm_per_rad: 50.0,
            damping_n_s_per_m: [10.0, 20.0],
            damping_nm_s_per_rad: 1.0,
            gravity_feedforward_n: 5.0,
        };
        let w = task_impedance_wrench(
            &g,
            &Vector3::new(0.01, 0.0, 0.1),
            &Vector3::new(0.0, 0.1, 0.0),
            &Vector3::zeros(),
            &Vector3::new(0.1, 0.0, 0.0),
        );
        assert_abs_diff_eq!(w[0], 10.0 - 1.0, epsilon = 1e-12);
        assert_abs_diff_eq!(w[1], 2.0 + 5.0, epsilon = 1e-12);
        assert_abs_diff_eq!(w[2], 5.0, epsilon = 1e-12);
    }

    #[test]
    fn saturation_keeps_direction() {
        let mut t = [30.0, -10.0, 5.0];
        assert!(saturate_uniform(&mut t, &[12.0; 3]));
        assert_abs_diff_eq!(t[0], 12.0, epsilon = 1e-12);
        assert_abs_diff_eq!(t[1], -4.0, epsilon = 1e-12);
        assert_abs_diff_eq!(t[2], 2.0, epsilon = 1e-12);
        let mut small = [1.0, 2.0];
        assert!(!saturate_uniform(&mut small, &[12.0; 2]));
        assert_eq!(small, [1.0, 2.0]);
    }

    #[test]
    fn jacobian_transpose_conserves_power() {
        let geometry = crate::kinematics::rrp3::Rrp3Geometry::default();
        let pose = crate::kinematics::rrp3::TaskPose {
            x_m: 0.03,
            z_m: -0.02,
            theta_rad: 0.4,
        };
        let j = crate::kinematics::rrp3::jacobian(&geometry, &pose).unwrap();
        let wrench = Vector3::new(3.0, -7.0, 0.5);
        let tau = joint_torques_for_wrench(&j, &wrench);
        let q_dot = Vector3::new(0.2, -0.1, 0.4);
        let x_dot = j * q_dot;
        assert_abs_diff_eq!(
            Vector3::from(tau).dot(&q_dot),
            wrench.dot(&x_dot),
            epsilon = 1e-12
        );
    }
}
