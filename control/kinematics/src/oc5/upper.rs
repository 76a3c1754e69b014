//! Upper 3-RRR spherical manipulator (elbow centre), 001 §2.1 and §3.1.
//!
//! Leg `i` (eqs. 2.2–2.7, with the garbled `Rot_x(alpha_1)` read as `Rot_x(alpha1_i)`):
//!
//! ```text
//! u    = (0, 0, −1)
//! v_i  = Rz(theta1_i) Rx(alpha1_i) u
//! wf_i = Rz(theta1_i) Rx(alpha1_i) Rz(theta2_i) Rx(alpha2_i) u
//! w_i  = R_o w0_i,   R_o = Rz(zeta) Ry(psi) Rz(xi)   (eq. 2.3; printed "Rz(zeta)" twice)
//! ```
//!
//! All three first axes are coaxial with `u`: they are the imaginary joints `theta1_i`, i.e.
//! the rotation of leg `i`'s long middle link about the upper arm. `R_o` is the forearm
//! platform's orientation relative to the upper-arm frame (eq. 3.4: `R_u = Rb_o R_o`).
//!
//! **Inverse kinematics (derived here; eqs. 2.8–2.10 are partly garbled).** The third row of
//! `wf_i = w_i` does not contain `theta1_i`:
//! `wz_i = −cos alpha1 cos alpha2 + cos theta2 sin alpha1 sin alpha2` (eq. 2.10), so
//! `cos theta2_i = (wz_i + cos alpha1 cos alpha2) / (sin alpha1 sin alpha2)`; the leg reaches
//! iff `|cos theta2_i| ≤ 1`, i.e. the angle between `u` and `w_i` lies in
//! `[|alpha1 − alpha2|, alpha1 + alpha2]`. The geometry's [`super::LegBranch`] picks the sign
//! of `sin theta2_i` (default `(+, +, −)`, legs 0 and 2 being mirror images; see
//! [`super::workspace`]). Then
//! `a = Rx(alpha1) Rz(theta2) Rx(alpha2) u` is known and `Rz(theta1) a = w` gives `theta1` as
//! the angle from `(a_x, a_y)` to `(w_x, w_y)` — equivalent to the thesis' half-angle solution
//! but without its division by `cos theta1`. `theta1_i`, `theta2_i` are reported in `(−pi, pi]`.
//!
//! **Jacobian (eqs. 3.3, 3.7–3.9, signs re-derived).** `Rz(theta1)` turns about `+z = −u`, and
//! the second and third joints about `−v_i` and `−w_i`, so the platform's angular velocity
//! relative to the upper-arm frame is `omega = theta1' e_z − theta2' v_i − theta3' w_i`. Dotting
//! with `n_i = v_i × w_i` removes the passive rates (eq. 3.8):
//! `n_i · omega = (e_z · n_i) theta1_i'`, i.e. `J_x omega = J_q theta1'` with rows
//! `J_x[i] = n_i^T` and `J_q = diag(e_z · n_i)`.
//!
//! [`upper_jacobian`] returns `J_u = J_x^-1 J_q`: **`omega = J_u · theta1'`**, `omega` being the
//! platform angular velocity relative to the upper-arm frame, expressed in that frame
//! (`R_o' R_o^T = [omega]×`). Use [`upper_euler_rate_matrix`] to convert to Z-Y-Z rates
//! (`omega = E · (zeta', psi', xi')`), which is the thesis' form `J_x,u` of eq. 3.7.
//!
//! The singularity measure [`UpperSolution::jacobian_det`] is `det J_q · det J_x`: it vanishes
//! both where a leg is stretched or folded (`theta2_i ∈ {0, pi}`, `det J_q = 0`, the "inverse"
//! singularity) and where the platform gains a freedom (`det J_x = 0`, "direct" singularity).
//! It is not `det J_u = det J_q / det J_x`.

use nalgebra::{Matrix3, Vector3};

use super::{KinematicsError, Oc5Geometry, Report, T, U, ry, rz, wrap_atan2};

/// Z-Y-Z angles of the upper platform (eq. 2.3): `R_o = Rz(zeta) Ry(psi) Rz(xi)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpperPose {
    /// First rotation, about the upper-arm axis (internal/external rotation), rad.
    pub zeta_rad: f64,
    /// Second rotation, about the rotated `y` axis (`pi −` elbow flexion), rad.
    pub psi_rad: f64,
    /// Third rotation, about the platform axis (pronation/supination), rad.
    pub xi_rad: f64,
}

impl UpperPose {
    /// `R_o = Rz(zeta) Ry(psi) Rz(xi)` (eq. 2.3).
    pub fn rotation(&self) -> Matrix3<f64> {
        rz(self.zeta_rad) * ry(self.psi_rad) * rz(self.xi_rad)
    }

