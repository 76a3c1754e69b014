//! The per-model actuation step: from what a controller asks of the device — a task wrench on
//! the 3RRP's `(x, z, θ)` and torques on the DoFs held in joint space — to motor torques within
//! the continuous limits, and the forward kinematics of the DoFs a model derives from its
//! encoders. The runtime and the digital-twin rig (`characterization::rig`) both actuate
//! through it, so what the twin proves is what the patient gets.
//!
//! API boundary: the runtime sees a [`Actuation`] and, where a mechanism works in task space,
//! its [`TaskFrame`]; only this module (with `device.rs`, `sim/` and the exercises' DoF tables)
//! names a device model.

pub mod compensation;
mod figures;

use nalgebra::{Matrix3, Vector3};

pub use compensation::{Along, Compensation, CompensationInput};
use figures::DeviceModelFigures;

use crate::control_law;
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::hardware::MAX_CHANNELS;
use crate::kinematics::KinematicsError;
use crate::kinematics::oc5::{Oc5Model, actuated_rate_jacobian_with};
use crate::kinematics::rrp3::{self, Rrp3Geometry, Rrp3Joints, TaskPose};
use crate::sample::MAX_DOFS;

static ASSISTON_CONTROLLED: [usize; 6] = [
    assiston::ABDUCTION,
    assiston::GH_X,
    assiston::GH_Z,
    assiston::FLEXION,
    assiston::IE_ROTATION,
    assiston::ELBOW,
];
static ASSISTON_JOINT_HELD: [usize; 3] =
    [assiston::ABDUCTION, assiston::IE_ROTATION, assiston::ELBOW];
static OC5_CONTROLLED: [usize; 5] = [0, 1, 2, 3, 4];

/// A mechanism driven in task space (the 3RRP): which DoFs carry its pose, which motors
/// drive it, which force channels sense the limb's wrench on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TaskFrame {
    /// DoF indices of `(x m, z m, θ rad)`.
    pub dofs: [usize; 3],
    /// DoF (and hardware channel) indices of the three arm joints.
    pub arms: [usize; 3],
    /// Force channels of the interaction sensor along `(x N, z N, θ N·m)`.
    pub sensor: [usize; 3],
}

impl TaskFrame {
    /// `(x, z, θ)` of a per-DoF array.
    pub fn of(&self, a: &[f64; MAX_DOFS]) -> Vector3<f64> {
        Vector3::new(a[self.dofs[0]], a[self.dofs[1]], a[self.dofs[2]])
    }
}

const ASSISTON_TASK: TaskFrame = TaskFrame {
    dofs: [assiston::GH_X, assiston::GH_Z, assiston::FLEXION],
    arms: [assiston::Q1, assiston::Q2, assiston::Q3],
    sensor: [assiston::EE_FX, assiston::EE_FZ, assiston::EE_TY],
};

/// What the controller asks of the actuators in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Demand {
    /// Task wrench `(F_x N, F_z N, T_θ N·m)` on a [`TaskFrame`] mechanism (ignored without one).
    pub wrench: Vector3<f64>,
    /// Generalized torque per joint-held DoF, N·m (movement-space torque `Q` on the 5-DoF
    /// device; index = DoF).
    pub joint_nm: [f64; MAX_DOFS],
}

// One per device, made once: the 5-DoF model's size costs nothing in the tick (and boxing
// it would make the runtime allocate and lose `Copy`).
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum Mechanism {
    /// AssistOn-Arm: the 3RRP in task space (its slider extensions and prong angles cached
    /// from the last forward kinematics), every other motor on one joint.
    Rrp3 {
        geometry: Rrp3Geometry,
        s_m: [f64; 3],
        /// `θ` (its bits) of the last forward kinematics and the prong angles' `(sin, cos)`
        /// there: the Jacobian at the same pose reuses them (bit-identical, three `sin_cos`
        /// fewer per tick).
        prongs: Option<(u64, rrp3::ProngSinCos)>,
    },
    /// The 5-DoF device: five motors coupled through its motor map `J_a`.
    Oc5(Oc5Model),
    /// One motor per joint-held DoF.
    Joints,
}

/// One device's actuation (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct Actuation {
    mechanism: Mechanism,
    controlled: &'static [usize],
    joint_held: &'static [usize],
    /// Continuous torque limit per hardware channel, N·m (0 = no motor).
    torque_limit_nm: [f64; MAX_CHANNELS],
    /// The nominal friction, inertia and gravity the compensation models.
    figures: DeviceModelFigures,
}

