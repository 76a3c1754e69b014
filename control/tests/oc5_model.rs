//! The precomputed path ([`Oc5Model`]) and the free functions built on it give **the same
//! results, bit for bit,** as the original implementation, kept below verbatim as `reference`
//! (geometry validated and its trigonometry recomputed per call, nalgebra's `determinant`,
//! `try_inverse` and diagonal product for the 5×5 bottom matrices). Successes and errors are
//! compared with `==` (so `-0.0 == 0.0`) over wide pose ranges, reachable or not.

#![allow(clippy::needless_range_loop)] // leg index i runs over several arrays together

use std::f64::consts::PI;

use exoarm_control::kinematics::KinematicsError;
use exoarm_control::kinematics::oc5::{
    self, LegBranch, LowerModel, LowerPose, Movements, NEUTRAL_MOVEMENTS, Oc5Geometry, Oc5Model,
    UpperModel, UpperPose, movements_to_poses,
};
use proptest::prelude::*;

/// The implementation before `Oc5Model` (upper.rs / lower.rs at the parent commit), verbatim
/// except for paths.
#[allow(clippy::needless_range_loop)]
mod reference {
    use exoarm_control::kinematics::KinematicsError;
    use exoarm_control::kinematics::oc5::{
        LowerPose, LowerSolution, Oc5Geometry, T, UpperPose, UpperSolution, lower_rotation, rx,
    };
    use exoarm_control::kinematics::rrp3::wrap_pi;
    use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

    pub fn upper_inverse(
        g: &Oc5Geometry,
        pose: &UpperPose,
    ) -> Result<UpperSolution, KinematicsError> {
        for (v, field) in [
            (pose.zeta_rad, "zeta_rad"),
            (pose.psi_rad, "psi_rad"),
            (pose.xi_rad, "xi_rad"),
        ] {
            if !v.is_finite() {
                return Err(KinematicsError::NonFinite { field });
            }
        }
        upper_inverse_rotation(g, &pose.rotation())
    }

    const UPPER_UNREACHABLE: [&str; 3] = [
        "upper leg 0 cannot reach its platform axis (angle between u and w_0 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
        "upper leg 1 cannot reach its platform axis (angle between u and w_1 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
        "upper leg 2 cannot reach its platform axis (angle between u and w_2 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
    ];

    const DEGENERATE: f64 = 1e-12;
    pub fn upper_inverse_rotation(
        g: &Oc5Geometry,
        r_o: &Matrix3<f64>,
    ) -> Result<UpperSolution, KinematicsError> {
        g.validate()?;
        if r_o.iter().any(|x| !x.is_finite()) {
            return Err(KinematicsError::NonFinite { field: "R_o" });
        }
        let mut sol = UpperSolution {
            theta1_rad: [0.0; 3],
            theta2_rad: [0.0; 3],
            v: [[0.0; 3]; 3],
            w: [[0.0; 3]; 3],
            jacobian_det: 0.0,
            jq_det: 0.0,
            jx_det: 0.0,
        };
        for i in 0..3 {
            // w0_i = Rz(eta) Rx(beta) u (Oc5Geometry::w0, written out): Rx(beta) u =
            // (0, sin beta, −cos beta), then Rz(eta).
            let (sb, cb) = g.upper_beta_rad[i].sin_cos();
            let (se, ce) = g.upper_eta_rad[i].sin_cos();
            let w = r_o * Vector3::new(-se * sb, ce * sb, -cb);
            let (s1, c1) = g.upper_alpha1_rad[i].sin_cos();
            let (s2, c2) = g.upper_alpha2_rad[i].sin_cos();
            // Third row of eq. 2.7 (= eq. 2.10).
            let cos_t2 = (w.z + c1 * c2) / (s1 * s2);
            if cos_t2.is_nan() || cos_t2.abs() > 1.0 + 1e-12 {
                return Err(KinematicsError::NoSolution {
                    what: UPPER_UNREACHABLE[i],
                });
            }
            let cos_t2 = cos_t2.clamp(-1.0, 1.0);
            let sin_t2 = g.upper_branch[i].sign() * (1.0 - cos_t2 * cos_t2).sqrt();
            // a = Rx(alpha1) Rz(theta2) Rx(alpha2) u, expanded.
            let ax = -s2 * sin_t2;
            let ay = c1 * s2 * cos_t2 + s1 * c2;
            let cross = ax * w.y - ay * w.x;
            let dot = ax * w.x + ay * w.y;
            if cross.hypot(dot) < DEGENERATE {
                return Err(KinematicsError::Singular);
            }
            let theta1 = cross.atan2(dot);
            let norm = cross.hypot(dot);
            let (st1, ct1) = (cross / norm, dot / norm);
            sol.theta1_rad[i] = wrap_pi(theta1);
            sol.theta2_rad[i] = sin_t2.atan2(cos_t2);
            sol.v[i] = [-st1 * s1, ct1 * s1, -c1];
            sol.w[i] = [w.x, w.y, w.z];
        }
        let (jx, jq) = upper_closure_matrices(&sol);
        sol.jx_det = jx.determinant();
        sol.jq_det = jq.x * jq.y * jq.z;
        sol.jacobian_det = sol.jx_det * sol.jq_det;
        Ok(sol)
    }

