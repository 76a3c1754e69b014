//! Simulated AssistOn-Arm: all 12 DoF live (000 Ch. 3, Ch. 4; device-facts.md).
//!
//! * **3RRP** (`gh_x`, `gh_z`, `flexion` and the arm angles `q1..q3`): task-space dynamics of
//!   [`super::rrp3_plant`]: inertia of 000 Table 4.7 at home (the 3RRP up to the
//!   internal/external module), Coulomb friction of the arms and sliders fitted to the
//!   assembled device's backdrivability (Table 4.8); the distal modules' task inertia
//!   ([`AssistOnArmParams::distal_task_inertia`], §4.3) in the assembled configuration.
//! * **Abduction** (`alpha_1`): 250 W DC, capstan 1:24, rigid; the polymer bearing shows
//!   **stick–slip** (000 Ch. 5), modelled by [`super::drive::friction_step`] with a static
//!   (breakaway) level above the kinetic one.
//! * **Internal/external rotation** (`alpha_2`): two 150 W motors on one capstan 1:25; the
//!   channel's joint torque is shared equally (each motor saturates at half the peak).
//! * **Elbow** (`alpha_3`): 200 W DC + harmonic drive 1:50 at the pillar, Bowden cable to the
//!   elbow. Two inertias: the motor side (reflected rotor + harmonic drive, what the motor
//!   encoder measures) and the joint side (link, forearm module, body), coupled by the cable:
//!   a dead band of [`ElbowDriveParams::backlash_rad`] (**backlash**) in series with the cable
//!   stiffness. Friction on both sides.
//! * **Measured-only DoFs** (slider `d_1`, Schmidt `y_e`, `z_e`, pronation, wrist flexion and
//!   deviation): small inertia and stiction friction, no motor; only the body moves them.
//! * **Gravity**: the 3RRP end-effector weight as before; the residual of the spring
//!   compensator ([`super::gravity`]) on flexion and elbow. The springs act whether the drives
//!   are powered or not.
//! * **End stops** (stiff spring–dampers) a little outside every joint's DoF range.
//! * **Body** ([`Body`]): each substep the plant hands it every DoF's position and velocity
//!   (`gh_x/gh_z/flexion` from the 3RRP task state, the elbow's joint side), adds its
//!   generalized forces and diagonal inertia to the 3RRP task dynamics and the joint dynamics.
//! * **Sensors**: motor encoders 2000 counts/rev (quadrature) × gear; Schmidt coupling and
//!   wrist 1440 counts/rev; slider 2000 counts/inch. The 3RRP end-effector F/T sensor reads
//!   what the body applies on `(gh_x, gh_z, flexion)` plus Gaussian noise (0.1 N,
//!   0.00265 N·m). The handle F/T sensor has no channel in the device description (see
//!   [`AssistOnArmSim::handle_generalized_force`]).
//! * **Drives off** (`ActuatorCommand::enabled == false`): motor torques are zero from that
//!   write on; the drives short the windings (dynamic braking, a viscous torque) and the
//!   spring-applied holding brakes grip `brake_engage_s` later, as the device description's
//!   [`PowerOffBraking`] of each motor says ([`AssistOnArmParams::without_power_off_braking`]:
//!   the bare prototype, back-driven against friction and rotor inertia only).
//!
//! Integration: fixed substeps ≤ 1 ms (semi-implicit Euler; the 3RRP in momentum form).
//! Nothing in [`Hardware::read`] / [`Hardware::write`] allocates.

use nalgebra::Vector3;

use super::drive::{EndStop, FrictionParams, dead_band, friction_step, saturate};
use super::gravity::GravityParams;
use super::rng::SplitMix64;
use super::rrp3_plant::{Rrp3Plant, Rrp3PlantParams};
use super::substeps;
use crate::body::{Body, BodyState, NoBody};
use crate::device::{
    DeviceDescription, DeviceModel, PowerOffBraking, assiston, nominal, power_off_braking,
};
use crate::hardware::{ActuatorCommand, Hardware, SensorFrame};
use crate::kinematics::KinematicsError;
use crate::kinematics::rrp3::TaskPose;
use crate::sample::MAX_DOFS;

const TWO_PI: f64 = 2.0 * core::f64::consts::PI;

/// End stop placement and stiffness of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopParams {
    /// The stop engages this far beyond the DoF range, rad or m.
    pub margin: f64,
    /// Stiffness, N·m/rad or N/m.
    pub stiffness: f64,
    /// Damping, N·m·s/rad or N·s/m.
    pub damping: f64,
}

/// A rigid motor–capstan–joint drive (abduction, internal/external rotation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidDriveParams {
    /// Number of motors on the joint (1 abduction, 2 internal/external rotation).
    pub motors: f64,
    /// Rotor inertia of one motor, kg·m².
    pub rotor_inertia_kgm2: f64,
    /// Reduction (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Joint-side link inertia (everything the joint carries without a patient), kg·m².
    pub link_inertia_kgm2: f64,
    /// Joint-side friction (bearing + transmission).
    pub friction: FrictionParams,
    /// Joint-side torque at which the drive(s) saturate, N·m (all motors together).
    pub peak_torque_nm: f64,
    /// Encoder counts per joint revolution.
    pub counts_per_rev: f64,
    /// End stops.
    pub stop: StopParams,
    /// Shorted windings and holding brake while the drive is off.
    pub power_off: PowerOffBraking,
}

