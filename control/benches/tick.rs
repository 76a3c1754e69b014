//! One control tick of each device, and the 3RRP kinematics it relies on.
//!
//! `cargo bench -p exoarm-control --bench tick -- --quick`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{ExercisePlan, ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::kinematics::rrp3::{self, Rrp3Geometry, TaskPose};
use exoarm_control::metrics::MetricsAccumulator;
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::{AssistOnArmSim, Oc5Sim, simulated_patient_hardware};
use exoarm_control::{Command, DeviceRuntime, DeviceState};

/// Hardware that reports the same frame (with a force reading that changes in the last bit,
/// so the supervisor does not take it for a frozen sensor): isolates the runtime's own cost.
struct Frozen(SensorFrame, u64);

impl Hardware for Frozen {
    fn read(&mut self, _now_s: f64, frame: &mut SensorFrame) {
        self.1 += 1;
        *frame = self.0;
        frame.force[0] += (self.1 % 2) as f64 * 1e-9;
        // A fresh frame each tick as far as the bus checks go (a repeated counter is a
        // sensor fault, and the bench would measure a limp device).
        frame.sequence = Some(self.1);
        frame.actuator_writes = None;
    }

    fn write(&mut self, _now_s: f64, command: &ActuatorCommand) {
        black_box(command);
    }
}

/// Benchmarks `rt`'s tick with `plan` running, started again whenever it has ended (a plan
/// can end within one run of the benchmark), and checks that (nearly) every measured tick
/// ran an exercise — not a device at rest or limp after a fault.
fn bench_running<H: Hardware>(
    c: &mut Criterion,
    name: &str,
    mut rt: DeviceRuntime<H>,
    plan: ExercisePlan,
) {
    let mut t = 0.0;
    rt.tick(t, &mut |_| {});
    let mut token = 1;
    rt.command(token, Command::Start { token, plan }, &mut |_| {});
    let (mut ticks, mut not_running) = (0u64, 0u64);
    c.bench_function(name, |b| {
        b.iter(|| {
            t += 1e-3;
            let s = rt.tick(t, &mut |e| {
                black_box(e);
            });
            ticks += 1;
            if s.state != DeviceState::Running {
                not_running += 1;
                if s.state == DeviceState::Idle {
                    token += 1;
                    rt.command(token, Command::Start { token, plan }, &mut |_| {});
                }
            }
            black_box(s)
        })
    });
    assert!(
        not_running * 100 <= ticks,
        "{name}: {not_running} of {ticks} measured ticks were not running an exercise"
    );
}

fn gh_circle_plan() -> ExercisePlan {
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    plan_exercise(
        &description,
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(&[
            ("pattern", T("circle")),
            ("amplitude_m", N(0.02)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(200.0)),
        ]),
    )
    .unwrap()
}

fn assiston<H: Hardware>(hardware: H) -> DeviceRuntime<H> {
    DeviceRuntime::new(
        DeviceDescription::for_model(DeviceModel::AssistOnArm),
        hardware,
    )
}

/// The full tick the issue names: plant + simulated patient + controller + supervisor +
/// metrics, on the heaviest path (shoulder flexion on the 3RRP rotation, assist-as-needed
/// with arm-weight compensation and the closed force loop).
fn full_tick(c: &mut Criterion) {
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let plan = plan_exercise(
        &description,
        ExerciseType::ShoulderFlexionExtension,
        Mode::ActiveAssisted,
        &ParamList(&[
            ("center_rad", N(0.6)),
            ("amplitude_rad", N(0.4)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(200.0)),
            ("gravity_compensation", N(0.5)),
            ("force_feedback_gain", N(0.5)),
        ]),
    )
    .unwrap();
    let patient = PatientParams::preset("mild_hemiparesis").unwrap();
    let hardware = simulated_patient_hardware(&description, patient, 1);
    let mut metrics = MetricsAccumulator::for_token(&description, &plan, 1);
    let mut rt = DeviceRuntime::new(description.clone(), hardware);
    let mut t = 0.0;
    for _ in 0..600 {
        rt.tick(t, &mut |_| {});
        t += 1e-3;
    }
    let mut token = 1;
    rt.command(1, Command::Start { token, plan }, &mut |_| {});
    let (mut ticks, mut not_running) = (0u64, 0u64);
    c.bench_function(
        "assiston_full_tick (plant + patient + controller + supervisor + metrics)",
        |b| {
            b.iter(|| {
                t += 1e-3;
                let s = rt.tick(t, &mut |e| {
                    black_box(e);
                });
                metrics.push(&s);
                ticks += 1;
                if s.state != DeviceState::Running {
                    not_running += 1;
                    // The 200 repetitions (800 s of exercise) can end within one run of the
                    // benchmark at a few µs per tick: start the plan again once the device is
                    // back at rest, so that (nearly) every measured tick is a running one.
                    if s.state == DeviceState::Idle {
                        token += 1;
                        rt.command(token, Command::Start { token, plan }, &mut |_| {});
                        metrics = MetricsAccumulator::for_token(&description, &plan, token);
                    }
                }
                black_box(s)
            })
        },
    );
    assert!(
        not_running * 100 <= ticks,
        "{not_running} of {ticks} measured ticks were not running an exercise"
    );
}

fn bench(c: &mut Criterion) {
    bench_running(
        c,
        "assiston_tick_with_sim (runtime + 1 ms of 3RRP physics)",
        assiston(AssistOnArmSim::new(1)),
        gh_circle_plan(),
    );

    let mut sim = AssistOnArmSim::new(1);
    let mut frame = SensorFrame::default();
    sim.read(0.0, &mut frame);
    bench_running(
        c,
        "assiston_tick_runtime_only",
        assiston(Frozen(frame, 0)),
        gh_circle_plan(),
    );

    // The 5-DoF device's tick maps its movement-space torques to the five motors through
    // `J_a^{-T}` (issue 14: limits per motor), one actuated-rate Jacobian per tick.
    let description = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    let mut sim = Oc5Sim::new(1);
    let mut frame = SensorFrame::default();
    sim.read(0.0, &mut frame);
    let plan = plan_exercise(
        &description,
        ExerciseType::ElbowFlexionExtension,
        Mode::Passive,
        &ParamList(&[
            ("center_rad", N(1.94)),
            ("amplitude_rad", N(0.3)),
            ("frequency_hz", N(0.25)),
            ("repetitions", N(200.0)),
        ]),
    )
    .unwrap();
    bench_running(
        c,
        "oc5_tick_runtime_only",
        DeviceRuntime::new(description, Frozen(frame, 0)),
        plan,
    );

    let g = Rrp3Geometry::default();
    let pose = TaskPose {
        x_m: 0.03,
        z_m: -0.02,
        theta_rad: 0.4,
    };
    c.bench_function("rrp3_inverse_forward_jacobian", |b| {
        b.iter(|| {
            let joints = rrp3::inverse(&g, black_box(&pose)).unwrap();
            let (p, _) = rrp3::forward(&g, black_box(joints.q_rad)).unwrap();
            black_box(rrp3::jacobian(&g, &p).unwrap())
        })
    });
}

criterion_group!(benches, full_tick, bench);
criterion_main!(benches);