    fn upper_closure_matrices(sol: &UpperSolution) -> (Matrix3<f64>, Vector3<f64>) {
        let mut jx = Matrix3::zeros();
        let mut jq = Vector3::zeros();
        for i in 0..3 {
            let n = Vector3::from(sol.v[i]).cross(&Vector3::from(sol.w[i]));
            jx.set_row(i, &n.transpose());
            jq[i] = T.dot(&n);
        }
        (jx, jq)
    }

    pub fn upper_jacobian_at(sol: &UpperSolution) -> Result<Matrix3<f64>, KinematicsError> {
        let (jx, jq) = upper_closure_matrices(sol);
        if jx.determinant().abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        let jx_inv = jx.try_inverse().ok_or(KinematicsError::Singular)?;
        Ok(jx_inv * Matrix3::from_diagonal(&jq))
    }

    const LOWER_UNREACHABLE: [&str; 3] = [
        "bottom leg 0 cannot reach its middle-link axis (angle between p_0 and r_0 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
        "bottom leg 1 cannot reach its middle-link axis (angle between p_1 and r_1 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
        "bottom leg 2 cannot reach its middle-link axis (angle between p_2 and r_2 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
    ];

    const THETA_NAMES: [&str; 3] = ["theta1_rad[0]", "theta1_rad[1]", "theta1_rad[2]"];
    pub fn lower_inverse(
        g: &Oc5Geometry,
        pose: &LowerPose,
        theta1_rad: &[f64; 3],
    ) -> Result<LowerSolution, KinematicsError> {
        g.validate()?;
        if !pose.varphi_rad.is_finite() {
            return Err(KinematicsError::NonFinite {
                field: "varphi_rad",
            });
        }
        if !pose.sigma_rad.is_finite() {
            return Err(KinematicsError::NonFinite { field: "sigma_rad" });
        }
        for i in 0..3 {
            if !theta1_rad[i].is_finite() {
                return Err(KinematicsError::NonFinite {
                    field: THETA_NAMES[i],
                });
            }
        }
        let rb = lower_rotation(pose);
        let [gamma1, gamma2, gamma3] = g.bottom_gamma_rad;
        let (s1, c1) = gamma1.sin_cos();
        let (s2, c2) = gamma2.sin_cos();
        let mut sol = LowerSolution {
            phi1_rad: [0.0; 3],
            phi2_rad: [0.0; 3],
            p: [[0.0; 3]; 3],
            q: [[0.0; 3]; 3],
            r: [[0.0; 3]; 3],
            theta1_rad: *theta1_rad,
            jacobian_det: 0.0,
            jq_det: 0.0,
            jx_det: 0.0,
        };
        let (s3, c3) = gamma3.sin_cos();
        let mut d = [0.0; 3];
        for i in 0..3 {
            // r_i = Rb_o Rz(theta1 + offset) Rx(gamma3) t, Rx(gamma3) t = (0, −sin gamma3, cos gamma3)
            let (st, ct) = (theta1_rad[i] + g.bottom_theta1_offset_rad[i]).sin_cos();
            let r = rb * Vector3::new(st * s3, -ct * s3, c3);
            let base = g.bottom_base(i);
            let rp = base.transpose() * r;
            let cos_p2 = (c1 * c2 - rp.z) / (s1 * s2);
            if cos_p2.is_nan() || cos_p2.abs() > 1.0 + 1e-12 {
                return Err(KinematicsError::NoSolution {
                    what: LOWER_UNREACHABLE[i],
                });
            }
            let cos_p2 = cos_p2.clamp(-1.0, 1.0);
            let sin_p2 = g.bottom_branch[i].sign() * (1.0 - cos_p2 * cos_p2).sqrt();
            // b = Rx(gamma1) Rz(phi2) Rx(gamma2) t, expanded (in-plane part).
            let bx = s2 * sin_p2;
            let by = -c1 * s2 * cos_p2 - s1 * c2;
            let cross = bx * rp.y - by * rp.x;
            let dot = bx * rp.x + by * rp.y;
            if cross.hypot(dot) < 1e-12 {
                return Err(KinematicsError::Singular);
            }
            let phi1 = cross.atan2(dot);
            let norm = cross.hypot(dot);
            let (sp1, cp1) = (cross / norm, dot / norm);
            let q = base * Vector3::new(s1 * sp1, -s1 * cp1, c1);
            let p = base.column(2).into_owned();
            d[i] = p.dot(&q.cross(&r));
            sol.phi1_rad[i] = wrap_pi(phi1);
            sol.phi2_rad[i] = sin_p2.atan2(cos_p2);
            sol.p[i] = [p.x, p.y, p.z];
            sol.q[i] = [q.x, q.y, q.z];
            sol.r[i] = [r.x, r.y, r.z];
        }
        sol.jx_det = closure_matrices_free(&rb, &sol).determinant();
        sol.jq_det = d[0] * d[1] * d[1] * d[2] * d[2];
        sol.jacobian_det = sol.jx_det * sol.jq_det;
        Ok(sol)
    }

