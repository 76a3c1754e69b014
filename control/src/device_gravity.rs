//! Passive gravity compensation of AssistOn-Arm (000 §2.5, §3.2, eq. 50).
//!
//! The compensator is a parallelogram with two zero-length springs (k1 = 3 N/mm,
//! k2 = 2 N/mm, built from 1 N/mm / 225 mm units in parallel). With zero-length springs the
//! balance of eq. (50) is exact and pose-independent for a point load at the compensator's end
//! effector Z: whatever the pose, the springs carry the weight `W` at Z. Z is fixed to the
//! upper-arm part of the exoskeleton where the centre of mass lies *with the elbow fully
//! flexed* (000 §3.2). So what the springs cannot cancel is the moment of the forearm's weight
//! about Z when the elbow is not fully flexed; 3RRP motion and internal/external rotation do
//! not move the centre of mass relative to Z, so the compensation depends only on elbow flexion.
//!
//! Sagittal model (plane of the 3RRP, `x` anterior, `z` up, angles from the downward
//! vertical, counter-clockwise positive as `flexion_rad`): upper-arm segment along
//! `theta = flexion`, forearm along `theta + phi` (`phi = elbow_rad`). Each load is summarised
//! by its first moments about the GH centre: `a = Σ m_u c_u + m_f L` along the humerus and
//! `b = Σ m_f c_f` along the forearm. Its weight potential is `−g (a cos θ + b cos(θ+φ))`.
//! The springs add `+g (a_Z cos θ + b_Z cos(θ + φ_Z))`, the same load frozen at the balanced
//! elbow angle `φ_Z` (a pure function of the pose: springs are conservative and act whether or
//! not the motors are powered).
//!
//! **Compensated share** at elbow angle `φ`: `1 − |ρ(φ)| / |μ(φ)|` with the total first-moment
//! vector `μ(φ) = a + b e^{iφ}` and the uncompensated one `ρ(φ) = b (e^{iφ} − e^{iφ_Z})` (in the
//! upper-arm frame; the ratio of residual to full gravity-torque amplitudes on shoulder
//! flexion, independent of `θ`). 000 Fig. 3.16 compares potential energies instead; the
//! amplitude ratio is the torque-level reading of the same statement (> 70 % over 27°–149°).
//!
//! What the plant applies (device alone, [`GravityParams::preload_arm_mass_kg`] = 0): the
//! device's weight moments plus the springs set for the device, so the residual is
//! `(1 − share) × gravity` of the device on shoulder flexion. The elbow is not helped by the
//! springs (Z is on the upper-arm part): its forearm weight is held by the friction of the
//! Bowden cable and harmonic drive (000 §2.5: "non-backdriveable … prevent movements of this
//! joint under the influence of gravity"). A patient's arm weight is the [`Body`]'s own force;
//! with the spring preload set for an arm (`preload_arm_mass_kg` > 0) the springs add the
//! arm's share on flexion and its weight upward on `gh_z`, so device + body see
//! `(1 − share) × gravity` of device + arm.
//!
//! The device's own mechanics (a device fact, not a simulation): the simulator's plant and the
//! controllers' compensation (`actuation::compensation`) both read it; `sim::gravity` re-exports it.
//!
//! [`Body`]: crate::body::Body

use crate::device::nominal::G_M_PER_S2 as GRAVITY_M_PER_S2;

