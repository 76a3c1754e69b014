//! Oracle properties of the overconstrained 5-DoF kinematics (kinematics.md §5 and
//! "Oracle properties"): closure, Jacobians vs central finite differences, errors never NaN,
//! the movement mapping.

#![allow(clippy::needless_range_loop)] // leg index i runs over several arrays together

use std::f64::consts::PI;

use approx::assert_abs_diff_eq;
use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::oc5::{
    self, LegBranch, LowerPose, Movements, NEUTRAL_MOVEMENTS, Oc5Geometry, T, U, UpperPose,
    check_not_near_singular, inverse, is_singular, lower_inverse, lower_jacobian, lower_rotation,
    movements_to_poses, poses_to_movements, rx, rz, upper_euler_rate_matrix, upper_inverse,
    upper_jacobian, upper_pose_from_rodrigues,
};
use nalgebra::{Matrix3, SMatrix, Vector3};
use proptest::prelude::*;

fn deg(d: f64) -> f64 {
    d.to_radians()
}

/// Movement poses inside the usable ranges found by the sweep (tests/oc5_workspace.rs), kept
/// a few degrees inside, and all five varied together.
fn workspace_movements() -> impl Strategy<Value = Movements> {
    (
        deg(-20.0)..deg(120.0),
        deg(-60.0)..deg(50.0),
        -PI..PI,
        deg(85.0)..deg(145.0),
        deg(-120.0)..deg(15.0),
    )
        .prop_map(|(a, b, c, d, e)| Movements::from_array([a, b, c, d, e]))
}

fn v3(a: [f64; 3]) -> Vector3<f64> {
    Vector3::from(a)
}

fn assert_upper_closure(g: &Oc5Geometry, pu: &UpperPose) -> Result<(), TestCaseError> {
    let s = upper_inverse(g, pu).unwrap();
    let r_o = pu.rotation();
    for i in 0..3 {
        let (v, w) = (v3(s.v[i]), v3(s.w[i]));
        prop_assert!((v.norm() - 1.0).abs() < 1e-9);
        prop_assert!((w.norm() - 1.0).abs() < 1e-9);
        prop_assert!(
            (v.dot(&U) - g.upper_alpha1_rad[i].cos()).abs() < 1e-9,
            "v.u leg {i}"
        );
        prop_assert!(
            (v.dot(&w) - g.upper_alpha2_rad[i].cos()).abs() < 1e-9,
            "v.w leg {i}"
        );
        // w_i = R_o w0_i with w0_i = Rz(eta) Rx(beta) u
        let w0 = rz(g.upper_eta_rad[i]) * rx(g.upper_beta_rad[i]) * U;
        prop_assert!((r_o * w0 - w).norm() < 1e-9);
        // wf_i (eq. 2.6) from the reported joint angles
        let t1 = s.theta1_rad[i];
        let t2 = s.theta2_rad[i];
        let vf = rz(t1) * rx(g.upper_alpha1_rad[i]) * U;
        let wf = rz(t1) * rx(g.upper_alpha1_rad[i]) * rz(t2) * rx(g.upper_alpha2_rad[i]) * U;
        prop_assert!(
            (wf - w).norm() < 1e-9,
            "wf != w on leg {i}: {}",
            (wf - w).norm()
        );
        prop_assert!((vf - v).norm() < 1e-9);
        prop_assert!(
            t2.sin() * g.upper_branch[i].sign() >= -1e-12,
            "branch of leg {i}"
        );
        prop_assert!(t1.abs() <= PI && t2.abs() <= PI);
    }
    Ok(())
}

