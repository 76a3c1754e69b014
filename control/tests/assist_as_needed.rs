//! Assist-as-needed keeps a limp arm supported, withdraws support from an able patient and
//! ranks the others by what they need (issue 16: every preset got the identical sequence
//! 1.00 → 0.35 from the forgetting factor alone, and a limp arm fell to 0.38 after 20
//! repetitions; on this test's exercise the former law gave every patient 1.00 0.90 0.81 0.73
//! 0.66 0.59 and then 0.43 healthy … 0.49 limp … 0.54 severe). Elbow flexion/extension
//! ±0.4 rad about 1.3 rad at 0.25 Hz on AssistOn-Arm, default assist-as-needed parameters,
//! 20 repetitions per patient.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::patient::PatientParams;

mod common;
use common::run::run_to_completion;

const REPETITIONS: usize = 20;

/// Support level during each repetition (index = repetitions completed) and at the end.
fn support(preset: &str, effort: Option<f64>) -> (Vec<f64>, f64) {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("center_rad", N(1.3)),
        ("amplitude_rad", N(0.4)),
        ("frequency_hz", N(0.25)),
        ("repetitions", N(REPETITIONS as f64)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        Mode::ActiveAssisted,
        &ParamList(&params),
    )
    .unwrap();
    let mut patient = PatientParams::preset(preset).unwrap();
    if let Some(e) = effort {
        patient.voluntary.effort = e;
    }
    let mut levels = vec![f64::NAN; REPETITIONS];
    let r = run_to_completion(&d, plan, patient, 7, preset, &mut |s| {
        if let Some(l) = levels.get_mut(s.rep as usize)
            && s.assistance.is_finite()
        {
            *l = s.assistance;
        }
    });
    let fmt: Vec<String> = levels.iter().map(|l| format!("{l:.2}")).collect();
    println!("{preset} (effort {effort:?}): {}", fmt.join(" "));
    (levels, r.metrics.final_assistance.unwrap())
}

#[test]
fn support_is_kept_for_a_limp_arm_withdrawn_from_an_able_one_and_ranked_between() {
    // A limp arm (the severe preset, relaxed): its error answers every withdrawal of support
    // in full (the device's torque share stays at 1), so it keeps its support.
    let (limp, limp_final) = support("severe_hemiparesis", Some(0.0));
    assert!(limp_final >= 0.9, "limp arm ends at {limp_final}");
    assert!(limp.iter().all(|&l| l >= 0.9), "{limp:?}");
    // A healthy patient trying hard tracks within the tolerance and takes the movement
    // over: below 0.3 within 10 repetitions (measured: 0.20 from the fifth on).
    let (healthy, _) = support("healthy", Some(1.0));
    assert!(healthy[..=10].iter().any(|&l| l < 0.3), "{healthy:?}");
    // Milder impairment, less support: measured at the end mild 0.29, spastic 0.50,
    // severe 0.59 (and healthy at the preset's effort 0.20).
    let (_, mild) = support("mild_hemiparesis", None);
    let (_, severe) = support("severe_hemiparesis", None);
    let (_, spastic) = support("spastic", None);
    let (_, relaxed_healthy) = support("healthy", None);
    assert!(mild + 0.1 < severe, "mild {mild} vs severe {severe}");
    assert!(
        relaxed_healthy <= mild && spastic < limp_final,
        "{relaxed_healthy} {spastic}"
    );
}
