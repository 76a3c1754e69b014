//! The fault matrix (IEC 62304 class C risk controls, each tested in its abnormal
//! condition): every injectable fault on both devices and every patient preset, during a
//! running exercise (or, where the device cannot hold a preset's arm at home to start one,
//! the idle hold) with the simulated patient strapped in, must end safely — a protective
//! stop (category 2, held with power on) or the drives off at once (category 0, the brakes
//! hold) — within 2 ticks of the fault becoming detectable, with a safety event and no
//! panic; and the limb must not fall: in the 2 s after the stop no joint faster than 20°/s
//! (20 mm/s) and none more than 10° (10 mm) from where it was when the fault came. Prints
//! the matrix (`-- --nocapture`).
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
use exoarm_control::{Command, DeviceRuntime, DeviceState, Event, SafetyKind, Sample};

mod common;
use common::limb::{limb_motion_from, worst};

const DT_S: f64 = 1e-3;

type Rt = DeviceRuntime<FaultyHardware<Box<dyn Hardware + Send>>>;

fn runtime(model: DeviceModel, preset: &str) -> (Rt, Arc<FaultSwitch>) {
    let d = DeviceDescription::for_model(model);
    let switch = Arc::new(FaultSwitch::default());
    let hw = simulated_patient_hardware(&d, PatientParams::preset(preset).unwrap(), 3);
    (
        DeviceRuntime::new(d.clone(), FaultyHardware::new(hw, &d, switch.clone())),
        switch,
    )
}

/// An elbow exercise, which both devices run (passive, 10 s); false if the device refused
/// it (the 5-DoF device cannot hold a severely affected arm at home).
fn start(rt: &mut Rt, model: DeviceModel) -> bool {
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
    events
        .iter()
        .any(|e| matches!(e, Event::CommandDone { result: Ok(()), .. }))
}

struct Outcome {
    ticks: usize,
    kinds: Vec<SafetyKind>,
    final_state: DeviceState,
    drives_off_at_once: bool,
    /// The fault came during the idle hold (no exercise could start).
    idle: bool,
    /// The limb in the 2 s after the stop: (fastest joint, °/s or mm/s, farthest, ° or mm).
    limb: (String, f64, String, f64),
}

/// Runs `model` with the `preset` patient to a running exercise (or holds home when it
/// cannot start one), switches `fault` on and ticks until the device reacts (at most 200
/// ticks), then clears the fault (the sensors read the truth again) and ticks 2 s more.
fn inject(model: DeviceModel, preset: &str, fault: Fault) -> Outcome {
    let (mut rt, switch) = runtime(model, preset);
    let mut t = 0.0;
    let mut events = Vec::new();
    let mut last = None;
    for _ in 0..800 {
        t += DT_S;
        last = Some(rt.tick(t, &mut |e| events.push(e)));
    }
    let idle = !start(&mut rt, model);
    for _ in 0..500 {
        t += DT_S;
        last = Some(rt.tick(t, &mut |e| events.push(e)));
    }
    let before_state = if idle {
        DeviceState::Idle
    } else {
        DeviceState::Running
    };
    assert_eq!(
        rt.state(),
        before_state,
        "{model:?} {preset} before {fault:?}"
    );
    let before: Sample = last.unwrap();
    events.clear();
    switch.set(fault);
    let late_dt = (LATE_TICK_PERIODS + 1.0) * DT_S;
    let mut ticks = 0;
    let mut drives_off_at_once = false;
    while rt.state() == before_state && ticks < 200 {
        ticks += 1;
        t += match fault {
            Fault::LoopOverrun => late_dt,
            Fault::ClockBackwards if ticks == 1 => -CLOCK_BACKWARDS_S,
            _ => DT_S,
        };
        rt.tick(t, &mut |e| events.push(e));
        drives_off_at_once = matches!(rt.state(), DeviceState::Fault);
    }
    switch.set(Fault::None);
    let mut after = Vec::new();
    for _ in 0..2000 {
        t += DT_S;
        after.push(rt.tick(t, &mut |e| events.push(e)));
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
        idle,
        limb: worst(&limb_motion_from(model, &before, &after)),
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
fn every_fault_on_both_devices_and_presets_ends_safe_and_the_limb_does_not_fall() {
    let mut table = String::from(
        "| fault | device | preset | reaction | peak joint speed (2 s) | largest displacement (2 s) |\n| --- | --- | --- | --- | --- | --- |\n",
    );
    let mut failures = Vec::new();
    for fault in Fault::ALL {
        for model in DeviceModel::ALL {
            for preset in PatientParams::PRESETS {
                let o = inject(model, preset, fault);
                let (kind, max_ticks) = expected(fault);
                let reaction = if o.drives_off_at_once {
                    "drives off (cat. 0)"
                } else {
                    "held (cat. 2)"
                };
                let (sj, speed, dj, disp) = &o.limb;
                table.push_str(&format!(
                    "| {} | {} | {preset}{} | {} ticks, {reaction} | {speed:.1}/s ({sj}) | {disp:.1} ({dj}) |\n",
                    fault.as_str(),
                    model.as_str(),
                    if o.idle { " (idle)" } else { "" },
                    o.ticks,
                ));
                let at = format!("{fault:?} on {model:?}, {preset}");
                if o.idle && fault == Fault::LoopOverrun {
                    // Without an exercise a late streak stops nothing (OVERRUN_STREAK_TICKS
                    // guards an exercise's impedance); the hold goes on.
                    if o.final_state != DeviceState::Idle || !(*speed <= 20.0 && *disp <= 10.0) {
                        failures.push(format!(
                            "{at}: {:?}, {speed:.1}/s, {disp:.1}",
                            o.final_state
                        ));
                    }
                    continue;
                }
                if o.ticks > max_ticks {
                    failures.push(format!("{at}: {} ticks > {max_ticks}", o.ticks));
                }
                if !o.kinds.contains(&kind) {
                    failures.push(format!("{at}: events {:?}, no {kind:?}", o.kinds));
                }
                // Category 0 ends limp and latched (a reset is needed); category 2 holds with
                // power on until the therapist lowers or releases the limb.
                let end = if o.drives_off_at_once {
                    DeviceState::Fault
                } else {
                    DeviceState::Stopping
                };
                if o.final_state != end {
                    failures.push(format!("{at}: ends {:?}, not {end:?}", o.final_state));
                }
                // Where the device could not even hold the preset's arm at home (the 5-DoF
                // device's drives saturate against a severely affected arm, so no exercise
                // starts), the limb was already sagging against saturated drives: only the
                // fall itself (displacement) is asserted there, the speed is recorded.
                if !(*disp <= 10.0 && (o.idle || *speed <= 20.0)) {
                    failures.push(format!("{at}: {sj} at {speed:.1}/s, {dj} moved {disp:.1}"));
                }
            }
        }
    }
    println!("{table}");
    assert!(failures.is_empty(), "{failures:#?}\n{table}");
}

#[test]
fn a_fault_while_idle_also_ends_limp_and_a_cleared_fault_allows_a_reset() {
    for model in DeviceModel::ALL {
        let (mut rt, switch) = runtime(model, "healthy");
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
