//! The 3RRP shoulder module of the simulated AssistOn-Arm ([`super::AssistOnArmSim`] composes it
//! with the other joints).
//!
//! 3RRP physics, integrated in task space `X = (x, z, theta)`:
//!
//! * inertia `M(X) = M_platform + J⁻ᵀ I_joint J⁻¹` with `I_joint = N² I_rotor + I_link` per arm;
//!   the platform terms are chosen so that `M(home) = diag(2 kg, 1.8 kg, 0.1 kg·m²)`, the task
//!   inertia measured up to the internal/external module (000 Table 4.7);
//! * joint torques (motor, after saturation at the peak torque, and viscous friction) map to task
//!   forces by `J⁻ᵀ`; gravity acts on the moving end effector along −z;
//! * **Coulomb friction** on the three arm joints and on the three prismatic joints (the RP
//!   pairs sliding along the prongs), treated implicitly as bounded impulses solved by
//!   projected Gauss–Seidel each substep: the mechanism truly sticks while the load stays below
//!   the breakaway force its six friction elements can resist through the kinematics (000
//!   Table 4.8: a DoF "can be moved with" a definite force), instead of creeping under any load
//!   as a smoothed `tanh` law does;
//! * mechanical end stops (stiff spring–dampers) a little outside the workspace disc and the
//!   ±150° rotation range;
//! * Hamilton's equations in momentum form, `ṗ = F + ½ vᵀ(∂M/∂X)v`, so the configuration-dependent
//!   inertia conserves energy; symplectic (semi-implicit) Euler at ≤ 1 ms substeps;
//! * `q = IK(X)`, quantised to the motor encoders (2000 counts/rev, quadrature, × 27.5);
//!   the F/T sensor reads what the body applies on `(x, z, theta)` plus Gaussian noise;
//! * a body ([`crate::body::Body`]) adds its generalized forces on `(gh_x, gh_z, flexion)` and
//!   its (diagonal) inertia to `M(X)`; its inertia's configuration dependence is not
//!   differentiated (patients' added inertia varies slowly).

use crate::device::nominal;
use nalgebra::{Matrix3, Vector3};

use super::drive::saturate;
use crate::kinematics::KinematicsError;
use crate::kinematics::rrp3::{self, ArmTerms, Rrp3Geometry, Rrp3Joints, TaskPose};

/// Standard gravity, m/s².
pub const GRAVITY_M_PER_S2: f64 = 9.81;

