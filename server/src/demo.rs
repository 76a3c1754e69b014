//! `exoarm demo seed`: demo users, patients and weeks of therapy sessions produced by the
//! headless simulator, stored exactly as live sessions are (session and exercise rows, the
//! telemetry chunks and the metrics through the same [`Recorder`], safety events with their
//! exercise), so that progress and reports show trends computed from data.
//!
//! **Recovery model.** Each demo patient starts from a preset of the simulated patient
//! (`exoarm_control::patient::PatientParams::preset`) and moves towards the healthy one as
//! the weeks pass: at recovery `r` (0 = the preset, 1 = healthy) every parameter below is
//! `preset + r · (healthy − preset)` — voluntary `strength_fraction`, `gravity_compensation`,
//! reaction delay and motor noise, the spasticity gains and threshold, passive tissue
//! stiffness, the girdle's `sh_ratio` (towards 2) and capsular stiffness (less subluxation).
//! `r` follows a saturating curve, `R · (1 − e^(−2u)) / (1 − e^(−2))` with `u` = 0 at the
//! first session and 1 at the last, `R` the patient's final recovery. The exercises stay the
//! same throughout, so what changes in the data is the patient — and the support level the
//! therapist carries over (below).
//!
//! **Prescription.** Each demo patient has the range-of-motion limits a therapist would set
//! after a stroke ([`DemoPatient::prescription`], stored in the patient record): shoulder
//! flexion kept at or below 90–130° (less for the more impaired shoulders, which sublux and
//! hurt overhead) and elbow extension stopped short of straight (the spastic elbow flexors
//! catch at end of range). Every seeded exercise keeps within it, as the server requires
//! (`exoarm_control::exercise::check_prescription`; [`seed_sessions`] refuses otherwise).
//!
//! Every session runs the same three short exercises on the AssistOn-Arm: the SH-rhythm
//! diagnostic (the device imposes shoulder flexion, the GH centre follows the patient's
//! rhythm: SH ratio, GH translation; 6 repetitions, since the ratio is read over complete
//! steady cycles and needs two: the first and last repetitions ramp the amplitude; to 1.4 rad,
//! since at 1.6 rad the severe and spastic shoulders trip the interaction-torque limit), active
//! shoulder flexion (the device transparent: active range of motion, over its steady cycle)
//! and assist-as-needed shoulder flexion (support level). Then the session's training, as long
//! as a clinic's (20–40 min of exercise in all, [`DemoPlan::exercise_minutes`], each session
//! somewhere in that span): a passive elbow flexion/extension warm-up (a third of it) and
//! active elbow training (the rest), each within the prescription.
//!
//! **Assist-as-needed.** Like a therapist with a real device, the demo starts each session's
//! assist-as-needed exercise at the support level the previous session ended with
//! (`initial_assistance`, two decimals; 1 at the first session), so the support adapts across
//! sessions, not only over one session's few repetitions. The exercise is slow (0.2 Hz,
//! 4 repetitions) with the default assist-as-needed law (`exoarm_control::control_law::
//! mode_law`: the first repetition ramps in, the second calibrates the device's torque share
//! at the carried-over level, the support then follows the timing-tolerant error and the
//! torque share), so the support moves twice per session.

use std::time::Instant;

use anyhow::Context;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{
    ExerciseType, Mode, Prescription, check_prescription, plan_exercise,
};
use exoarm_control::patient::{JointValues, PatientParams};
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::run_exercise;
use serde_json::{Map, Value, json};
use sqlx::SqlitePool;
use time::{Duration, OffsetDateTime};

use crate::SimDevicesSpec;
use crate::db::{self, sessions::NewExercise};
use crate::domain::{
    AffectedSide, DisplayName, NewPatient, Password, PatientPatch, PrescriptionLimits, Role,
    Username,
};
use crate::json::JsonParams;
use crate::telemetry::codec::{Chunker, EncodedChunk};
use crate::telemetry::csv::ChannelLayout;
use crate::telemetry::pump::CHUNK_SAMPLES;
use crate::telemetry::recorder::{Recorder, WriteJob};
use crate::time_fmt::format_rfc3339;

