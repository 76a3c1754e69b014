//! The simulated patient: a human arm strapped into either device, implementing
//! [`Body`] in the device's DoF coordinates.
//!
//! The generalized force on each DoF is the sum of four parts ([`ForceComponents`]):
//! * **gravity** — the weight of three rigid segments (upper arm, forearm, hand in line with the
//!   forearm), configuration dependent, from the segment parameters ([`SegmentParams`]);
//! * **passive** — tissue springs and dampers about a rest posture with end-of-range
//!   stiffening ([`TissueParams`]); on the AssistOn-Arm also the shoulder girdle, which pulls
//!   the GH centre towards its SH-rhythm set-point and carries the arm's weight against a
//!   (reduced, when hemiparetic) capsular stiffness — subluxation ([`GirdleParams`]);
//! * **spastic** — velocity-dependent stretch reflex above a threshold ([`SpasticityParams`]);
//! * **voluntary** — a delayed, saturated PD-like intent towards the exercise's visual target
//!   with signal-dependent motor noise ([`VoluntaryParams`]).
//!
//! With zero effort and zero spasticity the force field is conservative (gravity, tissue
//! springs, girdle coupling all derive from potentials) plus dissipative (dampers).
//!
//! # DoF map and angle conventions
//!
//! Anatomical joint coordinates are defined in [`params`]. Each device DoF maps to one of them
//! by `anatomical = device + offset`:
//!
//! | anatomical | AssistOn-Arm DoF | 5-DoF DoF | offset (AssistOn / 5-DoF) |
//! | --- | --- | --- | --- |
//! | shoulder_flexion (0 = hanging) | `flexion_rad` (3RRP theta; 0 = hanging, `kinematics::arm` `U = R_P Ry(−theta)`) | `shoulder_flexion_rad` (0 = horizontal) | 0 / +90° |
//! | shoulder_abduction (0 = sagittal plane) | `abduction_rad` (vertical axis) | `shoulder_abduction_rad` (vertical axis) | 0 / 0 |
//! | ie_rotation | `ie_rotation_rad` | `ie_rotation_rad` | 0 / 0 |
//! | elbow (0 = straight) | `elbow_rad` | `elbow_rad` | 0 / 0 |
//! | pronation | `pronation_rad` | `pronation_rad` | 0 / 0 |
//! | wrist_flexion | `wrist_flexion_rad` | — | 0 |
//! | wrist_deviation | `wrist_deviation_rad` | — | 0 |
//! | GH protraction (x anterior) | `gh_x_m` | — | 0 |
//! | GH elevation (z up) | `gh_z_m` | — | 0 |
//!
//! DoFs of the mechanism alone (`slider_m`, `rrp_q1..3_rad`, `elbow_y_m`, `elbow_z_m`) get no
//! force and no inertia: the device's self-alignment absorbs them. Humeral elevation (for the
//! SH rhythm) is the anatomical shoulder flexion; horizontal abduction turns the plane of
//! elevation about the vertical and changes neither the elevation nor the weight's torque.
//! The hand's weight about the wrist is neglected (≤ 0.4 N·m); the hand adds inertia there.
//!
//! # Real-time rules
//!
//! [`Body`] methods do not allocate: fixed arrays, a ring buffer allocated in
//! [`Patient::new`]. Inputs are sanitised (non-finite positions → the DoF's home, non-finite
//! velocities → 0, positions clamped to ±[`INPUT_POSITION_LIMIT`], velocities to
//! ±[`INPUT_VELOCITY_LIMIT`]) so every output is finite. Motor noise is a function of the
//! simulated time (one sample per [`NOISE_STEP_S`]), not of the number of calls: the same seed
//! and the same calls give bit-identical forces.

mod delay;
mod girdle;
pub mod params;
mod pose;

