use std::sync::Arc;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::routing::post;
use axum::{Json, Router};
use exoarm_control::exercise::{ExerciseType, Mode, check_prescription, plan_exercise};
use exoarm_control::runtime::Command;
use serde_json::{Map, Value};
use utoipa::ToSchema;

use super::devices::command_error;
use super::sessions::{ExerciseView, load_session};
use crate::auth::CurrentUser;
use crate::db::{self, sessions::NewExercise};
use crate::error::{ApiError, ApiResult, FieldProblem};
use crate::json::{Fields, JsonObject, JsonParams};
use crate::realtime::{CurrentExercise, DeviceHandle, RecordingSpec};
use crate::routes::schema;
use crate::state::AppState;
use crate::telemetry::csv::ChannelLayout;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/sessions/{id}/exercises", post(start))
        .route("/sessions/{id}/exercises/{eid}/pause", post(pause))
        .route("/sessions/{id}/exercises/{eid}/resume", post(resume))
        .route("/sessions/{id}/exercises/{eid}/stop", post(stop))
}

fn device_of(state: &AppState, device_id: &str) -> ApiResult<Arc<DeviceHandle>> {
    state.devices.get(device_id).cloned().ok_or_else(|| {
        ApiError::Conflict(format!(
            "device `{device_id}` is not hosted by this server any more"
        ))
    })
}

/// A new exercise. The `params` of each type are described by `Params_<type>`, selected by `type` (the `oneOf` below).
#[derive(Debug, ToSchema)]
#[schema(as = NewExercise)]
#[allow(dead_code)] // the schema of what `start` reads with `Fields`
pub struct NewExerciseBody {
    #[serde(rename = "type")]
    #[schema(schema_with = schema::exercise_type)]
    pub kind: String,
    #[schema(schema_with = schema::mode)]
    pub mode: String,
    /// Parameters of the exercise type: see `Params_<type>` (e.g. `Params_gh_mobilisation`); unknown keys are ignored.
    #[schema(value_type = Object)]
    pub params: Map<String, Value>,
}

pub(super) fn parse_kind(f: &mut Fields<'_>) -> (Option<ExerciseType>, Option<Mode>) {
    let kind = f.required_str("type").and_then(|s| {
        let t = ExerciseType::parse(s);
        if t.is_none() {
            let names: Vec<_> = ExerciseType::ALL.iter().map(|t| t.as_str()).collect();
            f.problem(
                "type",
                format!("unknown exercise type `{s}`; one of {}", names.join(", ")),
            );
        }
        t
    });
    let mode = f.required_str("mode").and_then(|s| {
        let m = Mode::parse(s);
        if m.is_none() {
            let names: Vec<_> = Mode::ALL.iter().map(|m| m.as_str()).collect();
            f.problem(
                "mode",
                format!("unknown mode `{s}`; one of {}", names.join(", ")),
            );
        }
        m
    });
    (kind, mode)
}