/// A demo patient and how far they recover.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoPatient {
    pub display_name: &'static str,
    pub affected_side: AffectedSide,
    /// Preset of the simulated patient at the first session.
    pub preset: &'static str,
    /// Recovery reached at the last session, 0..1.
    pub recovery: f64,
    /// The therapist's range-of-motion limits: `(movement, min°, max°)`, anatomical degrees
    /// (shoulder flexion 0° = arm hanging, elbow 0° = extended).
    pub prescription: &'static [(&'static str, f64, f64)],
}

impl DemoPatient {
    /// The prescription in the patient record's JSON form (anatomical rad).
    pub fn prescription_json(&self) -> Value {
        Value::Object(
            self.prescription
                .iter()
                .map(|(m, lo, hi)| {
                    (
                        (*m).to_owned(),
                        json!({"min_rad": lo.to_radians(), "max_rad": hi.to_radians()}),
                    )
                })
                .collect(),
        )
    }

    /// The prescription as the patient record holds it (validated as a `PATCH` is).
    pub fn prescription_record(&self) -> anyhow::Result<PrescriptionLimits> {
        PrescriptionLimits::from_stored(Some(&self.prescription_json().to_string()))
            .map_err(anyhow::Error::msg)
    }

    /// The prescription as the server enforces it.
    pub fn prescription_limits(&self) -> anyhow::Result<Prescription> {
        Ok(*self.prescription_record()?.prescription())
    }
}

/// The three demo patients.
pub const PATIENTS: [DemoPatient; 3] = [
    DemoPatient {
        display_name: "Ayla Demir (demo)",
        affected_side: AffectedSide::Right,
        preset: "severe_hemiparesis",
        recovery: 0.7,
        prescription: &[
            ("shoulder_flexion_extension", -10.0, 100.0),
            ("elbow_flexion_extension", 20.0, 120.0),
        ],
    },
    DemoPatient {
        display_name: "Jonas Weber (demo)",
        affected_side: AffectedSide::Left,
        preset: "mild_hemiparesis",
        recovery: 0.9,
        prescription: &[
            ("shoulder_flexion_extension", -20.0, 130.0),
            ("elbow_flexion_extension", 10.0, 135.0),
        ],
    },
    DemoPatient {
        display_name: "Maria Rossi (demo)",
        affected_side: AffectedSide::Right,
        preset: "spastic",
        recovery: 0.6,
        prescription: &[
            ("shoulder_flexion_extension", -5.0, 95.0),
            ("elbow_flexion_extension", 30.0, 115.0),
        ],
    },
];

/// How much therapy to simulate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoPlan {
    pub weeks: u32,
    pub sessions_per_week: u32,
    /// Midnight (UTC) of the first day of the first week.
    pub start: OffsetDateTime,
    /// Seed of the first simulation (each exercise gets its own).
    pub seed: u64,
    /// Minutes of exercise per session, `(fewest, most)`: each session's lies between, spread
    /// over the span session by session; what the three measured exercises leave is elbow
    /// training. `(0, 0)`: the measured exercises only.
    pub exercise_minutes: (f64, f64),
}

impl DemoPlan {
    /// `weeks` weeks of `sessions_per_week` sessions ending this week.
    pub fn ending_now(weeks: u32, sessions_per_week: u32) -> Self {
        let today = OffsetDateTime::now_utc().date().midnight().assume_utc();
        Self {
            weeks,
            sessions_per_week,
            start: today - Duration::weeks(i64::from(weeks.max(1))) + Duration::days(1),
            seed: 1,
            exercise_minutes: (20.0, 40.0),
        }
    }

    /// Minutes of exercise in session `k` (0-based): the span's fractions in golden-ratio
    /// steps, so consecutive sessions differ and the span is covered evenly.
    pub fn minutes_of_session(&self, k: u32) -> f64 {
        const STEP: f64 = 0.618_033_988_749_895;
        let (lo, hi) = self.exercise_minutes;
        let u = (f64::from(k) * STEP).fract();
        lo + u * (hi - lo).max(0.0)
    }

    pub fn sessions(&self) -> u32 {
        self.weeks * self.sessions_per_week
    }
}

impl Default for DemoPlan {
    /// Eight weeks, two sessions a week.
    fn default() -> Self {
        Self::ending_now(8, 2)
    }
}

fn lerp(a: f64, b: f64, r: f64) -> f64 {
    a + (b - a) * r
}

fn lerp_joints(a: JointValues, b: JointValues, r: f64) -> JointValues {
    let (a, b) = (a.to_array(), b.to_array());
    JointValues::from_array(std::array::from_fn(|i| lerp(a[i], b[i], r)))
}