    fn closure_matrices(
        pose: &LowerPose,
        sol: &LowerSolution,
    ) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
        let rb = lower_rotation(pose);
        let axis_t = rb * T;
        let e_x = Vector3::x();
        let e_y = rx(pose.varphi_rad) * Vector3::y();
        let mut jx = SMatrix::<f64, 5, 5>::zeros();
        let mut jq = SVector::<f64, 5>::zeros();
        let mut row = 0;
        for i in 0..3 {
            let p = Vector3::from(sol.p[i]);
            let q = Vector3::from(sol.q[i]);
            let r = Vector3::from(sol.r[i]);
            let qr = q.cross(&r);
            let pr = p.cross(&r);
            let d = p.dot(&qr);
            let mut put = |n: Vector3<f64>, jq_entry: f64| {
                jx[(row, 0)] = n.dot(&e_x);
                jx[(row, 1)] = n.dot(&e_y);
                jx[(row, 2 + i)] = n.dot(&axis_t);
                jq[row] = jq_entry;
                row += 1;
            };
            put(qr, d);
            if i > 0 {
                put(pr, -d);
            }
        }
        (jx, jq)
    }

    fn closure_matrices_free(rb: &Matrix3<f64>, sol: &LowerSolution) -> SMatrix<f64, 5, 5> {
        let (a1, a2, axis_t) = (rb * Vector3::x(), rb * Vector3::y(), rb * T);
        let mut jx = SMatrix::<f64, 5, 5>::zeros();
        let mut row = 0;
        for i in 0..3 {
            let p = Vector3::from(sol.p[i]);
            let q = Vector3::from(sol.q[i]);
            let r = Vector3::from(sol.r[i]);
            let normals = [q.cross(&r), p.cross(&r)];
            for n in normals.iter().take(if i == 0 { 1 } else { 2 }) {
                jx[(row, 0)] = n.dot(&a1);
                jx[(row, 1)] = n.dot(&a2);
                jx[(row, 2 + i)] = n.dot(&axis_t);
                row += 1;
            }
        }
        jx
    }

    pub fn lower_jacobian_at(
        pose: &LowerPose,
        sol: &LowerSolution,
    ) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
        let (jx, jq) = closure_matrices(pose, sol);
        if jx.determinant().abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        let jx_inv = jx.try_inverse().ok_or(KinematicsError::Singular)?;
        Ok(jx_inv * SMatrix::<f64, 5, 5>::from_diagonal(&jq))
    }
}

