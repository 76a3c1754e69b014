//! Headless simulation: one exercise run against a simulated device, faster than real time,
//! through exactly the code a live session uses ([`DeviceRuntime`] with the same plan, the
//! same controllers and the same supervisor); only the clock differs — it is advanced by one
//! control period per tick instead of read from the wall.

use crate::device::DeviceDescription;
use crate::exercise::ExercisePlan;
use crate::hardware::Hardware;
use crate::metrics::{ExerciseMetrics, MetricsAccumulator};
use crate::runtime::{
    Command, DeviceRuntime, Event, ExerciseOutcome, STOP_MAX_S, SafetyKind, Sample,
};

/// Control period of a headless run, s (the live loop's 1 kHz).
pub const PERIOD_S: f64 = 1e-3;
/// Idle time before the start, s: the runtime settles its estimators and holds home, and a
/// simulated patient has seen the on-screen target for longer than its longest reaction
/// delay (`patient::MAX_REACTION_DELAY_S`, 0.5 s) — before that it cannot hold its own arm.
pub const SETTLE_S: f64 = 0.6;
/// Slack after the plan's expected duration before the run is cut, s.
const OVERTIME_S: f64 = 5.0;
/// Token of the simulated exercise.
const TOKEN: u64 = 1;

/// A safety event during the run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimulatedEvent {
    /// Exercise time of the event, s.
    pub t_s: f64,
    /// What happened.
    pub kind: SafetyKind,
    /// Why.
    pub detail: &'static str,
}

/// What a headless run produced (the samples went to the caller's sink).
#[derive(Debug, Clone)]
pub struct SimulationResult {
    /// The same metrics a live session stores.
    pub metrics: ExerciseMetrics,
    /// How the exercise ended; `None` if it was still running when the run was cut.
    pub outcome: Option<ExerciseOutcome>,
    /// Samples of the exercise handed to the sink.
    pub samples: u64,
    /// Simulated time from start to end of the exercise, s.
    pub sim_time_s: f64,
    /// Safety events, in order.
    pub events: Vec<SimulatedEvent>,
}

/// Why a run could not start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimulationError {
    /// The runtime refused the start command (e.g. the plan is for another model).
    #[error("the simulated device refused the exercise: {0}")]
    Refused(String),
}

