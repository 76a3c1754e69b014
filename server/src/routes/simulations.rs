//! `/simulations`: headless runs of an exercise against a simulated device, faster than real
//! time, through the same control code as a live session (`exoarm_control::simulation`).
//!
//! The patient (`exoarm_control::patient`) is strapped into the simulated device; the
//! device's gravity-compensation springs are preloaded for that patient's arm mass, as a
//! therapist sets them for the patient on the real device (000 §2.5).
//!
//! With a `patient_id` (top level, or inside `patient`) the stored patient's prescription
//! limits apply as they do to a live session (`exoarm_control::exercise::check_prescription`):
//! an exercise leaving them is a 422 on `exercise.params.amplitude_rad` (or `center_rad`).

use std::time::Instant;

use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{check_prescription, plan_exercise};
use exoarm_control::patient::PatientParams;
use exoarm_control::sim::simulated_patient_hardware;
use exoarm_control::simulation::run_exercise;
use serde::Serialize;
use serde_json::{Map, Value};
use utoipa::ToSchema;

use super::exercises::{NewExerciseBody, parse_kind};
use crate::auth::CurrentUser;
use crate::db::{self, simulations::NewSimulation};
use crate::domain::new_id;
use crate::error::{ApiError, ApiResult, FieldProblem};
use crate::json::{Fields, JsonObject, JsonParams, merge_overrides};
use crate::routes::schema;
use crate::state::AppState;
use crate::telemetry::codec::Chunker;
use crate::telemetry::csv::{self, ChannelLayout};
use crate::telemetry::pump::CHUNK_SAMPLES;

/// Longest exercise a request may simulate, s: a dry run or a study run, not a day of
/// therapy (every sample is stored: 300 s is about 25 MB).
pub const MAX_SIMULATED_S: f64 = 300.0;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/simulations", post(create))
        .route("/simulations/{id}", get(get_one))
        .route("/simulations/{id}/telemetry.csv", get(telemetry_csv))
}

/// A headless simulation.
#[derive(Debug, ToSchema)]
#[schema(as = NewSimulation)]
#[allow(dead_code)] // the schema of what `create` reads with `Fields`
pub struct NewSimulationBody {
    #[schema(schema_with = schema::device_model)]
    pub device_model: String,
    #[schema(schema_with = schema::simulated_patient)]
    pub patient: Option<Map<String, Value>>,
    /// a stored patient (also accepted as patient.patient_id): the exercise must keep within that patient's prescription limits, as in a live session (422 on exercise.params.amplitude_rad or exercise.params.center_rad otherwise); unknown id: 422 on the field
    pub patient_id: Option<String>,
    pub exercise: NewExerciseBody,
    #[schema(minimum = 0, maximum = 9_000_000_000_000_000_i64, default = 1)]
    pub seed: Option<u64>,
}

// The fields of the response types are in alphabetical order: the order in which they have
// always been sent.

/// A simulation's result.
#[derive(Debug, Serialize, ToSchema)]
pub struct Simulation {
    #[schema(schema_with = schema::device_model)]
    pub device_model: &'static str,
    /// Its safety events.
    pub events: Vec<SimulationEvent>,
    pub id: String,
    #[schema(value_type = Object)]
    pub metrics: Value,
    /// How the exercise ended (null if it did not).
    #[schema(required = true)]
    pub outcome: Option<&'static str>,
    pub patient: SimulatedPatient,
    pub samples: u64,
    pub sim_time_s: f64,
    /// sim_time_s / wall_time_s
    pub speedup: f64,
    pub wall_time_s: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SimulationEvent {
    pub detail: &'static str,
    pub kind: &'static str,
    pub t_s: f64,
}

/// The patient simulated.
#[derive(Debug, Serialize, ToSchema)]
pub struct SimulatedPatient {
    /// The stored patient whose prescription applied, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = String)]
    pub patient_id: Option<String>,
    pub preset: String,
    pub simulated: bool,
}

/// A stored simulation: its request and outcome.
#[derive(Debug, Serialize, ToSchema)]
pub struct StoredSimulation {
    pub created_at: String,
    pub device_model: String,
    pub id: String,
    #[schema(value_type = Object)]
    pub metrics: Value,
    #[schema(required = true)]
    pub outcome: Option<String>,
    /// The request as sent.
    #[schema(value_type = Object)]
    pub request: Value,
    pub samples: i64,
    pub sim_time_s: f64,
    pub wall_time_s: f64,
}

/// The patient of a request: `preset` (default `healthy`) and any parameter of
/// `PatientParams` given beside it, merged into the preset by shape, then validated.
fn patient_params(
    patient: &Map<String, Value>,
    problems: &mut Vec<FieldProblem>,
) -> Option<(String, PatientParams)> {
    let preset = match patient.get("preset") {
        None | Some(Value::Null) => "healthy",
        Some(Value::String(s)) => s.as_str(),
        Some(_) => {
            problems.push(FieldProblem::new("patient.preset", "must be a string"));
            return None;
        }
    };
    let Some(base) = PatientParams::preset(preset) else {
        problems.push(FieldProblem::new(
            "patient.preset",
            format!("must be one of {}", PatientParams::PRESETS.join(", ")),
        ));
        return None;
    };
    let mut overrides = patient.clone();
    overrides.remove("preset");
    let mut value = serde_json::to_value(base).ok()?;
    let before = problems.len();
    merge_overrides(&mut value, &overrides, "patient", problems);
    if problems.len() > before {
        return None;
    }
    let params: PatientParams = match serde_json::from_value(value) {
        Ok(p) => p,
        Err(e) => {
            problems.push(FieldProblem::new("patient", e.to_string()));
            return None;
        }
    };
    if let Err(errors) = params.validate() {
        problems.extend(
            errors
                .into_iter()
                .map(|(field, message)| FieldProblem::new(format!("patient.{field}"), message)),
        );
        return None;
    }
    Some((preset.to_owned(), params))
}

fn prefixed(problems: Vec<FieldProblem>, prefix: &str) -> impl Iterator<Item = FieldProblem> + '_ {
    problems
        .into_iter()
        .map(move |p| FieldProblem::new(format!("{prefix}.{}", p.field), p.message))
}

