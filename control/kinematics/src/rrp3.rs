//! 3RRP planar parallel shoulder mechanism of AssistOn-Arm (000 §2.3.1).
//!
//! Conventions, closed forms and errata are those of `kinematics.md §1`; the printed thesis
//! equations (1)–(6) are inconsistent and are *not* used. Summary:
//!
//! * task coordinates `(x, z, theta)`: GH centre S in the sagittal plane (x protraction +,
//!   z elevation +) and end-effector rotation (shoulder flexion +, counter-clockwise);
//! * arm `i` of length `l_i` rotates about the base centre O by `q_i` (from +x, CCW); its tip
//!   slides along prong `i` of the end effector, which points along `a_i = theta + phi_i`,
//!   `phi = (pi/3, pi, -pi/3)`; `s_i > 0` is the distance from S to the tip along the prong;
//! * closure: `l_i (cos q_i, sin q_i) = S + s_i (cos a_i, sin a_i)`;
//! * home: `x = z = theta = 0` ⇔ `q = (pi/3, pi, 5pi/3)`, `s_i = l_i`.
//!
//! Joint angles are reported on the continuous branch around the home angles,
//! `q_i ∈ (home_i − pi, home_i + pi]`, so `inverse(forward(q)) = q` inside the workspace.

use core::f64::consts::PI;

use nalgebra::{Matrix3, Vector3};

use super::KinematicsError;

/// Prong directions of the end effector relative to `theta` (kinematics.md §1).
pub const PRONG_ANGLES_RAD: [f64; 3] = [PI / 3.0, PI, -PI / 3.0];

/// `(sin, cos)` of [`PRONG_ANGLES_RAD`], the values `f64::sin_cos` gives (a test checks them
/// bit for bit): the forward kinematics used to evaluate them on every call.
const PRONG_SIN_COS: [(f64, f64); 3] = [
    (0.8660254037844386, 0.5000000000000001),
    (1.2246467991473532e-16, -1.0),
    (-0.8660254037844386, 0.5000000000000001),
];

/// Arm angles at the home pose, on the branch used for reporting (000 §2.3.1, "homing position").
pub const HOME_Q_RAD: [f64; 3] = [PI / 3.0, PI, 5.0 * PI / 3.0];

/// Slider lengths below this fraction of the arm length count as "not positive": the prong would
/// run through the arm tip, which the mechanism cannot do.
const MIN_SLIDER_FRACTION: f64 = 1e-9;

/// Determinants / cosines below this are treated as singular (dimensionless, relative to `l`).
const SINGULAR_TOLERANCE: f64 = 1e-9;

/// Geometry of the 3RRP mechanism. Defaults are the built prototype (kinematics.md §1, 000 §3.1.1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Rrp3Geometry {
    /// Arm lengths `l_i` from the base centre O to the arm tips, m (default 0.20 m each).
    pub arm_lengths_m: [f64; 3],
    /// Radius of the usable translational workspace disc around O, m (default 0.12 m, i.e. the
    /// 240 mm diameter of 000 §3.1.1).
    pub workspace_radius_m: f64,
    /// Lower bound of the end-effector rotation, rad (default −150°; 300° range, 000 §3.1.1).
    pub theta_min_rad: f64,
    /// Upper bound of the end-effector rotation, rad (default +150°).
    pub theta_max_rad: f64,
}

impl Default for Rrp3Geometry {
    fn default() -> Self {
        Self {
            arm_lengths_m: [0.20; 3],
            workspace_radius_m: 0.12,
            theta_min_rad: -150.0_f64.to_radians(),
            theta_max_rad: 150.0_f64.to_radians(),
        }
    }
}

/// Task-space pose of the 3RRP end effector (GH centre and rotation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TaskPose {
    /// Horizontal GH position, protraction +, m.
    pub x_m: f64,
    /// Vertical GH position, elevation +, m.
    pub z_m: f64,
    /// End-effector rotation about the plane normal, flexion + (CCW), rad.
    pub theta_rad: f64,
}

impl TaskPose {
    /// The home pose (origin, no rotation).
    pub const HOME: TaskPose = TaskPose {
        x_m: 0.0,
        z_m: 0.0,
        theta_rad: 0.0,
    };

    /// `(x, z, theta)` as a vector.
    pub fn to_vector(&self) -> Vector3<f64> {
        Vector3::new(self.x_m, self.z_m, self.theta_rad)
    }

    /// Inverse of [`TaskPose::to_vector`].
    pub fn from_vector(v: &Vector3<f64>) -> Self {
        Self {
            x_m: v[0],
            z_m: v[1],
            theta_rad: v[2],
        }
    }
}

/// Joint coordinates of the 3RRP mechanism.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rrp3Joints {
    /// Actuated arm angles, rad, on the branch `(home_i − pi, home_i + pi]`.
    pub q_rad: [f64; 3],
    /// Passive slider lengths from S to the arm tip along each prong, m (> 0).
    pub s_m: [f64; 3],
}

