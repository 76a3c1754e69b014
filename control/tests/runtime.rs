//! DeviceRuntime on the simulated AssistOn-Arm, driven by a SimClock (faster than real time).

#![allow(clippy::needless_range_loop)] // axis index i runs over x and z of several samples

use approx::assert_abs_diff_eq;
use exoarm_control::clock::{Clock, SimClock};
use exoarm_control::device::{DeviceDescription, DeviceModel, assiston};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{
    ExercisePlan, ExerciseType, Mode, ParamList, ParamValue, plan_exercise,
};
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::kinematics::rrp3::TaskPose;
use exoarm_control::metrics::MetricsAccumulator;
use exoarm_control::runtime::{ExerciseOutcome, STOP_MAX_S};
use exoarm_control::sim::{AssistOnArmSim, Oc5Sim};
use exoarm_control::{
    Command, CommandError, DeviceRuntime, DeviceState, Event, Phase, SafetyKind, Sample,
};
use nalgebra::Vector3;

const DT_S: f64 = 1e-3;

/// Records every write and can corrupt reads.
struct Recording<H> {
    inner: H,
    writes: Vec<(f64, ActuatorCommand)>,
    corrupt_reads: bool,
}

impl<H: Hardware> Hardware for Recording<H> {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        self.inner.read(now_s, frame);
        if self.corrupt_reads {
            frame.position[assiston::Q2] = f64::NAN;
        }
    }

    fn write(&mut self, now_s: f64, command: &ActuatorCommand) {
        self.writes.push((now_s, *command));
        self.inner.write(now_s, command);
    }
}

struct Bench<H: Hardware> {
    rt: DeviceRuntime<H>,
    clock: SimClock,
    events: Vec<Event>,
}

impl<H: Hardware> Bench<H> {
    fn tick(&mut self) -> Sample {
        self.clock.advance(DT_S);
        let events = &mut self.events;
        self.rt.tick(self.clock.now_s(), &mut |e| events.push(e))
    }

    fn run_s(&mut self, seconds: f64) -> Vec<Sample> {
        let n = (seconds / DT_S).round() as usize;
        (0..n).map(|_| self.tick()).collect()
    }

    fn command(&mut self, id: u64, command: Command) -> Result<(), CommandError> {
        let events = &mut self.events;
        self.rt.command(id, command, &mut |e| events.push(e));
        match self.events.last() {
            Some(Event::CommandDone { request_id, result }) if *request_id == id => *result,
            other => panic!("expected CommandDone, got {other:?}"),
        }
    }

    fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }
}

fn arm_bench() -> Bench<Recording<AssistOnArmSim>> {
    arm_bench_with(AssistOnArmSim::new(42))
}

fn arm_bench_with(sim: AssistOnArmSim) -> Bench<Recording<AssistOnArmSim>> {
    let description = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let hw = Recording {
        inner: sim,
        writes: Vec::new(),
        corrupt_reads: false,
    };
    let mut b = Bench {
        rt: DeviceRuntime::new(description, hw),
        clock: SimClock::new(),
        events: Vec::new(),
    };
    b.run_s(0.5); // settle the idle hold
    b
}

