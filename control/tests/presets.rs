//! Presets × metrics (issue 16): a metric is right only when it orders the patient presets the
//! way a clinician expects. Passive elbow flexion/extension and passive shoulder flexion on
//! AssistOn-Arm, for the four presets, every clinical metric the report shows; active elbow
//! flexion/extension (the device transparent) for what the patient does.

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

/// `ty` in passive mode on `dof` about `center_rad` ± `amplitude_rad` at `frequency_hz`, five
/// repetitions, on `preset` (the preset's own effort: passive mode asks it to relax).
fn run(
    ty: ExerciseType,
    center_rad: f64,
    amplitude_rad: f64,
    frequency_hz: f64,
    preset: &str,
) -> ExerciseMetrics {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("center_rad", N(center_rad)),
        ("amplitude_rad", N(amplitude_rad)),
        ("frequency_hz", N(frequency_hz)),
        ("repetitions", N(5.0)),
    ];
    let plan = plan_exercise(&d, ty, Mode::Passive, &ParamList(&params)).unwrap();
    let patient = PatientParams::preset(preset).unwrap();
    run_to_completion(&d, plan, patient, 11, preset, &mut |_| {}).metrics
}

/// One row of the table: the metrics a clinician reads for the moved joint.
struct Row {
    rom_deg: f64,
    rms_error_deg: f64,
    peak_interaction_nm: f64,
    rms_interaction_nm: f64,
    device_work_j: f64,
    active_contribution: f64,
}

fn row(m: &ExerciseMetrics, dof: &str) -> Row {
    Row {
        rom_deg: m.range_of_motion[dof].to_degrees(),
        rms_error_deg: m.rms_error[dof].to_degrees(),
        peak_interaction_nm: m.peak_interaction[dof],
        rms_interaction_nm: m.rms_interaction[dof],
        device_work_j: m.device_work_j,
        // None: neither did measurable work beyond the model's tolerance — nothing the
        // patient did (a relaxed healthy arm moved passively).
        active_contribution: m.active_contribution.unwrap_or(0.0),
    }
}

fn table(what: &str, rows: &[Row]) -> String {
    let mut t = format!(
        "{what}\n| preset | ROM ° | RMS error ° | peak interaction N·m | RMS interaction N·m | device work J | active contribution |\n| --- | --- | --- | --- | --- | --- | --- |\n"
    );
    for (p, r) in PRESETS.iter().zip(rows) {
        t.push_str(&format!(
            "| {p} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            r.rom_deg,
            r.rms_error_deg,
            r.peak_interaction_nm,
            r.rms_interaction_nm,
            r.device_work_j,
            r.active_contribution
        ));
    }
    t
}

/// The clinician's expectations of a passive movement: the device moves every limb through the
/// same range (the prescription), a healthy relaxed limb resists least — less interaction,
/// less work, the smallest tracking error —, stiffer, spastic limbs more; nobody does active
/// work (the patient is relaxed).
fn check(what: &str, rows: &[Row]) {
    let t = table(what, rows);
    println!("{t}");
    let [healthy, mild, severe, spastic] = rows else {
        unreachable!()
    };
    let rom = healthy.rom_deg;
    for r in rows {
        assert!((r.rom_deg - rom).abs() < 0.1 * rom, "ROM\n{t}");
        assert!(r.active_contribution < 0.2, "active contribution\n{t}");
    }
    for (name, value) in [
        (
            "RMS interaction",
            rows.iter()
                .map(|r| r.rms_interaction_nm)
                .collect::<Vec<_>>(),
        ),
        (
            "peak interaction",
            rows.iter().map(|r| r.peak_interaction_nm).collect(),
        ),
        (
            "device work",
            rows.iter().map(|r| r.device_work_j).collect(),
        ),
        ("RMS error", rows.iter().map(|r| r.rms_error_deg).collect()),
    ] {
        // Healthy least; mild below severe; spastic above healthy.
        assert!(
            value[0] < value[1] && value[1] < value[2] && value[0] < value[3],
            "{name}: {value:?}\n{t}"
        );
    }
    // Spasticity reads clearly: at least 1.3× the healthy interaction.
    assert!(
        spastic.rms_interaction_nm > 1.3 * healthy.rms_interaction_nm,
        "spastic\n{t}"
    );
    let _ = (mild, severe);
}