fn assert_lower_closure(
    g: &Oc5Geometry,
    pl: &LowerPose,
    theta1: &[f64; 3],
) -> Result<(), TestCaseError> {
    let s = lower_inverse(g, pl, theta1).unwrap();
    let rb = lower_rotation(pl);
    let [g1, g2, g3] = g.bottom_gamma_rad;
    for i in 0..3 {
        let (p, q, r) = (v3(s.p[i]), v3(s.q[i]), v3(s.r[i]));
        for x in [p, q, r] {
            prop_assert!((x.norm() - 1.0).abs() < 1e-9);
        }
        prop_assert!((p.dot(&q) - g1.cos()).abs() < 1e-9, "p.q leg {i}");
        prop_assert!((q.dot(&r) - g2.cos()).abs() < 1e-9, "q.r leg {i}");
        prop_assert!((r.dot(&(rb * T)) - g3.cos()).abs() < 1e-9, "r.t leg {i}");
        // r_i (eq. 2.13 with the §4.3 offset) and rf_i (eq. 2.15) from the joint angles
        let r_expected = rb * rz(theta1[i] + g.bottom_theta1_offset_rad[i]) * rx(g3) * T;
        let base = rz(g.bottom_kappa_rad[i]) * rx(g.bottom_epsilon_rad[i]);
        let rf = base * rz(s.phi1_rad[i]) * rx(g1) * rz(s.phi2_rad[i]) * rx(g2) * T;
        prop_assert!((r_expected - r).norm() < 1e-9);
        prop_assert!(
            (rf - r).norm() < 1e-9,
            "rf != r on leg {i}: {}",
            (rf - r).norm()
        );
        prop_assert!((base * T - p).norm() < 1e-9);
        prop_assert!(s.phi2_rad[i].sin() * g.bottom_branch[i].sign() >= -1e-12);
    }
    Ok(())
}

