//! Static description of each supported device: DoFs, force channels, geometry, limits and the
//! nominal dynamics the controllers use.
//!
//! DoF ranges are the intersection of the human range and the device range
//! (device-facts.md, "Exercise limits are the intersection of the human range, the device range
//! and the per-patient prescription"); every choice not printed in the seeds is marked
//! "assumed" in its comment.

pub use crate::kinematics::arm::ArmGeometry;
pub use crate::kinematics::oc5::Oc5Geometry;
use crate::kinematics::rrp3::{HOME_Q_RAD, Rrp3Geometry};
pub use crate::kinematics::schmidt::SchmidtGeometry;

/// Supported device models.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DeviceModel {
    /// AssistOn-Arm self-aligning upper-limb exoskeleton (000).
    AssistOnArm,
    /// Overconstrained 5-DoF double-spherical shoulder–elbow manipulator (001).
    Overconstrained5Dof,
}

impl DeviceModel {
    /// Every model, in contract order.
    pub const ALL: [DeviceModel; 2] = [DeviceModel::AssistOnArm, DeviceModel::Overconstrained5Dof];

    /// Contract name (`"assiston_arm"`, `"overconstrained_5dof"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            DeviceModel::AssistOnArm => "assiston_arm",
            DeviceModel::Overconstrained5Dof => "overconstrained_5dof",
        }
    }

    /// The model's force/torque channels (`DeviceDescription::force_channels`).
    pub fn force_channels(self) -> &'static [ForceChannelSpec] {
        match self {
            DeviceModel::AssistOnArm => &ASSISTON_FORCES,
            DeviceModel::Overconstrained5Dof => &OC5_FORCES,
        }
    }

    /// Inverse of [`DeviceModel::as_str`].
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|m| m.as_str() == s)
    }
}

/// Whether a DoF is driven by a motor or only measured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DofKind {
    /// Driven (directly or, for the 3RRP task coordinates, through the parallel mechanism).
    Actuated,
    /// Encoder-measured, passive.
    Measured,
}

impl DofKind {
    /// Contract name (`"actuated"`, `"measured"`).
    pub fn as_str(&self) -> &'static str {
        match self {
            DofKind::Actuated => "actuated",
            DofKind::Measured => "measured",
        }
    }
}

/// One degree of freedom as exposed to clients.
#[derive(Debug, Clone, Copy)]
pub struct DofSpec {
    /// Contract name, unit suffixed (e.g. `"gh_x_m"`).
    pub name: &'static str,
    /// Actuated or measured.
    pub kind: DofKind,
    /// `"rad"` or `"m"`.
    pub unit: &'static str,
    /// Lower bound of the allowed range (human ∩ device), in `unit`.
    pub min: f64,
    /// Upper bound of the allowed range (human ∩ device), in `unit`.
    pub max: f64,
}

/// One force/torque channel as exposed to clients.
#[derive(Debug, Clone, Copy)]
pub struct ForceChannelSpec {
    /// Contract name, unit suffixed (e.g. `"ee_fx_n"`).
    pub name: &'static str,
    /// `"n"` or `"nm"`.
    pub unit: &'static str,
    /// Magnitude at which the channel saturates, in `unit`: a reading there no longer says
    /// what the true value is (the supervisor stops). Motor channels: the drive's peak torque.
    pub full_scale: f64,
    /// Smallest step the channel reports, in `unit` (its ADC's LSB): every reading is a whole
    /// multiple of it (`sim::adc::quantise`). F/T sensors: the precision 000 gives; motor
    /// channels: [`drive_torque_resolution`] of their peak.
    pub resolution: f64,
}

/// Full scale of the 3RRP end-effector F/T sensor's forces, N. 000 gives its precision
/// (0.1 N), not its range; assumed twice the 3RRP's continuous translational force (135 N)
/// so that no drivable force saturates it, well above the 60 N interaction limit.
pub const RRP3_FT_FULL_SCALE_N: f64 = 270.0;
/// Full scale of the same sensor's torque about y, N·m: twice the 3RRP's continuous
/// rotational torque (36.4 N·m), by the same assumption.
pub const RRP3_FT_FULL_SCALE_NM: f64 = 72.8;
/// Full scale of the handle torque sensor, N·m (assumed: the healthy wrist produces up to
/// about 10 N·m in flexion; 000 gives the precision, 2.65 mN·m, only).
pub const HANDLE_FULL_SCALE_NM: f64 = 12.0;
/// Resolution of the F/T sensors' forces (3RRP end effector), N: their precision, 0.1 N
/// (000 §3, device-facts "Force/torque sensors").
pub const FT_RESOLUTION_N: f64 = 0.1;
/// Resolution of the F/T sensors' torques (3RRP end effector and handle), N·m: their precision,
/// 0.00265 N·m (000 §3, device-facts "Force/torque sensors").
pub const FT_RESOLUTION_NM: f64 = 0.00265;

/// Resolution of a drive-reported torque whose peak is `peak`: assumed a signed 16-bit reading
/// over ±peak (an LSB of peak / 32768), as drives report torque (e.g. CiA 402's INT16 torque
/// actual value); neither thesis prints the drives' reporting format.
pub const fn drive_torque_resolution(peak: f64) -> f64 {
    peak / 32768.0
}

/// Every kinematic parameter in use (serialised under `"geometry"` of `GET /devices/{id}`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Geometry {
    /// 3RRP shoulder mechanism (AssistOn-Arm only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rrp3: Option<Rrp3Geometry>,
    /// Overconstrained double-spherical manipulator (5-DoF device only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub oc5: Option<Oc5Geometry>,
    /// Schmidt-coupling elbow (AssistOn-Arm only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub schmidt: Option<SchmidtGeometry>,
    /// Whole-chain link offsets, sliders and column limits (AssistOn-Arm only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm: Option<ArmGeometry>,
}

