//! Simulated AssistOn-Arm.
//!
//! **This step simulates the 3RRP shoulder module only.** Every other joint (abduction, slider,
//! internal/external rotation, elbow, Schmidt coupling, forearm–wrist) is held rigidly at its home
//! value and reported there; their motor commands are ignored. Later work makes all 12 DoF live.
//!
//! 3RRP physics, integrated in task space `X = (x, z, theta)`:
//!
//! * inertia `M(X) = M_platform + J⁻ᵀ I_joint J⁻¹` with `I_joint = N² I_rotor + I_link` per arm;
//!   the platform terms are chosen so that `M(home) = diag(2 kg, 1.8 kg, 0.1 kg·m²)`, the task
//!   inertia measured up to the internal/external module (000 Table 4.7);
//! * joint torques (motor, after saturation at the peak torque, and friction: viscous + smooth
//!   Coulomb) map to task forces by `J⁻ᵀ`; gravity acts on the moving end effector along −z;
//! * mechanical end stops (stiff spring–dampers) a little outside the workspace disc and the
//!   ±150° rotation range;
//! * Hamilton's equations in momentum form, `ṗ = F + ½ vᵀ(∂M/∂X)v`, so the configuration-dependent
//!   inertia conserves energy; symplectic (semi-implicit) Euler at ≤ 1 ms substeps;
//! * `q = IK(X)`, quantised to the motor encoders (2000 counts/rev, quadrature, × 27.5);
//!   the F/T sensor reads zero interaction (no simulated patient yet) plus Gaussian noise.

use nalgebra::{Matrix3, Vector3};

use super::rng::SplitMix64;
use super::{friction, quantize_angle, substeps};
use crate::device::{DeviceDescription, DeviceModel, assiston};
use crate::hardware::{ActuatorCommand, Hardware, SensorFrame};
use crate::kinematics::KinematicsError;
use crate::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};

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
    /// Joint-side Coulomb friction per arm, N·m. 0.35 N·m reproduces the backdrive forces of
    /// 000 Table 4.7 to within ~30 %: about 3.0 N (x), 3.5 N (z), 1.05 N·m (theta) at home.
    pub coulomb_nm: f64,
    /// Velocity below which Coulomb friction fades linearly (tanh), rad/s (0.05).
    pub coulomb_smoothing_rad_per_s: f64,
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
}

impl Default for Rrp3PlantParams {
    fn default() -> Self {
        let geometry = Rrp3Geometry::default();
        let rotor_inertia_kgm2 = 1.4e-5;
        let gear_ratio = 27.5;
        let link_inertia_kgm2 = 0.019;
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
                2.0 - arms_translation,
                1.8 - arms_translation,
                0.1 - arms_rotation,
            ],
            rotor_inertia_kgm2,
            gear_ratio,
            link_inertia_kgm2,
            viscous_nm_s_per_rad: 0.05,
            coulomb_nm: 0.35,
            coulomb_smoothing_rad_per_s: 0.05,
            gravity_mass_kg: 0.7,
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
        }
    }
}

impl Rrp3PlantParams {
    /// Joint-side inertia of one arm including the reflected rotor, kg·m².
    pub fn joint_inertia_kgm2(&self) -> f64 {
        self.gear_ratio * self.gear_ratio * self.rotor_inertia_kgm2 + self.link_inertia_kgm2
    }
}

/// Simulated AssistOn-Arm (3RRP live, other joints held at home; see the module docs).
#[derive(Debug, Clone)]
pub struct AssistOnArmSim {
    params: Rrp3PlantParams,
    home: [f64; 16],
    /// Task pose (x m, z m, theta rad).
    pose: Vector3<f64>,
    /// Generalised momentum `M(X) v` (kg·m/s, kg·m/s, kg·m²/s).
    momentum: Vector3<f64>,
    /// Time up to which the physics has been integrated; `None` before the first read.
    t_s: Option<f64>,
    command: ActuatorCommand,
    applied_torque_nm: [f64; 3],
    rng: SplitMix64,
    /// Set when the state left the reachable set (should never happen with the end stops).
    broken: bool,
}

const RRP_CHANNELS: [usize; 3] = [assiston::Q1, assiston::Q2, assiston::Q3];

impl AssistOnArmSim {
    /// Default plant at home and at rest; noise seeded by `seed`.
    pub fn new(seed: u64) -> Self {
        Self::with_params(Rrp3PlantParams::default(), seed)
    }

    /// Plant with explicit parameters.
    pub fn with_params(params: Rrp3PlantParams, seed: u64) -> Self {
        let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let mut home = [0.0; 16];
        home[..description.home.len()].copy_from_slice(description.home);
        Self {
            params,
            home,
            pose: Vector3::zeros(),
            momentum: Vector3::zeros(),
            t_s: None,
            command: ActuatorCommand::DISABLED,
            applied_torque_nm: [0.0; 3],
            rng: SplitMix64::new(seed),
            broken: false,
        }
    }

