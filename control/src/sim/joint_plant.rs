//! Simulated overconstrained 5-DoF manipulator (001): the mechanism's Lagrange dynamics in
//! movement coordinates ([`crate::kinematics::oc5::dynamics`]) driven by five motors on the
//! actuated joints `(phi1_0, phi1_1, phi2_1, phi1_2, phi2_2)`.
//!
//! Equations of motion, `q` = the five movement angles (device DoF order):
//!
//! ```text
//! (M(q) + M_rotor + M_body) q'' = J_aᵀ (tau_motor + tau_friction) + Q_body + Q_stop − h(q, q')
//! ```
//!
//! * `M(q)`: the links' mass matrix and `h(q, q') = generalized_forces(q, q', 0)` (Coriolis,
//!   centrifugal and gravity), both from one evaluation of the body velocity Jacobians at `q`
//!   (`rigid_body_terms`, two more configurations along the path for the velocity products;
//!   `M` used to be six generalized-force evaluations and `h` one more, each of them solving
//!   the configuration and `h`'s differentiating `M` at twelve more);
//! * `J_a = ∂q_act/∂q` ([`actuated_rate_jacobian`]): actuator torques enter as `J_aᵀ tau`, the
//!   motor friction acts on the actuated joint rates `J_a q'`;
//! * `M_rotor = J_a(home)ᵀ (N² I_rotor) J_a(home)`: the reflected rotors, frozen at home so the
//!   model stays conservative without differentiating `J_a` (an approximation away from home);
//! * channels carry the joint-space command of each movement DoF (the runtime's impedance in
//!   movement coordinates, channel = DoF): the drives realise it as `tau = J_a⁻ᵀ Q`, saturate
//!   each motor at its peak, and the plant applies `J_aᵀ tau_sat`;
//! * gravity: the links' weight per [`Oc5Inertia`], times `1 − gravity_compensation` (001
//!   describes no balancer; the default assumes a passive one as on AssistOn-Arm, see
//!   [`Oc5Params::gravity_compensation`]);
//! * drives off: motor torque zero; the drives short the windings (dynamic braking) and the
//!   spring-applied brakes grip `brake_engage_s` later (the description's
//!   [`PowerOffBraking`]; [`Oc5Params::power_off`] = `NONE` leaves friction and rotor inertia
//!   only).
//!
//! Parameters not printed in 001 are assumed (200 W DC motors, 1:50 reduction).
//! Cost: three evaluations of the mechanism's kinematics per substep, the geometry's own
//! trigonometry prepared once ([`Oc5Model`]); see the benches.

use nalgebra::{SMatrix, SVector};

use super::drive::saturate;
use super::rng::SplitMix64;
use super::{DriveState, friction, quantize_angle, substeps};
use crate::body::{Body, BodyState, NoBody};
use crate::device::{DeviceDescription, DeviceModel, PowerOffBraking, oc5, power_off_braking};
use crate::hardware::{ActuatorCommand, Hardware, SensorFrame};
use crate::kinematics::KinematicsError;
use crate::kinematics::oc5::dynamics::{mass_at, rigid_body_terms};
use crate::kinematics::oc5::{Oc5Geometry, Oc5Inertia, Oc5Model, actuated_rate_jacobian, energy};
use crate::sample::MAX_DOFS;

type M5 = SMatrix<f64, 5, 5>;
type V5 = SVector<f64, 5>;

/// Joint-side inertia used by the controllers' gain design for each DoF, kg·m² (the device
/// description's nominal figure, under its old path).
pub use crate::device::nominal::OC5_JOINT_INERTIA_KGM2;
use crate::device::nominal::{OC5_GEAR_RATIO as GEAR_RATIO, ROTOR_INERTIA_KGM2};

