//! Exercise metrics, computed off the tick from the [`Sample`] stream (the server does this for
//! sessions; headless simulations use the same code).
//!
//! [`MetricsAccumulator::push`] runs once per sample and does not allocate: running sums in
//! fixed arrays, plus the 100 Hz resampled positions of the controlled DoFs in buffers
//! allocated once in [`MetricsAccumulator::new`] (up to [`RESAMPLED_CAPACITY_S`]). Everything
//! spectral (SPARC) happens in [`MetricsAccumulator::finish`], which may allocate.
//!
//! Modules: [`sparc`] (smoothness), [`power`] (interaction work), [`sh_rhythm`] (model-based
//! GH:scapulothoracic ratio), [`range`] (range of motion over the exercise's movement).

pub mod energy_bank;
pub mod power;
pub mod range;
pub mod sh_rhythm;
pub mod sparc;

use std::collections::BTreeMap;

use crate::device::DeviceDescription;
use crate::exercise::{ExercisePlan, ExerciseType};
use crate::safety::SafetyKind;
use crate::sample::{MAX_DOFS, Sample};

use power::{ForceSource, WorkAccumulator};
use range::RangeAccumulator;
use sh_rhythm::ShRhythmEstimator;
use sparc::{Binner, RESAMPLE_HZ};

/// Longest stretch of an exercise whose resampled positions are kept for SPARC, s: the longest
/// exercise (30 min) plus 10 min of pauses. Later samples do not enter SPARC.
pub const RESAMPLED_CAPACITY_S: f64 = 2400.0;
/// Shortest window SPARC is computed over, s.
pub const MIN_SPARC_WINDOW_S: f64 = 0.1;

/// Every [`SafetyKind`], in the order of [`safety_index`].
const SAFETY_KINDS: [SafetyKind; 11] = [
    SafetyKind::PositionLimit,
    SafetyKind::VelocityLimit,
    SafetyKind::TorqueLimit,
    SafetyKind::ForceLimit,
    SafetyKind::SensorFault,
    SafetyKind::Estop,
    SafetyKind::ProtectiveStop,
    SafetyKind::LoopOverrun,
    SafetyKind::Deadman,
    SafetyKind::ActuatorFault,
    SafetyKind::RecordingFailed,
];

fn safety_index(kind: SafetyKind) -> usize {
    match kind {
        SafetyKind::PositionLimit => 0,
        SafetyKind::VelocityLimit => 1,
        SafetyKind::TorqueLimit => 2,
        SafetyKind::ForceLimit => 3,
        SafetyKind::SensorFault => 4,
        SafetyKind::Estop => 5,
        SafetyKind::ProtectiveStop => 6,
        SafetyKind::LoopOverrun => 7,
        SafetyKind::Deadman => 8,
        SafetyKind::ActuatorFault => 9,
        SafetyKind::RecordingFailed => 10,
    }
}

/// Excursion of the GH centre on the AssistOn-Arm, m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct GhTranslationRange {
    /// max − min of the measured `gh_x_m` (protraction/retraction), m.
    pub x: f64,
    /// max − min of the measured `gh_z_m` (elevation/depression), m.
    pub z: f64,
    /// Length of the path of the GH centre in the x–z plane, `Σ |p_k − p_{k−1}|` over its
    /// positions averaged in 10 ms bins (the bins keep encoder quantisation jitter out of the
    /// length), m.
    pub path: f64,
}