fn wrapped(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    #[test]
    fn closure_holds_in_the_workspace(m in workspace_movements()) {
        let g = Oc5Geometry::default();
        let (pu, pl) = movements_to_poses(&m);
        prop_assume!(check_not_near_singular(&g, &pu, &pl).is_ok());
        assert_upper_closure(&g, &pu)?;
        let s = upper_inverse(&g, &pu).unwrap();
        assert_lower_closure(&g, &pl, &s.theta1_rad)?;
    }

    #[test]
    fn closure_holds_on_every_branch(
        m in workspace_movements(),
        bits in 0u8..64,
    ) {
        // Closure is a property of the solver, not of the branch the device uses.
        let mut g = Oc5Geometry::default();
        for i in 0..3 {
            let b = |k: u8| if bits >> k & 1 == 1 { LegBranch::Negative } else { LegBranch::Positive };
            g.upper_branch[i] = b(i as u8);
            g.bottom_branch[i] = b(3 + i as u8);
        }
        let (pu, pl) = movements_to_poses(&m);
        if let Ok(s) = upper_inverse(&g, &pu) {
            assert_upper_closure(&g, &pu)?;
            if lower_inverse(&g, &pl, &s.theta1_rad).is_ok() {
                assert_lower_closure(&g, &pl, &s.theta1_rad)?;
            }
        }
    }

    #[test]
    fn upper_jacobian_matches_central_differences(m in workspace_movements()) {
        let g = Oc5Geometry::default();
        let (pu, pl) = movements_to_poses(&m);
        prop_assume!(check_not_near_singular(&g, &pu, &pl).is_ok());
        let j = upper_jacobian(&g, &pu).unwrap();
        // d theta1 / d(zeta, psi, xi) by central differences; then J_u · D must equal E
        // (omega = E · euler' = J_u · theta1').
        const H: f64 = 1e-6;
        let mut d = Matrix3::zeros();
        for c in 0..3 {
            let mut plus = [pu.zeta_rad, pu.psi_rad, pu.xi_rad];
            let mut minus = plus;
            plus[c] += H;
            minus[c] -= H;
            let mk = |a: [f64; 3]| UpperPose { zeta_rad: a[0], psi_rad: a[1], xi_rad: a[2] };
            let sp = upper_inverse(&g, &mk(plus)).unwrap();
            let sm = upper_inverse(&g, &mk(minus)).unwrap();
            for i in 0..3 {
                d[(i, c)] = wrapped(sp.theta1_rad[i] - sm.theta1_rad[i]) / (2.0 * H);
            }
        }
        let e = upper_euler_rate_matrix(&pu);
        let err = (j * d - e).abs().max();
        prop_assert!(err < 1e-6 * e.abs().max().max(1.0), "J_u D - E = {err:e}");
        // and the columns of D themselves against J_u^-1 E, relative to their size
        let d_analytic = j.try_inverse().unwrap() * e;
        let rel = (d - d_analytic).abs().max() / d_analytic.abs().max();
        prop_assert!(rel < 1e-6, "relative error {rel:e}");
    }

    #[test]
    fn lower_jacobian_matches_central_differences(m in workspace_movements()) {
        let g = Oc5Geometry::default();
        let (pu, pl) = movements_to_poses(&m);
        prop_assume!(check_not_near_singular(&g, &pu, &pl).is_ok());
        let theta1 = upper_inverse(&g, &pu).unwrap().theta1_rad;
        let j = lower_jacobian(&g, &pl, &theta1).unwrap();
        // d q_b / d x_b by central differences, x_b = (varphi, sigma, theta1_0..2).
        const H: f64 = 1e-6;
        let mut d = SMatrix::<f64, 5, 5>::zeros();
        for c in 0..5 {
            let at = |s: f64| {
                let mut x = [pl.varphi_rad, pl.sigma_rad, theta1[0], theta1[1], theta1[2]];
                x[c] += s;
                let l = LowerPose { varphi_rad: x[0], sigma_rad: x[1] };
                lower_inverse(&g, &l, &[x[2], x[3], x[4]]).unwrap().actuated_rad()
            };
            let (a, b) = (at(H), at(-H));
            for k in 0..5 {
                d[(k, c)] = wrapped(a[k] - b[k]) / (2.0 * H);
            }
        }
        // Relative to the product's scale: near the workspace edge J_b has large entries and
        // the finite-difference error of D is amplified by them.
        let err = (j * d - SMatrix::<f64, 5, 5>::identity()).abs().max();
        let scale = (j.abs().max() * d.abs().max()).max(1.0);
        prop_assert!(err < 1e-6 * scale, "J_b D - I = {err:e} (scale {scale:e})");
        let d_analytic = j.try_inverse().unwrap();
        let rel = (d - d_analytic).abs().max() / d_analytic.abs().max();
        prop_assert!(rel < 1e-6, "relative error {rel:e}");
    }

    #[test]
    fn movements_round_trip(m in workspace_movements()) {
        let (pu, pl) = movements_to_poses(&m);
        let back = poses_to_movements(&pu, &pl);
        for (a, b) in back.to_array().iter().zip(m.to_array()) {
            prop_assert!((a - b).abs() < 1e-12);
        }
        // elbow flexion is the angle between the upper arm and the forearm O_r = R_o u
        let forearm = pu.end_effector();
        prop_assert!((T.dot(&forearm) - m.elbow_rad.cos()).abs() < 1e-12);
        // shoulder flexion is the elevation of the upper arm above the transverse plane
        let arm = lower_rotation(&pl) * T;
        prop_assert!((arm.x - m.shoulder_flexion_rad.sin()).abs() < 1e-12);
    }

    #[test]
    fn results_are_never_nan(
        a in -4.0..4.0f64, b in -4.0..4.0f64, c in -4.0..4.0f64,
        d in -4.0..4.0f64, e in -4.0..4.0f64,
    ) {
        // Anywhere (also outside the workspace): Ok with finite numbers, or a named error.
        let g = Oc5Geometry::default();
        let (pu, pl) = movements_to_poses(&Movements::from_array([a, b, c, d, e]));
        match inverse(&g, &pu, &pl) {
            Ok(s) => {
                prop_assert!(s.upper.jacobian_det.is_finite() && s.lower.jacobian_det.is_finite());
                prop_assert!(s.upper.theta1_rad.iter().chain(&s.lower.phi1_rad).all(|x| x.is_finite()));
                if let Ok(j) = upper_jacobian(&g, &pu) {
                    prop_assert!(j.iter().all(|x| x.is_finite()));
                }
                if let Ok(j) = lower_jacobian(&g, &pl, &s.upper.theta1_rad) {
                    prop_assert!(j.iter().all(|x| x.is_finite()));
                }
            }
            Err(err) => prop_assert!(!err.to_string().is_empty()),
        }
    }
}