/// Run an exercise headless against a simulated device, faster than real time (same control code as a session)
#[utoipa::path(post, path = "/simulations",
    request_body(content = NewSimulationBody, example = json!(schema::simulation_example())),
    responses((status = 200, description = "OK", body = Simulation), (status = 401), (status = 503)))]
pub(super) async fn create(
    user: CurrentUser,
    State(state): State<AppState>,
    JsonObject(body): JsonObject,
) -> ApiResult<Json<Simulation>> {
    let empty = Map::new();
    let mut f = Fields::new(&body);
    let model = f.required_str("device_model").and_then(|m| {
        let parsed = DeviceModel::parse(m);
        if parsed.is_none() {
            f.problem(
                "device_model",
                "must be \"assiston_arm\" or \"overconstrained_5dof\"",
            );
        }
        parsed
    });
    let patient = f.optional_object("patient").unwrap_or(&empty);
    let exercise = f.optional_object("exercise");
    if exercise.is_none() {
        f.problem("exercise", "is required");
    }
    let seed = f.optional_f64("seed").unwrap_or(1.0);
    if !(0.0..=9.0e15).contains(&seed) || seed.fract() != 0.0 {
        f.problem("seed", "must be a whole number from 0 to 9e15");
    }
    // Optional: a stored patient whose prescription limits the simulation obeys, given at the
    // top level or inside `patient` (beside the preset and its overrides).
    let top_patient_id = f.optional_str("patient_id");
    let mut problems = f.into_problems();
    let mut rest = patient.clone();
    rest.remove("patient_id");
    let (patient_id, patient_field) = match patient.get("patient_id") {
        None | Some(Value::Null) => (top_patient_id, "patient_id"),
        Some(Value::String(id)) => {
            if top_patient_id.is_some_and(|top| top != id) {
                problems.push(FieldProblem::new(
                    "patient.patient_id",
                    "differs from the top-level patient_id; give one",
                ));
            }
            (Some(id.as_str()), "patient.patient_id")
        }
        Some(_) => {
            problems.push(FieldProblem::new("patient.patient_id", "must be a string"));
            (None, "patient.patient_id")
        }
    };
    let limits = match patient_id {
        None => None,
        Some(id) => match db::patients::by_id(&state.pool, id).await? {
            Some(row) => Some(row.prescription_limits()?),
            None => {
                problems.push(FieldProblem::new(
                    patient_field,
                    format!("no patient with id `{id}`"),
                ));
                None
            }
        },
    };
    let patient = patient_params(&rest, &mut problems);

    let exercise = exercise.unwrap_or(&empty);
    let mut ef = Fields::new(exercise);
    let (kind, mode) = parse_kind(&mut ef);
    let params = ef.optional_object("params").unwrap_or(&empty);
    problems.extend(prefixed(ef.into_problems(), "exercise"));
    let (Some(model), Some(kind), Some(mode)) = (model, kind, mode) else {
        return Err(ApiError::Validation(problems));
    };
    let description = DeviceDescription::for_model(model);
    let plan = match plan_exercise(&description, kind, mode, &JsonParams(params)) {
        Ok(plan) => Some(plan),
        Err(errors) => {
            problems.extend(prefixed(
                errors.into_iter().map(FieldProblem::from).collect(),
                "exercise",
            ));
            None
        }
    };
    if let (Some(plan), Some(limits)) = (plan, limits)
        && let Err(e) = check_prescription(&plan, limits.prescription())
    {
        problems.extend(prefixed(vec![FieldProblem::from(e)], "exercise"));
    }
    if let Some(p) = plan.filter(|p| p.expected_duration_s() > MAX_SIMULATED_S) {
        problems.push(FieldProblem::new(
            "exercise.params",
            format!(
                "the exercise would last {:.0} s; a simulation may last at most {MAX_SIMULATED_S:.0} s",
                p.expected_duration_s()
            ),
        ));
    }
    let (plan, (preset, patient)) = match (plan, patient) {
        (Some(plan), Some(patient)) if problems.is_empty() => (plan, patient),
        _ => return Err(ApiError::Validation(problems)),
    };

    let layout = ChannelLayout::for_plan(&description, &plan);
    let mut chunker = Chunker::new(
        plan.recorded_dofs().to_vec(),
        layout.forces.len(),
        CHUNK_SAMPLES,
    );
    let started = Instant::now();
    // On the bounded, low-priority simulation pool: the device loops never wait for it, and
    // a flood of requests is refused (503) instead of queued without end.
    let run = state
        .simulations
        .run(move || {
            let mut chunks: Vec<(i64, Vec<u8>)> = Vec::new();
            let mut pacer = crate::pool::IdlePacer::default();
            let hardware = simulated_patient_hardware(&description, patient, seed as u64);
            let result = run_exercise(description, hardware, plan, &mut |s| {
                pacer.step();
                if let Some(c) = chunker.push(s) {
                    chunks.push((c.n_samples, c.data));
                }
            });
            if let Some(c) = chunker.flush() {
                chunks.push((c.n_samples, c.data));
            }
            result.map(|r| (r, chunks))
        })
        .await
        .map_err(|busy| ApiError::Unavailable(format!("{busy} (headless simulations)")))?;
    let (result, chunks) = run.map_err(|e| ApiError::Unprocessable(e.to_string()))?;
    let wall_time_s = started.elapsed().as_secs_f64();

    let id = new_id("sim");
    let metrics =
        serde_json::to_value(&result.metrics).map_err(|e| ApiError::Internal(e.into()))?;
    let outcome = result.outcome.map(|o| o.as_str());
    let events = result
        .events
        .iter()
        .map(|e| SimulationEvent {
            detail: e.detail,
            kind: e.kind.as_str(),
            t_s: e.t_s,
        })
        .collect();
    let request = Value::Object(body.clone());
    db::simulations::insert(
        &state.pool,
        NewSimulation {
            id: &id,
            created_by: &user.id,
            device_model: model.as_str(),
            request: &request,
            channels: &serde_json::to_value(&layout).unwrap_or_default(),
            outcome,
            metrics: &metrics,
            samples: result.samples as i64,
            sim_time_s: result.sim_time_s,
            wall_time_s,
        },
        chunks,
    )
    .await?;
    tracing::info!(simulation = %id, samples = result.samples, sim_time_s = result.sim_time_s, wall_time_s, "simulation finished");
    Ok(Json(Simulation {
        device_model: model.as_str(),
        events,
        id,
        metrics,
        outcome,
        patient: SimulatedPatient {
            patient_id: patient_id.map(|id| id.to_owned()),
            preset: preset.to_owned(),
            simulated: true,
        },
        samples: result.samples,
        sim_time_s: result.sim_time_s,
        speedup: if wall_time_s > 0.0 {
            result.sim_time_s / wall_time_s
        } else {
            0.0
        },
        wall_time_s,
    }))
}

