//! Model-based estimate of the scapulohumeral (GH:scapulothoracic) rhythm from what the
//! AssistOn-Arm measures: humeral elevation `θ` (`flexion_rad`) and the elevation of the GH
//! centre `z` (`gh_z_m`). The scapula itself is not measured: its upward rotation `β` is
//! inferred by inverting the clavicle model of the simulated patient
//! ([`crate::patient::GirdleParams`], default geometry):
//!
//! ```text
//! z = r sin(c_e β)          ⇒   β = asin(z / r) / c_e
//! ```
//!
//! with `r` = `clavicle_radius_m` (0.15 m) and `c_e` = `clavicle_elevation_per_rotation`
//! (0.2), `z` relative to its value at the first sample of the exercise. Beyond the setting
//! phase the model's rhythm is `dβ/dθ = 1 / (1 + ratio)` (Inman, Saunders & Abbott 1944: the
//! humerus elevates twice as much as the scapula rotates, ratio 2), so with the least-squares
//! slope `k` of `β` on `θ` over the samples above the setting phase (`setting_phase_rad` +
//! 0.1 rad) of the complete steady cycles, `ratio = 1 / k − 1`.
//!
//! **Compensated for the device's force on the GH centre.** The GH centre is held at the
//! patient's set-point by the girdle's compliance, so every force the device exerts on it
//! moves it off the rhythm by that force over the girdle's stiffness: the 3RRP's Coulomb
//! friction (it sticks the GH centre at each reversal of the elevation and makes it lag
//! behind on each stroke), the compliant hold, the share of the arm's weight the cuff carries.
//! The simple slope reads the sticking as a stiffer girdle (simulated diagnostic to 1.4 rad,
//! ratio-2 patient: 2.74, ratio 1.2: 2.47). The slope is therefore fitted jointly with the
//! limb's vertical load on the device measured at the interface sensor `F` (`ee_fz_n`),
//!
//! ```text
//! β = a + k θ + c F        (least squares; c ≈ the girdle's compliance, identified too),
//! ```
//!
//! which reads 1.99 and 1.12 for those patients. Without a usable force (no channel, or one
//! that does not vary independently of `θ`) it falls back to the simple slope
//! `k = Σ (θ − θ̄)(β − β̄) / Σ (θ − θ̄)²`.
//!
//! **Complete steady cycles only, at least [`MIN_STEADY_CYCLES`].** During the ramps the
//! elevation's amplitude changes, so the girdle, which lags the arm (tissue, and the device's
//! friction on the compliant GH translations), is swept unevenly and the slope is biased (two
//! cycles — ramp-in and ramp-out only — read 8.0 for a ratio-2 patient and 10.2 for a
//! ratio-1.2 one). A cycle counts from the repetition boundary at which it starts in the steady
//! phase to the next one; a pause or the end of the steady phase drops the cycle in progress.
//! Whole cycles weigh raising and lowering alike. With fewer cycles there is no ratio, and
//! [`ShRhythmEstimator::ratio`] says why ([`NoRatio`]).
//!
//! An estimate under the model's assumptions: the clavicle geometry of a real patient differs,
//! and any GH translation that is not girdle elevation (subluxation changing with the load,
//! the device moving the GH centre) is read as scapular rotation.

use crate::patient::GirdleParams;
use crate::sample::Phase;

/// Fewest samples above the setting phase for an estimate.
pub const MIN_SAMPLES: u64 = 200;
/// Smallest slope `dβ/dθ` accepted (a ratio of 49): below it the girdle barely moved.
pub const MIN_SLOPE: f64 = 0.02;
/// How far above the end of the setting phase samples count, rad (clear of the model's
/// smoothed knee).
pub const SETTING_PHASE_MARGIN_RAD: f64 = 0.1;
/// Fewest complete steady cycles for an estimate (an exercise of `n` repetitions has `n − 2`:
/// the first and the last ramp the amplitude).
pub const MIN_STEADY_CYCLES: u32 = 2;

/// Why an sh_rhythm exercise has no SH ratio.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoRatio {
    /// Fewer than [`MIN_STEADY_CYCLES`] complete steady cycles (the count).
    TooFewSteadyCycles(u32),
    /// Fewer than [`MIN_SAMPLES`] samples of those cycles above the setting phase.
    TooLittleElevation,
    /// The GH centre barely rose with the elevation (slope ≤ [`MIN_SLOPE`]).
    NoGirdleMovement,
}

impl NoRatio {
    /// What a clinician reads instead of the ratio.
    pub fn explain(&self) -> String {
        match *self {
            NoRatio::TooFewSteadyCycles(n) => format!(
                "not measured: {n} complete cycle(s) at full amplitude, at least {MIN_STEADY_CYCLES} needed (the first and the last repetition ramp the amplitude: prescribe at least {} repetitions)",
                MIN_STEADY_CYCLES + 2
            ),
            NoRatio::TooLittleElevation => format!(
                "not measured: too little elevation above the setting phase (the ratio needs the arm above {:.0}°)",
                (GirdleParams::default().setting_phase_rad + SETTING_PHASE_MARGIN_RAD).to_degrees()
            ),
            NoRatio::NoGirdleMovement => format!(
                "not measured: the shoulder girdle barely moved with the arm (ratio above {:.0})",
                1.0 / MIN_SLOPE - 1.0
            ),
        }
    }
}

/// Running means and co-moments of `(θ, F, β)` (Welford's updates; mergeable, Chan, Golub &
/// LeVeque 1979).
#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: u64,
    mean: [f64; 3],
    /// `Σ (x_i − x̄_i)(x_j − x̄_j)`, upper triangle used.
    c: [[f64; 3]; 3],
}