/// Runs `plan` on `hardware` until the exercise ends (or its expected duration plus a
/// stop ramp and 5 s have passed), handing every sample of the exercise to `sink`.
pub fn run_exercise<H: Hardware>(
    description: DeviceDescription,
    hardware: H,
    plan: ExercisePlan,
    sink: &mut dyn FnMut(&Sample),
) -> Result<SimulationResult, SimulationError> {
    let mut metrics = MetricsAccumulator::for_token(&description, &plan, TOKEN);
    let mut runtime = DeviceRuntime::new(description, hardware);
    let mut t_s = 0.0;
    let mut events = Vec::new();
    let mut outcome = None;
    let mut refused = None;
    let mut start_t_s = f64::NAN;

    let settle_ticks = (SETTLE_S / PERIOD_S).round() as u64;
    for _ in 0..settle_ticks {
        runtime.tick(t_s, &mut |_| {});
        t_s += PERIOD_S;
    }
    runtime.command(0, Command::Start { token: TOKEN, plan }, &mut |e| {
        if let Event::CommandDone { result: Err(e), .. } = e {
            refused = Some(e.to_string());
        }
    });
    if let Some(why) = refused {
        return Err(SimulationError::Refused(why));
    }

    let limit_ticks =
        ((plan.expected_duration_s() + STOP_MAX_S + OVERTIME_S) / PERIOD_S).ceil() as u64;
    let mut samples = 0u64;
    let mut last_t_s = t_s;
    for _ in 0..limit_ticks {
        let mut ended = false;
        let now_s = t_s;
        let sample = runtime.tick(t_s, &mut |e| match e {
            Event::ExerciseEnded {
                token: TOKEN,
                outcome: o,
            } => {
                outcome = Some(o);
                ended = true;
            }
            Event::Safety { kind, detail, .. } => {
                // Every safety event of the run falls between the start and the end of the
                // exercise (the run stops at its end).
                metrics.push_event(kind);
                events.push((now_s, kind, detail));
            }
            _ => {}
        });
        if sample.exercise_token == TOKEN {
            if start_t_s.is_nan() {
                start_t_s = sample.t_s;
            }
            metrics.push(&sample);
            sink(&sample);
            samples += 1;
            last_t_s = sample.t_s;
        }
        t_s += PERIOD_S;
        if ended {
            break;
        }
    }
    let origin = if start_t_s.is_nan() {
        last_t_s
    } else {
        start_t_s
    };
    Ok(SimulationResult {
        metrics: metrics.finish(),
        outcome,
        samples,
        sim_time_s: last_t_s - origin,
        events: events
            .into_iter()
            .map(|(at_s, kind, detail)| SimulatedEvent {
                t_s: at_s - origin,
                kind,
                detail,
            })
            .collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::device::DeviceModel;
    use crate::exercise::{ExerciseType, Mode, ParamList, ParamValue, plan_exercise};
    use crate::sim::simulated_hardware;
    use approx::assert_relative_eq;

    fn circle_plan(d: &DeviceDescription, repetitions: f64) -> ExercisePlan {
        let list = [
            ("pattern", ParamValue::Text("circle")),
            ("amplitude_m", ParamValue::Number(0.02)),
            ("frequency_hz", ParamValue::Number(0.5)),
            ("repetitions", ParamValue::Number(repetitions)),
        ];
        let params = ParamList(&list);
        plan_exercise(d, ExerciseType::GhMobilisation, Mode::Passive, &params).unwrap()
    }

    #[test]
    fn a_headless_circle_completes_with_live_session_metrics() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let plan = circle_plan(&d, 3.0);
        let mut n = 0u64;
        let mut max_error = 0.0f64;
        // Passive mode compensates the nominal relaxed limb (its girdle's pull): a relaxed
        // healthy patient is in the device.
        let mut patient = crate::patient::PatientParams::default();
        patient.voluntary.effort = 0.0;
        let r = run_exercise(
            d.clone(),
            crate::sim::simulated_patient_hardware(&d, patient, 7),
            plan,
            &mut |s| {
                n += 1;
                let e = (s.reference[crate::device::assiston::GH_X]
                    - s.position[crate::device::assiston::GH_X])
                    .abs();
                if e.is_finite() {
                    max_error = max_error.max(e);
                }
            },
        )
        .unwrap();

        assert_eq!(r.outcome, Some(ExerciseOutcome::Completed));
        assert_eq!(r.samples, n);
        assert_eq!(r.metrics.samples, n);
        assert_eq!(r.metrics.repetitions, 3);
        // Three cycles at 0.5 Hz: 6 s, one sample per millisecond.
        assert_relative_eq!(r.sim_time_s, 6.0, epsilon = 0.01);
        assert!((5990..=6010).contains(&n), "{n} samples");
        // 20 N/mm, the assembled 3RRP's Coulomb friction (≈ 11 N, 000 Table 4.8) and the
        // girdle compensated: measured 0.39 mm at worst, ramps included (0.55 mm before the
        // device compensation).
        assert!(max_error < 5e-4, "max |error| {max_error} m");
        assert!(r.events.is_empty(), "{:?}", r.events);
    }

    #[test]
    fn the_same_seed_gives_the_same_run() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let plan = circle_plan(&d, 1.0);
        let run = |seed| {
            let mut xs = Vec::new();
            run_exercise(
                d.clone(),
                simulated_hardware(DeviceModel::AssistOnArm, seed),
                plan,
                &mut |s| xs.push(s.position[crate::device::assiston::GH_X]),
            )
            .unwrap();
            xs
        };
        assert_eq!(run(3), run(3));
    }

    #[test]
    fn a_plan_for_another_model_is_refused() {
        let arm = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        let oc5 = DeviceDescription::for_model(DeviceModel::Overconstrained5Dof);
        let plan = circle_plan(&arm, 1.0);
        let r = run_exercise(
            oc5,
            simulated_hardware(DeviceModel::Overconstrained5Dof, 1),
            plan,
            &mut |_| {},
        );
        assert!(matches!(r, Err(SimulationError::Refused(_))));
    }
}