impl RigidDriveParams {
    /// Joint-side inertia including the reflected rotors, kg·m².
    pub fn inertia_kgm2(&self) -> f64 {
        self.motors * self.gear_ratio * self.gear_ratio * self.rotor_inertia_kgm2
            + self.link_inertia_kgm2
    }
}

/// The elbow's Bowden-cable drive with backlash.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElbowDriveParams {
    /// Rotor + harmonic-drive wave-generator inertia, kg·m².
    pub rotor_inertia_kgm2: f64,
    /// Harmonic drive reduction.
    pub gear_ratio: f64,
    /// Joint-side inertia of the elbow link and forearm module, kg·m².
    pub link_inertia_kgm2: f64,
    /// Friction of motor + harmonic drive, expressed on the joint side.
    pub motor_friction: FrictionParams,
    /// Friction of the Bowden sheath and elbow disk bearing, joint side.
    pub joint_friction: FrictionParams,
    /// Total dead-band width between motor side and joint side, rad.
    pub backlash_rad: f64,
    /// Cable stiffness once the slack is taken up, N·m/rad (joint side).
    pub cable_stiffness_nm_per_rad: f64,
    /// Cable damping while engaged, N·m·s/rad.
    pub cable_damping_nm_s_per_rad: f64,
    /// Joint-side torque at which the drive saturates, N·m.
    pub peak_torque_nm: f64,
    /// Motor encoder counts per joint revolution.
    pub counts_per_rev: f64,
    /// Mechanical flexion limit of the device, rad (170°, 000 Table 4.2; the DoF range stops
    /// at the human 146°). The upper end stop engages `stop.margin` beyond it.
    pub flexion_limit_rad: f64,
    /// End stops (joint side).
    pub stop: StopParams,
    /// Shorted windings and the brake on the motor shaft (motor side, ahead of the cable)
    /// while the drive is off.
    pub power_off: PowerOffBraking,
}

impl ElbowDriveParams {
    /// Motor-side inertia seen at the joint, kg·m².
    pub fn motor_inertia_kgm2(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia_kgm2
    }
}

/// A measured-only (passive) DoF.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassiveJointParams {
    /// Inertia, kg (translations) or kg·m² (rotations).
    pub inertia: f64,
    /// Friction (N or N·m).
    pub friction: FrictionParams,
    /// Encoder resolution, m or rad per count.
    pub resolution: f64,
    /// End stops.
    pub stop: StopParams,
}

/// Every physical parameter of the simulated AssistOn-Arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AssistOnArmParams {
    /// 3RRP shoulder module.
    pub rrp3: Rrp3PlantParams,
    /// Abduction drive.
    pub abduction: RigidDriveParams,
    /// Internal/external rotation drive.
    pub ie_rotation: RigidDriveParams,
    /// Elbow drive.
    pub elbow: ElbowDriveParams,
    /// Measured-only DoFs in DoF order: slider, elbow_y, elbow_z, pronation, wrist flexion,
    /// wrist deviation ([`MEASURED`]).
    pub measured: [PassiveJointParams; 6],
    /// Gravity compensation and the device's weight distribution.
    pub gravity: GravityParams,
    /// Task-space inertia the distal modules (internal/external rotation, elbow with the
    /// Schmidt coupling, forearm–wrist, slider, gravity-compensation linkage) add to the 3RRP,
    /// `(x kg, z kg, theta kg·m²)`, on top of [`Rrp3PlantParams`]'s 2 kg / 1.8 kg / 0.1 kg·m²
    /// up to the internal/external module (000 Table 4.7); treated as constant and diagonal.
    /// Their weight is carried by the springs ([`GravityParams`]). Default
    /// [`ASSEMBLED_DISTAL_TASK_INERTIA`], the identified value of the assembled device (the
    /// runtime's nominal dynamics in `device.rs` use the same figures);
    /// [`AssistOnArmParams::rrp3_alone`] has none.
    pub distal_task_inertia: [f64; 3],
    /// Noise (1 σ) of the handle torque sensor, N·m (assumed: a miniature 6-axis sensor,
    /// e.g. ATI Nano17, resolves about 0.5 mN·m; 2 mN·m with cabling and vibration).
    pub handle_torque_noise_nm: f64,
}

/// Task inertia the distal modules add to the 3RRP of the assembled device, `(x kg, z kg,
/// theta kg·m²)`: fitted to 000 §4.3 (with Table 4.7), "with the addition of internal/external
/// rotation, elbow and wrist modules, maximum task space inertia ... reach 6.5 kg (vertical),
/// 4.8 kg (horizontal) and 1.3 kg·m² (rotation)", less the 2 / 1.8 / 0.1 of the 3RRP alone.
pub const ASSEMBLED_DISTAL_TASK_INERTIA: [f64; 3] = [
    nominal::ASSEMBLED_TASK_INERTIA[0] - nominal::RRP3_TASK_INERTIA[0],
    nominal::ASSEMBLED_TASK_INERTIA[1] - nominal::RRP3_TASK_INERTIA[1],
    nominal::ASSEMBLED_TASK_INERTIA[2] - nominal::RRP3_TASK_INERTIA[2],
];

/// DoF indices of the measured-only DoFs, the order of [`AssistOnArmParams::measured`].
pub const MEASURED: [usize; 6] = [
    assiston::SLIDER,
    assiston::ELBOW_Y,
    assiston::ELBOW_Z,
    assiston::PRONATION,
    assiston::WRIST_FLEXION,
    assiston::WRIST_DEVIATION,
];

