//! The whole AssistOn-Arm chain: hand pose, 6×11 Jacobian, numeric inverse (000 §2.3.4,
//! kinematics.md §4).
//!
//! Serial order (000 §2.3.4): RP (abduction `alpha_1`, passive slider `d_1`) → 3RRP task
//! coordinates `(x, z, theta)` → R (internal/external rotation `alpha_2`) → Schmidt coupling
//! (`alpha_3`, `y_e`, `z_e`) → forearm–wrist (`gamma_1..3`) → handle slider `d_2`.
//!
//! # Frames and transforms (derived here)
//!
//! Eqs. (31)–(44) are partly garbled in the PDF text and their link lengths are defined only in
//! a missing figure, so they are not used verbatim; the chain is rebuilt from the module
//! descriptions and written as a product of elementary transforms. `Rx`, `Ry`, `Rz` are
//! right-handed elementary rotations, `k[i]` = `k_m[i]` (thesis `k_(i+1)`).
//!
//! * Base B (000's N, origin G on the abduction axis): `x` anterior (protraction +), `z` up,
//!   `y = z × x` (to the patient's left). With the default geometry G is the aligned GH centre
//!   at home, and the exoskeleton is on the right arm (its modules lie at `−y`).
//! * P = `Rz(alpha_1)`: the abduction joint rotates the sagittal 3RRP plane about the vertical
//!   axis through G (horizontal abduction +, as in the device description).
//! * O (3RRP base centre) = `R_P (k[0], k[1] + d_1, k[2])`: the slider `d_1` moves along the
//!   3RRP plane normal `p_y`.
//! * S (3RRP end effector) = `O + R_P (x, 0, z)`, U = `R_P Ry(−theta)` (flexion + is
//!   counter-clockwise in the `(x, z)` plane, kinematics.md §1).
//! * GH (on the internal/external rotation axis `u_z`) = `S + R_U (0, k[3], 0)`;
//!   L = `R_U Rz(alpha_2)`.
//! * Ξ (Schmidt input centre) = `GH + R_L (k[4], k[5], −k[6])`: `k[6]` is the nominal upper arm
//!   (GH to elbow axis along the humerus), `k[5]` puts the elbow module beside the arm.
//! * E (Schmidt output centre) = `Ξ + R_L (y_e, 0, z_e)`: the translation is expressed in L
//!   (eq. (30)), in the plane normal to the elbow axis `l_y`.
//! * H = `R_L Ry(pi/2 − alpha_3)`: elbow flexion about `−l_y` through E; H's x axis is the
//!   forearm (it hangs down at `alpha_3 = 0` and points forward at 90°).
//! * W (wrist centre, where all wrist axes meet) = `E + R_H (k[7], k[8], k[9])`: `k[7]` is the
//!   nominal forearm; `k[8]` brings the forearm link back from the elbow module.
//! * J = `R_H · Rx(gamma_1) Ry(gamma_2 + pi/2) Rx(gamma_3)` (kinematics.md §3, [`super::wrist`]).
//! * F (hand / handle point) = `W + R_J (k[10], k[11], k[12] + d_2)`: the handle slider runs
//!   along `j_z` (000's `Rc_3`), which is the forearm direction at neutral wrist angles.
//!
//! # Jacobian columns
//!
//! The 11 columns are the contract DoF names except `slider_m`, in contract order
//! ([`ARM_JOINT_NAMES`]). As in 000 §2.3.4 ("neglecting passive prismatic joint position
//! variable d_1, … 11 motion variables … 6×11"), the passive slider `d_1` and the unmeasured
//! handle slider `d_2` are not columns: both are parameters of [`ArmGeometry`]
//! (`slider_d1_m` — given, e.g. copied from the measured `slider_m`; `handle_d2_m` — fixed at a
//! configured value because nothing measures it). The 3RRP enters through its task coordinates
//! `(x, z, theta)`; its actuated angles `q` are not columns (see [`rrp3_actuator_angles`]).
//!
//! Rows: linear velocity of F (3), then angular velocity of J (3), both in the base frame. The
//! geometric Jacobian is formed analytically from the joint axes: a revolute column is
//! `(a × (F − p), a)` with axis `a` through point `p`, a prismatic column `(t, 0)`.

use core::f64::consts::{FRAC_PI_2, PI};

use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};

use super::KinematicsError;
use super::rrp3::{self, Rrp3Geometry, Rrp3Joints, TaskPose};
use super::wrist::{rot_x, rot_y, rot_z, vee};
use crate::rng::SplitMix64;

/// Number of Jacobian columns (chain variables other than the two sliders).
pub const ARM_JOINTS: usize = 11;

/// Contract DoF names of the columns, in Jacobian column order.
pub const ARM_JOINT_NAMES: [&str; ARM_JOINTS] = [
    "abduction_rad",
    "gh_x_m",
    "gh_z_m",
    "flexion_rad",
    "ie_rotation_rad",
    "elbow_rad",
    "elbow_y_m",
    "elbow_z_m",
    "pronation_rad",
    "wrist_flexion_rad",
    "wrist_deviation_rad",
];

