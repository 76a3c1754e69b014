//! Oracle properties of the 3RRP kinematics (kinematics.md §1, "Oracle properties").

#![allow(clippy::needless_range_loop)] // arm index i runs over q, s and tips together

use approx::{assert_abs_diff_eq, assert_relative_eq};
use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::rrp3::{
    self, HOME_Q_RAD, Rrp3Geometry, TaskPose, forward, inverse, jacobian, manipulability,
};
use proptest::prelude::*;

/// Poses uniformly covering the workspace disc and the ±150° rotation range.
fn workspace_pose() -> impl Strategy<Value = TaskPose> {
    let g = Rrp3Geometry::default();
    (
        0.0..1.0f64,
        -std::f64::consts::PI..std::f64::consts::PI,
        g.theta_min_rad..g.theta_max_rad,
    )
        .prop_map(move |(u, phi, theta)| {
            let r = g.workspace_radius_m * u.sqrt();
            TaskPose {
                x_m: r * phi.cos(),
                z_m: r * phi.sin(),
                theta_rad: theta,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn fk_of_ik_is_identity(pose in workspace_pose()) {
        let g = Rrp3Geometry::default();
        let joints = inverse(&g, &pose).unwrap();
        let (back, s) = forward(&g, joints.q_rad).unwrap();
        prop_assert!((back.x_m - pose.x_m).abs() < 1e-9);
        prop_assert!((back.z_m - pose.z_m).abs() < 1e-9);
        prop_assert!((back.theta_rad - pose.theta_rad).abs() < 1e-9);
        for i in 0..3 {
            prop_assert!((s[i] - joints.s_m[i]).abs() < 1e-9);
            prop_assert!(s[i] > 0.0);
        }
    }

    #[test]
    fn ik_of_fk_is_identity(pose in workspace_pose()) {
        // q drawn from the reachable set (via IK of a workspace pose), then FK, then IK again.
        let g = Rrp3Geometry::default();
        let q = inverse(&g, &pose).unwrap().q_rad;
        let (p, _) = forward(&g, q).unwrap();
        let q_back = inverse(&g, &p).unwrap().q_rad;
        for i in 0..3 {
            prop_assert!((q_back[i] - q[i]).abs() < 1e-9, "arm {i}: {} vs {}", q_back[i], q[i]);
            prop_assert!(q[i] > HOME_Q_RAD[i] - std::f64::consts::PI);
            prop_assert!(q[i] <= HOME_Q_RAD[i] + std::f64::consts::PI);
        }
    }

    #[test]
    fn closure_holds_for_every_arm(pose in workspace_pose()) {
        let g = Rrp3Geometry::default();
        let j = inverse(&g, &pose).unwrap();
        for i in 0..3 {
            let a = pose.theta_rad + rrp3::PRONG_ANGLES_RAD[i];
            let tip = (g.arm_lengths_m[i] * j.q_rad[i].cos(), g.arm_lengths_m[i] * j.q_rad[i].sin());
            let via_prong = (pose.x_m + j.s_m[i] * a.cos(), pose.z_m + j.s_m[i] * a.sin());
            prop_assert!((tip.0 - via_prong.0).abs() < 1e-9);
            prop_assert!((tip.1 - via_prong.1).abs() < 1e-9);
        }
    }

    #[test]
    fn jacobian_matches_central_differences(pose in workspace_pose()) {
        let g = Rrp3Geometry::default();
        let q = inverse(&g, &pose).unwrap().q_rad;
        let j = jacobian(&g, &pose).unwrap();
        let h = 1e-6;
        for c in 0..3 {
            let mut qp = q;
            let mut qm = q;
            qp[c] += h;
            qm[c] -= h;
            let (pp, _) = forward(&g, qp).unwrap();
            let (pm, _) = forward(&g, qm).unwrap();
            let fd = [
                (pp.x_m - pm.x_m) / (2.0 * h),
                (pp.z_m - pm.z_m) / (2.0 * h),
                rrp3::wrap_pi(pp.theta_rad - pm.theta_rad) / (2.0 * h),
            ];
            // Relative to the column scale: entries can be ~0, so compare against the largest one.
            let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-3);
            for r in 0..3 {
                prop_assert!(
                    (j[(r, c)] - fd[r]).abs() <= 1e-6 * scale,
                    "J[{r},{c}] = {} vs FD {}", j[(r, c)], fd[r]
                );
            }
        }
    }

    #[test]
    fn forward_never_returns_nan(q0 in -10.0..10.0f64, q1 in -10.0..10.0f64, q2 in -10.0..10.0f64) {
        let g = Rrp3Geometry::default();
        if let Ok((p, s)) = forward(&g, [q0, q1, q2]) {
            prop_assert!(p.x_m.is_finite() && p.z_m.is_finite() && p.theta_rad.is_finite());
            prop_assert!(s.iter().all(|v| v.is_finite() && *v > 0.0));
        }
    }
}

#[test]
fn home_jacobian_theta_row_and_inverse_kinematics() {
    let g = Rrp3Geometry::default();
    let joints = inverse(&g, &TaskPose::HOME).unwrap();
    assert_relative_eq!(joints.q_rad[0], std::f64::consts::PI / 3.0, epsilon = 1e-12);
    assert_relative_eq!(joints.q_rad[1], std::f64::consts::PI, epsilon = 1e-12);
    assert_relative_eq!(
        joints.q_rad[2],
        5.0 * std::f64::consts::PI / 3.0,
        epsilon = 1e-12
    );
    let j = jacobian(&g, &TaskPose::HOME).unwrap();
    for c in 0..3 {
        assert_abs_diff_eq!(j[(2, c)], 1.0 / 3.0, epsilon = 1e-12);
    }
}

#[test]
fn outside_the_disc_is_outside_workspace() {
    let g = Rrp3Geometry::default();
    let pose = TaskPose {
        x_m: 0.0,
        z_m: -0.1201,
        theta_rad: 0.0,
    };
    match inverse(&g, &pose) {
        Err(KinematicsError::OutsideWorkspace { max, .. }) => {
            assert_abs_diff_eq!(max, 0.12, epsilon = 1e-15)
        }
        other => panic!("expected OutsideWorkspace, got {other:?}"),
    }
}

#[test]
fn nan_is_non_finite() {
    let g = Rrp3Geometry::default();
    let pose = TaskPose {
        x_m: f64::NAN,
        z_m: 0.0,
        theta_rad: 0.0,
    };
    assert_eq!(
        inverse(&g, &pose),
        Err(KinematicsError::NonFinite { field: "x_m" })
    );
    assert_eq!(
        forward(&g, [f64::NAN, 0.0, 0.0]).unwrap_err(),
        KinematicsError::NonFinite { field: "q_rad[0]" }
    );
}

/// 000 §4.2: normalised manipulability stays within 25 % of its maximum over the disc and is
/// unchanged by the end-effector rotation.
#[test]
fn manipulability_ratio_over_the_disc() {
    let g = Rrp3Geometry::default();
    let step = 0.004;
    let n = (g.workspace_radius_m / step).round() as i32;
    let mut per_theta = Vec::new();
    for theta_deg in [0.0f64, 30.0, 60.0, 90.0, 120.0] {
        let mut values = Vec::new();
        for ix in -n..=n {
            for iz in -n..=n {
                let (x, z) = (ix as f64 * step, iz as f64 * step);
                if x.hypot(z) > g.workspace_radius_m {
                    continue;
                }
                let pose = TaskPose {
                    x_m: x,
                    z_m: z,
                    theta_rad: theta_deg.to_radians(),
                };
                values.push(manipulability(&jacobian(&g, &pose).unwrap()));
            }
        }
        per_theta.push(values);
    }
    let global_max = per_theta.iter().flatten().fold(0.0f64, |m, v| m.max(*v));
    for (k, values) in per_theta.iter().enumerate() {
        let min_ratio = values.iter().fold(f64::INFINITY, |m, v| m.min(*v)) / global_max;
        println!("theta #{k}: min |det J| / max = {min_ratio:.4}");
        assert!(min_ratio >= 0.75, "theta #{k}: min ratio {min_ratio}");
    }
    // Rotation invariance: the maximum is the same at every theta.
    for values in &per_theta {
        let max = values.iter().fold(0.0f64, |m, v| m.max(*v));
        assert_relative_eq!(max, global_max, max_relative = 1e-9);
    }
}
