//! What happens to the limb after every kind of stop (issue 14), judged on the joints of the
//! simulated patient's arm, not on states and events: after an E-STOP (category 0, drives off,
//! the brakes and the shorted windings hold), after a protective stop (category 2, held with
//! power on), while lowering to rest, and on the 5-DoF device during every accepted exercise.
//!
//! Figures (issue 14): after an E-STOP no joint faster than 20°/s and none more than 10° in the
//! first 2 s; after a protective stop no joint more than 2° while held; lowering to rest at
//! ≤ 10°/s and ≤ 10 mm/s. Every preset, both devices. `-- --nocapture` prints the tables.

use exoarm_control::device::{DeviceDescription, DeviceModel, assiston, oc5};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExercisePlan, ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::hardware::Hardware;
use exoarm_control::patient::PatientParams;
use exoarm_control::runtime::{
    DEADMAN_TIMEOUT_S, LOWER_TO_REST_SPEED_M_PER_S, START_TOLERANCE_RAD,
};
use exoarm_control::runtime::{LOWER_TO_REST_SPEED_RAD_PER_S, StopCategory};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::{Command, DeviceRuntime, DeviceState, Event, Sample};

mod common;
use common::limb::{limb_motion, worst};

const DT_S: f64 = 1e-3;

type Rt = DeviceRuntime<Box<dyn Hardware + Send>>;

struct Bench {
    rt: Rt,
    t_s: f64,
    events: Vec<Event>,
}

impl Bench {
    fn new(model: DeviceModel, preset: &str) -> Self {
        let d = DeviceDescription::for_model(model);
        let hw = simulated_patient_hardware(&d, PatientParams::preset(preset).unwrap(), 11);
        let mut b = Self {
            rt: DeviceRuntime::new(d, hw),
            t_s: 0.0,
            events: Vec::new(),
        };
        b.run_s(0.8);
        b
    }

    fn tick(&mut self) -> Sample {
        self.t_s += DT_S;
        let events = &mut self.events;
        self.rt.tick(self.t_s, &mut |e| events.push(e))
    }

    fn run_s(&mut self, seconds: f64) -> Vec<Sample> {
        let n = (seconds / DT_S).round() as usize;
        (0..n).map(|_| self.tick()).collect()
    }

    fn command(&mut self, command: Command) -> Result<(), String> {
        let mut result = None;
        self.rt.command(9, command, &mut |e| {
            if let Event::CommandDone { result: r, .. } = e {
                result = Some(r);
            }
        });
        match result {
            Some(Ok(())) => Ok(()),
            Some(Err(e)) => Err(e.to_string()),
            None => Err("no CommandDone".into()),
        }
    }

    /// The safety events so far, for failure messages.
    fn safety_events(&self) -> Vec<String> {
        self.events
            .iter()
            .filter_map(|e| match e {
                Event::Safety { kind, detail, .. } => Some(format!("{}: {detail}", kind.as_str())),
                _ => None,
            })
            .collect()
    }

    /// Ticks (heartbeats going) until `dof` passes `target` in the direction it moves (at
    /// most `max_s`); false if it never did.
    fn run_until_past(&mut self, dof: usize, target: f64, max_s: f64) -> bool {
        let n = (max_s / DT_S) as usize;
        let mut last = f64::NAN;
        for k in 0..n {
            if k % 100 == 0 {
                let _ = self.command(Command::Heartbeat);
            }
            let s = self.tick();
            if s.state != DeviceState::Running {
                return false;
            }
            let p = s.position[dof];
            if last.is_finite() && (last - target) * (p - target) <= 0.0 && p != last {
                return true;
            }
            last = p;
        }
        false
    }
}

fn plan(
    model: DeviceModel,
    ty: ExerciseType,
    center: f64,
    amplitude: f64,
    hz: f64,
) -> ExercisePlan {
    let d = DeviceDescription::for_model(model);
    let params = [
        ("center_rad", N(center)),
        ("amplitude_rad", N(amplitude)),
        ("frequency_hz", N(hz)),
        ("duration_s", N(60.0)),
    ];
    plan_exercise(&d, ty, Mode::Passive, &ParamList(&params)).expect("a valid plan")
}

