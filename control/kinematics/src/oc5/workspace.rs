//! Workspace sweep per movement (001 Ch. 4).
//!
//! For each of the five movements, starting at [`NEUTRAL_MOVEMENTS`] with the other four held
//! there, the angle is stepped outwards in both directions (at most ±180°) until the pose is
//! no longer usable: the inverse kinematics of both manipulators must succeed and neither
//! singularity measure may be below its threshold ([`super::check_solution_not_near_singular`]).
//! `min_rad..max_rad` is the contiguous usable range around neutral (to the last usable step);
//! `reachable_fraction` is the usable fraction of all steps in `neutral ± 180°`
//! (so islands outside the contiguous range show up). A sign change of either determinant
//! between two steps also ends the range (a singularity lies between them).

//!
//! ## Figures with the default geometry vs 001 (step 1°)
//!
//! | movement | sweep | 001 claim |
//! | --- | --- | --- |
//! | elbow flexion | 76° .. 153° | "up to 150°" ✓ (max 153°, bounded by a direct singularity of the upper platform, `det J_x,u = 0` near 153.3°) |
//! | internal/external rotation | full ±180° | "90°" ✓ (exceeded: the upper legs are coaxial with the upper arm, so rotation about it only shifts every `theta1_i`, and the bottom legs stay regular all round) |
//! | shoulder flexion (sagittal) | −36° .. 151° | "0° to 90° above the transverse plane" ✓ |
//! | horizontal abduction | −100° .. 76° | (no figure; 001 §4.3: 45°–90° from the sagittal plane) |
//! | pronation/supination | −154° .. 29° | (no figure) |
//!
//! The lower end of elbow flexion (76°: the elbow cannot be extended past ~104° from
//! full flexion) is a singularity of the upper platform too; 001 claims only the maximum.
//!
//! ## How the conventions were settled (not tuned numbers)
//!
//! * **Upper branches** `(+, +, −)`: of the 8 sign patterns of `sin theta2_i`, all-equal
//!   patterns put a direct singularity exactly at the neutral elbow (90°). Legs 0 and 2 have
//!   mirror-image platform axes (`beta = ±15°`, `eta = 0`), so mirror-consistent branches are
//!   opposite for them; leg 1 (`eta = 90°`, in the mirror plane) has no symmetric choice, and
//!   `(+, −, −)` gives the mirror-image ranges (pronation −29° .. 154°).
//! * **Bottom branches** all positive: the branch changes the abduction range by ≤ 30° and
//!   leaves the flexion and rotation ranges as above.
//! * **Zero of internal/external rotation** `zeta = 0` (the thesis' own zero, eq. 4.2
//!   `vp = (−sin zeta, cos zeta, 0)`). With the anatomical alternative `zeta = pi` the bottom
//!   manipulator meets a singularity at 36–37° shoulder flexion, so the 0–90° claim fails.
//! * **Thresholds** ≈ 1 % of each measure at the neutral pose (upper 4e-4, bottom 6e-6).
//!   With 5 % the shoulder-flexion range shrinks to −36° .. 43° (the bottom measure dips, without
//!   changing sign, near 45°); with 0 (sign changes only) the figures are those above ±1°.
//! * The bottom measure uses coordinate-free outputs: in the thesis coordinates of eq. 2.12 the
//!   determinant vanishes at `sigma = 90°`, which would cap shoulder flexion at exactly 90° for
//!   a reason that is not mechanical.

use core::f64::consts::PI;

use super::{
    MOVEMENT_NAMES, Movements, NEUTRAL_MOVEMENTS, Oc5Geometry, Oc5Model,
    check_solution_not_near_singular, inverse, movements_to_poses,
};

/// Usable range of one movement (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MovementRange {
    /// Movement name ([`MOVEMENT_NAMES`]).
    pub name: &'static str,
    /// Lower end of the contiguous usable range around neutral, rad.
    pub min_rad: f64,
    /// Upper end, rad.
    pub max_rad: f64,
    /// Usable fraction of the steps in `neutral ± 180°`.
    pub reachable_fraction: f64,
    /// Whether the neutral pose itself is usable (if not, `min_rad = max_rad = neutral`).
    pub neutral_usable: bool,
}

/// Result of [`workspace_sweep`].
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Oc5Workspace {
    /// One range per movement, in [`MOVEMENT_NAMES`] order.
    pub movements: Vec<MovementRange>,
}

/// The signs of both singularity measures if the movement pose can be solved and is not near
/// a singularity, `None` otherwise.
pub fn usable(g: &Oc5Geometry, m: &Movements) -> Option<(bool, bool)> {
    let (pu, pl) = movements_to_poses(m);
    let s = inverse(g, &pu, &pl).ok()?;
    check_solution_not_near_singular(g, &s).ok()?;
    Some((s.upper.jacobian_det > 0.0, s.lower.jacobian_det > 0.0))
}

/// [`usable`] with the geometry prepared once (`None`: the geometry is invalid, so no pose is
/// usable).
fn usable_with(model: Option<&Oc5Model>, m: &Movements) -> Option<(bool, bool)> {
    let model = model?;
    let (pu, pl) = movements_to_poses(m);
    let s = model.inverse(&pu, &pl).ok()?;
    model.check_solution_not_near_singular(&s).ok()?;
    Some((s.upper.jacobian_det > 0.0, s.lower.jacobian_det > 0.0))
}

/// Sweeps each movement around the neutral pose with `step_rad` (clamped to
/// `[1e-4, 0.5]` rad; a non-finite step is taken as 1°).
pub fn workspace_sweep(g: &Oc5Geometry, step_rad: f64) -> Oc5Workspace {
    let step = if step_rad.is_finite() {
        step_rad.clamp(1e-4, 0.5)
    } else {
        1f64.to_radians()
    };
    let n = (PI / step).floor() as i64;
    let neutral = NEUTRAL_MOVEMENTS.to_array();
    let model = Oc5Model::new(g).ok();
    let mut movements = Vec::with_capacity(5);
    for (j, name) in MOVEMENT_NAMES.iter().enumerate() {
        let at = |k: i64| {
            let mut q = neutral;
            q[j] += k as f64 * step;
            usable_with(model.as_ref(), &Movements::from_array(q))
        };
        let flags: Vec<Option<(bool, bool)>> = (-n..=n).map(at).collect();
        let centre = n as usize;
        // A sign change of a measure between two usable steps means the determinant crossed
        // zero in between: a singularity the grid stepped over.
        let joined = |a: usize, b: usize| match (flags[a], flags[b]) {
            (Some(x), Some(y)) => x == y,
            _ => false,
        };
        let (mut lo, mut hi) = (centre, centre);
        let neutral_usable = flags[centre].is_some();
        if neutral_usable {
            while lo > 0 && joined(lo - 1, lo) {
                lo -= 1;
            }
            while hi + 1 < flags.len() && joined(hi, hi + 1) {
                hi += 1;
            }
        }
        let count = flags.iter().filter(|f| f.is_some()).count();
        movements.push(MovementRange {
            name,
            min_rad: neutral[j] + (lo as i64 - n) as f64 * step,
            max_rad: neutral[j] + (hi as i64 - n) as f64 * step,
            reachable_fraction: count as f64 / flags.len() as f64,
            neutral_usable,
        });
    }
    Oc5Workspace { movements }
}
