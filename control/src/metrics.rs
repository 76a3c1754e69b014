//! Exercise metrics, computed off the tick from the [`Sample`] stream (the server does this for
//! sessions; headless simulations use the same code).

use std::collections::BTreeMap;

use crate::device::DeviceDescription;
use crate::exercise::ExercisePlan;
use crate::runtime::{MAX_DOFS, Sample};

/// What a clinician reads after an exercise. Serialises to a flat JSON object, e.g.
/// `{"duration_s":10.0,"samples":10001,"repetitions":5,"rms_error":{"gh_x_m":0.0003,...},
///   "max_abs_error":{...},"range_of_motion":{"gh_x_m":0.04,...},"peak_interaction_force_n":0.4}`.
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
    /// max − min of the measured position per recorded DoF.
    pub range_of_motion: BTreeMap<String, f64>,
    /// Largest change of the interaction force at the shoulder F/T sensor from its reading at
    /// the start of the exercise (the limb at rest in the cuffs), N (`null` without a sensor).
    pub peak_interaction_force_n: Option<f64>,
}

/// Running sums for [`ExerciseMetrics`] (fixed size; `push` does not allocate).
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    names: [&'static str; MAX_DOFS],
    controlled: &'static [usize],
    recorded: &'static [usize],
    interaction: Option<(usize, usize)>,
    token: Option<u64>,
    samples: u64,
    first_t_s: f64,
    last_t_s: f64,
    repetitions: u32,
    error_sq_sum: [f64; MAX_DOFS],
    error_count: [u64; MAX_DOFS],
    error_max: [f64; MAX_DOFS],
    min: [f64; MAX_DOFS],
    max: [f64; MAX_DOFS],
    peak_force_n: f64,
    force_at_start: [f64; 2],
}

impl MetricsAccumulator {
    /// Accumulator for `plan` on `description`; counts the samples of the first exercise token
    /// it sees (use [`MetricsAccumulator::for_token`] to name it).
    pub fn new(description: &DeviceDescription, plan: &ExercisePlan) -> Self {
        let mut names = [""; MAX_DOFS];
        for (n, d) in names.iter_mut().zip(description.dofs) {
            *n = d.name;
        }
        let interaction = match (
            description.force_index("ee_fx_n"),
            description.force_index("ee_fz_n"),
        ) {
            (Some(x), Some(z)) => Some((x, z)),
            _ => None,
        };
        Self {
            names,
            controlled: plan.controlled_dofs(),
            recorded: plan.recorded_dofs(),
            interaction,
            token: None,
            samples: 0,
            first_t_s: 0.0,
            last_t_s: 0.0,
            repetitions: 0,
            error_sq_sum: [0.0; MAX_DOFS],
            error_count: [0; MAX_DOFS],
            error_max: [0.0; MAX_DOFS],
            min: [f64::INFINITY; MAX_DOFS],
            max: [f64::NEG_INFINITY; MAX_DOFS],
            peak_force_n: 0.0,
            force_at_start: [0.0; 2],
        }
    }

    /// Accumulator that only counts samples of exercise `token`.
    pub fn for_token(description: &DeviceDescription, plan: &ExercisePlan, token: u64) -> Self {
        let mut m = Self::new(description, plan);
        m.token = Some(token);
        m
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
        for &i in self.recorded {
            let p = sample.position[i];
            if p.is_finite() {
                self.min[i] = self.min[i].min(p);
                self.max[i] = self.max[i].max(p);
            }
        }
        if let Some((x, z)) = self.interaction {
            if self.samples == 1 {
                // The exercise starts at rest: its first reading is the limb's resting load.
                self.force_at_start = [sample.force[x], sample.force[z]];
            }
            let f = (sample.force[x] - self.force_at_start[0])
                .hypot(sample.force[z] - self.force_at_start[1]);
            if f.is_finite() {
                self.peak_force_n = self.peak_force_n.max(f);
            }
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
        let mut range_of_motion = BTreeMap::new();
        for &i in self.recorded {
            if self.max[i] >= self.min[i] {
                range_of_motion.insert(self.names[i].to_string(), self.max[i] - self.min[i]);
            }
        }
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
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::{DeviceModel, assiston};
    use crate::exercise::ParamValue::{Number as N, Text as T};
    use crate::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
    use crate::runtime::{DeviceState, Phase};
    use approx::assert_abs_diff_eq;

    fn sample(token: u64, t_s: f64, x_ref: f64, x: f64, rep: u32) -> Sample {
        let mut s = Sample {
            t_s,
            exercise_t_s: 0.0,
            exercise_token: token,
            state: DeviceState::Running,
            phase: Phase::Steady,
            rep,
            reference: [f64::NAN; MAX_DOFS],
            position: [0.0; MAX_DOFS],
            force: [0.0; crate::runtime::MAX_FORCES],
        };
        s.reference[assiston::GH_X] = x_ref;
        s.position[assiston::GH_X] = x;
        s.force[assiston::EE_FX] = 3.0;
        s.force[assiston::EE_FZ] = 4.0;
        s
    }

    #[test]
    fn only_the_exercise_counts_and_json_is_flat() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let plan = plan_exercise(
            &d,
            ExerciseType::GhMobilisation,
            Mode::Passive,
            &ParamList(&[
                ("pattern", T("protraction")),
                ("amplitude_m", N(0.02)),
                ("frequency_hz", N(0.5)),
                ("repetitions", N(2.0)),
            ]),
        )
        .unwrap();
        let mut m = MetricsAccumulator::for_token(&d, &plan, 7);
        m.push(&sample(0, 0.0, 1.0, 0.0, 0));
        m.push(&sample(7, 1.0, 0.003, 0.0, 0));
        m.push(&sample(8, 1.5, 100.0, 0.0, 9));
        // The limb's resting load (3, 4) N is the reference: a push to (6, 8) N is a 5 N change.
        let mut pushed = sample(7, 2.0, -0.004, 0.0, 1);
        pushed.force[assiston::EE_FX] = 6.0;
        pushed.force[assiston::EE_FZ] = 8.0;
        m.push(&pushed);
        m.push(&sample(7, 3.0, 0.0, 0.01, 2));
        let r = m.finish();
        assert_eq!(r.samples, 3);
        assert_eq!(r.repetitions, 2);
        assert_abs_diff_eq!(r.duration_s, 2.0, epsilon = 1e-12);
        let rms = ((0.003f64.powi(2) + 0.004f64.powi(2) + 0.01f64.powi(2)) / 3.0).sqrt();
        assert_abs_diff_eq!(r.rms_error["gh_x_m"], rms, epsilon = 1e-15);
        assert_abs_diff_eq!(r.max_abs_error["gh_x_m"], 0.01, epsilon = 1e-15);
        assert_abs_diff_eq!(r.range_of_motion["gh_x_m"], 0.01, epsilon = 1e-15);
        assert_eq!(r.peak_interaction_force_n, Some(5.0));
        // The flat JSON object a clinician reads.
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["samples"], 3);
        assert_eq!(json["repetitions"], 2);
        assert!(json["rms_error"]["gh_x_m"].is_number());
        assert!(json["range_of_motion"]["gh_x_m"].is_number());
        assert_eq!(json["peak_interaction_force_n"], 5.0);
    }
}
