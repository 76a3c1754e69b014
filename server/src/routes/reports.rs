//! `/patients/{id}/progress` and `/patients/{id}/report`: a patient's progress as JSON time
//! series, and the clinician report as printable HTML, PDF, CSV or a FHIR R4 Bundle — all
//! from the same stored data (`crate::patient_report`). Any role may read them.

use std::collections::HashMap;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use serde_json::Value;
use utoipa::{IntoParams, ToSchema};

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::patient_report::{self, Period, ReportData, progress::Progress};
use crate::routes::schema;
use crate::state::AppState;

pub mod progress;

pub fn router() -> Router<AppState> {
    Router::new()
        .route("/patients/{id}/progress", get(progress))
        .route("/patients/{id}/report", get(report))
}

/// The report's forms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Html,
    Pdf,
    Csv,
    Fhir,
}

impl Format {
    pub const NAMES: [&'static str; 4] = ["html", "pdf", "csv", "fhir"];

    pub fn parse(s: Option<&str>) -> ApiResult<Self> {
        match s {
            None | Some("html") => Ok(Self::Html),
            Some("pdf") => Ok(Self::Pdf),
            Some("csv") => Ok(Self::Csv),
            Some("fhir") => Ok(Self::Fhir),
            Some(_) => Err(ApiError::field(
                "format",
                "must be \"html\", \"pdf\", \"csv\" or \"fhir\"",
            )),
        }
    }
}

/// A rendered report: content type, file name (for a download), body.
#[derive(Debug)]
pub struct Rendered {
    pub content_type: &'static str,
    pub disposition: Option<String>,
    pub body: Vec<u8>,
    /// PDF pages (PDF only).
    pub pages: Option<usize>,
}

/// Renders `data` in `format` (CPU only: call it off the async runtime for large reports).
pub fn render(data: &ReportData, format: Format) -> Rendered {
    let file = |ext: &str| format!("report-{}.{ext}", data.patient.id);
    match format {
        Format::Csv => Rendered {
            content_type: "text/csv; charset=utf-8",
            disposition: Some(format!("attachment; filename=\"{}\"", file("csv"))),
            body: patient_report::csv::render(data).into_bytes(),
            pages: None,
        },
        Format::Fhir => Rendered {
            content_type: "application/fhir+json",
            disposition: Some(format!("attachment; filename=\"{}\"", file("fhir.json"))),
            body: patient_report::fhir::render(data).to_string().into_bytes(),
            pages: None,
        },
        Format::Html | Format::Pdf => {
            let progress = Progress::compute(data);
            let blocks = patient_report::document::document(data, &progress);
            let title = format!("Therapy progress report — {}", data.patient.display_name);
            if format == Format::Html {
                Rendered {
                    content_type: "text/html; charset=utf-8",
                    disposition: None,
                    body: patient_report::html::render(&blocks, &title).into_bytes(),
                    pages: None,
                }
            } else {
                let footer = format!(
                    "exoarm therapy progress report — {} — {}",
                    data.patient.display_name, data.patient.id
                );
                let pdf = patient_report::pdf::render(&blocks, &title, &footer);
                Rendered {
                    content_type: "application/pdf",
                    disposition: Some(format!("inline; filename=\"{}\"", file("pdf"))),
                    body: pdf.bytes,
                    pages: Some(pdf.pages),
                }
            }
        }
    }
}

/// The period of a progress or report: sessions starting in [from, to].
#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the schema of what `period` reads
pub struct PeriodQuery {
    /// RFC 3339 timestamp or date YYYY-MM-DD (a `to` date includes its whole day); sessions starting in [from, to]; `to` before `from` is a 422; an empty value is no bound
    #[param(schema_with = schema::period_bound)]
    pub from: Option<String>,
    /// RFC 3339 timestamp or date YYYY-MM-DD (a `to` date includes its whole day); sessions starting in [from, to]; `to` before `from` is a 422; an empty value is no bound
    #[param(schema_with = schema::period_bound)]
    pub to: Option<String>,
}

#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the schema of what `Format::parse` reads
pub struct FormatQuery {
    #[param(schema_with = report_format)]
    pub format: Option<String>,
}

/// FHIR R4 Bundle: the Patient, then one Observation per metric value per exercise (status final, category therapy, code LOINC or https://exoarm.dev/fhir/CodeSystem/exercise-metric, valueQuantity in UCUM: deg, mm, s, N, J, 1, {count}; bodySite = the DoF)
#[derive(Debug, ToSchema)]
#[allow(dead_code)] // the schema of what `patient_report::fhir::render` writes (FHIR's own shape)
pub struct FhirBundle {
    #[schema(rename = "resourceType", schema_with = schema::fhir_bundle)]
    pub resource_type: String,
    #[schema(rename = "type", schema_with = schema::fhir_collection)]
    pub kind: String,
    #[schema(value_type = String, required = false)]
    pub timestamp: Option<String>,
    pub entry: Vec<FhirEntry>,
}

#[derive(Debug, ToSchema)]
#[allow(dead_code)]
pub struct FhirEntry {
    #[schema(rename = "fullUrl", value_type = String, required = false)]
    pub full_url: Option<String>,
    /// a FHIR resource (Patient, Observation)
    #[schema(value_type = Object, required = false)]
    pub resource: Option<Value>,
}

fn period(query: &HashMap<String, String>) -> ApiResult<Period> {
    Period::parse(
        query.get("from").map(String::as_str),
        query.get("to").map(String::as_str),
    )
}

/// A patient's progress: every stored exercise metric as a time series across sessions (one series per exercise type, mode, metric and DoF) with trends (first, latest, change, least-squares slope per week, best), range of motion against the human normative range and the prescribed movement, SH ratio against the 2:1 norm, assist-as-needed support over time. Any role.
#[utoipa::path(get, path = "/patients/{id}/progress", params(("id" = String, Path), PeriodQuery),
    responses(
        (status = 200, description = "OK", body = progress::ProgressBody),
        (status = 401), (status = 404), (status = 422),
    ))]
