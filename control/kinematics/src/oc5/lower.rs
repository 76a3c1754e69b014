//! Bottom 3-RRRR spherical manipulator (shoulder centre), 001 §2.2 and §3.2.
//!
//! Leg `i` (eqs. 2.11–2.15; eq. 2.15 prints `Rot_x(varphi_1)` and `Rot_x(gamma_2)` for the
//! link angles, read as `gamma1`, `gamma2`; `rho_i` is the ground azimuth `kappa_i`):
//!
//! ```text
//! t     = (0, 0, 1)
//! Rb_o  = Rx(varphi) Ry(sigma)                                   (eq. 2.12)
//! r_i   = Rb_o Rz(theta1_i + offset_i) Rx(gamma3) t              (eq. 2.13, offset of §4.3)
//! p_i   = Rz(kappa_i) Rx(epsilon_i) t                            (eq. 2.15)
//! q_i   = Rz(kappa_i) Rx(epsilon_i) Rz(phi1_i) Rx(gamma1) t
//! rf_i  = Rz(kappa_i) Rx(epsilon_i) Rz(phi1_i) Rx(gamma1) Rz(phi2_i) Rx(gamma2) t
//! ```
//!
//! **Inverse kinematics (derived here; eq. 2.16 is garbled).** With `B_i = Rz(kappa_i)
//! Rx(epsilon_i)` and `r' = B_i^T r_i`, the third row of `rf_i = r_i` gives
//! `r'_z = cos gamma1 cos gamma2 − sin gamma1 sin gamma2 cos phi2_i`; the [`super::LegBranch`]
//! picks the sign of `sin phi2_i` (default positive), then `phi1_i` is the angle from the
//! in-plane part of `b = Rx(gamma1) Rz(phi2) Rx(gamma2) t` to that of `r'`.
//!
//! **Jacobian (eqs. 3.15–3.21, elimination re-derived).** Leg `i`'s long middle link has the
//! orientation `Rb_o Rz(theta1_i)`, hence the angular velocity `Omega_i = omega_b +
//! theta1_i' T` with `T = Rb_o t` and `omega_b = varphi' e_x + sigma' Rx(varphi) e_y`; from the
//! ground, the same link turns at `phi1' p_i + phi2' q_i + phi3' r_i` (eq. 3.15). Dotting with
//! `q_i × r_i` keeps only `phi1'`, dotting with `p_i × r_i` only `phi2'`:
//!
//! ```text
//! (q_i × r_i) · Omega_i = D_i phi1_i',   (p_i × r_i) · Omega_i = −D_i phi2_i',   D_i = p_i · (q_i × r_i)
//! ```
//!
//! The thesis takes, for legs 2 and 3, the `x`/`y` components of the `× r_i` equation
//! (eqs. 3.18–3.19, 3.21), which adds an artificial singularity where `r_iz = 0`; our two
//! projections span the same equations and give a diagonal `J_q,b`. With
//! `x_b = (varphi, sigma, theta1_1, theta1_2, theta1_3)` and actuated
//! `q_b = (phi1_1, phi1_2, phi2_2, phi1_3, phi2_3)` (eq. 3.24, 1-based leg numbers as printed;
//! our arrays are 0-based), `J_x,b x_b' = J_q,b q_b'` (eq. 3.20); rows: leg 0 `phi1`, leg 1
//! `phi1`, leg 1 `phi2`, leg 2 `phi1`, leg 2 `phi2`.
//!
//! [`lower_jacobian`] returns the 5×5 `J_b = J_x,b^-1 J_q,b`: **`x_b' = J_b · q_b'`** (the
//! thesis' size; the 2×2 block for `(varphi, sigma)` alone would ignore the imaginary joints).
//! The singularity measure [`LowerSolution::jacobian_det`] is `det J_q,b · det J_x,b` with
//! `J_x,b` written for the coordinate-free outputs `(omega_b · a_x, omega_b · a_y,
//! Omega_i · T)` (`a_x`, `a_y` the upper-arm frame's axes): the thesis coordinates
//! `(varphi, sigma)` of eq. 2.12 have a gimbal at `sigma = ±90°` (`det J_x,b ∝ cos sigma`,
//! `varphi` becomes a spin about the arm, redundant with the `theta1_i`), which is not a
//! singularity of the mechanism. [`lower_jacobian`] itself is in the thesis coordinates and
//! reports [`KinematicsError::Singular`] there.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};

use super::linalg::{Elimination, scale_columns};
use super::{KinematicsError, Oc5Geometry, Report, T, rx, ry, wrap_atan2};