    /// The end-effector (forearm) direction `O_r = R_o u` (eq. 2.3).
    pub fn end_effector(&self) -> Vector3<f64> {
        self.rotation() * U
    }
}

/// Z-Y-Z pose equivalent to the Euler–Rodrigues parametrisation of eqs. 4.1–4.2:
/// `Rot(vp, psi) · Rot(zz, xi)` with `vp = (−sin zeta, cos zeta, 0)`.
///
/// Since `vp = Rz(zeta) e_y`, `Rot(vp, psi) = Rz(zeta) Ry(psi) Rz(−zeta)`, so the product is
/// the Z-Y-Z pose `(zeta, psi, xi − zeta)`.
pub fn upper_pose_from_rodrigues(zeta_rad: f64, psi_rad: f64, xi_rad: f64) -> UpperPose {
    UpperPose {
        zeta_rad,
        psi_rad,
        xi_rad: xi_rad - zeta_rad,
    }
}

/// Inverse kinematic solution of the upper manipulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpperSolution {
    /// Imaginary (input) joint angles `theta1_i`, rad, in `(−pi, pi]`.
    pub theta1_rad: [f64; 3],
    /// Passive middle joint angles `theta2_i`, rad, in `(−pi, pi]`, sign per the branch.
    pub theta2_rad: [f64; 3],
    /// Unit middle axes `v_i` (upper-arm frame).
    pub v: [[f64; 3]; 3],
    /// Unit platform axes `w_i = R_o w0_i` (upper-arm frame).
    pub w: [[f64; 3]; 3],
    /// Singularity measure `det J_q,u · det J_x,u` (dimensionless; see the module docs).
    pub jacobian_det: f64,
    /// `det J_q,u = prod_i e_z · (v_i × w_i)` (zero at leg stretch/fold singularities).
    pub jq_det: f64,
    /// `det J_x,u = det [v_i × w_i]` (zero at direct/platform singularities).
    pub jx_det: f64,
}

const UNREACHABLE: [&str; 3] = [
    "upper leg 0 cannot reach its platform axis (angle between u and w_0 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
    "upper leg 1 cannot reach its platform axis (angle between u and w_1 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
    "upper leg 2 cannot reach its platform axis (angle between u and w_2 outside [|alpha1 - alpha2|, alpha1 + alpha2])",
];

/// Below this the in-plane part of a leg vector is zero: `theta1` is undefined (the leg is
/// stretched along the `u` axis, a singularity).
const DEGENERATE: f64 = 1e-12;

pub(crate) fn check_pose(p: &UpperPose) -> Result<(), KinematicsError> {
    if !p.zeta_rad.is_finite() {
        return Err(KinematicsError::NonFinite { field: "zeta_rad" });
    }
    if !p.psi_rad.is_finite() {
        return Err(KinematicsError::NonFinite { field: "psi_rad" });
    }
    if !p.xi_rad.is_finite() {
        return Err(KinematicsError::NonFinite { field: "xi_rad" });
    }
    Ok(())
}

/// Inverse kinematics `wf_i = w_i` (eqs. 2.8–2.10, derivation in the module docs).
///
/// Errors: [`KinematicsError::NonFinite`] for a non-finite pose,
/// [`KinematicsError::NoSolution`] naming the leg that cannot reach,
/// [`KinematicsError::Singular`] where a leg lies along the `u` axis so `theta1_i` is
/// undefined. Exactly singular poses of the Jacobian are *not* refused here: check
/// [`UpperSolution::jacobian_det`] (see [`super::is_singular`]).
///
/// Validates `g` and works out its trigonometry on every call; a caller solving many poses
/// of one geometry should build an [`UpperModel`] (or [`super::Oc5Model`]) once instead
/// (same results).
pub fn upper_inverse(g: &Oc5Geometry, pose: &UpperPose) -> Result<UpperSolution, KinematicsError> {
    check_pose(pose)?;
    upper_inverse_rotation(g, &pose.rotation())
}

/// [`upper_inverse`] for a platform rotation matrix `R_o` (assumed orthonormal).
pub fn upper_inverse_rotation(
    g: &Oc5Geometry,
    r_o: &Matrix3<f64>,
) -> Result<UpperSolution, KinematicsError> {
    UpperModel::new(g)?.inverse_rotation(r_o)
}

