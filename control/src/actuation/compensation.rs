//! Device compensation: the feed-forward of the device's own dynamics that the digital twin's
//! improved controllers proved (`characterization::joint_sines`, `task_circle`,
//! `sh_flexion`), in the one form the runtime and the rig share. The impedance — what the
//! limb feels against a deviation — is not changed; only the load the device itself puts in
//! the way of the reference is taken off it.
//!
//! Along the reference (passive and assist-as-needed modes) it is
//!
//! ```text
//! u = (M_device + M_arm) ẍ_r + κ c sgn_w(ẋ_r) + b ẋ_r − G_device(x_r) − s (G_arm + S_arm)(x_r)
//!     − P_limb(x_r, ẋ_r)   [+ K (½ backlash sgn_w(ẋ_r) + τ_joint / k_cable) on the elbow]
//! ```
//!
//! with `M` the nominal inertia (the device's, `device::nominal`, plus the runtime's arm model),
//! `c`, `b` the calibrated Coulomb and viscous friction (`κ` = [`FRICTION_COMPENSATION`],
//! `sgn_w` a smooth sign of width [`SIGN_WIDTH_RAD_PER_S`]), `G_device` the device's weight
//! with its share of the springs ([`GravityParams`] without preload), `s` the share of the
//! arm's weight the exercise carries, with the springs' share of it (`S_arm`) taken in the
//! same proportion so the springs and the feed-forward never both carry the arm, and `P_limb`
//! the nominal limb's passive tissue and shoulder-girdle load (passive mode only: the device
//! moves a relaxed limb; the runtime's limb model is the healthy preset, so a stiffer or
//! spastic limb leaves its excess to the impedance, where the interaction shows it). On measured
//! velocity (active and resistive modes) it is the friction term alone, so the device feels
//! lighter without moving on its own. Every DoF's compensation is capped at
//! [`MAX_SHARE_OF_CONTINUOUS`] of its drives' continuous torque.
//!
//! What is deliberately absent: repetitive or learning feed-forward. With a patient strapped
//! in it would learn the patient's resistance and hand it back as hidden assistance.
//!
//! Sources: friction and backlash feed-forward as in 000 Ch. 5's improved set-ups (this
//! repository's characterizations), reference-dynamics feed-forward `M(x_r) ẍ_r` (Hogan 1985,
//! impedance control with a model of the manipulator).

use nalgebra::{Matrix3, SMatrix, Vector3, Vector5};

use super::{ASSISTON_TASK, Actuation, Demand, Mechanism};
use crate::device::{assiston, nominal};
use crate::device_gravity::GravityParams;
use crate::kinematics::KinematicsError;
use crate::kinematics::oc5::actuated_rate_jacobian_with;
use crate::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};
use crate::sample::MAX_DOFS;

/// Share of the calibrated Coulomb friction the feed-forward cancels, 1 (typical 0.7–1:
/// below 1 so a level that is a little high never drives the device on its own).
pub const FRICTION_COMPENSATION: f64 = 0.9;
/// Width of the smooth sign of the friction and backlash feed-forward, rad/s of joint speed
/// (typical 0.01–0.1: narrower switches harder at reversals, wider under-compensates slow
/// motion). On the 3RRP sliders it is this times the arm length.
pub const SIGN_WIDTH_RAD_PER_S: f64 = 0.05;
/// Largest compensation per DoF as a share of its drives' continuous torque, 1 (the issue's
/// bound: a wrong model can never command more than this on its own).
pub const MAX_SHARE_OF_CONTINUOUS: f64 = 0.3;

/// What the compensation follows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Along {
    /// The reference (passive, assist-as-needed): dynamics, friction, backlash, gravity.
    Reference,
    /// The measured motion (active, resistive): friction only.
    Measured,
}