/// Limits of one motor, expressed on the joint side of its transmission.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ActuatorLimit {
    /// DoF this motor drives (`DofSpec::name`).
    pub dof: &'static str,
    /// Index of that DoF in [`DeviceDescription::dofs`] (= hardware channel).
    pub dof_index: usize,
    /// Continuous joint-side torque, N·m: the controller never commands more.
    pub continuous_torque_nm: f64,
    /// Peak joint-side torque, N·m: the drive saturates here.
    pub peak_torque_nm: f64,
    /// Transmission reduction (motor turns per joint turn).
    pub gear_ratio: f64,
    /// Encoder counts per joint revolution after quadrature decoding and reduction.
    pub encoder_counts_per_joint_rev: f64,
    /// What holds this axis while its drive is off.
    pub power_off: PowerOffBraking,
}

/// What holds an axis while its drive is off — after an E-STOP or a fault that makes holding
/// with power unsafe (IEC 60204-1 stop category 0) — so that the arm's weight does not swing
/// the limb down: the drive shorts the motor windings (dynamic braking: the back-EMF drives a
/// current that brakes the rotor, a viscous torque `n · N² · k_m²` on the joint side, `k_m` the
/// motor constant `k_t/√R`, `N` the reduction, `n` motors), and a spring-applied holding brake
/// on the motor shaft grips once its armature has dropped (a
/// power-off brake: it needs no power to hold).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PowerOffBraking {
    /// Joint-side viscous torque of the shorted windings, N·m·s/rad.
    pub dynamic_braking_nm_s_per_rad: f64,
    /// Joint-side holding torque of the spring-applied brake, N·m (0: no brake).
    pub holding_brake_nm: f64,
    /// From drive off until the brake grips, s (holding brakes of this size: 5–30 ms).
    pub brake_engage_s: f64,
}

impl PowerOffBraking {
    /// Nothing holds the axis: windings open, no brake (a bare prototype; the thesis's
    /// backdrivability was measured so).
    pub const NONE: PowerOffBraking = PowerOffBraking {
        dynamic_braking_nm_s_per_rad: 0.0,
        holding_brake_nm: 0.0,
        brake_engage_s: 0.0,
    };

    /// Whether a holding brake is fitted.
    pub fn has_holding_brake(&self) -> bool {
        self.holding_brake_nm > 0.0
    }
}

/// Joint-side damping of `motors` shorted motors of motor constant `km_nm_per_sqrt_w`
/// (`k_t/√R`, N·m/√W) behind a reduction `gear_ratio`: `motors · N² · k_m²`, N·m·s/rad.
pub const fn dynamic_braking_nm_s_per_rad(
    motors: f64,
    km_nm_per_sqrt_w: f64,
    gear_ratio: f64,
) -> f64 {
    motors * gear_ratio * gear_ratio * km_nm_per_sqrt_w * km_nm_per_sqrt_w
}

/// The power-off braking of the motor on DoF `dof_index` of `model` (`NONE` where no motor).
pub fn power_off_braking(model: DeviceModel, dof_index: usize) -> PowerOffBraking {
    let actuators: &[ActuatorLimit] = match model {
        DeviceModel::AssistOnArm => &ASSISTON_ACTUATORS,
        DeviceModel::Overconstrained5Dof => &OC5_ACTUATORS,
    };
    actuators
        .iter()
        .find(|a| a.dof_index == dof_index)
        .map_or(PowerOffBraking::NONE, |a| a.power_off)
}

/// Motor constant of the 200 W brushed DC motors (3RRP, elbow, the 5-DoF device's), N·m/√W:
/// assumed 0.09 (catalogue motors of this size: 0.07–0.12).
const KM_200W: f64 = 0.09;
/// Motor constant of the 250 W abduction motor, N·m/√W (assumed 0.1).
const KM_250W: f64 = 0.1;
/// Motor constant of each 150 W internal/external rotation motor, N·m/√W (assumed 0.055).
const KM_150W: f64 = 0.055;
/// Brakes grip this long after the drive goes off, s (assumed 10 ms: permanent-magnet
/// holding brakes of this size engage in 5–15 ms).
const BRAKE_ENGAGE_S: f64 = 0.01;

/// Safety and actuation limits (serialised under `"limits"` of `GET /devices/{id}`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Limits {
    /// Nominal control rate, Hz (000 §3: "control above 1 kHz").
    pub control_rate_hz: f64,
    /// Per-motor limits.
    pub actuators: &'static [ActuatorLimit],
    /// Supervisor limit on the GH translation speed (3RRP), m/s; `None` without a 3RRP.
    pub max_translation_speed_m_per_s: Option<f64>,
    /// Supervisor limit on any rotational DoF speed (joints and 3RRP theta), rad/s.
    pub max_rotation_speed_rad_per_s: f64,
    /// Supervisor limit on the interaction force magnitude at the 3RRP F/T sensor, N;
    /// `None` without such a sensor.
    pub interaction_force_limit_n: Option<f64>,
    /// Supervisor limit on the interaction torque at the 3RRP F/T sensor, N·m.
    pub interaction_torque_limit_nm: Option<f64>,
    /// How far beyond a translational DoF range the supervisor tolerates before a protective
    /// stop, m (tracking error and sensor noise must not trip it).
    pub position_margin_m: f64,
    /// Same for rotational DoFs, rad.
    pub position_margin_rad: f64,
    /// Below these speeds the device counts as "at rest" (Reset is allowed), m/s.
    pub rest_speed_m_per_s: f64,
    /// Same for rotational DoFs, rad/s.
    pub rest_speed_rad_per_s: f64,
}

/// Nominal dynamics the controllers use for gain design and gravity feed-forward.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct NominalDynamics {
    /// Apparent task-space inertia of the 3RRP at home (x kg, z kg, theta kg·m²;
    /// 000 Table 4.7: 2 kg, 1.8 kg, 0.1 kg·m² up to the internal/external module).
    pub rrp3_task_inertia: Option<[f64; 3]>,
    /// Weight of the 3RRP moving end effector that gravity pulls along −z, N (assumed 0.7 kg).
    pub rrp3_gravity_load_n: Option<f64>,
    /// Joint-side inertia of each actuated joint held in joint space, kg·m² (index = DoF).
    pub joint_inertia_kgm2: [f64; 16],
}

