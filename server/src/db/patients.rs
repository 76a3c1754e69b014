use serde::{Serialize, Serializer};
use sqlx::SqlitePool;

use crate::domain::{NewPatient, PatientPatch, PrescriptionLimits, new_id};
use crate::time_fmt::now_rfc3339;

/// A patient.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, utoipa::ToSchema)]
#[schema(as = Patient)]
pub struct PatientRow {
    pub id: String,
    pub display_name: String,
    #[schema(schema_with = crate::routes::schema::affected_side)]
    pub affected_side: String,
    pub birth_year: Option<i64>,
    pub sex: Option<String>,
    pub height_m: Option<f64>,
    pub mass_kg: Option<f64>,
    pub upper_arm_length_m: Option<f64>,
    pub forearm_length_m: Option<f64>,
    pub notes: Option<String>,
    pub created_at: String,
    /// The stored prescription (`patients.prescription`: JSON text in the contract's format,
    /// NULL without limits); served as a JSON object, `{}` without limits.
    #[serde(serialize_with = "prescription_object")]
    #[schema(value_type = crate::routes::schema::PrescriptionSchema, required = true)]
    pub prescription: Option<String>,
    /// last edit (RFC 3339); null if never edited
    #[schema(required = true)]
    pub updated_at: Option<String>,
}

impl PatientRow {
    /// The patient's prescription limits (none when the column is NULL); `Err` only if the
    /// stored text is not what the server writes.
    pub fn prescription_limits(&self) -> anyhow::Result<PrescriptionLimits> {
        PrescriptionLimits::from_stored(self.prescription.as_deref()).map_err(anyhow::Error::msg)
    }
}

fn prescription_object<S: Serializer>(text: &Option<String>, s: S) -> Result<S::Ok, S::Error> {
    let value = text
        .as_deref()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(t).ok())
        .filter(serde_json::Value::is_object)
        .unwrap_or_else(|| serde_json::json!({}));
    value.serialize(s)
}

const COLUMNS: &str = "id, display_name, affected_side, birth_year, sex, height_m, mass_kg, \
                       upper_arm_length_m, forearm_length_m, notes, created_at, prescription, \
                       updated_at";

pub async fn insert(
    pool: &SqlitePool,
    p: &NewPatient,
    created_by: &str,
) -> sqlx::Result<PatientRow> {
    let id = new_id("pat");
    sqlx::query(
        "INSERT INTO patients (id, display_name, affected_side, birth_year, sex, height_m, mass_kg, \
         upper_arm_length_m, forearm_length_m, notes, created_at, created_by) \
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(id.clone())
    .bind(p.display_name.as_str().to_owned())
    .bind(p.affected_side.as_str())
    .bind(p.birth_year)
    .bind(p.sex)
    .bind(p.height_m)
    .bind(p.mass_kg)
    .bind(p.upper_arm_length_m)
    .bind(p.forearm_length_m)
    .bind(p.notes.clone())
    .bind(now_rfc3339())
    .bind(created_by.to_owned())
    .execute(pool)
    .await?;
    by_id(pool, &id).await?.ok_or(sqlx::Error::RowNotFound)
}

pub async fn by_id(pool: &SqlitePool, id: &str) -> sqlx::Result<Option<PatientRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM patients WHERE id = ?"
    )))
    .bind(id.to_owned())
    .fetch_optional(pool)
    .await
}

pub async fn list(pool: &SqlitePool) -> sqlx::Result<Vec<PatientRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT {COLUMNS} FROM patients ORDER BY display_name COLLATE NOCASE, id"
    )))
    .fetch_all(pool)
    .await
}