impl Actuation {
    /// The actuation of the device `d` describes.
    pub fn for_device(d: &DeviceDescription) -> Self {
        let mut torque_limit_nm = [0.0; MAX_CHANNELS];
        for a in d.limits.actuators {
            torque_limit_nm[a.dof_index] = a.continuous_torque_nm;
        }
        let (mechanism, controlled, joint_held): (_, &'static [usize], &'static [usize]) =
            match d.model {
                DeviceModel::AssistOnArm => (
                    Mechanism::Rrp3 {
                        geometry: d.geometry.rrp3.unwrap_or_default(),
                        s_m: [0.0; 3],
                        prongs: None,
                    },
                    &ASSISTON_CONTROLLED,
                    &ASSISTON_JOINT_HELD,
                ),
                DeviceModel::Overconstrained5Dof => (
                    d.geometry
                        .oc5
                        .and_then(|g| Oc5Model::new(&g).ok())
                        .map_or(Mechanism::Joints, Mechanism::Oc5),
                    &OC5_CONTROLLED,
                    &OC5_CONTROLLED,
                ),
            };
        Self {
            mechanism,
            controlled,
            joint_held,
            torque_limit_nm,
            figures: DeviceModelFigures::for_model(d.model),
        }
    }

    /// The DoFs the device drives (it holds or moves them), in DoF order.
    pub fn controlled(&self) -> &'static [usize] {
        self.controlled
    }

    /// The effort with the drives off: 0 on every DoF the device drives, NaN on the others
    /// ([`Sample::effort`](crate::sample::Sample::effort); [`Actuation::actuate`] writes
    /// the driven ones only).
    pub fn no_effort(&self) -> [f64; MAX_DOFS] {
        let mut effort = [f64::NAN; MAX_DOFS];
        for &i in self.controlled {
            effort[i] = 0.0;
        }
        effort
    }

    /// The controlled DoFs driven in joint space (the rest belong to the [`TaskFrame`]).
    pub fn joint_held(&self) -> &'static [usize] {
        self.joint_held
    }

    /// The mechanism driven in task space, if the device has one.
    pub fn task(&self) -> Option<TaskFrame> {
        match self.mechanism {
            Mechanism::Rrp3 { .. } => Some(ASSISTON_TASK),
            Mechanism::Oc5(_) | Mechanism::Joints => None,
        }
    }

    /// Continuous torque limit of hardware channel `channel`, N·m (0 without a motor).
    pub fn torque_limit_nm(&self, channel: usize) -> f64 {
        self.torque_limit_nm[channel]
    }

    /// Fills the DoFs the model derives from its encoders (the 3RRP pose by forward
    /// kinematics from the arm angles) and caches what the next [`Self::actuate`] reuses.
    pub fn sense(&mut self, position: &mut [f64; MAX_DOFS]) -> Result<(), KinematicsError> {
        let Mechanism::Rrp3 {
            geometry,
            s_m,
            prongs,
        } = &mut self.mechanism
        else {
            return Ok(());
        };
        let f = ASSISTON_TASK;
        let q = [
            position[f.arms[0]],
            position[f.arms[1]],
            position[f.arms[2]],
        ];
        match rrp3::forward_with_prongs(geometry, q) {
            Ok((pose, s, p)) => {
                position[f.dofs[0]] = pose.x_m;
                position[f.dofs[1]] = pose.z_m;
                position[f.dofs[2]] = pose.theta_rad;
                *s_m = s;
                *prongs = Some((pose.theta_rad.to_bits(), p));
                Ok(())
            }
            Err(e) => {
                *prongs = None;
                Err(e)
            }
        }
    }

    /// The task Jacobian `d(x, z, θ)/dq` at `position` (as [`Self::sense`] left it).
    pub fn task_jacobian(
        &self,
        position: &[f64; MAX_DOFS],
    ) -> Result<Matrix3<f64>, KinematicsError> {
        let Mechanism::Rrp3 {
            geometry,
            s_m,
            prongs,
        } = &self.mechanism
        else {
            return Err(KinematicsError::Singular);
        };
        let f = ASSISTON_TASK;
        let joints = Rrp3Joints {
            q_rad: [
                position[f.arms[0]],
                position[f.arms[1]],
                position[f.arms[2]],
            ],
            s_m: *s_m,
        };
        let pose = TaskPose::from_vector(&f.of(position));
        // The prong sines and cosines of the last forward kinematics, if the pose is still
        // the one it solved (it always is; the check keeps this exact regardless).
        match prongs {
            Some((theta_bits, p)) if *theta_bits == pose.theta_rad.to_bits() => {
                rrp3::jacobian_at_prongs(geometry, &pose, &joints, p)
            }
            _ => rrp3::jacobian_at(geometry, &pose, &joints),
        }
    }

    /// Motor torques for `demand` at `position` within the continuous limits, into `motor`
    /// (index = hardware channel); the generalized force commanded per DoF into `effort`
    /// (the task wrench on the task DoFs, the limited torque on the joints). True if a limit
    /// cut the demand. A non-finite demand is not passed on: those motors get 0 and it counts
    /// as limited.
    pub fn actuate(
        &self,
        position: &[f64; MAX_DOFS],
        demand: &Demand,
        motor: &mut [f64; MAX_CHANNELS],
        effort: &mut [f64; MAX_DOFS],
    ) -> Result<bool, KinematicsError> {
        let mut saturated = false;
        if let Some(f) = self.task() {
            let jacobian = self.task_jacobian(position)?;
            let mut tau = control_law::joint_torques_for_wrench(&jacobian, &demand.wrench);
            for k in 0..3 {
                effort[f.dofs[k]] = demand.wrench[k];
            }
            if tau.iter().all(|t| t.is_finite()) {
                let limits = f.arms.map(|a| self.torque_limit_nm[a]);
                saturated |= control_law::saturate_uniform(&mut tau, &limits);
            } else {
                tau = [0.0; 3];
                saturated = true;
            }
            for k in 0..3 {
                motor[f.arms[k]] = tau[k];
            }
        }
        let mut joint = demand.joint_nm;
        for &i in self.joint_held {
            if !joint[i].is_finite() {
                joint[i] = 0.0;
                saturated = true;
            }
        }
        if let Mechanism::Oc5(model) = &self.mechanism {
            // The five motors realise the movement-space torque `Q` as `tau = J_a^{-T} Q`:
            // the continuous limits hold per motor, and scaling `Q` as a whole keeps its
            // direction (clipping one motor would turn it — on the 5-DoF device into the
            // internal/external rotation runaway of issue 14).
            saturated |= motor_limited_oc5(model, position, &mut joint, &self.torque_limit_nm)?;
            for &i in self.joint_held {
                motor[i] = joint[i];
                effort[i] = joint[i];
            }
        } else {
            for &i in self.joint_held {
                let limit = self.torque_limit_nm[i];
                saturated |= joint[i].abs() > limit;
                motor[i] = joint[i].clamp(-limit, limit);
                effort[i] = motor[i];
            }
        }
        Ok(saturated)
    }

    /// Completes a reference given on the task DoFs with the arm angles that reach it
    /// (inverse kinematics), where it is reachable; nothing on a joint-space device.
    pub fn reference_joints(&self, reference: &mut [f64; MAX_DOFS]) {
        let Mechanism::Rrp3 { geometry, .. } = &self.mechanism else {
            return;
        };
        let f = ASSISTON_TASK;
        let pose = TaskPose::from_vector(&f.of(reference));
        if let Ok(j) = rrp3::inverse_reachable(geometry, &pose) {
            for k in 0..3 {
                reference[f.arms[k]] = j.q_rad[k];
            }
        }
    }
}