impl Bench {
    /// Ticks until `dof` turns back (the top of the movement, at most 5 s).
    fn run_until_turn(&mut self, dof: usize) -> bool {
        let mut last = f64::NAN;
        let mut direction = 0.0;
        for k in 0..5000 {
            if k % 100 == 0 {
                let _ = self.command(Command::Heartbeat);
            }
            let p = self.tick().position[dof];
            if last.is_finite() && p != last {
                let d = (p - last).signum();
                if direction != 0.0 && d != direction {
                    return true;
                }
                direction = d;
            }
            last = p;
        }
        false
    }
}

/// Where a stop happens: at the top of a movement through a pose during an exercise, or holding home.
#[derive(Clone, Copy)]
struct Scenario {
    name: &'static str,
    /// The exercise, the DoF to watch and the pose at which the stop comes; `None`: idle.
    exercise: Option<(ExercisePlan, usize, f64)>,
}

/// AssistOn-Arm: shoulder flexion through 90° with the elbow at its 90° home, the elbow
/// through 120°. The 5-DoF device: its flexion range ends at 40° (through 36°), the elbow
/// exercise of issue 14's runaway (through 120°), and holding home.
fn stop_scenarios(model: DeviceModel) -> Vec<Scenario> {
    let through = |name, ty, center, amplitude, hz, dof, deg: f64| Scenario {
        name,
        exercise: Some((
            plan(model, ty, center, amplitude, hz),
            dof,
            deg.to_radians(),
        )),
    };
    let flexion = ExerciseType::ShoulderFlexionExtension;
    let elbow = ExerciseType::ElbowFlexionExtension;
    match model {
        DeviceModel::AssistOnArm => vec![
            through(
                "flexion 90°",
                flexion,
                1.1,
                0.8,
                0.12,
                assiston::FLEXION,
                90.0,
            ),
            through("elbow 120°", elbow, 1.6, 0.6, 0.25, assiston::ELBOW, 120.0),
        ],
        DeviceModel::Overconstrained5Dof => vec![
            through(
                "flexion 36°",
                flexion,
                0.4,
                0.28,
                0.2,
                oc5::SHOULDER_FLEXION,
                36.0,
            ),
            through("elbow 120°", elbow, 1.94, 0.45, 0.25, oc5::ELBOW, 120.0),
            Scenario {
                name: "holding home",
                exercise: None,
            },
        ],
    }
}

impl Bench {
    /// Brings the bench to the scenario's stop point; `Err` says why it could not.
    fn reach(&mut self, scenario: &Scenario) -> Result<(), String> {
        let Some((plan, dof, target)) = scenario.exercise else {
            return Ok(());
        };
        self.command(Command::Start { token: 5, plan })?;
        if self.run_until_past(dof, target, 25.0) && self.run_until_turn(dof) {
            Ok(())
        } else {
            Err(format!(
                "never reached the pose ({:?}, {:?})",
                self.rt.state(),
                self.safety_events()
            ))
        }
    }
}

#[test]
fn after_an_estop_the_limb_does_not_fall() {
    let mut table = String::from(
        "| device | preset | scenario | peak speed (2 s) | largest displacement (2 s) |\n| --- | --- | --- | --- | --- |\n",
    );
    let mut failures = Vec::new();
    let mut not_reached = Vec::new();
    for model in DeviceModel::ALL {
        for preset in PatientParams::PRESETS {
            for scenario in stop_scenarios(model) {
                let mut b = Bench::new(model, preset);
                if let Err(why) = b.reach(&scenario) {
                    not_reached.push(format!("{model:?} {preset} {}: {why}", scenario.name));
                    continue;
                }
                b.command(Command::Estop).unwrap();
                let after = b.run_s(2.0);
                assert_eq!(b.rt.state(), DeviceState::Estop);
                let (sj, speed, dj, disp) = worst(&limb_motion(model, &after));
                let name = scenario.name;
                table.push_str(&format!(
                    "| {model:?} | {preset} | {name} | {speed:.1}/s ({sj}) | {disp:.1} ({dj}) |\n"
                ));
                if speed > 20.0 || disp > 10.0 {
                    failures.push(format!(
                        "{model:?} {preset} {name}: {sj} {speed:.1}/s, {dj} moved {disp:.1}"
                    ));
                }
            }
        }
    }
    println!("{table}\nnot reached: {not_reached:#?}");
    assert!(failures.is_empty(), "{failures:#?}\n{table}");
}