    /// Plant parameters.
    pub fn params(&self) -> &Rrp3PlantParams {
        &self.params
    }

    /// True task pose (not quantised).
    pub fn pose(&self) -> TaskPose {
        TaskPose::from_vector(&self.pose)
    }

    /// True task velocity (m/s, m/s, rad/s).
    pub fn velocity(&self) -> Vector3<f64> {
        match self.mass_matrix(&self.pose) {
            Ok(m) => m
                .try_inverse()
                .map_or(Vector3::zeros(), |mi| mi * self.momentum),
            Err(_) => Vector3::zeros(),
        }
    }

    /// Places the plant at `pose` with task velocity `velocity`.
    pub fn set_state(
        &mut self,
        pose: TaskPose,
        velocity: Vector3<f64>,
    ) -> Result<(), KinematicsError> {
        let v = pose.to_vector();
        let m = self.mass_matrix(&v)?;
        self.pose = v;
        self.momentum = m * velocity;
        self.broken = false;
        Ok(())
    }

    /// Joint-side torques applied in the last substep, N·m (after enable and saturation).
    pub fn applied_torque_nm(&self) -> [f64; 3] {
        self.applied_torque_nm
    }

    /// Mechanical energy: kinetic + gravitational (relative to z = 0) + end-stop springs, J.
    pub fn energy_j(&self) -> f64 {
        let v = self.velocity();
        let kinetic = 0.5 * self.momentum.dot(&v);
        kinetic + self.potential_energy_j(&self.pose)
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

    fn inverse_jacobian(&self, x: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let pose = TaskPose::from_vector(x);
        let joints = rrp3::inverse_reachable(&self.params.geometry, &pose)?;
        rrp3::inverse_jacobian_at(&self.params.geometry, &pose, &joints)
    }

    /// `M(X) = M_platform + J⁻ᵀ I_joint J⁻¹`.
    pub fn mass_matrix(&self, x: &Vector3<f64>) -> Result<Matrix3<f64>, KinematicsError> {
        let j_inv = self.inverse_jacobian(x)?;
        let p = &self.params;
        let platform = Matrix3::from_diagonal(&Vector3::from(p.platform_inertia));
        Ok(platform + j_inv.transpose() * j_inv * p.joint_inertia_kgm2())
    }

    fn step(&mut self, h: f64) -> Result<(), KinematicsError> {
        let p = self.params;
        let x = self.pose;
        let j_inv = self.inverse_jacobian(&x)?;
        let platform = Matrix3::from_diagonal(&Vector3::from(p.platform_inertia));
        let m = platform + j_inv.transpose() * j_inv * p.joint_inertia_kgm2();
        let m_inv = m.try_inverse().ok_or(KinematicsError::Singular)?;
        let v = m_inv * self.momentum;
        let q_dot = j_inv * v;

        // Joint torques: motor (enabled, saturated at peak) + friction.
        let mut tau = Vector3::zeros();
        for i in 0..3 {
            let motor = if self.command.enabled {
                let t = self.command.motor_torque_nm[RRP_CHANNELS[i]];
                if t.is_finite() {
                    t.clamp(-p.peak_torque_nm, p.peak_torque_nm)
                } else {
                    0.0
                }
            } else {
                0.0
            };
            self.applied_torque_nm[i] = motor;
            tau[i] = motor
                + friction(
                    q_dot[i],
                    p.viscous_nm_s_per_rad,
                    p.coulomb_nm,
                    p.coulomb_smoothing_rad_per_s,
                );
        }
        let mut force = j_inv.transpose() * tau;
        force[1] -= p.gravity_mass_kg * GRAVITY_M_PER_S2;
        force += self.end_stop_force(&x, &v);

        // Velocity-dependent inertial force ½ vᵀ(∂M/∂X_k)v by central differences of M.
        let fd = 1e-6;
        for k in 0..3 {
            let mut xp = x;
            let mut xm = x;
            xp[k] += fd;
            xm[k] -= fd;
            let dm = (self.mass_matrix(&xp)? - self.mass_matrix(&xm)?) / (2.0 * fd);
            force[k] += 0.5 * v.dot(&(dm * v));
        }

        self.momentum += force * h;
        let v_next = m_inv * self.momentum;
        self.pose = x + v_next * h;
        Ok(())
    }

    fn end_stop_force(&self, x: &Vector3<f64>, v: &Vector3<f64>) -> Vector3<f64> {
        let p = &self.params;
        let mut f = Vector3::zeros();
        let r = x[0].hypot(x[1]);
        if r > p.end_stop_radius_m {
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

    fn integrate_to(&mut self, now_s: f64) {
        let Some(t) = self.t_s else {
            self.t_s = Some(now_s);
            return;
        };
        let (n, h) = substeps(now_s - t);
        for _ in 0..n {
            if self.broken {
                break;
            }
            if self.step(h).is_err() {
                self.broken = true;
            }
        }
        if now_s > t {
            self.t_s = Some(now_s);
        }
    }
}

impl Hardware for AssistOnArmSim {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        self.integrate_to(now_s);
        frame.position = self.home;
        for c in assiston::DERIVED {
            frame.position[c] = 0.0;
        }
        let pose = TaskPose::from_vector(&self.pose);
        match rrp3::inverse_reachable(&self.params.geometry, &pose) {
            Ok(joints) if !self.broken => {
                for i in 0..3 {
                    frame.position[RRP_CHANNELS[i]] =
                        quantize_angle(joints.q_rad[i], self.params.counts_per_rev);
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
        frame.force = [0.0; crate::runtime::MAX_FORCES];
        frame.force[assiston::EE_FX] = self.params.force_noise_n * self.rng.normal();
        frame.force[assiston::EE_FZ] = self.params.force_noise_n * self.rng.normal();
        frame.force[assiston::EE_TY] = self.params.torque_noise_nm * self.rng.normal();
        for i in 0..3 {
            frame.force[assiston::MOTOR_Q1 + i] = self.applied_torque_nm[i];
        }
    }

    fn write(&mut self, _now_s: f64, command: &ActuatorCommand) {
        self.command = *command;
        if !command.enabled {
            self.applied_torque_nm = [0.0; 3];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    #[test]
    fn task_inertia_at_home_matches_table_4_7() {
        let sim = AssistOnArmSim::new(1);
        let m = sim.mass_matrix(&Vector3::zeros()).unwrap();
        assert_abs_diff_eq!(m[(0, 0)], 2.0, epsilon = 1e-9);
        assert_abs_diff_eq!(m[(1, 1)], 1.8, epsilon = 1e-9);
        assert_abs_diff_eq!(m[(2, 2)], 0.1, epsilon = 1e-9);
        assert_abs_diff_eq!(m[(0, 1)], 0.0, epsilon = 1e-9);
        assert!(sim.params().platform_inertia.iter().all(|v| *v > 0.0));
    }

    #[test]
    fn frictionless_unforced_plant_conserves_energy() {
        // Checks the ½ vᵀ ∂M v term: without it the configuration-dependent inertia would pump
        // or drain energy.
        let params = Rrp3PlantParams {
            coulomb_nm: 0.0,
            viscous_nm_s_per_rad: 0.0,
            gravity_mass_kg: 0.0,
            ..Rrp3PlantParams::default()
        };
        let mut sim = AssistOnArmSim::with_params(params, 1);
        sim.set_state(
            TaskPose {
                x_m: 0.02,
                z_m: -0.03,
                theta_rad: 0.3,
            },
            Vector3::new(0.08, 0.05, 0.8),
        )
        .unwrap();
        let e0 = sim.energy_j();
        let mut frame = SensorFrame::default();
        let mut t = 0.0;
        sim.read(t, &mut frame);
        for _ in 0..1000 {
            t += 1e-3;
            sim.read(t, &mut frame);
        }
        let e1 = sim.energy_j();
        assert!(((e1 - e0) / e0).abs() < 0.01, "energy {e0} -> {e1}");
        assert!(
            sim.pose().x_m.abs() > 0.05,
            "should have moved: {:?}",
            sim.pose()
        );
    }

    #[test]
    fn torque_reaches_the_channels_and_saturates() {
        let mut sim = AssistOnArmSim::new(3);
        let mut frame = SensorFrame::default();
        sim.read(0.0, &mut frame);
        let mut cmd = ActuatorCommand {
            enabled: true,
            ..ActuatorCommand::DISABLED
        };
        cmd.motor_torque_nm[assiston::Q1] = 1e6;
        cmd.motor_torque_nm[assiston::Q2] = -1.0;
        sim.write(0.0, &cmd);
        sim.read(0.001, &mut frame);
        assert_abs_diff_eq!(frame.force[assiston::MOTOR_Q1], 638.0 / 3.0, epsilon = 1e-9);
        assert_abs_diff_eq!(frame.force[assiston::MOTOR_Q1 + 1], -1.0, epsilon = 1e-12);
        assert!(frame.valid);
    }

    #[test]
    fn same_seed_same_run() {
        let run = |seed| {
            let mut sim = AssistOnArmSim::new(seed);
            let mut frame = SensorFrame::default();
            let mut out = Vec::new();
            for k in 0..50 {
                sim.read(k as f64 * 1e-3, &mut frame);
                out.push(frame.force[0].to_bits());
            }
            out
        };
        assert_eq!(run(9), run(9));
        assert_ne!(run(9), run(10));
    }
}