/// Orientation of the upper arm: `Rb_o = Rx(varphi) Ry(sigma)` (eq. 2.12).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerPose {
    /// Rotation about the vertical `+X` axis (horizontal adduction for a right arm), rad.
    pub varphi_rad: f64,
    /// Rotation about the rotated `y` axis (elevation above the transverse plane), rad.
    pub sigma_rad: f64,
}

/// `Rb_o = Rx(varphi) Ry(sigma)` (eq. 2.12).
pub fn lower_rotation(pose: &LowerPose) -> Matrix3<f64> {
    rx(pose.varphi_rad) * ry(pose.sigma_rad)
}

/// Inverse kinematic solution of the bottom manipulator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerSolution {
    /// Ground joint angles `phi1_i`, rad, in `(−pi, pi]` (all actuated).
    pub phi1_rad: [f64; 3],
    /// Middle joint angles `phi2_i`, rad, in `(−pi, pi]` (actuated on legs 1 and 2, 0-based;
    /// passive on leg 0), sign per the branch.
    pub phi2_rad: [f64; 3],
    /// Unit ground axes `p_i` (shoulder frame).
    pub p: [[f64; 3]; 3],
    /// Unit middle axes `q_i` (shoulder frame).
    pub q: [[f64; 3]; 3],
    /// Unit axes `r_i` on the long middle links (shoulder frame).
    pub r: [[f64; 3]; 3],
    /// Imaginary-joint angles `theta1_i` this solution was computed for (without the offset).
    pub theta1_rad: [f64; 3],
    /// Singularity measure `det J_q,b · det J_x,b` (dimensionless; see the module docs).
    pub jacobian_det: f64,
    /// `det J_q,b = D_0 · D_1^2 · D_2^2` (zero where a leg's `p, q, r` are coplanar).
    pub jq_det: f64,
    /// `det J_x,b` in coordinate-free outputs (zero at direct singularities; equals the
    /// thesis-coordinate `det J_x,b` divided by `cos sigma`, see [`lower_jacobian`]).
    pub jx_det: f64,
}

impl LowerSolution {
    /// The actuated joints `q_b = (phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)` (eq. 3.24), rad.
    pub fn actuated_rad(&self) -> [f64; 5] {
        [
            self.phi1_rad[0],
            self.phi1_rad[1],
            self.phi2_rad[1],
            self.phi1_rad[2],
            self.phi2_rad[2],
        ]
    }
}

const UNREACHABLE: [&str; 3] = [
    "bottom leg 0 cannot reach its middle-link axis (angle between p_0 and r_0 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
    "bottom leg 1 cannot reach its middle-link axis (angle between p_1 and r_1 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
    "bottom leg 2 cannot reach its middle-link axis (angle between p_2 and r_2 outside [|gamma1 - gamma2|, gamma1 + gamma2])",
];

const THETA_NAMES: [&str; 3] = ["theta1_rad[0]", "theta1_rad[1]", "theta1_rad[2]"];

/// Inverse kinematics `rf_i = r_i` (eqs. 2.13–2.16, derivation in the module docs) for the
/// upper-arm orientation `pose` and the upper manipulator's imaginary-joint angles
/// `theta1_rad` (from [`super::upper_inverse`]; the bottom legs depend on them).
///
/// Errors: [`KinematicsError::NonFinite`], [`KinematicsError::NoSolution`] naming the leg,
/// [`KinematicsError::Singular`] where a leg's middle link axis lies along its ground axis.
///
/// Validates `g` and works out its trigonometry on every call; a caller solving many poses
/// of one geometry should build a [`LowerModel`] (or [`super::Oc5Model`]) once instead (same
/// results).
pub fn lower_inverse(
    g: &Oc5Geometry,
    pose: &LowerPose,
    theta1_rad: &[f64; 3],
) -> Result<LowerSolution, KinematicsError> {
    LowerModel::new(g)?.inverse(pose, theta1_rad)
}

/// The geometry-only quantities of one bottom leg.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LowerLeg {
    /// `B_i = Rz(kappa_i) Rx(epsilon_i)` ([`Oc5Geometry::bottom_base`]) and its transpose.
    base: Matrix3<f64>,
    base_t: Matrix3<f64>,
    /// `p_i = B_i t`, the third column of `B_i`.
    p: Vector3<f64>,
    /// `bottom_theta1_offset_rad[i]`.
    offset: f64,
    /// [`super::LegBranch::sign`] of the leg.
    sign: f64,
}

