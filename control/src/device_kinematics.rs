//! The kinematic maps of a device behind its [`DeviceDescription`]: between the DoF
//! vector the API, the exercises and the dashboard speak (index = `description.dofs`)
//! and the positions of the device's actuators. Callers never match on the model.
//!
//! - AssistOn-Arm: the 3RRP task coordinates (gh_x, gh_z, flexion) map to the arm angles
//!   q1..q3 in closed form (kinematics.md §1); the other actuated DoFs are joints.
//! - Overconstrained 5-DoF: the five movement angles map to the five actuated joints
//!   `(phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)` through both spherical manipulators'
//!   inverse kinematics (001 Ch. 2); poses near a singularity are refused. The forward
//!   map has no closed form: it is solved by Newton's method on the inverse map.

use nalgebra::{SMatrix, SVector};

use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::kinematics::KinematicsError;
use crate::kinematics::oc5::{self, Movements};
use crate::kinematics::rrp3::{self, TaskPose};

/// Actuator names of AssistOn-Arm, joint side (contract DoF names where they exist).
pub const ASSISTON_ACTUATORS: [&str; 6] = [
    "abduction_rad",
    "rrp_q1_rad",
    "rrp_q2_rad",
    "rrp_q3_rad",
    "ie_rotation_rad",
    "elbow_rad",
];
/// Actuated joints of the 5-DoF device (001 eq. 3.24).
pub const OC5_ACTUATORS: [&str; 5] = [
    "phi1_0_rad",
    "phi1_1_rad",
    "phi2_1_rad",
    "phi1_2_rad",
    "phi2_2_rad",
];
/// Most actuators of any device.
pub const MAX_ACTUATORS: usize = 6;

/// Newton iterations of the 5-DoF forward map, and its tolerance on the actuator angles, rad.
const OC5_FORWARD_ITERATIONS: usize = 50;
const OC5_FORWARD_TOLERANCE_RAD: f64 = 1e-12;
/// Step of the finite-difference Jacobian of the 5-DoF inverse map, rad.
const OC5_FD_STEP_RAD: f64 = 1e-7;

fn check_finite(values: &[f64]) -> Result<(), KinematicsError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(KinematicsError::NonFinite { field: "dofs" })
    }
}

fn oc5_actuators(g: &oc5::Oc5Geometry, m: &[f64; 5]) -> Result<[f64; 5], KinematicsError> {
    let (pu, pl) = oc5::movements_to_poses(&Movements::from_array(*m));
    let s = oc5::inverse(g, &pu, &pl)?;
    oc5::check_solution_not_near_singular(g, &s)?;
    Ok(s.lower.actuated_rad())
}

