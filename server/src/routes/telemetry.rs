use axum::Router;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use serde::Deserialize;

use super::devices::device;
use super::sessions::load_session;
use crate::auth::CurrentUser;
use crate::db;
use crate::error::{ApiError, ApiResult};
use crate::state::AppState;
use crate::telemetry::csv::{self, ChannelLayout};
use crate::telemetry::ws;

pub fn router() -> Router<AppState> {
    Router::new()
        .route(
            "/sessions/{id}/exercises/{eid}/telemetry.csv",
            get(telemetry_csv),
        )
        .route("/devices/{id}/telemetry", get(telemetry_ws))
}

async fn telemetry_csv(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path((session_id, exercise_id)): Path<(String, String)>,
) -> ApiResult<Response> {
    load_session(&state, &session_id).await?;
    let exercise = db::sessions::exercise(&state.pool, &session_id, &exercise_id)
        .await?
        .ok_or_else(|| ApiError::not_found("exercise", &exercise_id))?;
    let layout: ChannelLayout =
        serde_json::from_str(&exercise.channels).map_err(|e| ApiError::Internal(e.into()))?;
    let chunks = db::telemetry::chunks(&state.pool, &exercise_id).await?;
    let body = csv::render(&layout, chunks.iter().map(|c| c.data.as_slice()))
        .map_err(|e| ApiError::Internal(e.into()))?;
    let disposition = format!("attachment; filename=\"{exercise_id}.csv\"");
    Ok((
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()),
            (header::CONTENT_DISPOSITION, disposition),
        ],
        body,
    )
        .into_response())
}

#[derive(Debug, Deserialize)]
struct WsQuery {
    rate_hz: Option<String>,
}

async fn telemetry_ws(
    _user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<WsQuery>,
    upgrade: WebSocketUpgrade,
) -> ApiResult<Response> {
    let device = device(&state, &id)?.clone();
    let rate_hz = match query.rate_hz.as_deref() {
        None => ws::DEFAULT_RATE_HZ,
        Some(s) => match s.parse::<u32>() {
            Ok(r) if (1..=1000).contains(&r) => r,
            _ => {
                return Err(ApiError::field(
                    "rate_hz",
                    "must be a whole number from 1 to 1000",
                ));
            }
        },
    };
    let shutdown = state.shutdown.clone();
    Ok(upgrade.on_upgrade(move |socket| ws::serve(socket, device, rate_hz, shutdown)))
}
