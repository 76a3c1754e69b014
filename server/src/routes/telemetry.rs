use axum::Router;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::ws::rejection::WebSocketUpgradeRejection;
use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use utoipa::IntoParams;

use super::devices::device;
use super::sessions::load_session;
use crate::auth::CurrentUser;
use crate::db;
use crate::error::{ApiError, ApiResult};
use crate::json::QueryParams;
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

/// Every recorded control-loop sample of the exercise
#[utoipa::path(get, path = "/sessions/{id}/exercises/{eid}/telemetry.csv",
    params(("id" = String, Path), ("eid" = String, Path)),
    responses(
        (status = 200, description = "CSV: t_s, ref.<dof>, pos.<dof>, force.<name>, phase, rep, then effort.<dof> and interaction.<dof> (N on _m, N·m on _rad DoFs; empty where the DoF has none) and support (0..1)", content_type = "text/csv", body = String),
        (status = 401),
        (status = 404, description = "Unknown session, or no such exercise in it"),
        (status = 410, description = "The samples were removed under the retention policy (the exercise and its metrics remain)"),
    ))]
pub(super) async fn telemetry_csv(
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
    if let Some(at) = db::retention::telemetry_pruned_at(&state.pool, &exercise_id).await? {
        let policy = crate::retention::current(&state.pool).await?;
        return Err(ApiError::Gone(format!(
            "this exercise's samples were removed on {} under the retention policy (telemetry \
             kept {}); its parameters and metrics remain in the session",
            &at[..10.min(at.len())],
            policy
                .telemetry_days
                .map_or_else(|| "for ever now".to_owned(), |d| format!("{d} days")),
        )));
    }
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

/// The query of the telemetry WebSocket.
#[derive(Debug, IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // the schema of what `telemetry_ws` reads from `QueryParams`
pub struct TelemetryQuery {
    /// samples per second, decimated from the loop's rate
    #[param(minimum = 1, maximum = 1000, default = 50)]
    pub rate_hz: Option<u32>,
}

/// Live telemetry WebSocket (a GET with the WebSocket handshake headers: Connection: Upgrade, Upgrade: websocket, Sec-WebSocket-Version: 13, Sec-WebSocket-Key); query rate_hz 1..1000, default 50. Checked in this order: login (401), device (404), rate_hz (422), then the handshake: a plain GET is a 426, a handshake without Sec-WebSocket-Key a 400.
///
/// All refusals are problem+json, unlike axum's bare-text rejections.
#[utoipa::path(get, path = "/devices/{id}/telemetry", params(("id" = String, Path), TelemetryQuery),
    responses(
        (status = 101, description = "Switching protocols: the telemetry WebSocket"),
        (status = 400, description = "A malformed WebSocket handshake (no Sec-WebSocket-Key)"),
        (status = 401),
        (status = 404, description = "Unknown device"),
        (status = 422, description = "Bad rate_hz (or a query parameter given twice)"),
        (status = 426),
    ))]
pub(super) async fn telemetry_ws(
    user: CurrentUser,
    State(state): State<AppState>,
    Path(id): Path<String>,
    query: QueryParams,
    upgrade: Result<WebSocketUpgrade, WebSocketUpgradeRejection>,
) -> ApiResult<Response> {
    let device = device(&state, &id)?.clone();
    let rate_hz = match query.get("rate_hz") {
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
    let upgrade = upgrade.map_err(|rejection| match rejection {
        WebSocketUpgradeRejection::WebSocketKeyHeaderMissing(_) => ApiError::MalformedBody(
            "a malformed WebSocket handshake: Sec-WebSocket-Key is missing".into(),
        ),
        other => ApiError::UpgradeRequired(format!(
            "this is a WebSocket endpoint: open it with a WebSocket handshake \
             (Connection: Upgrade, Upgrade: websocket, Sec-WebSocket-Version: 13) ({})",
            other.body_text()
        )),
    })?;
    let shutdown = state.shutdown.clone();
    let login = ws::SocketLogin {
        pool: state.pool.clone(),
        hash: user.login,
        role: user.role,
    };
    Ok(upgrade.on_upgrade(move |socket| ws::serve(socket, device, rate_hz, login, shutdown)))
}