#[test]
fn neutral_pose_is_usable() {
    let g = Oc5Geometry::default();
    let (pu, pl) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    check_not_near_singular(&g, &pu, &pl).unwrap();
    let s = inverse(&g, &pu, &pl).unwrap();
    assert!(!is_singular(&g, s.upper.jacobian_det, s.lower.jacobian_det));
    assert_abs_diff_eq!(
        s.upper.jacobian_det,
        s.upper.jq_det * s.upper.jx_det,
        epsilon = 1e-15
    );
}

#[test]
fn non_finite_inputs_are_named() {
    let g = Oc5Geometry::default();
    let bad = UpperPose {
        zeta_rad: 0.0,
        psi_rad: f64::NAN,
        xi_rad: 0.0,
    };
    assert_eq!(
        upper_inverse(&g, &bad).unwrap_err(),
        KinematicsError::NonFinite { field: "psi_rad" }
    );
    let pl = LowerPose {
        varphi_rad: f64::INFINITY,
        sigma_rad: 0.0,
    };
    assert_eq!(
        lower_inverse(&g, &pl, &[0.0; 3]).unwrap_err(),
        KinematicsError::NonFinite {
            field: "varphi_rad"
        }
    );
    let pl = LowerPose {
        varphi_rad: 0.0,
        sigma_rad: 0.0,
    };
    assert_eq!(
        lower_inverse(&g, &pl, &[0.0, f64::NAN, 0.0]).unwrap_err(),
        KinematicsError::NonFinite {
            field: "theta1_rad[1]"
        }
    );
}

#[test]
fn invalid_geometry_is_named() {
    let mut g = Oc5Geometry::default();
    g.upper_alpha2_rad[1] = 0.0;
    let (pu, _) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    assert_eq!(
        upper_inverse(&g, &pu).unwrap_err(),
        KinematicsError::InvalidGeometry {
            field: "upper_alpha2_rad[1]"
        }
    );
    let g = Oc5Geometry {
        bottom_singular_threshold: -1.0,
        ..Oc5Geometry::default()
    };
    assert_eq!(
        g.validate().unwrap_err(),
        KinematicsError::InvalidGeometry {
            field: "bottom_singular_threshold"
        }
    );
}

#[test]
fn unreachable_legs_are_named() {
    // Upper legs with alpha2 = 60° reach 25°..145° from u; at R_o = I the platform axes are
    // 15° from u.
    let g = Oc5Geometry {
        upper_alpha2_rad: [deg(60.0); 3],
        ..Oc5Geometry::default()
    };
    let pu = UpperPose {
        zeta_rad: 0.0,
        psi_rad: 0.0,
        xi_rad: 0.0,
    };
    match upper_inverse(&g, &pu).unwrap_err() {
        KinematicsError::NoSolution { what } => assert!(what.starts_with("upper leg 0"), "{what}"),
        e => panic!("unexpected {e:?}"),
    }
    // Bottom legs with gamma1 = gamma2 = 20° reach at most 40° from p_i (near −z); r_i is near
    // +z for the arm pointing forwards.
    let g = Oc5Geometry {
        bottom_gamma_rad: [deg(20.0), deg(20.0), deg(35.0)],
        ..Oc5Geometry::default()
    };
    let pl = LowerPose {
        varphi_rad: 0.0,
        sigma_rad: 0.0,
    };
    match lower_inverse(&g, &pl, &[0.0; 3]).unwrap_err() {
        KinematicsError::NoSolution { what } => assert!(what.starts_with("bottom leg"), "{what}"),
        e => panic!("unexpected {e:?}"),
    }
}