/// Column indices of [`ARM_JOINT_NAMES`].
pub mod joint {
    /// `abduction_rad` (alpha_1)
    pub const ABDUCTION: usize = 0;
    /// `gh_x_m` (3RRP x)
    pub const GH_X: usize = 1;
    /// `gh_z_m` (3RRP z)
    pub const GH_Z: usize = 2;
    /// `flexion_rad` (3RRP theta)
    pub const FLEXION: usize = 3;
    /// `ie_rotation_rad` (alpha_2)
    pub const IE_ROTATION: usize = 4;
    /// `elbow_rad` (alpha_3)
    pub const ELBOW: usize = 5;
    /// `elbow_y_m` (Schmidt y_e)
    pub const ELBOW_Y: usize = 6;
    /// `elbow_z_m` (Schmidt z_e)
    pub const ELBOW_Z: usize = 7;
    /// `pronation_rad` (gamma_1)
    pub const PRONATION: usize = 8;
    /// `wrist_flexion_rad` (gamma_2)
    pub const WRIST_FLEXION: usize = 9;
    /// `wrist_deviation_rad` (gamma_3)
    pub const WRIST_DEVIATION: usize = 10;
}

const fn deg(d: f64) -> f64 {
    d * PI / 180.0
}

/// Kinematic parameters of the whole chain (serialised under `"arm"` of the device geometry).
///
/// Default (assumed; 000 prints no `k_i` values), a right-arm exoskeleton whose base origin G
/// is the aligned GH centre at home:
///
/// | index | meaning (frame, direction) | default |
/// | --- | --- | --- |
/// | `k_m[0]` | O − G along `p_x` | 0 |
/// | `k_m[1]` | O − G along `p_y` (3RRP plane lateral of the GH; `d_1` adds) | −0.10 m |
/// | `k_m[2]` | O − G along `p_z` | 0 |
/// | `k_m[3]` | GH − S along `u_y` (3RRP plane to humeral axis) | +0.10 m |
/// | `k_m[4]` | Ξ − GH along `l_x` | 0 |
/// | `k_m[5]` | Ξ − GH along `l_y` (elbow module beside the arm) | −0.08 m |
/// | `k_m[6]` | Ξ − GH along `−l_z`: nominal upper arm | 0.31 m |
/// | `k_m[7]` | W − E along `h_x`: nominal forearm | 0.255 m |
/// | `k_m[8]` | W − E along `h_y` (back to the forearm axis) | +0.08 m |
/// | `k_m[9]` | W − E along `h_z` | 0 |
/// | `k_m[10]` | F − W along `j_x` | 0 |
/// | `k_m[11]` | F − W along `j_y` | 0 |
/// | `k_m[12]` | F − W along `j_z` (wrist centre to grip at `d_2 = 0`) | 0.07 m |
///
/// Table 4.3 (passive alignment: upper arm 190–430 mm, forearm 230–280 mm) is covered:
/// upper arm `0.31 ± 0.12` m and forearm `0.255 ± 0.0251` m, see [`alignment_ranges`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmGeometry {
    /// Link offsets `k_1 .. k_13`, m (meanings in the table above).
    pub k_m: [f64; 13],
    /// Position of the passive slider `d_1` used by forward/jacobian/inverse, m (default 0;
    /// "d_1 fixed or given", kinematics.md §4 — copy the measured `slider_m` here).
    pub slider_d1_m: f64,
    /// Position of the unmeasured handle slider `d_2`, m (default 0, a configured constant).
    pub handle_d2_m: f64,
    /// `(min, max)` of every column, SI (default: the device description's DoF ranges, i.e.
    /// human ∩ device, 000 Tables 4.1, 4.2).
    pub joint_limits: [(f64, f64); ARM_JOINTS],
    /// Mechanical limit of the 3RRP translation: `hypot(gh_x, gh_z)` at most this, m (default
    /// 0.12, the 240 mm disc of 000 §3.1.1; the default box limits lie inside it).
    pub gh_translation_radius_m: f64,
    /// Mechanical limit of the Schmidt translation: `hypot(elbow_y, elbow_z)` at most this, m
    /// (default 0.024, the 48 mm circle; equals `SchmidtGeometry::workspace_radius_m`).
    pub elbow_translation_radius_m: f64,
}

