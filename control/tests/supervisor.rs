//! Safety supervisor checks added on top of the runtime's limits: encoder jumps and
//! control-loop overrun streaks. Each test drives the abnormal condition and asserts the
//! device ends safe (limp or protective stop) with the right event.

use exoarm_control::device::{DeviceDescription, DeviceModel, assiston};
use exoarm_control::exercise::ParamValue::{Number as N, Text as T};
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::{ActuatorCommand, Hardware, SensorFrame};
use exoarm_control::runtime::{LATE_TICK_PERIODS, OVERRUN_STREAK_TICKS, Quantity};
use exoarm_control::sim::AssistOnArmSim;
use exoarm_control::{Command, DeviceRuntime, DeviceState, Event, SafetyKind};

/// The simulated arm with an injectable encoder offset and a record of the last write.
struct Faulty {
    inner: AssistOnArmSim,
    q1_offset_rad: f64,
    /// Added to the 3RRP F/T sensor's x force, N (a push on the cuff).
    push_n: f64,
    last: ActuatorCommand,
}

impl Hardware for Faulty {
    fn read(&mut self, now_s: f64, frame: &mut SensorFrame) {
        self.inner.read(now_s, frame);
        frame.position[assiston::Q1] += self.q1_offset_rad;
        frame.force[0] += self.push_n;
    }

    fn write(&mut self, now_s: f64, command: &ActuatorCommand) {
        self.last = *command;
        self.inner.write(now_s, command);
    }
}

fn runtime() -> DeviceRuntime<Faulty> {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let hw = Faulty {
        inner: AssistOnArmSim::new(5),
        q1_offset_rad: 0.0,
        push_n: 0.0,
        last: ActuatorCommand::DISABLED,
    };
    DeviceRuntime::new(d, hw)
}

fn start_circle(rt: &mut DeviceRuntime<Faulty>, t_s: f64) {
    start_circle_limited(rt, t_s, None);
}

fn start_circle_limited(rt: &mut DeviceRuntime<Faulty>, t_s: f64, max_force_n: Option<f64>) {
    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    let mut params = vec![
        ("pattern", T("circle")),
        ("amplitude_m", N(0.02)),
        ("frequency_hz", N(0.5)),
        ("repetitions", N(5.0)),
    ];
    if let Some(f) = max_force_n {
        params.push(("max_interaction_force_n", N(f)));
    }
    let plan = plan_exercise(
        &d,
        ExerciseType::GhMobilisation,
        Mode::Passive,
        &ParamList(&params),
    )
    .unwrap();
    let mut ok = false;
    rt.command(1, Command::Start { token: 9, plan }, &mut |e| {
        if let Event::CommandDone { result, .. } = e {
            ok = result.is_ok();
        }
    });
    assert!(ok, "start accepted at t = {t_s}");
}

fn run(
    rt: &mut DeviceRuntime<Faulty>,
    t_s: &mut f64,
    ticks: usize,
    dt_s: f64,
    events: &mut Vec<Event>,
) {
    for _ in 0..ticks {
        *t_s += dt_s;
        rt.tick(*t_s, &mut |e| events.push(e));
    }
}

fn safety(events: &[Event]) -> Vec<SafetyKind> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Safety { kind, .. } => Some(*kind),
            _ => None,
        })
        .collect()
}

#[test]
fn an_encoder_jump_makes_the_device_limp_in_the_same_tick() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    run(&mut rt, &mut t, 500, 1e-3, &mut events);
    assert_eq!(rt.state(), DeviceState::Running);
    assert!(safety(&events).is_empty(), "{events:?}");

    // 0.2 rad in 1 ms on an arm limited to a few rad/s: a glitch, not motion.
    rt.hardware_mut().q1_offset_rad = 0.2;
    run(&mut rt, &mut t, 1, 1e-3, &mut events);

    assert_eq!(rt.state(), DeviceState::Fault);
    assert!(
        !rt.hardware().last.enabled,
        "limp in the tick that saw the jump"
    );
    assert!(rt.hardware().last.motor_torque_nm.iter().all(|t| *t == 0.0));
    let measured = events.iter().find_map(|e| match e {
        Event::Safety {
            kind: SafetyKind::SensorFault,
            measured,
            ..
        } => *measured,
        _ => None,
    });
    // The event names the arm by its index (the host words it), with the jump and the limit.
    let m = measured.expect("the jump is measured");
    assert_eq!(m.quantity, Quantity::EncoderStep(assiston::Q1 as u8));
    assert!(m.value > m.limit, "{m:?}");
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::ExerciseEnded { token: 9, .. }))
    );
}

