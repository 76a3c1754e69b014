//! Movement smoothness: the spectral arc length (SPARC) of a speed profile, and the 100 Hz
//! position resampling it is computed from. Off the loop: [`sparc`] and [`speed_profile`]
//! allocate (they run in `MetricsAccumulator::finish`); the 10 ms bin averaging does not (it runs in
//! `push`).
//!
//! **SPARC** (Balasubramanian, Melendez-Calderon, Burdet 2012, "A robust and sensitive metric
//! for quantifying movement smoothness", IEEE TBME 59(8); Balasubramanian et al. 2015, "On the
//! analysis of movement smoothness", JNER 12:112, and their reference implementation
//! `sparc(movement, fs, padlevel=4, fc=10.0, amp_th=0.05)`):
//!
//! ```text
//! V(f)  = |FFT(v, nfft)|,  nfft = 2^(ceil(log2 N) + 4)     (zero padding, "padlevel" 4)
//! V̂(f) = V(f) / V(0)                                       (V(0) = max V for a speed v ≥ 0)
//! f_c   = max{ f ≤ 10 Hz : V̂(f) ≥ 0.05 }                   (adaptive cutoff, capped at 10 Hz)
//! SPARC = − Σ_{0 ≤ f_k < f_c} sqrt( (Δf / f_c)² + (ΔV̂)² )   (arc length, frequency ∈ [0, 1])
//! ```
//!
//! Normalising the speed by its peak (as the papers write it) does not change `V̂`, so it is
//! skipped. Dimensionless and independent of amplitude and duration; negative, closer to 0 is
//! smoother. A minimum-jerk point-to-point movement gives −1.406 (tests; the same number as
//! the reference implementation on the same samples, checked independently with a direct DFT),
//! in the −1.4 … −1.6 usually quoted for healthy reaching; intermittent or noisy movement
//! −3 … −10. Components above 10 Hz (sensor noise, a 20 Hz ripple) do not enter it.

/// Resampling rate of the positions SPARC is computed from, Hz.
pub const RESAMPLE_HZ: f64 = 100.0;
/// Highest frequency of the spectrum SPARC considers, Hz (Balasubramanian 2015: 10 Hz, above
/// any voluntary movement).
pub const CUTOFF_HZ: f64 = 10.0;
/// Adaptive cutoff threshold on the normalised magnitude spectrum (Balasubramanian 2015: 0.05).
pub const AMPLITUDE_THRESHOLD: f64 = 0.05;
/// Zero padding: `nfft = 2^(ceil(log2 N) + PAD_LEVEL)` (Balasubramanian 2015: 4).
pub const PAD_LEVEL: u32 = 4;
/// Largest FFT (2^20 points, 16 MiB of complex numbers): long signals get less padding
/// (at 100 Hz still a 1e-4 Hz grid).
const MAX_FFT_LEN: usize = 1 << 20;

/// SPARC of the speed profile `speed` sampled at `fs_hz` (see the module docs). `None` for
/// fewer than 3 samples, a non-finite sample, or a profile without movement.
pub fn sparc(speed: &[f64], fs_hz: f64) -> Option<f64> {
    let n = speed.len();
    if n < 3 || !fs_hz.is_finite() || fs_hz <= 0.0 || speed.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let base = n.next_power_of_two();
    let nfft = (base << PAD_LEVEL).min(MAX_FFT_LEN.max(base));
    let mut re = vec![0.0; nfft];
    let mut im = vec![0.0; nfft];
    re[..n].copy_from_slice(speed);
    fft_in_place(&mut re, &mut im);

    let df = fs_hz / nfft as f64;
    // Bins up to the 10 Hz cap (and below Nyquist).
    let last_bin = ((CUTOFF_HZ / df).floor() as usize).min(nfft / 2);
    let magnitude: Vec<f64> = (0..=last_bin).map(|k| re[k].hypot(im[k])).collect();
    let peak = magnitude.iter().copied().fold(0.0, f64::max);
    if peak <= 0.0 {
        return None;
    }
    let normalised: Vec<f64> = magnitude.iter().map(|m| m / peak).collect();
    // The reference implementation keeps the bins from the first to the last one at or above
    // the threshold; the first is DC for a speed profile.
    let first = normalised.iter().position(|&m| m >= AMPLITUDE_THRESHOLD)?;
    let last = normalised.iter().rposition(|&m| m >= AMPLITUDE_THRESHOLD)?;
    if last <= first {
        return None;
    }
    let span = (last - first) as f64;
    let arc: f64 = normalised[first..=last]
        .windows(2)
        .map(|w| (1.0 / span).hypot(w[1] - w[0]))
        .sum();
    Some(-arc)
}