impl Default for ArmGeometry {
    fn default() -> Self {
        Self {
            k_m: [
                0.0, -0.10, 0.0, 0.10, 0.0, -0.08, 0.31, 0.255, 0.08, 0.0, 0.0, 0.0, 0.07,
            ],
            slider_d1_m: 0.0,
            handle_d2_m: 0.0,
            // Same ranges as `device.rs` ASSISTON_DOFS (a test checks they agree).
            joint_limits: [
                (deg(-50.0), deg(120.0)), // abduction
                (-0.025, 0.025),          // gh_x
                (-0.050, 0.030),          // gh_z
                (deg(-50.0), deg(150.0)), // flexion
                (deg(-90.0), deg(90.0)),  // ie rotation
                (0.0, deg(146.0)),        // elbow
                (-0.024, 0.024),          // elbow_y
                (-0.024, 0.024),          // elbow_z
                (deg(-60.0), deg(60.0)),  // pronation
                (deg(-60.0), deg(54.0)),  // wrist flexion
                (deg(-17.0), deg(40.0)),  // wrist deviation
            ],
            gh_translation_radius_m: 0.12,
            elbow_translation_radius_m: 0.024,
        }
    }
}

/// Hand (handle) frame J in the base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmPose {
    /// Position of the handle point F, m.
    pub position_m: Vector3<f64>,
    /// Orientation `B_R_J`.
    pub rotation: Matrix3<f64>,
}

const K_NAMES: [&str; 13] = [
    "k_m[0]", "k_m[1]", "k_m[2]", "k_m[3]", "k_m[4]", "k_m[5]", "k_m[6]", "k_m[7]", "k_m[8]",
    "k_m[9]", "k_m[10]", "k_m[11]", "k_m[12]",
];

const LIMIT_NAMES: [&str; ARM_JOINTS] = [
    "joint_limits[0]",
    "joint_limits[1]",
    "joint_limits[2]",
    "joint_limits[3]",
    "joint_limits[4]",
    "joint_limits[5]",
    "joint_limits[6]",
    "joint_limits[7]",
    "joint_limits[8]",
    "joint_limits[9]",
    "joint_limits[10]",
];

/// Checks the geometry: every number finite, `min ≤ max` for every column, positive radii.
pub fn check_geometry(g: &ArmGeometry) -> Result<(), KinematicsError> {
    for (i, k) in g.k_m.iter().enumerate() {
        if !k.is_finite() {
            return Err(KinematicsError::NonFinite { field: K_NAMES[i] });
        }
    }
    if !g.slider_d1_m.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "slider_d1_m",
        });
    }
    if !g.handle_d2_m.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "handle_d2_m",
        });
    }
    for (i, (lo, hi)) in g.joint_limits.iter().enumerate() {
        if !lo.is_finite() || !hi.is_finite() {
            return Err(KinematicsError::NonFinite {
                field: LIMIT_NAMES[i],
            });
        }
        if lo > hi {
            return Err(KinematicsError::InvalidGeometry {
                field: LIMIT_NAMES[i],
            });
        }
    }
    for (r, field) in [
        (g.gh_translation_radius_m, "gh_translation_radius_m"),
        (g.elbow_translation_radius_m, "elbow_translation_radius_m"),
    ] {
        if !r.is_finite() {
            return Err(KinematicsError::NonFinite { field });
        }
        if r <= 0.0 {
            return Err(KinematicsError::InvalidGeometry { field });
        }
    }
    Ok(())
}

fn check_joints(joints: &[f64; ARM_JOINTS]) -> Result<(), KinematicsError> {
    for (i, q) in joints.iter().enumerate() {
        if !q.is_finite() {
            return Err(KinematicsError::NonFinite {
                field: ARM_JOINT_NAMES[i],
            });
        }
    }
    Ok(())
}

/// `(min, max)` per column, SI.
pub fn joint_limits(g: &ArmGeometry) -> [(f64, f64); ARM_JOINTS] {
    g.joint_limits
}

/// Neutral pose: everything 0 except the elbow at 90° (the device home), clamped into the
/// limits.
pub fn home(g: &ArmGeometry) -> [f64; ARM_JOINTS] {
    let mut q = [0.0; ARM_JOINTS];
    q[joint::ELBOW] = deg(90.0);
    for (v, (lo, hi)) in q.iter_mut().zip(g.joint_limits.iter()) {
        *v = v.max(*lo).min(*hi);
    }
    q
}

/// Whether `joints` is inside the box limits and both translation circles (to `slack`).
pub fn within_limits(g: &ArmGeometry, joints: &[f64; ARM_JOINTS], slack: f64) -> bool {
    let in_box = joints
        .iter()
        .zip(g.joint_limits.iter())
        .all(|(q, (lo, hi))| *q >= lo - slack && *q <= hi + slack);
    in_box
        && joints[joint::GH_X].hypot(joints[joint::GH_Z]) <= g.gh_translation_radius_m + slack
        && joints[joint::ELBOW_Y].hypot(joints[joint::ELBOW_Z])
            <= g.elbow_translation_radius_m + slack
}