impl Default for AssistOnArmParams {
    fn default() -> Self {
        let rot_stop = StopParams {
            margin: 5f64.to_radians(),
            stiffness: 500.0,
            damping: 5.0,
        };
        let small_rot_stop = StopParams {
            margin: 5f64.to_radians(),
            stiffness: 20.0,
            damping: 0.1,
        };
        let lin_stop = StopParams {
            margin: 0.002,
            stiffness: 2.0e4,
            damping: 50.0,
        };
        let schmidt = crate::kinematics::schmidt::SchmidtGeometry::default();
        let wrist = PassiveJointParams {
            // Forearm–wrist ring and handle about each wrist axis (assumed 2e-3 kg·m²;
            // 1e-3–5e-3). Calibrated later against Table 4.8.
            inertia: 2.0e-3,
            friction: FrictionParams {
                static_nm: 0.05,
                kinetic_nm: 0.04,
                stribeck_rad_per_s: 0.02,
                viscous_nm_s_per_rad: 0.01,
            },
            // 1440 counts/rev on the wrist (device-facts).
            resolution: TWO_PI / 1440.0,
            stop: small_rot_stop,
        };
        let schmidt_axis = PassiveJointParams {
            // Schmidt coupling output body, kg (assumed 0.3; 0.2–0.5).
            inertia: 0.3,
            friction: FrictionParams {
                static_nm: 0.5,
                kinetic_nm: 0.4,
                stribeck_rad_per_s: 0.005,
                viscous_nm_s_per_rad: 2.0,
            },
            // 1440 counts/rev on the coupling's links, linearised at the link length c3:
            // c3 · 2π / 1440 ≈ 0.11 mm.
            resolution: schmidt.c3_m * TWO_PI / 1440.0,
            stop: lin_stop,
        };
        Self {
            rrp3: Rrp3PlantParams::default(),
            // 250 W DC (rotor 5.4e-5 kg·m², typical 250 W brushed DC, assumed), capstan 1:24,
            // 338 N·m peak (000 Table 4.6). Link inertia: 3RRP + all distal modules about the
            // vertical axis, assumed so that the total is the 0.5 kg·m² of the device
            // description. Friction: breakaway = the 5.58 N·m backdrive torque of Table 4.8;
            // kinetic 4.6 N·m (was 4.0, assumed) fitted to the 5.18° RMS of the 60°, 1/6 Hz,
            // 50 N·m/rad sine of 000 Fig. 5.1 (stick–slip of the polymer bearing): the
            // `joint_sines` characterization gives 5.05° with it.
            abduction: RigidDriveParams {
                motors: 1.0,
                rotor_inertia_kgm2: 5.4e-5,
                gear_ratio: 24.0,
                link_inertia_kgm2: nominal::ABDUCTION_INERTIA_KGM2 - 24.0 * 24.0 * 5.4e-5,
                friction: FrictionParams {
                    static_nm: 5.58,
                    kinetic_nm: nominal::ABDUCTION_KINETIC_NM,
                    stribeck_rad_per_s: 0.02,
                    viscous_nm_s_per_rad: nominal::ABDUCTION_VISCOUS_NM_S_PER_RAD,
                },
                peak_torque_nm: 338.0,
                counts_per_rev: 4.0 * 2000.0 * 24.0,
                stop: rot_stop,
                power_off: power_off_braking(DeviceModel::AssistOnArm, assiston::ABDUCTION),
            },
            // 2 × 150 W DC (rotor 6.5e-6 kg·m² each, assumed), capstan 1:25, 100 N·m peak
            // (000 Table 4.6). Link inertia 0.024 kg·m² (was 0.05 − rotors, assumed), total
            // 0.032 kg·m²: fitted to the 0.85° RMS of the 90° (zero-to-peak), 1.33 Hz,
            // 100 N·m/rad sine of 000 Fig. 5.3, which is inertia-dominated (`joint_sines`
            // gives 0.86°); 0.05 kg·m² would give 1.6°. The device description's nominal 0.05
            // (gain design only) is unchanged. Friction: breakaway 0.43 N·m (Table 4.8),
            // kinetic 0.35 N·m (assumed).
            ie_rotation: RigidDriveParams {
                motors: 2.0,
                rotor_inertia_kgm2: 6.5e-6,
                gear_ratio: 25.0,
                link_inertia_kgm2: nominal::IE_LINK_INERTIA_KGM2,
                friction: FrictionParams {
                    static_nm: 0.43,
                    kinetic_nm: nominal::IE_KINETIC_NM,
                    stribeck_rad_per_s: 0.02,
                    viscous_nm_s_per_rad: nominal::IE_VISCOUS_NM_S_PER_RAD,
                },
                peak_torque_nm: 100.0,
                counts_per_rev: 4.0 * 2000.0 * 25.0,
                stop: rot_stop,
                power_off: power_off_braking(DeviceModel::AssistOnArm, assiston::IE_ROTATION),
            },
            // 200 W DC + harmonic drive 1:50, Bowden cable (000 Table 4.6): rotor + wave
            // generator 1.4e-5 kg·m² (assumed) ⇒ 0.035 kg·m² motor side; link 0.015 kg·m²
            // (assumed; total 0.05 as the device description). Breakaway 3.32 N·m in total
            // (Table 4.8) split 1.12 motor side / 2.2 joint side (assumed), kinetic 80 %.
            // Backlash 0.75° (assumed, 0.5–1°), cable stiffness 2000 N·m/rad (assumed).
            // Checked against 000 Fig. 5.4 (60°, 0.5 Hz, 85 N·m/rad: 1.62° RMS): the
            // `joint_sines` characterization gives 1.90° at the motor encoder (the sensor the
            // thesis had), 2.3° at the joint side; left as is (a lower kinetic level matches
            // the joint side but lets the severe-hemiparesis patient track without support).
            elbow: ElbowDriveParams {
                rotor_inertia_kgm2: 1.4e-5,
                gear_ratio: 50.0,
                link_inertia_kgm2: nominal::ELBOW_LINK_INERTIA_KGM2,
                motor_friction: FrictionParams {
                    static_nm: 1.12,
                    kinetic_nm: nominal::ELBOW_MOTOR_KINETIC_NM,
                    stribeck_rad_per_s: 0.02,
                    viscous_nm_s_per_rad: nominal::ELBOW_VISCOUS_NM_S_PER_RAD,
                },
                joint_friction: FrictionParams {
                    static_nm: 2.2,
                    kinetic_nm: nominal::ELBOW_JOINT_KINETIC_NM,
                    stribeck_rad_per_s: 0.02,
                    viscous_nm_s_per_rad: nominal::ELBOW_VISCOUS_NM_S_PER_RAD,
                },
                backlash_rad: nominal::ELBOW_BACKLASH_RAD,
                cable_stiffness_nm_per_rad: nominal::ELBOW_CABLE_STIFFNESS_NM_PER_RAD,
                cable_damping_nm_s_per_rad: 0.5,
                peak_torque_nm: 676.4,
                counts_per_rev: 4.0 * 2000.0 * 50.0,
                flexion_limit_rad: 170f64.to_radians(),
                stop: rot_stop,
                power_off: power_off_braking(DeviceModel::AssistOnArm, assiston::ELBOW),
            },
            measured: [
                // Passive slider d_1: carriage of the 3RRP base, kg (assumed 1.0; 0.5–3),
                // friction of a linear guide (assumed 1.5 N breakaway), 2000 counts/inch.
                PassiveJointParams {
                    inertia: 1.0,
                    friction: FrictionParams {
                        static_nm: 1.5,
                        kinetic_nm: 1.2,
                        stribeck_rad_per_s: 0.005,
                        viscous_nm_s_per_rad: 5.0,
                    },
                    resolution: 0.0254 / 2000.0,
                    stop: lin_stop,
                },
                schmidt_axis,
                schmidt_axis,
                wrist,
                wrist,
                wrist,
            ],
            gravity: GravityParams::default(),
            distal_task_inertia: ASSEMBLED_DISTAL_TASK_INERTIA,
            handle_torque_noise_nm: 0.002,
        }
    }
}