/// Physical parameters of the simulated 3RRP.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rrp3PlantParams {
    /// Mechanism geometry.
    pub geometry: Rrp3Geometry,
    /// Inertia of the moving end effector in (x kg, z kg, theta kg·m²), not counting the arms.
    pub platform_inertia: [f64; 3],
    /// Motor rotor inertia, kg·m² (typical 200 W brushed DC: 1.4e-5).
    pub rotor_inertia_kgm2: f64,
    /// Reduction ratio (two-level capstan 1:27.5, 000 §3).
    pub gear_ratio: f64,
    /// Joint-side inertia of one arm with its capstan ring, kg·m² (assumed 0.019).
    pub link_inertia_kgm2: f64,
    /// Joint-side viscous friction per arm, N·m·s/rad (assumed 0.05).
    pub viscous_nm_s_per_rad: f64,
    /// Joint-side Coulomb friction per arm (capstans, arm bearings), N·m.
    pub coulomb_nm: f64,
    /// Coulomb friction of each prismatic joint (the RP pair sliding along its prong), N.
    ///
    /// Calibration (000 Table 4.8, whole assembly, "under passive gravity compensation"): at
    /// home an arm joint moves `|n_i · u| / l` rad per metre of end-effector travel along `u`
    /// and `1` rad per radian of rotation, a slider `|d_i · u|` m per metre and not at all under
    /// rotation. The breakaway forces are therefore `F_x = (√3/l) c + 2 f`,
    /// `F_z = (2/l) c + √3 f`, `T_theta = 3 c`. Rotation fixes `c = 2.56 / 3 = 0.853 N·m`;
    /// horizontal then fixes `f = (10.67 − 8.66 c) / 2 = 1.64 N`, and vertical follows:
    /// 11.4 N against the measured 10.02 N (+13 %: with identical arms and sliders the
    /// mechanism's symmetry ties `F_z` to `F_x` and `T_theta`). Without slider friction
    /// `F_x / T_theta` would be fixed at `√3/(3 l) = 2.9 m⁻¹`; every table of 000 (4.5, 4.7,
    /// 4.8) shows 3.6–4.7 m⁻¹. The 3RRP alone (Table 4.7: 4.3 N, 3.4 N, 0.923 N·m) is lighter
    /// loaded and about 2.5× less; these defaults describe the assembled device the Ch. 5
    /// experiments used.
    pub slider_coulomb_n: f64,
    /// Mass of the end effector that gravity pulls along −z, kg (assumed 0.7).
    pub gravity_mass_kg: f64,
    /// Joint-side torque at which the drives saturate, N·m (peak 638 N·m / 3).
    pub peak_torque_nm: f64,
    /// Encoder counts per joint revolution (4 × 2000 × 27.5).
    pub counts_per_rev: f64,
    /// Standard deviation of the F/T sensor force noise, N (0.1 N precision, device-facts).
    pub force_noise_n: f64,
    /// Standard deviation of the F/T sensor torque noise, N·m (0.00265 N·m).
    pub torque_noise_nm: f64,
    /// Radius at which the translational end stop engages, m.
    pub end_stop_radius_m: f64,
    /// End-stop stiffness, N/m.
    pub end_stop_stiffness_n_per_m: f64,
    /// End-stop damping, N·s/m.
    pub end_stop_damping_n_s_per_m: f64,
    /// |theta| at which the rotational end stop engages, rad.
    pub theta_stop_rad: f64,
    /// Rotational end-stop stiffness, N·m/rad.
    pub theta_stop_stiffness_nm_per_rad: f64,
    /// Rotational end-stop damping, N·m·s/rad.
    pub theta_stop_damping_nm_s_per_rad: f64,
    /// What holds each arm joint while the drives are off (the device description's, per
    /// motor): shorted windings and the shaft brake.
    pub power_off: crate::device::PowerOffBraking,
}

impl Default for Rrp3PlantParams {
    fn default() -> Self {
        let geometry = Rrp3Geometry::default();
        let rotor_inertia_kgm2 = nominal::ROTOR_INERTIA_KGM2;
        let gear_ratio = nominal::RRP3_GEAR_RATIO;
        let link_inertia_kgm2 = nominal::RRP3_LINK_INERTIA_KGM2;
        let joint = gear_ratio * gear_ratio * rotor_inertia_kgm2 + link_inertia_kgm2;
        let l = geometry.arm_lengths_m[0];
        // At home J⁻¹ has rows (−n_i/l, 1) with sum n_i n_iᵀ = 1.5 I, so the arms contribute
        // 1.5 I_joint / l² to x and z and 3 I_joint to theta; the platform supplies the rest of
        // the measured task inertia (2 kg, 1.8 kg, 0.1 kg·m², 000 Table 4.7).
        let arms_translation = 1.5 * joint / (l * l);
        let arms_rotation = 3.0 * joint;
        Self {
            geometry,
            platform_inertia: [
                nominal::RRP3_TASK_INERTIA[0] - arms_translation,
                nominal::RRP3_TASK_INERTIA[1] - arms_translation,
                nominal::RRP3_TASK_INERTIA[2] - arms_rotation,
            ],
            rotor_inertia_kgm2,
            gear_ratio,
            link_inertia_kgm2,
            viscous_nm_s_per_rad: nominal::RRP3_ARM_VISCOUS_NM_S_PER_RAD,
            // Fitted to 000 Table 4.8 (see the field docs).
            coulomb_nm: nominal::RRP3_ARM_COULOMB_NM,
            slider_coulomb_n: nominal::RRP3_SLIDER_COULOMB_N,
            gravity_mass_kg: nominal::RRP3_GRAVITY_MASS_KG,
            peak_torque_nm: 638.0 / 3.0,
            counts_per_rev: 4.0 * 2000.0 * gear_ratio,
            force_noise_n: 0.1,
            torque_noise_nm: 0.00265,
            end_stop_radius_m: geometry.workspace_radius_m + 0.005,
            end_stop_stiffness_n_per_m: 2.0e4,
            end_stop_damping_n_s_per_m: 100.0,
            theta_stop_rad: geometry.theta_max_rad + 0.05,
            theta_stop_stiffness_nm_per_rad: 200.0,
            theta_stop_damping_nm_s_per_rad: 2.0,
            power_off: crate::device::power_off_braking(
                crate::device::DeviceModel::AssistOnArm,
                crate::device::assiston::Q1,
            ),
        }
    }
}

