//! Mechanical work at the human–device interface: who moved whom.
//!
//! Interaction power on the device (positive when the limb does work on the device):
//!
//! ```text
//! P = Σ_i F_i v_i          (over the exercise's controlled DoFs)
//! W_patient = ∫ max(0, P) dt,   W_device = ∫ max(0, −P) dt
//! active contribution = W_patient / (W_patient + W_device)
//! ```
//!
//! `P = Fᵀ q̇` is the power of a generalized force on generalized velocities (virtual work);
//! positive and negative work as the integrals of the positive and negative parts of power
//! are those of biomechanical joint-power analysis (Winter, *Biomechanics and Motor Control of
//! Human Movement*, 4th ed. 2009, "Mechanical work, energy and power"); the share is this
//! project's definition of how much of the movement the patient drove.
//!
//! `F_i` is the generalized force the limb exerts on the device along DoF `i`: a force/torque
//! sensor reading relative to the first sample of the exercise, or minus the commanded effort
//! (`ForceSource`). `v_i = Δq_i / Δt` is the finite difference of the measured position
//! between consecutive samples on their own time stamps, with the force taken at the
//! interval's midpoint (mean of its two samples), so each step adds `F̄ · Δq`. Terms with a
//! non-finite value are left out.
//!
//! Work is not effort: energy the limb gives back — stretched tissue and spasticity springing
//! back, the arm's weight as it is lowered (only its resting load at the start is tared) —
//! counts as patient work. A passive but stiff or heavy limb moved up and back down therefore
//! scores above 0 (headless runs, passive mode: 0.04 for a healthy GH circle, about 0.45 for a
//! severely hemiparetic arm in a 115° SH-rhythm elevation).

use crate::sample::{MAX_DOFS, MAX_FORCES, Sample};

/// Below this much total work, J, no share is reported (nothing moved).
pub const MIN_WORK_J: f64 = 1e-3;

/// Where the force the limb exerts on the device along one DoF comes from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum ForceSource {
    /// A force/torque sensor channel that reads the limb's load on the device, relative to its
    /// reading at the first sample of the exercise (the limb at rest: its resting weight is
    /// not work).
    Sensor(usize),
    /// `−effort[dof]`: minus the generalized force the controller commands on the DoF. A
    /// quasi-static estimate: it ignores the device's own inertia and friction, so it counts
    /// the work spent accelerating the device and overcoming its friction as done on the limb.
    Effort,
}

/// Running interaction work (fixed size; `push` does not allocate).
#[derive(Debug, Clone)]
pub(crate) struct WorkAccumulator {
    dofs: [(usize, ForceSource); MAX_DOFS],
    count: usize,
    /// Sensor readings at the first sample (the first finite one per channel).
    tare: [f64; MAX_FORCES],
    previous: Option<(f64, [f64; MAX_DOFS], [f64; MAX_DOFS])>,
    patient_j: f64,
    device_j: f64,
    /// Largest |F_i| and Σ F_i² over the finite samples, per DoF (index = DoF).
    peak: [f64; MAX_DOFS],
    sq_sum: [f64; MAX_DOFS],
    finite: [u64; MAX_DOFS],
}

impl WorkAccumulator {
    /// Work over `dofs` (DoF index and its force source; at most [`MAX_DOFS`]).
    pub(crate) fn new(dofs: &[(usize, ForceSource)]) -> Self {
        let mut table = [(0, ForceSource::Effort); MAX_DOFS];
        let count = dofs.len().min(MAX_DOFS);
        table[..count].copy_from_slice(&dofs[..count]);
        Self {
            dofs: table,
            count,
            tare: [f64::NAN; MAX_FORCES],
            previous: None,
            patient_j: 0.0,
            device_j: 0.0,
            peak: [0.0; MAX_DOFS],
            sq_sum: [0.0; MAX_DOFS],
            finite: [0; MAX_DOFS],
        }
    }

    /// Adds one exercise sample.
    pub(crate) fn push(&mut self, sample: &Sample) {
        for (tare, reading) in self.tare.iter_mut().zip(sample.force) {
            if tare.is_nan() && reading.is_finite() {
                *tare = reading;
            }
        }
        let mut force = [f64::NAN; MAX_DOFS];
        for &(dof, source) in &self.dofs[..self.count] {
            force[dof] = match source {
                ForceSource::Sensor(channel) => sample.force[channel] - self.tare[channel],
                ForceSource::Effort => sample.device_effort[dof] - sample.effort[dof],
            };
            let f = force[dof];
            if f.is_finite() {
                self.peak[dof] = self.peak[dof].max(f.abs());
                self.sq_sum[dof] += f * f;
                self.finite[dof] += 1;
            }
        }
        if let Some((t0, q0, f0)) = &self.previous {
            let dt = sample.t_s - t0;
            if dt > 0.0 && dt.is_finite() {
                // P dt = Σ F̄_i Δq_i.
                let mut work = 0.0;
                for &(dof, _) in &self.dofs[..self.count] {
                    let term = 0.5 * (f0[dof] + force[dof]) * (sample.position[dof] - q0[dof]);
                    if term.is_finite() {
                        work += term;
                    }
                }
                if work > 0.0 {
                    self.patient_j += work;
                } else {
                    self.device_j -= work;
                }
            }
        }
        if sample.t_s.is_finite() {
            self.previous = Some((sample.t_s, sample.position, force));
        }
    }

    /// Per DoF with a finite force: (DoF, peak |F|, RMS F), in the DoF's unit (N or N·m).
    pub(crate) fn interaction(&self) -> impl Iterator<Item = (usize, f64, f64)> + '_ {
        self.dofs[..self.count]
            .iter()
            .filter(|(dof, _)| self.finite[*dof] > 0)
            .map(|&(dof, _)| {
                (
                    dof,
                    self.peak[dof],
                    (self.sq_sum[dof] / self.finite[dof] as f64).sqrt(),
                )
            })
    }

    /// `W_patient`, J.
    pub(crate) fn patient_j(&self) -> f64 {
        self.patient_j
    }

    /// `W_device`, J.
    pub(crate) fn device_j(&self) -> f64 {
        self.device_j
    }

    /// `W_patient / (W_patient + W_device)`; `None` below [`MIN_WORK_J`] of total work.
    pub(crate) fn active_contribution(&self) -> Option<f64> {
        let total = self.patient_j + self.device_j;
        (total >= MIN_WORK_J).then(|| self.patient_j / total)
    }
}