/// One tick's input to [`Actuation::compensation`] (index = DoF).
#[derive(Debug, Clone, Copy)]
pub struct CompensationInput<'a> {
    /// Along the reference or the measured motion.
    pub along: Along,
    /// Measured positions.
    pub position: &'a [f64; MAX_DOFS],
    /// Measured velocities.
    pub velocity: &'a [f64; MAX_DOFS],
    /// Reference positions, velocities and accelerations (ignored [`Along::Measured`]).
    pub reference: &'a [f64; MAX_DOFS],
    /// See `reference`.
    pub reference_velocity: &'a [f64; MAX_DOFS],
    /// See `reference`.
    pub reference_acceleration: &'a [f64; MAX_DOFS],
    /// The arm model's inertia at the reference pose (kg, kg·m²).
    pub arm_inertia: &'a [f64; MAX_DOFS],
    /// The arm model's weight at the reference pose as generalized forces (N, N·m).
    pub arm_weight: &'a [f64; MAX_DOFS],
    /// Share of the arm's weight the device carries on each DoF, 0..1.
    pub arm_weight_share: &'a [f64; MAX_DOFS],
    /// The limb model's passive tissue load on the device at the reference (N, N·m; as
    /// `patient::ForceComponents::passive`), carried in full (zero where not compensated).
    pub limb_passive: &'a [f64; MAX_DOFS],
    /// Joint stiffness of the impedance on each joint-held DoF, N·m/rad (the backlash
    /// take-up is an offset of its set-point).
    pub joint_stiffness_nm_per_rad: &'a [f64; MAX_DOFS],
}

/// One tick's compensation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensation {
    /// What to add to the impedance's demand.
    pub demand: Demand,
    /// The part of it the device spends on its own modelled dynamics (friction, inertia,
    /// weight, backlash) per DoF, net of what its springs deliver to the limb — the rest, with
    /// the springs' share, reaches the limb (the arm model's inertia and the carried share of
    /// its weight, the nominal tissue). N on `_m` DoFs, N·m on `_rad` DoFs. What a force
    /// sensor at the interface does not see.
    pub device_effort: [f64; MAX_DOFS],
    /// The whole modelled load per DoF, before the cap and a fade (what the model says it
    /// takes, whoever delivers it — the feed-forward or the impedance): the device's own
    /// dynamics and the nominal relaxed limb it carries (`Sample::modelled_effort`). Same
    /// units.
    pub modelled_effort: [f64; MAX_DOFS],
    /// The nominal limb's load on the device: the carried share of the arm model's weight
    /// (the springs' part of it included: a sensor at the interface reads it though no motor
    /// delivers it), its inertia and the nominal tissue load (`Sample::limb_model_effort`).
    /// Same units.
    pub limb_model_effort: [f64; MAX_DOFS],
}

impl Compensation {
    /// No compensation.
    pub const NONE: Compensation = Compensation {
        demand: Demand {
            wrench: Vector3::new(0.0, 0.0, 0.0),
            joint_nm: [0.0; MAX_DOFS],
        },
        device_effort: [0.0; MAX_DOFS],
        modelled_effort: [0.0; MAX_DOFS],
        limb_model_effort: [0.0; MAX_DOFS],
    };

    /// Every term scaled by `factor` (a fade).
    pub fn scaled(mut self, factor: f64) -> Self {
        self.demand.wrench *= factor;
        for i in 0..MAX_DOFS {
            self.demand.joint_nm[i] *= factor;
            self.device_effort[i] *= factor;
            self.modelled_effort[i] *= factor;
            self.limb_model_effort[i] *= factor;
        }
        self
    }
}