/// Everything static about one device.
#[derive(Debug, Clone)]
pub struct DeviceDescription {
    /// Which model this is.
    pub model: DeviceModel,
    /// DoFs, in Sample-array order.
    pub dofs: &'static [DofSpec],
    /// Force/torque channels, in Sample-array order.
    pub force_channels: &'static [ForceChannelSpec],
    /// Kinematic parameters.
    pub geometry: Geometry,
    /// Actuation and safety limits.
    pub limits: Limits,
    /// Nominal dynamics used by the controllers.
    pub dynamics: NominalDynamics,
    /// Home value of every DoF (index = `dofs`), in the DoF's unit.
    pub home: &'static [f64],
    /// Whether a passive exercise may ask the patient to relax: the device carries a relaxed
    /// arm's whole weight through the exercise and through a protective stop. False asks the
    /// patient to keep their arm light (hold it) instead.
    pub carries_a_relaxed_arm: bool,
}

const fn deg(d: f64) -> f64 {
    d * core::f64::consts::PI / 180.0
}

const PI: f64 = core::f64::consts::PI;

/// AssistOn-Arm DoF indices (positions in the Sample arrays).
pub mod assiston {
    /// `abduction_rad`
    pub const ABDUCTION: usize = 0;
    /// `slider_m`
    pub const SLIDER: usize = 1;
    /// `gh_x_m`
    pub const GH_X: usize = 2;
    /// `gh_z_m`
    pub const GH_Z: usize = 3;
    /// `flexion_rad` (3RRP theta)
    pub const FLEXION: usize = 4;
    /// `rrp_q1_rad`
    pub const Q1: usize = 5;
    /// `rrp_q2_rad`
    pub const Q2: usize = 6;
    /// `rrp_q3_rad`
    pub const Q3: usize = 7;
    /// `ie_rotation_rad`
    pub const IE_ROTATION: usize = 8;
    /// `elbow_rad`
    pub const ELBOW: usize = 9;
    /// `elbow_y_m`
    pub const ELBOW_Y: usize = 10;
    /// `elbow_z_m`
    pub const ELBOW_Z: usize = 11;
    /// `pronation_rad`
    pub const PRONATION: usize = 12;
    /// `wrist_flexion_rad`
    pub const WRIST_FLEXION: usize = 13;
    /// `wrist_deviation_rad`
    pub const WRIST_DEVIATION: usize = 14;
    /// Number of DoFs.
    pub const DOF_COUNT: usize = 15;
    /// DoFs the runtime derives from other channels by kinematics (3RRP forward kinematics);
    /// their hardware channels carry nothing.
    pub const DERIVED: [usize; 3] = [GH_X, GH_Z, FLEXION];
    /// Force channel indices.
    pub const EE_FX: usize = 0;
    /// `ee_fz_n`
    pub const EE_FZ: usize = 1;
    /// `ee_ty_nm`
    pub const EE_TY: usize = 2;
    /// `motor_q1_nm` (then q2, q3)
    pub const MOTOR_Q1: usize = 3;
    /// `handle_pronation_nm`: the hand's torque on the handle about the forearm axis (then
    /// `handle_wrist_flexion_nm`, `handle_wrist_deviation_nm`).
    pub const HANDLE_PRONATION: usize = 6;
}

/// Nominal figures the simulator and the controllers share: the simulator's default
/// parameters read them from here, the controllers' gain design and gravity feed-forward use
/// them, so the two cannot drift apart.
pub mod nominal {
    /// Rotor inertia of every motor, kg·m² (200 W brushed DC: 1.4e-5).
    pub const ROTOR_INERTIA_KGM2: f64 = 1.4e-5;

    /// Reduction of each 3RRP arm (000 Table 4.6: two-level capstan 1:27.5).
    pub const RRP3_GEAR_RATIO: f64 = 27.5;
    /// Joint-side inertia of one 3RRP arm with its capstan ring, kg·m² (assumed 0.019).
    pub const RRP3_LINK_INERTIA_KGM2: f64 = 0.019;
    /// Task-space inertia of the 3RRP alone at home, `(x kg, z kg, theta kg·m²)` (000 Table 4.7).
    pub const RRP3_TASK_INERTIA: [f64; 3] = [2.0, 1.8, 0.1];
    /// Task-space inertia of the assembled AssistOn-Arm (with the internal/external rotation,
    /// elbow and wrist modules), `(x kg, z kg, theta kg·m²)`: 000 §4.3, "maximum task space
    /// inertia ... reach 6.5 kg (vertical), 4.8 kg (horizontal) and 1.3 kg·m² (rotation)".
    pub const ASSEMBLED_TASK_INERTIA: [f64; 3] = [4.8, 6.5, 1.3];
    /// Mass of the 3RRP's moving end effector whose weight the gravity feed-forward cancels
    /// along +z, kg (the simulator's gravity load).
    pub const RRP3_GRAVITY_MASS_KG: f64 = 0.7;

    /// Reduction of each 5-DoF drive (assumed 1:50: 001 prints no actuator data).
    pub const OC5_GEAR_RATIO: f64 = 50.0;
    /// Joint-side link inertia of each 5-DoF joint, kg·m² (assumed).
    pub const OC5_LINK_INERTIA_KGM2: f64 = 0.015;
    /// Joint-side inertia used by the controllers' gain design for each 5-DoF DoF, kg·m²
    /// (= 0.05: reflected rotor 0.035 + link 0.015).
    pub const OC5_JOINT_INERTIA_KGM2: f64 =
        OC5_GEAR_RATIO * OC5_GEAR_RATIO * ROTOR_INERTIA_KGM2 + OC5_LINK_INERTIA_KGM2;

    /// Gravity acceleration, m/s².
    pub const G_M_PER_S2: f64 = 9.81;

