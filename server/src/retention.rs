//! The retention policy (issue 21): how long the audit log, full-rate telemetry and headless
//! simulations are kept, an admin setting (`/api/v1/settings/retention`), applied at start
//! and every hour in bounded batches.
//!
//! What is never removed: patients, sessions, exercises with their parameters, metrics and
//! safety events — the clinical record of what was done and measured. What is removed is
//! bulk: the 1 kHz samples under an exercise (once its days are up; off by default, since the
//! samples are what research and a disputed session go back to), audit entries past their
//! days, scratch simulations, expired logins.

use std::time::Duration;

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};
use sqlx::SqlitePool;
use time::OffsetDateTime;

use crate::db;
use crate::json::Fields;
use crate::time_fmt::format_rfc3339;

/// How often the policy is applied while the server runs.
pub const PRUNE_INTERVAL: Duration = Duration::from_secs(3600);
/// A pause between batches, so a large first prune does not hold the database for long.
const BATCH_PAUSE: Duration = Duration::from_millis(20);

/// How long each kind of record is kept, in days.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RetentionPolicy {
    /// Audit entries of authenticated users: 6 years by default (HIPAA's six years for
    /// security records, 45 CFR 164.316(b)(2); EU member states ask for similar or longer).
    #[schema(minimum = 365, maximum = 36500)]
    pub audit_days: u32,
    /// Audit entries of no authenticated user (failed logins, anonymous refusals): what a
    /// scripted client can add at will, so kept shorter: 1 to 365 days (the shortest
    /// `audit_days`).
    #[schema(minimum = 1, maximum = 365)]
    pub anonymous_audit_days: u32,
    /// Full-rate telemetry of exercises that ended this long ago; null: kept for ever.
    #[schema(minimum = 30, maximum = 36500, required = true)]
    pub telemetry_days: Option<u32>,
    /// Headless simulations (their request, metrics and samples).
    #[schema(minimum = 1, maximum = 36500)]
    pub simulation_days: u32,
}

/// Any subset of the retention policy's fields (the others are kept); 422 names each bad
/// field and nothing changes.
#[derive(Debug, Deserialize, utoipa::ToSchema)]
#[serde(deny_unknown_fields)]
pub struct RetentionPatch {
    #[schema(value_type = u32, required = false, minimum = 365, maximum = 36500)]
    pub audit_days: Option<u32>,
    #[schema(value_type = u32, required = false, minimum = 1, maximum = 365)]
    pub anonymous_audit_days: Option<u32>,
    /// null: keep telemetry for ever.
    #[schema(minimum = 30, maximum = 36500)]
    pub telemetry_days: Option<u32>,
    #[schema(value_type = u32, required = false, minimum = 1, maximum = 36500)]
    pub simulation_days: Option<u32>,
}

impl Default for RetentionPolicy {
    fn default() -> Self {
        Self {
            audit_days: 6 * 365,
            anonymous_audit_days: 90,
            telemetry_days: None,
            simulation_days: 90,
        }
    }
}

/// The longest any period may be (100 years).
const MAX_DAYS: u32 = 36_500;
/// Authenticated audit entries are kept at least a year: less would defeat the audit.
const MIN_AUDIT_DAYS: u32 = 365;
/// Telemetry is kept at least 30 days: a session is reviewed within weeks.
const MIN_TELEMETRY_DAYS: u32 = 30;

impl RetentionPolicy {
    /// The policy with `patch` applied (any subset of the fields; `telemetry_days: null`
    /// keeps telemetry for ever); 422 naming each bad field.
    pub fn patched(self, patch: &Map<String, Value>) -> Result<Self, crate::error::ApiError> {
        let mut f = Fields::new(patch);
        for key in patch.keys() {
            if !matches!(
                key.as_str(),
                "audit_days" | "anonymous_audit_days" | "telemetry_days" | "simulation_days"
            ) {
                f.problem(key, "is not a retention setting");
            }
        }
        let mut next = self;
        let days = |f: &mut Fields<'_>, key: &str, min: u32, max: u32| -> Option<u32> {
            let message = format!("must be a whole number of days from {min} to {max}");
            // Null means "for ever" for telemetry only (handled by the caller).
            if patch.get(key).is_some_and(Value::is_null) {
                f.problem(key, message);
                return None;
            }
            let x = f.optional_f64(key)?;
            if x.fract() != 0.0 || x < f64::from(min) || x > f64::from(max) {
                f.problem(key, message);
                return None;
            }
            Some(x as u32)
        };
        if let Some(d) = days(&mut f, "audit_days", MIN_AUDIT_DAYS, MAX_DAYS) {
            next.audit_days = d;
        }
        // At most the shortest `audit_days`, so anonymous entries never outlive the others.
        if let Some(d) = days(&mut f, "anonymous_audit_days", 1, MIN_AUDIT_DAYS) {
            next.anonymous_audit_days = d;
        }
        if let Some(d) = days(&mut f, "simulation_days", 1, MAX_DAYS) {
            next.simulation_days = d;
        }
        match patch.get("telemetry_days") {
            Some(Value::Null) => next.telemetry_days = None,
            Some(_) => {
                if let Some(d) = days(&mut f, "telemetry_days", MIN_TELEMETRY_DAYS, MAX_DAYS) {
                    next.telemetry_days = Some(d);
                }
            }
            None => {}
        }
        f.finish(Some(next))
    }
}