impl Actuation {
    /// The device compensation for this tick (see the module docs) as a [`Demand`] to add to
    /// the impedance's: the task wrench on the 3RRP and torques on the joint-held DoFs, each
    /// capped at [`MAX_SHARE_OF_CONTINUOUS`] of the continuous limits. Allocation-free.
    pub fn compensation(&self, input: &CompensationInput) -> Result<Compensation, KinematicsError> {
        let m = &self.figures;
        if !m.enabled {
            return Ok(Compensation::NONE);
        }
        let along_reference = input.along == Along::Reference;
        let (at, speed) = if along_reference {
            (input.reference, input.reference_velocity)
        } else {
            (input.position, input.velocity)
        };
        let mut out = Compensation::NONE;
        // What reaches the limb (arm inertia, carried arm weight), per DoF.
        let mut arm = [0.0; MAX_DOFS];
        // Gravity at the pose compensated: device (with its share of the springs) and the
        // carried share of the arm (with the springs' share of it).
        let mut gravity = [0.0; MAX_DOFS];
        // The springs' share of the carried arm's weight, per DoF: the limb's load all the
        // same (a sensor at the interface reads it), though no motor delivers it.
        let mut sprung_arm = [0.0; MAX_DOFS];
        if along_reference {
            for &i in self.controlled {
                gravity[i] =
                    input.arm_weight_share[i] * input.arm_weight[i] + finite(input.limb_passive[i]);
                arm[i] = -gravity[i];
            }
            if let Some(g) = m.gravity {
                let (theta, elbow) = (at[assiston::FLEXION], at[assiston::ELBOW]);
                let (_, device_theta, device_elbow) = g.residual(theta, elbow);
                let sprung = GravityParams {
                    preload_arm_mass_kg: crate::device_gravity::NOMINAL_ARM_KG,
                    ..g
                };
                let (_, with_arm_theta, _) = sprung.residual(theta, elbow);
                let springs_arm = with_arm_theta - device_theta;
                let carried_springs = input.arm_weight_share[assiston::FLEXION] * springs_arm;
                gravity[assiston::FLEXION] += device_theta + carried_springs;
                arm[assiston::FLEXION] -= carried_springs;
                sprung_arm[assiston::FLEXION] = carried_springs;
                gravity[assiston::ELBOW] += device_elbow;
            }
        }
        let acceleration = |i: usize| {
            if along_reference {
                finite(input.reference_acceleration[i])
            } else {
                0.0
            }
        };
        match &self.mechanism {
            Mechanism::Rrp3 { geometry, .. } => {
                let f = ASSISTON_TASK;
                let pose = f.of(at);
                let v = f.of(speed).map(finite);
                let a = Vector3::new(
                    acceleration(f.dofs[0]),
                    acceleration(f.dofs[1]),
                    acceleration(f.dofs[2]),
                );
                if let Some((rows, j_inv)) = rrp3_friction_rows(geometry, &pose) {
                    let mut wrench = rrp3_coulomb(
                        &rows,
                        geometry,
                        &v,
                        FRICTION_COMPENSATION * nominal::RRP3_ARM_COULOMB_NM,
                        FRICTION_COMPENSATION * nominal::RRP3_SLIDER_COULOMB_N,
                        SIGN_WIDTH_RAD_PER_S,
                    );
                    let jtj = j_inv.transpose() * j_inv;
                    wrench += jtj * v * nominal::RRP3_ARM_VISCOUS_NM_S_PER_RAD;
                    if along_reference {
                        let mass = Matrix3::from_diagonal(&Vector3::from(m.rrp3_platform))
                            + jtj * m.rrp3_joint_inertia_kgm2
                            + Matrix3::from_diagonal(&f.of(input.arm_inertia));
                        wrench += mass * a;
                        wrench -= f.of(&gravity);
                        for k in 0..3 {
                            arm[f.dofs[k]] += input.arm_inertia[f.dofs[k]] * a[k];
                        }
                    }
                    let scale = self.wrench_cap(input.position, &wrench)?;
                    out.demand.wrench = wrench * scale;
                    for k in 0..3 {
                        let limb = arm[f.dofs[k]] + sprung_arm[f.dofs[k]];
                        out.device_effort[f.dofs[k]] = (wrench[k] - limb) * scale;
                        out.modelled_effort[f.dofs[k]] = wrench[k];
                        out.limb_model_effort[f.dofs[k]] = limb;
                    }
                }
            }
            Mechanism::Oc5(model) => {
                let mut q = [0.0; 5];
                q.copy_from_slice(&at[..5]);
                let ja: SMatrix<f64, 5, 5> = actuated_rate_jacobian_with(model, &q)?;
                let w = ja * Vector5::from_fn(|k, _| finite(speed[k]));
                let tau = w.map(|wk| {
                    FRICTION_COMPENSATION
                        * nominal::OC5_COULOMB_NM
                        * smooth_sign(wk, SIGN_WIDTH_RAD_PER_S)
                        + nominal::OC5_VISCOUS_NM_S_PER_RAD * wk
                });
                let friction = ja.transpose() * tau;
                for k in 0..5 {
                    out.demand.joint_nm[k] = friction[k];
                }
            }
            Mechanism::Joints => {}
        }
        for &i in self.joint_held {
            let j = m.joints[i];
            // The backlash and cable lead: an offset of the set-point through the stiffness,
            // not a load (the motor is ahead of the joint; the torque it takes is the rest).
            let mut lead_nm = 0.0;
            let v = finite(speed[i]);
            let sgn = smooth_sign(v, SIGN_WIDTH_RAD_PER_S);
            if !matches!(self.mechanism, Mechanism::Oc5(_)) {
                out.demand.joint_nm[i] +=
                    FRICTION_COMPENSATION * j.coulomb_nm * sgn + j.viscous_nm_s_per_rad * v;
            }
            if along_reference {
                let a = acceleration(i);
                out.demand.joint_nm[i] += (j.inertia_kgm2 + input.arm_inertia[i]) * a - gravity[i];
                arm[i] += input.arm_inertia[i] * a;
                if i == assiston::ELBOW && m.gravity.is_some() {
                    // Backlash and cable stretch: the motor leads the joint by half the dead
                    // band and by the stretch the joint-side load needs (the set-point offset
                    // through the impedance's stiffness).
                    let joint_side = (nominal::ELBOW_LINK_INERTIA_KGM2 + input.arm_inertia[i]) * a
                        + FRICTION_COMPENSATION * nominal::ELBOW_JOINT_KINETIC_NM * sgn
                        - gravity[i];
                    let lead = 0.5 * nominal::ELBOW_BACKLASH_RAD * sgn
                        + joint_side / nominal::ELBOW_CABLE_STIFFNESS_NM_PER_RAD;
                    lead_nm = finite(input.joint_stiffness_nm_per_rad[i]) * lead;
                    out.demand.joint_nm[i] += lead_nm;
                }
            }
            let cap = MAX_SHARE_OF_CONTINUOUS * self.torque_limit_nm[i];
            let total = finite(out.demand.joint_nm[i]);
            let scale = if total.abs() > cap {
                cap / total.abs()
            } else {
                1.0
            };
            out.demand.joint_nm[i] = total * scale;
            out.device_effort[i] = (total - finite(arm[i] + sprung_arm[i])) * scale;
            out.modelled_effort[i] = total - finite(lead_nm);
            out.limb_model_effort[i] = finite(arm[i] + sprung_arm[i]);
        }
        Ok(out)
    }