    // Calibrated friction of the assembled AssistOn-Arm: the simulator's plant uses these
    // figures and the controllers' device compensation (`actuation::compensation`) models
    // them, so the model the twin validates is the one a patient gets. On a real device they
    // are what the backdrivability and joint-sine characterizations identify.

    /// Coulomb friction of each 3RRP arm joint, N·m (000 Table 4.8: rotation 2.56 N·m = 3 c).
    pub const RRP3_ARM_COULOMB_NM: f64 = 2.56 / 3.0;
    /// Coulomb friction of each 3RRP slider, N (000 Table 4.8: horizontal 10.67 N =
    /// (√3/l) c + 2 f).
    pub const RRP3_SLIDER_COULOMB_N: f64 = 1.64;
    /// Viscous friction of each 3RRP arm joint, N·m·s/rad (assumed).
    pub const RRP3_ARM_VISCOUS_NM_S_PER_RAD: f64 = 0.05;
    /// Abduction drive: inertia at the joint (motor reflected + 3RRP and distal modules about
    /// the vertical axis), kg·m², moving (kinetic) Coulomb friction, N·m (fitted to 000
    /// Fig. 5.1), viscous friction, N·m·s/rad.
    pub const ABDUCTION_INERTIA_KGM2: f64 = 0.5;
    /// See [`ABDUCTION_INERTIA_KGM2`].
    pub const ABDUCTION_KINETIC_NM: f64 = 4.6;
    /// See [`ABDUCTION_INERTIA_KGM2`].
    pub const ABDUCTION_VISCOUS_NM_S_PER_RAD: f64 = 0.2;
    /// Internal/external rotation drive: link inertia, kg·m² (fitted to 000 Fig. 5.3), the
    /// two rotors reflected through 1:25 add 8.1e-3; kinetic Coulomb, N·m; viscous, N·m·s/rad.
    pub const IE_LINK_INERTIA_KGM2: f64 = 0.024;
    /// See [`IE_LINK_INERTIA_KGM2`].
    pub const IE_KINETIC_NM: f64 = 0.35;
    /// See [`IE_LINK_INERTIA_KGM2`].
    pub const IE_VISCOUS_NM_S_PER_RAD: f64 = 0.02;
    /// Elbow drive (harmonic drive 1:50 + Bowden cable): kinetic Coulomb on the motor side and
    /// on the joint side, N·m (000 Table 4.8 breakaway 3.32 N·m in total, kinetic 80 %).
    pub const ELBOW_MOTOR_KINETIC_NM: f64 = 0.9;
    /// See [`ELBOW_MOTOR_KINETIC_NM`].
    pub const ELBOW_JOINT_KINETIC_NM: f64 = 1.76;
    /// Viscous friction on each side of the elbow cable, N·m·s/rad (assumed).
    pub const ELBOW_VISCOUS_NM_S_PER_RAD: f64 = 0.05;
    /// Elbow link inertia, kg·m² (assumed; the motor side adds 50² × 1.4e-5 = 0.035).
    pub const ELBOW_LINK_INERTIA_KGM2: f64 = 0.015;
    /// Elbow backlash (dead band of the cable and harmonic drive), rad (assumed 0.75°).
    pub const ELBOW_BACKLASH_RAD: f64 = 0.75 * core::f64::consts::PI / 180.0;
    /// Elbow Bowden-cable stiffness, N·m/rad (assumed).
    pub const ELBOW_CABLE_STIFFNESS_NM_PER_RAD: f64 = 2000.0;
    /// 5-DoF device: Coulomb and viscous friction per actuated joint, N·m and N·m·s/rad
    /// (assumed: 001 prints no drive data).
    pub const OC5_COULOMB_NM: f64 = 0.3;
    /// See [`OC5_COULOMB_NM`].
    pub const OC5_VISCOUS_NM_S_PER_RAD: f64 = 0.05;
}

/// 3RRP actuator (000 Table 4.6, 2nd prototype): 3 × 200 W DC, two-level capstan 1:27.5;
/// 36.4 N·m continuous / 638 N·m peak for the rotation, which at home is the sum of the three
/// joint torques (theta row of J is (1/3,1/3,1/3) ⇒ tau_theta = sum tau_i), so per joint 1/3.
const RRP_GEAR: f64 = nominal::RRP3_GEAR_RATIO;
/// 2000 counts/rev after quadrature decoding on the motor shaft, as the brief states (4 × 2000
/// edges per motor rev), times the reduction.
const RRP_COUNTS: f64 = 4.0 * 2000.0 * RRP_GEAR;
/// Each 3RRP motor: shorted windings and a spring-applied brake of 0.5 N·m on the shaft
/// (assumed; 13.75 N·m per arm joint, about 40 N·m on the rotation with all three gripping:
/// four times the arm's and the device's uncompensated weight at 90° flexion).
const RRP_POWER_OFF: PowerOffBraking = PowerOffBraking {
    dynamic_braking_nm_s_per_rad: dynamic_braking_nm_s_per_rad(1.0, KM_200W, RRP_GEAR),
    holding_brake_nm: 0.5 * RRP_GEAR,
    brake_engage_s: BRAKE_ENGAGE_S,
};