fn gh_plan(params: &[(&str, ParamValue<'_>)], mode: Mode) -> ExercisePlan {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    plan_exercise(&d, ExerciseType::GhMobilisation, mode, &ParamList(params)).unwrap()
}

fn circle(reps: f64) -> ExercisePlan {
    gh_plan(
        &[
            ("pattern", T("circle")),
            ("amplitude_m", N(0.02)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(reps)),
        ],
        Mode::Passive,
    )
}

fn states(events: &[Event]) -> Vec<DeviceState> {
    events
        .iter()
        .filter_map(|e| {
            if let Event::StateChanged { state } = e {
                Some(*state)
            } else {
                None
            }
        })
        .collect()
}

#[test]
fn idle_holds_home_and_reports_the_pose() {
    let mut b = arm_bench();
    let s = b.run_s(1.0).pop().unwrap();
    assert_eq!(s.state, DeviceState::Idle);
    assert_eq!(s.phase, Phase::Idle);
    assert_eq!(s.exercise_token, 0);
    assert!(
        s.position[assiston::GH_X].abs() < 0.002,
        "{}",
        s.position[assiston::GH_X]
    );
    assert!(
        s.position[assiston::GH_Z].abs() < 0.002,
        "{}",
        s.position[assiston::GH_Z]
    );
    assert_abs_diff_eq!(s.reference[assiston::GH_X], 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(
        s.position[assiston::ELBOW],
        90f64.to_radians(),
        epsilon = 1e-4
    );
    assert!(s.reference[assiston::SLIDER].is_nan());
    assert!(s.position[15].is_nan());
    assert!(
        b.take_events()
            .iter()
            .all(|e| !matches!(e, Event::Safety { .. }))
    );
}

/// 10 s circle of 20 mm at 0.5 Hz, passive (20 000 N/m): RMS tracking of gh_x / gh_z.
#[test]
fn circle_tracking_rms() {
    // Passive mode carries the nominal relaxed limb (its girdle's pull): a relaxed healthy
    // patient is strapped in, with the springs set for the arm.
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let mut patient = exoarm_control::patient::PatientParams::default();
    patient.voluntary.effort = 0.0;
    let mut device = exoarm_control::sim::AssistOnArmParams::default();
    device.gravity.preload_arm_mass_kg = patient.segments.arm_mass_kg();
    let body = exoarm_control::patient::Patient::new(&d, patient, 42);
    let mut b =
        arm_bench_with(AssistOnArmSim::with_device_params(device, 42).with_body(Box::new(body)));
    let plan = circle(5.0);
    let mut metrics = MetricsAccumulator::new(&d, &plan);
    assert_eq!(b.command(1, Command::Start { token: 11, plan }), Ok(()));
    let samples = b.run_s(10.5);
    for s in &samples {
        metrics.push(s);
    }
    let m = metrics.finish();
    let (rx, rz) = (m.rms_error["gh_x_m"], m.rms_error["gh_z_m"]);
    println!(
        "circle 20 mm @ 0.5 Hz: RMS gh_x = {:.4} mm, gh_z = {:.4} mm, max {:.4} / {:.4} mm, flexion RMS {:.4} deg",
        rx * 1e3,
        rz * 1e3,
        m.max_abs_error["gh_x_m"] * 1e3,
        m.max_abs_error["gh_z_m"] * 1e3,
        m.rms_error["flexion_rad"].to_degrees()
    );
    // Measured 0.19 / 0.20 mm RMS, 0.41 / 0.45 mm max (seed 42) with the device compensation
    // (0.38 mm RMS without a patient before it: the 3RRP's Coulomb friction, ≈ 11 N, against
    // 20 N/mm); bound with ~1.5× margin.
    assert!(rx < 0.3e-3 && rz < 0.3e-3, "RMS {rx} {rz}");
    assert!(m.max_abs_error["gh_x_m"] < 0.7e-3 && m.max_abs_error["gh_z_m"] < 0.7e-3);
    assert_eq!(m.repetitions, 5);
    // The GH centre really went round: range of motion ≈ 2 A in both axes.
    assert!((m.range_of_motion["gh_x_m"] - 0.04).abs() < 0.002);
    assert!((m.range_of_motion["gh_z_m"] - 0.04).abs() < 0.002);
    assert_abs_diff_eq!(m.duration_s, 10.0, epsilon = 0.01);
    let events = b.take_events();
    assert!(events.contains(&Event::ExerciseEnded {
        token: 11,
        outcome: ExerciseOutcome::Completed
    }));
    assert!(
        !events.iter().any(|e| matches!(e, Event::Safety { .. })),
        "{events:?}"
    );
    assert_eq!(b.rt.state(), DeviceState::Idle);
}

#[test]
fn exercise_completes_with_the_right_repetitions_and_phases() {
    let mut b = arm_bench();
    let plan = gh_plan(
        &[
            ("pattern", T("elevation")),
            ("amplitude_m", N(0.015)),
            ("frequency_hz", N(1.0)),
            ("repetitions", N(3.0)),
        ],
        Mode::ActiveAssisted,
    );
    b.command(1, Command::Start { token: 5, plan }).unwrap();
    let samples = b.run_s(3.5);
    let mine: Vec<_> = samples.iter().filter(|s| s.exercise_token == 5).collect();
    assert_eq!(mine.last().unwrap().rep, 3);
    assert!(
        mine.windows(2).all(|w| w[1].rep >= w[0].rep),
        "reps never go back"
    );
    let phases: Vec<Phase> = mine.iter().map(|s| s.phase).collect();
    assert_eq!(phases[0], Phase::RampIn);
    assert!(phases.contains(&Phase::Steady));
    assert!(phases.contains(&Phase::RampOut));
    let events = b.take_events();
    assert_eq!(states(&events), [DeviceState::Running, DeviceState::Idle]);
    assert!(events.contains(&Event::ExerciseEnded {
        token: 5,
        outcome: ExerciseOutcome::Completed
    }));
    let last = samples.last().unwrap();
    assert_eq!(
        (last.state, last.exercise_token, last.rep),
        (DeviceState::Idle, 0, 0)
    );
}

#[test]
fn start_is_refused_when_busy_or_wrong() {
    let mut b = arm_bench();
    b.command(
        1,
        Command::Start {
            token: 1,
            plan: circle(3.0),
        },
    )
    .unwrap();
    assert_eq!(
        b.command(
            2,
            Command::Start {
                token: 2,
                plan: circle(3.0)
            }
        ),
        Err(CommandError::Busy)
    );
    assert_eq!(
        b.command(3, Command::Reset),
        Err(CommandError::WrongState {
            state: DeviceState::Running
        })
    );
    b.command(4, Command::Estop).unwrap();
    assert_eq!(
        b.command(
            5,
            Command::Start {
                token: 3,
                plan: circle(3.0)
            }
        ),
        Err(CommandError::WrongState {
            state: DeviceState::Estop
        })
    );
}

#[test]
fn estop_zeroes_torque_in_the_same_tick_and_latches() {
    let mut b = arm_bench();
    b.command(
        1,
        Command::Start {
            token: 9,
            plan: circle(5.0),
        },
    )
    .unwrap();
    b.run_s(2.0);
    let before = b.rt.hardware().writes.last().unwrap().1;
    assert!(
        before.enabled && before.motor_torque_nm.iter().any(|t| t.abs() > 0.1),
        "drives were working"
    );
    b.take_events();
    let writes_before = b.rt.hardware().writes.len();
    assert_eq!(b.command(2, Command::Estop), Ok(()));
    assert_eq!(b.rt.state(), DeviceState::Estop);
    // The command itself already wrote the drives off ...
    let w = &b.rt.hardware().writes[writes_before..];
    assert_eq!(w.len(), 1);
    assert!(!w[0].1.enabled && w[0].1.motor_torque_nm.iter().all(|t| *t == 0.0));
    // ... and the very next tick writes zero torque too.
    let s = b.tick();
    let (_, last) = *b.rt.hardware().writes.last().unwrap();
    assert!(!last.enabled && last.motor_torque_nm.iter().all(|t| *t == 0.0));
    assert_eq!(s.state, DeviceState::Estop);
    assert!(s.reference.iter().all(|r| r.is_nan()));
    // The plant really receives no torque.
    assert_eq!(b.rt.hardware().inner.applied_torque_nm(), [0.0; 3]);
    let events = b.take_events();
    assert_eq!(states(&events), [DeviceState::Estop]);
    assert!(events.contains(&Event::Safety {
        kind: SafetyKind::Estop,
        detail: "emergency stop: drives disabled",
        measured: None,
    }));
    assert!(events.contains(&Event::ExerciseEnded {
        token: 9,
        outcome: ExerciseOutcome::Aborted
    }));
    // Latched.
    b.run_s(0.5);
    assert_eq!(b.rt.state(), DeviceState::Estop);
    assert!(
        b.rt.hardware()
            .writes
            .iter()
            .rev()
            .take(500)
            .all(|(_, c)| !c.enabled)
    );
}

#[test]
fn reset_only_at_rest_then_homes_back() {
    // The bare prototype (no brakes, windings open): with them a shove stops within
    // milliseconds (tests/safe_stops.rs).
    let mut b = arm_bench_with(AssistOnArmSim::with_device_params(
        exoarm_control::sim::AssistOnArmParams::default().without_power_off_braking(),
        42,
    ));
    b.command(1, Command::Estop).unwrap();
    b.tick();
    // Limp, and shoved downwards: the friction (≈ 11 N vertically, 000 Table 4.8) brakes it
    // against its 0.7 kg weight, so it is still moving 0.1 s later. (Unshoved, the calibrated
    // friction holds the limp end effector where it is.)
    let sim = &mut b.rt.hardware_mut().inner;
    let pose = sim.pose();
    sim.set_state(pose, Vector3::new(0.0, -0.6, 0.0)).unwrap();
    b.run_s(0.1);
    assert!(!b.rt.at_rest());
    assert_eq!(
        b.command(2, Command::Reset),
        Err(CommandError::NotSafe {
            reason: "the device is still moving; wait until it is at rest"
        })
    );
    // Wait until it rests.
    let mut waited = 0.0;
    while !b.rt.at_rest() {
        b.tick();
        waited += DT_S;
        assert!(waited < 5.0, "never came to rest");
    }
    b.run_s(0.05);
    b.take_events();
    assert_eq!(b.command(3, Command::Reset), Ok(()));
    assert_eq!(b.rt.state(), DeviceState::Idle);
    assert_eq!(states(&b.take_events()), [DeviceState::Idle]);
    let low = b.tick();
    assert!(
        low.position[assiston::GH_Z] < -0.03,
        "pushed down: {}",
        low.position[assiston::GH_Z]
    );
    // Homing: at most 10 s, then the device is back home and accepts an exercise. The idle
    // hold (2000 N/m) approaching from below stops where it no longer beats the 3RRP's
    // friction (≈ 11 N, 000 Table 4.8): up to 5.7 mm short.
    b.run_s(10.5);
    let s = b.tick();
    assert_eq!(s.state, DeviceState::Idle);
    assert!(
        s.position[assiston::GH_Z].abs() < 0.008,
        "{}",
        s.position[assiston::GH_Z]
    );
    assert!(
        !b.take_events()
            .iter()
            .any(|e| matches!(e, Event::Safety { .. }))
    );
    assert_eq!(
        b.command(
            4,
            Command::Start {
                token: 4,
                plan: circle(1.0)
            }
        ),
        Ok(())
    );
}

#[test]
fn stop_reaches_idle_within_the_stated_time() {
    let mut b = arm_bench();
    b.command(
        1,
        Command::Start {
            token: 3,
            plan: circle(10.0),
        },
    )
    .unwrap();
    let before = b.run_s(3.3);
    let t_stop = b.clock.now_s();
    b.take_events();
    assert_eq!(b.command(2, Command::Stop), Ok(()));
    assert_eq!(b.rt.state(), DeviceState::Stopping);
    let gh = |s: &Sample| [s.reference[assiston::GH_X], s.reference[assiston::GH_Z]];
    let mut refs: Vec<[f64; 2]> = before[before.len() - 2..].iter().map(gh).collect();
    let mut last = None;
    while b.rt.state() != DeviceState::Idle {
        let s = b.tick();
        assert!(
            b.clock.now_s() - t_stop <= STOP_MAX_S + 2.0 * DT_S,
            "not idle after {} s",
            b.clock.now_s() - t_stop
        );
        refs.push(gh(&s));
        last = Some(s);
    }
    // Reference velocity has no step across the stop and the return (|Δv| per tick below
    // 2 m/s² · dt), starting from the running circle's velocity.
    for w in refs.windows(3) {
        for i in 0..2 {
            let v0 = (w[1][i] - w[0][i]) / DT_S;
            let v1 = (w[2][i] - w[1][i]) / DT_S;
            assert!((v1 - v0).abs() < 2.0 * DT_S, "velocity step {v0} -> {v1}");
        }
    }
    let v_at_stop = ((refs[1][0] - refs[0][0]) / DT_S).hypot((refs[1][1] - refs[0][1]) / DT_S);
    assert!(
        v_at_stop > 0.05,
        "the circle was moving at {v_at_stop} m/s when stopped"
    );
    let s = last.unwrap();
    println!(
        "stop took {:.3} s (bound {STOP_MAX_S} s)",
        b.clock.now_s() - t_stop
    );
    assert_abs_diff_eq!(s.reference[assiston::GH_X], 0.0, epsilon = 1e-12);
    assert_abs_diff_eq!(s.reference[assiston::GH_Z], 0.0, epsilon = 1e-12);
    let events = b.take_events();
    assert_eq!(states(&events), [DeviceState::Stopping, DeviceState::Idle]);
    assert!(events.contains(&Event::ExerciseEnded {
        token: 3,
        outcome: ExerciseOutcome::Stopped
    }));
}

#[test]
fn pause_holds_smoothly_and_resume_continues() {
    let mut b = arm_bench();
    b.command(
        1,
        Command::Start {
            token: 2,
            plan: circle(4.0),
        },
    )
    .unwrap();
    b.run_s(3.0);
    b.command(2, Command::Pause).unwrap();
    let during = b.run_s(1.5);
    let a = during[during.len() - 2];
    let z = during[during.len() - 1];
    assert_eq!(z.state, DeviceState::Paused);
    assert_eq!(z.phase, Phase::Paused);
    // Held still after the 0.5 s ramp.
    assert_abs_diff_eq!(
        a.reference[assiston::GH_X],
        z.reference[assiston::GH_X],
        epsilon = 1e-12
    );
    assert!((z.position[assiston::GH_X] - z.reference[assiston::GH_X]).abs() < 1e-3);
    // The reference kept moving for a while after the pause (no step to a halt).
    assert!(
        (during[0].reference[assiston::GH_X] - during[100].reference[assiston::GH_X]).abs() > 1e-4
    );
    b.command(3, Command::Resume).unwrap();
    let after = b.run_s(6.0);
    assert!(after.iter().any(|s| s.exercise_token == 2 && s.rep == 4));
    assert!(b.take_events().contains(&Event::ExerciseEnded {
        token: 2,
        outcome: ExerciseOutcome::Completed
    }));
}

#[test]
fn non_finite_sensor_faults_and_goes_limp() {
    let mut b = arm_bench();
    b.command(
        1,
        Command::Start {
            token: 8,
            plan: circle(3.0),
        },
    )
    .unwrap();
    b.run_s(1.0);
    b.take_events();
    b.rt.hardware_mut().corrupt_reads = true;
    let s = b.tick();
    assert_eq!(s.state, DeviceState::Fault);
    let (_, last) = *b.rt.hardware().writes.last().unwrap();
    assert!(!last.enabled);
    let events = b.take_events();
    assert!(events.iter().any(|e| matches!(
        e,
        Event::Safety {
            kind: SafetyKind::SensorFault,
            ..
        }
    )));
    assert!(events.contains(&Event::ExerciseEnded {
        token: 8,
        outcome: ExerciseOutcome::Aborted
    }));
    assert_eq!(
        b.command(2, Command::Reset),
        Err(CommandError::NotSafe {
            reason: "sensor data are not valid"
        })
    );
}

#[test]
fn a_shove_triggers_a_protective_stop_that_holds_until_released() {
    let mut b = arm_bench();
    // Something throws the end effector sideways at 0.5 m/s (above the 0.3 m/s limit).
    b.rt.hardware_mut()
        .inner
        .set_state(TaskPose::HOME, Vector3::new(0.5, 0.0, 0.0))
        .unwrap();
    let mut seen_holding = false;
    for _ in 0..1500 {
        let s = b.tick();
        seen_holding |= s.phase == Phase::Holding;
    }
    assert!(seen_holding);
    // Category 2: held with power on, the drives enabled, until the therapist decides.
    assert_eq!(b.rt.state(), DeviceState::Stopping);
    assert!(b.rt.hardware().writes.last().unwrap().1.enabled);
    assert!(
        b.rt.protective_stop()
            .is_some_and(|p| p.held && !p.resumable)
    );
    assert_eq!(
        b.command(2, Command::Resume),
        Err(CommandError::WrongState {
            state: DeviceState::Stopping
        }),
        "only a deadman stop resumes"
    );
    b.command(3, Command::Release).unwrap();
    assert_eq!(b.rt.state(), DeviceState::Fault);
    assert!(!b.rt.hardware().writes.last().unwrap().1.enabled);
    let events = b.take_events();
    assert_eq!(states(&events), [DeviceState::Stopping, DeviceState::Fault]);
    assert!(events.iter().any(|e| matches!(
        e,
        Event::Safety {
            kind: SafetyKind::VelocityLimit,
            ..
        }
    )));
    assert!(events.iter().any(|e| matches!(
        e,
        Event::Safety {
            kind: SafetyKind::ProtectiveStop,
            ..
        }
    )));
}

/// Unpowered plant started with a velocity: kinetic + potential energy never grows.
#[test]
fn unpowered_plant_energy_does_not_grow() {
    let mut sim = AssistOnArmSim::new(5);
    sim.set_state(
        TaskPose {
            x_m: 0.01,
            z_m: 0.02,
            theta_rad: 0.2,
        },
        Vector3::new(0.15, 0.1, 1.0),
    )
    .unwrap();
    let mut frame = SensorFrame::default();
    sim.write(0.0, &ActuatorCommand::DISABLED);
    sim.read(0.0, &mut frame);
    let e0 = sim.energy_j();
    let mut prev = e0;
    let mut t = 0.0;
    for _ in 0..3000 {
        t += DT_S;
        sim.read(t, &mut frame);
        let e = sim.energy_j();
        // Tolerance: 1 mJ for the explicit treatment of the stiff end stop.
        assert!(
            e <= prev + 1e-3,
            "energy grew from {prev} to {e} at t = {t}"
        );
        prev = e;
    }
    assert!(prev < e0, "friction dissipates: {e0} -> {prev}");
    // The 3RRP's Coulomb friction (≈ 11 N vertically, 000 Table 4.8) exceeds the 0.7 kg end
    // effector's weight: the limp device comes to rest where friction stops it instead of
    // falling onto its end stop (passively safe under power loss, 000 §1).
    assert!(
        sim.velocity().norm() < 1e-6,
        "it came to rest: {:?}",
        sim.velocity()
    );
    assert!(sim.pose().z_m > -0.1, "held up: {:?}", sim.pose());
}

#[test]
fn oc5_idle_holds_home() {
    let description = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
    let home: Vec<f64> = description.home.to_vec();
    let mut b = Bench {
        rt: DeviceRuntime::new(description, Oc5Sim::new(1)),
        clock: SimClock::new(),
        events: Vec::new(),
    };
    b.rt.hardware_mut().set_joint(3, home[3] + 0.05, 0.0);
    let s = b.run_s(3.0).pop().unwrap();
    assert_eq!(s.state, DeviceState::Idle);
    for (i, h) in home.iter().enumerate() {
        assert!(
            (s.position[i] - h).abs() < 0.02,
            "joint {i}: {} vs {h}",
            s.position[i]
        );
    }
    assert!(s.force[..5].iter().all(|f| f.is_finite()));
    assert!(
        !b.take_events()
            .iter()
            .any(|e| matches!(e, Event::Safety { .. }))
    );
    // No exercise is available on this device yet.
    let err = plan_exercise(
        b.rt.description(),
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(&[]),
    )
    .unwrap_err();
    assert_eq!(err[0].field, "type");
}

#[test]
fn same_seed_same_samples() {
    let run = || {
        let mut b = arm_bench();
        b.command(
            1,
            Command::Start {
                token: 1,
                plan: circle(1.0),
            },
        )
        .unwrap();
        b.run_s(1.0)
            .iter()
            .map(|s| (s.position[assiston::GH_X].to_bits(), s.force[0].to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}