    /// The factor (0..1) that scales `wrench`, direction kept, so that no 3RRP arm needs
    /// more than [`MAX_SHARE_OF_CONTINUOUS`] of its continuous torque for it (0 if it is not
    /// finite).
    fn wrench_cap(
        &self,
        position: &[f64; MAX_DOFS],
        wrench: &Vector3<f64>,
    ) -> Result<f64, KinematicsError> {
        if !wrench.iter().all(|w| w.is_finite()) {
            return Ok(0.0);
        }
        let jacobian = self.task_jacobian(position)?;
        let tau = jacobian.transpose() * wrench;
        let f = ASSISTON_TASK;
        let mut scale: f64 = 1.0;
        for k in 0..3 {
            let cap = MAX_SHARE_OF_CONTINUOUS * self.torque_limit_nm[f.arms[k]];
            if tau[k].abs() > cap {
                scale = scale.min(cap / tau[k].abs());
            }
        }
        Ok(scale)
    }
}

fn finite(x: f64) -> f64 {
    if x.is_finite() { x } else { 0.0 }
}

/// A smooth sign `tanh(v / width)` (friction and backlash feed-forward switch over `width`
/// instead of chattering at reversals).
pub fn smooth_sign(v: f64, width: f64) -> f64 {
    if width > 0.0 {
        (v / width).tanh()
    } else {
        v.signum()
    }
}

