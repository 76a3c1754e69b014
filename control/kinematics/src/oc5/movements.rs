//! The five exercise DoFs (001 §4, device-facts.md "Overconstrained 5-DoF manipulator") and
//! the manipulator poses.
//!
//! Upper manipulator (elbow centre): elbow flexion/extension, shoulder internal/external
//! rotation, forearm pronation/supination (001 §2.1, §4.1). Bottom manipulator (shoulder
//! centre): shoulder flexion/extension in the sagittal plane and horizontal
//! abduction/adduction (001 §2.2, §4.2).
//!
//! Convention (frames in the [`super`] docs: `+X` up, `+Z` forwards, `+Y` lateral for a right
//! arm):
//!
//! | movement | pose | zero | positive |
//! | --- | --- | --- | --- |
//! | `shoulder_flexion_rad` | `sigma = +shoulder_flexion` | upper arm horizontal (transverse plane) | arm raised towards the head (001 §4.2: "0°–90° from the transverse plane") |
//! | `shoulder_abduction_rad` | `varphi = −shoulder_abduction` | upper arm in the sagittal plane | horizontal abduction, towards `+Y` |
//! | `ie_rotation_rad` | `zeta = IE_ZERO_ZETA_RAD + ie_rotation` | `zeta = 0` (forearm flexes towards the upper arm's `−x` side) | right-handed about the shoulder→elbow axis (external rotation for a right arm) |
//! | `elbow_rad` | `psi = pi − elbow` | elbow straight (`O_r = R_o u` continues the upper arm) | flexion |
//! | `pronation_rad` | `xi = pronation` | platform neutral (`w_i = Rz(zeta) Ry(psi) w0_i`) | left-handed about the elbow→hand axis (pronation for a right arm) |
//!
//! Why these: `O_r = R_o u` is the forearm direction (001 §4.1: "the blue arrow represents the
//! vector from the elbow joint to forearm"); in the upper-arm frame `u = −t` points back to the
//! shoulder, so `psi` is the angle between the forearm and the upper arm *seen from the elbow*
//! and the elbow flexion is `pi − psi`. Z-Y-Z makes `zeta` a rigid turn of the whole forearm
//! about the upper arm (the humeral rotation) and `xi` a turn about the forearm. Zero rotation
//! is the thesis' own `zeta = 0` (eq. 4.2, `vp = (−sin zeta, cos zeta, 0)`): the forearm flexes
//! towards the upper arm's `−x` side (downwards with the arm raised forwards). The anatomical
//! neutral (forearm towards the head) would be `zeta = pi`; with it the bottom manipulator
//! meets a singularity at 37° shoulder flexion (see [`super::workspace`]). Because the upper
//! legs are coaxial, a change of `zeta` just adds to every `theta1_i`: the internal/external
//! rotation range is set by the *bottom* legs.
//!
//! Note: device.rs currently describes `shoulder_abduction_rad` with the clinical range
//! `−140°..30°` measured from the frontal plane; 001's sagittal-plane exercises
//! (§4.2, Figs. 19–21) need zero in the sagittal plane, which is what we use here.

use core::f64::consts::PI;

use super::{LowerPose, UpperPose};

/// `zeta` at zero internal/external rotation, rad (see the module docs).
pub const IE_ZERO_ZETA_RAD: f64 = 0.0;

/// Names of the five DoFs, in the device's order (device.rs `oc5::*`).
pub const MOVEMENT_NAMES: [&str; 5] = [
    "shoulder_flexion_rad",
    "shoulder_abduction_rad",
    "ie_rotation_rad",
    "elbow_rad",
    "pronation_rad",
];

/// The five exercise DoFs (convention in the module docs), rad.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Movements {
    /// Shoulder flexion/extension above the transverse plane, rad.
    pub shoulder_flexion_rad: f64,
    /// Horizontal abduction (+) / adduction (−) from the sagittal plane, rad.
    pub shoulder_abduction_rad: f64,
    /// Internal/external rotation about the upper arm, rad.
    pub ie_rotation_rad: f64,
    /// Elbow flexion, rad (0 = straight).
    pub elbow_rad: f64,
    /// Forearm pronation (+) / supination (−), rad.
    pub pronation_rad: f64,
}

/// The neutral pose used by the workspace sweep: the device home (device.rs `OC5_HOME`):
/// 30° shoulder flexion, elbow at 90°, everything else zero.
pub const NEUTRAL_MOVEMENTS: Movements = Movements {
    shoulder_flexion_rad: 30.0 * PI / 180.0,
    shoulder_abduction_rad: 0.0,
    ie_rotation_rad: 0.0,
    elbow_rad: PI / 2.0,
    pronation_rad: 0.0,
};

impl Movements {
    /// In the device's DoF order ([`MOVEMENT_NAMES`]).
    pub fn to_array(&self) -> [f64; 5] {
        [
            self.shoulder_flexion_rad,
            self.shoulder_abduction_rad,
            self.ie_rotation_rad,
            self.elbow_rad,
            self.pronation_rad,
        ]
    }

    /// Inverse of [`Movements::to_array`].
    pub fn from_array(q: [f64; 5]) -> Self {
        Self {
            shoulder_flexion_rad: q[0],
            shoulder_abduction_rad: q[1],
            ie_rotation_rad: q[2],
            elbow_rad: q[3],
            pronation_rad: q[4],
        }
    }
}

/// Movements → `(UpperPose, LowerPose)` (affine, convention in the module docs).
pub fn movements_to_poses(m: &Movements) -> (UpperPose, LowerPose) {
    (
        UpperPose {
            zeta_rad: IE_ZERO_ZETA_RAD + m.ie_rotation_rad,
            psi_rad: PI - m.elbow_rad,
            xi_rad: m.pronation_rad,
        },
        LowerPose {
            varphi_rad: -m.shoulder_abduction_rad,
            sigma_rad: m.shoulder_flexion_rad,
        },
    )
}

/// Inverse of [`movements_to_poses`] (exact: the poses carry the Euler angles themselves).
pub fn poses_to_movements(u: &UpperPose, l: &LowerPose) -> Movements {
    Movements {
        shoulder_flexion_rad: l.sigma_rad,
        shoulder_abduction_rad: -l.varphi_rad,
        ie_rotation_rad: u.zeta_rad - IE_ZERO_ZETA_RAD,
        elbow_rad: PI - u.psi_rad,
        pronation_rad: u.xi_rad,
    }
}
