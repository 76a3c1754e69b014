//! Tracking on the patient: every exercise type on both devices, passive mode, the
//! healthy patient, through the headless simulation (the live runtime's code). Issue 16:
//! the runtime carries the device compensation the digital twin proved.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, ParamValue, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::Phase;

mod common;
use common::run::run_to_completion;

/// Steady-phase RMS tracking error over the exercise's primary DoFs (rad or m).
fn steady_rms(model: DeviceModel, ty: ExerciseType, params: &[(&str, ParamValue)]) -> f64 {
    // The healthy preset as the runtime instructs it: relaxed on AssistOn-Arm, holding its
    // arm light (its preset's half effort) on the 5-DoF device, which cannot yet carry a
    // relaxed arm (`DeviceDescription::carries_a_relaxed_arm`).
    let d = DeviceDescription::for_model(model);
    let plan = plan_exercise(&d, ty, Mode::Passive, &ParamList(params)).unwrap();
    let primary = plan.primary_dofs();
    let patient = PatientParams::preset("healthy").unwrap();
    let (mut sum, mut n) = (0.0, 0u64);
    let what = format!("{ty:?}");
    run_to_completion(&d, plan, patient, 3, &what, &mut |s| {
        if s.phase == Phase::Steady {
            for &i in primary {
                let e = s.reference[i] - s.position[i];
                if e.is_finite() {
                    sum += e * e;
                    n += 1;
                }
            }
        }
    });
    assert!(n > 1000, "{ty:?}: {n} steady samples");
    (sum / n as f64).sqrt()
}

/// One tracking case: device, exercise type, parameters.
type Case = (
    DeviceModel,
    ExerciseType,
    Vec<(&'static str, ParamValue<'static>)>,
);

/// Every passive exercise of both devices at a therapy speed: (device, type, parameters, unit
/// scale for the table, unit).
fn cases() -> Vec<Case> {
    use DeviceModel::{AssistOnArm as A, Overconstrained5Dof as O};
    use ExerciseType as E;
    let sine = |c: f64, a: f64, f: f64| {
        vec![
            ("center_rad", N(c)),
            ("amplitude_rad", N(a)),
            ("frequency_hz", N(f)),
            ("repetitions", N(4.0)),
        ]
    };
    vec![
        (
            A,
            E::GhMobilisation,
            vec![
                ("pattern", T("circle")),
                ("amplitude_m", N(0.015)),
                ("frequency_hz", N(0.5)),
                ("repetitions", N(4.0)),
            ],
        ),
        (
            A,
            E::ScapularStabilisation,
            vec![
                ("target_x_m", N(0.01)),
                ("target_z_m", N(0.01)),
                ("stiffness_n_per_m", N(2000.0)),
                ("repetitions", N(4.0)),
            ],
        ),
        (
            A,
            E::ShRhythm,
            vec![
                ("movement", T("flexion")),
                ("form", T("guided")),
                ("amplitude_rad", N(1.2)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(4.0)),
            ],
        ),
        (A, E::ShoulderFlexionExtension, sine(0.9, 0.8, 0.25)),
        (A, E::ShoulderAbductionAdduction, sine(0.9, 0.6, 0.25)),
        (A, E::InternalExternalRotation, sine(0.0, 0.8, 0.25)),
        (A, E::ElbowFlexionExtension, sine(1.309, 0.9, 0.25)),
        (O, E::ShoulderFlexionExtension, sine(0.35, 0.3, 0.25)),
        (O, E::ShoulderAbductionAdduction, sine(0.2, 0.6, 0.25)),
        (O, E::InternalExternalRotation, sine(0.0, 0.6, 0.25)),
        (O, E::ElbowFlexionExtension, sine(1.9, 0.5, 0.25)),
        (O, E::PronationSupination, sine(-0.5, 0.8, 0.25)),
    ]
}

/// Steady-phase RMS before the runtime carried the device compensation (commit f0b8f3d,
/// the same cases and seeds), in case order.
const BEFORE: [f64; 12] = [
    0.00088, 0.07414, 0.08814, 0.09864, 0.09925, 0.00553, 0.04974, 0.05935, 0.10816, 0.06898,
    0.12042, 0.13151,
];

#[test]
fn the_patient_gets_the_device_compensation_the_twin_proved() {
    let mut table = String::from(
        "| device | exercise | before | after | ratio |\n| --- | --- | --- | --- | --- |\n",
    );
    let mut failures = Vec::new();
    for ((model, ty, params), before) in cases().into_iter().zip(BEFORE) {
        let after = steady_rms(model, ty, &params);
        table.push_str(&format!(
            "| {} | {} | {before:.5} | {after:.5} | {:.1}× |\n",
            model.as_str(),
            ty.as_str(),
            before / after
        ));
        // Issue 16: at least twice lower on AssistOn-Arm (measured 10–18×). The 5-DoF device
        // is not compensated yet (its relaxed patient cannot start at home; see
        // `actuation::compensation`): it must not get worse.
        let ok = if model == DeviceModel::AssistOnArm {
            after <= 0.5 * before
        } else {
            after <= 1.2 * before
        };
        if !ok {
            failures.push(format!(
                "{} {}: {before} -> {after}",
                model.as_str(),
                ty.as_str()
            ));
        }
    }
    println!("{table}");
    assert!(failures.is_empty(), "{failures:#?}\n{table}");
}
