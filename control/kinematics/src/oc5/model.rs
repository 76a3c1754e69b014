//! [`Oc5Model`]: an [`Oc5Geometry`] validated once, with its geometry-only trigonometry worked
//! out once.
//!
//! The free functions of [`super`] take the plain parameter struct [`Oc5Geometry`] (what the
//! server deserialises) and, on every call, validate it and recompute the sines and cosines of
//! the fixed link, platform and ground angles, the platform axes `w0_i = Rz(eta_i) Rx(beta_i) u`
//! and the ground frames `B_i = Rz(kappa_i) Rx(epsilon_i)` — 21 of the 32 `sin_cos` that the
//! inverse kinematics of both halves plus both Jacobians used to make. [`Oc5Model::new`] does
//! that once; its methods then give **the same results, bit for bit,** as the free functions
//! of the same names (the free functions are implemented through it; tests/oc5_model.rs
//! compares both against a copy of the original implementation).
//!
//! A caller that needs both the inverse kinematics and the Jacobians solves once and passes the
//! solution on: [`Oc5Model::inverse`], then [`Oc5Model::jacobians_at`] (or
//! [`super::upper_jacobian_at`] / [`super::lower_jacobian_at`]). [`Oc5Model::upper_jacobian`]
//! and [`Oc5Model::lower_jacobian`] (like the free [`super::upper_jacobian`] and
//! [`super::lower_jacobian`]) solve the pose again.
//!
//! Nothing here allocates: every quantity is a fixed-size nalgebra type or array.

use nalgebra::{Matrix3, SMatrix};

use super::lower::{LowerModel, LowerPose, LowerSolution, lower_jacobian_at};
use super::upper::{UpperModel, UpperPose, UpperSolution, upper_jacobian_at};
use super::{
    KinematicsError, Oc5Geometry, Oc5Solution, check_solution_not_near_singular, is_singular,
};

/// The overconstrained 5-DoF manipulator for one validated geometry (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oc5Model {
    geometry: Oc5Geometry,
    upper: UpperModel,
    lower: LowerModel,
}

impl Oc5Model {
    /// Validates `g` ([`Oc5Geometry::validate`]) and precomputes both halves.
    pub fn new(g: &Oc5Geometry) -> Result<Self, KinematicsError> {
        g.validate()?;
        Ok(Self {
            geometry: *g,
            upper: UpperModel::from_validated(g),
            lower: LowerModel::from_validated(g),
        })
    }

    /// The geometry this model was built from.
    pub fn geometry(&self) -> &Oc5Geometry {
        &self.geometry
    }

    /// The upper (elbow) half.
    pub fn upper(&self) -> &UpperModel {
        &self.upper
    }

    /// The bottom (shoulder) half.
    pub fn lower(&self) -> &LowerModel {
        &self.lower
    }

    /// [`super::upper_inverse`].
    #[inline]
    pub fn upper_inverse(&self, pose: &UpperPose) -> Result<UpperSolution, KinematicsError> {
        self.upper.inverse(pose)
    }

    /// [`super::upper_inverse_rotation`].
    #[inline]
    pub fn upper_inverse_rotation(
        &self,
        r_o: &Matrix3<f64>,
    ) -> Result<UpperSolution, KinematicsError> {
        self.upper.inverse_rotation(r_o)
    }

    /// [`super::lower_inverse`].
    #[inline]
    pub fn lower_inverse(
        &self,
        pose: &LowerPose,
        theta1_rad: &[f64; 3],
    ) -> Result<LowerSolution, KinematicsError> {
        self.lower.inverse(pose, theta1_rad)
    }

    /// [`super::inverse`]: the upper half, then the bottom half with its `theta1_i`.
    #[inline]
    pub fn inverse(
        &self,
        pose_u: &UpperPose,
        pose_l: &LowerPose,
    ) -> Result<Oc5Solution, KinematicsError> {
        let upper = self.upper.inverse(pose_u)?;
        let lower = self.lower.inverse(pose_l, &upper.theta1_rad)?;
        Ok(Oc5Solution { upper, lower })
    }

    /// [`super::upper_jacobian`] (solves the pose; see [`Oc5Model::upper_jacobian_at`]).
    pub fn upper_jacobian(&self, pose: &UpperPose) -> Result<Matrix3<f64>, KinematicsError> {
        self.upper.jacobian(pose)
    }

    /// [`super::lower_jacobian`] (solves the pose; see [`Oc5Model::lower_jacobian_at`]).
    pub fn lower_jacobian(
        &self,
        pose: &LowerPose,
        theta1_rad: &[f64; 3],
    ) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
        self.lower.jacobian(pose, theta1_rad)
    }

    /// [`super::upper_jacobian_at`]: `J_u` for a solution already computed.
    #[inline]
    pub fn upper_jacobian_at(&self, sol: &UpperSolution) -> Result<Matrix3<f64>, KinematicsError> {
        upper_jacobian_at(sol)
    }

    /// [`super::lower_jacobian_at`]: `J_b` for a solution already computed (`pose` is the one
    /// it was solved for).
    #[inline]
    pub fn lower_jacobian_at(
        &self,
        pose: &LowerPose,
        sol: &LowerSolution,
    ) -> Result<SMatrix<f64, 5, 5>, KinematicsError> {
        lower_jacobian_at(pose, sol)
    }

    /// Both Jacobians `(J_u, J_b)` of a solution from [`Oc5Model::inverse`] (`pose_l` is the
    /// bottom pose it was solved for), without solving again.
    #[inline]
    pub fn jacobians_at(
        &self,
        pose_l: &LowerPose,
        s: &Oc5Solution,
    ) -> Result<(Matrix3<f64>, SMatrix<f64, 5, 5>), KinematicsError> {
        Ok((
            upper_jacobian_at(&s.upper)?,
            lower_jacobian_at(pose_l, &s.lower)?,
        ))
    }

    /// [`super::is_singular`] with this model's thresholds.
    pub fn is_singular(&self, upper_det: f64, lower_det: f64) -> bool {
        is_singular(&self.geometry, upper_det, lower_det)
    }

    /// [`super::check_not_near_singular`].
    pub fn check_not_near_singular(
        &self,
        pose_u: &UpperPose,
        pose_l: &LowerPose,
    ) -> Result<(), KinematicsError> {
        let s = self.inverse(pose_u, pose_l)?;
        self.check_solution_not_near_singular(&s)
    }

    /// [`super::check_solution_not_near_singular`].
    pub fn check_solution_not_near_singular(&self, s: &Oc5Solution) -> Result<(), KinematicsError> {
        check_solution_not_near_singular(&self.geometry, s)
    }
}