/// What a clinician reads after an exercise. Serialises to a flat JSON object, e.g.
/// `{"duration_s":10.0,"samples":10001,"repetitions":5,"rms_error":{"gh_x_m":0.0003,...},
///   "max_abs_error":{...},"range_of_motion":{"gh_x_m":0.04,...},"peak_interaction_force_n":0.4,
///   "smoothness_sparc":{"gh_x_m":-1.9,...},
///   "gh_translation_range_m":{"x":0.03,"z":0.03,"path":0.19},
///   "sh_ratio":null,"sh_ratio_note":null,
///   "active_contribution":0.04,"patient_work_j":0.13,"device_work_j":3.0,
///   "mean_assistance":1.0,"final_assistance":1.0,"safety_events":0,"safety_event_kinds":{}}`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExerciseMetrics {
    /// From the first to the last sample of the exercise, s.
    pub duration_s: f64,
    /// Samples counted.
    pub samples: u64,
    /// Completed cycles.
    pub repetitions: u32,
    /// RMS tracking error per controlled DoF (key = DoF name, value in its unit).
    pub rms_error: BTreeMap<String, f64>,
    /// Largest |reference − position| per controlled DoF.
    pub max_abs_error: BTreeMap<String, f64>,
    /// max − min of the measured position per recorded DoF over the exercise's movement at
    /// full amplitude: its steady phase, not the approach from home nor the return (for an
    /// exercise without a steady phase, see [`range`]).
    pub range_of_motion: BTreeMap<String, f64>,
    /// Largest change of the interaction force at the shoulder F/T sensor from its reading at
    /// the start of the exercise (the limb at rest in the cuffs), N (`null` without a sensor).
    pub peak_interaction_force_n: Option<f64>,
    /// Largest |generalized force the limb exerted on the device| per controlled DoF (key =
    /// DoF name; N on `_m`, N·m on `_rad` DoFs), from the same source as the work
    /// ([`power`]): the DoF's interface force/torque sensor relative to the exercise's first
    /// sample where it has one (`ee_fx`, `ee_fz`, `ee_ty` on the 3RRP, the handle's torque
    /// channels), else the drive's commanded effort — which also carries the device's own
    /// inertia and friction, so it bounds the limb's share from above. A spastic or stiff
    /// joint reads higher in passive mode.
    pub peak_interaction: BTreeMap<String, f64>,
    /// RMS of the same force over the exercise, per controlled DoF.
    pub rms_interaction: BTreeMap<String, f64>,
    /// Smoothness per controlled DoF (key = DoF name): SPARC, dimensionless, negative, closer to
    /// 0 is smoother (minimum jerk ≈ −1.4; see [`sparc`]) of the DoF's measured speed `|q̇|`.
    /// `q̇` is the central difference of the position resampled at 100 Hz (10 ms bin means),
    /// lightly smoothed ([`sparc::velocity_profile`]). Computed per single movement
    /// ([`sparc::movements`]: the DoF moves faster than the device's at-rest speed,
    /// `Limits::rest_speed_*`; a movement ends where the direction reverses or after a rest of
    /// [`sparc::DWELL_S`]; one cut by the start or end of the exercise is left out) and
    /// averaged over the movements, so a back-and-forth cycle scores like its two movements,
    /// not like their mixture. A shorter arrest stays inside its movement and lowers the
    /// score, as it should. A DoF without a movement is absent.
    pub smoothness_sparc: BTreeMap<String, f64>,
    /// GH-centre excursion from the measured positions (`null` on devices without the
    /// `gh_x_m` and `gh_z_m` DoFs), m.
    pub gh_translation_range_m: Option<GhTranslationRange>,
    /// GH:scapulothoracic ratio, dimensionless, for `sh_rhythm` exercises only: a model-based
    /// estimate from humeral elevation and GH-centre elevation over the complete cycles of
    /// the steady phase ([`sh_rhythm`]). Healthy ≈ 2. `null` for other exercises, and for an
    /// sh_rhythm exercise with fewer than [`sh_rhythm::MIN_STEADY_CYCLES`] steady cycles (an
    /// exercise of 3 repetitions has one), too little elevation or no girdle movement: then
    /// [`ExerciseMetrics::sh_ratio_note`] says which.
    pub sh_ratio: Option<f64>,
    /// Why an sh_rhythm exercise has no `sh_ratio`, for the clinician (e.g. "not measured: 1
    /// complete cycle(s) at full amplitude, at least 2 needed …"); `null` when it has one and
    /// for other exercises.
    pub sh_ratio_note: Option<String>,
    /// Share of the mechanical work at the human–device interface done by the patient, 0..1
    /// ([`power`]): 0 = the device moved a passive limb, 1 = the limb moved the device;
    /// `null` below 1 mJ of total work. Energy the limb gives back (tissue springs, its weight
    /// as it is lowered) counts as the patient's: a stiff or heavy passive limb scores above 0.
    pub active_contribution: Option<f64>,
    /// Work the limb did on the device, `∫ max(0, P) dt`, J.
    pub patient_work_j: f64,
    /// Work the device did on the limb, `∫ max(0, −P) dt`, J.
    pub device_work_j: f64,
    /// Mean of the finite `Sample::assistance` values, 0..1 (`null` if none).
    pub mean_assistance: Option<f64>,
    /// Last finite `Sample::assistance`, 0..1 (`null` if none).
    pub final_assistance: Option<f64>,
    /// Safety events during the exercise.
    pub safety_events: u32,
    /// The same, per kind (`SafetyKind::as_str`; kinds that did not occur are absent).
    pub safety_event_kinds: BTreeMap<String, u32>,
}

