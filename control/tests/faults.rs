//! The fault matrix (IEC 62304 class C risk controls, each tested in its abnormal
//! condition): every injectable fault on both devices, during a running exercise with a
//! simulated patient strapped in, must end the exercise safely — a protective stop or the
//! drives off at once — within 2 ticks of the fault becoming detectable, with a safety
//! event and no panic. Prints the matrix (`-- --nocapture`).
//!
//! Ticks are counted from the first tick that sees the fault (the fault is switched on just
//! before it). The loop-overrun risk control acts on a *streak* of late ticks by design
//! (`OVERRUN_STREAK_TICKS`: one late tick is harmless), so its count is the streak plus the
//! reaction.

use std::sync::Arc;

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::Hardware;
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::{LATE_TICK_PERIODS, OVERRUN_STREAK_TICKS};
use exoarm_control::sim::faults::{CLOCK_BACKWARDS_S, Fault, FaultSwitch, FaultyHardware};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::{Command, DeviceRuntime, DeviceState, Event, SafetyKind};

const DT_S: f64 = 1e-3;

type Rt = DeviceRuntime<FaultyHardware<Box<dyn Hardware + Send>>>;

fn runtime(model: DeviceModel) -> (Rt, Arc<FaultSwitch>) {
    let d = DeviceDescription::for_model(model);
    let switch = Arc::new(FaultSwitch::default());
    let hw = simulated_patient_hardware(&d, PatientParams::preset("healthy").unwrap(), 3);
    (
        DeviceRuntime::new(d.clone(), FaultyHardware::new(hw, &d, switch.clone())),
        switch,
    )
}

/// An elbow exercise, which both devices run (passive, 10 s).
fn start(rt: &mut Rt, model: DeviceModel) {
    let d = DeviceDescription::for_model(model);
    let center = match model {
        DeviceModel::AssistOnArm => 1.3,
        DeviceModel::Overconstrained5Dof => 1.9,
    };
    let params = [
        ("center_rad", N(center)),
        ("amplitude_rad", N(0.3)),
        ("frequency_hz", N(0.25)),
        ("duration_s", N(10.0)),
    ];
    let plan = plan_exercise(
        &d,
        ExerciseType::ElbowFlexionExtension,
        Mode::Passive,
        &ParamList(&params),
    )
    .expect("a valid plan");
    let mut events = Vec::new();
    rt.command(1, Command::Start { token: 7, plan }, &mut |e| {
        events.push(e)
    });
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::CommandDone { result: Ok(()), .. })),
        "{events:?}"
    );
}

struct Outcome {
    ticks: usize,
    kinds: Vec<SafetyKind>,
    final_state: DeviceState,
    drives_off_at_once: bool,
}

/// Runs `model` to a running exercise, switches `fault` on and ticks until the exercise is
/// no longer running (at most 200 ticks), then 1.5 s more.
fn inject(model: DeviceModel, fault: Fault) -> Outcome {
    let (mut rt, switch) = runtime(model);
    let mut t = 0.0;
    let mut events = Vec::new();
    for _ in 0..800 {
        t += DT_S;
        rt.tick(t, &mut |e| events.push(e));
    }
    start(&mut rt, model);
    for _ in 0..500 {
        t += DT_S;
        rt.tick(t, &mut |e| events.push(e));
    }
    assert_eq!(
        rt.state(),
        DeviceState::Running,
        "{model:?} before {fault:?}"
    );
    events.clear();
    switch.set(fault);
    let late_dt = (LATE_TICK_PERIODS + 1.0) * DT_S;
    let mut ticks = 0;
    let mut drives_off_at_once = false;
    while rt.state() == DeviceState::Running && ticks < 200 {
        ticks += 1;
        t += match fault {
            Fault::LoopOverrun => late_dt,
            Fault::ClockBackwards if ticks == 1 => -CLOCK_BACKWARDS_S,
            _ => DT_S,
        };
        rt.tick(t, &mut |e| events.push(e));
        drives_off_at_once = matches!(rt.state(), DeviceState::Fault);
    }
    for _ in 0..1500 {
        t += DT_S;
        rt.tick(t, &mut |e| events.push(e));
    }
    let kinds = events
        .iter()
        .filter_map(|e| match e {
            Event::Safety { kind, .. } => Some(*kind),
            _ => None,
        })
        .collect();
    Outcome {
        ticks,
        kinds,
        final_state: rt.state(),
        drives_off_at_once,
    }
}

fn expected(fault: Fault) -> (SafetyKind, usize) {
    match fault {
        Fault::SensorDropout
        | Fault::Nan
        | Fault::ClockBackwards
        | Fault::ForceSaturation
        | Fault::EncoderJump => (SafetyKind::SensorFault, 1),
        Fault::FrozenValue => (SafetyKind::SensorFault, 2),
        Fault::ActuatorNotResponding => (SafetyKind::ActuatorFault, 2),
        Fault::LoopOverrun => (SafetyKind::LoopOverrun, OVERRUN_STREAK_TICKS as usize),
        Fault::None => unreachable!(),
    }
}

#[test]
fn every_fault_on_both_devices_ends_safe_within_two_ticks() {
    let mut table = String::from("| fault | AssistOn-Arm | 5-DoF device |\n| --- | --- | --- |\n");
    let mut failures = Vec::new();
    for fault in Fault::ALL {
        let mut row = format!("| {} |", fault.as_str());
        for model in DeviceModel::ALL {
            let o = inject(model, fault);
            let (kind, max_ticks) = expected(fault);
            let reaction = if o.drives_off_at_once {
                "drives off"
            } else {
                "protective stop"
            };
            row.push_str(&format!(" {} ticks, {reaction} |", o.ticks));
            if o.ticks > max_ticks {
                failures.push(format!(
                    "{fault:?} on {model:?}: {} ticks > {max_ticks}",
                    o.ticks
                ));
            }
            if !o.kinds.contains(&kind) {
                failures.push(format!(
                    "{fault:?} on {model:?}: events {:?}, no {kind:?}",
                    o.kinds
                ));
            }
            // Either way the device ends limp and latched: a reset is needed.
            if o.final_state != DeviceState::Fault {
                failures.push(format!("{fault:?} on {model:?}: ends {:?}", o.final_state));
            }
        }
        table.push_str(&row);
        table.push('\n');
    }
    println!("{table}");
    assert!(failures.is_empty(), "{failures:#?}\n{table}");
}

#[test]
fn a_fault_while_idle_also_ends_limp_and_a_cleared_fault_allows_a_reset() {
    for model in DeviceModel::ALL {
        let (mut rt, switch) = runtime(model);
        let mut t = 0.0;
        let mut events = Vec::new();
        for _ in 0..800 {
            t += DT_S;
            rt.tick(t, &mut |e| events.push(e));
        }
        switch.set(Fault::Nan);
        t += DT_S;
        rt.tick(t, &mut |e| events.push(e));
        assert_eq!(rt.state(), DeviceState::Fault, "{model:?}");
        switch.set(Fault::None);
        // Limp, the arm swings down and settles; then a reset is accepted.
        let mut reset = false;
        for _ in 0..50 {
            for _ in 0..100 {
                t += DT_S;
                rt.tick(t, &mut |e| events.push(e));
            }
            events.clear();
            rt.command(2, Command::Reset, &mut |e| events.push(e));
            if events
                .iter()
                .any(|e| matches!(e, Event::CommandDone { result: Ok(()), .. }))
            {
                reset = true;
                break;
            }
        }
        assert!(reset, "{model:?}: no reset within 5 s: {events:?}");
    }
}
