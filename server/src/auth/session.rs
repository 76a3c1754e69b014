//! Login sessions: a 256-bit random token in the cookie, its SHA-256 in SQLite.
//! Idle timeout 30 min, absolute lifetime 12 h (OWASP ASVS 3.3).

use axum::http::HeaderMap;
use rand::RngCore;
use sha2::{Digest, Sha256};
use sqlx::SqlitePool;
use time::{Duration, OffsetDateTime};

use super::CurrentUser;
use crate::db::auth_sessions;
use crate::domain::Role;
use crate::time_fmt::parse_rfc3339;

pub const COOKIE_NAME: &str = "exoarm_session";
pub const IDLE_TIMEOUT: Duration = Duration::minutes(30);
pub const ABSOLUTE_LIFETIME: Duration = Duration::hours(12);
/// `last_seen_at` is refreshed at most this often, sparing a write per request.
const TOUCH_EVERY: Duration = Duration::seconds(60);

pub fn random_token() -> String {
    let mut bytes = [0u8; 32];
    rand::rng().fill_bytes(&mut bytes);
    hex::encode(bytes)
}

pub fn token_hash(token: &str) -> String {
    hex::encode(Sha256::digest(token.as_bytes()))
}

pub fn token_from_headers(headers: &HeaderMap) -> Option<String> {
    headers
        .get_all(axum::http::header::COOKIE)
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(';'))
        .filter_map(|kv| kv.trim().split_once('='))
        .find(|(k, _)| *k == COOKIE_NAME)
        .map(|(_, v)| v.to_owned())
        .filter(|v| v.len() == 64 && v.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// The session cookie; `secure` adds `Secure` (served over HTTPS: the browser then never
/// sends it in clear).
pub fn set_cookie(token: &str, secure: bool) -> String {
    format!(
        "{COOKIE_NAME}={token}; Path=/; HttpOnly; SameSite=Strict; Max-Age={}{}",
        ABSOLUTE_LIFETIME.whole_seconds(),
        if secure { "; Secure" } else { "" }
    )
}

pub fn clear_cookie(secure: bool) -> String {
    format!(
        "{COOKIE_NAME}=; Path=/; HttpOnly; SameSite=Strict; Max-Age=0{}",
        if secure { "; Secure" } else { "" }
    )
}

/// Creates a session for `user_id`; returns the cookie token.
pub async fn create(pool: &SqlitePool, user_id: &str) -> sqlx::Result<String> {
    let token = random_token();
    let expires = OffsetDateTime::now_utc() + ABSOLUTE_LIFETIME;
    auth_sessions::insert(pool, &token_hash(&token), user_id, expires).await?;
    Ok(token)
}

/// The user behind a token, if the session exists, is not expired or idle, and
/// the account is enabled. Expired sessions are deleted.
pub async fn authenticate(pool: &SqlitePool, token: &str) -> sqlx::Result<Option<CurrentUser>> {
    let hash = token_hash(token);
    let Some(row) = auth_sessions::lookup(pool, &hash).await? else {
        return Ok(None);
    };
    let now = OffsetDateTime::now_utc();
    let expired = parse_rfc3339(&row.expires_at).is_none_or(|t| now >= t);
    let last_seen = parse_rfc3339(&row.last_seen_at);
    let idle = last_seen.is_none_or(|t| now - t >= IDLE_TIMEOUT);
    if expired || idle || row.user.disabled {
        // Best effort: the session is refused whether or not its row can be deleted now.
        if let Err(e) = auth_sessions::delete(pool, &hash).await {
            tracing::warn!(error = %e, "could not delete an ended session");
        }
        return Ok(None);
    }
    if last_seen.is_some_and(|t| now - t >= TOUCH_EVERY) {
        // The idle refresh is a write: a full disk must not turn an authenticated request —
        // an E-STOP above all — into an error. The session stays valid until its idle limit.
        if let Err(e) = auth_sessions::touch(pool, &hash).await {
            tracing::warn!(error = %e, "could not refresh a session's idle time");
        }
    }
    let role = row.user.role();
    Ok(Some(CurrentUser {
        id: row.user.id,
        username: row.user.username,
        role,
        login: hash,
    }))
}

/// Whether the login `hash` still stands as it was (`role`): not logged out, expired, idle,
/// disabled or given another role. Read-only: long-lived connections (the telemetry
/// WebSocket) ask it every half second. A database that cannot be read says nothing new
/// (`true`): the E-STOP path must not depend on it.
pub async fn still_valid(pool: &SqlitePool, hash: &str, role: Role) -> bool {
    let row = match auth_sessions::lookup(pool, hash).await {
        Ok(row) => row,
        Err(e) => {
            tracing::warn!(error = %e, "could not re-check a login");
            return true;
        }
    };
    let Some(row) = row else { return false };
    let now = OffsetDateTime::now_utc();
    let expired = parse_rfc3339(&row.expires_at).is_none_or(|t| now >= t);
    let idle = parse_rfc3339(&row.last_seen_at).is_none_or(|t| now - t >= IDLE_TIMEOUT);
    !(expired || idle || row.user.disabled || row.user.role() != role)
}

pub async fn revoke(pool: &SqlitePool, token: &str) -> sqlx::Result<()> {
    auth_sessions::delete(pool, &token_hash(token)).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    #[test]
    fn the_session_cookie_is_found_among_others() {
        let token = random_token();
        let mut headers = HeaderMap::new();
        let cookie = format!("theme=dark; {COOKIE_NAME}={token}; x=1");
        headers.insert(
            axum::http::header::COOKIE,
            HeaderValue::from_str(&cookie).unwrap(),
        );
        assert_eq!(
            token_from_headers(&headers).as_deref(),
            Some(token.as_str())
        );
    }

    #[test]
    fn malformed_tokens_are_ignored() {
        let mut headers = HeaderMap::new();
        headers.insert(
            axum::http::header::COOKIE,
            HeaderValue::from_static("exoarm_session=' OR 1=1 --"),
        );
        assert_eq!(token_from_headers(&headers), None);
    }

    #[test]
    fn tokens_carry_256_bits_and_only_their_hash_is_stored() {
        let t = random_token();
        assert_eq!(t.len(), 64);
        assert_ne!(token_hash(&t), t);
        assert_eq!(token_hash(&t).len(), 64);
        assert!(set_cookie(&t, false).contains("HttpOnly; SameSite=Strict"));
        assert!(!set_cookie(&t, false).contains("Secure"));
        assert!(set_cookie(&t, true).ends_with("; Secure"));
        assert!(clear_cookie(true).ends_with("Max-Age=0; Secure"));
    }
}