impl AssistOnArmParams {
    /// The device with every module's inertia on the 3RRP ([`ASSEMBLED_DISTAL_TASK_INERTIA`]):
    /// the configuration of 000 Table 4.8 and of the Ch. 5 experiments ("all modules
    /// connected") — and the default.
    pub fn assembled() -> Self {
        Self {
            distal_task_inertia: ASSEMBLED_DISTAL_TASK_INERTIA,
            ..Self::default()
        }
    }

    /// The 3RRP with nothing distal on it (000 Table 4.7's set-up).
    pub fn rrp3_alone() -> Self {
        Self {
            distal_task_inertia: [0.0; 3],
            ..Self::default()
        }
    }

    /// The same device without any friction or damping (cable, stops, joints, 3RRP): for
    /// energy-conservation checks.
    pub fn frictionless(mut self) -> Self {
        self.rrp3.coulomb_nm = 0.0;
        self.rrp3.slider_coulomb_n = 0.0;
        self.rrp3.viscous_nm_s_per_rad = 0.0;
        self.rrp3.end_stop_damping_n_s_per_m = 0.0;
        self.rrp3.theta_stop_damping_nm_s_per_rad = 0.0;
        for d in [&mut self.abduction, &mut self.ie_rotation] {
            d.friction = FrictionParams::NONE;
            d.stop.damping = 0.0;
        }
        self.elbow.motor_friction = FrictionParams::NONE;
        self.elbow.joint_friction = FrictionParams::NONE;
        self.elbow.cable_damping_nm_s_per_rad = 0.0;
        self.elbow.stop.damping = 0.0;
        for m in &mut self.measured {
            m.friction = FrictionParams::NONE;
            m.stop.damping = 0.0;
        }
        self.without_power_off_braking()
    }

    /// The same device with nothing holding its axes while the drives are off (windings open,
    /// no brakes): the prototype of 000, whose backdrivability Table 4.8 reports.
    pub fn without_power_off_braking(mut self) -> Self {
        self.rrp3.power_off = PowerOffBraking::NONE;
        self.abduction.power_off = PowerOffBraking::NONE;
        self.ie_rotation.power_off = PowerOffBraking::NONE;
        self.elbow.power_off = PowerOffBraking::NONE;
        self
    }
}

/// Joint-level DoFs integrated one by one (all but the 3RRP's).
const JOINTS: [usize; 9] = [
    assiston::ABDUCTION,
    assiston::SLIDER,
    assiston::IE_ROTATION,
    assiston::ELBOW,
    assiston::ELBOW_Y,
    assiston::ELBOW_Z,
    assiston::PRONATION,
    assiston::WRIST_FLEXION,
    assiston::WRIST_DEVIATION,
];

