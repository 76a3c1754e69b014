//! What each therapy mode does to the exercised DoFs, and its parameters.
//!
//! | mode | law on the exercised ("primary") DoFs |
//! | --- | --- |
//! | `passive` | impedance towards the reference with the prescribed stiffness: the device moves the limb |
//! | `active_assisted` | assist-as-needed: the same impedance scaled by a support level that adapts after every repetition (from the timing-tolerant error and the device's torque share, [`crate::control_law::mode_law`]) |
//! | `active` | transparent: zero stiffness and damping; optional compensation of the arm's weight (`gravity_compensation`, any mode) |
//! | `resistive` | a spring towards the exercise's start posture plus a damper: the device opposes the motion |
//!
//! In every mode the reference is still the patient's visual target (telemetry `ref.*`, the
//! simulated patient follows it) and the DoFs the exercise does not move are held.
//!
//! The laws themselves (impedance, assist-as-needed, transparent, resistive) live in
//! [`crate::control_law::mode_law`]; this module maps a mode and its parameters to one.

use super::schema::{ParamSpec, Values};
use super::{FieldError, Mode, field};
pub use crate::control_law::mode_law::{AssistAsNeeded, ControlSpec, ModeLaw};

/// Default share of the nominal arm's weight the device cancels on the exercised joints, in
/// every mode: 0. A patient who lifts their own arm would be lifted twice (the simulated
/// healthy patient overshoots by 0.3 rad in active shoulder flexion with full support), so
/// weight support is the therapist's choice for a weak arm.
pub const DEFAULT_GRAVITY_COMPENSATION: f64 = 0.0;

/// Units of the resistive parameters: the exercise's primary DoFs are translations or
/// rotations.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PrimaryUnit {
    /// GH translations.
    Translation,
    /// Joint rotations.
    Rotation,
}

/// Mode-specific parameter specs (see the module docs). `force_feedback` says whether the
/// exercise runs on the 3RRP with its force/torque sensor.
pub fn mode_specs(mode: Mode, unit: PrimaryUnit, force_feedback: bool) -> Vec<ParamSpec> {
    let mut specs = vec![
        ParamSpec::number(
            "gravity_compensation",
            "1",
            (0.0, 1.0),
            "share of the arm's weight the device cancels on the exercised joints (weight support for a weak arm; 0 = transparent)",
        )
        .or(DEFAULT_GRAVITY_COMPENSATION),
    ];
    if force_feedback {
        specs.push(
            ParamSpec::number(
                "force_feedback_gain",
                "1",
                (0.0, 1.0),
                "inner force-loop gain of closed-loop impedance with the shoulder force sensor (0 = open loop; thesis 0.5)",
            )
            .or(0.0),
        );
    }
    match mode {
        Mode::ActiveAssisted => specs.extend([
            ParamSpec::number("min_assistance", "1", (0.0, 1.0), "lowest support level").or(0.2),
            ParamSpec::number("max_assistance", "1", (0.0, 1.0), "highest support level").or(1.0),
            ParamSpec::number(
                "initial_assistance",
                "1",
                (0.0, 1.0),
                "support level of the first repetition (default: max_assistance)",
            )
            .optional(),
            ParamSpec::number(
                "adaptation_gain",
                "1",
                (0.0, 50.0),
                "support added per unit of RMS tracking error above the tolerance, relative to the amplitude (the error against the target delayed by the patient's reaction lag)",
            )
            .or(10.0),
            ParamSpec::number(
                "forgetting_factor",
                "1",
                (0.5, 1.0),
                "share of the support kept from one repetition to the next",
            )
            .or(0.8),
            ParamSpec::number(
                "error_tolerance",
                "1",
                (0.0, 1.0),
                "RMS tracking error, as a share of the amplitude, that needs no more support (the patient's reaction lag forgiven)",
            )
            .or(0.07),
            ParamSpec::number(
                "torque_share_gain",
                "1",
                (0.0, 5.0),
                "support added per unit of the device's torque share above its tolerance (the torque the device still delivers relative to the first full-amplitude repetition)",
            )
            .or(1.0),
            ParamSpec::number(
                "torque_share_tolerance",
                "1",
                (0.5, 1.0),
                "torque share at which the patient is taken to carry their part (a limb that leaves the device the same torque as the support falls keeps it)",
            )
            .or(0.9),
        ]),
        Mode::Resistive => match unit {
            PrimaryUnit::Rotation => specs.extend([
                ParamSpec::number(
                    "resistance_stiffness_nm_per_rad",
                    "N·m/rad",
                    (0.0, 30.0),
                    "spring towards the start posture that the patient works against",
                )
                .or(5.0),
                ParamSpec::number(
                    "resistance_damping_nm_s_per_rad",
                    "N·m·s/rad",
                    (0.0, 10.0),
                    "damping that opposes the patient's speed",
                )
                .or(2.0),
            ]),
            PrimaryUnit::Translation => specs.extend([
                ParamSpec::number(
                    "resistance_stiffness_n_per_m",
                    "N/m",
                    (0.0, 2000.0),
                    "spring towards the start posture that the patient works against",
                )
                .or(300.0),
                ParamSpec::number(
                    "resistance_damping_n_s_per_m",
                    "N·s/m",
                    (0.0, 400.0),
                    "damping that opposes the patient's speed",
                )
                .or(100.0),
            ]),
        },
        Mode::Passive | Mode::Active => {}
    }
    specs
}

/// Builds the [`ControlSpec`] from values parsed with [`mode_specs`].
pub fn control_spec(
    mode: Mode,
    unit: PrimaryUnit,
    values: &Values,
    errors: &mut Vec<FieldError>,
) -> Option<ControlSpec> {
    let gravity_compensation = values.number("gravity_compensation")?;
    let force_feedback_gain = values.number("force_feedback_gain").unwrap_or(0.0);
    let law = match mode {
        Mode::Passive => ModeLaw::Impedance,
        Mode::Active => ModeLaw::Transparent,
        Mode::ActiveAssisted => {
            let min_level = values.number("min_assistance")?;
            let max_level = values.number("max_assistance")?;
            if max_level < min_level {
                errors.push(field(
                    "params.max_assistance",
                    format!("max_assistance {max_level} is below min_assistance {min_level}"),
                ));
                return None;
            }
            let initial_level = values.number("initial_assistance").unwrap_or(max_level);
            if !(min_level..=max_level).contains(&initial_level) {
                errors.push(field(
                    "params.initial_assistance",
                    format!(
                        "initial_assistance {initial_level} must lie between min_assistance {min_level} and max_assistance {max_level}"
                    ),
                ));
                return None;
            }
            ModeLaw::AssistAsNeeded(AssistAsNeeded {
                min_level,
                max_level,
                initial_level,
                adaptation_gain: values.number("adaptation_gain")?,
                forgetting_factor: values.number("forgetting_factor")?,
                error_tolerance: values.number("error_tolerance")?,
                torque_share_gain: values.number("torque_share_gain")?,
                torque_share_tolerance: values.number("torque_share_tolerance")?,
            })
        }
        Mode::Resistive => {
            let (k, d) = match unit {
                PrimaryUnit::Rotation => (
                    "resistance_stiffness_nm_per_rad",
                    "resistance_damping_nm_s_per_rad",
                ),
                PrimaryUnit::Translation => (
                    "resistance_stiffness_n_per_m",
                    "resistance_damping_n_s_per_m",
                ),
            };
            ModeLaw::Resistive {
                stiffness: values.number(k)?,
                damping: values.number(d)?,
            }
        }
    };
    Some(ControlSpec {
        law,
        gravity_compensation,
        force_feedback_gain,
    })
}
