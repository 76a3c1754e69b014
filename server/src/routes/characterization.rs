//! `/characterization`: the digital-twin characterization (issue 5) — each experiment of
//! `exoarm_control::characterization` on demand, and the report of all of them.
//!
//! Any authenticated user may run an experiment: it is a pure computation on a simulated
//! device (no live device is touched). Experiments take up to seconds, so they run on the
//! blocking pool. The handlers know no experiment by name: the control crate's
//! [`EXPERIMENTS`] and [`characterization::run`] are the source of truth.

use axum::extract::{FromRequest, Path, Request, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use exoarm_control::characterization::{self, EXPERIMENTS, ExperimentError, ExperimentParams};
use serde_json::Value;

use crate::auth::CurrentUser;
use crate::characterization_report::{render_csv, render_html};
use crate::error::{ApiError, ApiResult};
use crate::json::{QueryParams, is_json_content_type, not_json, read_body};
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/characterization/report", get(report))
        .route("/characterization/{experiment}", post(run_one))
}

/// The parameters of a run: a JSON object, or an empty body for the defaults.
#[derive(Debug)]
pub struct ParamsBody(pub ExperimentParams);

impl<S: Send + Sync> FromRequest<S> for ParamsBody {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let (bytes, content_type) = read_body(req, state).await?;
        if bytes.iter().all(u8::is_ascii_whitespace) {
            return Ok(Self(ExperimentParams::new()));
        }
        if !content_type.as_deref().is_some_and(is_json_content_type) {
            return Err(not_json(content_type.as_deref(), false));
        }
        match serde_json::from_slice::<Value>(&bytes) {
            Ok(Value::Object(map)) => Ok(Self(map)),
            Ok(_) => Err(ApiError::MalformedBody(
                "the body must be a JSON object of parameters".into(),
            )),
            Err(e) => Err(ApiError::MalformedBody(format!(
                "the body is not valid JSON: {e}"
            ))),
        }
    }
}

/// An experiment's failure as the API reports it.
fn experiment_error(experiment: &str, e: ExperimentError) -> ApiError {
    match e {
        ExperimentError::Param(field, message) => ApiError::field(field, message),
        // Listed but not (yet) implemented by the control crate.
        ExperimentError::Unknown(_) => ApiError::not_found("experiment", experiment),
    }
}

async fn run_one(
    _user: CurrentUser,
    Path(experiment): Path<String>,
    ParamsBody(params): ParamsBody,
) -> ApiResult<Json<Value>> {
    if !EXPERIMENTS.contains(&experiment.as_str()) {
        return Err(ApiError::not_found("experiment", experiment));
    }
    let name = experiment.clone();
    let result = tokio::task::spawn_blocking(move || characterization::run(&name, &params))
        .await
        .map_err(|e| ApiError::Internal(anyhow::anyhow!("experiment {experiment}: {e}")))?
        .map_err(|e| experiment_error(&experiment, e))?;
    let value = serde_json::to_value(&result).map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(value))
}

async fn report(
    _user: CurrentUser,
    State(state): State<AppState>,
    query: QueryParams,
) -> ApiResult<Response> {
    let csv = match query.get("format") {
        None | Some("html") => false,
        Some("csv") => true,
        Some(_) => return Err(ApiError::field("format", "must be \"html\" or \"csv\"")),
    };
    let report = state.characterization.get().await?;
    let response = if csv {
        (
            [
                (header::CONTENT_TYPE, "text/csv; charset=utf-8"),
                (
                    header::CONTENT_DISPOSITION,
                    "attachment; filename=\"characterization.csv\"",
                ),
            ],
            render_csv(&report),
        )
            .into_response()
    } else {
        (
            [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
            render_html(&report),
        )
            .into_response()
    };
    Ok(response)
}