pub(super) async fn progress(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> ApiResult<Json<progress::ProgressBody>> {
    let period = period(&query)?;
    let data = patient_report::load(&state.pool, &id, period).await?;
    let value =
        tokio::task::spawn_blocking(move || progress::body(&Progress::compute(&data), &data))
            .await
            .map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(value))
}

/// The clinician report from the same data as the progress: printable A4 HTML with inline SVG charts (default), the same content as PDF, CSV (one row per exercise with its metrics), or a FHIR R4 Bundle (type collection) of Observations (one per metric value per exercise, UCUM units). A patient without sessions gets an empty report. Any role.
#[utoipa::path(get, path = "/patients/{id}/report", params(("id" = String, Path), FormatQuery, PeriodQuery),
    responses(
        (status = 200, description = "The report", content(
            (String = "text/html"),
            (schema::ReportPdf = "application/pdf"),
            (schema::ReportCsv = "text/csv"),
            (FhirBundle = "application/fhir+json"),
        )),
        (status = 401),
        (status = 404, description = "Unknown patient"),
        (status = 422, description = "Unknown format or bad period"),
    ))]
pub(super) async fn report(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> ApiResult<Response> {
    let format = Format::parse(query.get("format").map(String::as_str))?;
    let period = period(&query)?;
    let data = patient_report::load(&state.pool, &id, period).await?;
    let rendered = tokio::task::spawn_blocking(move || render(&data, format))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?;
    let mut response = (
        [(header::CONTENT_TYPE, rendered.content_type)],
        rendered.body,
    )
        .into_response();
    if let Some(d) = rendered.disposition
        && let Ok(v) = header::HeaderValue::from_str(&d)
    {
        response
            .headers_mut()
            .insert(header::CONTENT_DISPOSITION, v);
    }
    Ok(response)
}

/// `format` of a patient report ([`Format::NAMES`], default html): beside the formats, so the
/// shared schema helpers need not import this module.
fn report_format() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
    schema::string_enum(Format::NAMES, false)
        .default(Some("html".into()))
        .into()
}
