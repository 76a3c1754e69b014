//! Same-origin checks (OWASP ASVS 4.2.2, 13.2.3): a state-changing request (POST, PUT, PATCH,
//! DELETE) and every WebSocket handshake must come from the server's own origin or from one
//! on the configured allow-list (`--allowed-origin`).
//!
//! Browsers say where a request comes from (`Sec-Fetch-Site`, `Origin`); a request carrying
//! neither is not from a browser page (curl, a hospital system, the tests) and cannot ride on
//! a victim's cookie, so it passes — the cookie is `SameSite=Strict` besides. The WebSocket
//! handshake is a GET that browsers send across origins with cookies, which is why it is
//! checked too.

use std::str::FromStr;
use std::sync::Arc;

use axum::extract::{Request, State};
use axum::http::{HeaderMap, Method, header};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::error::ApiError;

/// An origin as browsers send it: `scheme://host[:port]`, lower-case, no path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Origin(String);

impl FromStr for Origin {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim().trim_end_matches('/').to_ascii_lowercase();
        let Some((scheme, host)) = s.split_once("://") else {
            return Err(format!("`{s}`: an origin is scheme://host[:port]"));
        };
        if !matches!(scheme, "http" | "https") || host.is_empty() || host.contains('/') {
            return Err(format!(
                "`{s}`: an origin is http(s)://host[:port], no path"
            ));
        }
        Ok(Self(s))
    }
}

impl Origin {
    fn host(&self) -> &str {
        self.0.split_once("://").map_or("", |(_, h)| h)
    }
}

/// The origins besides the server's own that may send state-changing requests.
#[derive(Debug, Clone, Default)]
pub struct AllowedOrigins(pub Vec<Origin>);

fn header_str<'a>(headers: &'a HeaderMap, name: &header::HeaderName) -> Option<&'a str> {
    headers.get(name).and_then(|v| v.to_str().ok())
}

impl AllowedOrigins {
    /// `Err` with the reason if the request must be refused.
    pub fn check(&self, headers: &HeaderMap) -> Result<(), String> {
        let origin = header_str(headers, &header::ORIGIN);
        let fetch_site = headers.get("sec-fetch-site").and_then(|v| v.to_str().ok());
        if matches!(fetch_site, Some("same-origin" | "none")) {
            return Ok(());
        }
        let Some(origin) = origin else {
            return match fetch_site {
                // A browser said "cross-site" and hid the origin: refuse.
                Some(site) => Err(format!("Sec-Fetch-Site is `{site}` and no Origin is given")),
                None => Ok(()),
            };
        };
        let parsed: Origin = origin
            .parse()
            .map_err(|_| format!("Origin `{origin}` is not this server's"))?;
        let host = header_str(headers, &header::HOST).map(str::to_ascii_lowercase);
        if host.as_deref() == Some(parsed.host()) || self.0.contains(&parsed) {
            Ok(())
        } else {
            Err(format!("Origin `{origin}` is not this server's"))
        }
    }
}

fn is_websocket_handshake(headers: &HeaderMap) -> bool {
    header_str(headers, &header::UPGRADE).is_some_and(|v| v.eq_ignore_ascii_case("websocket"))
}

/// Middleware on the whole router.
pub async fn same_origin(
    State(allowed): State<Arc<AllowedOrigins>>,
    request: Request,
    next: Next,
) -> Response {
    let changes_state = !matches!(
        *request.method(),
        Method::GET | Method::HEAD | Method::OPTIONS
    );
    if (changes_state || is_websocket_handshake(request.headers()))
        && let Err(reason) = allowed.check(request.headers())
    {
        tracing::warn!(path = %request.uri().path(), %reason, "cross-origin request refused");
        return ApiError::CrossOrigin(reason).into_response();
    }
    next.run(request).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn headers(pairs: &[(&'static str, &'static str)]) -> HeaderMap {
        let mut h = HeaderMap::new();
        for (k, v) in pairs {
            h.insert(*k, HeaderValue::from_static(v));
        }
        h
    }

    #[test]
    fn own_origin_and_allow_list_pass_others_are_refused() {
        let allowed = AllowedOrigins(vec!["https://tablet.clinic.example".parse().unwrap()]);
        let own = headers(&[
            ("host", "127.0.0.1:8080"),
            ("origin", "http://127.0.0.1:8080"),
        ]);
        assert!(allowed.check(&own).is_ok());
        let listed = headers(&[
            ("host", "exo:8080"),
            ("origin", "https://tablet.clinic.example"),
        ]);
        assert!(allowed.check(&listed).is_ok());
        let evil = headers(&[("host", "exo:8080"), ("origin", "https://evil.example")]);
        assert!(allowed.check(&evil).is_err());
        let null = headers(&[("host", "exo:8080"), ("origin", "null")]);
        assert!(allowed.check(&null).is_err());
    }

    #[test]
    fn fetch_metadata_decides_when_present() {
        let allowed = AllowedOrigins::default();
        assert!(
            allowed
                .check(&headers(&[("sec-fetch-site", "same-origin")]))
                .is_ok()
        );
        assert!(
            allowed
                .check(&headers(&[("sec-fetch-site", "cross-site")]))
                .is_err()
        );
        let cross = headers(&[
            ("host", "exo:8080"),
            ("sec-fetch-site", "cross-site"),
            ("origin", "https://evil.example"),
        ]);
        assert!(allowed.check(&cross).is_err());
    }

    #[test]
    fn non_browser_clients_pass() {
        assert!(AllowedOrigins::default().check(&HeaderMap::new()).is_ok());
    }

    #[test]
    fn origins_parse_strictly() {
        assert_eq!(
            "HTTPS://Tablet.Example/".parse::<Origin>().unwrap(),
            Origin("https://tablet.example".into())
        );
        assert!("tablet.example".parse::<Origin>().is_err());
        assert!("https://tablet.example/app".parse::<Origin>().is_err());
        assert!("ftp://tablet.example".parse::<Origin>().is_err());
    }
}