/// Running sums for [`ExerciseMetrics`] (fixed size; `push` does not allocate).
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    names: [&'static str; MAX_DOFS],
    controlled: &'static [usize],
    interaction: Option<(usize, usize)>,
    token: Option<u64>,
    samples: u64,
    first_t_s: f64,
    last_t_s: f64,
    repetitions: u32,
    error_sq_sum: [f64; MAX_DOFS],
    error_count: [u64; MAX_DOFS],
    error_max: [f64; MAX_DOFS],
    range: RangeAccumulator,
    peak_force_n: f64,
    force_at_start: [f64; 2],
    /// At-rest speed per DoF, in its unit per second (SPARC windows below it are left out).
    rest_speed: [f64; MAX_DOFS],
    /// 10 ms bin means of every position.
    binner: Binner<MAX_DOFS>,
    /// Bin means of each controlled DoF (parallel to `controlled`), index = bin since the first
    /// sample; NaN for a bin without a finite position. Capacity allocated in `new`.
    resampled: Vec<Vec<f32>>,
    resampled_capacity: usize,
    /// `gh_x_m`, `gh_z_m` indices.
    gh: Option<(usize, usize)>,
    gh_min: [f64; 2],
    gh_max: [f64; 2],
    gh_path_m: f64,
    gh_last_bin_mean: Option<[f64; 2]>,
    /// `flexion_rad`, `gh_z_m` indices and the estimator (sh_rhythm exercises only).
    sh: Option<(usize, usize, ShRhythmEstimator)>,
    work: WorkAccumulator,
    assistance_sum: f64,
    assistance_count: u64,
    assistance_last: f64,
    safety: [u32; SAFETY_KINDS.len()],
}

impl MetricsAccumulator {
    /// Accumulator for `plan` on `description`; counts the samples of the first exercise token
    /// it sees (use [`MetricsAccumulator::for_token`] to name it). Allocates the resampling
    /// buffers (4 bytes per 10 ms per controlled DoF, [`RESAMPLED_CAPACITY_S`]).
    pub fn new(description: &DeviceDescription, plan: &ExercisePlan) -> Self {
        let mut m = Self::build(
            description,
            plan.exercise_type(),
            plan.controlled_dofs(),
            plan.recorded_dofs(),
        );
        m.range = RangeAccumulator::for_plan(plan.recorded_dofs(), plan);
        m
    }

    /// Accumulator that only counts samples of exercise `token`.
    pub fn for_token(description: &DeviceDescription, plan: &ExercisePlan, token: u64) -> Self {
        let mut m = Self::new(description, plan);
        m.token = Some(token);
        m
    }