/// Its key in `settings`.
const SETTING_KEY: &str = "retention";

/// The policy in force: the stored one, or the default.
pub async fn current(pool: &SqlitePool) -> sqlx::Result<RetentionPolicy> {
    db::settings::load_or_default(pool, SETTING_KEY).await
}

pub async fn store(pool: &SqlitePool, policy: &RetentionPolicy, user_id: &str) -> sqlx::Result<()> {
    db::settings::store_value(pool, SETTING_KEY, policy, user_id).await
}

/// What one application of the policy removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, utoipa::ToSchema)]
pub struct Pruned {
    pub audit_entries: u64,
    pub anonymous_audit_entries: u64,
    pub exercises_telemetry_removed: u64,
    pub telemetry_chunks: u64,
    pub simulations: u64,
    pub expired_logins: u64,
}

impl Pruned {
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

fn days_before(now: OffsetDateTime, days: u32) -> String {
    format_rfc3339(now - time::Duration::days(i64::from(days)))
}

/// Applies `policy` as of `now`, batch by batch until nothing is left to remove.
pub async fn apply(
    pool: &SqlitePool,
    policy: &RetentionPolicy,
    now: OffsetDateTime,
) -> sqlx::Result<Pruned> {
    let mut out = Pruned::default();
    let audit_before = days_before(now, policy.audit_days);
    let anonymous_before = days_before(now, policy.anonymous_audit_days);
    for (before, anonymous_only) in [(&audit_before, false), (&anonymous_before, true)] {
        loop {
            let n = db::retention::delete_audit(pool, before, anonymous_only).await?;
            if anonymous_only {
                out.anonymous_audit_entries += n;
            } else {
                out.audit_entries += n;
            }
            if n < db::retention::BATCH as u64 {
                break;
            }
            tokio::time::sleep(BATCH_PAUSE).await;
        }
    }
    if let Some(days) = policy.telemetry_days {
        let before = days_before(now, days);
        loop {
            let (exercises, chunks) = db::retention::prune_telemetry(pool, &before).await?;
            out.exercises_telemetry_removed += exercises;
            out.telemetry_chunks += chunks;
            if exercises == 0 && chunks == 0 {
                break;
            }
            tokio::time::sleep(BATCH_PAUSE).await;
        }
    }
    let simulations_before = days_before(now, policy.simulation_days);
    loop {
        let n = db::retention::delete_simulations(pool, &simulations_before).await?;
        out.simulations += n;
        if n == 0 {
            break;
        }
        tokio::time::sleep(BATCH_PAUSE).await;
    }
    out.expired_logins = db::retention::delete_expired_logins(pool, &format_rfc3339(now)).await?;
    Ok(out)
}

/// Applies the policy in force now and notes what it removed in the audit log (by no user:
/// the server itself) and the server log.
pub async fn apply_current(pool: &SqlitePool) -> sqlx::Result<(RetentionPolicy, Pruned)> {
    let policy = current(pool).await?;
    let pruned = apply(pool, &policy, OffsetDateTime::now_utc()).await?;
    if !pruned.is_empty() {
        tracing::info!(?pruned, "retention policy applied");
        let entry = db::audit::NewEntry {
            action: "retention.applied",
            method: "-".into(),
            target: "retention".into(),
            status: 200,
            detail: serde_json::to_string(&pruned).ok(),
            ..Default::default()
        };
        db::audit::insert(pool, &entry).await?;
    }
    Ok((policy, pruned))
}

/// Applies the policy at start and every [`PRUNE_INTERVAL`] until `shutdown` turns true.
pub async fn run(pool: SqlitePool, mut shutdown: tokio::sync::watch::Receiver<bool>) {
    let mut tick = tokio::time::interval(PRUNE_INTERVAL);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = tick.tick() => {
                if let Err(e) = apply_current(&pool).await {
                    // A full disk or a busy database: the next hour tries again.
                    tracing::warn!(error = %e, "applying the retention policy failed");
                }
            }
            _ = shutdown.changed() => return,
        }
        if *shutdown.borrow() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn patch(v: Value) -> Result<RetentionPolicy, Vec<String>> {
        let Value::Object(map) = v else { panic!() };
        RetentionPolicy::default()
            .patched(&map)
            .map_err(|e| match e {
                crate::error::ApiError::Validation(p) => p.into_iter().map(|p| p.field).collect(),
                other => panic!("{other:?}"),
            })
    }

