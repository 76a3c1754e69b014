//! Oracle properties of the whole AssistOn-Arm chain (kinematics.md §4, "Oracle properties").

#![allow(clippy::needless_range_loop)] // column index i runs over q, limits and Jacobian together

use approx::assert_abs_diff_eq;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::arm::{
    self, ARM_JOINT_NAMES, ARM_JOINTS, ArmGeometry, ArmInverseOptions, ArmPose, alignment_ranges,
    forward, hand_workspace, home, inverse, jacobian, joint, joint_limits, log_so3, within_limits,
};
use exoarm_control::kinematics::rrp3::{self, Rrp3Geometry};
use exoarm_control::kinematics::schmidt::SchmidtGeometry;
use nalgebra::{Matrix3, Matrix4, Vector3, Vector4};
use proptest::prelude::*;

use std::f64::consts::{FRAC_PI_2, PI};

// ---------------------------------------------------------------------------------------------
// Independent homogeneous-transform model of the chain (module docs of `arm`), written out here
// with 4×4 matrices and without calling the crate.

fn rot(axis: usize, a: f64) -> Matrix4<f64> {
    let (s, c) = a.sin_cos();
    let mut m = Matrix4::identity();
    let (i, j) = match axis {
        0 => (1, 2),
        1 => (2, 0),
        _ => (0, 1),
    };
    m[(i, i)] = c;
    m[(i, j)] = -s;
    m[(j, i)] = s;
    m[(j, j)] = c;
    m
}

fn trans(x: f64, y: f64, z: f64) -> Matrix4<f64> {
    let mut m = Matrix4::identity();
    m[(0, 3)] = x;
    m[(1, 3)] = y;
    m[(2, 3)] = z;
    m
}

fn fk_by_hand(g: &ArmGeometry, q: &[f64; ARM_JOINTS]) -> Matrix4<f64> {
    let k = g.k_m;
    let abduction = rot(2, q[0]); // RP: Rz(alpha_1) ...
    let slider = trans(k[0], k[1] + g.slider_d1_m, k[2]); // ... and the slider d_1 along p_y
    let rrp3 = trans(q[1], 0.0, q[2]) * rot(1, -q[3]); // 3RRP: (x, z) in the plane, Ry(−theta)
    let humeral_axis = trans(0.0, k[3], 0.0);
    let ie = rot(2, q[4]); // R: Rz(alpha_2)
    let upper_arm = trans(k[4], k[5], -k[6]);
    let schmidt = trans(q[6], 0.0, q[7]) * rot(1, FRAC_PI_2 - q[5]); // translation in L, then elbow
    let forearm = trans(k[7], k[8], k[9]);
    let wrist = rot(0, q[8]) * rot(1, q[9] + FRAC_PI_2) * rot(0, q[10]);
    let handle = trans(k[10], k[11], k[12] + g.handle_d2_m);
    abduction * slider * rrp3 * humeral_axis * ie * upper_arm * schmidt * forearm * wrist * handle
}

/// A geometry with every offset and both sliders non-zero, so no term can hide behind a zero.
fn scrambled_geometry() -> ArmGeometry {
    ArmGeometry {
        k_m: [
            0.013, -0.11, 0.021, 0.093, 0.017, -0.075, 0.33, 0.26, 0.071, -0.019, 0.011, -0.014,
            0.065,
        ],
        slider_d1_m: 0.023,
        handle_d2_m: -0.012,
        ..ArmGeometry::default()
    }
}

fn in_limits() -> impl Strategy<Value = [f64; ARM_JOINTS]> {
    let g = ArmGeometry::default();
    prop::array::uniform11(0.0..1.0f64).prop_map(move |u| {
        let mut q = [0.0; ARM_JOINTS];
        for i in 0..ARM_JOINTS {
            let (lo, hi) = g.joint_limits[i];
            q[i] = lo + (hi - lo) * u[i];
        }
        // Into the Schmidt circle (the box corners are outside it).
        arm::project_to_limits(&g, &mut q);
        q
    })
}