/// The bottom manipulator with its geometry's trigonometry worked out once (validated
/// [`Oc5Geometry`]): [`LowerModel::inverse`] gives the same results as [`lower_inverse`]
/// without the 9 geometry `sin_cos` and the validation per call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowerModel {
    legs: [LowerLeg; 3],
    /// `sin`, `cos` of `gamma1`, `gamma2`, `gamma3`.
    s1: f64,
    c1: f64,
    s2: f64,
    s3: f64,
    c3: f64,
    /// `cos gamma1 cos gamma2`, `sin gamma1 sin gamma2`, `cos gamma1 sin gamma2`,
    /// `sin gamma1 cos gamma2`.
    c1c2: f64,
    s1s2: f64,
    c1s2: f64,
    s1c2: f64,
}

impl LowerModel {
    /// Validates `g` ([`Oc5Geometry::validate`]) and precomputes its bottom legs.
    pub fn new(g: &Oc5Geometry) -> Result<Self, KinematicsError> {
        g.validate()?;
        Ok(Self::from_validated(g))
    }

    /// [`LowerModel::new`] for a geometry already validated.
    pub(crate) fn from_validated(g: &Oc5Geometry) -> Self {
        let [gamma1, gamma2, gamma3] = g.bottom_gamma_rad;
        let (s1, c1) = gamma1.sin_cos();
        let (s2, c2) = gamma2.sin_cos();
        let (s3, c3) = gamma3.sin_cos();
        let leg = |i: usize| {
            let base = g.bottom_base(i);
            LowerLeg {
                base,
                base_t: base.transpose(),
                p: base.column(2).into_owned(),
                offset: g.bottom_theta1_offset_rad[i],
                sign: g.bottom_branch[i].sign(),
            }
        };
        Self {
            legs: [leg(0), leg(1), leg(2)],
            s1,
            c1,
            s2,
            s3,
            c3,
            c1c2: c1 * c2,
            s1s2: s1 * s2,
            c1s2: c1 * s2,
            s1c2: s1 * c2,
        }
    }

    /// [`lower_inverse`] with the precomputed geometry.
    #[inline]
    pub fn inverse(
        &self,
        pose: &LowerPose,
        theta1_rad: &[f64; 3],
    ) -> Result<LowerSolution, KinematicsError> {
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
        self.solve(&lower_rotation(pose), theta1_rad, Report::Full)
    }

    /// [`LowerModel::inverse`] for `Rb_o = lower_rotation(pose)` given (and finite
    /// `theta1_rad`), filling in what `report` asks for (the same values where filled in).
    #[inline]
    pub(crate) fn solve(
        &self,
        rb: &Matrix3<f64>,
        theta1_rad: &[f64; 3],
        report: Report,
    ) -> Result<LowerSolution, KinematicsError> {
        let rb = *rb;
        let (s1, c1, s2, s3, c3) = (self.s1, self.c1, self.s2, self.s3, self.c3);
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
        let mut d = [0.0; 3];
        for (i, leg) in self.legs.iter().enumerate() {
            // r_i = Rb_o Rz(theta1 + offset) Rx(gamma3) t, Rx(gamma3) t = (0, −sin gamma3, cos gamma3)
            let (st, ct) = (theta1_rad[i] + leg.offset).sin_cos();
            let r = rb * Vector3::new(st * s3, -ct * s3, c3);
            let rp = leg.base_t * r;
            let cos_p2 = (self.c1c2 - rp.z) / self.s1s2;
            if cos_p2.is_nan() || cos_p2.abs() > 1.0 + 1e-12 {
                return Err(KinematicsError::NoSolution {
                    what: UNREACHABLE[i],
                });
            }
            let cos_p2 = cos_p2.clamp(-1.0, 1.0);
            let sin_p2 = leg.sign * (1.0 - cos_p2 * cos_p2).sqrt();
            // b = Rx(gamma1) Rz(phi2) Rx(gamma2) t, expanded (in-plane part).
            let bx = s2 * sin_p2;
            let by = -self.c1s2 * cos_p2 - self.s1c2;
            let cross = bx * rp.y - by * rp.x;
            let dot = bx * rp.x + by * rp.y;
            let norm = cross.hypot(dot);
            if norm < 1e-12 {
                return Err(KinematicsError::Singular);
            }
            let (sp1, cp1) = (cross / norm, dot / norm);
            let q = leg.base * Vector3::new(s1 * sp1, -s1 * cp1, c1);
            let p = leg.p;
            d[i] = p.dot(&q.cross(&r));
            (sol.phi1_rad[i], sol.phi2_rad[i]) = match report {
                Report::Full => (wrap_atan2(cross.atan2(dot)), sin_p2.atan2(cos_p2)),
                Report::AxesOnly => (f64::NAN, f64::NAN),
            };
            sol.p[i] = [p.x, p.y, p.z];
            sol.q[i] = [q.x, q.y, q.z];
            sol.r[i] = [r.x, r.y, r.z];
        }
        if report == Report::AxesOnly {
            sol.jx_det = f64::NAN;
            sol.jq_det = f64::NAN;
            sol.jacobian_det = f64::NAN;
            return Ok(sol);
        }
        sol.jx_det = Elimination::new(closure_matrices_free(&rb, &sol)).determinant();
        sol.jq_det = d[0] * d[1] * d[1] * d[2] * d[2];
        sol.jacobian_det = sol.jx_det * sol.jq_det;
        Ok(sol)
    }