/// The patient `start` after recovery `r` (see the module docs).
pub fn recovered(start: &PatientParams, r: f64) -> PatientParams {
    let r = r.clamp(0.0, 1.0);
    let h = PatientParams::default();
    let mut p = *start;
    p.voluntary.strength_fraction = lerp(
        start.voluntary.strength_fraction,
        h.voluntary.strength_fraction,
        r,
    );
    p.voluntary.gravity_compensation = lerp(
        start.voluntary.gravity_compensation,
        h.voluntary.gravity_compensation,
        r,
    );
    p.voluntary.reaction_delay_s = lerp(
        start.voluntary.reaction_delay_s,
        h.voluntary.reaction_delay_s,
        r,
    );
    p.voluntary.motor_noise_fraction = lerp(
        start.voluntary.motor_noise_fraction,
        h.voluntary.motor_noise_fraction,
        r,
    );
    p.spasticity.gain_nm_s_per_rad = lerp_joints(
        start.spasticity.gain_nm_s_per_rad,
        h.spasticity.gain_nm_s_per_rad,
        r,
    );
    p.spasticity.threshold_rad_per_s = lerp(
        start.spasticity.threshold_rad_per_s,
        h.spasticity.threshold_rad_per_s,
        r,
    );
    p.tissue.stiffness_nm_per_rad = lerp_joints(
        start.tissue.stiffness_nm_per_rad,
        h.tissue.stiffness_nm_per_rad,
        r,
    );
    p.girdle.sh_ratio = lerp(start.girdle.sh_ratio, h.girdle.sh_ratio, r);
    p.girdle.vertical_stiffness_n_per_m = lerp(
        start.girdle.vertical_stiffness_n_per_m,
        h.girdle.vertical_stiffness_n_per_m,
        r,
    );
    p.girdle.horizontal_stiffness_n_per_m = lerp(
        start.girdle.horizontal_stiffness_n_per_m,
        h.girdle.horizontal_stiffness_n_per_m,
        r,
    );
    p
}

/// Recovery at progress `u` (0 = first session, 1 = last) for a final recovery `final_r`.
pub fn recovery_at(final_r: f64, u: f64) -> f64 {
    let k: f64 = 2.0;
    final_r * (1.0 - (-k * u.clamp(0.0, 1.0)).exp()) / (1.0 - (-k).exp())
}

/// The exercises of every demo session: type, mode and parameters (as a client sends them).
pub fn session_exercises() -> Vec<(ExerciseType, Mode, Map<String, Value>)> {
    let object = |v: Value| v.as_object().cloned().unwrap_or_default();
    vec![
        (
            ExerciseType::ShRhythm,
            Mode::Passive,
            object(
                json!({"movement": "flexion", "form": "diagnostic", "amplitude_rad": 1.4,
                "frequency_hz": 0.18, "repetitions": 6}),
            ),
        ),
        (
            ExerciseType::ShoulderFlexionExtension,
            Mode::Active,
            object(
                json!({"center_rad": 0.6, "amplitude_rad": 0.4, "frequency_hz": 0.4, "repetitions": 3}),
            ),
        ),
        (
            ExerciseType::ShoulderFlexionExtension,
            Mode::ActiveAssisted,
            object(
                json!({"center_rad": 0.6, "amplitude_rad": 0.4, "frequency_hz": 0.2, "repetitions": 4}),
            ),
        ),
    ]
}

/// Seconds of exercise the measured three take (their repetitions at their frequencies).
fn measured_exercise_s() -> f64 {
    session_exercises()
        .iter()
        .map(|(_, _, p)| {
            let n = p["repetitions"].as_f64().unwrap_or(0.0);
            let f = p["frequency_hz"].as_f64().unwrap_or(1.0);
            n / f
        })
        .sum()
}