/// Projects `joints` onto the limits: clamp each column into its box, then pull the 3RRP and
/// Schmidt translations radially into their circles.
pub fn project_to_limits(g: &ArmGeometry, joints: &mut [f64; ARM_JOINTS]) {
    for (q, (lo, hi)) in joints.iter_mut().zip(g.joint_limits.iter()) {
        *q = q.max(*lo).min(*hi);
    }
    for (a, b, r) in circles(g) {
        let n = joints[a].hypot(joints[b]);
        if n > r {
            // Shrink by a further ulp-scale factor until rounding cannot leave it outside.
            let mut scale = r / n;
            while (joints[a] * scale).hypot(joints[b] * scale) > r {
                scale *= 1.0 - f64::EPSILON;
            }
            joints[a] *= scale;
            joints[b] *= scale;
        }
    }
}

/// Every frame of the chain a column needs (module docs).
struct Chain {
    r_p: Matrix3<f64>,
    s: Vector3<f64>,
    r_u: Matrix3<f64>,
    gh: Vector3<f64>,
    r_l: Matrix3<f64>,
    e: Vector3<f64>,
    r_h: Matrix3<f64>,
    /// `R_H Rx(gamma_1)`, whose y axis is the wrist-flexion axis.
    r_h1: Matrix3<f64>,
    w: Vector3<f64>,
    r_j: Matrix3<f64>,
    f: Vector3<f64>,
}

fn chain(g: &ArmGeometry, q: &[f64; ARM_JOINTS]) -> Chain {
    let k = &g.k_m;
    let r_p = rot_z(q[joint::ABDUCTION]);
    let o = r_p * Vector3::new(k[0], k[1] + g.slider_d1_m, k[2]);
    let s = o + r_p * Vector3::new(q[joint::GH_X], 0.0, q[joint::GH_Z]);
    let r_u = r_p * rot_y(-q[joint::FLEXION]);
    let gh = s + r_u * Vector3::new(0.0, k[3], 0.0);
    let r_l = r_u * rot_z(q[joint::IE_ROTATION]);
    let xi = gh + r_l * Vector3::new(k[4], k[5], -k[6]);
    let e = xi + r_l * Vector3::new(q[joint::ELBOW_Y], 0.0, q[joint::ELBOW_Z]);
    let r_h = r_l * rot_y(FRAC_PI_2 - q[joint::ELBOW]);
    let w = e + r_h * Vector3::new(k[7], k[8], k[9]);
    let r_h1 = r_h * rot_x(q[joint::PRONATION]);
    let r_j = r_h1 * rot_y(q[joint::WRIST_FLEXION] + FRAC_PI_2) * rot_x(q[joint::WRIST_DEVIATION]);
    let f = w + r_j * Vector3::new(k[10], k[11], k[12] + g.handle_d2_m);
    Chain {
        r_p,
        s,
        r_u,
        gh,
        r_l,
        e,
        r_h,
        r_h1,
        w,
        r_j,
        f,
    }
}

fn jacobian_of(c: &Chain) -> SMatrix<f64, 6, ARM_JOINTS> {
    let mut j = SMatrix::<f64, 6, ARM_JOINTS>::zeros();
    let mut revolute = |col: usize, axis: Vector3<f64>, through: &Vector3<f64>| {
        let v = axis.cross(&(c.f - through));
        j.fixed_view_mut::<3, 1>(0, col).copy_from(&v);
        j.fixed_view_mut::<3, 1>(3, col).copy_from(&axis);
    };
    revolute(joint::ABDUCTION, Vector3::z(), &Vector3::zeros());
    revolute(joint::FLEXION, -c.r_p.column(1), &c.s);
    revolute(joint::IE_ROTATION, c.r_u.column(2).into_owned(), &c.gh);
    revolute(joint::ELBOW, -c.r_l.column(1), &c.e);
    revolute(joint::PRONATION, c.r_h.column(0).into_owned(), &c.w);
    revolute(joint::WRIST_FLEXION, c.r_h1.column(1).into_owned(), &c.w);
    revolute(joint::WRIST_DEVIATION, c.r_j.column(0).into_owned(), &c.w);
    for (col, t) in [
        (joint::GH_X, c.r_p.column(0)),
        (joint::GH_Z, c.r_p.column(2)),
        (joint::ELBOW_Y, c.r_l.column(0)),
        (joint::ELBOW_Z, c.r_l.column(2)),
    ] {
        j.fixed_view_mut::<3, 1>(0, col).copy_from(&t);
    }
    j
}

/// Hand pose for the 11 column values (module docs), with `d_1`, `d_2` from the geometry.
///
/// No limit check (a pure map: the server checks limits per column); fails only for
/// non-finite input. Allocation-free.
pub fn forward(g: &ArmGeometry, joints: &[f64; ARM_JOINTS]) -> Result<ArmPose, KinematicsError> {
    check_geometry(g)?;
    check_joints(joints)?;
    let c = chain(g, joints);
    Ok(ArmPose {
        position_m: c.f,
        rotation: c.r_j,
    })
}