/// Physical parameters of the simulated 5-DoF device.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oc5Params {
    /// Mechanism geometry.
    pub geometry: Oc5Geometry,
    /// Link mass properties (assumed, [`Oc5Inertia`]).
    pub inertia: Oc5Inertia,
    /// Rotor inertia of each motor, kg·m² (assumed 1.4e-5; 1e-5–5e-5).
    pub rotor_inertia_kgm2: f64,
    /// Reduction of each drive (assumed 50).
    pub gear_ratio: f64,
    /// Viscous friction per actuated joint, N·m·s/rad (assumed 0.05; calibrate later).
    pub viscous_nm_s_per_rad: f64,
    /// Coulomb friction per actuated joint, N·m (assumed 0.3).
    pub coulomb_nm: f64,
    /// Coulomb smoothing velocity, rad/s (0.05).
    pub coulomb_smoothing_rad_per_s: f64,
    /// Peak torque of each motor, joint side, N·m (60, as the device description).
    pub peak_torque_nm: f64,
    /// Encoder counts per joint revolution (4 × 2000 × 50).
    pub counts_per_rev: f64,
    /// Share of the links' weight cancelled by an (assumed) passive balancer, 0–1 (default 1:
    /// the runtime's joint hold has no gravity feed-forward; 0 gives the bare mechanism).
    pub gravity_compensation: f64,
    /// End stops engage this far beyond each DoF range, rad (0.1).
    pub stop_margin_rad: f64,
    /// End-stop stiffness, N·m/rad (500).
    pub stop_stiffness_nm_per_rad: f64,
    /// End-stop damping, N·m·s/rad (5).
    pub stop_damping_nm_s_per_rad: f64,
    /// What holds each actuated joint while the drives are off (the device description's):
    /// shorted windings and the shaft brake.
    pub power_off: PowerOffBraking,
}

impl Default for Oc5Params {
    fn default() -> Self {
        Self {
            geometry: Oc5Geometry::default(),
            inertia: Oc5Inertia::default(),
            rotor_inertia_kgm2: ROTOR_INERTIA_KGM2,
            gear_ratio: GEAR_RATIO,
            viscous_nm_s_per_rad: crate::device::nominal::OC5_VISCOUS_NM_S_PER_RAD,
            coulomb_nm: crate::device::nominal::OC5_COULOMB_NM,
            coulomb_smoothing_rad_per_s: 0.05,
            peak_torque_nm: 60.0,
            counts_per_rev: 4.0 * 2000.0 * GEAR_RATIO,
            gravity_compensation: 1.0,
            stop_margin_rad: 0.1,
            stop_stiffness_nm_per_rad: 500.0,
            stop_damping_nm_s_per_rad: 5.0,
            power_off: power_off_braking(DeviceModel::Overconstrained5Dof, 0),
        }
    }
}

/// Simulated 5-DoF device (see the module docs).
pub struct Oc5Sim {
    params: Oc5Params,
    /// `params.geometry` validated, its trigonometry worked out once (an invalid geometry:
    /// every substep fails and the plant is broken, as before).
    model: Result<Oc5Model, KinematicsError>,
    position_rad: [f64; oc5::DOF_COUNT],
    velocity_rad_per_s: [f64; oc5::DOF_COUNT],
    stops: [(f64, f64); oc5::DOF_COUNT],
    rotor_mass: M5,
    t_s: Option<f64>,
    command: ActuatorCommand,
    /// Generalized force the drives applied per DoF in the last substep, N·m.
    applied_torque_nm: [f64; oc5::DOF_COUNT],
    /// Torque of each motor (actuated-joint order), N·m.
    motor_torque_nm: [f64; oc5::DOF_COUNT],
    body: Box<dyn Body + Send>,
    body_inertia: [f64; oc5::DOF_COUNT],
    body_force: [f64; oc5::DOF_COUNT],
    /// Reserved for future sensor noise; encoders are noise-free apart from quantisation.
    _rng: SplitMix64,
    broken: bool,
    /// Frames read and commands applied (the bus counters of [`SensorFrame`]).
    frames_read: u64,
    writes_applied: u64,
    /// Since when the drives are off (dynamic braking, then the brakes).
    drive_timer: super::DriveOffTimer,
}