#[test]
fn a_slow_drift_within_the_speed_limit_is_not_a_jump() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    // 1 mrad per tick is 1 rad/s of apparent motion: within the limits of a jump check
    // (the velocity and position checks own real motion).
    for _ in 0..5 {
        rt.hardware_mut().q1_offset_rad += 0.001;
        run(&mut rt, &mut t, 1, 1e-3, &mut events);
    }
    assert!(
        !safety(&events).contains(&SafetyKind::SensorFault),
        "{events:?}"
    );
}

#[test]
fn a_streak_of_late_ticks_stops_a_running_exercise() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    let late_s = (LATE_TICK_PERIODS + 1.0) * 1e-3;

    // One tick short of the streak: nothing happens, and an on-time tick resets it.
    run(
        &mut rt,
        &mut t,
        OVERRUN_STREAK_TICKS as usize - 1,
        late_s,
        &mut events,
    );
    run(&mut rt, &mut t, 1, 1e-3, &mut events);
    assert_eq!(rt.state(), DeviceState::Running);
    assert!(!safety(&events).contains(&SafetyKind::LoopOverrun));

    run(
        &mut rt,
        &mut t,
        OVERRUN_STREAK_TICKS as usize,
        late_s,
        &mut events,
    );
    assert_eq!(
        rt.state(),
        DeviceState::Stopping,
        "protective stop: controlled ramp to rest"
    );
    assert!(
        safety(&events).contains(&SafetyKind::LoopOverrun),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::ExerciseEnded { token: 9, .. }))
    );
}

#[test]
fn late_ticks_while_idle_do_not_stop_the_device() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    run(
        &mut rt,
        &mut t,
        3 * OVERRUN_STREAK_TICKS as usize,
        0.008,
        &mut events,
    );
    assert_eq!(rt.state(), DeviceState::Idle);
    assert!(safety(&events).is_empty(), "{events:?}");
}

#[test]
fn a_therapist_can_lower_the_interaction_force_limit_but_not_raise_it() {
    // 25 N on the cuff: under the device's 60 N, over a prescribed 20 N.
    for (prescribed, stops) in [(None, false), (Some(20.0), true)] {
        let mut rt = runtime();
        let (mut t, mut events) = (0.0, Vec::new());
        run(&mut rt, &mut t, 300, 1e-3, &mut events);
        start_circle_limited(&mut rt, t, prescribed);
        run(&mut rt, &mut t, 200, 1e-3, &mut events);
        rt.hardware_mut().push_n = 25.0;
        run(&mut rt, &mut t, 2, 1e-3, &mut events);
        assert_eq!(
            safety(&events).contains(&SafetyKind::ForceLimit),
            stops,
            "{prescribed:?}: {events:?}"
        );
        assert_eq!(rt.state() == DeviceState::Stopping, stops, "{prescribed:?}");
    }

    let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
    for bad in [80.0, 5.0] {
        let params = [
            ("pattern", T("circle")),
            ("amplitude_m", N(0.02)),
            ("frequency_hz", N(0.5)),
            ("repetitions", N(2.0)),
            ("max_interaction_force_n", N(bad)),
        ];
        let errors = plan_exercise(
            &d,
            ExerciseType::GhMobilisation,
            Mode::Passive,
            &ParamList(&params),
        )
        .unwrap_err();
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert_eq!(errors[0].field, "params.max_interaction_force_n");
    }
}

