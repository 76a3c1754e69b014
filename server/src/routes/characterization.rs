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
use utoipa::{IntoParams, ToSchema};

use crate::auth::CurrentUser;
use crate::characterization_report::{render_csv, render_html};
use crate::error::{ApiError, ApiResult};
use crate::json::{QueryParams, is_json_content_type, not_json, read_body};
use crate::routes::schema;
use crate::state::AppState;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/characterization/report", get(report))
        .route("/characterization/{experiment}", post(run_one))
}

// The schema of what `run_one` answers: `characterization::run`'s result as serde writes it
// (the control crate's types carry no schema).

/// An experiment's results table and raw data.
#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct CharacterizationResult {
    #[schema(schema_with = schema::experiment)]
    pub experiment: String,
    pub rows: Vec<CharacterizationRow>,
    pub data: CharacterizationData,
}

/// One figure: the thesis's and the twin's.
#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct CharacterizationRow {
    pub name: String,
    pub unit: String,
    /// the published figure (null where the thesis has none, e.g. a rerun with other parameters)
    #[schema(required = true)]
    pub thesis: Option<f64>,
    pub twin: f64,
    /// twin / thesis
    #[schema(required = true)]
    pub ratio: Option<f64>,
    /// our best controller's figure on the same twin, where the experiment has one
    #[schema(value_type = f64, required = false)]
    pub improved: Option<f64>,
}

#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct CharacterizationData {
    /// the parameters used, defaults filled in
    #[schema(value_type = Object)]
    pub params: Value,
    pub plots: Vec<Plot>,
}

#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct Plot {
    pub title: String,
    #[schema(schema_with = schema::plot_kind)]
    pub kind: String,
    pub series: Vec<PlotSeries>,
}

#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct PlotSeries {
    pub name: String,
    pub x_unit: String,
    pub y_unit: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

/// Parameters of the experiment (SI units, the unit in each name); missing keys take the thesis's set-up. An empty body means all defaults. Each experiment takes its own keys (the result's data.params lists them, defaults filled in): an unknown key or a value out of range is a 422 naming it.
#[derive(Debug, ToSchema)]
#[schema(value_type = Object)]
#[allow(dead_code)]
pub struct ExperimentParamsBody(Value);

#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Path)]
#[allow(dead_code)]
pub struct ExperimentPath {
    #[param(schema_with = schema::experiment)]
    pub experiment: String,
}

#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)]
pub struct ReportQuery {
    #[param(schema_with = schema::html_or_csv)]
    pub format: Option<String>,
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

/// Run a digital-twin characterization experiment on the simulated device: results table (thesis figure, twin figure, ratio, improved controller) and raw data
#[utoipa::path(post, path = "/characterization/{experiment}", params(ExperimentPath),
    request_body(content = Option<ExperimentParamsBody>),
    responses((status = 200, description = "OK", body = CharacterizationResult), (status = 401), (status = 404)))]
pub(super) async fn run_one(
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

/// Every experiment with its defaults: a printable HTML page with inline SVG plots, or CSV (one line per table row). An experiment that fails is shown with its error.
#[utoipa::path(get, path = "/characterization/report", params(ReportQuery),
    responses(
        (status = 200, description = "The report", content(
            (String = "text/html"),
            (String = "text/csv"),
        )),
        (status = 401),
        (status = 422, description = "Unknown format (or a query parameter given twice)"),
        (status = 503, description = "The experiments did not finish within the response timeout (60 s)"),
    ))]
pub(super) async fn report(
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
