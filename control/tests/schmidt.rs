//! Oracle properties of the Schmidt-coupling kinematics (kinematics.md §2, "Oracle properties").

use approx::assert_abs_diff_eq;
use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::rrp3::wrap_pi;
use exoarm_control::kinematics::schmidt::{
    SchmidtGeometry, SchmidtPose, centre_offset_m, check_geometry, forward, inverse, jacobian,
    singularity_distance,
};
use proptest::prelude::*;

/// Translations uniformly covering the working circle (radius 24 mm), any elbow angle.
fn circle_pose() -> impl Strategy<Value = SchmidtPose> {
    let g = SchmidtGeometry::default();
    (
        0.0..1.0f64,
        -std::f64::consts::PI..std::f64::consts::PI,
        -3.0..3.0f64,
    )
        .prop_map(move |(u, phi, alpha3)| {
            let r = g.workspace_radius_m * u.sqrt();
            SchmidtPose {
                y_m: r * phi.cos(),
                z_m: r * phi.sin(),
                alpha3_rad: alpha3,
            }
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn fk_of_ik_is_identity(pose in circle_pose()) {
        let g = SchmidtGeometry::default();
        let sigma = inverse(&g, &pose).unwrap();
        let back = forward(&g, sigma, pose.alpha3_rad).unwrap();
        prop_assert!((back.y_m - pose.y_m).abs() < 1e-9, "{back:?} vs {pose:?}");
        prop_assert!((back.z_m - pose.z_m).abs() < 1e-9);
        prop_assert_eq!(back.alpha3_rad, pose.alpha3_rad);
        // The documented branch: sigma_2 − sigma_1 in (0, pi), angles in (−pi, pi].
        let beta = wrap_pi(sigma[1] - sigma[0]);
        prop_assert!(beta > 0.0 && beta < std::f64::consts::PI, "beta {beta}");
        for s in sigma {
            prop_assert!(s > -std::f64::consts::PI && s <= std::f64::consts::PI);
        }
    }

    #[test]
    fn ik_of_fk_is_identity(pose in circle_pose()) {
        // sigma drawn from the branch (via IK), then FK, then IK again.
        let g = SchmidtGeometry::default();
        let sigma = inverse(&g, &pose).unwrap();
        let p = forward(&g, sigma, pose.alpha3_rad).unwrap();
        let again = inverse(&g, &p).unwrap();
        for i in 0..2 {
            prop_assert!(wrap_pi(again[i] - sigma[i]).abs() < 1e-9, "{again:?} vs {sigma:?}");
        }
    }

    #[test]
    fn jacobian_matches_central_differences(
        u in 0.0..1.0f64,
        phi in -std::f64::consts::PI..std::f64::consts::PI,
        alpha3 in -3.0..3.0f64,
    ) {
        // Equal links (default) and unequal links (so c3 and c4 cannot be swapped unnoticed).
        let unequal = SchmidtGeometry { c3_m: 0.025, c4_m: 0.015, workspace_radius_m: 0.015 };
        for g in [SchmidtGeometry::default(), unequal] {
            let r = g.workspace_radius_m * u.sqrt();
            let pose = SchmidtPose { y_m: r * phi.cos(), z_m: r * phi.sin(), alpha3_rad: alpha3 };
            let sigma = inverse(&g, &pose).unwrap();
            let j = jacobian(&g, sigma, pose.alpha3_rad).unwrap();
            let h = 1e-6;
            let eval = |s: [f64; 2], a: f64| {
                // The forward map without the workspace check, to difference at the edge.
                let (s1, c1) = s[0].sin_cos();
                let (s2, c2) = s[1].sin_cos();
                [
                    g.c3_m * c1 + g.c4_m * c2 - centre_offset_m(&g),
                    g.c3_m * s1 + g.c4_m * s2,
                    a,
                ]
            };
            // The same map through `forward` where it is accepted.
            if let Ok(p) = forward(&g, sigma, alpha3) {
                let e = eval(sigma, alpha3);
                prop_assert!((p.y_m - e[0]).abs() < 1e-15 && (p.z_m - e[1]).abs() < 1e-15);
            }
            for c in 0..3 {
                let mut sp = sigma;
                let mut sm = sigma;
                let (mut ap, mut am) = (pose.alpha3_rad, pose.alpha3_rad);
                if c < 2 {
                    sp[c] += h;
                    sm[c] -= h;
                } else {
                    ap += h;
                    am -= h;
                }
                let (fp, fm) = (eval(sp, ap), eval(sm, am));
                let fd: Vec<f64> = (0..3).map(|r| (fp[r] - fm[r]) / (2.0 * h)).collect();
                let scale = fd.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-3);
                for r in 0..3 {
                    prop_assert!(
                        (j[(r, c)] - fd[r]).abs() <= 1e-6 * scale,
                        "J[{r},{c}] = {} vs FD {}", j[(r, c)], fd[r]
                    );
                }
            }
            // Determinant of eq. (19): c3 c4 sin(sigma_2 − sigma_1) > 0 on the branch.
            assert_abs_diff_eq!(
                j.determinant(),
                g.c3_m * g.c4_m * singularity_distance(sigma),
                epsilon = 1e-15
            );
        }
    }

    #[test]
    fn forward_never_returns_nan(s0 in -10.0..10.0f64, s1 in -10.0..10.0f64, a in -10.0..10.0f64) {
        let g = SchmidtGeometry::default();
        match forward(&g, [s0, s1], a) {
            Ok(p) => {
                prop_assert!(p.y_m.is_finite() && p.z_m.is_finite());
                prop_assert!(p.y_m.hypot(p.z_m) <= g.workspace_radius_m);
            }
            Err(e) => prop_assert!(matches!(e, KinematicsError::OutsideWorkspace { .. }), "{e:?}"),
        }
    }
}

#[test]
fn singularities_lie_beyond_the_working_circle() {
    // Scan the whole (sigma_1, sigma_2) torus: wherever the pose is accepted, the configuration
    // is at least 1 mm (in translation) away from every singular configuration; the singular
    // configurations themselves are refused as outside the workspace.
    let g = SchmidtGeometry::default();
    let n = 720;
    let mut min_distance_accepted = f64::INFINITY;
    for i in 0..n {
        for k in 0..n {
            let s = [
                -std::f64::consts::PI + 2.0 * std::f64::consts::PI * i as f64 / n as f64,
                -std::f64::consts::PI + 2.0 * std::f64::consts::PI * k as f64 / n as f64,
            ];
            if forward(&g, s, 0.0).is_ok() {
                min_distance_accepted = min_distance_accepted.min(singularity_distance(s));
            }
        }
    }
    // The circle edge is 1 mm from both singular circles: |sin beta| there is ≥ sin(acos(...)).
    // Outer edge r = 49 mm: cos beta = (0.049² − 2·0.025²)/(2·0.025²) = 0.9208, sin = 0.390;
    // inner edge r = 1 mm: cos beta = −0.9992, sin = 0.040.
    assert!(min_distance_accepted > 0.039, "{min_distance_accepted}");
    for s in [[0.3, 0.3], [0.3, 0.3 + std::f64::consts::PI]] {
        assert!(matches!(
            forward(&g, s, 0.0),
            Err(KinematicsError::OutsideWorkspace { unit: "m", .. })
        ));
    }
}

#[test]
fn outside_the_circle_is_outside_workspace() {
    let g = SchmidtGeometry::default();
    let pose = SchmidtPose {
        y_m: 0.0,
        z_m: 0.0241,
        alpha3_rad: 0.0,
    };
    match inverse(&g, &pose) {
        Err(KinematicsError::OutsideWorkspace { max, value, .. }) => {
            assert_abs_diff_eq!(max, 0.024, epsilon = 1e-15);
            assert_abs_diff_eq!(value, 0.0241, epsilon = 1e-15);
        }
        other => panic!("expected OutsideWorkspace, got {other:?}"),
    }
    // Stretched links: y = 50 mm from the link origin = 25 mm from the centre.
    assert!(matches!(
        forward(&g, [0.0, 0.0], 0.0),
        Err(KinematicsError::OutsideWorkspace { .. })
    ));
    // On the edge itself is inside.
    let edge = SchmidtPose {
        y_m: -0.024,
        z_m: 0.0,
        alpha3_rad: 0.0,
    };
    let s = inverse(&g, &edge).unwrap();
    let back = forward(&g, s, 0.0).unwrap();
    assert_abs_diff_eq!(back.y_m, -0.024, epsilon = 1e-12);
}

#[test]
fn nan_is_non_finite() {
    let g = SchmidtGeometry::default();
    assert_eq!(
        forward(&g, [f64::NAN, 0.0], 0.0),
        Err(KinematicsError::NonFinite {
            field: "sigma_rad[0]"
        })
    );
    assert_eq!(
        jacobian(&g, [0.0, 0.0], f64::INFINITY).unwrap_err(),
        KinematicsError::NonFinite {
            field: "alpha3_rad"
        }
    );
    let pose = SchmidtPose {
        y_m: 0.0,
        z_m: f64::NAN,
        alpha3_rad: 0.0,
    };
    assert_eq!(
        inverse(&g, &pose),
        Err(KinematicsError::NonFinite { field: "z_m" })
    );
    let bad = SchmidtGeometry {
        c3_m: f64::NAN,
        ..g
    };
    assert_eq!(
        forward(&bad, [0.0, 1.0], 0.0),
        Err(KinematicsError::NonFinite { field: "c3_m" })
    );
}

#[test]
fn geometry_must_keep_the_circle_inside_the_annulus() {
    let g = SchmidtGeometry::default();
    check_geometry(&g).unwrap();
    let too_big = SchmidtGeometry {
        workspace_radius_m: 0.026,
        ..g
    };
    assert_eq!(
        check_geometry(&too_big),
        Err(KinematicsError::InvalidGeometry {
            field: "workspace_radius_m"
        })
    );
    let negative = SchmidtGeometry { c4_m: -0.01, ..g };
    assert_eq!(
        forward(&negative, [0.0, 1.0], 0.0),
        Err(KinematicsError::InvalidGeometry { field: "c4_m" })
    );
    // Unequal links: the circle is centred in the annulus 10..40 mm at 25 mm.
    let unequal = SchmidtGeometry {
        c3_m: 0.025,
        c4_m: 0.015,
        workspace_radius_m: 0.015,
    };
    check_geometry(&unequal).unwrap();
    assert_abs_diff_eq!(centre_offset_m(&unequal), 0.025, epsilon = 1e-15);
    for (y, z) in [
        (0.0, 0.0),
        (0.014, 0.0),
        (-0.014, 0.0),
        (0.0, 0.0149),
        (0.01, -0.01),
    ] {
        let pose = SchmidtPose {
            y_m: y,
            z_m: z,
            alpha3_rad: 0.2,
        };
        let s = inverse(&unequal, &pose).unwrap();
        let back = forward(&unequal, s, 0.2).unwrap();
        assert_abs_diff_eq!(back.y_m, y, epsilon = 1e-12);
        assert_abs_diff_eq!(back.z_m, z, epsilon = 1e-12);
    }
}

#[test]
fn geometry_serialises_with_the_contract_keys() {
    let v = serde_json::to_value(SchmidtGeometry::default()).unwrap();
    assert_eq!(
        v,
        serde_json::json!({"c3_m": 0.025, "c4_m": 0.025, "workspace_radius_m": 0.024})
    );
}
