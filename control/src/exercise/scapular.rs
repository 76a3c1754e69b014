//! Scapular stabilisation (000 §1.2: scapular stabilisation against dyskinesia): the 3RRP
//! holds the GH centre at a target offset from home with a set stiffness while the patient
//! raises and lowers the arm (shoulder flexion `theta`, the exercise's moved DoF: the mode acts
//! on it), optionally with a device-generated force perturbation on the GH centre.
//!
//! Target `p(τ) = home + E(τ) t`; arm `theta(τ) = E(τ) (A/2)(1 − cos 2π f τ)` (from hanging up
//! to `A` and back each cycle); perturbation `F(τ) = E(τ) P (sin 2π 0.7 τ, sin 2π 1.1 τ)/√2`
//! (two incommensurate sines, so the patient cannot anticipate it). The metric is the GH-centre
//! deviation from the target (RMS tracking error of `gh_x_m`, `gh_z_m`).

use core::f64::consts::{FRAC_1_SQRT_2, PI};

use super::modes::{self, ControlSpec, PrimaryUnit};
use super::schema::{ParamSpec, Values, length_specs};
use super::timing::{Progress, Timing, parse_length};
use super::{FieldError, Mode, ParamSource, field};
use crate::device::{DeviceDescription, assiston};
use crate::sample::MAX_DOFS;

/// Largest static displacement the perturbation may cause against the hold, `P / k`, m.
pub const MAX_PERTURBATION_DISPLACEMENT_M: f64 = 0.01;
/// Perturbation frequencies, Hz.
pub const PERTURBATION_HZ: [f64; 2] = [0.7, 1.1];
/// Cap on the speed of the GH target while it is brought in, m/s.
pub const MAX_LEAD_IN_SPEED_M_PER_S: f64 = 0.05;
/// Cap on the steady peak speed of the arm target, rad/s (as the joint exercises).
pub const MAX_ARM_SPEED_RAD_PER_S: f64 = super::joint::MAX_PEAK_SPEED_RAD_PER_S;

/// A validated scapular stabilisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScapularPlan {
    /// GH target offset from home (x, z), m.
    pub target_m: [f64; 2],
    /// Hold stiffness of the GH centre, N/m.
    pub stiffness_n_per_m: f64,
    /// Perturbation amplitude, N.
    pub perturbation_n: f64,
    /// Peak shoulder flexion of the arm movement, rad.
    pub arm_amplitude_rad: f64,
    /// Impedance stiffness on the arm movement, N·m/rad.
    pub arm_stiffness_nm_per_rad: f64,
    /// Arm cycles and length.
    pub timing: Timing,
    /// Mode law (on the arm movement).
    pub control: ControlSpec,
}

/// Parameter specs.
pub fn specs(description: &DeviceDescription, mode: Mode) -> Vec<ParamSpec> {
    let x = &description.dofs[assiston::GH_X];
    let z = &description.dofs[assiston::GH_Z];
    let theta = &description.dofs[assiston::FLEXION];
    let mut specs = vec![
        ParamSpec::number(
            "target_x_m",
            "m",
            (x.min, x.max),
            "GH-centre target, protraction (+) / retraction (−) from home",
        ),
        ParamSpec::number(
            "target_z_m",
            "m",
            (z.min, z.max),
            "GH-centre target, elevation (+) / depression (−) from home",
        ),
        ParamSpec::number(
            "stiffness_n_per_m",
            "N/m",
            (
                super::gh_mobilisation::MIN_STIFFNESS_N_PER_M,
                super::gh_mobilisation::MAX_STIFFNESS_N_PER_M,
            ),
            "stiffness with which the GH centre is held at the target",
        ),
        ParamSpec::number(
            "perturbation_n",
            "N",
            (0.0, 30.0),
            "amplitude of the device's force perturbation on the GH centre",
        )
        .or(0.0),
        ParamSpec::number(
            "arm_amplitude_rad",
            "rad",
            (0.0, theta.max.min(PI / 2.0)),
            "peak shoulder flexion the patient performs while the GH centre is held",
        )
        .or(0.5),
        ParamSpec::number(
            "arm_stiffness_nm_per_rad",
            "N·m/rad",
            super::joint::STIFFNESS_RANGE_NM_PER_RAD,
            "impedance stiffness on the arm movement",
        )
        .or(50.0),
        ParamSpec::number(
            "frequency_hz",
            "Hz",
            (
                super::gh_mobilisation::MIN_FREQUENCY_HZ,
                super::gh_mobilisation::MAX_FREQUENCY_HZ,
            ),
            "arm movement cycles per second (one cycle = one repetition)",
        )
        .or(0.2),
    ];
    specs.extend(length_specs());
    specs.extend(modes::mode_specs(mode, PrimaryUnit::Rotation, true));
    specs
}