static ASSISTON_DOFS: [DofSpec; 15] = [
    // Alpha_1 rotates the 3RRP plane of elevation about the vertical axis: zero in the
    // sagittal plane (kinematics::arm, the patient model and the 5-DoF device agree),
    // horizontal abduction (+) / adduction (−). 000 Table 4.1 gives 30° abduction / 140°
    // adduction for human and device measured from the frontal plane: −50°..+120° here.
    DofSpec {
        name: "abduction_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-50.0),
        max: deg(120.0),
    },
    // Passive slider d_1; stroke not printed in 000 — assumed ±60 mm.
    DofSpec {
        name: "slider_m",
        kind: DofKind::Measured,
        unit: "m",
        min: -0.06,
        max: 0.06,
    },
    // GH translations: human ∩ device (000 Table 4.1): protraction/retraction 25/25 mm,
    // elevation/depression 30/50 mm; the device disc (±120 mm) is wider on every side.
    DofSpec {
        name: "gh_x_m",
        kind: DofKind::Actuated,
        unit: "m",
        min: -0.025,
        max: 0.025,
    },
    DofSpec {
        name: "gh_z_m",
        kind: DofKind::Actuated,
        unit: "m",
        min: -0.050,
        max: 0.030,
    },
    // Sagittal flexion (+) 180° / extension 50° human ∩ 3RRP rotation ±150° (000 §3.1.1).
    DofSpec {
        name: "flexion_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-50.0),
        max: deg(150.0),
    },
    // Arm angles: the whole reporting branch home ± 180° (kinematics.md §1); the task-space
    // limits above are what restrict motion.
    DofSpec {
        name: "rrp_q1_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: HOME_Q_RAD[0] - PI,
        max: HOME_Q_RAD[0] + PI,
    },
    DofSpec {
        name: "rrp_q2_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: HOME_Q_RAD[1] - PI,
        max: HOME_Q_RAD[1] + PI,
    },
    DofSpec {
        name: "rrp_q3_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: HOME_Q_RAD[2] - PI,
        max: HOME_Q_RAD[2] + PI,
    },
    // Internal/external rotation: not in the range tables; 000 Ch. 5 drives it with a 90°
    // amplitude sine, so ±90° is assumed.
    DofSpec {
        name: "ie_rotation_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-90.0),
        max: deg(90.0),
    },
    // Elbow flexion 146° human ∩ 170° device, extension 0° (000 Table 4.2).
    DofSpec {
        name: "elbow_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: 0.0,
        max: deg(146.0),
    },
    // Schmidt coupling translations: circle of 48 mm diameter (000 §3.1.1) ⇒ ±24 mm per axis.
    DofSpec {
        name: "elbow_y_m",
        kind: DofKind::Measured,
        unit: "m",
        min: -0.024,
        max: 0.024,
    },
    DofSpec {
        name: "elbow_z_m",
        kind: DofKind::Measured,
        unit: "m",
        min: -0.024,
        max: 0.024,
    },
    // Pronation (+) 80° / supination 90° human ∩ 60°/60° device (000 Table 4.2).
    DofSpec {
        name: "pronation_rad",
        kind: DofKind::Measured,
        unit: "rad",
        min: deg(-60.0),
        max: deg(60.0),
    },
    // Wrist flexion (+) 54° / extension 60° human ∩ 60°/60° device.
    DofSpec {
        name: "wrist_flexion_rad",
        kind: DofKind::Measured,
        unit: "rad",
        min: deg(-60.0),
        max: deg(54.0),
    },
    // Ulnar (+) 40° / radial 17° deviation human ∩ 60°/60° device.
    DofSpec {
        name: "wrist_deviation_rad",
        kind: DofKind::Measured,
        unit: "rad",
        min: deg(-17.0),
        max: deg(40.0),
    },
];

static ASSISTON_HOME: [f64; 15] = [
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
    HOME_Q_RAD[0],
    HOME_Q_RAD[1],
    HOME_Q_RAD[2],
    0.0,
    deg(90.0),
    0.0,
    0.0,
    0.0,
    0.0,
    0.0,
];

static ASSISTON_FORCES: [ForceChannelSpec; 9] = [
    ForceChannelSpec {
        name: "ee_fx_n",
        unit: "n",
        full_scale: RRP3_FT_FULL_SCALE_N,
        resolution: FT_RESOLUTION_N,
    },
    ForceChannelSpec {
        name: "ee_fz_n",
        unit: "n",
        full_scale: RRP3_FT_FULL_SCALE_N,
        resolution: FT_RESOLUTION_N,
    },
    ForceChannelSpec {
        name: "ee_ty_nm",
        unit: "nm",
        full_scale: RRP3_FT_FULL_SCALE_NM,
        resolution: FT_RESOLUTION_NM,
    },
    ForceChannelSpec {
        name: "motor_q1_nm",
        unit: "nm",
        full_scale: 638.0 / 3.0,
        resolution: drive_torque_resolution(638.0 / 3.0),
    },
    ForceChannelSpec {
        name: "motor_q2_nm",
        unit: "nm",
        full_scale: 638.0 / 3.0,
        resolution: drive_torque_resolution(638.0 / 3.0),
    },
    ForceChannelSpec {
        name: "motor_q3_nm",
        unit: "nm",
        full_scale: 638.0 / 3.0,
        resolution: drive_torque_resolution(638.0 / 3.0),
    },
    // Torque sensor in the handle (000 §3: force/torque sensing at the 3RRP end effector and
    // the handle): what the hand applies about the forearm–wrist module's axes.
    ForceChannelSpec {
        name: "handle_pronation_nm",
        unit: "nm",
        full_scale: HANDLE_FULL_SCALE_NM,
        resolution: FT_RESOLUTION_NM,
    },
    ForceChannelSpec {
        name: "handle_wrist_flexion_nm",
        unit: "nm",
        full_scale: HANDLE_FULL_SCALE_NM,
        resolution: FT_RESOLUTION_NM,
    },
    ForceChannelSpec {
        name: "handle_wrist_deviation_nm",
        unit: "nm",
        full_scale: HANDLE_FULL_SCALE_NM,
        resolution: FT_RESOLUTION_NM,
    },
];