impl Rrp3PlantParams {
    /// Joint-side inertia of one arm including the reflected rotor, kg·m².
    pub fn joint_inertia_kgm2(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia_kgm2 + self.link_inertia_kgm2
    }
}

/// The 3RRP task-space plant: pose, generalized momentum and the last applied joint torques.
#[derive(Debug, Clone)]
pub(crate) struct Rrp3Plant {
    pub(crate) params: Rrp3PlantParams,
    /// Task pose (x m, z m, theta rad).
    pub(crate) pose: Vector3<f64>,
    /// Generalised momentum `(M(X) + M_body) v` (kg·m/s, kg·m/s, kg·m²/s).
    pub(crate) momentum: Vector3<f64>,
    /// Diagonal inertia the body added in the last substep (kg, kg, kg·m²).
    pub(crate) added: Vector3<f64>,
    pub(crate) applied_torque_nm: [f64; 3],
    /// Coulomb impulses of the last substep (arms N·m·s, sliders N·s): warm start.
    friction_impulse: [f64; 6],
    /// The kinematics at the last pose they were solved for ([`Rrp3Plant::kinematics_now`]).
    cached: Option<PoseKinematics>,
}

/// Everything a substep needs from the 3RRP's kinematics at one pose, solved once: the
/// substep's body state, inertia, joint torques, inertial force and friction rows all use
/// it, and so does the sensor read that follows (the pose does not change between the end
/// of a substep and the read, nor between the read and the next substep). Without it one
/// substep and read solved the inverse kinematics eight times.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PoseKinematics {
    /// The pose solved for (x m, z m, theta rad).
    pub(crate) pose: Vector3<f64>,
    /// Arm angles and slider lengths.
    pub(crate) joints: Rrp3Joints,
    /// `J⁻¹ = dq/dX`; an error where the pose is reachable but singular.
    pub(crate) j_inv: Result<Matrix3<f64>, KinematicsError>,
    /// Each arm's intermediate inverse-kinematics terms.
    arms: [ArmTerms; 3],
}

impl PoseKinematics {
    fn solve(geometry: &Rrp3Geometry, x: &Vector3<f64>) -> Result<Self, KinematicsError> {
        let (joints, arms, j_inv) =
            rrp3::inverse_with_inverse_jacobian(geometry, &TaskPose::from_vector(x))?;
        Ok(Self {
            pose: *x,
            joints,
            j_inv,
            arms,
        })
    }

    /// Whether these are the kinematics at `x` (bitwise: the same inputs give the same bits).
    fn is_at(&self, x: &Vector3<f64>) -> bool {
        (0..3).all(|k| self.pose[k].to_bits() == x[k].to_bits())
    }
}

/// Task inertia with the body's and its inverse at one pose: the substep's velocity and its
/// dynamics use the same matrix (formed and inverted once).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TaskInertia {
    /// `M(X) + M_body`.
    pub(crate) m: Matrix3<f64>,
    /// Its inverse; `None` where singular.
    pub(crate) m_inv: Option<Matrix3<f64>>,
}

impl TaskInertia {
    /// Task velocity for generalized momentum `p` (zero where the inertia is singular).
    pub(crate) fn velocity(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.m_inv.map_or(Vector3::zeros(), |mi| mi * p)
    }
}

/// Projected Gauss–Seidel sweeps per substep for the Coulomb impulses (warm-started, they
/// converge in a few; the cap bounds the cost of a stick–slip transition). 12 sweeps to a
/// relative change of 1e-6 keep every characterization figure within 0.1 % of 30 sweeps to
/// 1e-9, at about 25 % less headless-simulation time.
const FRICTION_ITERATIONS: usize = 12;

/// `K_i / √(l² − K_i²)` of arm `i` (the square kept away from 0 at the edge of reach).
#[inline]
fn normal_ratio(geometry: &Rrp3Geometry, arm: &ArmTerms, i: usize) -> f64 {
    let l = geometry.arm_lengths_m[i];
    let k = arm.k_m;
    k / (l * l - k * k).max(1e-12).sqrt()
}