/// The elbow training that fills a session to `minutes` of exercise after the measured
/// exercises: a passive warm-up (a third) and active training, each in blocks of at most
/// `timing::MAX_DURATION_S` (whole seconds; none shorter than 30 s).
pub fn training_exercises(minutes: f64) -> Vec<(ExerciseType, Mode, Map<String, Value>)> {
    use exoarm_control::exercise::timing::MAX_DURATION_S;
    let object = |v: Value| v.as_object().cloned().unwrap_or_default();
    let training_s = (minutes * 60.0 - measured_exercise_s()).max(0.0);
    let mut list = Vec::new();
    // Elbow 74° ± 17° (57°..92°): inside every demo prescription.
    for (mode, share, frequency_hz) in [
        (Mode::Passive, 1.0 / 3.0, 0.2),
        (Mode::Active, 2.0 / 3.0, 0.3),
    ] {
        let mut left_s = (training_s * share).floor();
        while left_s >= 30.0 {
            let block_s = left_s.min(MAX_DURATION_S);
            list.push((
                ExerciseType::ElbowFlexionExtension,
                mode,
                object(json!({"center_rad": 1.3, "amplitude_rad": 0.3,
                              "frequency_hz": frequency_hz, "duration_s": block_s})),
            ));
            left_s -= block_s;
        }
    }
    list
}

/// The exercises of one session given the support level the previous session's
/// assist-as-needed exercise ended with (`None` at the first session: full support), with
/// training to `minutes` of exercise in all.
pub fn session_exercises_after(
    support: Option<f64>,
    minutes: f64,
) -> Vec<(ExerciseType, Mode, Map<String, Value>)> {
    let mut list = session_exercises();
    list.extend(training_exercises(minutes));
    if let Some(level) = support.filter(|l| l.is_finite()) {
        for (_, mode, params) in &mut list {
            if *mode == Mode::ActiveAssisted {
                // As a therapist would type it: two decimals.
                params.insert(
                    "initial_assistance".into(),
                    json!((level * 100.0).round() / 100.0),
                );
            }
        }
    }
    list
}

/// Rest between exercises (and before the first, after the last) in a demo session, s.
const REST_S: f64 = 60.0;

/// What seeding one patient stored.
#[derive(Debug, Clone, PartialEq)]
pub struct SeededPatient {
    pub id: String,
    pub display_name: String,
    pub preset: String,
    pub sessions: u32,
    pub exercises: u32,
    pub samples: u64,
    pub safety_events: u32,
}

/// One simulated exercise, ready to store.
struct Simulated {
    metrics: Value,
    state: &'static str,
    chunks: Vec<EncodedChunk>,
    events: Vec<(f64, String, String)>,
    duration_s: f64,
    samples: u64,
}

fn simulate(
    description: DeviceDescription,
    kind: ExerciseType,
    mode: Mode,
    params: &Map<String, Value>,
    patient: PatientParams,
    seed: u64,
) -> anyhow::Result<Simulated> {
    let plan = plan_exercise(&description, kind, mode, &JsonParams(params)).map_err(|e| {
        anyhow::anyhow!(
            "demo prescription {} {}: {e:?}",
            kind.as_str(),
            mode.as_str()
        )
    })?;
    let layout = ChannelLayout::for_plan(&description, &plan);
    let mut chunker = Chunker::new(
        plan.recorded_dofs().to_vec(),
        layout.forces.len(),
        CHUNK_SAMPLES,
    );
    let mut chunks = Vec::new();
    let hardware = simulated_patient_hardware(&description, patient, seed);
    let result = run_exercise(description, hardware, plan, &mut |s| {
        chunks.extend(chunker.push(s));
    })?;
    chunks.extend(chunker.flush());
    Ok(Simulated {
        metrics: serde_json::to_value(&result.metrics)?,
        state: result.outcome.map_or("stopped", |o| o.as_str()),
        chunks,
        events: result
            .events
            .iter()
            .map(|e| (e.t_s, e.kind.as_str().to_owned(), e.detail.to_owned()))
            .collect(),
        duration_s: result.sim_time_s,
        samples: result.samples,
    })
}

fn at(t: OffsetDateTime) -> String {
    format_rfc3339(t)
}

