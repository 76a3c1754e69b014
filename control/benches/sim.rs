//! The all-DoF AssistOn-Arm simulator alone, 1 ms of the 5-DoF Lagrange plant, and whole
//! headless runs with a patient. (The runtime + plant tick is `benches/tick.rs`.)
//!
//! `cargo bench -p exoarm-control --bench sim -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_control::device::{DeviceDescription, DeviceModel, assiston};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::{AssistOnArmSim, Oc5Sim, simulated_patient_hardware};
use exoarm_control::simulation::run_exercise;

fn bench(c: &mut Criterion) {
    let mut sim = AssistOnArmSim::new(1);
    let mut frame = SensorFrame::default();
    let mut cmd = ActuatorCommand {
        enabled: true,
        ..ActuatorCommand::DISABLED
    };
    cmd.motor_torque_nm[assiston::ELBOW] = 1.0;
    cmd.motor_torque_nm[assiston::Q1] = 0.5;
    sim.write(0.0, &cmd);
    let mut t = 0.0;
    sim.read(t, &mut frame);
    c.bench_function("assiston_sim_read_1ms (all DoF, NoBody)", |b| {
        b.iter(|| {
            t += 1e-3;
            sim.read(t, &mut frame);
            black_box(&frame);
        })
    });

    let mut oc5 = Oc5Sim::new(1);
    let mut t = 0.0;
    oc5.read(t, &mut frame);
    let mut cmd = ActuatorCommand {
        enabled: true,
        ..ActuatorCommand::DISABLED
    };
    cmd.motor_torque_nm[0] = 0.2;
    oc5.write(0.0, &cmd);
    c.bench_function("oc5_sim_read_1ms (Lagrange dynamics)", |b| {
        b.iter(|| {
            t += 1e-3;
            oc5.read(t, &mut frame);
            black_box(&frame);
        })
    });
}

/// A whole headless run (`simulation::run_exercise`): 10 s of exercise on the clock plus the
/// settle and the patient in the loop. Speed-up over real time = simulated s / wall s.
fn headless(c: &mut Criterion) {
    let mut group = c.benchmark_group("headless_10s_exercise_with_patient");
    group.sample_size(10);
    for (model, ty, params) in [
        (
            DeviceModel::AssistOnArm,
            ExerciseType::ShoulderFlexionExtension,
            [
                ("center_rad", N(0.6)),
                ("amplitude_rad", N(0.4)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(2.0)),
            ],
        ),
        (
            DeviceModel::Overconstrained5Dof,
            ExerciseType::ElbowFlexionExtension,
            [
                ("center_rad", N(1.9)),
                ("amplitude_rad", N(0.3)),
                ("frequency_hz", N(0.2)),
                ("repetitions", N(2.0)),
            ],
        ),
    ] {
        let d = DeviceDescription::for_model(model);
        let plan = plan_exercise(&d, ty, Mode::ActiveAssisted, &ParamList(&params)).unwrap();
        group.bench_function(model.as_str(), |b| {
            b.iter(|| {
                let patient = PatientParams::preset("mild_hemiparesis").unwrap();
                let hardware = simulated_patient_hardware(&d, patient, 1);
                black_box(run_exercise(d.clone(), hardware, plan, &mut |s| {
                    black_box(s);
                }))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench, headless);
criterion_main!(benches);