fn check_upper(g: &Oc5Geometry, model: &Oc5Model, pose: &UpperPose) {
    let want = reference::upper_inverse(g, pose);
    assert_eq!(oc5::upper_inverse(g, pose), want, "{pose:?}");
    assert_eq!(model.upper_inverse(pose), want, "{pose:?}");
    assert_eq!(UpperModel::new(g).unwrap().inverse(pose), want, "{pose:?}");
    let jw = want.and_then(|s| reference::upper_jacobian_at(&s));
    assert_eq!(oc5::upper_jacobian(g, pose), jw, "{pose:?}");
    assert_eq!(model.upper_jacobian(pose), jw, "{pose:?}");
    if let Ok(s) = want {
        assert_eq!(model.upper_jacobian_at(&s), jw, "{pose:?}");
        assert_eq!(oc5::upper_jacobian_at(&s), jw, "{pose:?}");
    }
}

fn check_lower(g: &Oc5Geometry, model: &Oc5Model, pose: &LowerPose, theta1: &[f64; 3]) {
    let want = reference::lower_inverse(g, pose, theta1);
    assert_eq!(
        oc5::lower_inverse(g, pose, theta1),
        want,
        "{pose:?} {theta1:?}"
    );
    assert_eq!(
        model.lower_inverse(pose, theta1),
        want,
        "{pose:?} {theta1:?}"
    );
    assert_eq!(LowerModel::new(g).unwrap().inverse(pose, theta1), want);
    let jw = want.and_then(|s| reference::lower_jacobian_at(pose, &s));
    assert_eq!(
        oc5::lower_jacobian(g, pose, theta1),
        jw,
        "{pose:?} {theta1:?}"
    );
    assert_eq!(
        model.lower_jacobian(pose, theta1),
        jw,
        "{pose:?} {theta1:?}"
    );
    if let Ok(s) = want {
        assert_eq!(model.lower_jacobian_at(pose, &s), jw);
        assert_eq!(oc5::lower_jacobian_at(pose, &s), jw);
    }
}

fn check_both(g: &Oc5Geometry, pu: &UpperPose, pl: &LowerPose) {
    let model = Oc5Model::new(g).unwrap();
    check_upper(g, &model, pu);
    let want = reference::upper_inverse(g, pu).and_then(|u| {
        check_lower(g, &model, pl, &u.theta1_rad);
        Ok(oc5::Oc5Solution {
            upper: u,
            lower: reference::lower_inverse(g, pl, &u.theta1_rad)?,
        })
    });
    assert_eq!(oc5::inverse(g, pu, pl), want);
    assert_eq!(model.inverse(pu, pl), want);
    if let Ok(s) = want {
        let jw = reference::upper_jacobian_at(&s.upper)
            .and_then(|ju| Ok((ju, reference::lower_jacobian_at(pl, &s.lower)?)));
        assert_eq!(model.jacobians_at(pl, &s), jw);
        assert_eq!(
            model.check_solution_not_near_singular(&s),
            oc5::check_solution_not_near_singular(g, &s)
        );
        assert_eq!(
            model.is_singular(s.upper.jacobian_det, s.lower.jacobian_det),
            oc5::is_singular(g, s.upper.jacobian_det, s.lower.jacobian_det)
        );
    }
    assert_eq!(
        model.check_not_near_singular(pu, pl),
        oc5::check_not_near_singular(g, pu, pl)
    );
}

