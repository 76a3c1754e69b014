//! The adaptation of assist-as-needed between repetitions (the law: [`super::mode_law`]): the
//! timing-tolerant tracking error of each repetition and the calibration repetition's, turned
//! into the next support level. Fixed arrays; nothing allocates (it runs inside the tick).
//!
//! **Timing-tolerant error.** Every 10 ms ([`BIN_S`]) the reference and the limb's position
//! on the primary DoFs are sampled; the reference goes into a ring of the last
//! [`MAX_LAG_BINS`] samples, and for each lag `j` (0, 10, …, 500 ms, at most a quarter cycle
//! so that a limb half a cycle out of phase is never matched) the squared error against the
//! reference `j` bins ago is summed. A repetition's error is the smallest RMS over the lags,
//! relative to the amplitude: what the limb did, whatever its reaction delay.
//!
//! **Repetitions.** The first (the ramp-in: the amplitude rises, so its error is not the
//! exercise's) only fills the ring. The second, the first at full amplitude, at the initial
//! level, calibrates: its error `e_c` and level `L_c` are the reference of the torque share.
//! From its end on, every repetition boundary sets the next level. Samples taken while the
//! exercise clock is slowed or stopped (pause, stop) are not counted.

use super::mode_law::AssistAsNeeded;

/// Decimation of the error samples, s.
pub const BIN_S: f64 = 0.01;
/// Longest lag forgiven, in bins (0.5 s: a long visual reaction delay after stroke).
pub const MAX_LAG_BINS: usize = 50;
/// Most primary DoFs an exercise has (GH mobilisation: 2).
pub const MAX_PRIMARY: usize = 3;

/// Squared errors of one repetition per lag, and the reference history they are taken from.
#[derive(Debug, Clone, Copy)]
pub struct TimingTolerantError {
    /// Largest lag used, bins (`MAX_LAG_BINS`, or a quarter cycle if shorter).
    max_lag: usize,
    /// Normalisation of the error (the amplitude), in the primary DoFs' unit.
    scale: f64,
    /// Reference history, `ring[(head − j) mod len]` is `j` bins ago.
    ring: [[f64; MAX_PRIMARY]; MAX_LAG_BINS + 1],
    head: usize,
    filled: bool,
    /// Bin of the last sample taken.
    last_bin: Option<i64>,
    /// Σ over samples and DoFs of the squared normalised error, per lag.
    sums: [f64; MAX_LAG_BINS + 1],
    /// Terms in each sum.
    count: u32,
}

impl TimingTolerantError {
    /// For an exercise of cycle frequency `frequency_hz` whose movement has amplitude `scale`.
    pub fn new(frequency_hz: f64, scale: f64) -> Self {
        let quarter = if frequency_hz > 0.0 {
            (0.25 / frequency_hz / BIN_S).floor() as usize
        } else {
            MAX_LAG_BINS
        };
        Self {
            max_lag: quarter.min(MAX_LAG_BINS),
            scale: scale.max(1e-6),
            ring: [[0.0; MAX_PRIMARY]; MAX_LAG_BINS + 1],
            head: 0,
            filled: false,
            last_bin: None,
            sums: [0.0; MAX_LAG_BINS + 1],
            count: 0,
        }
    }

    /// Offers the tick at `now_s`: `reference` and `position` of the primary DoFs (the first
    /// [`MAX_PRIMARY`]); `count` says whether its error counts (else only the history grows).
    pub fn push(&mut self, now_s: f64, reference: &[f64], position: &[f64], count: bool) {
        let bin = (now_s / BIN_S).floor() as i64;
        if self.last_bin == Some(bin) {
            return;
        }
        self.last_bin = Some(bin);
        let n = reference.len().min(position.len()).min(MAX_PRIMARY);
        let mut r = [0.0; MAX_PRIMARY];
        r[..n].copy_from_slice(&reference[..n]);
        if !r.iter().all(|v| v.is_finite()) {
            return;
        }
        if !self.filled {
            // Before the exercise the reference was where it starts.
            self.ring = [r; MAX_LAG_BINS + 1];
            self.filled = true;
        }
        self.head = (self.head + 1) % self.ring.len();
        self.ring[self.head] = r;
        if !count || !position[..n].iter().all(|p| p.is_finite()) {
            return;
        }
        for (j, sum) in self.sums.iter_mut().enumerate().take(self.max_lag + 1) {
            let past = &self.ring[(self.head + self.ring.len() - j) % self.ring.len()];
            for k in 0..n {
                let e = (past[k] - position[k]) / self.scale;
                *sum += e * e;
            }
        }
        self.count += n as u32;
    }

