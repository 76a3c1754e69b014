//! HTTP API: one `Router` per resource, merged under `/api/v1`.
//!
//! API boundary: everything a client may rely on is in `shared/docs/api-contract.md`
//! and described by `GET /api/v1/openapi.json` ([`openapi`]).

mod auth;
mod characterization;
mod devices;
mod exercise_catalog;
mod exercises;
mod health;
mod kinematics;
pub mod openapi;
mod patients;
pub mod reports;
mod sessions;
mod simulations;
mod telemetry;

use axum::Router;
use axum::http::{HeaderName, HeaderValue, header};
use axum::routing::get;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::set_header::SetResponseHeaderLayer;
use tower_http::trace::TraceLayer;

use crate::state::AppState;
use crate::web_assets;

/// Request bodies above this are refused (413) before a handler runs.
const MAX_BODY_BYTES: usize = 256 * 1024;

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
        .merge(openapi::router());
    let header = |name: HeaderName, value: &'static str| {
        SetResponseHeaderLayer::if_not_present(name, HeaderValue::from_static(value))
    };
    Router::new()
        .merge(health::router())
        .nest("/api/v1", api)
        .route("/", get(web_assets::index))
        .route("/{*path}", get(web_assets::asset))
        .layer(RequestBodyLimitLayer::new(MAX_BODY_BYTES))
        .layer(header(header::CONTENT_SECURITY_POLICY, CSP))
        .layer(header(header::X_CONTENT_TYPE_OPTIONS, "nosniff"))
        .layer(header(header::REFERRER_POLICY, "no-referrer"))
        .layer(header(header::X_FRAME_OPTIONS, "DENY"))
        .layer(TraceLayer::new_for_http())
        .with_state(state)
}
