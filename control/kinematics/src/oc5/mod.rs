//! Overconstrained 5-DoF double-spherical manipulator (001 Ch. 2–4, kinematics.md §5).
//!
//! The 3RRRRR mechanism between shoulder and elbow is split by *imaginary joints* (001 §2,
//! Fig. 5b) into
//!
//! * the **upper** 3-RRR spherical manipulator centred at the elbow ([`upper`]): base axis
//!   `u = (0, 0, −1)` (all three legs coaxial, the imaginary joints `theta1_i`), middle axes
//!   `v_i`, platform axes `w_i`; platform orientation `R_o` relative to the upper-arm frame;
//! * the **bottom** 3-RRRR manipulator centred at the shoulder ([`lower`]): ground axes `p_i`,
//!   middle axes `q_i`, axes `r_i` on the long middle link of leg `i`; the upper-arm frame
//!   `Rb_o = Rx(varphi) Ry(sigma)` (eq. 2.12) plus the three imaginary-joint angles `theta1_i`
//!   are its outputs; its five actuated joints `(phi1_1, phi1_2, phi2_2, phi1_3, phi2_3)`
//!   (001 eq. 3.24) are the device's motors.
//!
//! The long middle link of leg `i` is one rigid body in the real mechanism: its orientation is
//! `Rb_o Rz(theta1_i)` (it carries `v_i` at the elbow and `r_i` at the shoulder). The imaginary
//! joint `theta1_i` therefore enters both halves (001 §2.2, "the theta1_i values found in the
//! upper manipulator are used to specify the moving platform angles for the bottom manipulator").
//!
//! Frames (001 §4.1, §4.2, Fig. 15/18): origin at the shoulder, `+X` towards the head (vertical,
//! so gravity is `−X`), `+Z` the upper arm when it lies horizontally in the sagittal plane
//! (forwards), `+Y = Z × X` horizontal (lateral for a right arm). The upper manipulator is
//! expressed in the upper-arm frame `Rb_o` whose `+z` points from the shoulder to the elbow.
//!
//! Modules: [`upper`] and [`lower`] (inverse kinematics, Jacobians), [`movements`] (the five
//! therapy DoFs ↔ poses), [`dynamics`] (Lagrange, 001 Ch. 3), [`workspace`] (001 Ch. 4),
//! [`model`] ([`Oc5Model`]: the geometry's trigonometry worked out once, for callers that
//! solve many poses — the free functions below redo it, and validate the geometry, per call).

pub mod dynamics;
mod linalg;
pub mod lower;
pub mod model;
pub mod movements;
pub mod upper;
pub mod workspace;

use nalgebra::{Matrix3, Vector3};

use super::KinematicsError;

pub use dynamics::{
    Oc5Inertia, actuated_rate_jacobian, actuated_rate_jacobian_with, energy, generalized_forces,
    inverse_dynamics,
};
pub use lower::{
    LowerModel, LowerPose, LowerSolution, lower_inverse, lower_jacobian, lower_jacobian_at,
    lower_rotation,
};
pub use model::Oc5Model;
pub use movements::{
    MOVEMENT_NAMES, Movements, NEUTRAL_MOVEMENTS, movements_to_poses, poses_to_movements,
};
pub use upper::{
    UpperModel, UpperPose, UpperSolution, upper_euler_rate_matrix, upper_inverse,
    upper_inverse_rotation, upper_jacobian, upper_jacobian_at, upper_pose_from_rodrigues,
};
pub use workspace::{MovementRange, Oc5Workspace, workspace_sweep};

/// Which of the two closure solutions a leg takes.
///
/// Every leg closure (upper eq. 2.7/2.10, bottom eq. 2.16) fixes the cosine of the middle
/// joint (`cos theta2_i`, resp. `cos phi2_i`); the branch picks the sign of its sine, i.e. on
/// which side of the plane through the leg's first and last axes the middle axis lies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LegBranch {
    /// `sin theta2_i ≥ 0` (resp. `sin phi2_i ≥ 0`): middle joint angle in `[0, pi]`.
    Positive,
    /// `sin theta2_i ≤ 0` (resp. `sin phi2_i ≤ 0`): middle joint angle in `[−pi, 0]`.
    Negative,
}

impl LegBranch {
    /// `+1` or `−1`.
    pub fn sign(self) -> f64 {
        match self {
            LegBranch::Positive => 1.0,
            LegBranch::Negative => -1.0,
        }
    }
}