/// Velocity from positions resampled at `fs_hz`: central differences
/// `v_k = (p_{k+1} − p_{k−1}) fs / 2` (one-sided at the ends), then the binomial smoother
/// `(v_{k−1} + 2 v_k + v_{k+1}) / 4` (gain 0.90 at 10 Hz, 0.65 at 20 Hz, 0 at 50 Hz): the
/// "light smoothing" before SPARC. Non-finite positions must have been interpolated.
pub fn velocity_profile(position: &[f64], fs_hz: f64) -> Vec<f64> {
    let n = position.len();
    if n < 2 {
        return vec![0.0; n];
    }
    let velocity: Vec<f64> = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(1), (k + 1).min(n - 1));
            (position[b] - position[a]) * fs_hz / (b - a) as f64
        })
        .collect();
    (0..n)
        .map(|k| {
            let a = velocity[k.saturating_sub(1)];
            let b = velocity[(k + 1).min(n - 1)];
            0.25 * a + 0.5 * velocity[k] + 0.25 * b
        })
        .collect()
}

/// Speed `|v|` of [`velocity_profile`].
pub fn speed_profile(position: &[f64], fs_hz: f64) -> Vec<f64> {
    velocity_profile(position, fs_hz)
        .into_iter()
        .map(f64::abs)
        .collect()
}

/// Shortest rest, s, that separates two movements in the same direction: a shorter one is an
/// arrest inside one movement — the intermittency SPARC is there to penalise. Typical
/// 0.2–0.5.
pub const DWELL_S: f64 = 0.25;
/// A stretch of motion whose peak speed stays below this share of the profile's largest is
/// not a movement of its own (a tremor or the ripple of a slow start): it counts as rest, so
/// it neither splits nor makes a movement. Dimensionless, typical 0.1–0.3.
pub const MIN_MOVEMENT_PEAK_SHARE: f64 = 0.2;

/// The single movements of a velocity profile sampled at `fs_hz`, as index ranges: it moves
/// where `|v| ≥ rest_speed` (in stretches peaking above [`MIN_MOVEMENT_PEAK_SHARE`] of the
/// largest peak); a movement ends where the direction reverses or after a rest of
/// [`DWELL_S`] (the boundary in the middle of the slow stretch between them). A movement cut
/// by the start or the end of the profile (moving there) is left out. SPARC is defined for
/// one movement (Balasubramanian 2015); over a back-and-forth cycle it mixes two movements
/// and the dwell between them.
pub fn movements(velocity: &[f64], rest_speed: f64, fs_hz: f64) -> Vec<(usize, usize)> {
    let n = velocity.len();
    // Runs of motion: (first, one past the last, direction).
    let mut runs: Vec<(usize, usize, bool)> = Vec::new();
    let mut k = 0;
    while k < n {
        if velocity[k].abs() < rest_speed || !velocity[k].is_finite() {
            k += 1;
            continue;
        }
        let positive = velocity[k] > 0.0;
        let start = k;
        while k < n && velocity[k].abs() >= rest_speed && (velocity[k] > 0.0) == positive {
            k += 1;
        }
        runs.push((start, k, positive));
    }
    let peak = |&(a, b, _): &(usize, usize, bool)| {
        velocity[a..b].iter().fold(0.0f64, |m, v| m.max(v.abs()))
    };
    let largest = runs.iter().map(peak).fold(0.0, f64::max);
    runs.retain(|r| peak(r) >= MIN_MOVEMENT_PEAK_SHARE * largest);
    // Same direction across a short rest: one (intermittent) movement.
    let dwell = (DWELL_S * fs_hz).round() as usize;
    let mut merged: Vec<(usize, usize, bool)> = Vec::new();
    for run in runs {
        match merged.last_mut() {
            Some(last) if last.2 == run.2 && run.0 - last.1 < dwell => last.1 = run.1,
            _ => merged.push(run),
        }
    }
    let mut out = Vec::with_capacity(merged.len());
    for (i, &(start, end, _)) in merged.iter().enumerate() {
        if start == 0 || end == n {
            continue;
        }
        let from = if i == 0 {
            0
        } else {
            (merged[i - 1].1 + start) / 2
        };
        let to = merged.get(i + 1).map_or(n, |next| (end + next.0) / 2);
        out.push((from, to));
    }
    out
}