/// Mass distribution of device and nominal arm in the sagittal plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GravityParams {
    /// Moving exoskeleton parts on the upper-arm side (3RRP end effector to elbow: IE module
    /// with its two motors, Schmidt coupling), kg. The moving parts total 5.98 kg (000 §3.2);
    /// the split 4.98 / 1.0 kg is assumed (typical range 4–5.5 kg).
    pub device_upper_kg: f64,
    /// Their centre of mass from the GH centre along the humerus, m (assumed 0.15; 0.1–0.2).
    pub device_upper_com_m: f64,
    /// Forearm–wrist module and handle, kg (assumed 1.0; 0.5–1.5).
    pub device_forearm_kg: f64,
    /// Their centre of mass from the elbow along the forearm, m (assumed 0.10; 0.08–0.15).
    pub device_forearm_com_m: f64,
    /// GH centre to elbow axis, m (0.33, male humerus, 000 Table 4.3; 0.19–0.43 link range).
    pub upper_arm_m: f64,
    /// Nominal arm the springs are designed for (000 §3.2: 3.5 kg average male arm): upper
    /// arm mass, kg (assumed 2.0 = 57 % of 3.5 kg, de Leva segment fractions).
    pub arm_upper_kg: f64,
    /// Upper-arm centre of mass from the GH centre, m (0.19 = 57.7 % of 0.33, de Leva).
    pub arm_upper_com_m: f64,
    /// Forearm + hand mass, kg (assumed 1.5).
    pub arm_forearm_kg: f64,
    /// Forearm + hand centre of mass from the elbow, m (assumed 0.16; 0.12–0.2).
    pub arm_forearm_com_m: f64,
    /// Elbow flexion at which Z coincides with the centre of mass ("fully flexed", 000 §3.2),
    /// rad (assumed 160°, the folded forearm against the cuff; 146°–170°).
    pub balanced_elbow_rad: f64,
    /// Arm mass the spring preload is tensioned for, kg: 0 = device alone (default, bench use
    /// without a patient), 3.5 = the thesis design load. Scales the nominal arm above.
    pub preload_arm_mass_kg: f64,
    /// Whether the springs are hooked up (default true; false = the bare device weight, for a
    /// characterization without the compensator).
    pub springs: bool,
    /// Design spring constant k1, N/m (3 N/mm, 000 §3.2) — documents the built compensator;
    /// with zero-length springs the balance does not depend on it once eq. (50) holds.
    pub k1_n_per_m: f64,
    /// Design spring constant k2, N/m (2 N/mm, 000 §3.2).
    pub k2_n_per_m: f64,
}

impl Default for GravityParams {
    fn default() -> Self {
        Self {
            device_upper_kg: 4.98,
            device_upper_com_m: 0.15,
            device_forearm_kg: 1.0,
            device_forearm_com_m: 0.10,
            upper_arm_m: 0.33,
            arm_upper_kg: 2.0,
            arm_upper_com_m: 0.19,
            arm_forearm_kg: 1.5,
            arm_forearm_com_m: 0.16,
            balanced_elbow_rad: 160f64.to_radians(),
            preload_arm_mass_kg: 0.0,
            springs: true,
            k1_n_per_m: 3000.0,
            k2_n_per_m: 2000.0,
        }
    }
}

/// Nominal arm mass of the design (000 §3.2), kg.
pub const NOMINAL_ARM_KG: f64 = 3.5;

impl GravityParams {
    /// First moments `(a, b)` of the device alone, kg·m.
    pub fn device_moments(&self) -> (f64, f64) {
        (
            self.device_upper_kg * self.device_upper_com_m
                + self.device_forearm_kg * self.upper_arm_m,
            self.device_forearm_kg * self.device_forearm_com_m,
        )
    }

    /// First moments `(a, b)` of an arm of `mass_kg` distributed like the nominal arm, kg·m.
    pub fn arm_moments(&self, mass_kg: f64) -> (f64, f64) {
        let scale = mass_kg / (self.arm_upper_kg + self.arm_forearm_kg);
        (
            scale
                * (self.arm_upper_kg * self.arm_upper_com_m
                    + self.arm_forearm_kg * self.upper_arm_m),
            scale * self.arm_forearm_kg * self.arm_forearm_com_m,
        )
    }