const RRP_CHANNELS: [usize; 3] = [assiston::Q1, assiston::Q2, assiston::Q3];
const TASK: [usize; 3] = [assiston::GH_X, assiston::GH_Z, assiston::FLEXION];

/// Simulated AssistOn-Arm, all 12 DoF live (see the module docs).
pub struct AssistOnArmSim {
    params: AssistOnArmParams,
    rrp: Rrp3Plant,
    /// Joint-side positions (index = DoF; the elbow entry is the joint side).
    q: [f64; MAX_DOFS],
    /// Joint-side velocities.
    v: [f64; MAX_DOFS],
    /// Elbow motor side (joint-side equivalent angle), rad, and its rate.
    elbow_motor_rad: f64,
    elbow_motor_rad_per_s: f64,
    stops: [EndStop; MAX_DOFS],
    /// Time up to which the physics has been integrated; `None` before the first read.
    t_s: Option<f64>,
    command: ActuatorCommand,
    /// Applied joint-side motor torque per channel, N·m.
    motor_nm: [f64; MAX_DOFS],
    /// Generalized force and added inertia the body applied in the last substep.
    body_force: [f64; MAX_DOFS],
    body_inertia: [f64; MAX_DOFS],
    body: Box<dyn Body + Send>,
    rng: SplitMix64,
    /// Set when the state left the reachable set (should never happen with the end stops).
    broken: bool,
    /// Frames read and commands applied (the bus counters of [`SensorFrame`]).
    frames_read: u64,
    writes_applied: u64,
    /// Since when the drives are off (dynamic braking, then the brakes).
    drive_timer: super::DriveOffTimer,
}

impl core::fmt::Debug for AssistOnArmSim {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("AssistOnArmSim")
            .field("t_s", &self.t_s)
            .field("pose", &self.rrp.pose)
            .field("q", &self.q)
            .field("broken", &self.broken)
            .finish_non_exhaustive()
    }
}

impl AssistOnArmSim {
    /// Default plant at home and at rest, no body; noise seeded by `seed`.
    pub fn new(seed: u64) -> Self {
        Self::with_device_params(AssistOnArmParams::default(), seed)
    }

    /// Default plant with explicit 3RRP parameters.
    pub fn with_params(params: Rrp3PlantParams, seed: u64) -> Self {
        Self::with_device_params(
            AssistOnArmParams {
                rrp3: params,
                ..AssistOnArmParams::default()
            },
            seed,
        )
    }

    /// Plant with every parameter explicit.
    pub fn with_device_params(params: AssistOnArmParams, seed: u64) -> Self {
        let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut q = [0.0; MAX_DOFS];
        q[..description.home.len()].copy_from_slice(description.home);
        let free = EndStop {
            lo: f64::NEG_INFINITY,
            hi: f64::INFINITY,
            stiffness: 0.0,
            damping: 0.0,
        };
        let mut stops = [free; MAX_DOFS];
        let stop_of = |i: usize| -> StopParams {
            match i {
                assiston::ABDUCTION => params.abduction.stop,
                assiston::IE_ROTATION => params.ie_rotation.stop,
                assiston::ELBOW => params.elbow.stop,
                _ => {
                    let k = MEASURED.iter().position(|&m| m == i).unwrap_or(0);
                    params.measured[k].stop
                }
            }
        };
        for &i in &JOINTS {
            let s = stop_of(i);
            let spec = description.dofs[i];
            let max = if i == assiston::ELBOW {
                params.elbow.flexion_limit_rad
            } else {
                spec.max
            };
            stops[i] = EndStop {
                lo: spec.min - s.margin,
                hi: max + s.margin,
                stiffness: s.stiffness,
                damping: s.damping,
            };
        }
        let elbow_home = q[assiston::ELBOW];
        let mut rrp = Rrp3Plant::new(params.rrp3);
        rrp.added = Vector3::from(params.distal_task_inertia);
        Self {
            params,
            rrp,
            q,
            v: [0.0; MAX_DOFS],
            elbow_motor_rad: elbow_home,
            elbow_motor_rad_per_s: 0.0,
            stops,
            t_s: None,
            command: ActuatorCommand::DISABLED,
            motor_nm: [0.0; MAX_DOFS],
            body_force: [0.0; MAX_DOFS],
            body_inertia: [0.0; MAX_DOFS],
            body: Box::new(NoBody),
            rng: SplitMix64::new(seed),
            broken: false,
            frames_read: 0,
            writes_applied: 0,
            drive_timer: super::DriveOffTimer::default(),
        }
    }

    /// The same plant with `body` strapped in (default [`NoBody`]).
    pub fn with_body(mut self, body: Box<dyn Body + Send>) -> Self {
        self.set_body(body);
        self
    }

    /// Replaces the body (headless simulation); velocities are kept.
    pub fn set_body(&mut self, body: Box<dyn Body + Send>) {
        let v = self.rrp.velocity();
        self.body = body;
        let mut inertia = [0.0; MAX_DOFS];
        self.body.added_inertia(&self.positions().0, &mut inertia);
        self.body_inertia = inertia;
        self.rrp.added = self.task_added(&inertia);
        let pose = self.pose();
        // Keeps the task velocity with the new inertia; the pose was valid before.
        let _ = self.rrp.set_state(pose, v);
    }

