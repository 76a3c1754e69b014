//! Mechanical work at the human–device interface: who moved whom.
//!
//! Interaction power on the device (positive when the limb does work on the device):
//!
//! ```text
//! P = Σ_i F_i v_i          (over the exercise's controlled DoFs)
//! W_patient = ∫ max(0, P) dt − R,   W_device = ∫ max(0, −P) dt − R
//! active contribution = W_patient / (W_patient + W_device)
//! ```
//!
//! `R` is the energy the limb gave back, per DoF: its positive work first returns what the
//! device put in at the same position moving the other way ([`super::energy_bank`]), and
//! only the rest is the patient's — whatever is conservative (stretched tissue springing
//! back, the arm's weight as it is lowered) returns no more than it took there
//! (∮ F_cons dq = 0); what stays banked was dissipated. The exercise's path is closed too (it
//! starts and ends at rest at the same pose), so energy the limb gives back before the device
//! put any in there — the arm lowered from where it started — is matched against the deposits
//! at the end, when it has been put back. The split is per DoF (`F_i Δq_i` each), so work one
//! joint does is not cancelled by work done on another.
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
//! Returned energy is not the patient's work: before the bank, a relaxed healthy elbow moved
//! passively scored an active contribution of 0.47 and a spastic one 0.22 (headless, 74° ±
//! 34° at 0.35 Hz; the energy the device put into the stiffer limb's tissue and got back
//! counted as the limb's). Without a force sensor the interaction is already net of the
//! modelled loads (`Sample::modelled_effort`: the device and the nominal relaxed arm).

use super::energy_bank::{self, EnergyBank};
use crate::sample::{MAX_DOFS, MAX_FORCES, Sample};

/// Below this much total work, J, no share is reported (nothing moved).
pub const MIN_WORK_J: f64 = 1e-3;

/// Share of the model an interaction is net of (`Sample::modelled_effort` read from the
/// effort, `Sample::limb_model_effort` from a sensor) within which it is taken for the model's
/// own error, not the limb's work: the compensation deliberately leaves 10 % of the calibrated
/// friction to the impedance, and its limb is the nominal healthy arm. Dimensionless, 0.1.
pub const MODEL_TOLERANCE: f64 = 0.1;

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
    /// `−(effort − modelled_effort)[dof]`: minus what the controller commands on the DoF
    /// beyond the modelled loads (the device's own dynamics, the nominal relaxed arm it
    /// carries) — the limb's resistance beyond a relaxed healthy arm's, net of its weight.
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

/// How long into an exercise the tare is taken, s: the limb settles after the instruction
/// (a patient asked to relax lets go of the arm, the device takes its weight) while the
/// reference has not yet moved (the amplitude ramp starts from zero). Interaction read from a
/// sensor is not known before it.
pub const TARE_SETTLE_S: f64 = 0.25;

/// The readings at the start of an exercise, [`TARE_SETTLE_S`] into it (the limb at rest in
/// the cuffs; its resting load is not interaction): per force channel its reading, and per
/// DoF the load of the limb model the device carries (`Sample::limb_model_effort`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tare {
    force: [f64; MAX_FORCES],
    limb_model: [f64; MAX_DOFS],
    settled: bool,
}

impl Default for Tare {
    fn default() -> Self {
        Self {
            force: [f64::NAN; MAX_FORCES],
            limb_model: [f64::NAN; MAX_DOFS],
            settled: false,
        }
    }
}

impl Tare {
    /// Follows each channel's reading in `force` (index = force channel) and each DoF's limb
    /// model load in `limb_model` (index = DoF, as the caller numbers them) up to
    /// [`TARE_SETTLE_S`] of exercise time `exercise_t_s`, then keeps them (a channel or DoF
    /// without a finite value by then takes its first). Call once per sample, in order, from
    /// the exercise's first.
    pub fn observe(&mut self, exercise_t_s: f64, force: &[f64], limb_model: &[f64]) {
        let follow = !self.settled;
        if exercise_t_s >= TARE_SETTLE_S {
            self.settled = true;
        }
        for (tare, &reading) in self.force.iter_mut().zip(force) {
            if (follow || tare.is_nan()) && reading.is_finite() {
                *tare = reading;
            }
        }
        for (tare, &load) in self.limb_model.iter_mut().zip(limb_model) {
            if (follow || tare.is_nan()) && load.is_finite() {
                *tare = load;
            }
        }
    }