/// Seeds `patient` (already stored as `patient_id`) with `plan`'s sessions, simulated on the
/// blocking pool and written through `recorder`. `index` staggers the patients' session times
/// and seeds.
pub async fn seed_sessions(
    pool: &SqlitePool,
    recorder: &Recorder,
    patient_id: &str,
    created_by: &str,
    patient: &DemoPatient,
    plan: &DemoPlan,
    index: u32,
) -> anyhow::Result<SeededPatient> {
    let model = DeviceModel::AssistOnArm;
    let description = DeviceDescription::for_model(model);
    let device_id = SimDevicesSpec::default()
        .device_ids()
        .into_iter()
        .find(|(_, m)| *m == model)
        .map_or_else(|| "assiston-arm-1".to_owned(), |(id, _)| id);
    let start = PatientParams::preset(patient.preset)
        .with_context(|| format!("unknown preset {}", patient.preset))?;
    let prescription = patient.prescription_limits()?;
    let total = plan.sessions().max(1);
    // The support level the last assist-as-needed exercise ended with (carried over).
    let mut support: Option<f64> = None;
    let mut seeded = SeededPatient {
        id: patient_id.to_owned(),
        display_name: patient.display_name.to_owned(),
        preset: patient.preset.to_owned(),
        sessions: 0,
        exercises: 0,
        samples: 0,
        safety_events: 0,
    };
    let spacing_days = (7 / plan.sessions_per_week.max(1)).max(1);
    for k in 0..plan.sessions() {
        let (week, nth) = (
            k / plan.sessions_per_week.max(1),
            k % plan.sessions_per_week.max(1),
        );
        let u = if total > 1 {
            f64::from(k) / f64::from(total - 1)
        } else {
            1.0
        };
        let params = recovered(&start, recovery_at(patient.recovery, u));
        let session_start = plan.start
            + Duration::weeks(i64::from(week))
            + Duration::days(i64::from(nth * spacing_days))
            + Duration::hours(9 + i64::from(index));
        // The whole session on the blocking pool, then its rows in one transaction (one
        // commit per session), then its telemetry and outcomes through the recorder.
        let exercises = session_exercises_after(support, plan.minutes_of_session(k));
        let (d, list) = (description.clone(), exercises.clone());
        let seed = plan.seed + u64::from(index) * 100_000 + u64::from(k) * 10;
        let simulated = tokio::task::spawn_blocking(move || {
            list.iter()
                .enumerate()
                .map(|(j, (kind, mode, p))| {
                    let plan = plan_exercise(&d, *kind, *mode, &JsonParams(p))
                        .map_err(|e| anyhow::anyhow!("demo prescription: {e:?}"))?;
                    // What the server refuses, the demo does not store either.
                    check_prescription(&plan, &prescription).map_err(|e| {
                        anyhow::anyhow!(
                            "demo exercise {} leaves the prescription: {e:?}",
                            kind.as_str()
                        )
                    })?;
                    let layout = ChannelLayout::for_plan(&d, &plan);
                    let sim = simulate(d.clone(), *kind, *mode, p, params, seed + j as u64)?;
                    Ok((layout, sim))
                })
                .collect::<anyhow::Result<Vec<_>>>()
        })
        .await??;

        let mut tx = pool.begin().await?;
        let session = db::sessions::insert_at(
            &mut *tx,
            patient_id,
            &device_id,
            model.as_str(),
            created_by,
            &at(session_start),
        )
        .await?;
        if let Some(level) = exercises
            .iter()
            .zip(&simulated)
            .filter(|((_, mode, _), _)| *mode == Mode::ActiveAssisted)
            .find_map(|(_, (_, sim))| sim.metrics["final_assistance"].as_f64())
        {
            support = Some(level);
        }
        let mut clock = session_start + Duration::seconds_f64(REST_S);
        let mut stored = Vec::new();
        for ((kind, mode, exercise_params), (layout, sim)) in exercises.iter().zip(simulated) {
            let params_value = Value::Object(exercise_params.clone());
            let row = db::sessions::insert_exercise_at(
                &mut *tx,
                NewExercise {
                    session_id: &session.id,
                    kind: kind.as_str(),
                    mode: mode.as_str(),
                    params: &params_value,
                    channels: &serde_json::to_value(&layout)?,
                },
                &at(clock),
            )
            .await?;
            let started = clock;
            clock += Duration::seconds_f64(sim.duration_s + REST_S);
            stored.push((row.id, started, sim));
        }
        db::sessions::close_at(&mut *tx, &session.id, &at(clock)).await?;
        tx.commit().await?;

        for (exercise_id, started, sim) in stored {
            for (chunk_seq, c) in sim.chunks.into_iter().enumerate() {
                recorder.send(WriteJob::Chunk {
                    exercise_id: exercise_id.clone(),
                    chunk_seq: chunk_seq as i64,
                    t0_s: c.t0_s,
                    n_samples: c.n_samples,
                    data: c.data,
                });
            }
            for (t_s, kind, detail) in &sim.events {
                recorder.send(WriteJob::SafetyEvent {
                    device_id: device_id.clone(),
                    session_id: Some(session.id.clone()),
                    exercise_id: Some(exercise_id.clone()),
                    kind: kind.clone(),
                    detail: detail.clone(),
                    at: at(started + Duration::seconds_f64(t_s.max(0.0))),
                });
            }
            recorder.send(WriteJob::ExerciseEnded {
                exercise_id,
                state: sim.state,
                ended_at: at(started + Duration::seconds_f64(sim.duration_s)),
                metrics: sim.metrics,
            });
            seeded.exercises += 1;
            seeded.samples += sim.samples;
            seeded.safety_events += sim.events.len() as u32;
        }
        seeded.sessions += 1;
    }
    Ok(seeded)
}