/// Geometry of the overconstrained 5-DoF manipulator. `Default` is the thesis geometry
/// (kinematics.md §5, 001 §4.1 and §4.3).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oc5Geometry {
    /// Upper 3-RRR legs, first link angle `alpha1_i` between `u` and `v_i`, rad (85° each).
    pub upper_alpha1_rad: [f64; 3],
    /// Upper 3-RRR legs, second link angle `alpha2_i` between `v_i` and `w_i`, rad (95° each).
    pub upper_alpha2_rad: [f64; 3],
    /// Upper platform angles `eta_i`, rad (0°, 90°, 0°; 001 §4.1).
    ///
    /// Eq. 2.4 is garbled in the text (`Rot_z(eta_i) · Rot_z(beta_i)`, no vector); we define
    /// `w0_i = Rz(eta_i) Rx(beta_i) u` (kinematics.md §5), the same pattern as eqs. 2.6 and 2.15.
    pub upper_eta_rad: [f64; 3],
    /// Upper platform angles `beta_i` (printed as `chi` in 001 §4.1), rad (15°, 15°, −15°).
    pub upper_beta_rad: [f64; 3],
    /// Closure branch of each upper leg (sign of `sin theta2_i`), see [`LegBranch`]; default
    /// `(+, +, −)` (legs 0 and 2 are mirror images, see [`workspace`]).
    pub upper_branch: [LegBranch; 3],
    /// Bottom 3-RRRR legs, link angles `(gamma1, gamma2, gamma3)` shared by the three legs, rad
    /// (85°, 95°, 35°): `gamma1` between `p_i` and `q_i`, `gamma2` between `q_i` and `r_i`,
    /// `gamma3` between `r_i` and the upper-arm axis `t`.
    pub bottom_gamma_rad: [f64; 3],
    /// Bottom ground angles `kappa_i`, rad (120°, 110°, 220°). They are the azimuths written
    /// `rho_i` in eq. 2.15: `p_i = Rz(kappa_i) Rx(epsilon_i) t` (the text and §4.3 call the
    /// same angles `kappa_i`).
    pub bottom_kappa_rad: [f64; 3],
    /// Bottom ground angles `epsilon_i`, rad (−180°, −160°, −200°).
    pub bottom_epsilon_rad: [f64; 3],
    /// Offset added to `theta1_i` on the bottom side, rad (90° each): 001 §4.3 uses
    /// "`90° + theta1_i` instead of `theta1_i` for the bottom manipulator so that a solid object
    /// can be formed between the joints of the upper and bottom manipulator", i.e.
    /// `r_i = Rb_o Rz(theta1_i + offset_i) Rx(gamma3) t`.
    pub bottom_theta1_offset_rad: [f64; 3],
    /// Closure branch of each bottom leg (sign of `sin phi2_i`), see [`LegBranch`].
    pub bottom_branch: [LegBranch; 3],
    /// Singularity threshold on the upper measure [`UpperSolution::jacobian_det`]
    /// (dimensionless): poses with `|det|` below it are singular / refused (4e-4 ≈ 1 % of the
    /// value at the neutral pose, 3.7e-2).
    pub upper_singular_threshold: f64,
    /// Singularity threshold on the bottom measure [`LowerSolution::jacobian_det`]
    /// (dimensionless; 6e-6 ≈ 1 % of the value at the neutral pose, 5.9e-4).
    pub bottom_singular_threshold: f64,
}

pub(crate) fn deg(d: f64) -> f64 {
    d.to_radians()
}

impl Default for Oc5Geometry {
    /// The thesis geometry (001 §4.1, §4.3); branches and thresholds are ours (see the module
    /// docs of [`workspace`] for how they were chosen).
    fn default() -> Self {
        Self {
            upper_alpha1_rad: [deg(85.0); 3],
            upper_alpha2_rad: [deg(95.0); 3],
            upper_eta_rad: [deg(0.0), deg(90.0), deg(0.0)],
            upper_beta_rad: [deg(15.0), deg(15.0), deg(-15.0)],
            upper_branch: [
                LegBranch::Positive,
                LegBranch::Positive,
                LegBranch::Negative,
            ],
            bottom_gamma_rad: [deg(85.0), deg(95.0), deg(35.0)],
            bottom_kappa_rad: [deg(120.0), deg(110.0), deg(220.0)],
            bottom_epsilon_rad: [deg(-180.0), deg(-160.0), deg(-200.0)],
            bottom_theta1_offset_rad: [deg(90.0); 3],
            bottom_branch: [LegBranch::Positive; 3],
            upper_singular_threshold: 4e-4,
            bottom_singular_threshold: 6e-6,
        }
    }
}

