//! `simulate`: headless simulation speed-up over real time, one thread, each device model:
//! a 10 s exercise with a simulated patient through `exoarm_control::simulation::run_exercise`
//! (the code `POST /simulations` runs), hardware construction included.

use std::time::Instant;

use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::ParamValue::Number as N;
use exoarm_control::exercise::{ExerciseType, Mode, ParamList, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::{SETTLE_S, run_exercise};
use serde_json::{Value, json};

use super::measure::{fmt_num, round3, thread_cpu_ns};
use super::{Options, Row, ScenarioReport};

/// The simulated patient (as in `control/benches/sim.rs`).
const PATIENT: &str = "mild_hemiparesis";

/// One timed run.
struct Run {
    sim_s: f64,
    wall_s: f64,
    cpu_s: Option<f64>,
    samples: u64,
    /// How the exercise ended (`None`: still running when the run was cut).
    outcome: Option<&'static str>,
    /// Safety events, as `kind: detail`.
    events: Vec<String>,
}

fn once(model: DeviceModel, exercise_s: f64) -> anyhow::Result<Run> {
    let d = DeviceDescription::for_model(model);
    let (ty, center) = match model {
        DeviceModel::AssistOnArm => (ExerciseType::ShoulderFlexionExtension, 0.6),
        DeviceModel::Overconstrained5Dof => (ExerciseType::ElbowFlexionExtension, 1.9),
    };
    let amplitude = match model {
        DeviceModel::AssistOnArm => 0.4,
        DeviceModel::Overconstrained5Dof => 0.3,
    };
    let params = [
        ("center_rad", N(center)),
        ("amplitude_rad", N(amplitude)),
        ("frequency_hz", N(0.2)),
        ("duration_s", N(exercise_s)),
    ];
    let plan = plan_exercise(&d, ty, Mode::ActiveAssisted, &ParamList(&params))
        .map_err(|e| anyhow::anyhow!("planning the simulated exercise: {e:?}"))?;
    let patient = PatientParams::preset(PATIENT)
        .ok_or_else(|| anyhow::anyhow!("no patient preset {PATIENT}"))?;
    let cpu0 = thread_cpu_ns();
    let began = Instant::now();
    let hardware = simulated_patient_hardware(&d, patient, 1);
    let mut samples = 0u64;
    let result = run_exercise(d, hardware, plan, &mut |s| {
        std::hint::black_box(s);
        samples += 1;
    })
    .map_err(|e| anyhow::anyhow!("{e}"))?;
    let wall_s = began.elapsed().as_secs_f64();
    let cpu_s = match (cpu0, thread_cpu_ns()) {
        (Some(a), Some(b)) => Some(b.saturating_sub(a) as f64 / 1e9),
        _ => None,
    };
    Ok(Run {
        sim_s: SETTLE_S + result.sim_time_s,
        wall_s,
        cpu_s,
        samples,
        outcome: result.outcome.map(|o| o.as_str()),
        events: result
            .events
            .iter()
            .map(|e| format!("{}: {}", e.kind.as_str(), e.detail))
            .collect(),
    })
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

pub async fn run(o: &Options) -> anyhow::Result<ScenarioReport> {
    // Fixed (not `--seconds`): the figure is a rate, and the issue states it for 10 s runs.
    // (Quick runs keep 10 s: a 5 s single-cycle elbow exercise on the 5-DoF device with this
    // patient ends in a protective stop within the first second.)
    let exercise_s = 10.0;
    let repeats: usize = if o.quick { 1 } else { 5 };
    let mut models = Vec::new();
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for model in DeviceModel::ALL {
        // One blocking thread per model, runs one after another: one core's worth.
        let runs = tokio::task::spawn_blocking(move || {
            (0..repeats)
                .map(|_| once(model, exercise_s))
                .collect::<anyhow::Result<Vec<_>>>()
        })
        .await??;
        let sim_s = runs.first().map_or(0.0, |r| r.sim_s);
        let mut walls: Vec<f64> = runs.iter().map(|r| r.wall_s).collect();
        let best_wall = walls.iter().copied().fold(f64::INFINITY, f64::min);
        let median_wall = median(&mut walls);
        let cpu: Vec<f64> = runs.iter().filter_map(|r| r.cpu_s).collect();
        let best_cpu = cpu.iter().copied().fold(f64::INFINITY, f64::min);
        let speedup = sim_s / median_wall;
        let best = sim_s / best_wall;
        let speedup_cpu = if best_cpu.is_finite() && best_cpu > 0.0 {
            Some(round3(sim_s / best_cpu))
        } else {
            None
        };
        let mut row = Row::new(
            format!("{}: speed-up (median, best)", model.as_str()),
            format!(
                "{}× / {}× ({} s simulated in {} s; by thread CPU {}×)",
                fmt_num(speedup),
                fmt_num(best),
                fmt_num(sim_s),
                fmt_num(median_wall),
                speedup_cpu.map_or("–".to_owned(), fmt_num)
            ),
        );
        if model == DeviceModel::AssistOnArm {
            row = row.target("≥ 500×", speedup >= 500.0);
        }
        rows.push(row);
        if let Some(r) = runs.iter().find(|r| r.outcome != Some("completed")) {
            notes.push(format!(
                "{}: a run ended {} after {:.2} s ({})",
                model.as_str(),
                r.outcome.unwrap_or("cut"),
                r.sim_s,
                r.events.join("; ")
            ));
        }
        models.push(json!({
            "model": model.as_str(),
            "simulated_s": round3(sim_s),
            "samples": runs.first().map_or(0, |r| r.samples),
            "outcome": runs.first().and_then(|r| r.outcome),
            "safety_events": runs.first().map(|r| r.events.clone()).unwrap_or_default(),
            "wall_s_median": round3(median_wall),
            "wall_s_best": round3(best_wall),
            "speedup": round3(speedup),
            "speedup_best": round3(best),
            "speedup_by_thread_cpu": speedup_cpu,
            "runs": repeats,
        }));
    }
    let settings: Value = json!({
        "exercise_s": exercise_s, "settle_s": SETTLE_S, "repeats": repeats, "patient": PATIENT,
        "mode": "active_assisted",
        "exercises": {"assiston_arm": "shoulder_flexion_extension 0.6 ± 0.4 rad, 0.2 Hz",
                      "overconstrained_5dof": "elbow_flexion_extension 1.9 ± 0.3 rad, 0.2 Hz"},
    });
    Ok(ScenarioReport {
        scenario: "simulate",
        settings,
        metrics: json!({"models": models}),
        notes: [
            "speed-up = simulated time (settle + exercise) / wall time of run_exercise on one \
             thread, hardware and patient construction included; median of the runs; \
             'by thread CPU' divides by the thread's own CPU time (insensitive to preemption)"
                .to_owned(),
            "the issue's 500× target is stated for the AssistOn-Arm; the 5-DoF device's Lagrange \
             plant integrates two 0.5 ms substeps a tick (BENCHMARKS.md)"
                .to_owned(),
        ]
        .into_iter()
        .chain(notes)
        .collect(),
        rows,
        wall_s: 0.0,
    })
}