pub use params::{
    GirdleParams, JOINT_NAMES, JointValues, MAX_REACTION_DELAY_S, PatientParams, REFERENCE_EFFORT,
    STANDARD_GRAVITY_M_PER_S2, SegmentParams, SpasticityParams, TissueParams, VoluntaryParams,
};

use core::cell::Cell;

use crate::body::{Body, BodyState, Instruction};
use crate::device::{DeviceDescription, DeviceModel, assiston, oc5};
use crate::kinematics::rng::SplitMix64;
use crate::sample::MAX_DOFS;
use delay::TargetBuffer;
use pose::Pose;

/// Direction of motion (in anatomical coordinates, [`JOINT_NAMES`] order) that stretches each
/// joint's typically spastic muscle group after stroke (flexor synergy): shoulder elevation
/// and horizontal abduction stretch the adductors (pectoralis major, latissimus dorsi),
/// external rotation the internal rotators, elbow extension the elbow flexors, supination the
/// pronators, wrist extension the wrist flexors, radial deviation the ulnar flexor.
pub const STRETCH_DIRECTION: [f64; 7] = [1.0, 1.0, 1.0, -1.0, -1.0, -1.0, -1.0];

/// Positions are clamped to ± this (m or rad) before use.
pub const INPUT_POSITION_LIMIT: f64 = 1e3;

/// Velocities are clamped to ± this (m/s or rad/s) before use.
pub const INPUT_VELOCITY_LIMIT: f64 = 1e4;

/// Window over which the patient reads the on-screen target's velocity, s (it sees motion,
/// not single frames).
const TARGET_VELOCITY_WINDOW_S: f64 = 0.01;

/// Time constant with which a patient asked to relax lets go, s (assumed 0.05: muscle
/// deactivation takes 50–100 ms; a patient told to relax before the start has let go by the
/// first movement).
pub const RELAXATION_TIME_S: f64 = 0.05;

/// Time constant with which a patient asked to move takes up the effort, s (assumed 0.1).
pub const ACTIVATION_TIME_S: f64 = 0.1;

/// Sample period of the motor noise, s.
pub const NOISE_STEP_S: f64 = 1e-3;

/// A jump of more than this many noise steps redraws the noise from its stationary law.
const MAX_NOISE_CATCH_UP: f64 = 64.0;

/// What the body acts through on one DoF.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    None,
    /// Anatomical joint (index into [`JOINT_NAMES`]).
    Joint(usize),
    /// AssistOn-Arm GH protraction/retraction.
    GhX,
    /// AssistOn-Arm GH elevation/depression.
    GhZ,
}

/// The body's generalized force split by origin (N on `_m` DoFs, N·m on `_rad` DoFs; index =
/// DoF). [`Body::generalized_force`] is their sum.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForceComponents {
    /// Weight of the limb.
    pub gravity: [f64; MAX_DOFS],
    /// Passive tissue and (AssistOn-Arm) shoulder girdle coupling.
    pub passive: [f64; MAX_DOFS],
    /// Spastic stretch reflex.
    pub spastic: [f64; MAX_DOFS],
    /// Voluntary effort.
    pub voluntary: [f64; MAX_DOFS],
}

impl Default for ForceComponents {
    fn default() -> Self {
        Self {
            gravity: [0.0; MAX_DOFS],
            passive: [0.0; MAX_DOFS],
            spastic: [0.0; MAX_DOFS],
            voluntary: [0.0; MAX_DOFS],
        }
    }
}

impl ForceComponents {
    /// Sum of the four parts.
    pub fn total(&self) -> [f64; MAX_DOFS] {
        let mut t = [0.0; MAX_DOFS];
        for i in 0..MAX_DOFS {
            t[i] = self.gravity[i] + self.passive[i] + self.spastic[i] + self.voluntary[i];
        }
        t
    }
}