    /// [`MetricsAccumulator::new`] from the parts of a plan it uses.
    pub(crate) fn build(
        description: &DeviceDescription,
        exercise_type: ExerciseType,
        controlled: &'static [usize],
        recorded: &'static [usize],
    ) -> Self {
        let mut names = [""; MAX_DOFS];
        for (n, d) in names.iter_mut().zip(description.dofs) {
            *n = d.name;
        }
        let mut rest_speed = [f64::INFINITY; MAX_DOFS];
        for (r, d) in rest_speed.iter_mut().zip(description.dofs) {
            *r = if d.unit == "m" {
                description.limits.rest_speed_m_per_s
            } else {
                description.limits.rest_speed_rad_per_s
            };
        }
        let interaction = match (
            description.force_index("ee_fx_n"),
            description.force_index("ee_fz_n"),
        ) {
            (Some(x), Some(z)) => Some((x, z)),
            _ => None,
        };
        let gh = match (
            description.dof_index("gh_x_m"),
            description.dof_index("gh_z_m"),
        ) {
            (Some(x), Some(z)) => Some((x, z)),
            _ => None,
        };
        let sh = match (
            exercise_type,
            description.dof_index("flexion_rad"),
            description.dof_index("gh_z_m"),
        ) {
            (ExerciseType::ShRhythm, Some(theta), Some(z)) => {
                Some((theta, z, ShRhythmEstimator::new()))
            }
            _ => None,
        };
        let mut sources = [(0, ForceSource::Effort); MAX_DOFS];
        let controlled = &controlled[..controlled.len().min(MAX_DOFS)];
        for (s, &dof) in sources.iter_mut().zip(controlled) {
            let name = description.dofs.get(dof).map_or("", |d| d.name);
            *s = (
                dof,
                ForceSource::of_dof(name, |c| description.force_index(c)),
            );
        }
        let resampled_capacity = (RESAMPLED_CAPACITY_S * RESAMPLE_HZ) as usize;
        Self {
            names,
            controlled,
            interaction,
            token: None,
            samples: 0,
            first_t_s: 0.0,
            last_t_s: 0.0,
            repetitions: 0,
            error_sq_sum: [0.0; MAX_DOFS],
            error_count: [0; MAX_DOFS],
            error_max: [0.0; MAX_DOFS],
            range: RangeAccumulator::new(recorded, None),
            peak_force_n: 0.0,
            force_at_start: [0.0; 2],
            rest_speed,
            binner: Binner::new(),
            resampled: controlled
                .iter()
                .map(|_| Vec::with_capacity(resampled_capacity))
                .collect(),
            resampled_capacity,
            gh,
            gh_min: [f64::INFINITY; 2],
            gh_max: [f64::NEG_INFINITY; 2],
            gh_path_m: 0.0,
            gh_last_bin_mean: None,
            sh,
            work: WorkAccumulator::new(&sources[..controlled.len()], |dof| {
                description.dofs.get(dof).is_some_and(|d| d.unit != "m")
            }),
            assistance_sum: 0.0,
            assistance_count: 0,
            assistance_last: f64::NAN,
            safety: [0; SAFETY_KINDS.len()],
        }
    }