/// Geometric 6×11 Jacobian (module docs): rows `(v_x, v_y, v_z, w_x, w_y, w_z)` of the handle
/// in the base frame, columns [`ARM_JOINT_NAMES`]. Analytic; allocation-free.
pub fn jacobian(
    g: &ArmGeometry,
    joints: &[f64; ARM_JOINTS],
) -> Result<SMatrix<f64, 6, ARM_JOINTS>, KinematicsError> {
    check_geometry(g)?;
    check_joints(joints)?;
    Ok(jacobian_of(&chain(g, joints)))
}

/// [`forward`] and [`jacobian`] from one pass over the chain.
pub fn forward_and_jacobian(
    g: &ArmGeometry,
    joints: &[f64; ARM_JOINTS],
) -> Result<(ArmPose, SMatrix<f64, 6, ARM_JOINTS>), KinematicsError> {
    check_geometry(g)?;
    check_joints(joints)?;
    let c = chain(g, joints);
    Ok((
        ArmPose {
            position_m: c.f,
            rotation: c.r_j,
        },
        jacobian_of(&c),
    ))
}

/// Rotation vector (axis × angle, angle in `[0, pi]`) of a rotation matrix: the inverse of the
/// exponential map, robust at 0 and at `pi`.
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = vee(r); // sin(angle) · axis
    let sin_angle = s.norm();
    let cos_angle = ((r.trace() - 1.0) * 0.5).clamp(-1.0, 1.0);
    let angle = sin_angle.atan2(cos_angle);
    if angle < 1e-6 {
        // angle / sin(angle) = 1 + angle²/6 + O(angle⁴)
        return s * (1.0 + angle * angle / 6.0);
    }
    if angle < PI - 1e-6 {
        return s * (angle / sin_angle);
    }
    // Near pi the skew part vanishes: take the axis from the symmetric part,
    // (R + R^T)/2 − cos(angle) I = (1 − cos(angle)) a a^T.
    let m = (r + r.transpose()) * 0.5 - Matrix3::identity() * cos_angle;
    let mut best = 0;
    for i in 1..3 {
        if m[(i, i)] > m[(best, best)] {
            best = i;
        }
    }
    let mut axis = m.column(best).into_owned();
    let n = axis.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    axis /= n;
    if axis.dot(&s) < 0.0 {
        axis = -axis;
    }
    axis * angle
}

/// Settings of [`inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmInverseOptions {
    /// Iteration cap (default 200).
    pub max_iterations: usize,
    /// Success when the residual (see [`ArmInverse::residual`]) is at most this (default 1e-10).
    pub tolerance: f64,
    /// Damping `lambda` of the damped least-squares step (default 1e-3, in the mixed m/rad
    /// units of the task error).
    pub damping: f64,
}

impl Default for ArmInverseOptions {
    fn default() -> Self {
        Self {
            max_iterations: 200,
            tolerance: 1e-10,
            damping: 1e-3,
        }
    }
}

/// Result of [`inverse`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmInverse {
    /// The solution, inside the limits.
    pub joints: [f64; ARM_JOINTS],
    /// Iterations (damped least-squares steps) taken.
    pub iterations: usize,
    /// `|p_target − p| + |log(R_target R^T)|` at the solution: position error in m plus the
    /// axis-angle orientation error in rad.
    pub residual: f64,
}

/// Largest task error fed to one damped least-squares step (position m, orientation rad):
/// larger errors are scaled down so every step stays in the linear range.
const MAX_STEP_POSITION_M: f64 = 0.05;
const MAX_STEP_ROTATION_RAD: f64 = 0.3;

/// A start counts as stalled when its best residual has not dropped below
/// `STALL_IMPROVEMENT ×` its previous best for `STALL_ITERATIONS` iterations.
const STALL_ITERATIONS: usize = 8;
const STALL_IMPROVEMENT: f64 = 0.9;
/// Seed of the restart generator (fixed: the solver is deterministic).
const RESTART_RNG_SEED: u64 = 0x5EED_A551_57A2_0001;

/// Deviation from orthonormality accepted in an inverse target (same as the HTTP API).
pub const TARGET_ROTATION_TOLERANCE: f64 = 1e-6;

