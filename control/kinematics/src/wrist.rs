//! Forearm–wrist spherical module of AssistOn-Arm (000 §2.3.3, kinematics.md §3).
//!
//! All rotation axes of the module meet in one point (the wrist centre), so the module is a
//! pure orientation map from the encoder angles `gamma = (gamma_1, gamma_2, gamma_3)`
//! (pronation/supination, wrist flexion/extension, radial/ulnar deviation) to the handle
//! frame J relative to the lower-arm body H. Eq. (26) with (20), (23), (24):
//!
//! ```text
//! H_R_J = Rx(gamma_1) · Ry(gamma_2 + pi/2) · Rx(gamma_3)
//! ```
//!
//! H's x axis is the forearm (pronation) axis. At `gamma = 0` the handle frame is
//! `Ry(pi/2)`: its z axis (the handle-slider direction of 000, `Rc_3`) points along the
//! forearm and its x axis along `−h_3`.
//!
//! # Derived relations (eqs. (25), (27) are garbled in the PDF text)
//!
//! With `b = gamma_2 + pi/2`, the product is an X-Y-X Euler sequence:
//!
//! ```text
//! R11 = cos b = −sin gamma_2          R12 = sin b sin gamma_3          R13 = sin b cos gamma_3
//! R21 = sin gamma_1 sin b             R31 = −cos gamma_1 sin b          (sin b = cos gamma_2)
//! ```
//!
//! so the Z-Y-X angles of eq. (25) satisfy `sin epsilon = −R31 = cos gamma_1 cos gamma_2`
//! (the print's `cos gamma_2 = −sin epsilon` drops the `cos gamma_1` factor).
//!
//! Angular velocity of J in H coordinates (space-fixed form): each joint axis mapped through
//! the rotations before it, `omega = e_x gd_1 + Rx(g1) e_y gd_2 + Rx(g1) Ry(b) e_x gd_3`:
//!
//! ```text
//! J(gamma) = [ 1   0          −sin g2          ]
//!            [ 0   cos g1      sin g1 cos g2   ]
//!            [ 0   sin g1     −cos g1 cos g2   ]      det J = −cos g2
//! ```
//!
//! singular only at `gamma_2 = ±90°`, far outside the wrist range (±60°).

use nalgebra::{Matrix3, Vector3};

use super::KinematicsError;

/// Z-Y-X Euler angles of eq. (25): `R = Rz(omega) · Ry(epsilon) · Rx(phi)`, rad.
///
/// Serialises as `{"omega", "epsilon", "phi"}`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EulerZyx {
    /// Rotation about z (first, outermost), rad, in `(−pi, pi]`.
    pub omega: f64,
    /// Rotation about y, rad, in `[−pi/2, pi/2]`.
    pub epsilon: f64,
    /// Rotation about x (last, innermost), rad, in `(−pi, pi]`; 0 at gimbal lock.
    pub phi: f64,
}

/// Below this `cos epsilon` the Z-Y-X angles are at gimbal lock: `phi` is set to 0 and the
/// whole rotation about the (then parallel) z and x axes is reported in `omega`. The rebuilt
/// matrix then differs from the input by at most about this value.
pub const GIMBAL_LOCK_COS_EPSILON: f64 = 1e-14;