    /// The smallest RMS over the lags so far, relative to the amplitude (`None` if nothing
    /// counted).
    pub fn rms(&self) -> Option<f64> {
        (self.count > 0).then(|| {
            let best = self.sums[..=self.max_lag]
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min);
            (best / self.count as f64).sqrt()
        })
    }

    /// Starts a new repetition (the history stays).
    pub fn reset(&mut self) {
        self.sums = [0.0; MAX_LAG_BINS + 1];
        self.count = 0;
    }
}

/// What assist-as-needed keeps between ticks of one exercise.
#[derive(Debug, Clone, Copy)]
pub struct Adaptation {
    law: AssistAsNeeded,
    error: TimingTolerantError,
    /// Level and error of the calibration repetition.
    calibration: Option<(f64, f64)>,
    /// Repetitions ended so far.
    ended: u32,
}

impl Adaptation {
    /// For `law` on an exercise of cycle frequency `frequency_hz` and amplitude `scale`.
    pub fn new(law: AssistAsNeeded, frequency_hz: f64, scale: f64) -> Self {
        Self {
            law,
            error: TimingTolerantError::new(frequency_hz, scale),
            calibration: None,
            ended: 0,
        }
    }

    /// One tick (see [`TimingTolerantError::push`]).
    pub fn push(&mut self, now_s: f64, reference: &[f64], position: &[f64], count: bool) {
        self.error.push(now_s, reference, position, count);
    }

    /// A repetition ended at `level`: the level of the next one.
    pub fn end_repetition(&mut self, level: f64) -> f64 {
        self.ended += 1;
        let error = self.error.rms();
        self.error.reset();
        if self.ended == 1 {
            // The ramp-in.
            return level;
        }
        let Some(e) = error.filter(|e| e.is_finite()) else {
            return level;
        };
        let (level_c, error_c) = *self.calibration.get_or_insert((level, e));
        let share = if level_c > 0.0 && error_c > 0.0 {
            (level * e) / (level_c * error_c)
        } else {
            f64::NAN
        };
        self.law.next_level(level, e, share)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_delayed_copy_of_the_reference_has_no_error_and_a_shifted_one_does() {
        // Reference sin(2π 0.25 t), the limb 0.2 s behind: forgiven. 0.05 off: not. Judged
        // over one whole cycle (as repetitions are) after a second of history.
        let run = |lag_s: f64, offset: f64| {
            let mut e = TimingTolerantError::new(0.25, 1.0);
            for k in 0..5000 {
                let t = k as f64 * 1e-3;
                let w = 2.0 * core::f64::consts::PI * 0.25;
                let r = (w * t).sin();
                let q = (w * (t - lag_s)).sin() + offset;
                e.push(t, &[r], &[q], t >= 1.0);
            }
            e.rms().unwrap()
        };
        assert!(run(0.2, 0.0) < 1e-3, "{}", run(0.2, 0.0));
        approx::assert_abs_diff_eq!(run(0.2, 0.05), 0.05, epsilon = 1e-3);
        // Beyond the longest lag the rest counts: 0.7 s behind ≈ 0.2 s of lag left,
        // 2 sin(π f 0.2) / √2 of the amplitude.
        let left = 2.0 * (core::f64::consts::PI * 0.25 * 0.2).sin() / 2f64.sqrt();
        approx::assert_abs_diff_eq!(run(0.7, 0.0), left, epsilon = 0.01);
        // A limb ahead of the target is not forgiven.
        assert!(run(-0.2, 0.0) > 0.2);
    }

    #[test]
    fn the_quarter_cycle_bounds_the_lag() {
        // At 1.5 Hz a quarter cycle is 0.167 s: a limb in antiphase (0.333 s) is not matched.
        let mut e = TimingTolerantError::new(1.5, 1.0);
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            let w = 2.0 * core::f64::consts::PI * 1.5;
            e.push(t, &[(w * t).sin()], &[-(w * t).sin()], t > 1.0);
        }
        assert!(e.rms().unwrap() > 0.9);
    }
}