impl Oc5Geometry {
    /// Checks every parameter is finite, the link angles lie in `(0, pi)` and the thresholds
    /// are non-negative.
    pub fn validate(&self) -> Result<(), KinematicsError> {
        const A1: [&str; 3] = [
            "upper_alpha1_rad[0]",
            "upper_alpha1_rad[1]",
            "upper_alpha1_rad[2]",
        ];
        const A2: [&str; 3] = [
            "upper_alpha2_rad[0]",
            "upper_alpha2_rad[1]",
            "upper_alpha2_rad[2]",
        ];
        const ETA: [&str; 3] = ["upper_eta_rad[0]", "upper_eta_rad[1]", "upper_eta_rad[2]"];
        const BETA: [&str; 3] = [
            "upper_beta_rad[0]",
            "upper_beta_rad[1]",
            "upper_beta_rad[2]",
        ];
        const GAMMA: [&str; 3] = [
            "bottom_gamma_rad[0]",
            "bottom_gamma_rad[1]",
            "bottom_gamma_rad[2]",
        ];
        const KAPPA: [&str; 3] = [
            "bottom_kappa_rad[0]",
            "bottom_kappa_rad[1]",
            "bottom_kappa_rad[2]",
        ];
        const EPS: [&str; 3] = [
            "bottom_epsilon_rad[0]",
            "bottom_epsilon_rad[1]",
            "bottom_epsilon_rad[2]",
        ];
        const OFF: [&str; 3] = [
            "bottom_theta1_offset_rad[0]",
            "bottom_theta1_offset_rad[1]",
            "bottom_theta1_offset_rad[2]",
        ];
        let link = |v: f64, name: &'static str| -> Result<(), KinematicsError> {
            if !v.is_finite() {
                return Err(KinematicsError::NonFinite { field: name });
            }
            // sin(alpha) appears in denominators (eqs. 2.8, 2.16): keep clear of 0 and pi.
            if v <= 1e-6 || v >= core::f64::consts::PI - 1e-6 {
                return Err(KinematicsError::InvalidGeometry { field: name });
            }
            Ok(())
        };
        let finite = |v: f64, name: &'static str| -> Result<(), KinematicsError> {
            if v.is_finite() {
                Ok(())
            } else {
                Err(KinematicsError::NonFinite { field: name })
            }
        };
        for i in 0..3 {
            link(self.upper_alpha1_rad[i], A1[i])?;
            link(self.upper_alpha2_rad[i], A2[i])?;
            finite(self.upper_eta_rad[i], ETA[i])?;
            finite(self.upper_beta_rad[i], BETA[i])?;
            link(self.bottom_gamma_rad[i], GAMMA[i])?;
            finite(self.bottom_kappa_rad[i], KAPPA[i])?;
            finite(self.bottom_epsilon_rad[i], EPS[i])?;
            finite(self.bottom_theta1_offset_rad[i], OFF[i])?;
        }
        for (v, name) in [
            (self.upper_singular_threshold, "upper_singular_threshold"),
            (self.bottom_singular_threshold, "bottom_singular_threshold"),
        ] {
            finite(v, name)?;
            if v < 0.0 {
                return Err(KinematicsError::InvalidGeometry { field: name });
            }
        }
        Ok(())
    }

    /// Platform axis of upper leg `i` in the platform frame, `w0_i = Rz(eta_i) Rx(beta_i) u`
    /// (our reading of the garbled eq. 2.4).
    pub fn w0(&self, i: usize) -> Vector3<f64> {
        rz(self.upper_eta_rad[i]) * rx(self.upper_beta_rad[i]) * U
    }

    /// Ground axis of bottom leg `i`, `p_i = Rz(kappa_i) Rx(epsilon_i) t` (eq. 2.15).
    pub fn p(&self, i: usize) -> Vector3<f64> {
        self.bottom_base(i) * T
    }

    /// `Rz(kappa_i) Rx(epsilon_i)`: the frame of bottom leg `i`'s ground joint.
    pub fn bottom_base(&self, i: usize) -> Matrix3<f64> {
        rz(self.bottom_kappa_rad[i]) * rx(self.bottom_epsilon_rad[i])
    }
}

/// `u = (0, 0, −1)`, the upper base axis (eq. 2.2).
pub const U: Vector3<f64> = Vector3::new(0.0, 0.0, -1.0);
/// `t = (0, 0, 1)`, the upper-arm axis in the upper-arm frame (eq. 2.11).
pub const T: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

/// `Rot_x` of eq. 2.1.
pub fn rx(a: f64) -> Matrix3<f64> {
    rx_of(a.sin_cos())
}

/// `Rot_y` of eq. 2.1.
pub fn ry(a: f64) -> Matrix3<f64> {
    ry_of(a.sin_cos())
}

/// `Rot_z` of eq. 2.1.
pub fn rz(a: f64) -> Matrix3<f64> {
    rz_of(a.sin_cos())
}