/// Wraps an angle to `(-pi, pi]`.
#[inline]
pub fn wrap_pi(angle_rad: f64) -> f64 {
    const TWO_PI: f64 = 2.0 * PI;
    // `rem_euclid` is `fmod` (a slow software routine) plus a shift of negative results; for
    // `|angle| < 2π` — every call in the tick — `angle % 2π == angle` exactly, so the shift
    // alone gives the same bits without the `fmod`.
    let r = if angle_rad.abs() < TWO_PI {
        if angle_rad < 0.0 {
            angle_rad + TWO_PI
        } else {
            angle_rad
        }
    } else {
        angle_rad.rem_euclid(TWO_PI)
    };
    if r > PI { r - TWO_PI } else { r }
}

fn check_geometry(geometry: &Rrp3Geometry) -> Result<(), KinematicsError> {
    const NAMES: [&str; 3] = ["arm_lengths_m[0]", "arm_lengths_m[1]", "arm_lengths_m[2]"];
    for (i, l) in geometry.arm_lengths_m.iter().enumerate() {
        if !l.is_finite() {
            return Err(KinematicsError::NonFinite { field: NAMES[i] });
        }
        if *l <= 0.0 {
            return Err(KinematicsError::InvalidGeometry { field: NAMES[i] });
        }
    }
    Ok(())
}

fn check_pose_finite(pose: &TaskPose) -> Result<(), KinematicsError> {
    if !pose.x_m.is_finite() {
        return Err(KinematicsError::NonFinite { field: "x_m" });
    }
    if !pose.z_m.is_finite() {
        return Err(KinematicsError::NonFinite { field: "z_m" });
    }
    if !pose.theta_rad.is_finite() {
        return Err(KinematicsError::NonFinite { field: "theta_rad" });
    }
    Ok(())
}

/// Checks that `pose` lies in the usable workspace: the disc of `workspace_radius_m` and the
/// rotation range `[theta_min_rad, theta_max_rad]`.
pub fn check_workspace(geometry: &Rrp3Geometry, pose: &TaskPose) -> Result<(), KinematicsError> {
    check_pose_finite(pose)?;
    let r = pose.x_m.hypot(pose.z_m);
    if r > geometry.workspace_radius_m {
        return Err(KinematicsError::OutsideWorkspace {
            quantity: "distance of the GH centre from the base centre",
            value: r,
            min: 0.0,
            max: geometry.workspace_radius_m,
            unit: "m",
        });
    }
    if pose.theta_rad < geometry.theta_min_rad || pose.theta_rad > geometry.theta_max_rad {
        return Err(KinematicsError::OutsideWorkspace {
            quantity: "end-effector rotation theta",
            value: pose.theta_rad,
            min: geometry.theta_min_rad,
            max: geometry.theta_max_rad,
            unit: "rad",
        });
    }
    Ok(())
}

/// Inverse kinematics inside the usable workspace (kinematics.md §1, closed form per arm).
///
/// Refuses poses outside the disc or the rotation range with
/// [`KinematicsError::OutsideWorkspace`]. Use [`inverse_reachable`] to solve any pose the arms
/// can physically reach (the simulator needs that at the mechanical end stops).
pub fn inverse(geometry: &Rrp3Geometry, pose: &TaskPose) -> Result<Rrp3Joints, KinematicsError> {
    check_geometry(geometry)?;
    check_workspace(geometry, pose)?;
    inverse_reachable(geometry, pose)
}

/// Inverse kinematics without the workspace check: succeeds wherever every arm reaches its
/// prong line (`|K_i| < l_i`) with a positive slider length.
pub fn inverse_reachable(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
) -> Result<Rrp3Joints, KinematicsError> {
    solve_arms(geometry, pose).map(|(joints, _)| joints)
}

/// Intermediate terms of the closed-form inverse kinematics of one arm at a pose
/// (kinematics.md §1): prong direction `d = (cos a, sin a)`, normal `n = (sin a, −cos a)`.
/// Kept so that the simulator's dynamics at the same pose need no trigonometry of their own.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmTerms {
    /// Prong angle `a_i = theta + phi_i`, rad.
    pub a_rad: f64,
    /// `sin a_i`.
    pub sin_a: f64,
    /// `cos a_i`.
    pub cos_a: f64,
    /// `K_i = S · n_i`, m.
    pub k_m: f64,
    /// `S · d_i`, m.
    pub sd_m: f64,
}