    /// Compensated share of device + nominal arm at elbow flexion `elbow_rad` (module docs).
    pub fn share(&self, elbow_rad: f64) -> f64 {
        let (ad, bd) = self.device_moments();
        let (aa, ba) = self.arm_moments(self.arm_upper_kg + self.arm_forearm_kg);
        let (a, b) = (ad + aa, bd + ba);
        let (s, c) = elbow_rad.sin_cos();
        let (sz, cz) = self.balanced_elbow_rad.sin_cos();
        let mu = (a + b * c).hypot(b * s);
        let rho = b * (c - cz).hypot(s - sz);
        if mu > 0.0 { 1.0 - rho / mu } else { 1.0 }
    }

    /// Residual (device weight + springs) generalized forces `(Q_gh_z N, Q_flexion N·m,
    /// Q_elbow N·m)` at flexion `theta_rad` and elbow `elbow_rad`.
    pub fn residual(&self, theta_rad: f64, elbow_rad: f64) -> (f64, f64, f64) {
        let g = GRAVITY_M_PER_S2;
        let (ad, bd) = self.device_moments();
        if !self.springs {
            let q_elbow = -g * bd * (theta_rad + elbow_rad).sin();
            return (0.0, -g * ad * theta_rad.sin() + q_elbow, q_elbow);
        }
        let (aa, ba) = self.arm_moments(self.preload_arm_mass_kg);
        let bz = bd + ba;
        let q_theta = g
            * (aa * theta_rad.sin() - bd * (theta_rad + elbow_rad).sin()
                + bz * (theta_rad + self.balanced_elbow_rad).sin());
        let q_elbow = -g * bd * (theta_rad + elbow_rad).sin();
        (self.preload_arm_mass_kg * g, q_theta, q_elbow)
    }

    /// Potential of the residual forces (device weight + springs), J, up to a constant.
    pub fn potential_j(&self, gh_z_m: f64, theta_rad: f64, elbow_rad: f64) -> f64 {
        let g = GRAVITY_M_PER_S2;
        let (ad, bd) = self.device_moments();
        if !self.springs {
            return -g * (ad * theta_rad.cos() + bd * (theta_rad + elbow_rad).cos());
        }
        let (aa, ba) = self.arm_moments(self.preload_arm_mass_kg);
        let bz = bd + ba;
        -g * (-aa * theta_rad.cos() + bd * (theta_rad + elbow_rad).cos()
            - bz * (theta_rad + self.balanced_elbow_rad).cos())
            - self.preload_arm_mass_kg * g * gh_z_m
    }
}

/// Share of the gravitational effect of device + nominal 3.5 kg arm that the springs cancel at
/// elbow flexion `elbow_rad` (default parameters; > 0.7 over 27°–149°, 000 §3.2).
pub fn gravity_compensation_share(elbow_rad: f64) -> f64 {
    GravityParams::default().share(elbow_rad)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residual_is_the_gradient_of_the_potential() {
        let p = GravityParams {
            preload_arm_mass_kg: 3.5,
            ..GravityParams::default()
        };
        let (z, th, el) = (0.01, 0.4, 1.1);
        let h = 1e-6;
        for p in [
            p,
            GravityParams {
                springs: false,
                ..p
            },
        ] {
            let (qz, qt, qe) = p.residual(th, el);
            let d = |f: &dyn Fn(f64) -> f64| -(f(h) - f(-h)) / (2.0 * h);
            approx::assert_abs_diff_eq!(qz, d(&|e| p.potential_j(z + e, th, el)), epsilon = 1e-6);
            approx::assert_abs_diff_eq!(qt, d(&|e| p.potential_j(z, th + e, el)), epsilon = 1e-6);
            approx::assert_abs_diff_eq!(qe, d(&|e| p.potential_j(z, th, el + e)), epsilon = 1e-6);
        }
    }

    #[test]
    fn full_flexion_is_fully_balanced() {
        let p = GravityParams::default();
        approx::assert_abs_diff_eq!(p.share(p.balanced_elbow_rad), 1.0, epsilon = 1e-12);
        // Device alone at the balanced elbow angle: no residual moment on flexion.
        let (_, qt, _) = p.residual(0.7, p.balanced_elbow_rad);
        approx::assert_abs_diff_eq!(qt, 0.0, epsilon = 1e-12);
    }
}
