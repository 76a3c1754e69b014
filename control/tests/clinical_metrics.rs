//! What a clinician reads after an exercise is what the exercise did (issue 16): the range of
//! motion of its movement, not of the approach from home.

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::metrics::ExerciseMetrics;
use exoarm_control::patient::PatientParams;

mod common;
use common::run::run_to_completion;

/// Passive elbow flexion/extension on AssistOn-Arm, `amplitude_rad` about `center_rad` at
/// 0.25 Hz, `repetitions` times, on the healthy preset.
fn passive_elbow(center_rad: f64, amplitude_rad: f64, repetitions: f64) -> ExerciseMetrics {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("center_rad", N(center_rad)),
        ("amplitude_rad", N(amplitude_rad)),
        ("frequency_hz", N(0.25)),
        ("repetitions", N(repetitions)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        Mode::Passive,
        &ParamList(&params),
    )
    .unwrap();
    let patient = PatientParams::preset("healthy").unwrap();
    run_to_completion(&d, plan, patient, 7, "passive elbow", &mut |_| {}).metrics
}

#[test]
fn range_of_motion_is_the_movement_not_the_approach_from_home() {
    // 0.1 rad peak to peak centred at 57°: the clinician must read ≈ 5.7°, not the 57° the
    // elbow travelled from home to get there (issue 16: 64.9°).
    let amplitude = 0.05;
    for repetitions in [5.0, 2.0] {
        let m = passive_elbow(1.0, amplitude, repetitions);
        let rom = m.range_of_motion["elbow_rad"];
        println!(
            "{repetitions} reps: elbow ROM {rom:.4} rad = {:.2}°",
            rom.to_degrees()
        );
        // Within 2 × amplitude of the prescribed 0.1 rad: the approach from home (90°) alone
        // is 0.57 rad (measured before: 0.570 rad = 32.7° with 5 and with 2 repetitions).
        // Measured now 0.077 rad with 5 repetitions (the elbow moves a little less than its
        // reference) and 0.116 rad with 2 (the window keeps ≤ 10 % of the approach).
        assert!(
            (rom - 2.0 * amplitude).abs() < 2.0 * amplitude,
            "{repetitions} reps: ROM {rom} rad"
        );
    }
}

/// The demo's SH-rhythm diagnostic (flexion to 1.4 rad at 0.18 Hz, the device imposing the
/// elevation, the GH centre compliant) on `preset`, `repetitions` times.
fn sh_diagnostic(preset: &str, repetitions: f64) -> ExerciseMetrics {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("movement", T("flexion")),
        ("form", T("diagnostic")),
        ("amplitude_rad", N(1.4)),
        ("frequency_hz", N(0.18)),
        ("repetitions", N(repetitions)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ShRhythm,
        Mode::Passive,
        &ParamList(&params),
    )
    .unwrap();
    let patient = PatientParams::preset(preset).unwrap();
    run_to_completion(&d, plan, patient, 7, preset, &mut |_| {}).metrics
}

#[test]
fn sh_ratio_reads_each_patients_rhythm_from_steady_cycles_only() {
    // 6 repetitions: 4 steady cycles. Measured (relaxed patients): healthy 1.92, mild 1.59,
    // severe 1.08, spastic 1.23 against their presets' 2.0, 1.7, 1.2, 1.4 (before: 2.41, 2.28, 2.03, 2.27
    // over every sample; 2.74, 2.67, 2.47, 2.73 over the steady cycles without the force
    // compensation; with 2 repetitions 8.0, 8.4, 10.2, 9.5: severe above healthy).
    let presets = [
        "healthy",
        "mild_hemiparesis",
        "severe_hemiparesis",
        "spastic",
    ];
    let mut read = Vec::new();
    for preset in presets {
        let m = sh_diagnostic(preset, 6.0);
        let ratio = m.sh_ratio.expect("four steady cycles give a ratio");
        let expected = PatientParams::preset(preset).unwrap().girdle.sh_ratio;
        println!("{preset}: sh_ratio {ratio:.3} (preset {expected})");
        assert!(
            (ratio - expected).abs() < 0.4,
            "{preset}: {ratio} vs {expected}"
        );
        assert_eq!(m.sh_ratio_note, None);
        read.push(ratio);
    }
    // A clinician reads the presets in their order: healthy > mild > spastic > severe.
    assert!(
        read[0] > read[1] && read[1] > read[3] && read[3] > read[2],
        "{read:?}"
    );
    // 3 repetitions: ramp-in, one steady cycle, ramp-out. Too few, and the metrics say so.
    let m = sh_diagnostic("healthy", 3.0);
    assert_eq!(m.sh_ratio, None);
    let note = m.sh_ratio_note.expect("the reason");
    println!("3 repetitions: {note}");
    assert!(note.contains("1 complete cycle"), "{note}");
}

#[test]
fn a_guided_sh_rhythm_followed_by_a_ratio_2_patient_reads_2() {
    // Issue 16: the patient's voluntary GH force pulled towards its home as well as the
    // girdle did, so a healthy (2:1) shoulder following a 2:1 guided elevation read 1.14. The
    // GH intent is now relative to the girdle's own set-point.
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("movement", T("flexion")),
        ("form", T("guided")),
        ("ratio", N(2.0)),
        ("amplitude_rad", N(1.4)),
        ("frequency_hz", N(0.18)),
        ("repetitions", N(6.0)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ShRhythm,
        Mode::ActiveAssisted,
        &ParamList(&params),
    )
    .unwrap();
    let patient = PatientParams::preset("healthy").unwrap();
    let m = run_to_completion(&d, plan, patient, 7, "guided", &mut |_| {}).metrics;
    let ratio = m.sh_ratio.expect("four steady cycles give a ratio");
    println!("guided 2:1, healthy, active-assisted: sh_ratio {ratio:.3}");
    assert!((ratio - 2.0).abs() < 0.3, "{ratio}");
}