static ASSISTON_ACTUATORS: [ActuatorLimit; 6] = [
    // 250 W DC, capstan 1:24, 11.7 / 338 N·m (000 Table 4.6).
    ActuatorLimit {
        dof: "abduction_rad",
        dof_index: 0,
        continuous_torque_nm: 11.7,
        peak_torque_nm: 338.0,
        gear_ratio: 24.0,
        encoder_counts_per_joint_rev: 4.0 * 2000.0 * 24.0,
        power_off: PowerOffBraking {
            dynamic_braking_nm_s_per_rad: dynamic_braking_nm_s_per_rad(1.0, KM_250W, 24.0),
            // Assumed: 1 N·m on the motor shaft (24 N·m joint side), twice the arm's largest
            // horizontal-abduction load.
            holding_brake_nm: 24.0,
            brake_engage_s: BRAKE_ENGAGE_S,
        },
    },
    ActuatorLimit {
        dof: "rrp_q1_rad",
        dof_index: 5,
        continuous_torque_nm: 36.4 / 3.0,
        peak_torque_nm: 638.0 / 3.0,
        gear_ratio: RRP_GEAR,
        encoder_counts_per_joint_rev: RRP_COUNTS,
        power_off: RRP_POWER_OFF,
    },
    ActuatorLimit {
        dof: "rrp_q2_rad",
        dof_index: 6,
        continuous_torque_nm: 36.4 / 3.0,
        peak_torque_nm: 638.0 / 3.0,
        gear_ratio: RRP_GEAR,
        encoder_counts_per_joint_rev: RRP_COUNTS,
        power_off: RRP_POWER_OFF,
    },
    ActuatorLimit {
        dof: "rrp_q3_rad",
        dof_index: 7,
        continuous_torque_nm: 36.4 / 3.0,
        peak_torque_nm: 638.0 / 3.0,
        gear_ratio: RRP_GEAR,
        encoder_counts_per_joint_rev: RRP_COUNTS,
        power_off: RRP_POWER_OFF,
    },
    // 2 × 150 W DC, capstan 1:25, 9.2 / 100 N·m.
    ActuatorLimit {
        dof: "ie_rotation_rad",
        dof_index: 8,
        continuous_torque_nm: 9.2,
        peak_torque_nm: 100.0,
        gear_ratio: 25.0,
        encoder_counts_per_joint_rev: 4.0 * 2000.0 * 25.0,
        power_off: PowerOffBraking {
            dynamic_braking_nm_s_per_rad: dynamic_braking_nm_s_per_rad(2.0, KM_150W, 25.0),
            // Assumed: 0.1 N·m on each motor shaft (5 N·m joint side): the forearm's weight
            // about the humerus is at most ~2.5 N·m.
            holding_brake_nm: 5.0,
            brake_engage_s: BRAKE_ENGAGE_S,
        },
    },
    // 200 W DC + harmonic drive, Bowden 1:50, 20.3 / 676.4 N·m.
    ActuatorLimit {
        dof: "elbow_rad",
        dof_index: 9,
        continuous_torque_nm: 20.3,
        peak_torque_nm: 676.4,
        gear_ratio: 50.0,
        encoder_counts_per_joint_rev: 4.0 * 2000.0 * 50.0,
        power_off: PowerOffBraking {
            dynamic_braking_nm_s_per_rad: dynamic_braking_nm_s_per_rad(1.0, KM_200W, 50.0),
            // Assumed: 0.3 N·m on the motor shaft (15 N·m joint side, ahead of the Bowden
            // cable): the forearm and hand weigh at most ~3 N·m about the elbow.
            holding_brake_nm: 15.0,
            brake_engage_s: BRAKE_ENGAGE_S,
        },
    },
];

/// 5-DoF device DoF indices.
pub mod oc5 {
    /// `shoulder_flexion_rad`
    pub const SHOULDER_FLEXION: usize = 0;
    /// `shoulder_abduction_rad`
    pub const SHOULDER_ABDUCTION: usize = 1;
    /// `ie_rotation_rad`
    pub const IE_ROTATION: usize = 2;
    /// `elbow_rad`
    pub const ELBOW: usize = 3;
    /// `pronation_rad`
    pub const PRONATION: usize = 4;
    /// Number of DoFs.
    pub const DOF_COUNT: usize = 5;
}

static OC5_DOFS: [DofSpec; 5] = [
    // 001 §4 claims 0°..90° above the transverse plane (kinematics.md §5), but the bottom
    // manipulator's singularity measure dips near 45° (kinematics::oc5::workspace: with a 5 %
    // margin the range is −36°..43°) and the simulated mechanism becomes ill-conditioned
    // there (its drives lose the bottom platform at 46° in a 0.25 Hz sine). Exercises stay
    // within 0°..40° until the geometry is revisited.
    DofSpec {
        name: "shoulder_flexion_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: 0.0,
        max: deg(40.0),
    },
    // Horizontal abduction (+) / adduction (−) measured from the sagittal plane, the
    // mechanism's convention (kinematics::oc5::movements). The human range (000 Table 4.1:
    // 30° abduction / 140° adduction from the frontal plane) is −50°..+120° here; the
    // mechanism's usable range with the other DoFs neutral is −100°..+76° (workspace sweep,
    // default geometry). Intersection: −50°..+76°.
    DofSpec {
        name: "shoulder_abduction_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-50.0),
        max: deg(76.0),
    },
    // 90° of internal/external rotation in total (kinematics.md §5) ⇒ ±45°.
    DofSpec {
        name: "ie_rotation_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-45.0),
        max: deg(45.0),
    },
    // Human 0°..146° (000 Table 4.2) ∩ the mechanism's usable 76°..153° (workspace sweep: the
    // upper platform meets a singularity below 76° of flexion; 001 §4 claims only the 150°).
    DofSpec {
        name: "elbow_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(76.0),
        max: deg(146.0),
    },
    // Human pronation (+) 80° / supination 90° (000 Table 4.2) ∩ the mechanism's usable
    // −154°..+29° (workspace sweep).
    DofSpec {
        name: "pronation_rad",
        kind: DofKind::Actuated,
        unit: "rad",
        min: deg(-90.0),
        max: deg(29.0),
    },
];

static OC5_HOME: [f64; 5] = [deg(30.0), 0.0, 0.0, deg(90.0), 0.0];