/// A simulated patient's arm coupled to one device (see the module docs).
#[derive(Debug, Clone)]
pub struct Patient {
    model: DeviceModel,
    dof_count: usize,
    params: PatientParams,
    roles: [Role; MAX_DOFS],
    /// `anatomical = device + offset`, rad.
    offset: [f64; MAX_DOFS],
    home: [f64; MAX_DOFS],
    targets: TargetBuffer,
    /// Recent velocities (the stretch reflex acts on them after its latency).
    velocities: TargetBuffer,
    /// What the patient has been asked to do.
    instruction: Instruction,
    /// The effort the patient puts in now, 0..1, and when it was last updated, s: it follows
    /// the instruction's over [`RELAXATION_TIME_S`] or [`ACTIVATION_TIME_S`].
    effort_now: f64,
    effort_t_s: f64,
    rng: SplitMix64,
    noise: [f64; MAX_DOFS],
    noise_bin: Option<f64>,
    /// The limb's weight (generalized forces) at the last sanitised position
    /// [`Body::added_inertia`] saw: a plant asks for the inertia and then the forces at the same
    /// position every substep, and both need the same segment pose (four `sin_cos`, the axes).
    /// A `Cell` because `added_inertia` takes `&self`; no lock, no allocation.
    weight_at: Cell<Option<WeightAt>>,
}

/// The weight's generalized forces at one sanitised position.
#[derive(Debug, Clone, Copy)]
struct WeightAt {
    q: [f64; MAX_DOFS],
    gravity: [f64; MAX_DOFS],
}

