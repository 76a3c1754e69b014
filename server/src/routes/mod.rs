//! HTTP API: one `Router` per resource, merged under `/api/v1`.
//!
//! API boundary: everything a client may rely on is in `shared/docs/api-contract.md`
//! and described by `GET /api/v1/openapi.json` ([`openapi`]).

mod auth;
mod characterization;
pub(crate) mod devices;
mod exercise_catalog;
mod exercises;
mod health;
mod kinematics;
pub mod openapi;
pub(crate) use openapi::schema;
mod patients;
pub mod reports;
mod sessions;
mod settings;
mod simulations;
mod telemetry;
mod users;

use axum::Router;
use axum::http::{HeaderName, HeaderValue, header};
use axum::routing::get;
use std::time::Duration;

use axum::http::StatusCode;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::set_header::SetResponseHeaderLayer;
use tower_http::timeout::{RequestBodyTimeoutLayer, TimeoutLayer};
use tower_http::trace::TraceLayer;

use crate::state::AppState;
use crate::web_assets;

/// Request bodies above this are refused (413) before a handler runs.
const MAX_BODY_BYTES: usize = 256 * 1024;
/// A request body must have arrived within this (a slow client cannot hold a worker).
const BODY_TIMEOUT: Duration = Duration::from_secs(10);
/// A handler must have answered within this (503). The slowest legitimate request is the
/// first `GET /characterization/report`, which runs every experiment (a few seconds on the
/// reference machine); a WebSocket answers its upgrade at once and then lives on.
const RESPONSE_TIMEOUT: Duration = Duration::from_secs(60);

const CSP: &str = "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; \
                   img-src 'self' data:; connect-src 'self'; frame-ancestors 'none'; \
                   base-uri 'none'; form-action 'self'";

pub fn router(state: AppState) -> Router {
    let api = Router::new()
        .merge(auth::router())
        .merge(devices::router())
        .merge(patients::router())
        .merge(reports::router())
        .merge(sessions::router())
        .merge(exercises::router())
        .merge(telemetry::router())
        .merge(kinematics::router())
        .merge(simulations::router())
        .merge(characterization::router())
        .merge(users::router())
        .merge(settings::router())
        .merge(openapi::router())
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            crate::audit::record,
        ));
    let header = |name: HeaderName, value: &'static str| {
        SetResponseHeaderLayer::if_not_present(name, HeaderValue::from_static(value))
    };
    Router::new()
        .merge(health::router())
        .nest("/api/v1", api)
        .route("/", get(web_assets::index))
        .route("/{*path}", get(web_assets::asset))
        .layer(axum::middleware::from_fn_with_state(
            state.clone(),
            crate::origin::same_origin,
        ))
        .layer(RequestBodyLimitLayer::new(MAX_BODY_BYTES))
        .layer(RequestBodyTimeoutLayer::new(BODY_TIMEOUT))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            RESPONSE_TIMEOUT,
        ))
        // Outside the limits and timeouts, so that their refusals are problem+json too.
        .layer(axum::middleware::from_fn(
            crate::error::problem_for_bare_errors,
        ))
        .layer(header(header::CONTENT_SECURITY_POLICY, CSP))
        .layer(header(header::X_CONTENT_TYPE_OPTIONS, "nosniff"))
        .layer(header(header::REFERRER_POLICY, "no-referrer"))
        .layer(header(header::X_FRAME_OPTIONS, "DENY"))
        .layer(axum::middleware::from_fn(crate::error::limit_uri))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}