impl DeviceDescription {
    /// Names of the actuators, in the order [`Self::dofs_to_actuators`] writes them.
    pub fn actuator_names(&self) -> &'static [&'static str] {
        match self.model {
            DeviceModel::AssistOnArm => &ASSISTON_ACTUATORS,
            DeviceModel::Overconstrained5Dof => &OC5_ACTUATORS,
        }
    }

    /// Inverse map: actuator positions for a full DoF vector (`dofs.len()` = DoF count).
    /// Refuses poses outside the workspace, unreachable or near a singularity. No allocation.
    pub fn dofs_to_actuators(&self, dofs: &[f64]) -> Result<[f64; MAX_ACTUATORS], KinematicsError> {
        check_finite(dofs)?;
        if dofs.len() != self.dofs.len() {
            return Err(KinematicsError::InvalidGeometry {
                field: "dofs (length)",
            });
        }
        let mut out = [0.0; MAX_ACTUATORS];
        match (self.geometry.rrp3, self.geometry.oc5) {
            (Some(g), _) => {
                let pose = TaskPose {
                    x_m: dofs[assiston::GH_X],
                    z_m: dofs[assiston::GH_Z],
                    theta_rad: dofs[assiston::FLEXION],
                };
                let q = rrp3::inverse(&g, &pose)?.q_rad;
                out[..6].copy_from_slice(&[
                    dofs[assiston::ABDUCTION],
                    q[0],
                    q[1],
                    q[2],
                    dofs[assiston::IE_ROTATION],
                    dofs[assiston::ELBOW],
                ]);
            }
            (None, Some(g)) => {
                let m: [f64; 5] =
                    dofs[..5]
                        .try_into()
                        .map_err(|_| KinematicsError::InvalidGeometry {
                            field: "dofs (length)",
                        })?;
                out[..5].copy_from_slice(&oc5_actuators(&g, &m)?);
            }
            (None, None) => return Err(KinematicsError::InvalidGeometry { field: "geometry" }),
        }
        Ok(out)
    }

    /// Forward map: the DoF vector for actuator positions. `seed` is a DoF vector that supplies
    /// the measured-only DoFs and, where the map is numeric (5-DoF), the starting point: the
    /// 5-DoF mechanism has several assembly modes, and Newton's method finds the one nearest
    /// the seed (pass the previous pose when tracking).
    pub fn actuators_to_dofs(
        &self,
        actuators: &[f64],
        seed: &[f64],
    ) -> Result<[f64; crate::sample::MAX_DOFS], KinematicsError> {
        check_finite(actuators)?;
        check_finite(seed)?;
        let n = self.actuator_names().len();
        if actuators.len() != n || seed.len() != self.dofs.len() {
            return Err(KinematicsError::InvalidGeometry {
                field: "actuators (length)",
            });
        }
        let mut out = [f64::NAN; crate::sample::MAX_DOFS];
        out[..seed.len()].copy_from_slice(seed);
        match (self.geometry.rrp3, self.geometry.oc5) {
            (Some(g), _) => {
                let (pose, _) = rrp3::forward(&g, [actuators[1], actuators[2], actuators[3]])?;
                out[assiston::ABDUCTION] = actuators[0];
                out[assiston::GH_X] = pose.x_m;
                out[assiston::GH_Z] = pose.z_m;
                out[assiston::FLEXION] = pose.theta_rad;
                out[assiston::Q1..=assiston::Q3].copy_from_slice(&actuators[1..4]);
                out[assiston::IE_ROTATION] = actuators[4];
                out[assiston::ELBOW] = actuators[5];
            }
            (None, Some(g)) => {
                let target = SVector::<f64, 5>::from_column_slice(actuators);
                let mut m: [f64; 5] =
                    seed[..5]
                        .try_into()
                        .map_err(|_| KinematicsError::InvalidGeometry {
                            field: "seed (length)",
                        })?;
                let mut residual = f64::INFINITY;
                for iteration in 0..OC5_FORWARD_ITERATIONS {
                    let here = SVector::from(oc5_actuators(&g, &m)?);
                    let error = target - here;
                    let error = error.map(rrp3::wrap_pi);
                    residual = error.amax();
                    if residual < OC5_FORWARD_TOLERANCE_RAD {
                        out[..5].copy_from_slice(&m);
                        return Ok(out);
                    }
                    // d(actuators)/d(movements) by central differences of the inverse map.
                    let mut j = SMatrix::<f64, 5, 5>::zeros();
                    for c in 0..5 {
                        let (mut plus, mut minus) = (m, m);
                        plus[c] += OC5_FD_STEP_RAD;
                        minus[c] -= OC5_FD_STEP_RAD;
                        let d = (SVector::from(oc5_actuators(&g, &plus)?)
                            - SVector::from(oc5_actuators(&g, &minus)?))
                        .map(rrp3::wrap_pi)
                            / (2.0 * OC5_FD_STEP_RAD);
                        j.set_column(c, &d);
                    }
                    let step = j.lu().solve(&error).ok_or(KinematicsError::Singular)?;
                    for k in 0..5 {
                        m[k] += step[k];
                    }
                    if iteration + 1 == OC5_FORWARD_ITERATIONS {
                        break;
                    }
                }
                return Err(KinematicsError::DidNotConverge {
                    iterations: OC5_FORWARD_ITERATIONS,
                    residual,
                });
            }
            (None, None) => return Err(KinematicsError::InvalidGeometry { field: "geometry" }),
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn assiston_maps_round_trip_through_the_3rrp() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut dofs = d.home.to_vec();
        dofs[assiston::GH_X] = 0.02;
        dofs[assiston::GH_Z] = -0.03;
        dofs[assiston::FLEXION] = 0.4;
        dofs[assiston::ELBOW] = 1.0;
        let a = d.dofs_to_actuators(&dofs).unwrap();
        let back = d.actuators_to_dofs(&a[..6], d.home).unwrap();
        for i in [
            assiston::GH_X,
            assiston::GH_Z,
            assiston::FLEXION,
            assiston::ELBOW,
        ] {
            assert_relative_eq!(back[i], dofs[i], epsilon = 1e-9);
        }
        let mut outside = dofs.clone();
        outside[assiston::GH_X] = 0.2;
        assert!(matches!(
            d.dofs_to_actuators(&outside),
            Err(KinematicsError::OutsideWorkspace { .. })
        ));
    }

    #[test]
    fn oc5_forward_inverts_the_inverse_map() {
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        let dofs = [0.55, 0.05, -0.1, 1.6, -0.05];
        let a = d.dofs_to_actuators(&dofs).unwrap();
        // The map is locally, not globally, one-to-one: seed near the pose, as a loop
        // tracking the device does with the previous sample.
        let seed: Vec<f64> = dofs.iter().map(|v| v + 0.03).collect();
        let back = d.actuators_to_dofs(&a[..5], &seed).unwrap();
        for i in 0..5 {
            assert_relative_eq!(back[i], dofs[i], epsilon = 1e-9);
        }
        assert_eq!(d.actuator_names().len(), 5);
        assert!(d.dofs_to_actuators(&[f64::NAN; 5]).is_err());
    }
}