/// Limits the movement-space torque `q_nm` of the 5-DoF device (index = DoF) so that no motor
/// torque `tau = J_a^{-T} Q` exceeds its continuous limit (`limits_nm`, the motors of the
/// actuated joints in DoF order); true if it had to.
///
/// Each DoF's torque is only ever scaled by a factor in `[0, 1]`, never turned: clipping the
/// motors one by one (what the drives do at their peak) mixes the DoFs, and near home, where a
/// newton-metre on the elbow needs up to 39 N·m at two motors, it turned a small elbow command
/// into a large internal/external rotation torque (the runaway of issue 14). The DoF that
/// contributes most to the most overloaded motor gives way first, so a joint the mechanism
/// moves cheaply (shoulder flexion) keeps its torque while a costly one (the elbow) saturates.
fn motor_limited_oc5(
    model: &Oc5Model,
    position: &[f64; MAX_DOFS],
    q_nm: &mut [f64; MAX_DOFS],
    limits_nm: &[f64; MAX_CHANNELS],
) -> Result<bool, KinematicsError> {
    let mut q = [0.0; 5];
    q.copy_from_slice(&position[..5]);
    let ja = actuated_rate_jacobian_with(model, &q)?;
    // tau = A Q with A = J_a^{-T}.
    let a = ja
        .transpose()
        .try_inverse()
        .ok_or(KinematicsError::Singular)?;
    let mut torque = [0.0; 5];
    torque.copy_from_slice(&q_nm[..5]);
    let motor = |torque: &[f64; 5], k: usize| (0..5).map(|j| a[(k, j)] * torque[j]).sum::<f64>();
    let mut clipped = false;
    // Each pass fixes the worst motor or zeroes one DoF's share of it: 5 × 5 passes suffice.
    for _ in 0..25 {
        let Some((k, over)) = (0..5)
            .map(|k| (k, motor(&torque, k).abs() - limits_nm[k]))
            .filter(|(_, over)| *over > 1e-9)
            .max_by(|x, y| x.1.total_cmp(&y.1))
        else {
            break;
        };
        clipped = true;
        let sign = motor(&torque, k).signum();
        // The DoF pushing motor k hardest towards its limit.
        let Some((j, share)) = (0..5)
            .map(|j| (j, a[(k, j)] * torque[j] * sign))
            .filter(|(_, share)| *share > 0.0)
            .max_by(|x, y| x.1.total_cmp(&y.1))
        else {
            break;
        };
        torque[j] *= (share - over).max(0.0) / share;
    }
    // Whatever the passes left over (they cannot, short of NaN): one factor for all.
    let worst = (0..5)
        .map(|k| motor(&torque, k).abs() / limits_nm[k])
        .fold(0.0, f64::max);
    if worst > 1.0 {
        for t in torque.iter_mut() {
            *t /= worst;
        }
    }
    q_nm[..5].copy_from_slice(&torque);
    Ok(clipped)
}