static OC5_FORCES: [ForceChannelSpec; 5] = [
    ForceChannelSpec {
        name: "motor_shoulder_flexion_nm",
        unit: "nm",
        full_scale: 60.0,
        resolution: drive_torque_resolution(60.0),
    },
    ForceChannelSpec {
        name: "motor_shoulder_abduction_nm",
        unit: "nm",
        full_scale: 60.0,
        resolution: drive_torque_resolution(60.0),
    },
    ForceChannelSpec {
        name: "motor_ie_rotation_nm",
        unit: "nm",
        full_scale: 60.0,
        resolution: drive_torque_resolution(60.0),
    },
    ForceChannelSpec {
        name: "motor_elbow_nm",
        unit: "nm",
        full_scale: 60.0,
        resolution: drive_torque_resolution(60.0),
    },
    ForceChannelSpec {
        name: "motor_pronation_nm",
        unit: "nm",
        full_scale: 60.0,
        resolution: drive_torque_resolution(60.0),
    },
];

/// Stand-in drive of the 5-DoF device: 001 prints no actuator data, so every joint is assumed
/// to be a 200 W DC motor with a 1:50 reduction, 20 N·m continuous / 60 N·m peak joint-side.
const OC5_GEAR: f64 = nominal::OC5_GEAR_RATIO;
const OC5_COUNTS: f64 = 4.0 * 2000.0 * OC5_GEAR;
/// Every 5-DoF motor: shorted windings and a spring-applied brake of 2 N·m on the shaft
/// (assumed; 100 N·m joint side). Sized for the mechanism, not the arm: near home the
/// mechanism reaches the elbow and the forearm through a speed-up (entries of `J_a^{-T}` up to
/// 39 at elbow 90°), so the weight of a relaxed forearm needs 40–90 N·m at two motors to be
/// held (`tests/safe_stops.rs`); a 0.3 N·m brake let it slip at 60°/s.
const OC5_POWER_OFF: PowerOffBraking = PowerOffBraking {
    dynamic_braking_nm_s_per_rad: dynamic_braking_nm_s_per_rad(1.0, KM_200W, OC5_GEAR),
    holding_brake_nm: 2.0 * OC5_GEAR,
    brake_engage_s: 0.005,
};

static OC5_ACTUATORS: [ActuatorLimit; 5] = [
    ActuatorLimit {
        dof: "shoulder_flexion_rad",
        dof_index: 0,
        continuous_torque_nm: 20.0,
        peak_torque_nm: 60.0,
        gear_ratio: OC5_GEAR,
        encoder_counts_per_joint_rev: OC5_COUNTS,
        power_off: OC5_POWER_OFF,
    },
    ActuatorLimit {
        dof: "shoulder_abduction_rad",
        dof_index: 1,
        continuous_torque_nm: 20.0,
        peak_torque_nm: 60.0,
        gear_ratio: OC5_GEAR,
        encoder_counts_per_joint_rev: OC5_COUNTS,
        power_off: OC5_POWER_OFF,
    },
    ActuatorLimit {
        dof: "ie_rotation_rad",
        dof_index: 2,
        continuous_torque_nm: 20.0,
        peak_torque_nm: 60.0,
        gear_ratio: OC5_GEAR,
        encoder_counts_per_joint_rev: OC5_COUNTS,
        power_off: OC5_POWER_OFF,
    },
    ActuatorLimit {
        dof: "elbow_rad",
        dof_index: 3,
        continuous_torque_nm: 20.0,
        peak_torque_nm: 60.0,
        gear_ratio: OC5_GEAR,
        encoder_counts_per_joint_rev: OC5_COUNTS,
        power_off: OC5_POWER_OFF,
    },
    ActuatorLimit {
        dof: "pronation_rad",
        dof_index: 4,
        continuous_torque_nm: 20.0,
        peak_torque_nm: 60.0,
        gear_ratio: OC5_GEAR,
        encoder_counts_per_joint_rev: OC5_COUNTS,
        power_off: OC5_POWER_OFF,
    },
];

impl DeviceDescription {
    /// The description of `model` with its default geometry.
    pub fn for_model(model: DeviceModel) -> Self {
        match model {
            DeviceModel::AssistOnArm => {
                let mut joint_inertia_kgm2 = [0.0; 16];
                // Assumed joint-side inertias of the joints held in joint space (not printed in
                // 000; only used for gain design).
                joint_inertia_kgm2[assiston::ABDUCTION] = 0.5;
                joint_inertia_kgm2[assiston::IE_ROTATION] = 0.05;
                joint_inertia_kgm2[assiston::ELBOW] = 0.05;
                Self {
                    model,
                    dofs: &ASSISTON_DOFS,
                    force_channels: model.force_channels(),
                    geometry: Geometry {
                        rrp3: Some(Rrp3Geometry::default()),
                        oc5: None,
                        schmidt: Some(SchmidtGeometry::default()),
                        arm: Some(ArmGeometry::default()),
                    },
                    limits: Limits {
                        control_rate_hz: 1000.0,
                        actuators: &ASSISTON_ACTUATORS,
                        // GH mobilisation peaks at 0.1 m/s (exercise cap); 3× margin.
                        max_translation_speed_m_per_s: Some(0.3),
                        // 100° sine at 0.25 Hz peaks near 0.8 rad/s (000 Ch. 5); 3 rad/s margin.
                        max_rotation_speed_rad_per_s: 3.0,
                        // Healthy maximum GH forces are 115–134 N (000 Table 4.4): stop at half.
                        interaction_force_limit_n: Some(60.0),
                        // Healthy shoulder flexion maximum 27 N·m: stop at about half.
                        interaction_torque_limit_nm: Some(15.0),
                        position_margin_m: 0.005,
                        position_margin_rad: deg(5.0),
                        rest_speed_m_per_s: 0.005,
                        rest_speed_rad_per_s: 0.05,
                    },
                    dynamics: NominalDynamics {
                        rrp3_task_inertia: Some(nominal::ASSEMBLED_TASK_INERTIA),
                        rrp3_gravity_load_n: Some(
                            nominal::RRP3_GRAVITY_MASS_KG * nominal::G_M_PER_S2,
                        ),
                        joint_inertia_kgm2,
                    },
                    home: &ASSISTON_HOME,
                    carries_a_relaxed_arm: true,
                }
            }
            DeviceModel::Overconstrained5Dof => {
                let mut joint_inertia_kgm2 = [0.0; 16];
                for j in joint_inertia_kgm2.iter_mut().take(oc5::DOF_COUNT) {
                    *j = nominal::OC5_JOINT_INERTIA_KGM2;
                }
                Self {
                    model,
                    dofs: &OC5_DOFS,
                    force_channels: model.force_channels(),
                    geometry: Geometry {
                        rrp3: None,
                        oc5: Some(Oc5Geometry::default()),
                        schmidt: None,
                        arm: None,
                    },
                    limits: Limits {
                        control_rate_hz: 1000.0,
                        actuators: &OC5_ACTUATORS,
                        max_translation_speed_m_per_s: None,
                        max_rotation_speed_rad_per_s: 3.0,
                        interaction_force_limit_n: None,
                        interaction_torque_limit_nm: None,
                        position_margin_m: 0.005,
                        position_margin_rad: deg(5.0),
                        rest_speed_m_per_s: 0.005,
                        rest_speed_rad_per_s: 0.05,
                    },
                    dynamics: NominalDynamics {
                        rrp3_task_inertia: None,
                        rrp3_gravity_load_n: None,
                        joint_inertia_kgm2,
                    },
                    home: &OC5_HOME,
                    // Not yet (issue 16's 5-DoF item): with a relaxed healthy arm its drives
                    // saturate in a protective hold (the elbow snaps at 74 °/s as the catch
                    // ends; 2 °/s with the patient holding) and a shoulder flexion near its
                    // lower limit sags out of range.
                    carries_a_relaxed_arm: false,
                }
            }
        }
    }