/// The geometry-only quantities of one upper leg.
#[derive(Debug, Clone, Copy, PartialEq)]
struct UpperLeg {
    /// `w0_i = Rz(eta_i) Rx(beta_i) u` ([`Oc5Geometry::w0`], written out).
    w0: Vector3<f64>,
    /// `sin alpha1_i`, `cos alpha1_i`, `sin alpha2_i`.
    s1: f64,
    c1: f64,
    s2: f64,
    /// `cos alpha1_i sin alpha2_i`, `cos alpha1_i cos alpha2_i`, `sin alpha1_i sin alpha2_i`,
    /// `sin alpha1_i cos alpha2_i`.
    c1s2: f64,
    c1c2: f64,
    s1s2: f64,
    s1c2: f64,
    /// [`super::LegBranch::sign`] of the leg.
    sign: f64,
}

/// The upper manipulator with its geometry's trigonometry worked out once (validated
/// [`Oc5Geometry`]): [`UpperModel::inverse`] gives the same results as [`upper_inverse`] without
/// the 12 geometry `sin_cos` and the validation per call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpperModel {
    legs: [UpperLeg; 3],
}

impl UpperModel {
    /// Validates `g` ([`Oc5Geometry::validate`]) and precomputes its upper legs.
    pub fn new(g: &Oc5Geometry) -> Result<Self, KinematicsError> {
        g.validate()?;
        Ok(Self::from_validated(g))
    }

    /// [`UpperModel::new`] for a geometry already validated.
    pub(crate) fn from_validated(g: &Oc5Geometry) -> Self {
        let leg = |i: usize| {
            // w0_i = Rz(eta) Rx(beta) u: Rx(beta) u = (0, sin beta, −cos beta), then Rz(eta).
            let (sb, cb) = g.upper_beta_rad[i].sin_cos();
            let (se, ce) = g.upper_eta_rad[i].sin_cos();
            let (s1, c1) = g.upper_alpha1_rad[i].sin_cos();
            let (s2, c2) = g.upper_alpha2_rad[i].sin_cos();
            UpperLeg {
                w0: Vector3::new(-se * sb, ce * sb, -cb),
                s1,
                c1,
                s2,
                c1s2: c1 * s2,
                c1c2: c1 * c2,
                s1s2: s1 * s2,
                s1c2: s1 * c2,
                sign: g.upper_branch[i].sign(),
            }
        };
        Self {
            legs: [leg(0), leg(1), leg(2)],
        }
    }

    /// [`upper_inverse`] with the precomputed geometry.
    #[inline]
    pub fn inverse(&self, pose: &UpperPose) -> Result<UpperSolution, KinematicsError> {
        check_pose(pose)?;
        self.inverse_rotation(&pose.rotation())
    }

    /// [`upper_inverse_rotation`] with the precomputed geometry.
    #[inline]
    pub fn inverse_rotation(&self, r_o: &Matrix3<f64>) -> Result<UpperSolution, KinematicsError> {
        self.solve(r_o, Report::Full)
    }

    /// [`UpperModel::inverse_rotation`] filling in what `report` asks for (the same values
    /// where filled in).
    #[inline]
    pub(crate) fn solve(
        &self,
        r_o: &Matrix3<f64>,
        report: Report,
    ) -> Result<UpperSolution, KinematicsError> {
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
        for (i, leg) in self.legs.iter().enumerate() {
            let w = r_o * leg.w0;
            // Third row of eq. 2.7 (= eq. 2.10).
            let cos_t2 = (w.z + leg.c1c2) / leg.s1s2;
            if cos_t2.is_nan() || cos_t2.abs() > 1.0 + 1e-12 {
                return Err(KinematicsError::NoSolution {
                    what: UNREACHABLE[i],
                });
            }
            let cos_t2 = cos_t2.clamp(-1.0, 1.0);
            let sin_t2 = leg.sign * (1.0 - cos_t2 * cos_t2).sqrt();
            // a = Rx(alpha1) Rz(theta2) Rx(alpha2) u, expanded.
            let ax = -leg.s2 * sin_t2;
            let ay = leg.c1s2 * cos_t2 + leg.s1c2;
            let cross = ax * w.y - ay * w.x;
            let dot = ax * w.x + ay * w.y;
            let norm = cross.hypot(dot);
            if norm < DEGENERATE {
                return Err(KinematicsError::Singular);
            }
            let theta1 = cross.atan2(dot);
            let (st1, ct1) = (cross / norm, dot / norm);
            sol.theta1_rad[i] = wrap_atan2(theta1);
            sol.theta2_rad[i] = match report {
                Report::Full => sin_t2.atan2(cos_t2),
                Report::AxesOnly => f64::NAN,
            };
            sol.v[i] = [-st1 * leg.s1, ct1 * leg.s1, -leg.c1];
            sol.w[i] = [w.x, w.y, w.z];
        }
        if report == Report::AxesOnly {
            sol.jx_det = f64::NAN;
            sol.jq_det = f64::NAN;
            sol.jacobian_det = f64::NAN;
            return Ok(sol);
        }
        let (jx, jq) = closure_matrices(&sol);
        sol.jx_det = jx.determinant();
        sol.jq_det = jq.x * jq.y * jq.z;
        sol.jacobian_det = sol.jx_det * sol.jq_det;
        Ok(sol)
    }