/// [`inverse_reachable`] with each arm's intermediate terms.
fn solve_arms(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
) -> Result<(Rrp3Joints, [ArmTerms; 3]), KinematicsError> {
    check_geometry(geometry)?;
    check_pose_finite(pose)?;
    let mut q_rad = [0.0; 3];
    let mut s_m = [0.0; 3];
    let mut arms = [ArmTerms {
        a_rad: 0.0,
        sin_a: 0.0,
        cos_a: 0.0,
        k_m: 0.0,
        sd_m: 0.0,
    }; 3];
    let prongs = prong_sin_cos(pose.theta_rad);
    for i in 0..3 {
        let l = geometry.arm_lengths_m[i];
        let a = pose.theta_rad + PRONG_ANGLES_RAD[i];
        let (sin_a, cos_a) = prongs[i];
        // d = (cos a, sin a) along the prong, n = (sin a, -cos a) normal to it.
        let k = pose.x_m * sin_a - pose.z_m * cos_a; // K_i = S · n_i
        if k.abs() >= l {
            return Err(KinematicsError::Unreachable { arm: i });
        }
        let along = (l * l - k * k).sqrt();
        let tip_x = k * sin_a + along * cos_a;
        let tip_z = -k * cos_a + along * sin_a;
        let sd = pose.x_m * cos_a + pose.z_m * sin_a; // S · d_i
        let s = along - sd;
        if s <= MIN_SLIDER_FRACTION * l {
            return Err(KinematicsError::Unreachable { arm: i });
        }
        q_rad[i] = HOME_Q_RAD[i] + wrap_pi(tip_z.atan2(tip_x) - HOME_Q_RAD[i]);
        s_m[i] = s;
        arms[i] = ArmTerms {
            a_rad: a,
            sin_a,
            cos_a,
            k_m: k,
            sd_m: sd,
        };
    }
    Ok((Rrp3Joints { q_rad, s_m }, arms))
}

/// [`inverse_reachable`] and [`inverse_jacobian_at`] in one pass (bit-identical to calling
/// both: the closure matrices reuse the inverse kinematics' `sin a_i`, `cos a_i`), with the
/// arms' intermediate terms. The outer error is the inverse kinematics'; the inner one the
/// Jacobian's (a pose can be reachable and singular).
#[allow(clippy::type_complexity)]
pub fn inverse_with_inverse_jacobian(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
) -> Result<
    (
        Rrp3Joints,
        [ArmTerms; 3],
        Result<Matrix3<f64>, KinematicsError>,
    ),
    KinematicsError,
> {
    let (joints, arms) = solve_arms(geometry, pose)?;
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for i in 0..3 {
        let t = &arms[i];
        a[(i, 0)] = t.sin_a;
        a[(i, 1)] = -t.cos_a;
        a[(i, 2)] = -joints.s_m[i];
        b[i] = -geometry.arm_lengths_m[i] * (joints.q_rad[i] - t.a_rad).cos();
    }
    let j_inv = check_singular(geometry, &a, &b).map(|()| {
        let mut j_inv = a;
        for i in 0..3 {
            for c in 0..3 {
                j_inv[(i, c)] /= b[i];
            }
        }
        j_inv
    });
    Ok((joints, arms, j_inv))
}

/// Forward kinematics (kinematics.md §1, closed form): pose and slider lengths for arm angles.
///
/// Accepts any `q` for which the mechanism can be assembled with positive slider lengths; the
/// returned `theta_rad` is in `(-pi, pi]`. Never returns NaN.
pub fn forward(
    geometry: &Rrp3Geometry,
    q_rad: [f64; 3],
) -> Result<(TaskPose, [f64; 3]), KinematicsError> {
    forward_with_prongs(geometry, q_rad).map(|(pose, s_m, _)| (pose, s_m))
}

/// `(sin a_i, cos a_i)` of the prong angles `a_i = theta + phi_i` at a solved pose.
pub type ProngSinCos = [(f64, f64); 3];