#[test]
fn passive_elbow_metrics_order_the_presets_as_a_clinician_expects() {
    let rows: Vec<Row> = PRESETS
        .iter()
        .map(|p| {
            row(
                &run(ExerciseType::ElbowFlexionExtension, 1.3, 0.6, 0.35, p),
                "elbow_rad",
            )
        })
        .collect();
    check("passive elbow 74° ± 34°, 0.35 Hz", &rows);
}

#[test]
fn passive_shoulder_flexion_metrics_order_the_presets_as_a_clinician_expects() {
    let rows: Vec<Row> = PRESETS
        .iter()
        .map(|p| {
            row(
                &run(ExerciseType::ShoulderFlexionExtension, 0.9, 0.5, 0.15, p),
                "flexion_rad",
            )
        })
        .collect();
    check("passive shoulder flexion 52° ± 29°, 0.15 Hz", &rows);
}

/// Active elbow flexion/extension (the device transparent): the patient moves.
fn active_elbow(preset: &str) -> ExerciseMetrics {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let params = [
        ("center_rad", N(1.3)),
        ("amplitude_rad", N(0.5)),
        ("frequency_hz", N(0.25)),
        ("repetitions", N(5.0)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        Mode::Active,
        &ParamList(&params),
    )
    .unwrap();
    let patient = PatientParams::preset(preset).unwrap();
    run_to_completion(&d, plan, patient, 11, preset, &mut |_| {}).metrics
}

#[test]
fn active_elbow_metrics_order_the_presets_as_a_clinician_expects() {
    let rows: Vec<ExerciseMetrics> = PRESETS.iter().map(|p| active_elbow(p)).collect();
    let mut t = String::from(
        "active elbow 74° ± 29°, 0.25 Hz\n| preset | ROM ° | RMS error ° | SPARC | patient work J | device work J | active contribution |\n| --- | --- | --- | --- | --- | --- | --- |\n",
    );
    for (p, m) in PRESETS.iter().zip(&rows) {
        t.push_str(&format!(
            "| {p} | {:.1} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            m.range_of_motion["elbow_rad"].to_degrees(),
            m.rms_error["elbow_rad"].to_degrees(),
            m.smoothness_sparc["elbow_rad"],
            m.patient_work_j,
            m.device_work_j,
            m.active_contribution.unwrap_or(f64::NAN),
        ));
    }
    println!("{t}");
    let rom: Vec<f64> = rows
        .iter()
        .map(|m| m.range_of_motion["elbow_rad"])
        .collect();
    let error: Vec<f64> = rows.iter().map(|m| m.rms_error["elbow_rad"]).collect();
    let sparc: Vec<f64> = rows
        .iter()
        .map(|m| m.smoothness_sparc["elbow_rad"])
        .collect();
    // The weaker the arm, the less of the target range it reaches and the worse it tracks;
    // the healthy arm moves most smoothly.
    assert!(
        rom[0] > rom[1] && rom[1] > rom[2] && rom[0] > rom[3],
        "ROM\n{t}"
    );
    assert!(error[1..].iter().all(|e| *e > error[0]), "RMS error\n{t}");
    assert!(sparc[1..].iter().all(|s| *s < sparc[0]), "SPARC\n{t}");
    for m in &rows {
        // Transparent: the device does no work on the limb beyond its model's tolerance; where
        // any work is read at all, it is the patient's.
        assert!(m.device_work_j < 0.1, "device work\n{t}");
        if let Some(c) = m.active_contribution {
            assert!(c > 0.9, "active contribution\n{t}");
        }
    }
}
