//! The boundary between a simulated device and the simulated human limb strapped into it.
//!
//! Both sides speak the device's DoF coordinates (index = `DeviceDescription::dofs`): a
//! self-aligning exoskeleton's DoFs coincide with the patient's (GH translation, shoulder
//! rotations, elbow, forearm and wrist), so the limb is described by the generalized force
//! it applies on each DoF and the inertia it adds to it. The simulator integrates device and
//! limb together; its force/torque sensors read what the limb applies through the cuffs.
//!
//! API boundary: `sim::*` plants call a [`Body`]; `crate::patient` implements it. Below both,
//! so neither imports the other for it.

use crate::device::DeviceDescription;
use crate::sample::MAX_DOFS;

/// Kinematic state of the coupled DoFs handed to the body each substep.
#[derive(Debug, Clone, Copy)]
pub struct BodyState {
    /// Simulation time, s.
    pub t_s: f64,
    /// DoF positions (SI, NaN beyond the device's DoF count).
    pub position: [f64; MAX_DOFS],
    /// DoF velocities.
    pub velocity: [f64; MAX_DOFS],
}

/// A human limb coupled to a simulated device. Called inside the simulator's substeps:
/// implementations must not allocate.
pub trait Body {
    /// Generalized force the limb applies on each DoF: N on `_m` DoFs, N·m on `_rad` DoFs,
    /// positive along the DoF. Includes the limb's weight, passive tissue forces, spastic
    /// resistance and voluntary effort. Entries the body does not act on are left at 0.
    fn generalized_force(&mut self, state: &BodyState, force: &mut [f64; MAX_DOFS]);

    /// Inertia the limb adds to each DoF (kg or kg·m², diagonal approximation at `position`).
    fn added_inertia(&self, position: &[f64; MAX_DOFS], inertia: &mut [f64; MAX_DOFS]);

    /// The exercise's visual target (the reference the therapist's screen shows), for the
    /// limb's voluntary effort; NaN where there is none.
    fn observe_target(&mut self, t_s: f64, target: &[f64; MAX_DOFS]);

    /// What the patient has been asked to do from `t_s` on (the therapist's instruction at
    /// the start and end of an exercise). A limb without a will ignores it.
    fn observe_instruction(&mut self, _t_s: f64, _instruction: Instruction) {}
}

/// What the patient has been asked to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Instruction {
    /// Hold your arm where it is shown (between exercises, at home).
    #[default]
    Hold,
    /// Relax and let the device move you (passive mode).
    Relax,
    /// Move with the on-screen target (active-assisted, active, resistive modes).
    Follow,
}

impl Instruction {
    /// What the patient is asked between exercises and in passive mode on `device`: to relax
    /// where it carries a relaxed arm, else to keep the arm light (hold it).
    pub fn resting_on(device: &DeviceDescription) -> Self {
        if device.carries_a_relaxed_arm {
            Instruction::Relax
        } else {
            Instruction::Hold
        }
    }
}

/// No limb in the device (bench tests, characterization of the device alone).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoBody;

impl Body for NoBody {
    fn generalized_force(&mut self, _state: &BodyState, _force: &mut [f64; MAX_DOFS]) {}
    fn added_inertia(&self, _position: &[f64; MAX_DOFS], _inertia: &mut [f64; MAX_DOFS]) {}
    fn observe_target(&mut self, _t_s: f64, _target: &[f64; MAX_DOFS]) {}
}