/// [`forward`] with the prong angles' `(sin, cos)` at the returned `theta` — the values
/// [`jacobian_at`] would compute again from the same angles (see [`jacobian_at_prongs`]):
/// the runtime runs both every tick at the same pose.
pub fn forward_with_prongs(
    geometry: &Rrp3Geometry,
    q_rad: [f64; 3],
) -> Result<(TaskPose, [f64; 3], ProngSinCos), KinematicsError> {
    const NAMES: [&str; 3] = ["q_rad[0]", "q_rad[1]", "q_rad[2]"];
    check_geometry(geometry)?;
    for (i, q) in q_rad.iter().enumerate() {
        if !q.is_finite() {
            return Err(KinematicsError::NonFinite { field: NAMES[i] });
        }
    }
    let mut tips = [(0.0, 0.0); 3];
    let (mut a_sum, mut b_sum) = (0.0, 0.0);
    for i in 0..3 {
        let l = geometry.arm_lengths_m[i];
        let (sq, cq) = q_rad[i].sin_cos();
        tips[i] = (l * cq, l * sq);
        let (sp, cp) = PRONG_SIN_COS[i];
        // Summing (tip_i - S) · n_i = 0 over the arms eliminates S because sum n_i = 0.
        a_sum += tips[i].0 * cp + tips[i].1 * sp;
        b_sum += tips[i].0 * sp - tips[i].1 * cp;
    }
    let l_max = geometry
        .arm_lengths_m
        .iter()
        .fold(0.0_f64, |m, l| m.max(*l));
    let tolerance = SINGULAR_TOLERANCE * l_max;
    // `hypot(a, b) >= max(|a|, |b|)` (rounding is monotone and the maximum is representable),
    // so the `hypot` — a slow libm routine — only decides when both sums are below the
    // tolerance; same result for every input, NaN included.
    if a_sum.abs().max(b_sum.abs()) < tolerance && a_sum.hypot(b_sum) < tolerance {
        return Err(KinematicsError::Singular);
    }
    let theta0 = (-b_sum).atan2(a_sum);
    let mut first_bad_arm = 0;
    for candidate in [theta0, wrap_pi(theta0 + PI)] {
        // S solves n_i · S = n_i · tip_i (consistent, rank 2); the three normals are 120° apart,
        // so N^T N = 1.5 I and the least-squares solution is S = (2/3) sum n_i (n_i · tip_i).
        let mut normals = [(0.0, 0.0); 3];
        let prongs = prong_sin_cos(candidate);
        let (mut sx, mut sz) = (0.0, 0.0);
        for i in 0..3 {
            let (sin_a, cos_a) = prongs[i];
            normals[i] = (sin_a, -cos_a);
            let rhs = normals[i].0 * tips[i].0 + normals[i].1 * tips[i].1;
            sx += normals[i].0 * rhs;
            sz += normals[i].1 * rhs;
        }
        sx *= 2.0 / 3.0;
        sz *= 2.0 / 3.0;
        let mut s_m = [0.0; 3];
        let mut ok = true;
        for i in 0..3 {
            // d_i = (-n_i.z, n_i.x)
            let (dx, dz) = (-normals[i].1, normals[i].0);
            s_m[i] = (tips[i].0 - sx) * dx + (tips[i].1 - sz) * dz;
            if s_m[i] <= MIN_SLIDER_FRACTION * geometry.arm_lengths_m[i] {
                if ok {
                    first_bad_arm = i;
                }
                ok = false;
            }
        }
        if ok {
            let pose = TaskPose {
                x_m: sx,
                z_m: sz,
                theta_rad: candidate,
            };
            return Ok((pose, s_m, prongs));
        }
    }
    Err(KinematicsError::Unreachable { arm: first_bad_arm })
}

/// Closure-derivative matrices at a solved configuration: `A dX = B dq` with
/// `A_i = (n_i.x, n_i.z, -s_i)` and `B = diag(-l_i cos(q_i - a_i))`.
///
/// Derivation: differentiate `(tip_i(q_i) - S) · n_i(theta) = 0`, using `dn_i/dtheta = d_i`
/// and `(tip_i - S) · d_i = s_i` (kinematics.md §1, "differentiate the closure equations").
fn closure_matrices(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
    joints: &Rrp3Joints,
) -> (Matrix3<f64>, Vector3<f64>) {
    closure_matrices_with(geometry, pose, joints, &prong_sin_cos(pose.theta_rad))
}

/// `(sin, cos)` of the prong angles `theta + phi_i`: one `sin_cos(theta)` and the angle-sum
/// identities with the constant [`PRONG_SIN_COS`] instead of three `sin_cos` (a libm call of
/// ≈ 120 instructions each; the kinematics run three times a tick). Equal to
/// `(theta + phi_i).sin_cos()` to round-off (a few 1e-16, no larger than the rounding of the
/// sum `theta + phi_i` itself), not bit for bit; every kinematic routine uses this one, so
/// they stay consistent with each other.
#[inline]
fn prong_sin_cos(theta_rad: f64) -> ProngSinCos {
    let (s, c) = theta_rad.sin_cos();
    let mut out = [(0.0, 0.0); 3];
    for (o, &(sp, cp)) in out.iter_mut().zip(&PRONG_SIN_COS) {
        *o = (s * cp + c * sp, c * cp - s * sp);
    }
    out
}

/// [`closure_matrices`] with the prong angles' `(sin, cos)` given.
fn closure_matrices_with(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
    joints: &Rrp3Joints,
    prongs: &ProngSinCos,
) -> (Matrix3<f64>, Vector3<f64>) {
    let mut a = Matrix3::zeros();
    let mut b = Vector3::zeros();
    for i in 0..3 {
        let ang = pose.theta_rad + PRONG_ANGLES_RAD[i];
        let (sin_a, cos_a) = prongs[i];
        a[(i, 0)] = sin_a;
        a[(i, 1)] = -cos_a;
        a[(i, 2)] = -joints.s_m[i];
        b[i] = -geometry.arm_lengths_m[i] * (joints.q_rad[i] - ang).cos();
    }
    (a, b)
}

/// Analytic Jacobian `J = d(x, z, theta)/d(q1, q2, q3)` (rows x, z, theta), `J = A^-1 B`.
///
/// Accepts any reachable pose (no workspace check, so the runtime can use it at the edge of
/// the disc); fails with [`KinematicsError::Singular`] where `A` or `B` is not invertible.
pub fn jacobian(geometry: &Rrp3Geometry, pose: &TaskPose) -> Result<Matrix3<f64>, KinematicsError> {
    let joints = inverse_reachable(geometry, pose)?;
    jacobian_at(geometry, pose, &joints)
}