/// `∂s_i/∂X` of slider `i` (kinematics.md §1: `s_i = √(l² − K_i²) − S·d_i`, `K_i = S·n_i`,
/// `∂n_i/∂θ = d_i`, `∂d_i/∂θ = −n_i`), from the inverse kinematics' terms at the pose.
#[inline]
fn slider_gradient(geometry: &Rrp3Geometry, arm: &ArmTerms, i: usize) -> Vector3<f64> {
    let (nx, nz) = (arm.sin_a, -arm.cos_a);
    let (dx, dz) = (arm.cos_a, arm.sin_a);
    let r = normal_ratio(geometry, arm, i);
    Vector3::new(-r * nx - dx, -r * nz - dz, -r * arm.sd_m + arm.k_m)
}

impl Rrp3Plant {
    pub(crate) fn new(params: Rrp3PlantParams) -> Self {
        Self {
            params,
            pose: Vector3::zeros(),
            momentum: Vector3::zeros(),
            added: Vector3::zeros(),
            applied_torque_nm: [0.0; 3],
            friction_impulse: [0.0; 6],
            cached: None,
        }
    }

    /// Arm joints and `J⁻¹` at `x`.
    pub(crate) fn kinematics(
        &self,
        x: &Vector3<f64>,
    ) -> Result<(Rrp3Joints, Matrix3<f64>), KinematicsError> {
        let k = PoseKinematics::solve(&self.params.geometry, x)?;
        Ok((k.joints, k.j_inv?))
    }

    /// The kinematics at the current pose, solved once per pose (see [`PoseKinematics`]).
    pub(crate) fn kinematics_now(&mut self) -> Result<PoseKinematics, KinematicsError> {
        if let Some(k) = self.cached
            && k.is_at(&self.pose)
        {
            return Ok(k);
        }
        let k = PoseKinematics::solve(&self.params.geometry, &self.pose)?;
        self.cached = Some(k);
        Ok(k)
    }

    /// `M(X) = M_platform + J⁻ᵀ I_joint J⁻¹` (device only).
    pub(crate) fn mass_matrix(&self, x: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let (_, j_inv) = self.kinematics(x)?;
        Ok(self.mass_from(&j_inv))
    }

    fn mass_from(&self, j_inv: &Matrix3<f64>) -> Matrix3<f64> {
        let p = &self.params;
        let platform = Matrix3::from_diagonal(&Vector3::from(p.platform_inertia));
        platform + j_inv.transpose() * j_inv * p.joint_inertia_kgm2()
    }

    /// Task velocity with body inertia `added`.
    pub(crate) fn velocity_with(&self, j_inv: &Matrix3<f64>, added: &Vector3<f64>) -> Vector3<f64> {
        self.inertia_with(j_inv, added).velocity(&self.momentum)
    }

    /// Task inertia `M(X) + M_body` and its inverse (`None` where singular).
    pub(crate) fn inertia_with(&self, j_inv: &Matrix3<f64>, added: &Vector3<f64>) -> TaskInertia {
        let m = self.mass_from(j_inv) + Matrix3::from_diagonal(added);
        TaskInertia {
            m,
            m_inv: m.try_inverse(),
        }
    }

    /// True task velocity (with the body inertia of the last substep).
    pub(crate) fn velocity(&self) -> Vector3<f64> {
        match self.kinematics(&self.pose) {
            Ok((_, j_inv)) => self.velocity_with(&j_inv, &self.added),
            Err(_) => Vector3::zeros(),
        }
    }

    /// Sets pose and velocity (momentum from the current body inertia).
    pub(crate) fn set_state(
        &mut self,
        pose: TaskPose,
        velocity: Vector3<f64>,
    ) -> Result<(), KinematicsError> {
        let v = pose.to_vector();
        let m = self.mass_matrix(&v)? + Matrix3::from_diagonal(&self.added);
        self.pose = v;
        self.momentum = m * velocity;
        Ok(())
    }

    /// Kinetic energy (with the body inertia) + gravity of the end effector + stop springs, J.
    pub(crate) fn energy_j(&self) -> f64 {
        0.5 * self.momentum.dot(&self.velocity()) + self.potential_energy_j(&self.pose)
    }

