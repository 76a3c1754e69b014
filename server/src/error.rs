//! The one error type of the HTTP API, rendered as RFC 9457 problem+json.
//!
//! 5xx details are logged and never sent to the client.

use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// A validation failure on one request field (`params.amplitude_m`).
#[derive(Debug, Clone, PartialEq, Serialize, utoipa::ToSchema)]
pub struct FieldProblem {
    /// The request field, as a path (`params.amplitude_m`, `dofs.knee_rad`).
    pub field: String,
    pub message: String,
}

impl FieldProblem {
    pub fn new(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            message: message.into(),
        }
    }
}

impl From<exoarm_control::exercise::FieldError> for FieldProblem {
    fn from(e: exoarm_control::exercise::FieldError) -> Self {
        Self {
            field: e.field,
            message: e.message,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// 400: the body is not JSON, or not of the expected shape at all.
    #[error("{0}")]
    MalformedBody(String),
    /// 413: the body is larger than the server accepts.
    #[error("{0}")]
    PayloadTooLarge(String),
    /// 415: a body that is not `application/json` where JSON is expected.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// 426: a WebSocket endpoint called without a WebSocket handshake (`Upgrade: websocket`).
    #[error("{0}")]
    UpgradeRequired(String),
    /// 401
    #[error("authentication required")]
    Unauthenticated,
    /// 401 on login.
    #[error("wrong username or password")]
    BadCredentials,
    /// 403
    #[error("your role ({role}) may not {action}")]
    Forbidden {
        role: &'static str,
        action: &'static str,
    },
    /// 403: a state-changing request or a WebSocket handshake from another site.
    #[error("cross-origin request refused: {0}")]
    CrossOrigin(String),
    /// 404
    #[error("no {what} with id `{id}`")]
    NotFound { what: &'static str, id: String },
    /// 409
    #[error("{0}")]
    Conflict(String),
    /// 410: the resource existed and was removed (telemetry under the retention policy).
    #[error("{0}")]
    Gone(String),
    /// 422 with per-field errors.
    #[error("{} field(s) are invalid", .0.len())]
    Validation(Vec<FieldProblem>),
    /// 422 without a particular field (unreachable, unsafe).
    #[error("{0}")]
    Unprocessable(String),
    /// 414: a request target longer than [`MAX_URI_BYTES`].
    #[error("the request target is {0} bytes long; at most {MAX_URI_BYTES} are accepted")]
    UriTooLong(usize),
    /// 429: too many failed logins for this account or from this client address.
    #[error("too many failed logins; try again in {retry_after_s} s")]
    TooManyRequests { retry_after_s: u64 },
    /// 503: the device loop did not answer in time.
    #[error("{0}")]
    Unavailable(String),
    /// 500: logged, never shown.
    #[error(transparent)]
    Internal(#[from] anyhow::Error),
}

/// The longest request target (path and query) served, bytes: RFC 9110 §4.1 asks for at least
/// 8000 octets, every route of the API fits in a few hundred; anything longer is refused before
/// routing, the audit log or any handler sees it (issue 21: 60 000-character paths filled the
/// audit table).
pub const MAX_URI_BYTES: usize = 8192;

/// Middleware: refuses an over-long request target (414) at once.
pub async fn limit_uri(request: axum::extract::Request, next: axum::middleware::Next) -> Response {
    let len = request
        .uri()
        .path_and_query()
        .map_or(0, |p| p.as_str().len());
    if len > MAX_URI_BYTES {
        return ApiError::UriTooLong(len).into_response();
    }
    next.run(request).await
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        if crate::db::is_storage_full(&e) {
            // Not a bug but a state of the machine the operator can fix: say so.
            return Self::Unavailable(
                "the database cannot be written (the disk is full); free disk space and try again"
                    .into(),
            );
        }
        Self::Internal(e.into())
    }
}

impl ApiError {
    pub fn field(field: impl Into<String>, message: impl Into<String>) -> Self {
        Self::Validation(vec![FieldProblem::new(field, message)])
    }

    pub fn not_found(what: &'static str, id: impl Into<String>) -> Self {
        Self::NotFound {
            what,
            id: id.into(),
        }
    }

    pub fn status(&self) -> StatusCode {
        match self {
            Self::MalformedBody(_) => StatusCode::BAD_REQUEST,
            Self::PayloadTooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            Self::UnsupportedMediaType(_) => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Self::UpgradeRequired(_) => StatusCode::UPGRADE_REQUIRED,
            Self::Unauthenticated | Self::BadCredentials => StatusCode::UNAUTHORIZED,
            Self::Forbidden { .. } | Self::CrossOrigin(_) => StatusCode::FORBIDDEN,
            Self::NotFound { .. } => StatusCode::NOT_FOUND,
            Self::Conflict(_) => StatusCode::CONFLICT,
            Self::Gone(_) => StatusCode::GONE,
            Self::Validation(_) | Self::Unprocessable(_) => StatusCode::UNPROCESSABLE_ENTITY,
            Self::TooManyRequests { .. } => StatusCode::TOO_MANY_REQUESTS,
            Self::UriTooLong(_) => StatusCode::URI_TOO_LONG,
            Self::Unavailable(_) => StatusCode::SERVICE_UNAVAILABLE,
            Self::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    fn slug(&self) -> &'static str {
        match self {
            Self::MalformedBody(_) => "malformed-body",
            Self::PayloadTooLarge(_) => "payload-too-large",
            Self::UnsupportedMediaType(_) => "unsupported-media-type",
            Self::UpgradeRequired(_) => "upgrade-required",
            Self::Unauthenticated => "unauthenticated",
            Self::BadCredentials => "bad-credentials",
            Self::Forbidden { .. } => "forbidden",
            Self::CrossOrigin(_) => "cross-origin",
            Self::NotFound { .. } => "not-found",
            Self::Conflict(_) => "conflict",
            Self::Gone(_) => "gone",
            Self::Validation(_) => "validation",
            Self::Unprocessable(_) => "unprocessable",
            Self::TooManyRequests { .. } => "too-many-requests",
            Self::UriTooLong(_) => "uri-too-long",
            Self::Unavailable(_) => "unavailable",
            Self::Internal(_) => "internal",
        }
    }
}

/// An RFC 9457 problem: the body of every refusal (`application/problem+json`).
#[derive(Serialize, utoipa::ToSchema)]
pub(crate) struct Problem<'a> {
    #[serde(rename = "type")]
    kind: String,
    title: &'a str,
    status: u16,
    detail: String,
    /// Validation errors (422): one per bad field.
    #[serde(skip_serializing_if = "Option::is_none")]
    errors: Option<&'a [FieldProblem]>,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let status = self.status();
        let detail = match &self {
            Self::Internal(e) => {
                tracing::error!(error = ?e, "internal error");
                String::from("an internal error occurred; it has been logged")
            }
            Self::Validation(errors) => errors
                .iter()
                .map(|e| format!("{}: {}", e.field, e.message))
                .collect::<Vec<_>>()
                .join("; "),
            other => other.to_string(),
        };
        let errors = match &self {
            Self::Validation(errors) => Some(errors.as_slice()),
            _ => None,
        };
        let body = Problem {
            kind: format!("https://exoarm.dev/problems/{}", self.slug()),
            title: status.canonical_reason().unwrap_or("Error"),
            status: status.as_u16(),
            detail,
            errors,
        };
        let mut response = (status, axum::Json(body)).into_response();
        response.headers_mut().insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if let Self::TooManyRequests { retry_after_s } = self {
            response
                .headers_mut()
                .insert(header::RETRY_AFTER, HeaderValue::from(retry_after_s));
        }
        if let Self::UpgradeRequired(_) = self {
            // RFC 9110 §15.5.22: a 426 names the protocol to switch to.
            let headers = response.headers_mut();
            headers.insert(header::UPGRADE, HeaderValue::from_static("websocket"));
            headers.insert(header::CONNECTION, HeaderValue::from_static("Upgrade"));
            headers.insert(
                header::SEC_WEBSOCKET_VERSION,
                HeaderValue::from_static("13"),
            );
        }
        response
    }
}

/// Most bodies this middleware sees are short texts from axum or tower-http (`Failed to
/// deserialize ...`, `length limit exceeded`); longer ones are cut.
const MAX_BARE_DETAIL_BYTES: usize = 1024;

/// Middleware on the whole router: an error response under `/api/` that is not problem+json —
/// one axum or tower-http wrote itself (405 with its `Allow`, a rejected path, 413 of the body
/// limit, 408 of the body timeout, 503 of the response timeout) — becomes one with the same
/// status and headers, its text (if any) as the detail. Every API error is then problem+json,
/// as the contract says.
pub async fn problem_for_bare_errors(
    request: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let api = request.uri().path().starts_with("/api/");
    let response = next.run(request).await;
    let status = response.status();
    let is_problem = response
        .headers()
        .get(header::CONTENT_TYPE)
        .is_some_and(|ct| ct.as_bytes().starts_with(b"application/problem+json"));
    if !api || is_problem || !(status.is_client_error() || status.is_server_error()) {
        return response;
    }
    let (mut parts, body) = response.into_parts();
    let text = match axum::body::to_bytes(body, MAX_BARE_DETAIL_BYTES).await {
        Ok(bytes) => String::from_utf8_lossy(&bytes).trim().to_owned(),
        Err(_) => String::new(),
    };
    let detail = if text.is_empty() {
        match status {
            StatusCode::METHOD_NOT_ALLOWED => "this method is not allowed here (see Allow)".into(),
            StatusCode::NOT_FOUND => "there is no such endpoint".into(),
            s => s.canonical_reason().unwrap_or("error").to_lowercase(),
        }
    } else {
        text
    };
    let slug = status
        .canonical_reason()
        .unwrap_or("error")
        .to_lowercase()
        .replace(' ', "-");
    let body = serde_json::to_vec(&Problem {
        kind: format!("https://exoarm.dev/problems/{slug}"),
        title: status.canonical_reason().unwrap_or("Error"),
        status: status.as_u16(),
        detail,
        errors: None,
    })
    .unwrap_or_default();
    parts.headers.remove(header::CONTENT_LENGTH);
    parts.headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/problem+json"),
    );
    Response::from_parts(parts, axum::body::Body::from(body))
}

pub type ApiResult<T> = Result<T, ApiError>;
