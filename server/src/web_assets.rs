//! The dashboard (`/web`), embedded at compile time so the binary serves it from anywhere.
//!
//! For work on the dashboard, `EXOARM_WEB_DIR=web` serves the files from disk
//! instead, so an edit shows on reload without rebuilding.

use axum::extract::Path;
use axum::http::{HeaderValue, StatusCode, header};
use axum::response::{IntoResponse, Response};
use include_dir::{Dir, include_dir};

static WEB: Dir<'static> = include_dir!("$CARGO_MANIFEST_DIR/../web");

fn content_type(path: &str) -> &'static str {
    match path.rsplit('.').next().unwrap_or("") {
        "html" => "text/html; charset=utf-8",
        "js" | "mjs" => "text/javascript; charset=utf-8",
        "css" => "text/css; charset=utf-8",
        "svg" => "image/svg+xml",
        "png" => "image/png",
        "json" => "application/json",
        "txt" | "md" => "text/plain; charset=utf-8",
        "woff2" => "font/woff2",
        _ => "application/octet-stream",
    }
}

fn read(path: &str) -> Option<Vec<u8>> {
    match std::env::var_os("EXOARM_WEB_DIR") {
        Some(dir) => std::fs::read(std::path::Path::new(&dir).join(path)).ok(),
        None => WEB.get_file(path).map(|f| f.contents().to_vec()),
    }
}

fn serve(path: &str) -> Response {
    match read(path) {
        Some(bytes) => {
            let mut r = bytes.into_response();
            let headers = r.headers_mut();
            headers.insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static(content_type(path)),
            );
            headers.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-cache"));
            r
        }
        None => (StatusCode::NOT_FOUND, "not found").into_response(),
    }
}

pub async fn index() -> Response {
    serve("index.html")
}

pub async fn asset(Path(path): Path<String>) -> Response {
    if path.split('/').any(|seg| seg == ".." || seg.is_empty()) {
        return (StatusCode::NOT_FOUND, "not found").into_response();
    }
    serve(&path)
}