async fn load(state: &AppState, id: &str) -> ApiResult<db::simulations::SimulationRow> {
    db::simulations::by_id(&state.pool, id)
        .await?
        .ok_or_else(|| ApiError::not_found("simulation", id))
}

/// A stored simulation's request and outcome
#[utoipa::path(get, path = "/simulations/{id}", params(("id" = String, Path)),
    responses((status = 200, description = "OK", body = StoredSimulation), (status = 401), (status = 404)))]
pub(super) async fn get_one(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Json<StoredSimulation>> {
    let row = load(&state, &id).await?;
    let parse = |s: &str| serde_json::from_str::<Value>(s).unwrap_or(Value::Null);
    Ok(Json(StoredSimulation {
        created_at: row.created_at,
        device_model: row.device_model,
        id: row.id,
        metrics: parse(&row.metrics),
        outcome: row.outcome,
        request: parse(&row.request),
        samples: row.samples,
        sim_time_s: row.sim_time_s,
        wall_time_s: row.wall_time_s,
    }))
}

/// Every simulated control-loop sample (same columns as a session's telemetry)
#[utoipa::path(get, path = "/simulations/{id}/telemetry.csv", params(("id" = String, Path)),
    responses(
        (status = 200, description = "CSV: the columns of a session exercise's telemetry.csv", content_type = "text/csv", body = String),
        (status = 401),
        (status = 404, description = "Unknown simulation"),
    ))]
pub(super) async fn telemetry_csv(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
) -> ApiResult<Response> {
    let row = load(&state, &id).await?;
    let layout: ChannelLayout =
        serde_json::from_str(&row.channels).map_err(|e| ApiError::Internal(e.into()))?;
    let chunks = db::simulations::chunks(&state.pool, &id).await?;
    let body = csv::render(&layout, chunks.iter().map(Vec::as_slice))
        .map_err(|e| ApiError::Internal(e.into()))?;
    Ok((
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()),
            (
                header::CONTENT_DISPOSITION,
                format!("attachment; filename=\"{id}.csv\""),
            ),
        ],
        body,
    )
        .into_response())
}