#[test]
fn singular_pose_is_refused_with_near_singular() {
    // The upper direct singularity bounding elbow flexion near 153° (tests/oc5_workspace.rs):
    // bisect the sign change of det J_x,u, then the pose there must be refused.
    let g = Oc5Geometry::default();
    let det_at = |elbow: f64| {
        let mut m = NEUTRAL_MOVEMENTS;
        m.elbow_rad = elbow;
        let (pu, _) = movements_to_poses(&m);
        upper_inverse(&g, &pu).unwrap().jx_det
    };
    let (mut a, mut b) = (deg(140.0), deg(160.0));
    assert!(det_at(a).signum() != det_at(b).signum());
    for _ in 0..60 {
        let mid = 0.5 * (a + b);
        if det_at(mid).signum() == det_at(a).signum() {
            a = mid
        } else {
            b = mid
        }
    }
    let mut m = NEUTRAL_MOVEMENTS;
    m.elbow_rad = a;
    let (pu, pl) = movements_to_poses(&m);
    let s = inverse(&g, &pu, &pl).unwrap();
    assert!(s.upper.jacobian_det.abs() < 1e-9);
    assert!(is_singular(&g, s.upper.jacobian_det, s.lower.jacobian_det));
    match check_not_near_singular(&g, &pu, &pl).unwrap_err() {
        KinematicsError::NearSingular {
            measure,
            value,
            threshold,
        } => {
            assert!(measure.contains("upper"), "{measure}");
            assert!(value < threshold);
        }
        e => panic!("unexpected {e:?}"),
    }
    // The Jacobian there is either refused or finite, never NaN.
    match upper_jacobian(&g, &pu) {
        Ok(j) => assert!(j.iter().all(|x| x.is_finite())),
        Err(e) => assert_eq!(e, KinematicsError::Singular),
    }
    println!("upper singularity at elbow = {:.4}°", a.to_degrees());
}

#[test]
fn lower_jacobian_is_singular_at_the_sigma_gimbal() {
    // Rx(varphi) Ry(sigma) at sigma = 90°: varphi becomes a spin about the arm (thesis
    // coordinates); the mechanism measure stays regular there.
    let g = Oc5Geometry::default();
    let mut m = NEUTRAL_MOVEMENTS;
    m.shoulder_flexion_rad = PI / 2.0;
    let (pu, pl) = movements_to_poses(&m);
    let s = inverse(&g, &pu, &pl).unwrap();
    assert_eq!(
        lower_jacobian(&g, &pl, &s.upper.theta1_rad).unwrap_err(),
        KinematicsError::Singular
    );
    assert!(s.lower.jacobian_det.abs() > g.bottom_singular_threshold);
}

#[test]
fn rodrigues_parametrisation_matches_zyz() {
    // Eqs. 4.1–4.2 written out independently.
    fn rot(s: Vector3<f64>, phi: f64) -> Matrix3<f64> {
        let k = Matrix3::new(0.0, -s.z, s.y, s.z, 0.0, -s.x, -s.y, s.x, 0.0);
        Matrix3::identity() * phi.cos() + k * phi.sin() + (s * s.transpose()) * (1.0 - phi.cos())
    }
    for (z, p, x) in [(0.3, 1.2, -0.4), (-2.0, 2.5, 1.0), (1.0, 0.1, 3.0)] {
        let vp = Vector3::new(-f64::sin(z), f64::cos(z), 0.0);
        let expected = rot(vp, p) * rot(Vector3::z(), x);
        let got = upper_pose_from_rodrigues(z, p, x).rotation();
        assert!((expected - got).abs().max() < 1e-12);
    }
}

#[test]
fn upper_is_invariant_to_rotation_about_the_upper_arm() {
    // All three upper base axes are coaxial with u: a change of zeta adds to every theta1_i
    // and changes nothing else (so the upper manipulator does not limit IE rotation).
    let g = Oc5Geometry::default();
    let (pu, _) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    let a = upper_inverse(&g, &pu).unwrap();
    let b = upper_inverse(
        &g,
        &UpperPose {
            zeta_rad: pu.zeta_rad + 0.7,
            ..pu
        },
    )
    .unwrap();
    for i in 0..3 {
        assert_abs_diff_eq!(
            wrapped(b.theta1_rad[i] - a.theta1_rad[i]),
            0.7,
            epsilon = 1e-12
        );
        assert_abs_diff_eq!(b.theta2_rad[i], a.theta2_rad[i], epsilon = 1e-12);
    }
    assert_abs_diff_eq!(a.jacobian_det, b.jacobian_det, epsilon = 1e-12);
    let _ = oc5::U;
}