/// [`rx`] from the angle's `(sin, cos)`.
#[inline]
pub(crate) fn rx_of((s, c): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

/// [`ry`] from the angle's `(sin, cos)`.
#[inline]
pub(crate) fn ry_of((s, c): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// [`rz`] from the angle's `(sin, cos)`.
#[inline]
pub(crate) fn rz_of((s, c): (f64, f64)) -> Matrix3<f64> {
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Wraps an angle to `(-pi, pi]`.
pub(crate) fn wrap_pi(a: f64) -> f64 {
    super::rrp3::wrap_pi(a)
}

/// [`wrap_pi`] without its `fmod` for `|a| < 2 pi` (an `atan2` result): there
/// `a.rem_euclid(2 pi)` is `a`, or `a + 2 pi` for negative `a`, so this is the same value bit
/// for bit.
#[inline]
pub(crate) fn wrap_atan2(a: f64) -> f64 {
    const TAU: f64 = 2.0 * core::f64::consts::PI;
    if a > -TAU && a < TAU {
        let r = if a < 0.0 { a + TAU } else { a };
        if r > core::f64::consts::PI {
            r - TAU
        } else {
            r
        }
    } else {
        wrap_pi(a)
    }
}

/// What a solve of either half fills in beyond the joint axes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Report {
    /// Every field: the joint angles and the singularity measures (every public solve).
    Full,
    /// The axes (and the upper `theta1_i` the bottom half needs) only; the other angles and
    /// the determinants are NaN. For the dynamics, which read nothing else and solve three
    /// configurations per simulated substep: it saves nine `atan2` and a 5×5 elimination.
    AxesOnly,
}

/// Both inverse-kinematic halves for one mechanism pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oc5Solution {
    /// The upper 3-RRR solution.
    pub upper: UpperSolution,
    /// The bottom 3-RRRR solution (with the upper `theta1_i`).
    pub lower: LowerSolution,
}

/// Inverse kinematics of the whole mechanism: [`upper_inverse`], then [`lower_inverse`] with
/// the upper manipulator's imaginary-joint angles ([`Oc5Model::inverse`] for a geometry
/// prepared once).
pub fn inverse(
    g: &Oc5Geometry,
    pose_u: &UpperPose,
    pose_l: &LowerPose,
) -> Result<Oc5Solution, KinematicsError> {
    // Same error order as upper_inverse: the pose before the geometry.
    upper::check_pose(pose_u)?;
    Oc5Model::new(g)?.inverse(pose_u, pose_l)
}

/// `true` when either singularity measure is below its threshold (or not finite).
pub fn is_singular(g: &Oc5Geometry, upper_det: f64, lower_det: f64) -> bool {
    !(upper_det.abs() >= g.upper_singular_threshold
        && lower_det.abs() >= g.bottom_singular_threshold)
}

/// Refuses poses within the configured distance of a singularity with
/// [`KinematicsError::NearSingular`] (used where a device must not go). Unreachable poses give
/// the inverse kinematics' error.
pub fn check_not_near_singular(
    g: &Oc5Geometry,
    pose_u: &UpperPose,
    pose_l: &LowerPose,
) -> Result<(), KinematicsError> {
    let s = inverse(g, pose_u, pose_l)?;
    check_solution_not_near_singular(g, &s)
}

/// [`check_not_near_singular`] for a solution already computed.
pub fn check_solution_not_near_singular(
    g: &Oc5Geometry,
    s: &Oc5Solution,
) -> Result<(), KinematicsError> {
    let du = s.upper.jacobian_det;
    if du.abs() < g.upper_singular_threshold || !du.is_finite() {
        return Err(KinematicsError::NearSingular {
            measure: "|det J_q,u · det J_x,u| of the upper manipulator",
            value: du.abs(),
            threshold: g.upper_singular_threshold,
        });
    }
    let dl = s.lower.jacobian_det;
    if dl.abs() < g.bottom_singular_threshold || !dl.is_finite() {
        return Err(KinematicsError::NearSingular {
            measure: "|det J_q,b · det J_x,b| of the bottom manipulator",
            value: dl.abs(),
            threshold: g.bottom_singular_threshold,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{wrap_atan2, wrap_pi};
    use core::f64::consts::PI;

    #[test]
    fn wrap_atan2_is_wrap_pi_bit_for_bit() {
        let mut values = vec![
            0.0,
            -0.0,
            PI,
            -PI,
            2.0 * PI,
            -2.0 * PI,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
            1e-300,
            -1e-300,
            f64::EPSILON,
            -f64::EPSILON,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            7.0,
            -7.0,
            1e6,
            -1e6,
        ];
        for k in -40_000..=40_000 {
            values.push(f64::from(k) * 2e-4);
        }
        let mut x = PI;
        for _ in 0..200 {
            x = x.next_down();
            values.extend([x, -x]);
        }
        let mut x = 2.0 * PI;
        for _ in 0..200 {
            x = x.next_down();
            values.extend([x, -x]);
        }
        for v in values {
            let (a, b) = (wrap_atan2(v), wrap_pi(v));
            assert!(
                a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                "{v}: {a} {b}"
            );
        }
    }
}