    /// Diagonal task inertia added to the 3RRP: the body's on `(gh_x, gh_z, flexion)` plus the
    /// distal modules'.
    fn task_added(&self, body_inertia: &[f64; MAX_DOFS]) -> Vector3<f64> {
        let d = self.params.distal_task_inertia;
        Vector3::new(
            body_inertia[assiston::GH_X] + d[0],
            body_inertia[assiston::GH_Z] + d[1],
            body_inertia[assiston::FLEXION] + d[2],
        )
    }

    /// 3RRP plant parameters.
    pub fn params(&self) -> &Rrp3PlantParams {
        &self.params.rrp3
    }

    /// Every plant parameter.
    pub fn device_params(&self) -> &AssistOnArmParams {
        &self.params
    }

    /// True task pose (not quantised).
    pub fn pose(&self) -> TaskPose {
        TaskPose::from_vector(&self.rrp.pose)
    }

    /// True task velocity (m/s, m/s, rad/s).
    pub fn velocity(&self) -> Vector3<f64> {
        self.rrp.velocity()
    }

    /// Places the 3RRP at `pose` with task velocity `velocity`.
    pub fn set_state(
        &mut self,
        pose: TaskPose,
        velocity: Vector3<f64>,
    ) -> Result<(), KinematicsError> {
        self.rrp.set_state(pose, velocity)?;
        self.broken = false;
        Ok(())
    }

    /// True joint-side position of DoF `index` (joint-level DoFs; the elbow's joint side).
    pub fn joint_position(&self, index: usize) -> f64 {
        self.q[index]
    }

    /// True joint-side velocity of DoF `index`.
    pub fn joint_velocity(&self, index: usize) -> f64 {
        self.v[index]
    }

    /// Places joint-level DoF `index` at `position` moving at `velocity` (the elbow's motor
    /// side follows with the backlash centred).
    pub fn set_joint(&mut self, index: usize, position: f64, velocity: f64) {
        self.q[index] = position;
        self.v[index] = velocity;
        if index == assiston::ELBOW {
            self.elbow_motor_rad = position;
            self.elbow_motor_rad_per_s = velocity;
        }
    }

    /// Elbow motor side (joint-side equivalent angle, what the motor encoder measures), rad.
    pub fn elbow_motor_rad(&self) -> f64 {
        self.elbow_motor_rad
    }

    /// Places the elbow motor side alone (e.g. inside the backlash).
    pub fn set_elbow_motor(&mut self, position_rad: f64, velocity_rad_per_s: f64) {
        self.elbow_motor_rad = position_rad;
        self.elbow_motor_rad_per_s = velocity_rad_per_s;
    }

    /// 3RRP joint-side torques applied in the last substep, N·m (after enable and saturation).
    pub fn applied_torque_nm(&self) -> [f64; 3] {
        self.rrp.applied_torque_nm
    }

    /// Joint-side motor torque applied per channel in the last substep, N·m.
    pub fn motor_torque_nm(&self) -> [f64; MAX_DOFS] {
        self.motor_nm
    }

    /// Generalized force the body applied in the last substep (index = DoF).
    pub fn body_force(&self) -> [f64; MAX_DOFS] {
        self.body_force
    }

    /// What the handle F/T sensor would carry, as generalized forces on the forearm–wrist
    /// DoFs (pronation, wrist flexion, wrist deviation; N·m): the device description has no
    /// handle channels yet, so nothing goes into the frame.
    pub fn handle_generalized_force(&self) -> [f64; 3] {
        [
            self.body_force[assiston::PRONATION],
            self.body_force[assiston::WRIST_FLEXION],
            self.body_force[assiston::WRIST_DEVIATION],
        ]
    }

    /// 3RRP task inertia of the device at `x` (without a body; with the distal modules).
    pub fn mass_matrix(&self, x: &Vector3<f64>) -> Result<nalgebra::Matrix3<f64>, KinematicsError> {
        let d = self.params.distal_task_inertia;
        Ok(self.rrp.mass_matrix(x)? + nalgebra::Matrix3::from_diagonal(&Vector3::from(d)))
    }

    /// Inertia of joint-level DoF `index` without a body (kg·m² or kg; the elbow's joint
    /// side alone, its motor side is [`ElbowDriveParams::motor_inertia_kgm2`]).
    pub fn joint_inertia(&self, index: usize) -> f64 {
        let p = &self.params;
        match index {
            assiston::ABDUCTION => p.abduction.inertia_kgm2(),
            assiston::IE_ROTATION => p.ie_rotation.inertia_kgm2(),
            assiston::ELBOW => p.elbow.link_inertia_kgm2,
            _ => MEASURED
                .iter()
                .position(|&m| m == index)
                .map_or(f64::NAN, |k| p.measured[k].inertia),
        }
    }

    /// Mechanical energy of device (and body inertia): kinetic + 3RRP gravity and stops +
    /// gravity-compensation residual + joint stops + cable, J. The body's own potential (its
    /// weight, tissue) is not included.
    pub fn energy_j(&self) -> f64 {
        let mut e = self.rrp.energy_j();
        for &i in &JOINTS {
            let inertia = self.joint_inertia(i) + self.body_inertia[i];
            e += 0.5 * inertia * self.v[i] * self.v[i] + self.stops[i].energy_j(self.q[i]);
        }
        let el = &self.params.elbow;
        e += 0.5 * el.motor_inertia_kgm2() * self.elbow_motor_rad_per_s.powi(2);
        let stretch = dead_band(
            self.elbow_motor_rad - self.q[assiston::ELBOW],
            el.backlash_rad,
        );
        e += 0.5 * el.cable_stiffness_nm_per_rad * stretch * stretch;
        e += self.params.gravity.potential_j(
            self.rrp.pose[1],
            self.rrp.pose[2],
            self.q[assiston::ELBOW],
        );
        e
    }

