//! Oracle properties of the forearm–wrist module (kinematics.md §3).

use approx::assert_abs_diff_eq;
use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::wrist::{
    self, EulerZyx, angular_velocity_jacobian, euler_zyx, from_euler_zyx, rotation, try_euler_zyx,
    vee,
};
use nalgebra::Matrix3;
use proptest::prelude::*;

use std::f64::consts::{FRAC_PI_2, PI};

/// The product of eq. (26) written out with explicit matrices (eqs. (20), (23), (24)).
fn rotation_by_hand(g: [f64; 3]) -> Matrix3<f64> {
    let (s1, c1) = g[0].sin_cos();
    let (sb, cb) = (g[1] + FRAC_PI_2).sin_cos();
    let (s3, c3) = g[2].sin_cos();
    let h_ra = Matrix3::new(1.0, 0.0, 0.0, 0.0, c1, -s1, 0.0, s1, c1);
    let ra_rb = Matrix3::new(cb, 0.0, sb, 0.0, 1.0, 0.0, -sb, 0.0, cb);
    let rb_j = Matrix3::new(1.0, 0.0, 0.0, 0.0, c3, -s3, 0.0, s3, c3);
    h_ra * ra_rb * rb_j
}

fn any_gamma() -> impl Strategy<Value = [f64; 3]> {
    [-PI..PI, -1.5..1.5f64, -PI..PI]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn rotation_is_orthonormal_with_det_one(g in any_gamma()) {
        let r = rotation(g).unwrap();
        prop_assert!((r.transpose() * r - Matrix3::identity()).amax() < 1e-14);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-14);
        prop_assert!((r - rotation_by_hand(g)).amax() < 1e-14);
    }

    #[test]
    fn euler_zyx_rebuilds_the_rotation(g in any_gamma()) {
        let r = rotation(g).unwrap();
        let e = euler_zyx(&r);
        prop_assert!((from_euler_zyx(&e) - r).amax() < 1e-12, "{e:?}");
        prop_assert!(e.epsilon.abs() <= FRAC_PI_2 + 1e-15);
        // Eq. (25) entries: R31 = −sin eps, R32 = cos eps sin phi, R33 = cos eps cos phi.
        prop_assert!((r[(2, 0)] + e.epsilon.sin()).abs() < 1e-12);
        prop_assert!((r[(2, 1)] - e.epsilon.cos() * e.phi.sin()).abs() < 1e-12);
        prop_assert!((r[(2, 2)] - e.epsilon.cos() * e.phi.cos()).abs() < 1e-12);
        // Derived eq. (27): sin eps = cos g1 cos g2.
        prop_assert!((e.epsilon.sin() - g[0].cos() * g[1].cos()).abs() < 1e-12);
    }

    #[test]
    fn euler_zyx_near_gimbal_lock(
        omega in -PI..PI,
        phi in -PI..PI,
        sign in prop::bool::ANY,
        exponent in 1.0..16.0f64,
    ) {
        // epsilon = ±(pi/2 − 10^-exponent), down to one ulp-scale from the lock.
        let eps = if sign { 1.0 } else { -1.0 } * (FRAC_PI_2 - 10f64.powf(-exponent));
        let r = from_euler_zyx(&EulerZyx { omega, epsilon: eps, phi });
        let e = euler_zyx(&r);
        prop_assert!((from_euler_zyx(&e) - r).amax() < 1e-12, "{e:?} from eps {eps}");
    }

    #[test]
    fn wrist_inverse_round_trip(g in [-1.0..1.0f64, -1.2..1.2f64, -1.0..1.0f64]) {
        let r = rotation(g).unwrap();
        let back = wrist::inverse(&r).unwrap();
        for i in 0..3 {
            prop_assert!((back[i] - g[i]).abs() < 1e-9, "{back:?} vs {g:?}");
        }
    }

    #[test]
    fn angular_velocity_jacobian_matches_finite_differences(g in any_gamma()) {
        let j = angular_velocity_jacobian(g).unwrap();
        let h = 1e-6;
        let r = rotation(g).unwrap();
        for c in 0..3 {
            let mut gp = g;
            let mut gm = g;
            gp[c] += h;
            gm[c] -= h;
            let r_dot = (rotation(gp).unwrap() - rotation(gm).unwrap()) / (2.0 * h);
            // omega^ = R_dot R^T (space-fixed form, in H coordinates).
            let w = vee(&(r_dot * r.transpose()));
            for row in 0..3 {
                prop_assert!(
                    (j[(row, c)] - w[row]).abs() <= 1e-6 * w.amax().max(1e-3),
                    "J[{row},{c}] = {} vs FD {}", j[(row, c)], w[row]
                );
            }
        }
    }
}

#[test]
fn exact_gimbal_lock_convention() {
    // Neutral wrist: H_R_J = Ry(pi/2), exactly at epsilon = +90°.
    let e = euler_zyx(&rotation([0.0; 3]).unwrap());
    assert_abs_diff_eq!(e.epsilon, FRAC_PI_2, epsilon = 1e-15);
    assert_eq!(e.phi, 0.0);
    assert_abs_diff_eq!(e.omega, 0.0, epsilon = 1e-15);
    for (omega, phi, eps) in [
        (0.7, 0.0, FRAC_PI_2),
        (0.2, 0.5, FRAC_PI_2),
        (-1.0, 2.0, -FRAC_PI_2),
    ] {
        let r = from_euler_zyx(&EulerZyx {
            omega,
            epsilon: eps,
            phi,
        });
        let e = euler_zyx(&r);
        assert_eq!(e.phi, 0.0, "convention phi = 0 at the lock");
        assert!((from_euler_zyx(&e) - r).amax() < 1e-12);
        // Only omega − phi (eps = +90°) or omega + phi (eps = −90°) is defined.
        let combined = if eps > 0.0 { omega - phi } else { omega + phi };
        assert_abs_diff_eq!(
            exoarm_control::kinematics::rrp3::wrap_pi(e.omega - combined),
            0.0,
            epsilon = 1e-12
        );
    }
}

#[test]
fn nan_is_non_finite_and_never_nan_out() {
    assert_eq!(
        rotation([0.0, f64::NAN, 0.0]),
        Err(KinematicsError::NonFinite {
            field: "gamma_rad[1]"
        })
    );
    assert_eq!(
        angular_velocity_jacobian([f64::INFINITY, 0.0, 0.0]),
        Err(KinematicsError::NonFinite {
            field: "gamma_rad[0]"
        })
    );
    let mut r = Matrix3::identity();
    r[(1, 2)] = f64::NAN;
    assert_eq!(
        try_euler_zyx(&r),
        Err(KinematicsError::NonFinite { field: "rotation" })
    );
    assert!(matches!(
        wrist::inverse(&r),
        Err(KinematicsError::NonFinite { .. })
    ));
}

#[test]
fn wrist_inverse_refuses_the_singularity() {
    let r = rotation([0.3, FRAC_PI_2, -0.4]).unwrap();
    assert!(matches!(
        wrist::inverse(&r),
        Err(KinematicsError::NearSingular { .. })
    ));
}

#[test]
fn euler_serialises_with_the_contract_keys() {
    let v = serde_json::to_value(EulerZyx {
        omega: 0.1,
        epsilon: 0.2,
        phi: 0.3,
    })
    .unwrap();
    assert_eq!(
        v,
        serde_json::json!({"omega": 0.1, "epsilon": 0.2, "phi": 0.3})
    );
}