/// Numeric inverse kinematics (000 §2.3.4: "an efficient numerical solution … iterative";
/// `d_1` is given by the geometry): damped least squares
/// `dq = J^T (J J^T + lambda² I)^-1 e` with `e = (p_t − p, log(R_t R^T))` (position error
/// scaled to at most 0.05 m and orientation error to at most 0.3 rad per step), starting from
/// `seed` projected onto the limits.
///
/// Limits: every iterate is projected onto the limits ([`project_to_limits`]); a column at a
/// box bound whose step points outward is frozen for that step, and a translation pair on its
/// circle moves only along the tangent (the step is recomputed with those constraints), so the
/// solver slides along the bounds instead of stalling. The target rotation must be orthonormal
/// to [`TARGET_ROTATION_TOLERANCE`] and is projected onto SO(3) first.
///
/// Restarts: 11 columns for 6 task coordinates plus tight wrist limits give local minima
/// against the limits. When a start has not reduced its best residual by 10 % for 8
/// iterations, the solver restarts from a configuration drawn uniformly in the limits
/// (deterministic generator, fixed seed); `max_iterations` bounds the total over all starts
/// and `iterations` reports that total. From `home` this solves 4999 of 5000 random targets
/// drawn uniformly in the limits within the default 200 iterations (median 20); from a seed
/// near the solution it converges without restarting.
///
/// The residual is `|p_t − p| + |log(R_t R^T)|` (m + rad), the default tolerance 1e-10.
///
/// Errors: [`KinematicsError::NonFinite`] (target, seed, options),
/// [`KinematicsError::InvalidGeometry`] (options: `max_iterations` = 0, tolerance ≤ 0,
/// damping < 0), [`KinematicsError::NoSolution`] (target rotation is not a rotation),
/// [`KinematicsError::DidNotConverge`] with the best residual seen when the tolerance is not
/// met within `max_iterations` (e.g. the target is outside the reachable set).
pub fn inverse(
    g: &ArmGeometry,
    target: &ArmPose,
    seed: &[f64; ARM_JOINTS],
    options: &ArmInverseOptions,
) -> Result<ArmInverse, KinematicsError> {
    check_geometry(g)?;
    check_joints(seed)?;
    if !target.position_m.iter().all(|v| v.is_finite()) {
        return Err(KinematicsError::NonFinite {
            field: "target.position_m",
        });
    }
    if !target.rotation.iter().all(|v| v.is_finite()) {
        return Err(KinematicsError::NonFinite {
            field: "target.rotation",
        });
    }
    if !options.tolerance.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "options.tolerance",
        });
    }
    if !options.damping.is_finite() {
        return Err(KinematicsError::NonFinite {
            field: "options.damping",
        });
    }
    if options.max_iterations == 0 {
        return Err(KinematicsError::InvalidGeometry {
            field: "options.max_iterations",
        });
    }
    if options.tolerance <= 0.0 {
        return Err(KinematicsError::InvalidGeometry {
            field: "options.tolerance",
        });
    }
    if options.damping < 0.0 {
        return Err(KinematicsError::InvalidGeometry {
            field: "options.damping",
        });
    }
    let r_target = project_to_so3(&target.rotation)?;

    let mut q = *seed;
    project_to_limits(g, &mut q);
    let lambda2 = options.damping * options.damping;
    // Restarts (module docs of `inverse`): deterministic seeds drawn uniformly in the limits.
    let mut restart_rng = SplitMix64::new(RESTART_RNG_SEED);
    let mut best_overall = f64::INFINITY;
    let mut best_in_start = f64::INFINITY;
    let mut last_progress = 0;
    for iteration in 0..=options.max_iterations {
        let c = chain(g, &q);
        let dp = target.position_m - c.f;
        let dr = log_so3(&(r_target * c.r_j.transpose()));
        let residual = dp.norm() + dr.norm();
        best_overall = best_overall.min(residual);
        if residual <= options.tolerance {
            return Ok(ArmInverse {
                joints: q,
                iterations: iteration,
                residual,
            });
        }
        if iteration == options.max_iterations {
            break;
        }
        if residual < STALL_IMPROVEMENT * best_in_start {
            best_in_start = residual;
            last_progress = iteration;
        } else if iteration - last_progress >= STALL_ITERATIONS {
            // Stuck in a local minimum (typically against the limits): start afresh.
            for (v, (lo, hi)) in q.iter_mut().zip(g.joint_limits.iter()) {
                *v = lo + (hi - lo) * restart_rng.uniform();
            }
            project_to_limits(g, &mut q);
            best_in_start = f64::INFINITY;
            last_progress = iteration;
            continue;
        }
        let scale_p = (MAX_STEP_POSITION_M / dp.norm()).min(1.0);
        let scale_r = (MAX_STEP_ROTATION_RAD / dr.norm().max(f64::MIN_POSITIVE)).min(1.0);
        let mut err = Vector6::zeros();
        err.fixed_rows_mut::<3>(0).copy_from(&(dp * scale_p));
        err.fixed_rows_mut::<3>(3).copy_from(&(dr * scale_r));
        let jac = jacobian_of(&c);
        let dq = constrained_step(g, &q, &jac, &err, lambda2)?;
        for i in 0..ARM_JOINTS {
            q[i] += dq[i];
        }
        project_to_limits(g, &mut q);
    }
    Err(KinematicsError::DidNotConverge {
        iterations: options.max_iterations,
        residual: best_overall,
    })
}

/// The two translation circles: `(first column, second column, radius)`.
fn circles(g: &ArmGeometry) -> [(usize, usize, f64); 2] {
    [
        (joint::GH_X, joint::GH_Z, g.gh_translation_radius_m),
        (joint::ELBOW_Y, joint::ELBOW_Z, g.elbow_translation_radius_m),
    ]
}

