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
//! slope over the samples above the setting phase (`setting_phase_rad` + 0.1 rad),
//!
//! ```text
//! k = Σ (θ − θ̄)(β − β̄) / Σ (θ − θ̄)²,     ratio = 1 / k − 1.
//! ```
//!
//! An estimate under the model's assumptions: the clavicle geometry of a real patient differs,
//! and any GH translation that is not girdle elevation (subluxation changing with the load,
//! the device moving the GH centre) is read as scapular rotation.

use crate::patient::GirdleParams;

/// Fewest samples above the setting phase for an estimate.
pub const MIN_SAMPLES: u64 = 200;
/// Smallest slope `dβ/dθ` accepted (a ratio of 49): below it the girdle barely moved.
pub const MIN_SLOPE: f64 = 0.02;
/// How far above the end of the setting phase samples count, rad (clear of the model's
/// smoothed knee).
pub const SETTING_PHASE_MARGIN_RAD: f64 = 0.1;

/// Running least-squares slope of `β` on `θ` (Welford's co-moment updates; fixed size).
#[derive(Debug, Clone)]
pub(crate) struct ShRhythmEstimator {
    radius_m: f64,
    elevation_per_rotation: f64,
    min_elevation_rad: f64,
    z0_m: f64,
    n: u64,
    mean_theta: f64,
    mean_beta: f64,
    m2_theta: f64,
    c_theta_beta: f64,
}

impl ShRhythmEstimator {
    pub(crate) fn new() -> Self {
        let g = GirdleParams::default();
        Self {
            radius_m: g.clavicle_radius_m,
            elevation_per_rotation: g.clavicle_elevation_per_rotation,
            min_elevation_rad: g.setting_phase_rad + SETTING_PHASE_MARGIN_RAD,
            z0_m: f64::NAN,
            n: 0,
            mean_theta: 0.0,
            mean_beta: 0.0,
            m2_theta: 0.0,
            c_theta_beta: 0.0,
        }
    }

    /// Adds humeral elevation `theta_rad` and GH-centre elevation `z_m` of one sample.
    pub(crate) fn push(&mut self, theta_rad: f64, z_m: f64) {
        if !z_m.is_finite() {
            return;
        }
        if self.z0_m.is_nan() {
            self.z0_m = z_m;
        }
        if !theta_rad.is_finite() || theta_rad <= self.min_elevation_rad {
            return;
        }
        let s = ((z_m - self.z0_m) / self.radius_m).clamp(-1.0, 1.0);
        let beta = s.asin() / self.elevation_per_rotation;
        self.n += 1;
        let n = self.n as f64;
        let d_theta = theta_rad - self.mean_theta;
        self.mean_theta += d_theta / n;
        self.mean_beta += (beta - self.mean_beta) / n;
        // Co-moments with the updated means (Welford 1962).
        self.m2_theta += d_theta * (theta_rad - self.mean_theta);
        self.c_theta_beta += d_theta * (beta - self.mean_beta);
    }

    /// `1/k − 1`; `None` with fewer than [`MIN_SAMPLES`] samples above the setting phase or a
    /// slope `k` ≤ [`MIN_SLOPE`].
    pub(crate) fn ratio(&self) -> Option<f64> {
        if self.n < MIN_SAMPLES || self.m2_theta <= 0.0 || !self.m2_theta.is_finite() {
            return None;
        }
        let k = self.c_theta_beta / self.m2_theta;
        (k > MIN_SLOPE).then(|| 1.0 / k - 1.0)
    }
}