    /// An exercise with more chunks than one batch deletes: all of them go, batch by batch,
    /// and the exercise is marked once, its row kept.
    #[tokio::test]
    async fn a_long_exercise_is_pruned_batch_by_batch() {
        let dir = tempfile::tempdir().unwrap();
        let pool = db::connect(&dir.path().join("t.db")).await.unwrap();
        let old = "2020-01-01T00:00:00.000Z";
        for sql in [
            "INSERT INTO users (id, username, role, password_hash, created_at) VALUES ('u', 'u', 'admin', 'x', '2020-01-01T00:00:00.000Z')",
            "INSERT INTO patients (id, display_name, affected_side, created_at, created_by) VALUES ('p', 'P', 'left', '2020-01-01T00:00:00.000Z', 'u')",
            "INSERT INTO sessions (id, patient_id, device_id, device_model, state, created_by, started_at, ended_at) VALUES ('s', 'p', 'd', 'assiston_arm', 'closed', 'u', '2020-01-01T00:00:00.000Z', '2020-01-01T00:00:00.000Z')",
            "INSERT INTO exercises (id, session_id, seq, type, mode, params, state, channels, started_at, ended_at) VALUES ('e', 's', 1, 'elbow_flexion_extension', 'passive', '{}', 'completed', '{}', '2020-01-01T00:00:00.000Z', '2020-01-01T00:00:00.000Z')",
        ] {
            sqlx::query(sqlx::AssertSqlSafe(sql))
                .execute(&pool)
                .await
                .unwrap();
        }
        let chunks = 2 * db::retention::BATCH + 7;
        for seq in 0..chunks {
            sqlx::query("INSERT INTO telemetry_chunks (exercise_id, chunk_seq, t0_s, n_samples, data) VALUES ('e', ?, 0, 1, x'00')")
                .bind(seq)
                .execute(&pool)
                .await
                .unwrap();
        }
        let policy = RetentionPolicy {
            telemetry_days: Some(MIN_TELEMETRY_DAYS),
            ..RetentionPolicy::default()
        };
        let now = crate::time_fmt::parse_rfc3339(old).unwrap() + time::Duration::days(400);
        let pruned = apply(&pool, &policy, now).await.unwrap();
        assert_eq!(pruned.telemetry_chunks, chunks as u64);
        assert_eq!(pruned.exercises_telemetry_removed, 1);
        let left: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM telemetry_chunks")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(left, 0);
        assert!(
            db::retention::telemetry_pruned_at(&pool, "e")
                .await
                .unwrap()
                .is_some()
        );
    }

    #[test]
    fn a_patch_changes_only_what_it_names() {
        let p = patch(json!({"telemetry_days": 400})).unwrap();
        assert_eq!(p.telemetry_days, Some(400));
        assert_eq!(p.audit_days, RetentionPolicy::default().audit_days);
        let p = patch(json!({"telemetry_days": null, "anonymous_audit_days": 7})).unwrap();
        assert_eq!((p.telemetry_days, p.anonymous_audit_days), (None, 7));
        assert_eq!(patch(json!({})).unwrap(), RetentionPolicy::default());
    }

    #[test]
    fn bad_periods_are_named_and_change_nothing() {
        assert_eq!(
            patch(json!({"audit_days": 30})).unwrap_err(),
            ["audit_days"]
        );
        assert_eq!(
            patch(json!({"telemetry_days": 2.5})).unwrap_err(),
            ["telemetry_days"]
        );
        assert_eq!(
            patch(json!({"telemetry_days": 10})).unwrap_err(),
            ["telemetry_days"]
        );
        assert_eq!(
            patch(json!({"simulation_days": "x"})).unwrap_err(),
            ["simulation_days"]
        );
        assert_eq!(patch(json!({"keep": 1})).unwrap_err(), ["keep"]);
        assert_eq!(
            patch(json!({"anonymous_audit_days": 366})).unwrap_err(),
            ["anonymous_audit_days"]
        );
        // Null means "for ever" for telemetry only.
        assert_eq!(
            patch(json!({"simulation_days": null})).unwrap_err(),
            ["simulation_days"]
        );
        assert_eq!(
            patch(json!({"audit_days": null})).unwrap_err(),
            ["audit_days"]
        );
    }
}
