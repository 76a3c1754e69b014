//! Range of motion over the movement the exercise prescribes, not over the way to it.
//!
//! Every cyclic exercise starts at home and reaches its full amplitude through the envelope
//! of [`crate::exercise::Timing`]: a joint exercise centred far from home travels the whole
//! distance to its centre during the first cycle and back during the last (a 0.1 rad elbow
//! exercise centred at 57° read 64.9°, issue 16). The range is therefore taken, per recorded
//! DoF, as max − min of the measured position over the first of these sample sets that is
//! not empty:
//!
//! 1. the samples of [`Phase::Steady`] (full amplitude; pauses and stops are other phases),
//!    if they span at least [`MIN_STEADY_CYCLES`] of a cycle `T` (so they hold a whole
//!    cycle's minimum and maximum);
//! 2. an exercise with a shorter steady phase or none (≤ 2 cycles, or one stopped early):
//!    the samples of its ramps and steady phase within a quarter cycle of the moment the
//!    envelope first peaks, the end of the ramp-in (`|t − ramp| ≤ T/4` on the exercise time
//!    of the sample; the envelope is ≥ 0.9 there). That quarter cycle either side holds one
//!    minimum and one maximum of the sine, and the envelope's remaining 10 % of the distance
//!    from home to the centre adds at most `0.1 |centre − home|`. The exercise time includes
//!    pauses: a pause in the window shifts it (such short exercises are rarely paused);
//! 3. otherwise (stopped before the window): every sample of the exercise — what the joint
//!    did travel, the approach included.
//!
//! [`reference_range`] applies the same rule to a plan's reference, so that the range a
//! report compares the measured one with (the exercise's target) is of the same samples.
//!
//! Fixed arrays; [`RangeAccumulator::push`] does not allocate.

use crate::exercise::ExercisePlan;
use crate::sample::{MAX_DOFS, Phase, Sample};

/// Shortest steady phase that counts alone, in cycles (a little under 1: the first and last
/// steady samples of a whole cycle are one control period inside it).
pub const MIN_STEADY_CYCLES: f64 = 0.95;

/// Every DoF index.
static ALL_DOFS: [usize; MAX_DOFS] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];

/// Range of `plan`'s reference per DoF (index as in a [`Sample`]) over the samples the range
/// of motion counts (module docs), sampled at `rate_hz` on the exercise clock from `home`
/// (the exercise time of a sample is its clock: no pauses); `None` where the plan writes no
/// finite reference.
pub fn reference_range(
    plan: &ExercisePlan,
    home: &[f64; MAX_DOFS],
    rate_hz: f64,
) -> [Option<f64>; MAX_DOFS] {
    let mut range = RangeAccumulator::for_plan(&ALL_DOFS, plan);
    let mut sample = Sample::running(1);
    let n = (plan.expected_duration_s() * rate_hz).ceil() as usize;
    for k in 0..=n {
        let tau_s = k as f64 / rate_hz;
        let mut velocity = [0.0; MAX_DOFS];
        sample.position = *home;
        let progress = plan.target(tau_s, home, &mut sample.position, &mut velocity);
        sample.t_s = tau_s;
        sample.exercise_t_s = tau_s;
        sample.phase = progress.phase;
        range.push(&sample);
    }
    let mut out = [None; MAX_DOFS];
    for (dof, r) in range.ranges() {
        out[dof] = Some(r);
    }
    out
}

/// Running min and max per DoF.
#[derive(Debug, Clone, Copy)]
struct MinMax {
    min: [f64; MAX_DOFS],
    max: [f64; MAX_DOFS],
}

impl MinMax {
    const EMPTY: MinMax = MinMax {
        min: [f64::INFINITY; MAX_DOFS],
        max: [f64::NEG_INFINITY; MAX_DOFS],
    };

    fn push(&mut self, dofs: &[usize], position: &[f64; MAX_DOFS]) {
        for &i in dofs {
            let p = position[i];
            if p.is_finite() {
                self.min[i] = self.min[i].min(p);
                self.max[i] = self.max[i].max(p);
            }
        }
    }

    /// max − min of `dof`, `None` without a finite sample.
    fn range(&self, dof: usize) -> Option<f64> {
        (self.max[dof] >= self.min[dof]).then(|| self.max[dof] - self.min[dof])
    }

    fn is_empty(&self, dofs: &[usize]) -> bool {
        dofs.iter().all(|&i| self.range(i).is_none())
    }
}

/// The three sample sets of the module docs.
#[derive(Debug, Clone)]
pub(crate) struct RangeAccumulator {
    dofs: &'static [usize],
    /// Exercise-time window around the end of the ramp-in, s (tier 2); `None` unknown.
    peak_window_s: Option<(f64, f64)>,
    /// Shortest steady span that counts alone, s (0 when the period is unknown).
    min_steady_s: f64,
    /// Exercise times of the first and last steady sample, s.
    steady_span_s: (f64, f64),
    steady: MinMax,
    peak: MinMax,
    all: MinMax,
}

impl RangeAccumulator {
    /// Over `dofs`; `ramp_and_period_s` = (ramp duration, cycle period) of the plan, s, or
    /// `None` (then an exercise without a steady phase reads over all its samples).
    pub(crate) fn new(dofs: &'static [usize], ramp_and_period_s: Option<(f64, f64)>) -> Self {
        Self {
            dofs,
            peak_window_s: ramp_and_period_s
                .filter(|(r, t)| r.is_finite() && t.is_finite())
                .map(|(ramp, period)| (ramp - 0.25 * period, ramp + 0.25 * period)),
            min_steady_s: ramp_and_period_s.map_or(0.0, |(_, period)| MIN_STEADY_CYCLES * period),
            steady_span_s: (f64::NAN, f64::NAN),
            steady: MinMax::EMPTY,
            peak: MinMax::EMPTY,
            all: MinMax::EMPTY,
        }
    }