    fn potential_energy_j(&self, x: &Vector3<f64>) -> f64 {
        let p = &self.params;
        let mut e = p.gravity_mass_kg * GRAVITY_M_PER_S2 * x[1];
        let r = x[0].hypot(x[1]);
        if r > p.end_stop_radius_m {
            let d = r - p.end_stop_radius_m;
            e += 0.5 * p.end_stop_stiffness_n_per_m * d * d;
        }
        let over = x[2].abs() - p.theta_stop_rad;
        if over > 0.0 {
            e += 0.5 * p.theta_stop_stiffness_nm_per_rad * over * over;
        }
        e
    }

    /// One substep. `kin` are the kinematics at the current pose
    /// ([`Rrp3Plant::kinematics_now`]), `added` the body's diagonal inertia and `inertia` the
    /// task inertia with it ([`Rrp3Plant::inertia_with`]), `external` the task force of body
    /// and gravity residual.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn step(
        &mut self,
        h: f64,
        kin: &PoseKinematics,
        inertia: &TaskInertia,
        motor_nm: [f64; 3],
        drives: super::DriveState,
        external: &Vector3<f64>,
        added: &Vector3<f64>,
    ) -> Result<(), KinematicsError> {
        let enabled = drives == super::DriveState::On;
        let p = self.params;
        let x = self.pose;
        let j_inv = &kin.j_inv?;
        let m = inertia.m;
        self.added = *added;
        let m_inv = inertia.m_inv.ok_or(KinematicsError::Singular)?;
        let v = m_inv * self.momentum;
        let q_dot = j_inv * v;

        // Joint torques: motor (enabled, saturated at peak) + viscous friction; with the
        // drives off, the shorted windings' damping.
        let viscous = p.viscous_nm_s_per_rad
            + if enabled {
                0.0
            } else {
                p.power_off.dynamic_braking_nm_s_per_rad
            };
        let mut tau = Vector3::zeros();
        for i in 0..3 {
            let motor = saturate(motor_nm[i], enabled, p.peak_torque_nm);
            self.applied_torque_nm[i] = motor;
            tau[i] = motor - viscous * q_dot[i];
        }
        let mut force = j_inv.transpose() * tau + external;
        force[1] -= p.gravity_mass_kg * GRAVITY_M_PER_S2;
        force += self.end_stop_force(&x, &v);

        force += self.inertial_force(kin, &v, &q_dot);

        let free = m_inv * (self.momentum + force * h);
        let brake_nm = if drives == super::DriveState::Braked {
            p.power_off.holding_brake_nm
        } else {
            0.0
        };
        let v_next = self.coulomb_impulses(kin, j_inv, &m_inv, free, h, brake_nm);
        self.momentum = m * v_next;
        self.pose = x + v_next * h;
        Ok(())
    }

    /// Velocity-dependent inertial force `½ vᵀ(∂M/∂X_k)v` (Hamilton's equations in momentum
    /// form) of `M = M_platform + I_joint Σ_i r_i r_iᵀ`, `r_i` the rows of `J⁻¹`, in closed
    /// form (it was central differences of `M`, six more inverse kinematics per substep):
    ///
    /// `½ vᵀ(∂M/∂X_k)v = I_joint Σ_i q̇_i (∂r_i/∂X_k · v)`, `q̇_i = r_i · v`. With
    /// `r_i = u_i / b_i`, `u_i = (n_x, n_z, −s_i)`, `b_i = −l cos(q_i − a_i) = −√(l² − K_i²)`
    /// (kinematics.md §1, the closure matrices of `rrp3::jacobian_at`):
    ///
    /// `∂r_i/∂X_k · v = (v · ∂u_i/∂X_k − q̇_i ∂b_i/∂X_k) / b_i`, where
    /// `v · ∂u_i/∂X = (0, 0, d_i · (ẋ, ż)) − ω ∂s_i/∂X` (`∂n_i/∂θ = d_i`) and
    /// `∂b_i/∂X = (K_i/√(l² − K_i²)) ∂K_i/∂X`, `∂K_i/∂X = (n_x, n_z, S·d_i)`.
    fn inertial_force(
        &self,
        kin: &PoseKinematics,
        v: &Vector3<f64>,
        q_dot: &Vector3<f64>,
    ) -> Vector3<f64> {
        let g = &self.params.geometry;
        let mut f = Vector3::zeros();
        for i in 0..3 {
            let arm = &kin.arms[i];
            let l = g.arm_lengths_m[i];
            let b = -(l * l - arm.k_m * arm.k_m).max(1e-12).sqrt();
            let r = normal_ratio(g, arm, i);
            let ds = slider_gradient(g, arm, i);
            let qd = q_dot[i];
            let d_dot_v = arm.cos_a * v[0] + arm.sin_a * v[1];
            // (v · ∂u_i/∂X − q̇_i ∂b_i/∂X) / b_i, with n_i = (sin a, −cos a).
            let dr_v = Vector3::new(
                -v[2] * ds[0] - qd * r * arm.sin_a,
                -v[2] * ds[1] + qd * r * arm.cos_a,
                d_dot_v - v[2] * ds[2] - qd * r * arm.sd_m,
            ) / b;
            f += dr_v * qd;
        }
        f * self.params.joint_inertia_kgm2()
    }

    /// Rows `g_k` with `u_k = g_k · v` the velocity of friction element `k` at the pose of
    /// `kin`: the three arm joints (rows of `J⁻¹`, rad/s) and the three sliders (`∂s_i/∂X`,
    /// m/s).
    fn friction_rows(&self, kin: &PoseKinematics, j_inv: &Matrix3<f64>) -> [Vector3<f64>; 6] {
        let mut rows = [Vector3::zeros(); 6];
        for i in 0..3 {
            rows[i] = j_inv.row(i).transpose();
            rows[3 + i] = slider_gradient(&self.params.geometry, &kin.arms[i], i);
        }
        rows
    }

    /// Coulomb friction as impulses bounded by `h · level` on each element, solved by projected
    /// Gauss–Seidel from the friction-free velocity `free` (warm-started with the last
    /// substep's impulses): the velocity closest to `free` in the kinetic-energy metric that
    /// the bounded impulses can reach. Every projection removes kinetic energy, so friction
    /// never adds any; a load below breakaway leaves the mechanism exactly at rest.
    fn coulomb_impulses(
        &mut self,
        kin: &PoseKinematics,
        j_inv: &Matrix3<f64>,
        m_inv: &Matrix3<f64>,
        free: Vector3<f64>,
        h: f64,
        brake_nm: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        // A gripping shaft brake is one more dry friction on its arm joint.
        let levels = [
            p.coulomb_nm + brake_nm,
            p.coulomb_nm + brake_nm,
            p.coulomb_nm + brake_nm,
            p.slider_coulomb_n,
            p.slider_coulomb_n,
            p.slider_coulomb_n,
        ];
        if levels.iter().all(|c| *c <= 0.0) {
            self.friction_impulse = [0.0; 6];
            return free;
        }
        let rows = self.friction_rows(kin, j_inv);
        let mut lambda = [0.0; 6];
        let mut mg = [Vector3::zeros(); 6];
        let mut w = [0.0; 6];
        let mut v = free;
        for k in 0..6 {
            mg[k] = m_inv * rows[k];
            w[k] = rows[k].dot(&mg[k]);
            let bound = h * levels[k].max(0.0);
            lambda[k] = self.friction_impulse[k].clamp(-bound, bound);
            v += mg[k] * lambda[k];
        }
        for _ in 0..FRICTION_ITERATIONS {
            let mut change: f64 = 0.0;
            for k in 0..6 {
                if w[k] <= 0.0 || levels[k] <= 0.0 {
                    continue;
                }
                let bound = h * levels[k];
                let u = rows[k].dot(&v);
                let next = (lambda[k] - u / w[k]).clamp(-bound, bound);
                let d = next - lambda[k];
                if d != 0.0 {
                    v += mg[k] * d;
                    lambda[k] = next;
                    change = change.max(d.abs() / bound);
                }
            }
            if change < 1e-6 {
                break;
            }
        }
        self.friction_impulse = lambda;
        v
    }

    fn end_stop_force(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let p = &self.params;
        let mut f = Vector3::zeros();
        // `hypot` is slow and only decides near the stop: well inside it (every substep but at
        // the disc's edge) the plain square does, with a margin far above its rounding error.
        let radius = p.end_stop_radius_m;
        let r_sq = x[0] * x[0] + x[1] * x[1];
        let near = !(radius > 0.0 && r_sq < radius * radius * (1.0 - 1e-9));
        let r = if near { x[0].hypot(x[1]) } else { 0.0 };
        if near && r > radius {
            let (ux, uz) = (x[0] / r, x[1] / r);
            let v_radial = v[0] * ux + v[1] * uz;
            // A stop only pushes inward; clamping also keeps the damper from pulling.
            let push = (p.end_stop_stiffness_n_per_m * (r - p.end_stop_radius_m)
                + p.end_stop_damping_n_s_per_m * v_radial)
                .max(0.0);
            f[0] -= push * ux;
            f[1] -= push * uz;
        }
        let over = x[2].abs() - p.theta_stop_rad;
        if over > 0.0 {
            let sign = x[2].signum();
            let push = (p.theta_stop_stiffness_nm_per_rad * over
                + p.theta_stop_damping_nm_s_per_rad * v[2] * sign)
                .max(0.0);
            f[2] -= push * sign;
        }
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `½ vᵀ(∂M/∂X_k)v` by central differences of `M` (the former implementation).
    fn inertial_force_by_differences(
        plant: &Rrp3Plant,
        x: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Vector3<f64> {
        let fd = 1e-6;
        let mut f = Vector3::zeros();
        for k in 0..3 {
            let (mut xp, mut xm) = (*x, *x);
            xp[k] += fd;
            xm[k] -= fd;
            let dm =
                (plant.mass_matrix(&xp).unwrap() - plant.mass_matrix(&xm).unwrap()) / (2.0 * fd);
            f[k] = 0.5 * v.dot(&(dm * v));
        }
        f
    }

    #[test]
    fn the_closed_form_inertial_force_is_the_derivative_of_the_mass_matrix() {
        let plant = Rrp3Plant::new(Rrp3PlantParams::default());
        let poses = [
            Vector3::new(0.0, 0.0, 0.0),
            Vector3::new(0.05, -0.07, 0.8),
            Vector3::new(-0.09, 0.04, -1.9),
            Vector3::new(0.11, 0.02, 2.5),
        ];
        let velocities = [
            Vector3::new(0.3, -0.2, 1.5),
            Vector3::new(-0.05, 0.4, -0.7),
            Vector3::new(0.0, 0.0, 2.0),
        ];
        for x in &poses {
            let kin = PoseKinematics::solve(&plant.params.geometry, x).unwrap();
            let j_inv = kin.j_inv.unwrap();
            for v in &velocities {
                let exact = plant.inertial_force(&kin, v, &(j_inv * v));
                let numeric = inertial_force_by_differences(&plant, x, v);
                let scale = numeric.amax().max(1e-3);
                assert!(
                    (exact - numeric).amax() < 1e-6 * scale,
                    "at {x:?}, v {v:?}: {exact:?} vs {numeric:?}"
                );
            }
        }
    }

    #[test]
    fn the_cached_kinematics_are_those_of_the_current_pose() {
        let mut plant = Rrp3Plant::new(Rrp3PlantParams::default());
        plant.pose = Vector3::new(0.03, -0.02, 0.4);
        let a = plant.kinematics_now().unwrap();
        plant.pose = Vector3::new(0.031, -0.02, 0.4);
        let b = plant.kinematics_now().unwrap();
        let fresh = PoseKinematics::solve(&plant.params.geometry, &plant.pose).unwrap();
        assert_ne!(a.joints, b.joints);
        assert_eq!(b.joints, fresh.joints);
        assert_eq!(b.j_inv, fresh.j_inv);
        let (joints, j_inv) = plant.kinematics(&plant.pose).unwrap();
        let separate =
            rrp3::inverse_reachable(&plant.params.geometry, &TaskPose::from_vector(&plant.pose))
                .unwrap();
        assert_eq!(joints, separate);
        let separate_j_inv = rrp3::inverse_jacobian_at(
            &plant.params.geometry,
            &TaskPose::from_vector(&plant.pose),
            &separate,
        )
        .unwrap();
        assert_eq!(j_inv, separate_j_inv, "one pass, bit for bit");
    }
}
