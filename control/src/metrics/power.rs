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
//! ([`ForceSource`], [`interaction_of`]: the one mapping the metrics and the stored telemetry's
//! `interaction.<dof>` column share). `v_i = Δq_i / Δt` is the finite difference of the
//! measured position between consecutive samples on their own time stamps, with the force
//! taken at the interval's midpoint (mean of its two samples), so each step adds `F̄ · Δq`.
//! Terms with a non-finite value are left out.
//!
//! Work is not effort: energy the limb gives back — stretched tissue and spasticity springing
//! back, the arm's weight as it is lowered (only its resting load at the start is tared) —
//! counts as patient work. A passive but stiff or heavy limb moved up and back down therefore
//! scores above 0 (headless runs, passive mode: 0.04 for a healthy GH circle, about 0.45 for a
//! severely hemiparetic arm in a 115° SH-rhythm elevation).

use crate::sample::{MAX_DOFS, MAX_FORCES, Sample};

/// Below this much total work, J, no share is reported (nothing moved).
pub const MIN_WORK_J: f64 = 1e-3;

/// DoF and its force/torque channel: the AssistOn-Arm 3RRP sensor reads the limb's load on
/// the device in these coordinates (see `sim::assiston_plant`, `AssistOnArmSim::read`), the
/// handle its torques about the forearm and wrist axes.
const INTERFACE_SENSORS: [(&str, &str); 6] = [
    ("gh_x_m", "ee_fx_n"),
    ("gh_z_m", "ee_fz_n"),
    ("flexion_rad", "ee_ty_nm"),
    ("pronation_rad", "handle_pronation_nm"),
    ("wrist_flexion_rad", "handle_wrist_flexion_nm"),
    ("wrist_deviation_rad", "handle_wrist_deviation_nm"),
];

/// Where the force the limb exerts on the device along one DoF comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ForceSource {
    /// A force/torque sensor channel that reads the limb's load on the device, relative to its
    /// reading at the first sample of the exercise (the limb at rest: its resting weight is
    /// not work).
    Sensor(usize),
    /// `−effort[dof]`: minus the generalized force the controller commands on the DoF. A
    /// quasi-static estimate: it ignores the device's own inertia and friction, so it counts
    /// the work spent accelerating the device and overcoming its friction as done on the limb.
    Effort,
}

impl ForceSource {
    /// The source for the DoF named `dof`: its interface sensor channel where the device has
    /// one (`channel` finds a force channel's index by name), else [`ForceSource::Effort`].
    pub fn of_dof(dof: &str, channel: impl Fn(&str) -> Option<usize>) -> Self {
        INTERFACE_SENSORS
            .iter()
            .find(|(name, _)| *name == dof)
            .and_then(|(_, c)| channel(c))
            .map_or(ForceSource::Effort, ForceSource::Sensor)
    }
}

/// The force/torque readings at the start of an exercise: per channel, its first finite
/// reading (the limb at rest in the cuffs; its resting load is not interaction).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tare([f64; MAX_FORCES]);

impl Default for Tare {
    fn default() -> Self {
        Self([f64::NAN; MAX_FORCES])
    }
}

impl Tare {
    /// Takes each channel's reading in `force` (index = force channel) as its tare if it has
    /// none yet. Call once per sample, in order, from the exercise's first.
    pub fn observe(&mut self, force: &[f64]) {
        for (tare, &reading) in self.0.iter_mut().zip(force) {
            if tare.is_nan() && reading.is_finite() {
                *tare = reading;
            }
        }
    }

    /// The tare of channel `channel` (NaN before its first finite reading).
    pub fn of(&self, channel: usize) -> f64 {
        self.0.get(channel).copied().unwrap_or(f64::NAN)
    }
}

/// The generalized force the limb exerts on the device along one DoF (N on `_m`, N·m on
/// `_rad` DoFs): `force[c] − tare[c]` for [`ForceSource::Sensor`]`(c)`, `−effort` for
/// [`ForceSource::Effort`] (`effort`: what the drives apply to the limb, the commanded effort
/// less the part spent on the device itself, `Sample::effort − Sample::device_effort`). NaN
/// where an input is (a channel beyond `force`, an effort the device does not command).
pub fn interaction_of(source: ForceSource, effort: f64, force: &[f64], tare: &Tare) -> f64 {
    match source {
        ForceSource::Sensor(c) => force.get(c).map_or(f64::NAN, |f| f - tare.of(c)),
        ForceSource::Effort => -effort,
    }
}

/// Running interaction work (fixed size; `push` does not allocate).
#[derive(Debug, Clone)]
pub(crate) struct WorkAccumulator {
    dofs: [(usize, ForceSource); MAX_DOFS],
    count: usize,
    /// Sensor readings at the first sample (the first finite one per channel).
    tare: Tare,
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
            tare: Tare::default(),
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
        self.tare.observe(&sample.force);
        let mut force = [f64::NAN; MAX_DOFS];
        for &(dof, source) in &self.dofs[..self.count] {
            force[dof] = interaction_of(
                source,
                sample.effort[dof] - sample.device_effort[dof],
                &sample.force,
                &self.tare,
            );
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sensed_dof_reads_its_channel_from_the_tare_and_the_others_minus_the_effort() {
        let channels = ["ee_fx_n", "ee_fz_n", "ee_ty_nm"];
        let index = |c: &str| channels.iter().position(|n| *n == c);
        let ty = ForceSource::of_dof("flexion_rad", index);
        assert_eq!(ty, ForceSource::Sensor(2));
        assert_eq!(ForceSource::of_dof("elbow_rad", index), ForceSource::Effort);
        // A sensor the device lacks: the effort stands in.
        assert_eq!(
            ForceSource::of_dof("pronation_rad", index),
            ForceSource::Effort
        );

        let mut tare = Tare::default();
        tare.observe(&[f64::NAN, 4.0, 1.5]);
        tare.observe(&[2.0, 9.0, 7.0]); // only the channel without a tare takes one
        assert_eq!((tare.of(0), tare.of(1), tare.of(2)), (2.0, 4.0, 1.5));
        assert!(tare.of(MAX_FORCES).is_nan());
        let force = [2.5, 3.0, 1.0];
        assert_eq!(interaction_of(ty, 8.0, &force, &tare), -0.5);
        assert_eq!(
            interaction_of(ForceSource::Sensor(0), 8.0, &force, &tare),
            0.5
        );
        assert_eq!(
            interaction_of(ForceSource::Effort, 8.0, &force, &tare),
            -8.0
        );
        assert!(interaction_of(ForceSource::Effort, f64::NAN, &force, &tare).is_nan());
        assert!(interaction_of(ForceSource::Sensor(5), 8.0, &force, &tare).is_nan());
    }
}
