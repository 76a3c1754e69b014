//! The audit trail: every API request that reads or writes patient data, commands a device,
//! administers users or is refused (401/403/429) leaves one row in `audit_log` with the user,
//! the time, the method and path, the status and the client address.
//!
//! How the user reaches the log: [`record`] (a middleware on the API router) puts an empty
//! [`AuditSlot`] into the request; the login extractor (`auth::CurrentUser`) fills it when it
//! authenticates; after the handler answers, the middleware reads the slot and writes the row.
//! Logins and logouts are written by their handlers, which know the account name.
//!
//! Never logged: bodies, headers, query strings (a token could only ever travel in the cookie,
//! but a query string is the client's to fill), passwords.

use std::net::SocketAddr;
use std::sync::{Arc, Mutex};

use axum::extract::{ConnectInfo, Request, State};
use axum::http::{Method, StatusCode};
use axum::middleware::Next;
use axum::response::Response;

mod refusal_limit;

use crate::db::{self, audit::NewEntry};
use crate::state::AppState;
pub use refusal_limit::{MAX_ANONYMOUS_REFUSALS_PER_MINUTE, RefusalAuditLimit};

/// Who made a request, as the audit log records it. Plain data, so that the audit names no
/// type of `auth` (which fills the slot): the two modules do not import each other.
#[derive(Debug, Clone)]
pub struct Actor {
    pub user_id: String,
    pub username: String,
    pub role: &'static str,
}

/// Where the request's authenticated user is left for the audit middleware.
#[derive(Debug, Clone, Default)]
pub struct AuditSlot(Arc<Mutex<Option<Actor>>>);

impl AuditSlot {
    pub fn fill(&self, actor: Actor) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(actor);
    }

    fn take(&self) -> Option<Actor> {
        self.0.lock().unwrap_or_else(|p| p.into_inner()).take()
    }
}

/// The client's address as the listener saw it.
pub fn client_of(extensions: &axum::http::Extensions) -> Option<SocketAddr> {
    extensions.get::<ConnectInfo<SocketAddr>>().map(|c| c.0)
}

/// The client's IP address, if the listener recorded one (an extractor that never fails).
#[derive(Debug, Clone, Copy)]
pub struct ClientAddr(pub Option<std::net::IpAddr>);

impl<S: Send + Sync> axum::extract::FromRequestParts<S> for ClientAddr {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(
        parts: &mut axum::http::request::Parts,
        _state: &S,
    ) -> Result<Self, Self::Rejection> {
        Ok(Self(client_of(&parts.extensions).map(|a| a.ip())))
    }
}

/// What a request was, for the log; `None` for requests the log does not need (device
/// descriptions, kinematics, the OpenAPI document, health) when they succeed.
pub fn classify(method: &Method, path: &str, status: StatusCode) -> Option<&'static str> {
    let path = path.strip_prefix("/api/v1").unwrap_or(path);
    if matches!(path, "/auth/login" | "/auth/logout") {
        return None;
    }
    match status.as_u16() {
        401 | 403 => return Some("access.denied"),
        429 => return Some("access.throttled"),
        _ => {}
    }
    let segments: Vec<&str> = path.trim_matches('/').split('/').collect();
    let get = *method == Method::GET;
    let post = *method == Method::POST;
    let action = match segments.as_slice() {
        ["users", ..] => "user.admin",
        ["audit", ..] => "audit.read",
        ["settings", ..] if get => "settings.read",
        ["settings", ..] => "settings.admin",
        ["devices", _, "estop" | "reset"] if post => "device.command",
        ["sessions"] if post => "device.command",
        ["sessions", _, "close"] if post => "device.command",
        ["sessions", _, "exercises", ..] if post => "device.command",
        ["devices", _, "telemetry"] if get => "telemetry.watch",
        ["patients", ..] | ["sessions", ..] if get => "patient.read",
        ["patients", ..] => "patient.write",
        ["simulations"] if post => "simulation.run",
        ["simulations", ..] if get => "simulation.read",
        _ if status.is_server_error() => "server.error",
        _ => return None,
    };
    Some(action)
}