/// One damped least-squares step `dq = Jc^T (Jc Jc^T + lambda² I)^-1 e` with the active limits
/// removed from `Jc`: a column at a box bound whose step points outward is zeroed (frozen),
/// and a translation pair on its circle whose step points outward is restricted to the
/// tangent (its two columns `col_a`, `col_b` become `t_a c_t`, `t_b c_t` with
/// `c_t = t_a col_a + t_b col_b`, so the pair can only move along `t`). Repeated until no
/// further constraint becomes active (at most one pass per column).
fn constrained_step(
    g: &ArmGeometry,
    q: &[f64; ARM_JOINTS],
    jac: &SMatrix<f64, 6, ARM_JOINTS>,
    err: &Vector6<f64>,
    lambda2: f64,
) -> Result<SMatrix<f64, ARM_JOINTS, 1>, KinematicsError> {
    let mut frozen = [false; ARM_JOINTS];
    let mut tangent = [None::<(f64, f64)>; 2];
    let mut dq = SMatrix::<f64, ARM_JOINTS, 1>::zeros();
    for _pass in 0..=ARM_JOINTS {
        let mut jm = *jac;
        for (col, is_frozen) in frozen.iter().enumerate() {
            if *is_frozen {
                jm.column_mut(col).fill(0.0);
            }
        }
        for (k, (a, b, _)) in circles(g).into_iter().enumerate() {
            if let Some((ta, tb)) = tangent[k] {
                let ct = jm.column(a) * ta + jm.column(b) * tb;
                jm.set_column(a, &(ct * ta));
                jm.set_column(b, &(ct * tb));
            }
        }
        let lhs: Matrix6<f64> = jm * jm.transpose() + Matrix6::identity() * lambda2;
        let Some(chol) = lhs.cholesky() else {
            return Err(KinematicsError::Singular);
        };
        dq = jm.transpose() * chol.solve(err);
        let mut changed = false;
        for i in 0..ARM_JOINTS {
            let (lo, hi) = g.joint_limits[i];
            if !frozen[i] && ((q[i] <= lo && dq[i] < 0.0) || (q[i] >= hi && dq[i] > 0.0)) {
                frozen[i] = true;
                changed = true;
            }
        }
        for (k, (a, b, r)) in circles(g).into_iter().enumerate() {
            let n = q[a].hypot(q[b]);
            if tangent[k].is_none() && n > 0.0 && n >= r * (1.0 - 1e-9) {
                let (ua, ub) = (q[a] / n, q[b] / n);
                if ua * dq[a] + ub * dq[b] > 0.0 {
                    tangent[k] = Some((-ub, ua));
                    changed = true;
                }
            }
        }
        if !changed {
            break;
        }
    }
    for (i, is_frozen) in frozen.iter().enumerate() {
        if *is_frozen {
            dq[i] = 0.0;
        }
    }
    Ok(dq)
}

/// Nearest rotation to an almost-orthonormal matrix (Newton polar iteration
/// `R ← (R + R^-T)/2`, quadratically convergent); refuses matrices that are not rotations to
/// [`TARGET_ROTATION_TOLERANCE`].
fn project_to_so3(r: &Matrix3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
    let off = (r.transpose() * r - Matrix3::identity()).amax();
    if off > TARGET_ROTATION_TOLERANCE || (r.determinant() - 1.0).abs() > TARGET_ROTATION_TOLERANCE
    {
        return Err(KinematicsError::NoSolution {
            what: "the target rotation is not a rotation matrix (orthonormal, determinant +1)",
        });
    }
    let mut m = *r;
    for _ in 0..4 {
        let Some(inv) = m.try_inverse() else {
            return Err(KinematicsError::Singular);
        };
        m = (m + inv.transpose()) * 0.5;
    }
    Ok(m)
}

/// The 3RRP task pose `(x, z, theta)` held in a chain configuration.
pub fn rrp3_pose(joints: &[f64; ARM_JOINTS]) -> TaskPose {
    TaskPose {
        x_m: joints[joint::GH_X],
        z_m: joints[joint::GH_Z],
        theta_rad: joints[joint::FLEXION],
    }
}

/// Actuated 3RRP angles (and sliders) of a chain configuration, via [`rrp3::inverse`]
/// (workspace-checked).
pub fn rrp3_actuator_angles(
    rrp3_geometry: &Rrp3Geometry,
    joints: &[f64; ARM_JOINTS],
) -> Result<Rrp3Joints, KinematicsError> {
    rrp3::inverse(rrp3_geometry, &rrp3_pose(joints))
}

/// Sets the 3RRP columns `(x, z, theta)` of `joints` from measured actuator angles, via
/// [`rrp3::forward`]. Leaves `joints` unchanged on error.
pub fn set_rrp3_from_actuators(
    rrp3_geometry: &Rrp3Geometry,
    q_rad: [f64; 3],
    joints: &mut [f64; ARM_JOINTS],
) -> Result<(), KinematicsError> {
    let (pose, _) = rrp3::forward(rrp3_geometry, q_rad)?;
    joints[joint::GH_X] = pose.x_m;
    joints[joint::GH_Z] = pose.z_m;
    joints[joint::FLEXION] = pose.theta_rad;
    Ok(())
}