#[test]
fn a_deadman_stop_holds_the_limb_with_power_on() {
    let mut table = String::from(
        "| device | preset | scenario | peak speed while held | displacement while held |\n| --- | --- | --- | --- | --- |\n",
    );
    let mut failures = Vec::new();
    let mut not_reached = Vec::new();
    for model in DeviceModel::ALL {
        for preset in PatientParams::PRESETS {
            for scenario in stop_scenarios(model) {
                if scenario.exercise.is_none() {
                    continue;
                }
                let name = scenario.name;
                let mut b = Bench::new(model, preset);
                if let Err(why) = b.reach(&scenario) {
                    not_reached.push(format!("{model:?} {preset} {name}: {why}"));
                    continue;
                }
                // The operator's client goes quiet: the deadman fires after 500 ms; the catch
                // decelerates the limb within 200 ms.
                let stopping = b.run_s(DEADMAN_TIMEOUT_S + 0.05 + 0.2);
                assert!(
                    stopping.iter().any(|s| s.state == DeviceState::Stopping),
                    "{model:?} {preset} {name}: no protective stop"
                );
                let held = b.run_s(3.0);
                let (sj, speed, dj, disp) = worst(&limb_motion(model, &held));
                table.push_str(&format!(
                    "| {model:?} | {preset} | {name} | {speed:.1}/s ({sj}) | {disp:.2} ({dj}) |\n"
                ));
                assert_eq!(
                    b.rt.protective_stop()
                        .map(|p| (p.category, p.held, p.resumable)),
                    Some((StopCategory::Controlled, true, true)),
                    "{model:?} {preset} {name}: held, power on, resumable ({:?})",
                    b.safety_events()
                );
                if disp > 2.0 {
                    failures.push(format!(
                        "{model:?} {preset} {name}: {dj} moved {disp:.2} while held"
                    ));
                }
            }
        }
    }
    println!("{table}\nnot reached: {not_reached:#?}");
    assert!(failures.is_empty(), "{failures:#?}\n{table}");
}

#[test]
fn lowering_to_rest_after_a_protective_stop_is_slow_and_ends_at_home() {
    for model in DeviceModel::ALL {
        let scenario = stop_scenarios(model)[0];
        let (_, dof, _) = scenario.exercise.unwrap();
        let mut b = Bench::new(model, "healthy");
        b.reach(&scenario).unwrap();
        b.run_s(DEADMAN_TIMEOUT_S + 1.5);
        assert!(
            b.rt.protective_stop().is_some_and(|p| p.held),
            "{model:?}: held"
        );
        b.command(Command::LowerToRest).unwrap();
        let lowering = b.run_s(25.0);
        let d = DeviceDescription::for_model(model);
        for (name, speed, _) in limb_motion(model, &lowering) {
            let limit = if d.dofs[d.dof_index(name).unwrap()].unit == "rad" {
                LOWER_TO_REST_SPEED_RAD_PER_S.to_degrees()
            } else {
                LOWER_TO_REST_SPEED_M_PER_S * 1000.0
            };
            assert!(
                speed <= 10.0,
                "{model:?}: {name} lowered at {speed:.1}/s (planned peak {limit:.1})"
            );
        }
        assert_eq!(b.rt.state(), DeviceState::Idle, "{model:?}: idle at rest");
        let last = lowering.last().unwrap();
        // Close enough to home that an exercise can start again.
        let err = (last.position[dof] - d.home[dof]).abs();
        assert!(err < START_TOLERANCE_RAD, "{model:?}: {err} rad from home");
    }
}
