//! Safety settings an admin chooses for the clinic (`/api/v1/settings/safety`).
//!
//! `require_live_connection`: an exercise starts only for a therapist whose dashboard is
//! connected — their login's telemetry WebSocket has sent a heartbeat within the deadman's
//! timeout — so that the deadman is armed from the first tick and no exercise runs with
//! nobody watching (issue 21: one started over REST alone never armed it). Off by default
//! because the API contract lets a client drive exercises over REST alone (the acceptance
//! tests, a hospital system); a clinic whose therapists work from the dashboard turns it on.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use sqlx::SqlitePool;

use crate::db;
use crate::error::ApiError;
use crate::json::Fields;

const SETTING_KEY: &str = "safety";

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct SafetySettings {
    /// When true an exercise starts only for a therapist whose login's telemetry WebSocket sent
    /// a heartbeat within the deadman's timeout (else 409), so the deadman is armed from the
    /// first tick. Default false.
    pub require_live_connection: bool,
}

/// A change of the safety settings: any subset of them; 422 names each bad field and nothing
/// changes.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SafetyPatch {
    #[schema(value_type = bool, required = false)]
    pub require_live_connection: Option<bool>,
}

impl SafetySettings {
    /// These settings with `patch` applied; 422 naming each bad field.
    pub fn patched(self, patch: &Map<String, Value>) -> Result<Self, ApiError> {
        let mut f = Fields::new(patch);
        for key in patch.keys().filter(|k| *k != "require_live_connection") {
            f.problem(key, "is not a safety setting");
        }
        let mut next = self;
        if patch
            .get("require_live_connection")
            .is_some_and(Value::is_null)
        {
            f.problem("require_live_connection", "must be true or false");
        } else if let Some(b) = f.optional_bool("require_live_connection") {
            next.require_live_connection = b;
        }
        f.finish(Some(next))
    }
}

/// The settings in force: the stored ones, or the defaults.
pub async fn current(pool: &SqlitePool) -> sqlx::Result<SafetySettings> {
    db::settings::load_or_default(pool, SETTING_KEY).await
}

pub async fn store(pool: &SqlitePool, s: &SafetySettings, user_id: &str) -> sqlx::Result<()> {
    db::settings::store_value(pool, SETTING_KEY, s, user_id).await
}