/// Validates a scapular stabilisation on AssistOn-Arm.
pub fn plan(
    description: &DeviceDescription,
    mode: Mode,
    params: &dyn ParamSource,
) -> Result<ScapularPlan, Vec<FieldError>> {
    let mut errors = Vec::new();
    let specs = specs(description, mode);
    let values = Values::parse(params, &specs, &mut errors);
    let frequency = values.number("frequency_hz");
    let length = parse_length(params, frequency, &mut errors);
    let target = values.number("target_x_m").zip(values.number("target_z_m"));
    let k = values.number("stiffness_n_per_m");
    let p = values.number("perturbation_n");
    let a = values.number("arm_amplitude_rad");
    if let (Some(k), Some(p)) = (k, p)
        && p / k > MAX_PERTURBATION_DISPLACEMENT_M + 1e-12
    {
        errors.push(field(
            "params.perturbation_n",
            format!(
                "a {p} N perturbation against {k} N/m would push the GH centre {:.1} mm off the target, more than {:.0} mm; lower it or raise stiffness_n_per_m",
                1e3 * p / k,
                1e3 * MAX_PERTURBATION_DISPLACEMENT_M
            ),
        ));
    }
    if let (Some(f), Some(length)) = (frequency, length) {
        let timing = Timing {
            frequency_hz: f,
            length,
        };
        if let Some((x, z)) = target {
            let speed = 1.875 * x.hypot(z) / timing.ramp_duration_s();
            if speed > MAX_LEAD_IN_SPEED_M_PER_S {
                errors.push(field(
                    "params.frequency_hz",
                    format!(
                        "the GH centre would move to the target at {:.0} mm/s during the first cycle, above {:.0} mm/s; lower the frequency",
                        1e3 * speed,
                        1e3 * MAX_LEAD_IN_SPEED_M_PER_S
                    ),
                ));
            }
        }
        if let Some(a) = a {
            // Peak of (A/2) ω sin u plus the envelope's share.
            let speed = 0.5 * a * 2.0 * PI * f + 1.875 * a / timing.ramp_duration_s();
            if speed > MAX_ARM_SPEED_RAD_PER_S {
                errors.push(field(
                    "params.frequency_hz",
                    format!(
                        "the arm target would move at {:.0}°/s, above {:.0}°/s; lower the frequency or arm_amplitude_rad",
                        speed.to_degrees(),
                        MAX_ARM_SPEED_RAD_PER_S.to_degrees()
                    ),
                ));
            }
        }
    }
    let control = modes::control_spec(mode, PrimaryUnit::Rotation, &values, &mut errors);
    match (
        target,
        k,
        p,
        a,
        values.number("arm_stiffness_nm_per_rad"),
        frequency,
        length,
        control,
    ) {
        (
            Some((x, z)),
            Some(k),
            Some(p),
            Some(a),
            Some(ka),
            Some(f),
            Some(length),
            Some(control),
        ) if errors.is_empty() => Ok(ScapularPlan {
            target_m: [x, z],
            stiffness_n_per_m: k,
            perturbation_n: p,
            arm_amplitude_rad: a,
            arm_stiffness_nm_per_rad: ka,
            timing: Timing {
                frequency_hz: f,
                length,
            },
            control,
        }),
        _ => Err(errors),
    }
}

impl ScapularPlan {
    /// Writes the GH target and the arm target at `tau_s` (relative to `home`).
    pub fn target(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) -> Progress {
        let (e, e_dot) = self.timing.envelope(tau_s);
        for (k, dof) in [assiston::GH_X, assiston::GH_Z].into_iter().enumerate() {
            position[dof] = home[dof] + e * self.target_m[k];
            velocity[dof] = e_dot * self.target_m[k];
        }
        let (theta, theta_dot) = self.timing.raise_and_lower(tau_s, self.arm_amplitude_rad);
        position[assiston::FLEXION] = home[assiston::FLEXION] + theta;
        velocity[assiston::FLEXION] = theta_dot;
        self.timing.progress(tau_s)
    }

    /// The resistive anchor: the arm hanging, the GH centre at its target.
    pub fn anchor(
        &self,
        tau_s: f64,
        home: &[f64; MAX_DOFS],
        position: &mut [f64; MAX_DOFS],
        velocity: &mut [f64; MAX_DOFS],
    ) {
        self.target(tau_s, home, position, velocity);
        super::hang_the_arm(home, position, velocity);
    }

    /// Perturbation force on the GH centre (x, z), N.
    pub fn perturbation_n(&self, tau_s: f64) -> [f64; 2] {
        if self.perturbation_n == 0.0 {
            return [0.0; 2];
        }
        let (e, _) = self.timing.envelope(tau_s);
        let a = e * self.perturbation_n * FRAC_1_SQRT_2;
        [
            a * (2.0 * PI * PERTURBATION_HZ[0] * tau_s).sin(),
            a * (2.0 * PI * PERTURBATION_HZ[1] * tau_s).sin(),
        ]
    }
}
