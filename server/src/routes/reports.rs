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

use crate::auth::CurrentUser;
use crate::error::{ApiError, ApiResult};
use crate::patient_report::{self, Period, ReportData, progress::Progress};
use crate::state::AppState;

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

fn period(query: &HashMap<String, String>) -> ApiResult<Period> {
    Period::parse(
        query.get("from").map(String::as_str),
        query.get("to").map(String::as_str),
    )
}

async fn progress(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> ApiResult<Json<Value>> {
    let period = period(&query)?;
    let data = patient_report::load(&state.pool, &id, period).await?;
    let value = tokio::task::spawn_blocking(move || Progress::compute(&data).to_json(&data))
        .await
        .map_err(|e| ApiError::Internal(e.into()))?;
    Ok(Json(value))
}

async fn report(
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