impl core::fmt::Debug for Oc5Sim {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Oc5Sim")
            .field("t_s", &self.t_s)
            .field("position_rad", &self.position_rad)
            .field("broken", &self.broken)
            .finish_non_exhaustive()
    }
}

impl Oc5Sim {
    /// Default plant at home and at rest, no body.
    pub fn new(seed: u64) -> Self {
        Self::with_params(Oc5Params::default(), seed)
    }

    /// Plant with explicit parameters.
    pub fn with_params(params: Oc5Params, seed: u64) -> Self {
        let d = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        let mut position_rad = [0.0; oc5::DOF_COUNT];
        position_rad.copy_from_slice(d.home);
        let mut stops = [(0.0, 0.0); oc5::DOF_COUNT];
        for (s, spec) in stops.iter_mut().zip(d.dofs) {
            *s = (
                spec.min - params.stop_margin_rad,
                spec.max + params.stop_margin_rad,
            );
        }
        let reflected = params.gear_ratio * params.gear_ratio * params.rotor_inertia_kgm2;
        let rotor_mass = actuated_rate_jacobian(&params.geometry, &position_rad)
            .map_or(M5::identity() * reflected, |ja| {
                ja.transpose() * ja * reflected
            });
        Self {
            params,
            model: Oc5Model::new(&params.geometry),
            position_rad,
            velocity_rad_per_s: [0.0; oc5::DOF_COUNT],
            stops,
            rotor_mass,
            t_s: None,
            command: ActuatorCommand::DISABLED,
            applied_torque_nm: [0.0; oc5::DOF_COUNT],
            motor_torque_nm: [0.0; oc5::DOF_COUNT],
            body: Box::new(NoBody),
            body_inertia: [0.0; oc5::DOF_COUNT],
            body_force: [0.0; oc5::DOF_COUNT],
            _rng: SplitMix64::new(seed),
            broken: false,
            frames_read: 0,
            writes_applied: 0,
            drive_timer: super::DriveOffTimer::default(),
        }
    }

    /// The same plant with `body` strapped in.
    pub fn with_body(mut self, body: Box<dyn Body + Send>) -> Self {
        self.set_body(body);
        self
    }

    /// Replaces the body.
    pub fn set_body(&mut self, body: Box<dyn Body + Send>) {
        self.body = body;
    }

    /// Plant parameters.
    pub fn params(&self) -> &Oc5Params {
        &self.params
    }

    /// True movement angles, rad.
    pub fn position_rad(&self) -> [f64; oc5::DOF_COUNT] {
        self.position_rad
    }

    /// True movement rates, rad/s.
    pub fn velocity_rad_per_s(&self) -> [f64; oc5::DOF_COUNT] {
        self.velocity_rad_per_s
    }

    /// Places DoF `index` at `position_rad` moving at `velocity_rad_per_s`.
    pub fn set_joint(&mut self, index: usize, position_rad: f64, velocity_rad_per_s: f64) {
        self.position_rad[index] = position_rad;
        self.velocity_rad_per_s[index] = velocity_rad_per_s;
        self.broken = false;
    }

    /// Generalized forces the drives applied in the last substep (index = DoF), N·m.
    pub fn applied_torque_nm(&self) -> [f64; oc5::DOF_COUNT] {
        self.applied_torque_nm
    }

    /// Motor torques in the last substep (actuated-joint order), N·m.
    pub fn motor_torque_nm(&self) -> [f64; oc5::DOF_COUNT] {
        self.motor_torque_nm
    }

    /// Whether the state left the solvable set (the plant then freezes and reports invalid).
    pub fn is_broken(&self) -> bool {
        self.broken
    }

    /// Total mass matrix in movement coordinates at `q` (links + rotors, no body).
    pub fn mass_matrix(&self, q: &[f64; 5]) -> Result<M5, KinematicsError> {
        let model = self.model.as_ref().map_err(|e| *e)?;
        Ok(mass_at(model, &self.params.inertia, q)? + self.rotor_mass)
    }