/// Applies `patch` to patient `id` in one statement (each column either set or kept, so two
/// patches of different fields cannot undo each other) and sets `updated_at`; `None` if there
/// is no such patient. An empty patch changes nothing (not even `updated_at`).
pub async fn update(
    pool: &SqlitePool,
    id: &str,
    patch: &PatientPatch,
) -> sqlx::Result<Option<PatientRow>> {
    if patch.is_empty() {
        return by_id(pool, id).await;
    }
    let result = sqlx::query(
        "UPDATE patients SET \
         display_name = CASE WHEN ? THEN ? ELSE display_name END, \
         affected_side = CASE WHEN ? THEN ? ELSE affected_side END, \
         birth_year = CASE WHEN ? THEN ? ELSE birth_year END, \
         sex = CASE WHEN ? THEN ? ELSE sex END, \
         height_m = CASE WHEN ? THEN ? ELSE height_m END, \
         mass_kg = CASE WHEN ? THEN ? ELSE mass_kg END, \
         upper_arm_length_m = CASE WHEN ? THEN ? ELSE upper_arm_length_m END, \
         forearm_length_m = CASE WHEN ? THEN ? ELSE forearm_length_m END, \
         notes = CASE WHEN ? THEN ? ELSE notes END, \
         prescription = CASE WHEN ? THEN ? ELSE prescription END, \
         updated_at = ? \
         WHERE id = ?",
    )
    .bind(patch.display_name.is_some())
    .bind(patch.display_name.as_ref().map(|n| n.as_str().to_owned()))
    .bind(patch.affected_side.is_some())
    .bind(patch.affected_side.map(|s| s.as_str()))
    .bind(patch.birth_year.is_some())
    .bind(patch.birth_year.flatten())
    .bind(patch.sex.is_some())
    .bind(patch.sex.flatten())
    .bind(patch.height_m.is_some())
    .bind(patch.height_m.flatten())
    .bind(patch.mass_kg.is_some())
    .bind(patch.mass_kg.flatten())
    .bind(patch.upper_arm_length_m.is_some())
    .bind(patch.upper_arm_length_m.flatten())
    .bind(patch.forearm_length_m.is_some())
    .bind(patch.forearm_length_m.flatten())
    .bind(patch.notes.is_some())
    .bind(patch.notes.clone().flatten())
    .bind(patch.prescription.is_some())
    .bind(patch.prescription.and_then(|p| p.to_stored()))
    .bind(now_rfc3339())
    .bind(id.to_owned())
    .execute(pool)
    .await?;
    if result.rows_affected() == 0 {
        return Ok(None);
    }
    by_id(pool, id).await
}

/// One session of a patient's history with its exercises summed up.
#[derive(Debug, Clone, Serialize, sqlx::FromRow, utoipa::ToSchema)]
#[schema(as = PatientSession)]
pub struct SessionSummaryRow {
    pub id: String,
    pub device_id: String,
    pub device_model: String,
    #[schema(schema_with = crate::routes::schema::session_state)]
    pub state: String,
    pub started_at: String,
    #[schema(required = true)]
    pub ended_at: Option<String>,
    /// Exercises run in the session (any end state; starts the device refused are left out).
    pub exercise_count: i64,
    /// The distinct exercise types, in the order they were first run.
    #[sqlx(try_from = "String")]
    #[schema(value_type = Vec<String>)]
    pub exercise_types: ExerciseTypes,
    /// Sum of the exercises' `metrics.duration_s` (first to last sample; as the report's
    /// therapy dose), minutes; an exercise still running counts 0.
    pub exercise_minutes: f64,
}

/// The comma-separated `type`s of a session's exercises, as the query returns them, as a
/// list of distinct types in first-run order.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
#[serde(transparent)]
pub struct ExerciseTypes(pub Vec<String>);

impl From<String> for ExerciseTypes {
    fn from(s: String) -> Self {
        let mut out: Vec<String> = Vec::new();
        for t in s.split(',').filter(|t| !t.is_empty()) {
            if !out.iter().any(|x| x == t) {
                out.push(t.to_owned());
            }
        }
        Self(out)
    }
}

/// SQL condition: the exercise ran, i.e. it is not one the device refused at the start
/// (`aborted` without metrics, no telemetry: e.g. the arm not yet back at home).
fn ran_exercise(prefix: &str) -> String {
    format!("NOT ({prefix}state = 'aborted' AND {prefix}metrics IS NULL)")
}

/// The patient's sessions, newest first, each with its exercise count, types and minutes
/// (one query: the aggregates are computed by SQLite, not per session). Ordered by the time
/// `julianday` reads from `started_at`, not by its text: RFC 3339 with a variable number of
/// fraction digits (`…:05.5Z`, `…:05.52Z`) does not sort as text; then by insertion.
pub async fn session_history(
    pool: &SqlitePool,
    patient_id: &str,
) -> sqlx::Result<Vec<SessionSummaryRow>> {
    sqlx::query_as(sqlx::AssertSqlSafe(format!(
        "SELECT s.id, s.device_id, s.device_model, s.state, s.started_at, s.ended_at, \
         COUNT(e.id) AS exercise_count, \
         COALESCE((SELECT GROUP_CONCAT(t.type) FROM \
                   (SELECT type FROM exercises WHERE session_id = s.id AND {RAN} ORDER BY seq) AS t), '') \
             AS exercise_types, \
         COALESCE(SUM(json_extract(e.metrics, '$.duration_s')), 0.0) / 60.0 AS exercise_minutes \
         FROM sessions s LEFT JOIN exercises e ON e.session_id = s.id AND {RAN_E} \
         WHERE s.patient_id = ? \
         GROUP BY s.id \
         ORDER BY julianday(s.started_at) DESC, s.rowid DESC",
        RAN = ran_exercise(""),
        RAN_E = ran_exercise("e."),
    )))
    .bind(patient_id.to_owned())
    .fetch_all(pool)
    .await
}