/// Replaces every run of non-finite values by the straight line between its finite
/// neighbours (held flat before the first and after the last finite value). `false` if no
/// value is finite.
pub fn fill_gaps(values: &mut [f64]) -> bool {
    let Some(first) = values.iter().position(|v| v.is_finite()) else {
        return false;
    };
    let first_value = values[first];
    values[..first].fill(first_value);
    let mut last_finite = first;
    for k in first + 1..values.len() {
        if values[k].is_finite() {
            if k > last_finite + 1 {
                let (a, b) = (values[last_finite], values[k]);
                let span = (k - last_finite) as f64;
                for j in last_finite + 1..k {
                    values[j] = a + (b - a) * (j - last_finite) as f64 / span;
                }
            }
            last_finite = k;
        }
    }
    let last_value = values[last_finite];
    values[last_finite + 1..].fill(last_value);
    true
}

/// In-place iterative radix-2 Cooley–Tukey FFT, `X_k = Σ x_n e^{−2πi kn/N}`; the length must
/// be a power of two.
fn fft_in_place(re: &mut [f64], im: &mut [f64]) {
    let n = re.len();
    debug_assert!(n.is_power_of_two() && im.len() == n);
    if n < 2 {
        return;
    }
    // Bit-reversal permutation.
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> (usize::BITS - bits);
        if j > i {
            re.swap(i, j);
            im.swap(i, j);
        }
    }
    // Twiddles e^{−2πi k/n}, k < n/2, each from its own sin_cos (no accumulated error).
    let twiddles: Vec<(f64, f64)> = (0..n / 2)
        .map(|k| {
            let (s, c) = (-2.0 * core::f64::consts::PI * k as f64 / n as f64).sin_cos();
            (c, s)
        })
        .collect();
    let mut len = 2;
    while len <= n {
        let half = len / 2;
        let step = n / len;
        for start in (0..n).step_by(len) {
            for k in 0..half {
                let (wr, wi) = twiddles[k * step];
                let (a, b) = (start + k, start + k + half);
                let tr = re[b] * wr - im[b] * wi;
                let ti = re[b] * wi + im[b] * wr;
                re[b] = re[a] - tr;
                im[b] = im[a] - ti;
                re[a] += tr;
                im[a] += ti;
            }
        }
        len *= 2;
    }
}

/// Bin means of a fixed set of channels on a regular grid (`bin = ⌊(t − t0) fs⌋`): the
/// boxcar anti-aliasing decimation of the 1 kHz samples to [`RESAMPLE_HZ`]. Allocation-free.
#[derive(Debug, Clone)]
pub(crate) struct Binner<const N: usize> {
    t0_s: f64,
    /// Bin being accumulated; `None` before the first sample.
    bin: Option<u64>,
    sum: [f64; N],
    count: [u32; N],
}

impl<const N: usize> Binner<N> {
    pub(crate) fn new() -> Self {
        Self {
            t0_s: f64::NAN,
            bin: None,
            sum: [0.0; N],
            count: [0; N],
        }
    }

    /// Adds the values of one sample at `t_s` (non-finite values are left out of their bin's
    /// mean). When the sample opens a new bin, the bin it closes is returned: its index and its
    /// means (NaN for a channel without a finite value).
    pub(crate) fn push(&mut self, t_s: f64, values: &[f64; N]) -> Option<(u64, [f64; N])> {
        if !t_s.is_finite() {
            return None;
        }
        if self.bin.is_none() {
            self.t0_s = t_s;
        }
        // A small offset keeps samples on the grid lines (t0 + k/fs) in the bin they open.
        let bin = ((t_s - self.t0_s) * RESAMPLE_HZ + 1e-6).floor().max(0.0) as u64;
        let mut closed = None;
        match self.bin {
            Some(current) if bin > current => {
                closed = self.pending();
                self.sum = [0.0; N];
                self.count = [0; N];
                self.bin = Some(bin);
            }
            Some(_) => {}
            None => self.bin = Some(bin),
        }
        for c in 0..N {
            if values[c].is_finite() {
                self.sum[c] += values[c];
                self.count[c] += 1;
            }
        }
        closed
    }