    /// Positions and velocities of every DoF (NaN beyond the DoF count).
    fn positions(&self) -> ([f64; MAX_DOFS], [f64; MAX_DOFS]) {
        let mut p = [f64::NAN; MAX_DOFS];
        let mut v = [f64::NAN; MAX_DOFS];
        for &i in &JOINTS {
            p[i] = self.q[i];
            v[i] = self.v[i];
        }
        for k in 0..3 {
            p[TASK[k]] = self.rrp.pose[k];
        }
        if let Ok((joints, j_inv)) = self.rrp.kinematics(&self.rrp.pose) {
            let tv = self.rrp.velocity_with(&j_inv, &self.rrp.added);
            let qd = j_inv * tv;
            for k in 0..3 {
                p[RRP_CHANNELS[k]] = joints.q_rad[k];
                v[RRP_CHANNELS[k]] = qd[k];
                v[TASK[k]] = tv[k];
            }
        }
        (p, v)
    }

    fn step(&mut self, t_s: f64, h: f64) -> Result<(), KinematicsError> {
        let x = self.rrp.pose;
        let kin = self.rrp.kinematics_now()?;
        let (joints, j_inv) = (kin.joints, kin.j_inv?);

        // Body state: all DoF positions first (the added inertia depends on them), then the
        // task velocity with that inertia.
        let mut state = BodyState {
            t_s,
            position: [f64::NAN; MAX_DOFS],
            velocity: [f64::NAN; MAX_DOFS],
        };
        for &i in &JOINTS {
            state.position[i] = self.q[i];
            state.velocity[i] = self.v[i];
        }
        for k in 0..3 {
            state.position[TASK[k]] = x[k];
            state.position[RRP_CHANNELS[k]] = joints.q_rad[k];
        }
        let mut inertia = [0.0; MAX_DOFS];
        self.body.added_inertia(&state.position, &mut inertia);
        for a in inertia.iter_mut() {
            if !a.is_finite() || *a < 0.0 {
                *a = 0.0;
            }
        }
        let added = self.task_added(&inertia);
        let task_inertia = self.rrp.inertia_with(&j_inv, &added);
        let tv = task_inertia.velocity(&self.rrp.momentum);
        let qd = j_inv * tv;
        for k in 0..3 {
            state.velocity[TASK[k]] = tv[k];
            state.velocity[RRP_CHANNELS[k]] = qd[k];
        }
        let mut force = [0.0; MAX_DOFS];
        self.body.generalized_force(&state, &mut force);
        for f in force.iter_mut() {
            if !f.is_finite() {
                *f = 0.0;
            }
        }
        self.body_force = force;
        self.body_inertia = inertia;

        // Gravity residual of device + springs.
        let (g_z, g_theta, g_elbow) = self.params.gravity.residual(x[2], self.q[assiston::ELBOW]);

        // 3RRP.
        let enabled = self.command.enabled;
        self.drive_timer.update(t_s, enabled);
        let timer = self.drive_timer;
        let drives = |b: &PowerOffBraking| timer.state(t_s, b.brake_engage_s);
        let cmd = &self.command.motor_torque_nm;
        let rrp_cmd = [cmd[assiston::Q1], cmd[assiston::Q2], cmd[assiston::Q3]];
        let external = Vector3::new(
            force[assiston::GH_X],
            force[assiston::GH_Z] + g_z,
            force[assiston::FLEXION] + g_theta,
        );
        self.rrp.step(
            h,
            &kin,
            &task_inertia,
            rrp_cmd,
            drives(&self.params.rrp3.power_off),
            &external,
            &added,
        )?;
        for k in 0..3 {
            self.motor_nm[RRP_CHANNELS[k]] = self.rrp.applied_torque_nm[k];
        }

        // A reference, not a copy: the parameters are a large struct and this runs per substep.
        let p = &self.params;
        // Rigid drives.
        for (i, d) in [
            (assiston::ABDUCTION, &p.abduction),
            (assiston::IE_ROTATION, &p.ie_rotation),
        ] {
            // Two motors share the joint torque equally: each saturates at half the peak.
            let per_motor = saturate(cmd[i] / d.motors, enabled, d.peak_torque_nm / d.motors);
            let motor = per_motor * d.motors;
            self.motor_nm[i] = motor;
            let tau = motor + force[i] + self.stops[i].force(self.q[i], self.v[i]);
            let (v1, _) = friction_step(
                self.v[i],
                tau,
                d.inertia_kgm2() + inertia[i],
                h,
                &d.friction
                    .with_power_off(drives(&d.power_off), &d.power_off),
            );
            self.v[i] = v1;
            self.q[i] += h * v1;
        }

        // Elbow: motor side – cable with dead band – joint side.
        let e = &p.elbow;
        let j = assiston::ELBOW;
        let motor = saturate(cmd[j], enabled, e.peak_torque_nm);
        self.motor_nm[j] = motor;
        let rel = self.elbow_motor_rad - self.q[j];
        let stretch = dead_band(rel, e.backlash_rad);
        let cable = if stretch != 0.0 {
            e.cable_stiffness_nm_per_rad * stretch
                + e.cable_damping_nm_s_per_rad * (self.elbow_motor_rad_per_s - self.v[j])
        } else {
            0.0
        };
        let (vm, _) = friction_step(
            self.elbow_motor_rad_per_s,
            motor - cable,
            e.motor_inertia_kgm2(),
            h,
            &e.motor_friction
                .with_power_off(drives(&e.power_off), &e.power_off),
        );
        let tau_j = cable + force[j] + g_elbow + self.stops[j].force(self.q[j], self.v[j]);
        let (vj, _) = friction_step(
            self.v[j],
            tau_j,
            e.link_inertia_kgm2 + inertia[j],
            h,
            &e.joint_friction,
        );
        self.elbow_motor_rad_per_s = vm;
        self.elbow_motor_rad += h * vm;
        self.v[j] = vj;
        self.q[j] += h * vj;

        // Measured-only DoFs.
        for (k, &i) in MEASURED.iter().enumerate() {
            let m = &p.measured[k];
            let tau = force[i] + self.stops[i].force(self.q[i], self.v[i]);
            let (v1, _) = friction_step(self.v[i], tau, m.inertia + inertia[i], h, &m.friction);
            self.v[i] = v1;
            self.q[i] += h * v1;
        }
        Ok(())
    }