/// Whether two position arrays hold the same bits (the same inputs give the same weight).
fn same_bits(a: &[f64; MAX_DOFS], b: &[f64; MAX_DOFS]) -> bool {
    a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

fn end_range(q: f64, lo: f64, hi: f64, margin: f64, k_end: f64) -> f64 {
    let w = margin.max(1e-9);
    let d_hi = (q - (hi - w)).max(0.0);
    let d_lo = ((lo + w) - q).max(0.0);
    -k_end * (d_hi * d_hi - d_lo * d_lo) / (2.0 * w)
}

fn finite_or_zero(v: f64) -> f64 {
    if v.is_finite() { v } else { 0.0 }
}

impl Patient {
    /// A patient with `params` in the device described by `description`, motor noise seeded by
    /// `seed`. `params` should have passed [`PatientParams::validate`]; out-of-range values
    /// are used as given (the reaction delay is clamped to 0..[`MAX_REACTION_DELAY_S`]) and
    /// outputs are still finite.
    pub fn new(description: &DeviceDescription, params: PatientParams, seed: u64) -> Self {
        let mut roles = [Role::None; MAX_DOFS];
        let mut offset = [0.0; MAX_DOFS];
        match description.model {
            DeviceModel::AssistOnArm => {
                roles[assiston::FLEXION] = Role::Joint(0);
                roles[assiston::ABDUCTION] = Role::Joint(1);
                roles[assiston::IE_ROTATION] = Role::Joint(2);
                roles[assiston::ELBOW] = Role::Joint(3);
                roles[assiston::PRONATION] = Role::Joint(4);
                roles[assiston::WRIST_FLEXION] = Role::Joint(5);
                roles[assiston::WRIST_DEVIATION] = Role::Joint(6);
                roles[assiston::GH_X] = Role::GhX;
                roles[assiston::GH_Z] = Role::GhZ;
            }
            DeviceModel::Overconstrained5Dof => {
                roles[oc5::SHOULDER_FLEXION] = Role::Joint(0);
                offset[oc5::SHOULDER_FLEXION] = core::f64::consts::FRAC_PI_2;
                roles[oc5::SHOULDER_ABDUCTION] = Role::Joint(1);
                roles[oc5::IE_ROTATION] = Role::Joint(2);
                roles[oc5::ELBOW] = Role::Joint(3);
                roles[oc5::PRONATION] = Role::Joint(4);
            }
        }
        let dof_count = description.dofs.len().min(MAX_DOFS);
        let mut home = [0.0; MAX_DOFS];
        for (h, v) in home.iter_mut().zip(description.home) {
            *h = *v;
        }
        Self {
            model: description.model,
            dof_count,
            params,
            roles,
            offset,
            home,
            targets: TargetBuffer::new(),
            velocities: TargetBuffer::new(),
            // Strapped in at rest, as the runtime asks between exercises.
            instruction: Instruction::resting_on(description),
            effort_now: params
                .voluntary
                .instructed_effort(Instruction::resting_on(description)),
            effort_t_s: f64::NAN,
            rng: SplitMix64::new(seed),
            noise: [0.0; MAX_DOFS],
            noise_bin: None,
            weight_at: Cell::new(None),
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> &PatientParams {
        &self.params
    }

    /// The device model this patient is strapped into.
    pub fn model(&self) -> DeviceModel {
        self.model
    }

    /// Changes how hard the patient tries (clamped to 0..1; NaN → 0), e.g. between exercises.
    pub fn set_effort(&mut self, effort: f64) {
        self.params.voluntary.effort = if effort.is_nan() {
            0.0
        } else {
            effort.clamp(0.0, 1.0)
        };
    }

    /// Scapular upward rotation at humeral elevation `elevation_rad` (SH rhythm), rad.
    pub fn scapular_rotation_rad(&self, elevation_rad: f64) -> f64 {
        girdle::scapular_rotation(&self.params.girdle, elevation_rad).0
    }

    /// The shoulder girdle's GH-centre set-point `[gh_x_m, gh_z_m]` at humeral elevation
    /// `elevation_rad` (AssistOn-Arm coordinates, relative to the GH rest position).
    pub fn girdle_target_m(&self, elevation_rad: f64) -> [f64; 2] {
        girdle::target(&self.params.girdle, elevation_rad).0
    }

    /// The relaxed posture in device coordinates: every joint at its rest angle, the GH centre
    /// at the girdle's set-point for that elevation; DoFs the body does not act on at home.
    /// The passive force is zero there (the weight is not).
    pub fn rest_position(&self) -> [f64; MAX_DOFS] {
        let mut q = [f64::NAN; MAX_DOFS];
        q[..self.dof_count].copy_from_slice(&self.home[..self.dof_count]);
        let rest = self.params.tissue.rest_rad.to_array();
        for dof in 0..self.dof_count {
            if let Role::Joint(j) = self.roles[dof] {
                q[dof] = rest[j] - self.offset[dof];
            }
        }
        if self.model == DeviceModel::AssistOnArm {
            let p = self.girdle_target_m(rest[0]);
            q[assiston::GH_X] = p[0];
            q[assiston::GH_Z] = p[1];
        }
        q
    }

    fn sanitized(&self, state: &BodyState) -> ([f64; MAX_DOFS], [f64; MAX_DOFS]) {
        let mut q = [0.0; MAX_DOFS];
        let mut v = [0.0; MAX_DOFS];
        for i in 0..self.dof_count {
            let p = state.position[i];
            q[i] = if p.is_finite() {
                p.clamp(-INPUT_POSITION_LIMIT, INPUT_POSITION_LIMIT)
            } else {
                self.home[i]
            };
            let w = state.velocity[i];
            v[i] = if w.is_finite() {
                w.clamp(-INPUT_VELOCITY_LIMIT, INPUT_VELOCITY_LIMIT)
            } else {
                0.0
            };
        }
        (q, v)
    }

    fn sanitized_position(&self, position: &[f64; MAX_DOFS]) -> [f64; MAX_DOFS] {
        let mut q = [0.0; MAX_DOFS];
        for i in 0..self.dof_count {
            let p = position[i];
            q[i] = if p.is_finite() {
                p.clamp(-INPUT_POSITION_LIMIT, INPUT_POSITION_LIMIT)
            } else {
                self.home[i]
            };
        }
        q
    }

    /// Advances the motor noise (first-order Gauss–Markov, unit variance) to the noise step
    /// containing `t_s`.
    fn advance_noise(&mut self, t_s: f64) {
        if !t_s.is_finite() {
            return;
        }
        let bin = (t_s / NOISE_STEP_S).floor();
        // Steps to advance: None = draw afresh from the stationary law.
        let steps = match self.noise_bin {
            Some(last) if bin <= last => Some(0usize),
            Some(last) if bin - last <= MAX_NOISE_CATCH_UP => Some((bin - last) as usize),
            _ => None,
        };
        match steps {
            // Most calls stay within the current noise step (several substeps per step).
            Some(0) => {}
            Some(steps) => {
                let tau = self.params.voluntary.motor_noise_time_constant_s;
                let a = if tau > 0.0 {
                    (-NOISE_STEP_S / tau).exp()
                } else {
                    0.0
                };
                let b = (1.0 - a * a).max(0.0).sqrt();
                for _ in 0..steps {
                    for dof in 0..self.dof_count {
                        if self.roles[dof] != Role::None {
                            self.noise[dof] = a * self.noise[dof] + b * self.rng.normal();
                        }
                    }
                }
            }
            None => {
                for dof in 0..self.dof_count {
                    if self.roles[dof] != Role::None {
                        self.noise[dof] = self.rng.normal();
                    }
                }
            }
        }
        if self.noise_bin.is_none_or(|last| bin > last) {
            self.noise_bin = Some(bin);
        }
    }

    /// The weight's generalized forces at `pose`.
    fn weight(&self, pose: &Pose) -> [f64; MAX_DOFS] {
        let mut gravity = [0.0; MAX_DOFS];
        pose.add_gravity(self.model, &self.params.segments, &mut gravity);
        gravity
    }

    /// The generalized force split by origin (see [`ForceComponents`]); advances the motor
    /// noise like [`Body::generalized_force`]. Allocation-free.
    pub fn components(&mut self, state: &BodyState, out: &mut ForceComponents) {
        *out = ForceComponents::default();
        let (q, v) = self.sanitized(state);
        self.advance_noise(state.t_s);
        let p = &self.params;
        let n = self.dof_count;

        // Weight (computed by `added_inertia` if it saw this position).
        out.gravity = match self.weight_at.get() {
            Some(w) if same_bits(&w.q, &q) => w.gravity,
            _ => self.weight(&Pose::new(self.model, &p.segments, &q)),
        };

        // Joint tissue and spasticity.
        let t = &p.tissue;
        let (rest, k, c) = (
            t.rest_rad.to_array(),
            t.stiffness_nm_per_rad.to_array(),
            t.damping_nm_s_per_rad.to_array(),
        );
        let (lo, hi, k_end) = (
            t.range_min_rad.to_array(),
            t.range_max_rad.to_array(),
            t.end_range_stiffness_nm_per_rad.to_array(),
        );
        let gain = p.spasticity.gain_nm_s_per_rad.to_array();
        // The reflex sees the stretch velocity of one latency ago (the current one until the
        // history reaches back that far).
        self.velocities.push(state.t_s, &v);
        let latency = p
            .spasticity
            .reflex_latency_s
            .clamp(0.0, MAX_REACTION_DELAY_S);
        let reflex_v = *self.velocities.at(state.t_s - latency).unwrap_or(&v);
        for dof in 0..n {
            if let Role::Joint(j) = self.roles[dof] {
                let qa = q[dof] + self.offset[dof];
                let elastic = -k[j] * (qa - rest[j])
                    + end_range(qa, lo[j], hi[j], t.end_range_margin_rad, k_end[j])
                    - end_range(rest[j], lo[j], hi[j], t.end_range_margin_rad, k_end[j]);
                let damping = -c[j] * v[dof];
                out.passive[dof] = elastic.clamp(-t.max_torque_nm, t.max_torque_nm)
                    + damping.clamp(-t.max_torque_nm, t.max_torque_nm);

                let s = STRETCH_DIRECTION[j];
                // Muscle length across the range, 0 shortest .. 1 longest: the threshold
                // falls as the muscle lengthens, so a faster stretch catches earlier.
                let span = (hi[j] - lo[j]).max(1e-6);
                let length = if s > 0.0 {
                    (qa - lo[j]) / span
                } else {
                    (hi[j] - qa) / span
                }
                .clamp(0.0, 1.0);
                let threshold = p.spasticity.threshold_rad_per_s
                    * (1.0 - p.spasticity.length_sensitivity.clamp(0.0, 1.0) * length);
                let stretch = s * reflex_v[dof] - threshold;
                if stretch > 0.0 {
                    out.spastic[dof] = -s * (gain[j] * stretch).min(p.spasticity.max_torque_nm);
                }
            }
        }

        // Shoulder girdle: SH-rhythm coupling, capsule, GH end of range.
        if self.model == DeviceModel::AssistOnArm {
            let g = &p.girdle;
            let elevation = q[assiston::FLEXION] + self.offset[assiston::FLEXION];
            let (pt, dpt) = girdle::target(g, elevation);
            let dx = q[assiston::GH_X] - pt[0];
            let dz = q[assiston::GH_Z] - pt[1];
            let (kx, kz) = girdle_stiffness(g);
            out.passive[assiston::GH_X] += -kx * dx
                + end_range(
                    q[assiston::GH_X],
                    -g.retraction_range_m,
                    g.protraction_range_m,
                    g.end_range_margin_m,
                    g.end_range_stiffness_n_per_m,
                )
                - g.damping_n_s_per_m * v[assiston::GH_X];
            out.passive[assiston::GH_Z] += -kz * dz
                + end_range(
                    q[assiston::GH_Z],
                    -g.depression_range_m,
                    g.elevation_range_m,
                    g.end_range_margin_m,
                    g.end_range_stiffness_n_per_m,
                )
                - g.damping_n_s_per_m * v[assiston::GH_Z];
            out.passive[assiston::FLEXION] += kx * dx * dpt[0] + kz * dz * dpt[1];
        }

        // Voluntary effort towards the delayed target.
        let vo = &p.voluntary;
        let instructed = vo.instructed_effort(self.instruction);
        let dt = if self.effort_t_s.is_finite() {
            (state.t_s - self.effort_t_s).clamp(0.0, 1.0)
        } else {
            0.0
        };
        self.effort_t_s = state.t_s;
        let time = if instructed < self.effort_now {
            RELAXATION_TIME_S
        } else {
            ACTIVATION_TIME_S
        };
        self.effort_now += (instructed - self.effort_now) * (1.0 - (-dt / time).exp());
        if (instructed - self.effort_now).abs() < 1e-6 {
            // Settled: exactly the instructed effort (the exponential never gets there).
            self.effort_now = instructed;
        }
        let effort = finite_or_zero(self.effort_now).clamp(0.0, 1.0);
        let drive = effort * vo.strength_fraction;
        let scale = effort / REFERENCE_EFFORT;
        let delay = vo.reaction_delay_s.clamp(0.0, MAX_REACTION_DELAY_S);
        if drive > 0.0
            && let Some((seen_s, target)) = self.targets.entry_at(state.t_s - delay)
        {
            // The target's velocity as seen (over the last 10 ms of what was shown, on the
            // times it was shown at).
            let earlier = self
                .targets
                .entry_at(state.t_s - delay - TARGET_VELOCITY_WINDOW_S)
                .filter(|(earlier_s, _)| seen_s - earlier_s > 0.0);
            let elevation = q[assiston::FLEXION] + self.offset[assiston::FLEXION];
            let (set_point, _) = girdle::target(&p.girdle, elevation);
            let kp = vo.stiffness_nm_per_rad.to_array();
            let max = vo.max_torque_nm.to_array();
            for dof in 0..n {
                let r = target[dof];
                if !r.is_finite() {
                    continue;
                }
                let r = r.clamp(-INPUT_POSITION_LIMIT, INPUT_POSITION_LIMIT);
                let target_velocity = earlier
                    .map(|(earlier_s, e)| (r - e[dof]) / (seen_s - earlier_s))
                    .filter(|w| w.is_finite())
                    .unwrap_or(0.0);
                let (command, limit) = match self.roles[dof] {
                    Role::None => continue,
                    Role::Joint(j) => (
                        scale
                            * kp[j]
                            * ((r - q[dof]) + vo.damping_time_s * (target_velocity - v[dof]))
                            - vo.gravity_compensation * out.gravity[dof],
                        drive * max[j],
                    ),
                    // Relative to the girdle's own set-point (on AssistOn-Arm only).
                    Role::GhX => (
                        scale * girdle_stiffness(&p.girdle).0 * (r - set_point[0]),
                        drive * vo.max_protraction_force_n,
                    ),
                    Role::GhZ => (
                        scale * girdle_stiffness(&p.girdle).1 * (r - set_point[1]),
                        drive * vo.max_elevation_force_n,
                    ),
                };
                let noisy = command * (1.0 + vo.motor_noise_fraction * self.noise[dof]).max(0.0);
                let limit = finite_or_zero(limit).abs();
                out.voluntary[dof] = finite_or_zero(noisy).clamp(-limit, limit);
            }
        }

        for arr in [
            &mut out.gravity,
            &mut out.passive,
            &mut out.spastic,
            &mut out.voluntary,
        ] {
            for x in arr.iter_mut() {
                *x = finite_or_zero(*x);
            }
        }
    }
}

impl Body for Patient {
    fn generalized_force(&mut self, state: &BodyState, force: &mut [f64; MAX_DOFS]) {
        let mut parts = ForceComponents::default();
        self.components(state, &mut parts);
        *force = parts.total();
    }

    fn added_inertia(&self, position: &[f64; MAX_DOFS], inertia: &mut [f64; MAX_DOFS]) {
        *inertia = [0.0; MAX_DOFS];
        let q = self.sanitized_position(position);
        let pose = Pose::new(self.model, &self.params.segments, &q);
        pose.inertia(self.model, &self.params.segments, inertia);
        for x in inertia.iter_mut() {
            *x = finite_or_zero(*x);
        }
        // The forces at this position come next (see `weight_at`).
        self.weight_at.set(Some(WeightAt {
            q,
            gravity: self.weight(&pose),
        }));
    }

    fn observe_target(&mut self, t_s: f64, target: &[f64; MAX_DOFS]) {
        self.targets.push(t_s, target);
    }

    fn observe_instruction(&mut self, _t_s: f64, instruction: Instruction) {
        self.instruction = instruction;
    }
}

/// The girdle's GH-centre set-point `[x, z]` (m, relative to rest) at humeral elevation
/// `elevation_rad` and its derivative (m/rad): the SH-rhythm model of [`GirdleParams`].
pub fn girdle_set_point(g: &GirdleParams, elevation_rad: f64) -> ([f64; 2], [f64; 2]) {
    girdle::target(g, elevation_rad)
}

/// The arm's pose at `q`, non-finite entries (DoFs the device does not report) at 0.
fn pose_at(model: DeviceModel, segments: &SegmentParams, q: &[f64; MAX_DOFS]) -> Pose {
    let mut clean = *q;
    for x in clean.iter_mut() {
        if !x.is_finite() {
            *x = 0.0;
        }
    }
    Pose::new(model, segments, &clean)
}

/// The weight of an arm with `segments` as generalized forces on the DoFs of `model` at
/// positions `q` (N·m on the joints; 0 elsewhere): what a device must supply to hold the arm.
/// Allocation-free (used inside the tick for gravity compensation).
pub fn arm_weight_force(
    model: DeviceModel,
    segments: &SegmentParams,
    q: &[f64; MAX_DOFS],
    out: &mut [f64; MAX_DOFS],
) {
    *out = [0.0; MAX_DOFS];
    pose_at(model, segments, q).add_gravity(model, segments, out);
    for x in out.iter_mut() {
        *x = finite_or_zero(*x);
    }
}

/// The diagonal inertia an arm with `segments` adds to the DoFs of `model` at positions `q`
/// (kg on GH translations, kg·m² on joints). Allocation-free.
pub fn arm_added_inertia(
    model: DeviceModel,
    segments: &SegmentParams,
    q: &[f64; MAX_DOFS],
    out: &mut [f64; MAX_DOFS],
) {
    *out = [0.0; MAX_DOFS];
    pose_at(model, segments, q).inertia(model, segments, out);
    for x in out.iter_mut() {
        *x = finite_or_zero(*x).max(0.0);
    }
}

/// Horizontal and vertical stiffness with which the girdle holds the GH centre at its
/// SH-rhythm set-point, N/m: relaxed scapulothoracic tissue in series with the capsule
/// (`k = k_s k_c / (k_s + k_c)`), so a device that moves the GH centre moves the whole
/// girdle against the softer element, while the capsule's stretch is the subluxation.
pub fn girdle_stiffness(g: &params::GirdleParams) -> (f64, f64) {
    let series = |a: f64, b: f64| if a + b > 0.0 { a * b / (a + b) } else { 0.0 };
    (
        series(
            g.scapular_horizontal_stiffness_n_per_m,
            g.horizontal_stiffness_n_per_m,
        ),
        series(
            g.scapular_vertical_stiffness_n_per_m,
            g.vertical_stiffness_n_per_m,
        ),
    )
}

/// Inferior subluxation, m: the stretch of the capsule (humeral head below the glenoid)
/// when the girdle carries `vertical_load_n` downwards (e.g. the arm's unsupported weight).
pub fn subluxation_m(g: &params::GirdleParams, vertical_load_n: f64) -> f64 {
    if g.vertical_stiffness_n_per_m > 0.0 {
        vertical_load_n.max(0.0) / g.vertical_stiffness_n_per_m
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_forces_do_not_depend_on_whether_added_inertia_saw_the_position() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let params = PatientParams::preset("mild_hemiparesis").unwrap();
        let mut state = BodyState {
            t_s: 0.25,
            position: [f64::NAN; MAX_DOFS],
            velocity: [f64::NAN; MAX_DOFS],
        };
        for i in 0..d.dofs.len() {
            state.position[i] = d.home[i] + 0.05 * (i as f64 + 1.0).sin();
            state.velocity[i] = 0.3 * (i as f64).cos();
        }
        let mut elsewhere = state.position;
        elsewhere[assiston::FLEXION] += 0.1;
        let (mut a, mut b, mut c) = (
            Patient::new(&d, params, 3),
            Patient::new(&d, params, 3),
            Patient::new(&d, params, 3),
        );
        let mut inertia = [0.0; MAX_DOFS];
        a.added_inertia(&state.position, &mut inertia);
        c.added_inertia(&elsewhere, &mut inertia);
        let (mut fa, mut fb, mut fc) = ([0.0; MAX_DOFS], [0.0; MAX_DOFS], [0.0; MAX_DOFS]);
        a.generalized_force(&state, &mut fa);
        b.generalized_force(&state, &mut fb);
        c.generalized_force(&state, &mut fc);
        assert!(fa[assiston::FLEXION] != 0.0);
        for i in 0..MAX_DOFS {
            assert_eq!(fa[i].to_bits(), fb[i].to_bits(), "DoF {i}");
            assert_eq!(fc[i].to_bits(), fb[i].to_bits(), "DoF {i}");
        }
    }
}