/// Elementary rotation about x.
pub fn rot_x(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// Elementary rotation about y.
pub fn rot_y(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// Elementary rotation about z.
pub fn rot_z(angle_rad: f64) -> Matrix3<f64> {
    let (s, c) = angle_rad.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn check_gamma(gamma_rad: [f64; 3]) -> Result<(), KinematicsError> {
    const NAMES: [&str; 3] = ["gamma_rad[0]", "gamma_rad[1]", "gamma_rad[2]"];
    for (i, g) in gamma_rad.iter().enumerate() {
        if !g.is_finite() {
            return Err(KinematicsError::NonFinite { field: NAMES[i] });
        }
    }
    Ok(())
}

/// Handle orientation `H_R_J = Rx(g1) Ry(g2 + pi/2) Rx(g3)` (eq. (26)). Allocation-free.
pub fn rotation(gamma_rad: [f64; 3]) -> Result<Matrix3<f64>, KinematicsError> {
    check_gamma(gamma_rad)?;
    Ok(rotation_unchecked(gamma_rad))
}

/// [`rotation`] without the finiteness check (for callers that checked already).
pub(crate) fn rotation_unchecked(gamma_rad: [f64; 3]) -> Matrix3<f64> {
    rot_x(gamma_rad[0]) * rot_y(gamma_rad[1] + core::f64::consts::FRAC_PI_2) * rot_x(gamma_rad[2])
}

/// Z-Y-X Euler angles of a rotation matrix (eq. (25)).
///
/// `epsilon = atan2(−R31, hypot(R32, R33))`, `phi = atan2(R32, R33)`, and `omega` from the
/// y column of `R · Rx(phi)^T = Rz(omega) Ry(epsilon)`, which is `(−sin omega, cos omega, 0)`:
/// `omega = atan2(sin phi R13 − cos phi R12, cos phi R22 − sin phi R23)`. This reproduces `R`
/// to rounding everywhere, including near gimbal lock.
///
/// Gimbal lock (`hypot(R32, R33) < GIMBAL_LOCK_COS_EPSILON`, i.e. `|R31| → 1`): only
/// `omega ∓ phi` is defined; the convention is `phi = 0`, `omega = atan2(−R12, R22)`.
///
/// `r` is assumed to be a rotation matrix. The result is finite for any finite `r`; a matrix
/// with NaN entries gives NaN angles — use [`try_euler_zyx`] for unchecked input.
pub fn euler_zyx(r: &Matrix3<f64>) -> EulerZyx {
    let cos_eps = r[(2, 1)].hypot(r[(2, 2)]);
    let epsilon = (-r[(2, 0)]).atan2(cos_eps);
    let phi = if cos_eps < GIMBAL_LOCK_COS_EPSILON {
        0.0
    } else {
        r[(2, 1)].atan2(r[(2, 2)])
    };
    let (sp, cp) = phi.sin_cos();
    let omega = (sp * r[(0, 2)] - cp * r[(0, 1)]).atan2(cp * r[(1, 1)] - sp * r[(1, 2)]);
    EulerZyx {
        omega,
        epsilon,
        phi,
    }
}

/// [`euler_zyx`] that refuses a matrix with a non-finite entry.
pub fn try_euler_zyx(r: &Matrix3<f64>) -> Result<EulerZyx, KinematicsError> {
    if r.iter().all(|v| v.is_finite()) {
        Ok(euler_zyx(r))
    } else {
        Err(KinematicsError::NonFinite { field: "rotation" })
    }
}

/// The rotation `Rz(omega) Ry(epsilon) Rx(phi)` of a set of Z-Y-X angles.
pub fn from_euler_zyx(e: &EulerZyx) -> Matrix3<f64> {
    rot_z(e.omega) * rot_y(e.epsilon) * rot_x(e.phi)
}

/// Angular-velocity Jacobian: `omega` (J relative to H, in H coordinates) `= J(gamma) · gamma_dot`
/// (module docs). Allocation-free.
pub fn angular_velocity_jacobian(gamma_rad: [f64; 3]) -> Result<Matrix3<f64>, KinematicsError> {
    check_gamma(gamma_rad)?;
    let (s1, c1) = gamma_rad[0].sin_cos();
    let (s2, c2) = gamma_rad[1].sin_cos();
    Ok(Matrix3::new(
        1.0,
        0.0,
        -s2,
        0.0,
        c1,
        s1 * c2,
        0.0,
        s1,
        -c1 * c2,
    ))
}

/// Below this `|cos gamma_2|` the wrist angles of a handle orientation are not unique.
pub const WRIST_SINGULAR_COS_GAMMA2: f64 = 1e-9;

/// Wrist angles of a handle orientation (inverse of [`rotation`]), with
/// `gamma_2 ∈ [−pi/2, pi/2]`, `gamma_1`, `gamma_3 ∈ (−pi, pi]`.
///
/// From the X-Y-X form (module docs): `gamma_2 = atan2(−R11, hypot(R12, R13))`,
/// `gamma_3 = atan2(R12, R13)`, `gamma_1 = atan2(R21, −R31)`. Fails with
/// [`KinematicsError::NearSingular`] when `cos gamma_2 < WRIST_SINGULAR_COS_GAMMA2`.
pub fn inverse(r: &Matrix3<f64>) -> Result<[f64; 3], KinematicsError> {
    if !r.iter().all(|v| v.is_finite()) {
        return Err(KinematicsError::NonFinite { field: "rotation" });
    }
    let sin_b = r[(0, 1)].hypot(r[(0, 2)]);
    if sin_b < WRIST_SINGULAR_COS_GAMMA2 {
        return Err(KinematicsError::NearSingular {
            measure: "|cos gamma_2| of the wrist module",
            value: sin_b,
            threshold: WRIST_SINGULAR_COS_GAMMA2,
        });
    }
    let gamma2 = (-r[(0, 0)]).atan2(sin_b);
    let gamma3 = r[(0, 1)].atan2(r[(0, 2)]);
    let gamma1 = r[(1, 0)].atan2(-r[(2, 0)]);
    Ok([gamma1, gamma2, gamma3])
}

/// `vee` of the skew part of `m`: `(m32 − m23, m13 − m31, m21 − m12) / 2`.
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) * 0.5
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn neutral_handle_frame() {
        let r = rotation([0.0; 3]).unwrap();
        // Handle-slider axis (J z) along the forearm (H x).
        assert_abs_diff_eq!(r.column(2).into_owned(), Vector3::x(), epsilon = 1e-15);
        let e = euler_zyx(&r);
        assert_abs_diff_eq!(e.epsilon, core::f64::consts::FRAC_PI_2, epsilon = 1e-12);
        assert_eq!(e.phi, 0.0);
    }

    #[test]
    fn determinant_is_minus_cos_gamma2() {
        let g = [0.3, -0.7, 1.1];
        let j = angular_velocity_jacobian(g).unwrap();
        assert_abs_diff_eq!(j.determinant(), -(g[1].cos()), epsilon = 1e-14);
    }
}