    /// The bin being accumulated and its means so far.
    pub(crate) fn pending(&self) -> Option<(u64, [f64; N])> {
        let bin = self.bin?;
        let mut mean = [f64::NAN; N];
        for c in 0..N {
            if self.count[c] > 0 {
                mean[c] = self.sum[c] / self.count[c] as f64;
            }
        }
        Some((bin, mean))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    /// Minimum-jerk speed of a unit movement of duration `t_s`: `30 τ² (1 − τ)² / T`
    /// (Flash & Hogan 1985).
    fn minimum_jerk_speed(fs: f64, t_s: f64) -> Vec<f64> {
        let n = (t_s * fs).round() as usize;
        (0..=n)
            .map(|k| {
                let tau = k as f64 / n as f64;
                30.0 * tau * tau * (1.0 - tau) * (1.0 - tau) / t_s
            })
            .collect()
    }

    #[test]
    fn fft_matches_a_direct_dft() {
        let x: Vec<f64> = (0..16)
            .map(|k| ((k * 7 % 5) as f64).sin() + 0.1 * k as f64)
            .collect();
        let (mut re, mut im) = (x.clone(), vec![0.0; 16]);
        fft_in_place(&mut re, &mut im);
        for k in 0..16 {
            let (mut dr, mut di) = (0.0, 0.0);
            for (n, v) in x.iter().enumerate() {
                let a = -2.0 * core::f64::consts::PI * (k * n) as f64 / 16.0;
                dr += v * a.cos();
                di += v * a.sin();
            }
            assert_abs_diff_eq!(re[k], dr, epsilon = 1e-12);
            assert_abs_diff_eq!(im[k], di, epsilon = 1e-12);
        }
    }

    #[test]
    fn minimum_jerk_is_minus_1_41_whatever_its_duration() {
        for (fs, t) in [(100.0, 1.0), (100.0, 2.0), (100.0, 0.6), (1000.0, 1.0)] {
            let s = sparc(&minimum_jerk_speed(fs, t), fs).unwrap();
            println!("SPARC minimum jerk {t} s at {fs} Hz: {s:.4}");
            // The reference implementation (Balasubramanian 2015) gives −1.4058 for the
            // 1 s profile at 100 Hz.
            assert_abs_diff_eq!(s, -1.41, epsilon = 0.01);
        }
    }

    #[test]
    fn amplitude_does_not_matter_and_stillness_has_none() {
        let v = minimum_jerk_speed(100.0, 1.0);
        let scaled: Vec<f64> = v.iter().map(|x| 0.01 * x).collect();
        assert_abs_diff_eq!(
            sparc(&v, 100.0).unwrap(),
            sparc(&scaled, 100.0).unwrap(),
            epsilon = 1e-9
        );
        assert_eq!(sparc(&[0.0; 50], 100.0), None);
        assert_eq!(sparc(&[1.0, f64::NAN, 1.0], 100.0), None);
    }

    #[test]
    fn gaps_are_bridged_by_straight_lines() {
        let mut v = [f64::NAN, 1.0, f64::NAN, f64::NAN, 4.0, f64::NAN];
        assert!(fill_gaps(&mut v));
        assert_eq!(v, [1.0, 1.0, 2.0, 3.0, 4.0, 4.0]);
        assert!(!fill_gaps(&mut [f64::NAN; 3]));
    }

    #[test]
    fn binner_averages_each_bin() {
        let mut b = Binner::<1>::new();
        let mut closed = Vec::new();
        for k in 0..25 {
            let t = 10.0 + k as f64 * 1e-3;
            if let Some(c) = b.push(t, &[k as f64]) {
                closed.push(c);
            }
        }
        assert_eq!(closed.len(), 2);
        assert_eq!(closed[0].0, 0);
        assert_abs_diff_eq!(closed[0].1[0], 4.5, epsilon = 1e-12);
        assert_eq!(closed[1].0, 1);
        assert_abs_diff_eq!(closed[1].1[0], 14.5, epsilon = 1e-12);
        let (bin, mean) = b.pending().unwrap();
        assert_eq!(bin, 2);
        assert_abs_diff_eq!(mean[0], 22.0, epsilon = 1e-12);
    }
}