    fn integrate_to(&mut self, now_s: f64) {
        let Some(t) = self.t_s else {
            self.t_s = Some(now_s);
            return;
        };
        let (n, h) = substeps(now_s - t, super::SUBSTEP_S);
        for k in 0..n {
            if self.broken {
                break;
            }
            if self.step(t + k as f64 * h, h).is_err() {
                self.broken = true;
            }
        }
        if now_s > t {
            self.t_s = Some(now_s);
        }
    }
}

fn quantize(value: f64, step: f64) -> f64 {
    // `super::round`: `f64::round` bit for bit without its library call (see there).
    super::round(value / step) * step
}

impl Hardware for AssistOnArmSim {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        self.integrate_to(now_s);
        let p = &self.params;
        frame.position = [0.0; crate::hardware::MAX_CHANNELS];
        frame.position[assiston::ABDUCTION] = quantize(
            self.q[assiston::ABDUCTION],
            TWO_PI / p.abduction.counts_per_rev,
        );
        frame.position[assiston::IE_ROTATION] = quantize(
            self.q[assiston::IE_ROTATION],
            TWO_PI / p.ie_rotation.counts_per_rev,
        );
        // The elbow encoder sits on the motor: it does not see the backlash.
        frame.position[assiston::ELBOW] =
            quantize(self.elbow_motor_rad, TWO_PI / p.elbow.counts_per_rev);
        for (k, &i) in MEASURED.iter().enumerate() {
            frame.position[i] = quantize(self.q[i], p.measured[k].resolution);
        }
        // The kinematics at this pose are solved here once and reused by the next substep.
        match self.rrp.kinematics_now() {
            Ok(kin) if !self.broken => {
                for i in 0..3 {
                    frame.position[RRP_CHANNELS[i]] =
                        super::quantize_angle(kin.joints.q_rad[i], p.rrp3.counts_per_rev);
                }
                frame.valid = true;
            }
            _ => {
                for c in RRP_CHANNELS {
                    frame.position[c] = f64::NAN;
                }
                frame.valid = false;
            }
        }
        frame.force = [0.0; crate::sample::MAX_FORCES];
        frame.force[assiston::EE_FX] =
            self.body_force[assiston::GH_X] + p.rrp3.force_noise_n * self.rng.normal();
        frame.force[assiston::EE_FZ] =
            self.body_force[assiston::GH_Z] + p.rrp3.force_noise_n * self.rng.normal();
        frame.force[assiston::EE_TY] =
            self.body_force[assiston::FLEXION] + p.rrp3.torque_noise_nm * self.rng.normal();
        for i in 0..3 {
            frame.force[assiston::MOTOR_Q1 + i] = self.rrp.applied_torque_nm[i];
        }
        // The module's joints are free, so the hand's generalized force on them is what the
        // handle sensor reads.
        for (k, dof) in [
            assiston::PRONATION,
            assiston::WRIST_FLEXION,
            assiston::WRIST_DEVIATION,
        ]
        .into_iter()
        .enumerate()
        {
            frame.force[assiston::HANDLE_PRONATION + k] =
                self.body_force[dof] + p.handle_torque_noise_nm * self.rng.normal();
        }
        super::adc::quantise_forces(&mut frame.force, DeviceModel::AssistOnArm.force_channels());
        self.frames_read += 1;
        frame.sequence = Some(self.frames_read);
        frame.actuator_writes = Some(self.writes_applied);
    }

    fn write(&mut self, _now_s: f64, command: &ActuatorCommand) {
        self.command = *command;
        self.writes_applied += 1;
        if !command.enabled {
            self.rrp.applied_torque_nm = [0.0; 3];
            self.motor_nm = [0.0; MAX_DOFS];
        }
    }

    fn observe_reference(&mut self, now_s: f64, reference: &[f64; MAX_DOFS]) {
        self.body.observe_target(now_s, reference);
    }

    fn observe_instruction(&mut self, now_s: f64, instruction: crate::body::Instruction) {
        self.body.observe_instruction(now_s, instruction);
    }
}
