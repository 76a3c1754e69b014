//! Kinematics of the exoskeleton mechanisms (SI units, see `shared/docs/kinematics.md`).
//!
//! AssistOn-Arm: [`rrp3`] (3RRP shoulder, §1), [`schmidt`] (elbow coupling, §2),
//! [`wrist`] (forearm–wrist module, §3), [`arm`] (the whole chain, §4).
//! The overconstrained 5-DoF manipulator: [`oc5`] (§5). [`rng`]: the deterministic generator
//! the inverse solver's restarts and workspace sampling use (and the simulator shares).
//!
//! The bottom layer of the control core, a crate of its own so that Cargo keeps it there: it
//! depends on nothing of exoarm, and `exoarm-control` re-exports it as
//! `exoarm_control::kinematics`.

// Numeric code indexes several fixed-size arrays with one loop variable (arm i of q, s, tips);
// iterator chains would obscure the equations.
#![allow(clippy::needless_range_loop)]
#![forbid(unsafe_code)]

pub mod arm;
pub mod oc5;
pub mod rng;
pub mod rrp3;
pub mod schmidt;
pub mod wrist;

/// An angle wrapped to (−π, π] (any mechanism's, not only the 3RRP's).
pub use rrp3::wrap_pi;

/// Why a kinematic request could not be answered. Never NaN: every failure is one of these.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum KinematicsError {
    /// An input was NaN or infinite.
    #[error("input `{field}` is not a finite number")]
    NonFinite {
        /// Name of the offending input, e.g. `"x_m"` or `"q_rad[1]"`.
        field: &'static str,
    },
    /// The pose lies outside the mechanism's usable workspace.
    #[error(
        "pose is outside the workspace: {quantity} = {value:.6} {unit} but the allowed range is {min:.6} .. {max:.6} {unit}"
    )]
    OutsideWorkspace {
        /// What is out of range, e.g. `"distance of the GH centre from the base centre"`.
        quantity: &'static str,
        /// The value that was requested.
        value: f64,
        /// Lower bound of the allowed range.
        min: f64,
        /// Upper bound of the allowed range.
        max: f64,
        /// Unit of `value`, `min` and `max` (`"m"` or `"rad"`).
        unit: &'static str,
    },
    /// Arm `arm` (0-based) cannot reach the pose, or its slider would have to run
    /// through the end-effector centre (s_i <= 0).
    #[error(
        "arm {arm} cannot reach this configuration (prong line out of reach or slider length not positive)"
    )]
    Unreachable {
        /// 0-based arm index.
        arm: usize,
    },
    /// A geometry parameter is not usable (e.g. an arm length that is not positive).
    #[error("geometry parameter `{field}` must be positive")]
    InvalidGeometry {
        /// Name of the offending geometry field.
        field: &'static str,
    },
    /// The configuration is (numerically) singular: the Jacobian cannot be formed or inverted.
    #[error("the configuration is singular (the Jacobian is not invertible there)")]
    Singular,
    /// The configuration is within the configured distance of a singularity.
    #[error(
        "the configuration is too close to a singularity: {measure} = {value:.3e}, below the threshold {threshold:.3e}"
    )]
    NearSingular {
        /// Which measure, e.g. `"|det J| of the upper manipulator"`.
        measure: &'static str,
        /// Its value here.
        value: f64,
        /// The refusal threshold.
        threshold: f64,
    },
    /// A closure equation has no real solution for this pose (e.g. a leg cannot reach).
    #[error("no solution: {what}")]
    NoSolution {
        /// What could not be solved, e.g. `"upper leg 2 cannot reach the platform axis"`.
        what: &'static str,
    },
    /// A numeric inverse stopped without meeting its tolerance.
    #[error(
        "the numeric inverse did not converge: residual {residual:.3e} after {iterations} iterations"
    )]
    DidNotConverge {
        /// Iterations run.
        iterations: usize,
        /// Final residual (position m + orientation rad, as documented by the solver).
        residual: f64,
    },
}