/// Start an exercise on the session's device at once
#[utoipa::path(post, path = "/sessions/{id}/exercises", params(("id" = String, Path)),
    request_body(content = NewExerciseBody, example = json!(schema::exercise_example())),
    responses((status = 201, description = "OK", body = ExerciseView), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn start(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(session_id): Path<String>,
    JsonObject(body): JsonObject,
) -> ApiResult<(StatusCode, Json<ExerciseView>)> {
    user.require_operator("start exercises")?;
    if let Some(why) = state.recorder.stats().write_failure() {
        // An exercise that cannot be recorded is not started (issue 21).
        return Err(ApiError::Unavailable(format!(
            "{why}; exercises start again once it can (free disk space)"
        )));
    }
    let session = load_session(&state, &session_id).await?;
    if session.state != "open" {
        return Err(ApiError::Conflict(format!(
            "session `{session_id}` is {}",
            session.state
        )));
    }
    let device = device_of(&state, &session.device_id)?;
    if crate::safety_settings::current(&state.pool)
        .await?
        .require_live_connection
        && !device.is_beating(&user.login)
    {
        return Err(ApiError::Conflict(
            "this clinic requires the therapist's live connection for every exercise: open the \
             device's live view on your tablet (it keeps the deadman armed), then start again"
                .into(),
        ));
    }

    let empty = Map::new();
    let mut f = Fields::new(&body);
    let (kind, mode) = parse_kind(&mut f);
    let params = f.optional_object("params").unwrap_or(&empty);
    let mut problems = f.into_problems();
    let (Some(kind), Some(mode)) = (kind, mode) else {
        return Err(ApiError::Validation(problems));
    };
    let plan = match plan_exercise(&device.description, kind, mode, &JsonParams(params)) {
        Ok(plan) if problems.is_empty() => plan,
        Ok(_) => return Err(ApiError::Validation(problems)),
        Err(errors) => {
            problems.extend(errors.into_iter().map(FieldProblem::from));
            return Err(ApiError::Validation(problems));
        }
    };
    // The patient's prescription limits (the third of human range, device range, prescription).
    let limits = db::patients::by_id(&state.pool, &session.patient_id)
        .await?
        .ok_or_else(|| ApiError::not_found("patient", &session.patient_id))?
        .prescription_limits()?;
    check_prescription(&plan, limits.prescription())
        .map_err(|e| ApiError::Validation(vec![FieldProblem::from(e)]))?;

    let state_now = device.state();
    if state_now.as_str() != "idle" {
        return Err(ApiError::Conflict(format!(
            "device `{}` is {}; an exercise starts only from idle",
            device.id,
            state_now.as_str()
        )));
    }
    let token = device.new_token();
    {
        let mut current = device.current.lock().unwrap();
        if let Some(c) = current.as_ref() {
            return Err(ApiError::Conflict(format!(
                "exercise `{}` is already running",
                c.exercise_id
            )));
        }
        *current = Some(CurrentExercise {
            session_id: session_id.clone(),
            exercise_id: String::new(),
            token,
            plan,
            owner: user.login.clone(),
        });
    }
    let release = |device: &DeviceHandle| {
        let mut current = device.current.lock().unwrap();
        if current.as_ref().is_some_and(|c| c.token == token) {
            *current = None;
        }
    };

    let dofs: Vec<usize> = plan.recorded_dofs().to_vec();
    let layout = ChannelLayout::for_plan(&device.description, &plan);
    let params_value = Value::Object(params.clone());
    let row = match db::sessions::insert_exercise(
        &state.pool,
        NewExercise {
            session_id: &session_id,
            kind: kind.as_str(),
            mode: mode.as_str(),
            params: &params_value,
            channels: &serde_json::to_value(&layout).unwrap_or_default(),
        },
    )
    .await
    {
        Ok(row) => row,
        Err(e) => {
            release(&device);
            return Err(e.into());
        }
    };
    if let Some(c) = device
        .current
        .lock()
        .unwrap()
        .as_mut()
        .filter(|c| c.token == token)
    {
        c.exercise_id = row.id.clone();
    }
    device.register_recording(
        token,
        RecordingSpec {
            session_id: session_id.clone(),
            exercise_id: row.id.clone(),
            dofs,
            n_forces: layout.forces.len(),
            plan,
        },
    );
    if let Err(e) = device.send(Command::Start { token, plan }).await {
        release(&device);
        device.take_recording(token);
        db::sessions::set_exercise_state(&state.pool, &row.id, "aborted").await?;
        return Err(command_error(e));
    }
    device.arm_deadman_for(&user.login);
    tracing::info!(device = %device.id, exercise = %row.id, kind = kind.as_str(), mode = mode.as_str(), "exercise started");
    Ok((StatusCode::CREATED, Json(ExerciseView::from(&row))))
}

/// The device running exercise `eid` of session `sid`, or 404/409.
async fn running_exercise(
    state: &AppState,
    session_id: &str,
    exercise_id: &str,
) -> ApiResult<(Arc<DeviceHandle>, db::sessions::ExerciseRow)> {
    let session = load_session(state, session_id).await?;
    let row = db::sessions::exercise(&state.pool, session_id, exercise_id)
        .await?
        .ok_or_else(|| ApiError::not_found("exercise", exercise_id))?;
    let device = device_of(state, &session.device_id)?;
    let is_current = device
        .current
        .lock()
        .unwrap()
        .as_ref()
        .is_some_and(|c| c.exercise_id == exercise_id);
    if !is_current {
        return Err(ApiError::Conflict(format!(
            "exercise `{exercise_id}` is {}, not in progress",
            row.state
        )));
    }
    Ok((device, row))
}

/// What one exercise-control endpoint does.
struct Control {
    command: Command,
    new_state: &'static str,
    action: &'static str,
}

const PAUSE: Control = Control {
    command: Command::Pause,
    new_state: "paused",
    action: "pause exercises",
};
const RESUME: Control = Control {
    command: Command::Resume,
    new_state: "running",
    action: "resume exercises",
};
const STOP: Control = Control {
    command: Command::Stop,
    new_state: "stopping",
    action: "stop exercises",
};

async fn control(
    user: CurrentUser,
    state: AppState,
    (session_id, exercise_id): (String, String),
    what: Control,
) -> ApiResult<Json<ExerciseView>> {
    user.require_operator(what.action)?;
    let (device, _) = running_exercise(&state, &session_id, &exercise_id).await?;
    if matches!(what.command, Command::Resume) {
        resumer_may_resume(&device, &user)?;
    }
    // The loop's acknowledgement and the stored state, in the order the loop applied them.
    let _one_at_a_time = device.exercise_control.lock().await;
    device.send(what.command).await.map_err(command_error)?;
    db::sessions::set_exercise_state(&state.pool, &exercise_id, what.new_state).await?;
    let row = db::sessions::exercise(&state.pool, &session_id, &exercise_id)
        .await?
        .ok_or_else(|| ApiError::not_found("exercise", &exercise_id))?;
    let mut v = ExerciseView::from(&row);
    v.device_state = Some(device.state().as_str());
    Ok(Json(v))
}

/// An exercise held by a deadman stop (its operator's client went quiet) resumes only for
/// the login that started it: the therapist who was there, back on a live page.
fn resumer_may_resume(device: &DeviceHandle, user: &CurrentUser) -> ApiResult<()> {
    let held = device
        .protective_stop
        .lock()
        .unwrap()
        .is_some_and(|s| s.resumable);
    let owner = device
        .current
        .lock()
        .unwrap()
        .as_ref()
        .is_some_and(|c| c.owner == user.login);
    if held && !owner {
        return Err(ApiError::Conflict(
            "the exercise is held after its operator's connection was lost; only the therapist who started it can resume it (or lower the arm to rest)".into(),
        ));
    }
    Ok(())
}

type Ids = Path<(String, String)>;

/// Pause (controlled hold)
#[utoipa::path(post, path = "/sessions/{id}/exercises/{eid}/pause", params(("id" = String, Path), ("eid" = String, Path)),
    responses((status = 200, description = "OK", body = ExerciseView), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn pause(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(ids): Ids,
) -> ApiResult<Json<ExerciseView>> {
    control(user, state, ids, PAUSE).await
}

/// Resume
#[utoipa::path(post, path = "/sessions/{id}/exercises/{eid}/resume", params(("id" = String, Path), ("eid" = String, Path)),
    responses((status = 200, description = "OK", body = ExerciseView), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn resume(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(ids): Ids,
) -> ApiResult<Json<ExerciseView>> {
    control(user, state, ids, RESUME).await
}

/// Stop (controlled ramp to standstill)
#[utoipa::path(post, path = "/sessions/{id}/exercises/{eid}/stop", params(("id" = String, Path), ("eid" = String, Path)),
    responses((status = 200, description = "OK", body = ExerciseView), (status = 401), (status = 403), (status = 404), (status = 409), (status = 503)))]
pub(super) async fn stop(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(ids): Ids,
) -> ApiResult<Json<ExerciseView>> {
    control(user, state, ids, STOP).await
}