    /// Kinetic (links, rotors, body inertia) + potential (compensated gravity, stops), J.
    pub fn energy_j(&self) -> f64 {
        let p = &self.params;
        let q = &self.position_rad;
        let qd = &self.velocity_rad_per_s;
        let Ok((t, v)) = energy(&p.geometry, &p.inertia, q, qd) else {
            return f64::NAN;
        };
        let w = V5::from(*qd);
        let mut e = t + (1.0 - p.gravity_compensation) * v + 0.5 * w.dot(&(self.rotor_mass * w));
        for j in 0..5 {
            e += 0.5 * self.body_inertia[j] * qd[j] * qd[j];
            let (lo, hi) = self.stops[j];
            let d = if q[j] < lo {
                lo - q[j]
            } else if q[j] > hi {
                q[j] - hi
            } else {
                0.0
            };
            e += 0.5 * p.stop_stiffness_nm_per_rad * d * d;
        }
        e
    }

    fn step(&mut self, t_s: f64, h: f64) -> Result<(), KinematicsError> {
        let p = self.params;
        let q = self.position_rad;
        let qd = self.velocity_rad_per_s;

        // Body.
        let mut state = BodyState {
            t_s,
            position: [f64::NAN; MAX_DOFS],
            velocity: [f64::NAN; MAX_DOFS],
        };
        state.position[..5].copy_from_slice(&q);
        state.velocity[..5].copy_from_slice(&qd);
        let mut inertia = [0.0; MAX_DOFS];
        self.body.added_inertia(&state.position, &mut inertia);
        let mut force = [0.0; MAX_DOFS];
        self.body.generalized_force(&state, &mut force);
        for j in 0..5 {
            self.body_inertia[j] = if inertia[j].is_finite() && inertia[j] > 0.0 {
                inertia[j]
            } else {
                0.0
            };
            self.body_force[j] = if force[j].is_finite() { force[j] } else { 0.0 };
        }

        // Mechanism: M(q), g(q) = ∂V/∂q, J_a and the velocity products, from one
        // configuration (module docs).
        let model = self.model.as_ref().map_err(|e| *e)?;
        let moving = qd.iter().any(|v| *v != 0.0);
        let terms = rigid_body_terms(model, &p.inertia, &q, &qd, moving)?;
        let (m_link, g, ja) = (terms.mass, terms.gravity, terms.ja);
        let bias = if moving {
            g + terms.velocity_product
        } else {
            g
        } - g * p.gravity_compensation;

        // Drives: the channel's generalized force realised by the five motors.
        let mut requested = V5::zeros();
        for j in 0..5 {
            requested[j] = saturate(self.command.motor_torque_nm[j], self.command.enabled, 1e9);
        }
        let mut tau = if self.command.enabled {
            ja.transpose()
                .lu()
                .solve(&requested)
                .ok_or(KinematicsError::Singular)?
        } else {
            V5::zeros()
        };
        for t in tau.iter_mut() {
            *t = saturate(*t, self.command.enabled, p.peak_torque_nm);
        }
        let q_motor = ja.transpose() * tau;
        let act_rate = ja * V5::from(qd);
        self.drive_timer.update(t_s, self.command.enabled);
        let drives = self.drive_timer.state(t_s, p.power_off.brake_engage_s);
        let viscous = p.viscous_nm_s_per_rad
            + if drives == DriveState::On {
                0.0
            } else {
                p.power_off.dynamic_braking_nm_s_per_rad
            };
        let mut tau_f = V5::zeros();
        for k in 0..5 {
            tau_f[k] = friction(
                act_rate[k],
                viscous,
                p.coulomb_nm,
                p.coulomb_smoothing_rad_per_s,
            );
        }
        let mut total = q_motor + ja.transpose() * tau_f - bias;
        for j in 0..5 {
            let (lo, hi) = self.stops[j];
            let (x, v) = (q[j], qd[j]);
            if x < lo {
                total[j] += (p.stop_stiffness_nm_per_rad * (lo - x)
                    - p.stop_damping_nm_s_per_rad * v)
                    .max(0.0);
            } else if x > hi {
                total[j] -= (p.stop_stiffness_nm_per_rad * (x - hi)
                    + p.stop_damping_nm_s_per_rad * v)
                    .max(0.0);
            }
            total[j] += self.body_force[j];
        }
        let m = m_with_body(&m_link, &self.rotor_mass, &self.body_inertia);
        if drives == DriveState::Braked && p.power_off.has_holding_brake() {
            // The gripping brakes stick (Karnopp, in the actuated joints): the motor-side
            // torques that stop the mechanism within this substep, if every brake can give
            // its share; otherwise each slips at its holding torque.
            let stop = -(m * V5::from(qd)) / h - total;
            let hold = p.power_off.holding_brake_nm;
            if let Some(tau_stop) = ja.transpose().lu().solve(&stop) {
                if tau_stop.iter().all(|t| t.abs() <= hold) {
                    self.velocity_rad_per_s = [0.0; oc5::DOF_COUNT];
                    self.applied_torque_nm = [0.0; oc5::DOF_COUNT];
                    self.motor_torque_nm = [0.0; oc5::DOF_COUNT];
                    return Ok(());
                }
                total += ja.transpose() * tau_stop.map(|t| t.clamp(-hold, hold));
            }
        }
        let qdd = m.cholesky().ok_or(KinematicsError::Singular)?.solve(&total);
        for j in 0..5 {
            self.velocity_rad_per_s[j] = qd[j] + h * qdd[j];
            self.position_rad[j] = q[j] + h * self.velocity_rad_per_s[j];
            self.applied_torque_nm[j] = q_motor[j];
            self.motor_torque_nm[j] = tau[j];
        }
        Ok(())
    }
}