    /// [`lower_jacobian`] with the precomputed geometry (solves the pose; with a solution at
    /// hand use [`lower_jacobian_at`]).
    pub fn jacobian(
        &self,
        pose: &LowerPose,
        theta1_rad: &[f64; 3],
    ) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
        lower_jacobian_at(pose, &self.inverse(pose, theta1_rad)?)
    }
}

/// `(J_x,b, diag J_q,b)` (module docs).
#[inline]
pub(crate) fn closure_matrices(
    pose: &LowerPose,
    sol: &LowerSolution,
) -> (SMatrix<f64, 5, 5>, SVector<f64, 5>) {
    // Rb_o = Rx(varphi) Ry(sigma) (lower_rotation), sharing Rx(varphi) with e_y.
    let rx_varphi = rx(pose.varphi_rad);
    let rb = rx_varphi * ry(pose.sigma_rad);
    let axis_t = rb * T;
    let e_x = Vector3::x();
    let e_y = rx_varphi * Vector3::y();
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
        jx[(row, 0)] = qr.dot(&e_x);
        jx[(row, 1)] = qr.dot(&e_y);
        jx[(row, 2 + i)] = qr.dot(&axis_t);
        jq[row] = d;
        row += 1;
        if i > 0 {
            jx[(row, 0)] = pr.dot(&e_x);
            jx[(row, 1)] = pr.dot(&e_y);
            jx[(row, 2 + i)] = pr.dot(&axis_t);
            jq[row] = -d;
            row += 1;
        }
    }
    (jx, jq)
}

/// `J_x,b` in coordinate-free outputs `(omega_b · a_x, omega_b · a_y, Omega_i · T)`, with
/// `a_x, a_y` the upper-arm frame's `x`, `y` axes: `det` of this is `det J_x,b / cos sigma`, so
/// it does not vanish at the `sigma = ±90°` gimbal of `Rx(varphi) Ry(sigma)` (a coordinate,
/// not a mechanism, singularity).
#[inline]
pub(crate) fn closure_matrices_free(rb: &Matrix3<f64>, sol: &LowerSolution) -> SMatrix<f64, 5, 5> {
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

/// Bottom Jacobian `J_b` (5×5) with `x_b' = J_b · q_b'` (module docs). Needs the upper
/// manipulator's `theta1_rad`. Fails with [`KinematicsError::Singular`] where `J_x,b` cannot
/// be inverted.
pub fn lower_jacobian(
    g: &Oc5Geometry,
    pose: &LowerPose,
    theta1_rad: &[f64; 3],
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let sol = lower_inverse(g, pose, theta1_rad)?;
    lower_jacobian_at(pose, &sol)
}

/// [`lower_jacobian`] for a solution already computed.
#[inline]
pub fn lower_jacobian_at(
    pose: &LowerPose,
    sol: &LowerSolution,
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let (jx, jq) = closure_matrices(pose, sol);
    // One elimination for both (bitwise nalgebra's `determinant` and `try_inverse`).
    let lu = Elimination::new(jx);
    if lu.determinant().abs() < 1e-12 {
        return Err(KinematicsError::Singular);
    }
    let jx_inv = lu.inverse().ok_or(KinematicsError::Singular)?;
    Ok(scale_columns(&jx_inv, &jq))
}

/// Inverse bottom Jacobian `q_b' = J_b^-1 · x_b'` formed without inversion (row `k` of
/// `J_x,b` divided by `J_q,b[k]`). Fails with [`KinematicsError::Singular`] where a leg's
/// `p, q, r` are coplanar.
pub fn lower_inverse_jacobian_at(
    pose: &LowerPose,
    sol: &LowerSolution,
) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
    let (mut jx, jq) = closure_matrices(pose, sol);
    for k in 0..5 {
        if jq[k].abs() < 1e-12 {
            return Err(KinematicsError::Singular);
        }
        for c in 0..5 {
            jx[(k, c)] /= jq[k];
        }
    }
    Ok(jx)
}
