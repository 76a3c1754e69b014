//! Authentication: argon2id password hashes, server-side sessions behind an
//! HttpOnly SameSite=Strict cookie, and the [`CurrentUser`] extractor that every
//! protected handler takes (deny by default: no extractor, no access).

pub mod password;
pub mod session;
pub mod throttle;

use axum::extract::FromRequestParts;
use axum::http::request::Parts;
use serde::Serialize;

use crate::domain::Role;
use crate::error::ApiError;
use crate::state::AppState;

/// The authenticated user of this request.
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
#[schema(as = User)]
pub struct CurrentUser {
    pub id: String,
    pub username: String,
    #[serde(serialize_with = "serialize_role")]
    pub role: Role,
    /// Which login session this request rides on (the SHA-256 of its token, never the token):
    /// the deadman binds an exercise to the login that started it.
    #[serde(skip)]
    pub login: String,
}

fn serialize_role<S: serde::Serializer>(role: &Role, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(role.as_str())
}

impl CurrentUser {
    /// Only administrators manage users and read the audit log.
    pub fn require_admin(&self, action: &'static str) -> Result<(), ApiError> {
        if self.role.is_admin() {
            Ok(())
        } else {
            Err(ApiError::Forbidden {
                role: self.role.as_str(),
                action,
            })
        }
    }

    /// Therapists and admins operate devices and change records; clinicians read.
    pub fn require_operator(&self, action: &'static str) -> Result<(), ApiError> {
        if self.role.can_operate() {
            Ok(())
        } else {
            Err(ApiError::Forbidden {
                role: self.role.as_str(),
                action,
            })
        }
    }
}

impl FromRequestParts<AppState> for CurrentUser {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &AppState,
    ) -> Result<Self, Self::Rejection> {
        let token = session::token_from_headers(&parts.headers).ok_or(ApiError::Unauthenticated)?;
        let user = session::authenticate(&state.pool, &token)
            .await?
            .ok_or(ApiError::Unauthenticated)?;
        if let Some(slot) = parts.extensions.get::<crate::audit::AuditSlot>() {
            slot.fill(crate::audit::Actor {
                user_id: user.id.clone(),
                username: user.username.clone(),
                role: user.role.as_str(),
            });
        }
        Ok(user)
    }
}