impl Hardware for Oc5Sim {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        match self.t_s {
            None => self.t_s = Some(now_s),
            Some(t) => {
                let (n, h) = substeps(now_s - t, super::OC5_SUBSTEP_S);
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
        frame.position = [0.0; crate::hardware::MAX_CHANNELS];
        frame.force = [0.0; crate::sample::MAX_FORCES];
        for j in 0..oc5::DOF_COUNT {
            frame.position[j] = if self.broken {
                f64::NAN
            } else {
                quantize_angle(self.position_rad[j], self.params.counts_per_rev)
            };
            frame.force[j] = self.applied_torque_nm[j];
        }
        super::adc::quantise_forces(
            &mut frame.force,
            crate::device::DeviceModel::Overconstrained5Dof.force_channels(),
        );
        frame.valid = !self.broken;
        self.frames_read += 1;
        frame.sequence = Some(self.frames_read);
        frame.actuator_writes = Some(self.writes_applied);
    }

    fn write(&mut self, _now_s: f64, command: &ActuatorCommand) {
        self.command = *command;
        self.writes_applied += 1;
        if !command.enabled {
            self.applied_torque_nm = [0.0; oc5::DOF_COUNT];
            self.motor_torque_nm = [0.0; oc5::DOF_COUNT];
        }
    }

    fn observe_reference(&mut self, now_s: f64, reference: &[f64; MAX_DOFS]) {
        self.body.observe_target(now_s, reference);
    }

    fn observe_instruction(&mut self, now_s: f64, instruction: crate::body::Instruction) {
        self.body.observe_instruction(now_s, instruction);
    }
}

/// The mass matrix with the rotors and the body's diagonal inertia.
fn m_with_body(m_link: &M5, rotor: &M5, body: &[f64; oc5::DOF_COUNT]) -> M5 {
    let mut m = m_link + rotor;
    for j in 0..5 {
        m[(j, j)] += body[j];
    }
    m
}