/// [`jacobian`] for a configuration already solved (saves the inverse kinematics).
pub fn jacobian_at(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
    joints: &Rrp3Joints,
) -> Result<Matrix3<f64>, KinematicsError> {
    let (a, b) = closure_matrices(geometry, pose, joints);
    check_singular(geometry, &a, &b)?;
    let a_inv = a.try_inverse().ok_or(KinematicsError::Singular)?;
    Ok(a_inv * Matrix3::from_diagonal(&b))
}

/// [`jacobian_at`] with the prong angles' `(sin, cos)` at `pose.theta_rad` given, as
/// [`forward_with_prongs`] returns them (bit-identical to [`jacobian_at`]: the same
/// `sin_cos` of the same angles, not recomputed).
pub fn jacobian_at_prongs(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
    joints: &Rrp3Joints,
    prongs: &ProngSinCos,
) -> Result<Matrix3<f64>, KinematicsError> {
    let (a, b) = closure_matrices_with(geometry, pose, joints, prongs);
    check_singular(geometry, &a, &b)?;
    let a_inv = a.try_inverse().ok_or(KinematicsError::Singular)?;
    Ok(a_inv * Matrix3::from_diagonal(&b))
}

/// Inverse Jacobian `dq/dX = B^-1 A`, formed without a matrix inversion (used by the simulator
/// to map task velocities to joint velocities and joint torques to task forces).
pub fn inverse_jacobian_at(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
    joints: &Rrp3Joints,
) -> Result<Matrix3<f64>, KinematicsError> {
    let (a, b) = closure_matrices(geometry, pose, joints);
    check_singular(geometry, &a, &b)?;
    let mut j_inv = a;
    for i in 0..3 {
        for c in 0..3 {
            j_inv[(i, c)] /= b[i];
        }
    }
    Ok(j_inv)
}

fn check_singular(
    geometry: &Rrp3Geometry,
    a: &Matrix3<f64>,
    b: &Vector3<f64>,
) -> Result<(), KinematicsError> {
    for i in 0..3 {
        if b[i].abs() < SINGULAR_TOLERANCE * geometry.arm_lengths_m[i] {
            return Err(KinematicsError::Singular);
        }
    }
    let l_max = geometry
        .arm_lengths_m
        .iter()
        .fold(0.0_f64, |m, l| m.max(*l));
    if a.determinant().abs() < SINGULAR_TOLERANCE * l_max {
        return Err(KinematicsError::Singular);
    }
    Ok(())
}

/// Manipulability `|det J|` (000 §4.2; rad²·m² per rad³ — the thesis normalises it by its maximum).
pub fn manipulability(jacobian: &Matrix3<f64>) -> f64 {
    jacobian.determinant().abs()
}

/// Distance from a singularity: the normalised manipulability
/// `w = |det J(pose)| / |det J(centre)|`, dimensionless, in `(0, 1]` over the reachable set.
///
/// Derivation (from the closure matrices `A`, `B` of [`jacobian`]): `det J = det B / det A` with
/// `det B = Π(−l_i c_i)`, `c_i = cos(q_i − a_i) = sqrt(1 − (K_i / l_i)²)` (the cosine between
/// arm `i` and its prong, ≥ 0 on the `+sqrt` branch), and `det A = −(√3/2) Σ s_i` because the
/// prong normals are 120° apart. Using `Σ s_i = Σ l_i c_i − S · Σ d_i = Σ l_i c_i`:
///
/// ```text
/// w = Π c_i · Σ l_i / Σ (l_i c_i)
/// ```
///
/// At the centre (`S = 0`, any `theta`) every `c_i = 1` and `w = 1`; since `Σ l_i c_i ≥
/// min c · Σ l_i ≥ Π c · Σ l_i`, `w ≤ 1` everywhere, so `|det J(centre)|` is the maximum over the
/// workspace (the thesis' normalisation, 000 §4.2). `det A` never vanishes for positive sliders
/// (no parallel singularity), so `w → 0` exactly at the serial singularities, where an arm
/// becomes perpendicular to its prong (`|K_i| → l_i`). `w` is independent of `theta` at the
/// centre and decreases towards the edge of reachability (`|S| → l`, where a slider bottoms
/// out).
///
/// Accepts any reachable pose (no workspace-disc check); unreachable poses fail as in
/// [`inverse_reachable`].
pub fn singularity_distance(
    geometry: &Rrp3Geometry,
    pose: &TaskPose,
) -> Result<f64, KinematicsError> {
    check_geometry(geometry)?;
    check_pose_finite(pose)?;
    let mut prod = 1.0;
    let mut sum_l = 0.0;
    let mut sum_lc = 0.0;
    for i in 0..3 {
        let l = geometry.arm_lengths_m[i];
        let a = pose.theta_rad + PRONG_ANGLES_RAD[i];
        let (sin_a, cos_a) = a.sin_cos();
        let k = pose.x_m * sin_a - pose.z_m * cos_a;
        if k.abs() >= l {
            return Err(KinematicsError::Unreachable { arm: i });
        }
        let along = (l * l - k * k).sqrt();
        if along - (pose.x_m * cos_a + pose.z_m * sin_a) <= MIN_SLIDER_FRACTION * l {
            return Err(KinematicsError::Unreachable { arm: i });
        }
        let c = along / l;
        prod *= c;
        sum_l += l;
        sum_lc += l * c;
    }
    Ok(prod * sum_l / sum_lc)
}