    /// The tare of channel `channel` (NaN before it is taken).
    pub fn of(&self, channel: usize) -> f64 {
        if !self.settled {
            return f64::NAN;
        }
        self.force.get(channel).copied().unwrap_or(f64::NAN)
    }

    /// The limb model's load on DoF `dof` at the tare (NaN before it is taken).
    pub fn limb_model(&self, dof: usize) -> f64 {
        if !self.settled {
            return f64::NAN;
        }
        self.limb_model.get(dof).copied().unwrap_or(f64::NAN)
    }
}

/// One DoF's inputs to [`interaction_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DofLoad {
    /// The DoF's index in the numbering of [`Tare::observe`]'s `limb_model`.
    pub dof: usize,
    /// What the drives apply beyond the modelled loads, `Sample::effort −
    /// Sample::modelled_effort`.
    pub effort_beyond_model: f64,
    /// The limb model's load the device carries, `Sample::limb_model_effort`.
    pub limb_model: f64,
}

/// The generalized force the limb exerts on the device along one DoF beyond what a relaxed
/// healthy arm would (N on `_m`, N·m on `_rad` DoFs): for [`ForceSource::Sensor`]`(c)`,
/// `force[c] − tare[c]` plus the change of the carried limb model's load since the tare (the
/// sensor reads a relaxed arm's weight as it is lifted; where the device carries no limb
/// model the change is 0); for [`ForceSource::Effort`], `−effort_beyond_model`. NaN where an
/// input is (a channel beyond `force`, an effort the device does not command).
pub fn interaction_of(source: ForceSource, load: DofLoad, force: &[f64], tare: &Tare) -> f64 {
    match source {
        ForceSource::Sensor(c) => {
            let expected = load.limb_model - tare.limb_model(load.dof);
            let expected = if expected.is_finite() { expected } else { 0.0 };
            force.get(c).map_or(f64::NAN, |f| f - tare.of(c) + expected)
        }
        ForceSource::Effort => -load.effort_beyond_model,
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
    /// Per DoF of `dofs` (same order): energy the device put into the limb that the limb may
    /// still give back.
    banks: Vec<EnergyBank>,
    /// Largest |F_i| and Σ F_i² over the finite samples, per DoF (index = DoF).
    peak: [f64; MAX_DOFS],
    sq_sum: [f64; MAX_DOFS],
    finite: [u64; MAX_DOFS],
}

impl WorkAccumulator {
    /// Work over `dofs` (DoF index and its force source; at most [`MAX_DOFS`]); `angle` tells
    /// a rotational DoF from a translation. Allocates the energy banks.
    pub(crate) fn new(dofs: &[(usize, ForceSource)], angle: impl Fn(usize) -> bool) -> Self {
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
            banks: dofs[..count]
                .iter()
                .map(|&(dof, _)| {
                    EnergyBank::new(if angle(dof) {
                        energy_bank::BIN_RAD
                    } else {
                        energy_bank::BIN_M
                    })
                })
                .collect(),
            peak: [0.0; MAX_DOFS],
            sq_sum: [0.0; MAX_DOFS],
            finite: [0; MAX_DOFS],
        }
    }

    /// Adds one exercise sample.
    pub(crate) fn push(&mut self, sample: &Sample) {
        self.tare.observe(
            sample.exercise_t_s,
            &sample.force,
            &sample.limb_model_effort,
        );
        let mut force = [f64::NAN; MAX_DOFS];
        // What does work: the interaction beyond the model's tolerance where it is read from
        // the effort (a soft threshold: within it, none).
        let mut working = [f64::NAN; MAX_DOFS];
        for &(dof, source) in &self.dofs[..self.count] {
            let modelled = sample.modelled_effort[dof];
            let load = DofLoad {
                dof,
                effort_beyond_model: sample.effort[dof] - modelled,
                limb_model: sample.limb_model_effort[dof],
            };
            force[dof] = interaction_of(source, load, &sample.force, &self.tare);
            let f = force[dof];
            if f.is_finite() {
                self.peak[dof] = self.peak[dof].max(f.abs());
                self.sq_sum[dof] += f * f;
                self.finite[dof] += 1;
            }
            // Read from the effort, the interaction is net of the whole modelled load; from a
            // sensor, of the limb model's.
            let model = match source {
                ForceSource::Effort => modelled,
                ForceSource::Sensor(_) => load.limb_model,
            };
            working[dof] = if model.is_finite() {
                f.signum() * (f.abs() - MODEL_TOLERANCE * model.abs()).max(0.0)
            } else {
                f
            };
        }
        let force = working;
        if let Some((t0, q0, f0)) = &self.previous {
            let dt = sample.t_s - t0;
            if dt > 0.0 && dt.is_finite() {
                // P_i dt = F̄_i Δq_i, at the interval's mid-position.
                for (k, &(dof, _)) in self.dofs[..self.count].iter().enumerate() {
                    let dq = sample.position[dof] - q0[dof];
                    let work = 0.5 * (f0[dof] + force[dof]) * dq;
                    if !work.is_finite() {
                        continue;
                    }
                    let at = 0.5 * (sample.position[dof] + q0[dof]);
                    let bank = &mut self.banks[k];
                    if work > 0.0 {
                        let returned = bank.withdraw(at, dq, work);
                        self.device_j -= returned;
                        self.patient_j += work - returned;
                    } else {
                        self.device_j -= work;
                        bank.deposit(at, dq, -work);
                    }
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

    /// What the limb gave back before it was put in, matched at the end, J (the closed path).
    fn closing_return_j(&self) -> f64 {
        self.banks.iter().map(EnergyBank::closing_return_j).sum()
    }

    /// `W_patient`, J.
    pub(crate) fn patient_j(&self) -> f64 {
        self.patient_j - self.closing_return_j()
    }

    /// `W_device`, J.
    pub(crate) fn device_j(&self) -> f64 {
        self.device_j - self.closing_return_j()
    }

    /// `W_patient / (W_patient + W_device)`; `None` below [`MIN_WORK_J`] of total work.
    pub(crate) fn active_contribution(&self) -> Option<f64> {
        let (patient, device) = (self.patient_j(), self.device_j());
        let total = patient + device;
        (total >= MIN_WORK_J).then(|| patient / total)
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
        // Followed while the limb settles, unknown until then.
        tare.observe(0.0, &[f64::NAN, 1.0, 1.0], &[f64::NAN, 0.0, 0.0]);
        assert!(tare.of(1).is_nan());
        tare.observe(TARE_SETTLE_S, &[f64::NAN, 4.0, 1.5], &[f64::NAN, 0.0, 3.0]);
        // Then only the channels and DoFs without a tare take one.
        tare.observe(1.0, &[2.0, 9.0, 7.0], &[1.0, 5.0, 5.0]);
        assert_eq!((tare.of(0), tare.of(1), tare.of(2)), (2.0, 4.0, 1.5));
        assert_eq!(tare.limb_model(2), 3.0);
        assert!(tare.of(MAX_FORCES).is_nan());
        let force = [2.5, 3.0, 1.0];
        let load = |effort_beyond_model: f64, limb_model: f64| DofLoad {
            dof: 2,
            effort_beyond_model,
            limb_model,
        };
        assert_eq!(interaction_of(ty, load(8.0, 3.0), &force, &tare), -0.5);
        // The carried arm model's load grew by 2 N·m: the sensor's −0.5 is 1.5 beyond it.
        assert_eq!(interaction_of(ty, load(8.0, 5.0), &force, &tare), 1.5);
        assert_eq!(
            interaction_of(ForceSource::Sensor(0), load(8.0, f64::NAN), &force, &tare),
            0.5
        );
        assert_eq!(
            interaction_of(ForceSource::Effort, load(8.0, 5.0), &force, &tare),
            -8.0
        );
        assert!(interaction_of(ForceSource::Effort, load(f64::NAN, 0.0), &force, &tare).is_nan());
        assert!(interaction_of(ForceSource::Sensor(5), load(8.0, 0.0), &force, &tare).is_nan());
    }
}
