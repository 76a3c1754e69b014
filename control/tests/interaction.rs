//! Interaction measured on the exercised DoF: a clinician reads the limb's resistance to a
//! passive movement in the metrics, ordered as the presets are (issue 16).

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::metrics::ExerciseMetrics;
use exoarm_control::patient::PatientParams;

mod common;
use common::run::run_to_completion;

const PRESETS: [&str; 4] = [
    "healthy",
    "mild_hemiparesis",
    "severe_hemiparesis",
    "spastic",
];

/// Elbow flexion/extension ± 0.4 rad about the middle of the device's range in `mode`, on
/// `preset`, at `frequency_hz`, `repetitions` times.
fn elbow(
    model: DeviceModel,
    mode: Mode,
    preset: &str,
    frequency_hz: f64,
    repetitions: f64,
) -> ExerciseMetrics {
    let d = DeviceDescription::for_model(model);
    let center = if model == DeviceModel::AssistOnArm {
        1.3
    } else {
        1.9
    };
    let params = [
        ("center_rad", N(center)),
        ("amplitude_rad", N(0.4)),
        ("frequency_hz", N(frequency_hz)),
        ("repetitions", N(repetitions)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        mode,
        &ParamList(&params),
    )
    .unwrap();
    let patient = PatientParams::preset(preset).unwrap();
    run_to_completion(&d, plan, patient, 7, preset, &mut |_| {}).metrics
}

#[test]
fn passive_elbow_resistance_orders_the_presets_and_spasticity_grows_with_speed() {
    let rms = |preset: &str, f: f64| {
        let m = elbow(DeviceModel::AssistOnArm, Mode::Passive, preset, f, 3.0);
        let v = m.rms_interaction["elbow_rad"];
        println!(
            "{f} Hz {preset}: elbow interaction rms {v:.2} N·m, peak {:.2} N·m",
            m.peak_interaction["elbow_rad"]
        );
        v
    };
    let slow: Vec<f64> = PRESETS.iter().map(|p| rms(p, 0.25)).collect();
    let fast: Vec<f64> = PRESETS.iter().map(|p| rms(p, 0.5)).collect();
    // The interaction is read net of the modelled loads (the device's own, the arm model's
    // weight, the nominal tissue the passive mode carries): what is left is the limb's
    // resistance beyond a healthy relaxed arm's. It grows with speed where the resistance is
    // velocity-dependent — spasticity (measured 0.25 → 0.5 Hz: spastic 1.75 → 2.55 N·m RMS,
    // healthy 0.69 → 0.54).
    assert!(
        fast[3] > 1.2 * slow[3],
        "spastic: {} vs {}",
        fast[3],
        slow[3]
    );
    // Stiffer arms resist more: healthy < mild < severe < spastic at either speed, the
    // spastic elbow at least 1.3× the healthy one at therapy speed.
    for r in [&slow, &fast] {
        assert!(r[0] < r[1] && r[1] < r[2] && r[2] < r[3], "{r:?}");
        assert!(r[3] > 1.3 * r[0], "{r:?}");
    }
    // Spasticity is velocity-dependent: its excess over a healthy arm grows with speed, and at
    // the faster speed it resists most of all.
    assert!(fast[3] / fast[0] > slow[3] / slow[0], "{slow:?} {fast:?}");
    assert!(
        fast[3] > fast[0] && fast[3] > fast[1] && fast[3] > fast[2],
        "{fast:?}"
    );
}

#[test]
fn a_healthy_arm_moves_its_elbow_most_smoothly_in_active_mode() {
    // SPARC per single movement (issue 16): the healthy arm's flexions and extensions are
    // smoother than any impaired arm's (measured −1.69 healthy; −1.76 … −1.90 the others).
    let sparc = |preset: &str| {
        let m = elbow(DeviceModel::AssistOnArm, Mode::Active, preset, 0.25, 4.0);
        let s = m.smoothness_sparc["elbow_rad"];
        println!("active elbow {preset}: SPARC {s:.3}");
        s
    };
    let healthy = sparc(PRESETS[0]);
    for preset in &PRESETS[1..] {
        let impaired = sparc(preset);
        assert!(
            healthy > impaired + 0.05,
            "{preset}: {impaired} vs healthy {healthy}"
        );
    }
    // Every score is one of single smooth-ish movements (a whole cycle read −2.6 … −3.5).
    assert!(healthy > -2.0 && healthy < -1.3, "{healthy}");
}