    /// [`upper_jacobian`] with the precomputed geometry (solves the pose; with a solution at
    /// hand use [`upper_jacobian_at`]).
    pub fn jacobian(&self, pose: &UpperPose) -> Result<Matrix3<f64>, KinematicsError> {
        upper_jacobian_at(&self.inverse(pose)?)
    }
}

/// `(J_x, diag J_q)` of eq. 3.8: rows `n_i^T = (v_i × w_i)^T`, diagonal `e_z · n_i`.
#[inline]
fn closure_matrices(sol: &UpperSolution) -> (Matrix3<f64>, Vector3<f64>) {
    let mut jx = Matrix3::zeros();
    let mut jq = Vector3::zeros();
    for i in 0..3 {
        let n = Vector3::from(sol.v[i]).cross(&Vector3::from(sol.w[i]));
        jx.set_row(i, &n.transpose());
        jq[i] = T.dot(&n);
    }
    (jx, jq)
}

/// Upper Jacobian `J_u` with `omega = J_u · theta1'` (eqs. 3.7–3.9; convention in the module
/// docs). Fails with [`KinematicsError::Singular`] where `J_x,u` cannot be inverted.
pub fn upper_jacobian(g: &Oc5Geometry, pose: &UpperPose) -> Result<Matrix3<f64>, KinematicsError> {
    let sol = upper_inverse(g, pose)?;
    upper_jacobian_at(&sol)
}

/// [`upper_jacobian`] for a solution already computed.
#[inline]
pub fn upper_jacobian_at(sol: &UpperSolution) -> Result<Matrix3<f64>, KinematicsError> {
    let (jx, jq) = closure_matrices(sol);
    if jx.determinant().abs() < 1e-12 {
        return Err(KinematicsError::Singular);
    }
    let jx_inv = jx.try_inverse().ok_or(KinematicsError::Singular)?;
    Ok(jx_inv * Matrix3::from_diagonal(&jq))
}

/// Inverse upper Jacobian `theta1' = J_u^-1 · omega`, formed without inversion:
/// row `i` is `n_i^T / (e_z · n_i)`. Fails with [`KinematicsError::Singular`] at a leg
/// stretch/fold singularity.
pub fn upper_inverse_jacobian_at(sol: &UpperSolution) -> Result<Matrix3<f64>, KinematicsError> {
    let (mut jx, jq) = closure_matrices(sol);
    for i in 0..3 {
        if jq[i].abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        for c in 0..3 {
            jx[(i, c)] /= jq[i];
        }
    }
    Ok(jx)
}

/// `E` with `omega = E · (zeta', psi', xi')` for `R_o = Rz(zeta) Ry(psi) Rz(xi)`:
/// columns `e_z`, `Rz(zeta) e_y`, `Rz(zeta) Ry(psi) e_z` (eq. 3.5 written out).
pub fn upper_euler_rate_matrix(pose: &UpperPose) -> Matrix3<f64> {
    euler_rate_matrix(pose.zeta_rad.sin_cos(), pose.psi_rad.sin_cos())
}

/// [`upper_euler_rate_matrix`] from `(sin, cos)` of `zeta` and of `psi`.
#[inline]
pub(crate) fn euler_rate_matrix((sz, cz): (f64, f64), (sp, cp): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(0.0, -sz, cz * sp, 0.0, cz, sz * sp, 1.0, 0.0, cp)
}

/// Factors `(m_i, d_i)` of the passive middle-joint rates for a platform angular velocity
/// `omega` (upper-arm frame), `theta2_i' = −omega · m_i / d_i`: dot
/// `omega = theta1' e_z − theta2' v − theta3' w` with `m_i = e_z × w_i`, `d_i = v_i · m_i`.
/// Used by the dynamics (once per configuration, for any number of rates); `None` where a leg
/// is singular.
pub(crate) fn theta2_rate_factors(sol: &UpperSolution) -> Option<[(Vector3<f64>, f64); 3]> {
    let mut out = [(Vector3::zeros(), 0.0); 3];
    for i in 0..3 {
        let w = Vector3::from(sol.w[i]);
        let m = T.cross(&w);
        let d = Vector3::from(sol.v[i]).dot(&m);
        if d.abs() < 1e-12 {
            return None;
        }
        out[i] = (m, d);
    }
    Some(out)
}