    /// Adds one sample (ignored unless it belongs to the exercise).
    pub fn push(&mut self, sample: &Sample) {
        if sample.exercise_token == 0 {
            return;
        }
        match self.token {
            None => self.token = Some(sample.exercise_token),
            Some(t) if t != sample.exercise_token => return,
            Some(_) => {}
        }
        if self.samples == 0 {
            self.first_t_s = sample.t_s;
        }
        self.samples += 1;
        self.last_t_s = sample.t_s;
        self.repetitions = self.repetitions.max(sample.rep);
        for &i in self.controlled {
            let e = sample.reference[i] - sample.position[i];
            if e.is_finite() {
                self.error_sq_sum[i] += e * e;
                self.error_count[i] += 1;
                self.error_max[i] = self.error_max[i].max(e.abs());
            }
        }
        self.range.push(sample);
        if let Some((x, z)) = self.interaction {
            if self.samples == 1 {
                // The exercise starts at rest: its first reading is the limb's resting load.
                self.force_at_start = [sample.force[x], sample.force[z]];
            }
            let (dx, dz) = (
                sample.force[x] - self.force_at_start[0],
                sample.force[z] - self.force_at_start[1],
            );
            // `hypot(dx, dz) <= √2 · max(|dx|, |dz|)`: below the peak by that bound (with room
            // for `hypot`'s sub-ulp error) it cannot raise the peak, so the slow libm `hypot`
            // is skipped. The same peak for every input (a NaN in one term makes `max` take the
            // other; both NaN give a NaN bound, and a NaN `hypot` never counted).
            if 1.5 * dx.abs().max(dz.abs()) >= self.peak_force_n {
                let f = dx.hypot(dz);
                if f.is_finite() {
                    self.peak_force_n = self.peak_force_n.max(f);
                }
            }
        }

        if let Some((bin, mean)) = self.binner.push(sample.t_s, &sample.position) {
            self.close_bin(bin, &mean);
        }
        if let Some((x, z)) = self.gh {
            for (k, p) in [sample.position[x], sample.position[z]]
                .into_iter()
                .enumerate()
            {
                if p.is_finite() {
                    self.gh_min[k] = self.gh_min[k].min(p);
                    self.gh_max[k] = self.gh_max[k].max(p);
                }
            }
        }
        if let Some((theta, z, sh)) = self.sh.as_mut() {
            // The limb's vertical load on the device (the interface sensor, on the 3RRP).
            let force_n = self.interaction.map_or(0.0, |(_, fz)| sample.force[fz]);
            sh.push(
                sample.phase,
                sample.rep,
                sample.position[*theta],
                sample.position[*z],
                force_n,
            );
        }
        self.work.push(sample);
        if sample.assistance.is_finite() {
            self.assistance_sum += sample.assistance;
            self.assistance_count += 1;
            self.assistance_last = sample.assistance;
        }
    }

    /// Counts a safety event of the exercise (the caller decides which events belong to it).
    pub fn push_event(&mut self, kind: SafetyKind) {
        let n = &mut self.safety[safety_index(kind)];
        *n = n.saturating_add(1);
    }

    /// Stores the means of a closed 10 ms bin (allocation-free: within the buffers' capacity).
    fn close_bin(&mut self, bin: u64, mean: &[f64; MAX_DOFS]) {
        for (buffer, &dof) in self.resampled.iter_mut().zip(self.controlled) {
            // Bins without samples (a gap in the stream) stay NaN; `finish` bridges them.
            while (buffer.len() as u64) < bin && buffer.len() < self.resampled_capacity {
                buffer.push(f32::NAN);
            }
            if buffer.len() as u64 == bin && buffer.len() < self.resampled_capacity {
                buffer.push(mean[dof] as f32);
            }
        }
        if let Some((x, z)) = self.gh {
            self.gh_path_m += gh_step(&mut self.gh_last_bin_mean, [mean[x], mean[z]]);
        }
    }