/// Ticks until the state leaves `Running`; the number of ticks taken.
fn ticks_until_stopped(
    rt: &mut DeviceRuntime<Faulty>,
    t: &mut f64,
    events: &mut Vec<Event>,
    max: usize,
) -> usize {
    for n in 1..=max {
        run(rt, t, 1, 1e-3, events);
        if rt.state() != DeviceState::Running {
            return n;
        }
    }
    panic!("still running after {max} ticks");
}

#[test]
fn heartbeats_every_200_ms_keep_an_exercise_running() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    for _ in 0..15 {
        rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
        run(&mut rt, &mut t, 200, 1e-3, &mut events);
    }
    assert_eq!(rt.state(), DeviceState::Running, "3 s of beats: {events:?}");
    assert!(!safety(&events).contains(&SafetyKind::Deadman));
}

#[test]
fn a_lapsed_heartbeat_holds_the_exercise_in_a_protective_stop_within_two_ticks_of_the_deadline() {
    use exoarm_control::runtime::DEADMAN_TIMEOUT_S;
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    run(&mut rt, &mut t, 100, 1e-3, &mut events);
    rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
    // The beat counts from the last tick's time; the deadline is 500 ms after it.
    let ticks = ticks_until_stopped(&mut rt, &mut t, &mut events, 1000);
    let deadline_ticks = (DEADMAN_TIMEOUT_S / 1e-3).round() as usize;
    assert!(
        (deadline_ticks..=deadline_ticks + 2).contains(&ticks),
        "stopped after {ticks} ticks, deadline {deadline_ticks}"
    );
    assert_eq!(
        rt.state(),
        DeviceState::Stopping,
        "a controlled protective stop"
    );
    assert!(safety(&events).contains(&SafetyKind::Deadman), "{events:?}");
    // Nothing was wrong with the limb: the exercise is kept, held, for the therapist.
    assert!(
        !events
            .iter()
            .any(|e| matches!(e, Event::ExerciseEnded { token: 9, .. }))
    );
    // It never resumes by itself: beats change nothing, the limb stays held with power on.
    for _ in 0..10 {
        rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
        run(&mut rt, &mut t, 200, 1e-3, &mut events);
    }
    assert_eq!(rt.state(), DeviceState::Stopping);
    let stop = rt.protective_stop().expect("held");
    assert!(stop.held && stop.resumable, "{stop:?}");
    // The therapist resumes: back onto the path, then the exercise runs on (deadman armed
    // again from the resume).
    rt.command(1, Command::Resume, &mut |e| events.push(e));
    assert_eq!(rt.state(), DeviceState::Running);
    for _ in 0..15 {
        rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
        run(&mut rt, &mut t, 200, 1e-3, &mut events);
    }
    assert_eq!(rt.state(), DeviceState::Running, "{events:?}");
    assert!(rt.protective_stop().is_none());
}

#[test]
fn without_any_heartbeat_the_deadman_is_not_armed() {
    // Clients that never send heartbeats (REST-only automation) are not stopped by it.
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    run(&mut rt, &mut t, 2000, 1e-3, &mut events);
    assert_eq!(rt.state(), DeviceState::Running);
    assert!(!safety(&events).contains(&SafetyKind::Deadman));
}

#[test]
fn a_new_exercise_starts_with_the_deadman_disarmed() {
    let mut rt = runtime();
    let (mut t, mut events) = (0.0, Vec::new());
    run(&mut rt, &mut t, 300, 1e-3, &mut events);
    start_circle(&mut rt, t);
    rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
    run(&mut rt, &mut t, 100, 1e-3, &mut events);
    rt.command(0, Command::Stop, &mut |e| events.push(e));
    // The return home is watched by the deadman too: the client keeps beating.
    for _ in 0..20 {
        rt.command(0, Command::Heartbeat, &mut |e| events.push(e));
        run(&mut rt, &mut t, 200, 1e-3, &mut events);
    }
    assert_eq!(rt.state(), DeviceState::Idle, "{events:?}");
    start_circle(&mut rt, t);
    run(&mut rt, &mut t, 1500, 1e-3, &mut events);
    assert_eq!(rt.state(), DeviceState::Running);
    assert!(
        !safety(&events).contains(&SafetyKind::Deadman),
        "{events:?}"
    );
}