/// Writes one entry; a failure is logged, never turned into a failed request (the request
/// has already been served).
pub async fn write(state: &AppState, entry: NewEntry) {
    if let Err(e) = db::audit::insert(&state.pool, &entry).await {
        tracing::error!(error = %e, action = entry.action, "writing the audit log failed");
    }
}

/// An audit row names at most this much of a request's path, bytes (an id-bearing path of the
/// API is under 200): an anonymous client cannot make rows large.
pub const MAX_TARGET_BYTES: usize = 256;

fn truncate_target(target: &mut String) {
    if target.len() > MAX_TARGET_BYTES {
        let mut end = MAX_TARGET_BYTES;
        while !target.is_char_boundary(end) {
            end -= 1;
        }
        target.truncate(end);
        target.push('…');
    }
}

/// Middleware on the API router: see the module documentation.
pub async fn record(State(state): State<AppState>, mut request: Request, next: Next) -> Response {
    let method = request.method().clone();
    let path = request.uri().path().to_owned();
    let client = client_of(request.extensions()).map(|a| a.ip().to_string());
    let slot = AuditSlot::default();
    request.extensions_mut().insert(slot.clone());
    let response = next.run(request).await;
    let status = response.status();
    if let Some(action) = classify(&method, &path, status) {
        let user = slot.take();
        if user.is_none()
            && action == "access.denied"
            && !state
                .refusal_audit
                .allow(client.as_deref(), std::time::Instant::now())
        {
            tracing::debug!(client = ?client, "anonymous refusal over the audit budget: not recorded");
            return response;
        }
        let mut target = if path.starts_with("/api/v1") {
            path
        } else {
            format!("/api/v1{path}")
        };
        truncate_target(&mut target);
        write(
            &state,
            NewEntry {
                user_id: user.as_ref().map(|u| u.user_id.clone()),
                username: user.as_ref().map(|u| u.username.clone()),
                role: user.as_ref().map(|u| u.role),
                action,
                method: method.to_string(),
                target,
                status: status.as_u16(),
                client,
                detail: None,
            },
        )
        .await;
    }
    response
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(method: Method, path: &str, status: u16) -> Option<&'static str> {
        classify(&method, path, StatusCode::from_u16(status).unwrap())
    }

    #[test]
    fn patient_data_device_commands_and_denials_are_classified() {
        assert_eq!(
            c(Method::GET, "/patients/p1/report", 200),
            Some("patient.read")
        );
        assert_eq!(c(Method::PATCH, "/patients/p1", 200), Some("patient.write"));
        assert_eq!(c(Method::POST, "/patients", 422), Some("patient.write"));
        assert_eq!(
            c(Method::GET, "/sessions/s1/exercises/e1/telemetry.csv", 200),
            Some("patient.read")
        );
        assert_eq!(
            c(Method::POST, "/devices/d1/estop", 200),
            Some("device.command")
        );
        assert_eq!(
            c(Method::POST, "/sessions/s1/exercises/e1/stop", 200),
            Some("device.command")
        );
        assert_eq!(c(Method::POST, "/sessions", 201), Some("device.command"));
        assert_eq!(
            c(Method::GET, "/api/v1/devices/d1/telemetry", 101),
            Some("telemetry.watch")
        );
        assert_eq!(c(Method::GET, "/devices", 403), Some("access.denied"));
        assert_eq!(c(Method::GET, "/devices", 401), Some("access.denied"));
        assert_eq!(c(Method::POST, "/users", 201), Some("user.admin"));
        assert_eq!(c(Method::GET, "/audit", 200), Some("audit.read"));
    }

    #[test]
    fn plain_reads_of_device_descriptions_and_logins_are_not_logged_here() {
        assert_eq!(c(Method::GET, "/devices", 200), None);
        assert_eq!(c(Method::POST, "/kinematics/rrp3/inverse", 200), None);
        assert_eq!(c(Method::POST, "/auth/login", 401), None);
        assert_eq!(c(Method::GET, "/openapi.json", 200), None);
        assert_eq!(c(Method::GET, "/devices", 500), Some("server.error"));
    }
}