/// Stores `patient`'s prescription in the record of `patient_id` (the `PATCH /patients/{id}`
/// code path).
pub async fn set_prescription(
    pool: &SqlitePool,
    patient_id: &str,
    patient: &DemoPatient,
) -> anyhow::Result<()> {
    let patch = PatientPatch {
        prescription: Some(patient.prescription_record()?),
        ..PatientPatch::default()
    };
    db::patients::update(pool, patient_id, &patch)
        .await?
        .with_context(|| format!("demo patient {patient_id} was just created"))?;
    Ok(())
}

/// A demo account and its password (printed once by the CLI).
#[derive(Debug, Clone, PartialEq)]
pub struct DemoUser {
    pub username: String,
    pub role: Role,
    pub password: String,
}

/// What `seed` stored.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSeed {
    pub users: Vec<DemoUser>,
    pub patients: Vec<SeededPatient>,
    pub wall_time_s: f64,
}

/// Creates the demo users (a therapist and a clinician), the demo patients and their sessions.
/// Refuses a database that already has either user.
pub async fn seed(pool: &SqlitePool, plan: &DemoPlan) -> anyhow::Result<DemoSeed> {
    let started = Instant::now();
    let mut users = Vec::new();
    for (name, role) in [
        ("therapist", Role::Therapist),
        ("clinician", Role::Clinician),
    ] {
        if db::users::by_username(pool, name).await?.is_some() {
            anyhow::bail!(
                "the database already has a user `{name}`: demo seed fills a fresh database"
            );
        }
        let password = crate::auth::password::generate();
        db::users::create(
            pool,
            &Username::parse(name).map_err(anyhow::Error::msg)?,
            role,
            &crate::auth::password::hash(&Password::parse(&password).map_err(anyhow::Error::msg)?)?,
        )
        .await?;
        users.push(DemoUser {
            username: name.to_owned(),
            role,
            password,
        });
    }
    let therapist = db::users::by_username(pool, "therapist")
        .await?
        .context("the demo therapist was just created")?;

    let (recorder, writer) = Recorder::spawn(pool.clone());
    let mut tasks = tokio::task::JoinSet::new();
    for (index, patient) in PATIENTS.iter().enumerate() {
        let new = NewPatient {
            display_name: DisplayName::parse(patient.display_name).map_err(anyhow::Error::msg)?,
            affected_side: patient.affected_side,
            birth_year: Some(1950 + 7 * index as i64),
            sex: None,
            height_m: None,
            mass_kg: None,
            upper_arm_length_m: None,
            forearm_length_m: None,
            notes: Some(format!(
                "Demo patient: simulated, starting as `{}`, recovering over the weeks (exoarm demo seed).",
                patient.preset
            )),
        };
        let row = db::patients::insert(pool, &new, &therapist.id).await?;
        set_prescription(pool, &row.id, patient).await?;
        let (pool, recorder, therapist_id, patient, plan) = (
            pool.clone(),
            recorder.clone(),
            therapist.id.clone(),
            *patient,
            *plan,
        );
        tasks.spawn(async move {
            seed_sessions(
                &pool,
                &recorder,
                &row.id,
                &therapist_id,
                &patient,
                &plan,
                index as u32,
            )
            .await
        });
    }
    let mut patients = Vec::new();
    while let Some(done) = tasks.join_next().await {
        patients.push(done??);
    }
    drop(recorder);
    writer.await?;
    patients.sort_by_key(|p| {
        PATIENTS
            .iter()
            .position(|d| d.display_name == p.display_name)
    });
    Ok(DemoSeed {
        users,
        patients,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovery_moves_the_preset_towards_healthy() {
        let severe = PatientParams::preset("severe_hemiparesis").unwrap();
        assert_eq!(recovered(&severe, 0.0), severe);
        let healthy = recovered(&severe, 1.0);
        assert_eq!(healthy.voluntary.strength_fraction, 1.0);
        assert_eq!(healthy.girdle.sh_ratio, 2.0);
        assert_eq!(healthy.spasticity.gain_nm_s_per_rad.elbow, 0.0);
        let half = recovered(&severe, 0.5);
        assert!(half.voluntary.strength_fraction > severe.voluntary.strength_fraction);
        assert!(half.girdle.sh_ratio > severe.girdle.sh_ratio && half.girdle.sh_ratio < 2.0);
        assert!(half.validate().is_ok());
        assert_eq!(recovery_at(0.7, 0.0), 0.0);
        assert!((recovery_at(0.7, 1.0) - 0.7).abs() < 1e-12);
        assert!(recovery_at(0.7, 0.5) > 0.35, "saturating: fast early gains");
    }

    #[test]
    fn every_demo_prescription_is_valid() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        for (kind, mode, params) in session_exercises() {
            assert!(
                plan_exercise(&d, kind, mode, &JsonParams(&params)).is_ok(),
                "{}",
                kind.as_str()
            );
        }
    }

    #[test]
    fn every_demo_exercise_keeps_within_each_demo_patients_prescription() {
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        for patient in &PATIENTS {
            let p = patient.prescription_limits().expect("a valid prescription");
            assert_eq!(p.iter().count(), patient.prescription.len());
            for (support, minutes) in [(None, 40.0), (Some(0.2), 20.0), (Some(0.537), 0.0)] {
                for (kind, mode, params) in session_exercises_after(support, minutes) {
                    let plan = plan_exercise(&d, kind, mode, &JsonParams(&params)).unwrap();
                    assert!(
                        check_prescription(&plan, &p).is_ok(),
                        "{} {} leaves {}'s prescription",
                        kind.as_str(),
                        mode.as_str(),
                        patient.display_name
                    );
                    // Not at the edge: the movement has room to the prescribed limit.
                    let (movement, lo, hi) = plan.movement_range().unwrap();
                    let (min, max) = p.limit(movement).unwrap();
                    assert!(lo >= min && hi <= max - 3f64.to_radians());
                }
            }
        }
    }

    #[test]
    fn a_session_holds_20_to_40_minutes_of_exercise() {
        let plan = DemoPlan::default();
        let minutes: Vec<f64> = (0..plan.sessions())
            .map(|k| plan.minutes_of_session(k))
            .collect();
        assert!(
            minutes.iter().all(|m| (20.0..=40.0).contains(m)),
            "{minutes:?}"
        );
        // Spread over the span, and no two consecutive sessions alike.
        let (lo, hi) = minutes
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), m| (lo.min(*m), hi.max(*m)));
        assert!(lo < 23.0 && hi > 37.0, "{lo}..{hi}");
        assert!(minutes.windows(2).all(|w| (w[0] - w[1]).abs() > 1.0));
        // The exercises of a session add up to its minutes (to a few seconds), as planned.
        let d = DeviceDescription::for_model(DeviceModel::AssistOnArm);
        for m in [20.0, 31.5, 40.0] {
            let total_s: f64 = session_exercises_after(None, m)
                .iter()
                .map(|(kind, mode, p)| {
                    plan_exercise(&d, *kind, *mode, &JsonParams(p))
                        .unwrap()
                        .expected_duration_s()
                })
                .sum();
            assert!((total_s - 60.0 * m).abs() < 5.0, "{m} min: {total_s} s");
        }
        assert!(training_exercises(0.0).is_empty());
    }

    #[test]
    fn the_support_level_is_carried_over_as_the_next_initial_level() {
        let first = session_exercises_after(None, 25.0);
        let next = session_exercises_after(Some(0.4567), 25.0);
        for ((_, mode, a), (_, _, b)) in first.iter().zip(&next) {
            if *mode == Mode::ActiveAssisted {
                assert!(
                    a.get("initial_assistance").is_none(),
                    "full support at first"
                );
                assert_eq!(b["initial_assistance"], 0.46);
            } else {
                assert_eq!(a, b);
            }
        }
    }
}