/// Friction elements of the 3RRP at `pose` as rows `g_k` (element velocity `u_k = g_k · Ẋ`):
/// the three arm joints (rows of `J⁻¹`, rad/s) and the three sliders (`∂s_i/∂X`, m/s) — the
/// model the plant's Coulomb friction acts through (kinematics.md §1) — and `J⁻¹`. `None` off
/// the reachable set.
pub fn rrp3_friction_rows(
    geometry: &Rrp3Geometry,
    pose: &Vector3<f64>,
) -> Option<([Vector3<f64>; 6], Matrix3<f64>)> {
    let p = TaskPose::from_vector(pose);
    let joints = rrp3::inverse_reachable(geometry, &p).ok()?;
    let j_inv = rrp3::inverse_jacobian_at(geometry, &p, &joints).ok()?;
    let mut rows = [Vector3::zeros(); 6];
    for i in 0..3 {
        rows[i] = j_inv.row(i).transpose();
        let l = geometry.arm_lengths_m[i];
        let a = pose[2] + rrp3::PRONG_ANGLES_RAD[i];
        let (sin_a, cos_a) = a.sin_cos();
        let (nx, nz, dx, dz) = (sin_a, -cos_a, cos_a, sin_a);
        let k = pose[0] * nx + pose[1] * nz;
        let along = (l * l - k * k).max(1e-12).sqrt();
        let sd = pose[0] * dx + pose[1] * dz;
        let r = k / along;
        rows[3 + i] = Vector3::new(-r * nx - dx, -r * nz - dz, -r * sd + k);
    }
    Some((rows, j_inv))
}

/// Coulomb friction of the 3RRP's six elements `rows` for the task velocity `velocity`:
/// `Σ_k g_k c_k sgn_w(g_k · Ẋ)` with the arm level `arm_nm` (N·m), the slider level
/// `slider_n` (N), smooth signs of width `width_rad_per_s` on the arms (the sliders use it
/// times the arm length, ≈ the same task speed).
fn rrp3_coulomb(
    rows: &[Vector3<f64>; 6],
    geometry: &Rrp3Geometry,
    velocity: &Vector3<f64>,
    arm_nm: f64,
    slider_n: f64,
    width_rad_per_s: f64,
) -> Vector3<f64> {
    let mut f = Vector3::zeros();
    for (k, g) in rows.iter().enumerate() {
        let (level, width) = if k < 3 {
            (arm_nm, width_rad_per_s)
        } else {
            (slider_n, width_rad_per_s * geometry.arm_lengths_m[k - 3])
        };
        f += g * level * smooth_sign(g.dot(velocity), width);
    }
    f
}

/// Coulomb friction feed-forward of the 3RRP at `pose` for the task velocity `velocity` (see
/// [`rrp3_coulomb`]); zero off the reachable set.
pub fn rrp3_friction_feedforward(
    geometry: &Rrp3Geometry,
    pose: &Vector3<f64>,
    velocity: &Vector3<f64>,
    arm_nm: f64,
    slider_n: f64,
    width_rad_per_s: f64,
) -> Vector3<f64> {
    rrp3_friction_rows(geometry, pose).map_or(Vector3::zeros(), |(rows, _)| {
        rrp3_coulomb(&rows, geometry, velocity, arm_nm, slider_n, width_rad_per_s)
    })
}