/// Human link lengths the chain can align to passively (000 Table 4.3), m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct AlignmentRanges {
    /// GH centre to elbow axis, `(min, max)`.
    pub upper_arm_m: (f64, f64),
    /// Elbow axis to wrist centre, `(min, max)`.
    pub forearm_m: (f64, f64),
}

/// Radius of the smallest circle containing a circular arc of unit radius spanning `span_rad`:
/// `sin(span/2)` below a half turn (half the chord), 1 from a half turn on.
fn arc_enclosing_radius(span_rad: f64) -> f64 {
    if span_rad >= PI {
        1.0
    } else {
        (0.5 * span_rad).sin()
    }
}

/// Passive-alignment ranges of the human link lengths (000 Table 4.3).
///
/// Forearm: with the human elbow at `c` (fixed in L) and forearm length `f`, the Schmidt
/// translation must be `o(alpha_3) = (c − Ξ) + R(alpha_3) (f − k_m[7]) e_x`, an arc of radius
/// `|f − k_m[7]|` over the elbow range. With the elbow placed at the best point the arc fits in
/// the circle of radius `rho = elbow_translation_radius_m` iff
/// `|f − k_m[7]| · arc_enclosing_radius(span) ≤ rho`: for 0–146° that is `rho / sin 73°`
/// (±25.1 mm around 255 mm → 229.9–280.1 mm).
///
/// Upper arm: a human GH displaced by `delta` along the humeral axis makes S trace an arc of
/// radius `|delta|` over the flexion range (200° ≥ 180°), which must fit in the 3RRP disc of
/// radius `gh_translation_radius_m` (0.31 ± 0.12 m → 190–430 mm).
pub fn alignment_ranges(g: &ArmGeometry) -> AlignmentRanges {
    let span = |i: usize| g.joint_limits[i].1 - g.joint_limits[i].0;
    let du = g.gh_translation_radius_m / arc_enclosing_radius(span(joint::FLEXION));
    let df = g.elbow_translation_radius_m / arc_enclosing_radius(span(joint::ELBOW));
    AlignmentRanges {
        upper_arm_m: (g.k_m[6] - du, g.k_m[6] + du),
        forearm_m: (g.k_m[7] - df, g.k_m[7] + df),
    }
}

/// Largest `samples` accepted by [`hand_workspace`] (larger requests are clamped).
pub const MAX_HAND_WORKSPACE_SAMPLES: usize = 1_000_000;

/// Hand workspace: positions of F for joint configurations drawn uniformly from the limits
/// (each column uniform in its box, rejected unless both translation circles hold), with
/// SplitMix64 seeded by `seed` — the same seed gives the same points. Returns `samples` points
/// (clamped to [`MAX_HAND_WORKSPACE_SAMPLES`]); fewer only for an invalid geometry (none) or
/// limits whose circles almost never hold. Allocates (not for the tick).
pub fn hand_workspace(g: &ArmGeometry, samples: usize, seed: u64) -> Vec<[f64; 3]> {
    let samples = samples.min(MAX_HAND_WORKSPACE_SAMPLES);
    if check_geometry(g).is_err() {
        return Vec::new();
    }
    let mut rng = SplitMix64::new(seed);
    let mut points = Vec::with_capacity(samples);
    let max_attempts = samples.saturating_mul(64).saturating_add(64);
    let mut q = [0.0; ARM_JOINTS];
    for _ in 0..max_attempts {
        if points.len() == samples {
            break;
        }
        for (v, (lo, hi)) in q.iter_mut().zip(g.joint_limits.iter()) {
            *v = lo + (hi - lo) * rng.uniform();
        }
        if !within_limits(g, &q, 0.0) {
            continue;
        }
        let f = chain(g, &q).f;
        points.push([f.x, f.y, f.z]);
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn home_hand_is_in_front_at_elbow_height() {
        let g = ArmGeometry::default();
        let p = forward(&g, &home(&g)).unwrap();
        // Upper arm hangs 0.31 m below the GH, forearm points forward 0.255 m, grip 0.07 m on.
        assert_abs_diff_eq!(
            p.position_m,
            Vector3::new(0.325, 0.0, -0.31),
            epsilon = 1e-12
        );
    }

    #[test]
    fn log_so3_near_pi() {
        let axis = Vector3::new(1.0, 2.0, -2.0).normalize();
        for angle in [PI, PI - 1e-9, PI - 1e-4, 1e-9, 0.5] {
            let r =
                nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), angle);
            let w = log_so3(r.matrix());
            let back = nalgebra::Rotation3::new(w);
            assert!((back.matrix() - r.matrix()).amax() < 1e-9, "angle {angle}");
        }
    }
}