/// Largest grid accepted by [`translational_workspace`] per axis (larger requests are clamped).
pub const MAX_WORKSPACE_GRID_N: usize = 1024;

/// One grid point of [`translational_workspace`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct WorkspacePoint {
    /// Horizontal GH position, m.
    pub x_m: f64,
    /// Vertical GH position, m.
    pub z_m: f64,
    /// Whether every arm reaches its prong with a positive slider ([`inverse_reachable`]).
    pub reachable: bool,
    /// [`singularity_distance`] (= `|det J| / max |det J|`, 000 §4.2) where reachable, else 0.
    pub manipulability_ratio: f64,
}

/// Translational workspace at a fixed rotation `theta_rad` as plottable data (000 Fig. 4.1a,
/// Fig. 4.2): a `grid_n × grid_n` grid over the square `[−l_max, l_max]²` (which contains the
/// whole reachable set `|S| < l`), row-major with `z` outer (from `−l_max`) and `x` inner.
///
/// `grid_n = 1` gives the centre only; `grid_n` is clamped to [`MAX_WORKSPACE_GRID_N`]. A
/// non-finite `theta_rad` or invalid geometry marks every point unreachable. Allocates (not
/// for the tick).
pub fn translational_workspace(
    geometry: &Rrp3Geometry,
    theta_rad: f64,
    grid_n: usize,
) -> Vec<WorkspacePoint> {
    let n = grid_n.min(MAX_WORKSPACE_GRID_N);
    let l_max = geometry
        .arm_lengths_m
        .iter()
        .fold(0.0_f64, |m, l| if l.is_finite() { m.max(*l) } else { m });
    let coordinate = |i: usize| {
        if n <= 1 {
            0.0
        } else {
            -l_max + 2.0 * l_max * i as f64 / (n - 1) as f64
        }
    };
    let mut points = Vec::with_capacity(n * n);
    for iz in 0..n {
        for ix in 0..n {
            let (x_m, z_m) = (coordinate(ix), coordinate(iz));
            let pose = TaskPose {
                x_m,
                z_m,
                theta_rad,
            };
            let ratio = singularity_distance(geometry, &pose).ok();
            points.push(WorkspacePoint {
                x_m,
                z_m,
                reachable: ratio.is_some(),
                manipulability_ratio: ratio.unwrap_or(0.0),
            });
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prong_sines_from_the_angle_sums_match_sin_cos_to_round_off() {
        for k in -4000..=4000 {
            let theta = k as f64 * 1e-3;
            let p = prong_sin_cos(theta);
            for i in 0..3 {
                let (s, c) = (theta + PRONG_ANGLES_RAD[i]).sin_cos();
                assert!(
                    (p[i].0 - s).abs() <= 1e-15,
                    "{theta} {i}: {} vs {s}",
                    p[i].0
                );
                assert!(
                    (p[i].1 - c).abs() <= 1e-15,
                    "{theta} {i}: {} vs {c}",
                    p[i].1
                );
            }
        }
    }
    use approx::assert_abs_diff_eq;

    #[test]
    fn home_pose_gives_home_angles_and_full_sliders() {
        let g = Rrp3Geometry::default();
        let j = inverse(&g, &TaskPose::HOME).unwrap();
        for i in 0..3 {
            assert_abs_diff_eq!(j.q_rad[i], HOME_Q_RAD[i], epsilon = 1e-12);
            assert_abs_diff_eq!(j.s_m[i], g.arm_lengths_m[i], epsilon = 1e-12);
        }
    }

    #[test]
    fn forward_of_home_angles_is_home() {
        let g = Rrp3Geometry::default();
        let (pose, s) = forward(&g, HOME_Q_RAD).unwrap();
        assert_abs_diff_eq!(pose.x_m, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(pose.z_m, 0.0, epsilon = 1e-12);
        assert_abs_diff_eq!(pose.theta_rad, 0.0, epsilon = 1e-12);
        for s_i in s {
            assert_abs_diff_eq!(s_i, 0.20, epsilon = 1e-12);
        }
    }

    #[test]
    fn theta_row_at_home_is_one_third() {
        let g = Rrp3Geometry::default();
        let j = jacobian(&g, &TaskPose::HOME).unwrap();
        for c in 0..3 {
            assert_abs_diff_eq!(j[(2, c)], 1.0 / 3.0, epsilon = 1e-12);
        }
    }

    #[test]
    fn inverse_jacobian_is_the_inverse() {
        let g = Rrp3Geometry::default();
        let pose = TaskPose {
            x_m: 0.05,
            z_m: -0.07,
            theta_rad: 0.8,
        };
        let joints = inverse(&g, &pose).unwrap();
        let j = jacobian_at(&g, &pose, &joints).unwrap();
        let j_inv = inverse_jacobian_at(&g, &pose, &joints).unwrap();
        let product = j * j_inv;
        for r in 0..3 {
            for c in 0..3 {
                let expected = if r == c { 1.0 } else { 0.0 };
                assert_abs_diff_eq!(product[(r, c)], expected, epsilon = 1e-12);
            }
        }
    }

    #[test]
    fn outside_disc_and_rotation_range_are_refused() {
        let g = Rrp3Geometry::default();
        let far = TaskPose {
            x_m: 0.10,
            z_m: 0.07,
            theta_rad: 0.0,
        };
        assert!(matches!(
            inverse(&g, &far),
            Err(KinematicsError::OutsideWorkspace { unit: "m", .. })
        ));
        let twisted = TaskPose {
            x_m: 0.0,
            z_m: 0.0,
            theta_rad: 2.7,
        };
        assert!(matches!(
            inverse(&g, &twisted),
            Err(KinematicsError::OutsideWorkspace { unit: "rad", .. })
        ));
    }

    #[test]
    fn non_finite_inputs_name_the_field() {
        let g = Rrp3Geometry::default();
        let pose = TaskPose {
            x_m: 0.0,
            z_m: f64::NAN,
            theta_rad: 0.0,
        };
        assert_eq!(
            inverse(&g, &pose),
            Err(KinematicsError::NonFinite { field: "z_m" })
        );
        assert_eq!(
            forward(&g, [0.0, f64::INFINITY, 0.0]).unwrap_err(),
            KinematicsError::NonFinite { field: "q_rad[1]" }
        );
        assert!(matches!(
            jacobian(&g, &pose),
            Err(KinematicsError::NonFinite { .. })
        ));
    }

    #[test]
    fn unreachable_arm_is_named() {
        let g = Rrp3Geometry::default();
        // 0.25 m along the normal of prong 0 is beyond the 0.20 m arm.
        let (sin_a, cos_a) = PRONG_ANGLES_RAD[0].sin_cos();
        let pose = TaskPose {
            x_m: 0.25 * sin_a,
            z_m: -0.25 * cos_a,
            theta_rad: 0.0,
        };
        assert_eq!(
            inverse_reachable(&g, &pose),
            Err(KinematicsError::Unreachable { arm: 0 })
        );
    }

    #[test]
    fn errors_read_as_reasons() {
        let g = Rrp3Geometry::default();
        let far = TaskPose {
            x_m: 0.2,
            z_m: 0.0,
            theta_rad: 0.0,
        };
        let text = inverse(&g, &far).unwrap_err().to_string();
        assert!(text.contains("outside the workspace"), "{text}");
        assert!(text.contains("0.12"), "{text}");
    }

    #[test]
    fn singularity_distance_is_the_normalised_determinant() {
        let g = Rrp3Geometry::default();
        let at_home = manipulability(&jacobian(&g, &TaskPose::HOME).unwrap());
        for ix in -9..=9 {
            for iz in -9..=9 {
                for theta in [-2.5, 0.0, 0.7, 2.0] {
                    let pose = TaskPose {
                        x_m: 0.02 * ix as f64,
                        z_m: 0.02 * iz as f64,
                        theta_rad: theta,
                    };
                    let (Ok(w), Ok(j)) = (singularity_distance(&g, &pose), jacobian(&g, &pose))
                    else {
                        continue;
                    };
                    assert_abs_diff_eq!(w, manipulability(&j) / at_home, epsilon = 1e-12);
                    assert!(w > 0.0 && w <= 1.0 + 1e-12, "{w} at {pose:?}");
                }
            }
        }
        // Unequal arms: still |det J| / |det J(centre)|.
        let uneven = Rrp3Geometry {
            arm_lengths_m: [0.18, 0.2, 0.23],
            ..g
        };
        let centre = manipulability(&jacobian(&uneven, &TaskPose::HOME).unwrap());
        let pose = TaskPose {
            x_m: 0.05,
            z_m: -0.08,
            theta_rad: 0.4,
        };
        assert_abs_diff_eq!(
            singularity_distance(&uneven, &pose).unwrap(),
            manipulability(&jacobian(&uneven, &pose).unwrap()) / centre,
            epsilon = 1e-12
        );
    }

    #[test]
    fn singularity_distance_decreases_towards_the_edge_of_reach() {
        let g = Rrp3Geometry::default();
        let l = g.arm_lengths_m[0];
        for theta in [0.0, 0.5, 2.0, -1.3] {
            let at_centre = singularity_distance(
                &g,
                &TaskPose {
                    x_m: 0.0,
                    z_m: 0.0,
                    theta_rad: theta,
                },
            )
            .unwrap();
            assert_abs_diff_eq!(at_centre, 1.0, epsilon = 1e-15);
            for k in 0..24 {
                let phi = k as f64 * PI / 12.0 + 0.1;
                let mut previous = at_centre;
                for step in 1..=99 {
                    let r = l * step as f64 / 100.0;
                    let pose = TaskPose {
                        x_m: r * phi.cos(),
                        z_m: r * phi.sin(),
                        theta_rad: theta,
                    };
                    let w = singularity_distance(&g, &pose).unwrap();
                    assert!(w < previous, "not decreasing at r = {r}, phi = {phi}");
                    previous = w;
                }
            }
            // Towards the serial singularity of arm 0 (S perpendicular to prong 0): w → 0.
            let phi = theta + PRONG_ANGLES_RAD[0] + PI / 2.0;
            let near = |r: f64| TaskPose {
                x_m: r * phi.cos(),
                z_m: r * phi.sin(),
                theta_rad: theta,
            };
            assert!(singularity_distance(&g, &near(0.999 * l)).unwrap() < 0.1);
            assert!(singularity_distance(&g, &near(1.001 * l)).is_err());
        }
        let nan = TaskPose {
            x_m: f64::NAN,
            z_m: 0.0,
            theta_rad: 0.0,
        };
        assert_eq!(
            singularity_distance(&g, &nan),
            Err(KinematicsError::NonFinite { field: "x_m" })
        );
    }

    #[test]
    fn translational_workspace_grid() {
        let g = Rrp3Geometry::default();
        let n = 41;
        let l = g.arm_lengths_m[0];
        for theta in [0.0, 1.0] {
            let points = translational_workspace(&g, theta, n);
            assert_eq!(points.len(), n * n);
            let centre = points[n * n / 2];
            assert_abs_diff_eq!(centre.x_m, 0.0, epsilon = 1e-15);
            assert_abs_diff_eq!(centre.manipulability_ratio, 1.0, epsilon = 1e-12);
            assert_abs_diff_eq!(points[0].x_m, -l, epsilon = 1e-15);
            assert_abs_diff_eq!(points[n - 1].x_m, l, epsilon = 1e-15);
            assert_abs_diff_eq!(
                points[n].z_m,
                points[0].z_m + 2.0 * l / (n - 1) as f64,
                epsilon = 1e-15
            );
            for p in &points {
                let r = p.x_m.hypot(p.z_m);
                // Reachable exactly inside |S| < l (module docs of singularity_distance).
                if r < l - 1e-9 {
                    assert!(p.reachable, "{p:?}");
                } else if r > l + 1e-9 {
                    assert!(!p.reachable && p.manipulability_ratio == 0.0, "{p:?}");
                }
                if r <= g.workspace_radius_m {
                    assert!(p.manipulability_ratio >= 0.75, "{p:?}");
                }
            }
        }
        assert_eq!(translational_workspace(&g, 0.0, 1).len(), 1);
        assert!(translational_workspace(&g, 0.0, 0).is_empty());
        assert!(
            translational_workspace(&g, f64::NAN, 5)
                .iter()
                .all(|p| !p.reachable && p.manipulability_ratio == 0.0)
        );
        let json = serde_json::to_value(translational_workspace(&g, 0.0, 3)[4]).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"x_m": 0.0, "z_m": 0.0, "reachable": true, "manipulability_ratio": 1.0})
        );
    }

    #[test]
    fn prong_sines_and_cosines_are_those_of_the_prong_angles() {
        for i in 0..3 {
            let (s, c) = PRONG_ANGLES_RAD[i].sin_cos();
            assert_eq!(PRONG_SIN_COS[i].0.to_bits(), s.to_bits(), "sin, prong {i}");
            assert_eq!(PRONG_SIN_COS[i].1.to_bits(), c.to_bits(), "cos, prong {i}");
        }
    }

    #[test]
    fn wrap_pi_is_rem_euclid_bit_for_bit() {
        let reference = |a: f64| {
            let r = a.rem_euclid(2.0 * PI);
            if r > PI { r - 2.0 * PI } else { r }
        };
        let mut a: f64 = -20.0;
        while a < 20.0 {
            for x in [a, -a, a.next_up(), a.next_down()] {
                assert_eq!(wrap_pi(x).to_bits(), reference(x).to_bits(), "{x}");
            }
            a += 0.0137;
        }
        for x in [
            0.0,
            -0.0,
            PI,
            -PI,
            2.0 * PI,
            -2.0 * PI,
            1e300,
            f64::NAN,
            f64::INFINITY,
        ] {
            assert_eq!(wrap_pi(x).to_bits(), reference(x).to_bits(), "{x}");
        }
    }

    #[test]
    fn wrap_pi_range() {
        assert_abs_diff_eq!(wrap_pi(PI), PI, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_pi(-PI), PI, epsilon = 1e-15);
        assert_abs_diff_eq!(wrap_pi(3.0 * PI / 2.0), -PI / 2.0, epsilon = 1e-12);
    }
}