impl Moments {
    fn push(&mut self, x: [f64; 3]) {
        self.n += 1;
        let n = self.n as f64;
        let d: [f64; 3] = core::array::from_fn(|i| x[i] - self.mean[i]);
        for (m, di) in self.mean.iter_mut().zip(d) {
            *m += di / n;
        }
        // Co-moments with the updated means (Welford 1962).
        for i in 0..3 {
            for j in i..3 {
                self.c[i][j] += d[i] * (x[j] - self.mean[j]);
            }
        }
    }

    /// Adds `other`'s samples (the pairwise update).
    fn merge(&mut self, other: &Moments) {
        if other.n == 0 {
            return;
        }
        let (na, nb) = (self.n as f64, other.n as f64);
        let n = na + nb;
        let d: [f64; 3] = core::array::from_fn(|i| other.mean[i] - self.mean[i]);
        for i in 0..3 {
            self.mean[i] += d[i] * nb / n;
            for j in i..3 {
                self.c[i][j] += other.c[i][j] + d[i] * d[j] * na * nb / n;
            }
        }
        self.n += other.n;
    }

    /// Least-squares slope of `β` on `θ`, jointly with `F` when `F` varies independently of
    /// `θ` (its variance unexplained by `θ` above 1e-6 of its own and (0.01 N)² per sample).
    fn slope(&self) -> Option<f64> {
        let [[tt, tf, tb], [_, ff, fb], _] = self.c;
        if !(tt > 0.0 && tt.is_finite()) {
            return None;
        }
        let det = tt * ff - tf * tf;
        let unexplained_f = det / tt;
        if ff.is_finite() && unexplained_f > 1e-6 * ff && unexplained_f > 1e-4 * self.n as f64 {
            Some((tb * ff - fb * tf) / det)
        } else {
            Some(tb / tt)
        }
    }
}

/// Running least-squares slope of `β` on `θ` over complete steady cycles (fixed size).
#[derive(Debug, Clone)]
pub(crate) struct ShRhythmEstimator {
    radius_m: f64,
    elevation_per_rotation: f64,
    min_elevation_rad: f64,
    z0_m: f64,
    /// Phase and repetition of the previous sample.
    last: Option<(Phase, u32)>,
    /// Repetition of the steady cycle being accumulated (started at its boundary).
    cycle_rep: Option<u32>,
    cycle: Moments,
    /// Complete steady cycles in `done`.
    cycles: u32,
    done: Moments,
}

impl ShRhythmEstimator {
    pub(crate) fn new() -> Self {
        let g = GirdleParams::default();
        Self {
            radius_m: g.clavicle_radius_m,
            elevation_per_rotation: g.clavicle_elevation_per_rotation,
            min_elevation_rad: g.setting_phase_rad + SETTING_PHASE_MARGIN_RAD,
            z0_m: f64::NAN,
            last: None,
            cycle_rep: None,
            cycle: Moments::default(),
            cycles: 0,
            done: Moments::default(),
        }
    }

    /// Adds humeral elevation `theta_rad`, GH-centre elevation `z_m` and the limb's vertical
    /// load on the device `force_n` (0 without a sensor) of one sample of `phase` after
    /// `rep` completed cycles.
    pub(crate) fn push(&mut self, phase: Phase, rep: u32, theta_rad: f64, z_m: f64, force_n: f64) {
        if self.z0_m.is_nan() && z_m.is_finite() {
            // The arm at rest at the start of the exercise.
            self.z0_m = z_m;
        }
        let last = self.last.replace((phase, rep));
        if let Some(r) = self.cycle_rep
            && rep > r
        {
            // The cycle reached its end boundary (in the steady phase or on the first sample
            // after it).
            self.done.merge(&self.cycle);
            self.cycles += 1;
            self.cycle_rep = None;
        }
        if phase != Phase::Steady {
            self.cycle_rep = None;
            self.cycle = Moments::default();
            return;
        }
        if self.cycle_rep.is_none() {
            // A steady cycle starts at a repetition boundary: the steady phase begins at one
            // (the ramp-in is one cycle), later ones are where `rep` steps.
            let at_boundary = match last {
                Some((Phase::RampIn, _)) => true,
                Some((_, r)) => rep > r,
                None => false,
            };
            if !at_boundary {
                return;
            }
            self.cycle_rep = Some(rep);
            self.cycle = Moments::default();
        }
        if !(z_m.is_finite() && theta_rad.is_finite() && force_n.is_finite())
            || theta_rad <= self.min_elevation_rad
        {
            return;
        }
        let s = ((z_m - self.z0_m) / self.radius_m).clamp(-1.0, 1.0);
        self.cycle
            .push([theta_rad, force_n, s.asin() / self.elevation_per_rotation]);
    }

    /// `1/k − 1` (`k` from [`Moments::slope`]), or why not: fewer than [`MIN_STEADY_CYCLES`]
    /// complete steady cycles, fewer than [`MIN_SAMPLES`] of their samples above the setting
    /// phase, or a slope `k` ≤ [`MIN_SLOPE`].
    pub(crate) fn ratio(&self) -> Result<f64, NoRatio> {
        if self.cycles < MIN_STEADY_CYCLES {
            return Err(NoRatio::TooFewSteadyCycles(self.cycles));
        }
        let m = &self.done;
        let Some(k) = m.slope().filter(|_| m.n >= MIN_SAMPLES) else {
            return Err(NoRatio::TooLittleElevation);
        };
        if k > MIN_SLOPE {
            Ok(1.0 / k - 1.0)
        } else {
            Err(NoRatio::NoGirdleMovement)
        }
    }
}