/// The default geometry and a few others (other branches, link angles, ground angles).
fn geometries() -> Vec<Oc5Geometry> {
    let d = Oc5Geometry::default();
    let mut other = d;
    other.upper_branch = [
        LegBranch::Negative,
        LegBranch::Positive,
        LegBranch::Positive,
    ];
    other.bottom_branch = [
        LegBranch::Negative,
        LegBranch::Positive,
        LegBranch::Negative,
    ];
    other.upper_alpha1_rad = [1.3, 1.5, 1.45];
    other.upper_alpha2_rad = [1.7, 1.6, 1.65];
    other.upper_eta_rad = [0.1, 1.4, -0.2];
    other.bottom_gamma_rad = [1.4, 1.7, 0.5];
    other.bottom_kappa_rad = [2.0, 1.8, 3.9];
    other.bottom_epsilon_rad = [-3.0, -2.7, -3.6];
    other.bottom_theta1_offset_rad = [1.5, 1.6, 1.7];
    vec![d, other]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn model_and_free_functions_equal_the_original_everywhere(
        zeta in -4.0..4.0f64, psi in -4.0..4.0f64, xi in -4.0..4.0f64,
        varphi in -4.0..4.0f64, sigma in -4.0..4.0f64, which in 0usize..2,
    ) {
        let g = geometries()[which];
        check_both(
            &g,
            &UpperPose { zeta_rad: zeta, psi_rad: psi, xi_rad: xi },
            &LowerPose { varphi_rad: varphi, sigma_rad: sigma },
        );
    }

    #[test]
    fn lower_equals_the_original_for_any_theta1(
        varphi in -4.0..4.0f64, sigma in -4.0..4.0f64,
        t0 in -10.0..10.0f64, t1 in -10.0..10.0f64, t2 in -10.0..10.0f64, which in 0usize..2,
    ) {
        let g = geometries()[which];
        let model = Oc5Model::new(&g).unwrap();
        check_lower(&g, &model, &LowerPose { varphi_rad: varphi, sigma_rad: sigma }, &[t0, t1, t2]);
    }
}

#[test]
fn equal_to_the_original_on_the_workspace_sweep_grid() {
    // Every pose the 1° workspace sweep visits (the usable ranges and their ends).
    let g = Oc5Geometry::default();
    let neutral = NEUTRAL_MOVEMENTS.to_array();
    for j in 0..5 {
        for k in -180..=180 {
            let mut q = neutral;
            q[j] += f64::from(k) * PI / 180.0;
            let (pu, pl) = movements_to_poses(&Movements::from_array(q));
            check_both(&g, &pu, &pl);
        }
    }
}

#[test]
fn equal_to_the_original_on_errors() {
    let g = Oc5Geometry::default();
    let (pu, pl) = movements_to_poses(&NEUTRAL_MOVEMENTS);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        check_both(
            &g,
            &UpperPose {
                zeta_rad: bad,
                ..pu
            },
            &pl,
        );
        check_both(&g, &UpperPose { psi_rad: bad, ..pu }, &pl);
        check_both(&g, &UpperPose { xi_rad: bad, ..pu }, &pl);
        check_both(
            &g,
            &pu,
            &LowerPose {
                varphi_rad: bad,
                ..pl
            },
        );
        check_both(
            &g,
            &pu,
            &LowerPose {
                sigma_rad: bad,
                ..pl
            },
        );
        let model = Oc5Model::new(&g).unwrap();
        check_lower(&g, &model, &pl, &[0.1, bad, 0.3]);
        assert_eq!(
            model.upper_inverse_rotation(&nalgebra::Matrix3::from_element(bad)),
            reference::upper_inverse_rotation(&g, &nalgebra::Matrix3::from_element(bad))
        );
    }
    // An invalid geometry: the free functions report it (after a bad upper pose, as before),
    // and no model can be built from it.
    let mut bad_g = g;
    bad_g.bottom_gamma_rad[1] = 0.0;
    assert_eq!(
        Oc5Model::new(&bad_g),
        Err(KinematicsError::InvalidGeometry {
            field: "bottom_gamma_rad[1]"
        })
    );
    assert_eq!(UpperModel::new(&bad_g).err(), Oc5Model::new(&bad_g).err());
    assert_eq!(LowerModel::new(&bad_g).err(), Oc5Model::new(&bad_g).err());
    for (u, l) in [
        (pu, pl),
        (
            UpperPose {
                psi_rad: f64::NAN,
                ..pu
            },
            pl,
        ),
        (
            pu,
            LowerPose {
                sigma_rad: f64::NAN,
                ..pl
            },
        ),
    ] {
        let want = reference::upper_inverse(&bad_g, &u);
        assert_eq!(oc5::upper_inverse(&bad_g, &u), want);
        assert_eq!(
            oc5::upper_jacobian(&bad_g, &u),
            want.map(|_| unreachable!())
        );
        let wl = reference::lower_inverse(&bad_g, &l, &[0.0; 3]);
        assert_eq!(oc5::lower_inverse(&bad_g, &l, &[0.0; 3]), wl);
        assert_eq!(oc5::inverse(&bad_g, &u, &l), want.map(|_| unreachable!()));
        assert_eq!(
            oc5::check_not_near_singular(&bad_g, &u, &l),
            want.map(|_| unreachable!())
        );
    }
}