fn position_and_rotation(m: &Matrix4<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    (
        m.fixed_view::<3, 1>(0, 3).into_owned(),
        m.fixed_view::<3, 3>(0, 0).into_owned(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1000))]

    #[test]
    fn fk_is_the_product_of_the_module_transforms(q in in_limits()) {
        for g in [ArmGeometry::default(), scrambled_geometry()] {
            let pose = forward(&g, &q).unwrap();
            let (p, r) = position_and_rotation(&fk_by_hand(&g, &q));
            prop_assert!((pose.position_m - p).amax() < 1e-12, "{} vs {}", pose.position_m, p);
            prop_assert!((pose.rotation - r).amax() < 1e-12);
            // The orientation is the module product of eq. (34) with the wrist module's own map.
            let h_r_j = exoarm_control::kinematics::wrist::rotation([q[8], q[9], q[10]]).unwrap();
            let b_r_h = r * h_r_j.transpose();
            prop_assert!((b_r_h.transpose() * b_r_h - Matrix3::identity()).amax() < 1e-12);
        }
    }

    #[test]
    fn jacobian_matches_central_differences(q in in_limits()) {
        for g in [ArmGeometry::default(), scrambled_geometry()] {
            let j = jacobian(&g, &q).unwrap();
            let h = 1e-6;
            for c in 0..ARM_JOINTS {
                let mut qp = q;
                let mut qm = q;
                qp[c] += h;
                qm[c] -= h;
                let (pp, pm) = (forward(&g, &qp).unwrap(), forward(&g, &qm).unwrap());
                let v = (pp.position_m - pm.position_m) / (2.0 * h);
                // omega = vee(R_dot R^T), in the base frame.
                let r = forward(&g, &q).unwrap().rotation;
                let r_dot = (pp.rotation - pm.rotation) / (2.0 * h);
                let w = exoarm_control::kinematics::wrist::vee(&(r_dot * r.transpose()));
                let scale = v.amax().max(w.amax()).max(1e-3);
                for row in 0..3 {
                    prop_assert!(
                        (j[(row, c)] - v[row]).abs() <= 1e-6 * scale,
                        "{}: v[{row}] = {} vs FD {}", ARM_JOINT_NAMES[c], j[(row, c)], v[row]
                    );
                    prop_assert!(
                        (j[(row + 3, c)] - w[row]).abs() <= 1e-6 * scale,
                        "{}: w[{row}] = {} vs FD {}", ARM_JOINT_NAMES[c], j[(row + 3, c)], w[row]
                    );
                }
            }
        }
    }

    #[test]
    fn inverse_round_trip_from_a_perturbed_seed(
        q in in_limits(),
        perturbation in prop::array::uniform11(-1.0..1.0f64),
    ) {
        let g = ArmGeometry::default();
        let target = forward(&g, &q).unwrap();
        // Seed: each column moved by up to 10 % of its range, then back inside the limits.
        let mut seed = q;
        for i in 0..ARM_JOINTS {
            let (lo, hi) = g.joint_limits[i];
            seed[i] += 0.1 * (hi - lo) * perturbation[i];
        }
        arm::project_to_limits(&g, &mut seed);
        let solved = inverse(&g, &target, &seed, &ArmInverseOptions::default()).unwrap();
        let back = forward(&g, &solved.joints).unwrap();
        prop_assert!((back.position_m - target.position_m).amax() < 1e-9);
        prop_assert!((back.rotation - target.rotation).amax() < 1e-9);
        prop_assert!(solved.residual <= 1e-10);
        prop_assert!(within_limits(&g, &solved.joints, 0.0), "{:?}", solved.joints);
    }

    #[test]
    fn inverse_respects_limits_for_unreachable_targets(q in in_limits(), dx in -0.3..0.3f64) {
        // A target pushed beyond the reachable set must fail without leaving the limits.
        let g = ArmGeometry::default();
        let mut target = forward(&g, &q).unwrap();
        target.position_m.x += 2.0 + dx;
        let options = ArmInverseOptions { max_iterations: 50, ..ArmInverseOptions::default() };
        match inverse(&g, &target, &q, &options) {
            Err(KinematicsError::DidNotConverge { iterations, residual }) => {
                prop_assert_eq!(iterations, 50);
                prop_assert!(residual.is_finite() && residual > 0.5);
            }
            other => prop_assert!(false, "expected DidNotConverge, got {other:?}"),
        }
    }

    #[test]
    fn forward_never_returns_nan(q in prop::array::uniform11(-10.0..10.0f64)) {
        let g = ArmGeometry::default();
        let pose = forward(&g, &q).unwrap();
        prop_assert!(pose.position_m.iter().chain(pose.rotation.iter()).all(|v| v.is_finite()));
        prop_assert!(jacobian(&g, &q).unwrap().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn inverse_solutions_stay_inside_limits_when_the_seed_is_outside() {
    let g = ArmGeometry::default();
    let q = home(&g);
    let target = forward(&g, &q).unwrap();
    let mut seed = q;
    seed[joint::ELBOW] = 3.0; // beyond 146°
    seed[joint::ELBOW_Y] = 0.05; // beyond the circle
    let solved = inverse(&g, &target, &seed, &ArmInverseOptions::default()).unwrap();
    assert!(within_limits(&g, &solved.joints, 0.0));
    assert!(solved.residual <= 1e-10);
}

#[test]
fn inverse_from_home_reaches_sampled_targets() {
    // The HTTP API seeds with home: targets anywhere in the sampled workspace must converge.
    let g = ArmGeometry::default();
    let mut rng = exoarm_control::sim::rng::SplitMix64::new(42);
    let mut worst_iterations = 0;
    let mut failures = 0;
    for _ in 0..200 {
        let mut q = [0.0; ARM_JOINTS];
        for i in 0..ARM_JOINTS {
            let (lo, hi) = g.joint_limits[i];
            q[i] = lo + (hi - lo) * rng.uniform();
        }
        arm::project_to_limits(&g, &mut q);
        let target = forward(&g, &q).unwrap();
        match inverse(&g, &target, &home(&g), &ArmInverseOptions::default()) {
            Ok(s) => {
                worst_iterations = worst_iterations.max(s.iterations);
                assert!(within_limits(&g, &s.joints, 0.0));
            }
            Err(_) => failures += 1,
        }
    }
    println!("from home: {failures} / 200 failed, worst {worst_iterations} iterations");
    assert!(failures <= 10, "{failures} of 200 targets failed from home");
}

#[test]
fn home_pose_and_known_values() {
    let g = ArmGeometry::default();
    let q = home(&g);
    assert_abs_diff_eq!(q[joint::ELBOW], FRAC_PI_2, epsilon = 1e-15);
    let pose = forward(&g, &q).unwrap();
    // Upper arm hangs 0.31 m, forearm points forward 0.255 m, grip 0.07 m further.
    assert_abs_diff_eq!(
        pose.position_m,
        Vector3::new(0.325, 0.0, -0.31),
        epsilon = 1e-12
    );
    // Elbow at 90°: forearm along +x; the handle frame is Ry(pi/2) (slider axis along the forearm).
    let expected = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0);
    assert!((pose.rotation - expected).amax() < 1e-15);
    // Elbow flexion raises the hand: d z / d alpha_3 = +forearm + grip at home... (axis −y).
    let j = jacobian(&g, &q).unwrap();
    assert_abs_diff_eq!(j[(2, joint::ELBOW)], 0.325, epsilon = 1e-12);
    assert_abs_diff_eq!(j[(4, joint::ELBOW)], -1.0, epsilon = 1e-15);
    // Shoulder flexion (CCW in x–z, axis −y through S) swings the hand forward and up.
    assert_abs_diff_eq!(j[(0, joint::FLEXION)], 0.31, epsilon = 1e-12);
    assert_abs_diff_eq!(j[(2, joint::FLEXION)], 0.325, epsilon = 1e-12);
}

#[test]
fn columns_are_the_contract_names_without_the_slider() {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let expected: Vec<&str> = d
        .dofs
        .iter()
        .map(|s| s.name)
        .filter(|n| !n.starts_with("rrp_q") && *n != "slider_m")
        .collect();
    assert_eq!(ARM_JOINT_NAMES.to_vec(), expected);
    // Limits are the device description's ranges; home inside them.
    let g = d.geometry.arm.unwrap();
    let limits = joint_limits(&g);
    for (i, name) in ARM_JOINT_NAMES.iter().enumerate() {
        let spec = d.dofs[d.dof_index(name).unwrap()];
        assert_abs_diff_eq!(limits[i].0, spec.min, epsilon = 1e-15);
        assert_abs_diff_eq!(limits[i].1, spec.max, epsilon = 1e-15);
        let h = home(&g)[i];
        assert!(limits[i].0 <= h && h <= limits[i].1, "{name}");
        let dev_home = d.home[d.dof_index(name).unwrap()];
        assert_abs_diff_eq!(h, dev_home, epsilon = 1e-15);
    }
    // The Schmidt circle in the arm geometry is the coupling's.
    assert_eq!(
        g.elbow_translation_radius_m,
        d.geometry.schmidt.unwrap().workspace_radius_m
    );
    assert_eq!(
        g.gh_translation_radius_m,
        d.geometry.rrp3.unwrap().workspace_radius_m
    );
    assert!(
        DeviceDescription::for_model(DeviceModel::Overconstrained5Dof)
            .geometry
            .arm
            .is_none()
    );
}

#[test]
fn device_geometry_serialises_schmidt_and_arm() {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let v = serde_json::to_value(d.geometry).unwrap();
    assert_eq!(v["schmidt"]["c3_m"], 0.025);
    assert_eq!(v["arm"]["k_m"].as_array().unwrap().len(), 13);
    assert_eq!(
        v["arm"]["joint_limits"].as_array().unwrap().len(),
        ARM_JOINTS
    );
    // Round trip through JSON (the HTTP API merges overrides into this form).
    let back: ArmGeometry = serde_json::from_value(v["arm"].clone()).unwrap();
    assert_eq!(back, d.geometry.arm.unwrap());
    let back: SchmidtGeometry = serde_json::from_value(v["schmidt"].clone()).unwrap();
    assert_eq!(back, SchmidtGeometry::default());
    let o = serde_json::to_value(
        DeviceDescription::for_model(DeviceModel::Overconstrained5Dof).geometry,
    )
    .unwrap();
    assert!(o.get("arm").is_none() && o.get("schmidt").is_none());
}

#[test]
fn table_4_3_link_ranges_are_covered() {
    let g = ArmGeometry::default();
    let r = alignment_ranges(&g);
    println!("alignment ranges: {r:?}");
    assert!(r.upper_arm_m.0 <= 0.190 + 1e-12 && r.upper_arm_m.1 >= 0.430 - 1e-12);
    assert!(r.forearm_m.0 <= 0.230 && r.forearm_m.1 >= 0.280);
    // Check the forearm claim directly: for the extreme forearms the Schmidt translation
    // o(alpha_3) = c + R(alpha_3) (f − k8) e_x, with the elbow c at the chord midpoint, stays in
    // the 24 mm circle over the whole elbow range.
    let (lo, hi) = g.joint_limits[joint::ELBOW];
    for f in [0.230, 0.280] {
        let df = f - g.k_m[7];
        // Arc points u(a) = (cos(pi/2 − a), −sin(pi/2 − a)) of R_L Ry(pi/2 − a) e_x in L's x–z.
        let u = |a: f64| Vector3::new((FRAC_PI_2 - a).cos(), 0.0, -(FRAC_PI_2 - a).sin());
        let c = -(u(lo) + u(hi)) * 0.5 * df;
        for i in 0..=200 {
            let a = lo + (hi - lo) * i as f64 / 200.0;
            let o = c + u(a) * df;
            assert!(
                o.norm() <= g.elbow_translation_radius_m,
                "f {f}: |o| {}",
                o.norm()
            );
        }
    }
}

#[test]
fn hand_workspace_is_deterministic_and_inside_the_reach() {
    let g = ArmGeometry::default();
    let a = hand_workspace(&g, 20_000, 7);
    let b = hand_workspace(&g, 20_000, 7);
    assert_eq!(a.len(), 20_000);
    assert_eq!(a, b);
    assert_ne!(a, hand_workspace(&g, 20_000, 8));
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    for p in &a {
        for i in 0..3 {
            min[i] = min[i].min(p[i]);
            max[i] = max[i].max(p[i]);
        }
        // Reach bound: |F| ≤ |O| + GH disc + |k4| + upper arm + Schmidt + forearm + handle.
        let k = g.k_m;
        let reach = 0.10 + 0.12 + k[3] + k[5].hypot(k[6]) + 0.024 + k[7].hypot(k[8]) + k[12];
        assert!(Vector3::from(*p).norm() <= reach);
    }
    println!("hand workspace extent: min {min:?} max {max:?}");
    // The hand can get above the shoulder (flexion 150°) and far below it (arm hanging).
    assert!(max[2] > 0.3 && min[2] < -0.4);
    assert!(hand_workspace(&g, 0, 1).is_empty());
}

#[test]
fn rrp3_helpers_bridge_task_and_actuator_coordinates() {
    let g = ArmGeometry::default();
    let rg = Rrp3Geometry::default();
    let mut q = home(&g);
    q[joint::GH_X] = 0.02;
    q[joint::GH_Z] = -0.03;
    q[joint::FLEXION] = 0.7;
    let act = arm::rrp3_actuator_angles(&rg, &q).unwrap();
    let mut back = home(&g);
    arm::set_rrp3_from_actuators(&rg, act.q_rad, &mut back).unwrap();
    for i in [joint::GH_X, joint::GH_Z, joint::FLEXION] {
        assert_abs_diff_eq!(back[i], q[i], epsilon = 1e-12);
    }
    assert_eq!(
        arm::rrp3_actuator_angles(&rg, &q).unwrap().q_rad,
        rrp3::inverse(&rg, &arm::rrp3_pose(&q)).unwrap().q_rad
    );
}

#[test]
fn nan_is_non_finite() {
    let g = ArmGeometry::default();
    let mut q = home(&g);
    q[joint::PRONATION] = f64::NAN;
    assert_eq!(
        forward(&g, &q),
        Err(KinematicsError::NonFinite {
            field: "pronation_rad"
        })
    );
    assert_eq!(
        jacobian(&g, &q).unwrap_err(),
        KinematicsError::NonFinite {
            field: "pronation_rad"
        }
    );
    let target = forward(&g, &home(&g)).unwrap();
    assert!(matches!(
        inverse(&g, &target, &q, &ArmInverseOptions::default()),
        Err(KinematicsError::NonFinite { .. })
    ));
    let bad_target = ArmPose {
        position_m: Vector3::new(f64::NAN, 0.0, 0.0),
        ..target
    };
    assert_eq!(
        inverse(&g, &bad_target, &home(&g), &ArmInverseOptions::default()),
        Err(KinematicsError::NonFinite {
            field: "target.position_m"
        })
    );
    let mut bad_g = g;
    bad_g.k_m[4] = f64::INFINITY;
    assert_eq!(
        forward(&bad_g, &home(&g)),
        Err(KinematicsError::NonFinite { field: "k_m[4]" })
    );
    let mut bad_limits = g;
    bad_limits.joint_limits[3] = (1.0, -1.0);
    assert_eq!(
        forward(&bad_limits, &home(&g)),
        Err(KinematicsError::InvalidGeometry {
            field: "joint_limits[3]"
        })
    );
    // A reflection is not a rotation.
    let mirrored = ArmPose {
        rotation: -target.rotation,
        ..target
    };
    assert!(matches!(
        inverse(&g, &mirrored, &home(&g), &ArmInverseOptions::default()),
        Err(KinematicsError::NoSolution { .. })
    ));
}

#[test]
fn slightly_non_orthonormal_targets_are_accepted() {
    // The HTTP API accepts rotations orthonormal to 1e-6; the solver projects them onto SO(3).
    let g = ArmGeometry::default();
    let mut q = home(&g);
    q[joint::WRIST_FLEXION] = 0.3;
    let mut target = forward(&g, &q).unwrap();
    target.rotation[(0, 1)] += 4e-7;
    let solved = inverse(&g, &target, &home(&g), &ArmInverseOptions::default()).unwrap();
    assert!(solved.residual <= 1e-10);
}

#[test]
fn log_so3_is_the_inverse_of_the_exponential() {
    for (axis, angle) in [
        (Vector3::new(0.0, 0.0, 1.0), 0.0),
        (Vector3::new(1.0, -2.0, 0.5), 1e-8),
        (Vector3::new(1.0, -2.0, 0.5), 2.0),
        (Vector3::new(0.3, 0.1, -0.9), PI - 1e-7),
        (Vector3::new(0.3, 0.1, -0.9), PI),
    ] {
        let w = axis.normalize() * angle;
        let r = nalgebra::Rotation3::new(w);
        let back = log_so3(r.matrix());
        let rebuilt = nalgebra::Rotation3::new(back);
        assert!(
            (rebuilt.matrix() - r.matrix()).amax() < 1e-9,
            "angle {angle}"
        );
        assert_abs_diff_eq!(back.norm(), angle, epsilon = 1e-9);
    }
}

#[test]
fn jacobian_is_rank_six_at_home() {
    let g = ArmGeometry::default();
    let j = jacobian(&g, &home(&g)).unwrap();
    let sv = j.svd(false, false).singular_values;
    assert!(sv.iter().all(|s| *s > 1e-3), "{sv}");
    // A pure 3RRP x step moves the hand along x and does not rotate it.
    let col = j.column(joint::GH_X);
    assert_abs_diff_eq!(
        Vector4::new(col[0], col[1], col[2], col[3]),
        Vector4::new(1.0, 0.0, 0.0, 0.0),
        epsilon = 1e-15
    );
}
