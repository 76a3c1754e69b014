//! The nominal figures the device compensation models (`device::nominal`, the spring
//! compensator): per joint-held DoF its inertia and calibrated friction, the 3RRP's platform
//! and arm inertia, the springs and the device's weight.

use crate::device::{DeviceModel, assiston, nominal};
use crate::device_gravity::GravityParams;
use crate::kinematics::rrp3::Rrp3Geometry;
use crate::sample::MAX_DOFS;

/// Calibrated friction and inertia of one joint-held DoF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct JointModel {
    pub(super) inertia_kgm2: f64,
    pub(super) coulomb_nm: f64,
    pub(super) viscous_nm_s_per_rad: f64,
}

const NO_JOINT: JointModel = JointModel {
    inertia_kgm2: 0.0,
    coulomb_nm: 0.0,
    viscous_nm_s_per_rad: 0.0,
};

/// The nominal model the compensation uses (from `device::nominal`).
#[derive(Debug, Clone, Copy)]
pub(super) struct DeviceModelFigures {
    /// Whether the device is compensated at all (see [`DeviceModelFigures::for_model`]).
    pub(super) enabled: bool,
    pub(super) joints: [JointModel; MAX_DOFS],
    /// The springs and the device's weight (AssistOn-Arm).
    pub(super) gravity: Option<GravityParams>,
    /// 3RRP: platform inertia (x kg, z kg, θ kg·m²) with the distal modules, and each arm
    /// joint's inertia, kg·m².
    pub(super) rrp3_platform: [f64; 3],
    pub(super) rrp3_joint_inertia_kgm2: f64,
}

impl DeviceModelFigures {
    pub(super) fn for_model(model: DeviceModel) -> Self {
        let mut joints = [NO_JOINT; MAX_DOFS];
        match model {
            DeviceModel::AssistOnArm => {
                let rotor = nominal::ROTOR_INERTIA_KGM2;
                let arm =
                    nominal::RRP3_GEAR_RATIO.powi(2) * rotor + nominal::RRP3_LINK_INERTIA_KGM2;
                let l = Rrp3Geometry::default().arm_lengths_m[0];
                // At home the arms add 1.5 I/l² on x and z and 3 I on θ (kinematics.md §1);
                // the platform and the distal modules supply the rest of the assembled inertia.
                let platform = [
                    nominal::ASSEMBLED_TASK_INERTIA[0] - 1.5 * arm / (l * l),
                    nominal::ASSEMBLED_TASK_INERTIA[1] - 1.5 * arm / (l * l),
                    nominal::ASSEMBLED_TASK_INERTIA[2] - 3.0 * arm,
                ];
                joints[assiston::ABDUCTION] = JointModel {
                    inertia_kgm2: nominal::ABDUCTION_INERTIA_KGM2,
                    coulomb_nm: nominal::ABDUCTION_KINETIC_NM,
                    viscous_nm_s_per_rad: nominal::ABDUCTION_VISCOUS_NM_S_PER_RAD,
                };
                joints[assiston::IE_ROTATION] = JointModel {
                    inertia_kgm2: nominal::IE_LINK_INERTIA_KGM2 + 2.0 * 25.0 * 25.0 * 6.5e-6,
                    coulomb_nm: nominal::IE_KINETIC_NM,
                    viscous_nm_s_per_rad: nominal::IE_VISCOUS_NM_S_PER_RAD,
                };
                joints[assiston::ELBOW] = JointModel {
                    inertia_kgm2: 50.0 * 50.0 * rotor + nominal::ELBOW_LINK_INERTIA_KGM2,
                    coulomb_nm: nominal::ELBOW_MOTOR_KINETIC_NM + nominal::ELBOW_JOINT_KINETIC_NM,
                    viscous_nm_s_per_rad: 2.0 * nominal::ELBOW_VISCOUS_NM_S_PER_RAD,
                };
                Self {
                    enabled: true,
                    joints,
                    gravity: Some(GravityParams::default()),
                    rrp3_platform: platform,
                    rrp3_joint_inertia_kgm2: arm,
                }
            }
            DeviceModel::Overconstrained5Dof => {
                // Friction acts on the motors (through J_a); the links' weight is compensated
                // by the device's own counterweights (001). Not enabled yet: the 5-DoF
                // device's simulated patient cannot start relaxed at its home pose, so its
                // tracking is the patient's, not the device's (measured: no gain), and with
                // the compensation a drive cut after a clock fault twitches pronation at
                // 23 °/s instead of 18 °/s (0.2° either way). Issue 16's 5-DoF item (scapular
                // plane, a lower home) comes first.
                for j in joints.iter_mut().take(5) {
                    j.inertia_kgm2 = nominal::OC5_JOINT_INERTIA_KGM2;
                }
                Self {
                    enabled: false,
                    joints,
                    gravity: None,
                    rrp3_platform: [0.0; 3],
                    rrp3_joint_inertia_kgm2: 0.0,
                }
            }
        }
    }
}