    /// Index of the DoF called `name`.
    pub fn dof_index(&self, name: &str) -> Option<usize> {
        self.dofs.iter().position(|d| d.name == name)
    }

    /// Index of the force channel called `name`.
    pub fn force_index(&self, name: &str) -> Option<usize> {
        self.force_channels.iter().position(|f| f.name == name)
    }

    /// Whether DoF `index` is computed by the runtime from other channels (its hardware channel
    /// carries nothing).
    pub fn is_derived(&self, index: usize) -> bool {
        match self.model {
            DeviceModel::AssistOnArm => assiston::DERIVED.contains(&index),
            DeviceModel::Overconstrained5Dof => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for m in DeviceModel::ALL {
            assert_eq!(DeviceModel::parse(m.as_str()), Some(m));
        }
        assert_eq!(DeviceModel::parse("nope"), None);
    }

    #[test]
    fn assiston_dof_order_is_the_contract() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let names: Vec<_> = d.dofs.iter().map(|d| d.name).collect();
        assert_eq!(
            names,
            [
                "abduction_rad",
                "slider_m",
                "gh_x_m",
                "gh_z_m",
                "flexion_rad",
                "rrp_q1_rad",
                "rrp_q2_rad",
                "rrp_q3_rad",
                "ie_rotation_rad",
                "elbow_rad",
                "elbow_y_m",
                "elbow_z_m",
                "pronation_rad",
                "wrist_flexion_rad",
                "wrist_deviation_rad"
            ]
        );
        let measured: Vec<_> = d
            .dofs
            .iter()
            .filter(|d| d.kind == DofKind::Measured)
            .map(|d| d.name)
            .collect();
        assert_eq!(
            measured,
            [
                "slider_m",
                "elbow_y_m",
                "elbow_z_m",
                "pronation_rad",
                "wrist_flexion_rad",
                "wrist_deviation_rad"
            ]
        );
        assert_eq!(d.dof_index("gh_z_m"), Some(assiston::GH_Z));
        assert_eq!(d.home.len(), d.dofs.len());
        for (spec, home) in d.dofs.iter().zip(d.home) {
            assert!(
                spec.min <= *home && *home <= spec.max,
                "{} home {home}",
                spec.name
            );
            assert!(spec.name.ends_with(&format!("_{}", spec.unit)));
        }
    }

    #[test]
    fn oc5_is_all_actuated() {
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        assert_eq!(d.dofs.len(), 5);
        assert!(d.dofs.iter().all(|s| s.kind == DofKind::Actuated));
        assert_eq!(d.force_channels.len(), 5);
        assert_eq!(d.force_index("motor_elbow_nm"), Some(oc5::ELBOW));
        for a in d.limits.actuators {
            assert_eq!(d.dofs[a.dof_index].name, a.dof);
        }
    }

    #[test]
    fn geometry_and_limits_serialise_as_the_contract_says() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let g = serde_json::to_value(d.geometry).unwrap();
        assert_eq!(
            g["rrp3"]["arm_lengths_m"],
            serde_json::json!([0.2, 0.2, 0.2])
        );
        assert!(g.get("oc5").is_none());
        let l = serde_json::to_value(d.limits).unwrap();
        assert_eq!(l["actuators"][1]["dof"], "rrp_q1_rad");
        assert!(l["interaction_force_limit_n"].is_number());
        let o = serde_json::to_value(
            DeviceDescription::for_model(DeviceModel::Overconstrained5Dof).geometry,
        )
        .unwrap();
        assert!(o.get("rrp3").is_none());
        assert!(o["oc5"]["bottom_kappa_rad"].is_array());
    }

    #[test]
    fn rrp_continuous_torque_per_joint() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let q1 = d
            .limits
            .actuators
            .iter()
            .find(|a| a.dof == "rrp_q1_rad")
            .unwrap();
        approx::assert_abs_diff_eq!(q1.continuous_torque_nm, 12.1333, epsilon = 1e-3);
        approx::assert_abs_diff_eq!(q1.encoder_counts_per_joint_rev, 220_000.0, epsilon = 1e-9);
        for a in d.limits.actuators {
            assert_eq!(d.dofs[a.dof_index].name, a.dof);
        }
    }
}