    /// Over `dofs` of an exercise planned as `plan`.
    pub(crate) fn for_plan(dofs: &'static [usize], plan: &ExercisePlan) -> Self {
        let timing = plan.timing();
        Self::new(
            dofs,
            Some((timing.ramp_duration_s(), 1.0 / timing.frequency_hz)),
        )
    }

    pub(crate) fn push(&mut self, sample: &Sample) {
        self.all.push(self.dofs, &sample.position);
        if !matches!(sample.phase, Phase::Steady | Phase::RampIn | Phase::RampOut) {
            return;
        }
        let t = sample.exercise_t_s;
        if sample.phase == Phase::Steady {
            self.steady.push(self.dofs, &sample.position);
            if self.steady_span_s.0.is_nan() {
                self.steady_span_s.0 = t;
            }
            self.steady_span_s.1 = t;
        }
        if let Some((from, to)) = self.peak_window_s
            && (from..=to).contains(&t)
        {
            self.peak.push(self.dofs, &sample.position);
        }
    }

    /// `(dof, range)` for every DoF with a finite sample in the set that counts.
    pub(crate) fn ranges(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        // NaN (no steady sample) compares false.
        let steady_long_enough = self.steady_span_s.1 - self.steady_span_s.0 >= self.min_steady_s;
        let set = if steady_long_enough && !self.steady.is_empty(self.dofs) {
            &self.steady
        } else if !self.peak.is_empty(self.dofs) {
            &self.peak
        } else {
            &self.all
        };
        self.dofs
            .iter()
            .filter_map(|&i| set.range(i).map(|r| (i, r)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::{DeviceDescription, DeviceModel, assiston};
    use crate::exercise::ParamValue::Number as N;
    use crate::exercise::{ExerciseType, Mode, ParamList, plan_exercise};

    /// The elbow exercise of the module docs: ±`amplitude` about 1 rad at 0.25 Hz.
    fn elbow(amplitude: f64, repetitions: f64) -> ExercisePlan {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let params = [
            ("center_rad", N(1.0)),
            ("amplitude_rad", N(amplitude)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(repetitions)),
        ];
        plan_exercise(
            &d,
            ExerciseType::ElbowFlexionExtension,
            Mode::Passive,
            &ParamList(&params),
        )
        .unwrap()
    }

    fn home() -> [f64; MAX_DOFS] {
        let mut home = [0.0; MAX_DOFS];
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        home[..d.home.len()].copy_from_slice(d.home);
        home
    }

    #[test]
    fn the_reference_range_is_the_sine_not_the_way_from_home() {
        let home = home();
        let approach = (1.0 - home[assiston::ELBOW]).abs();
        assert!(approach > 0.4, "home {}", home[assiston::ELBOW]);
        // With a steady phase: exactly the peak-to-peak of the sine (sampled at 1 kHz).
        let r = reference_range(&elbow(0.05, 5.0), &home, 1000.0);
        let steady = r[assiston::ELBOW].unwrap();
        approx::assert_abs_diff_eq!(steady, 0.1, epsilon = 1e-5);
        // Without one (2 cycles): the quarter cycle either side of the envelope's peak,
        // within 10 % of the approach of the peak-to-peak.
        let short = reference_range(&elbow(0.05, 2.0), &home, 1000.0)[assiston::ELBOW].unwrap();
        assert!(
            (short - 0.1).abs() < 0.1 * approach,
            "{short} (approach {approach})"
        );
        // One cycle: its ramps last half a cycle and the window is all of the ramps' middle
        // half: still well below the approach.
        let single = reference_range(&elbow(0.05, 1.0), &home, 1000.0)[assiston::ELBOW].unwrap();
        assert!(single < 0.7 * approach, "{single} (approach {approach})");
        // DoFs the exercise does not move keep their home: a range of 0; no DoF without one.
        assert_eq!(r[assiston::FLEXION], Some(0.0));
    }

    #[test]
    fn stopped_before_the_window_every_sample_counts() {
        let plan = elbow(0.05, 5.0);
        let mut range = RangeAccumulator::for_plan(&ALL_DOFS[..1], &plan);
        let mut s = Sample::running(1);
        for (t, p, phase) in [
            (0.0, 0.5, Phase::RampIn),
            (1.0, 0.7, Phase::RampIn),
            (1.5, 0.6, Phase::Stopping),
        ] {
            s.exercise_t_s = t;
            s.position[0] = p;
            s.phase = phase;
            range.push(&s);
        }
        let r: Vec<_> = range.ranges().collect();
        assert_eq!(r.len(), 1);
        approx::assert_abs_diff_eq!(r[0].1, 0.2, epsilon = 1e-12);
        // A sample in the window around the end of the ramp-in (3..5 s) takes over...
        s.phase = Phase::Steady;
        s.exercise_t_s = 4.0;
        s.position[0] = 0.95;
        range.push(&s);
        assert_eq!(range.ranges().collect::<Vec<_>>(), vec![(0, 0.0)]);
        // ...until the steady phase has lasted a cycle (4 s): then it counts alone.
        s.exercise_t_s = 7.5;
        s.position[0] = 1.0;
        range.push(&s);
        assert_eq!(range.ranges().collect::<Vec<_>>(), vec![(0, 0.0)]);
        s.exercise_t_s = 8.0;
        range.push(&s);
        let r: Vec<_> = range.ranges().collect();
        approx::assert_abs_diff_eq!(r[0].1, 0.05, epsilon = 1e-12);
    }
}