    /// The metrics so far.
    pub fn finish(&self) -> ExerciseMetrics {
        let mut rms_error = BTreeMap::new();
        let mut max_abs_error = BTreeMap::new();
        for &i in self.controlled {
            if self.error_count[i] > 0 {
                rms_error.insert(
                    self.names[i].to_string(),
                    (self.error_sq_sum[i] / self.error_count[i] as f64).sqrt(),
                );
                max_abs_error.insert(self.names[i].to_string(), self.error_max[i]);
            }
        }
        let range_of_motion = self
            .range
            .ranges()
            .map(|(i, r)| (self.names[i].to_string(), r))
            .collect();
        let pending = self.binner.pending();
        let gh_translation_range_m = self.gh.map(|(x, z)| {
            let mut path = self.gh_path_m;
            if let Some((_, mean)) = pending {
                path += gh_step(&mut self.gh_last_bin_mean.clone(), [mean[x], mean[z]]);
            }
            let range = |k: usize| {
                if self.gh_max[k] >= self.gh_min[k] {
                    self.gh_max[k] - self.gh_min[k]
                } else {
                    0.0
                }
            };
            GhTranslationRange {
                x: range(0),
                z: range(1),
                path,
            }
        });
        let mut safety_event_kinds = BTreeMap::new();
        for (kind, &n) in SAFETY_KINDS.iter().zip(&self.safety) {
            if n > 0 {
                safety_event_kinds.insert(kind.as_str().to_string(), n);
            }
        }
        let sh_ratio = self.sh.as_ref().map(|(_, _, sh)| sh.ratio());
        ExerciseMetrics {
            duration_s: if self.samples > 0 {
                self.last_t_s - self.first_t_s
            } else {
                0.0
            },
            samples: self.samples,
            repetitions: self.repetitions,
            rms_error,
            max_abs_error,
            range_of_motion,
            peak_interaction_force_n: self.interaction.map(|_| self.peak_force_n),
            peak_interaction: self
                .work
                .interaction()
                .map(|(dof, peak, _)| (self.names[dof].to_string(), peak))
                .collect(),
            rms_interaction: self
                .work
                .interaction()
                .map(|(dof, _, rms)| (self.names[dof].to_string(), rms))
                .collect(),
            smoothness_sparc: self.smoothness(pending),
            gh_translation_range_m,
            sh_ratio: sh_ratio.and_then(Result::ok),
            sh_ratio_note: sh_ratio.and_then(Result::err).map(|why| why.explain()),
            active_contribution: self.work.active_contribution(),
            patient_work_j: self.work.patient_j(),
            device_work_j: self.work.device_j(),
            mean_assistance: (self.assistance_count > 0)
                .then(|| self.assistance_sum / self.assistance_count as f64),
            final_assistance: self
                .assistance_last
                .is_finite()
                .then_some(self.assistance_last),
            safety_events: self.safety.iter().fold(0u32, |a, &n| a.saturating_add(n)),
            safety_event_kinds,
        }
    }

    /// SPARC per controlled DoF (see [`ExerciseMetrics::smoothness_sparc`]).
    fn smoothness(&self, pending: Option<(u64, [f64; MAX_DOFS])>) -> BTreeMap<String, f64> {
        let mut out = BTreeMap::new();
        let min_window = (MIN_SPARC_WINDOW_S * RESAMPLE_HZ).ceil() as usize;
        for (buffer, &dof) in self.resampled.iter().zip(self.controlled) {
            let mut position: Vec<f64> = buffer.iter().map(|&p| f64::from(p)).collect();
            if let Some((bin, mean)) = pending {
                let bin = (bin as usize).min(self.resampled_capacity);
                if bin >= position.len() && bin < self.resampled_capacity {
                    position.resize(bin, f64::NAN);
                    position.push(mean[dof]);
                }
            }
            if !sparc::fill_gaps(&mut position) {
                continue;
            }
            let velocity = sparc::velocity_profile(&position, RESAMPLE_HZ);
            let speed: Vec<f64> = velocity.iter().map(|v| v.abs()).collect();
            let values: Vec<f64> = sparc::movements(&velocity, self.rest_speed[dof], RESAMPLE_HZ)
                .into_iter()
                .filter(|(a, b)| b - a >= min_window)
                .filter_map(|(a, b)| sparc::sparc(&speed[a..b], RESAMPLE_HZ))
                .collect();
            if !values.is_empty() {
                out.insert(
                    self.names[dof].to_string(),
                    values.iter().sum::<f64>() / values.len() as f64,
                );
            }
        }
        out
    }
}

/// Path length added by the next GH bin mean `p` (0 if it is not finite), m.
fn gh_step(last: &mut Option<[f64; 2]>, p: [f64; 2]) -> f64 {
    if !(p[0].is_finite() && p[1].is_finite()) {
        return 0.0;
    }
    let step = last.map_or(0.0, |q| (p[0] - q[0]).hypot(p[1] - q[1]));
    *last = Some(p);
    step
}

#[cfg(test)]
mod tests;
