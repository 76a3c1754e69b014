use serde::Serialize;
use sqlx::SqlitePool;

use crate::domain::{NewPatient, new_id};
use crate::time_fmt::now_rfc3339;

#[derive(Debug, Clone, Serialize, sqlx::FromRow)]
pub struct PatientRow {
    pub id: String,
    pub display_name: String,
    pub affected_side: String,
    pub birth_year: Option<i64>,
    pub sex: Option<String>,
    pub height_m: Option<f64>,
    pub mass_kg: Option<f64>,
    pub upper_arm_length_m: Option<f64>,
    pub forearm_length_m: Option<f64>,
    pub notes: Option<String>,
    pub created_at: String,
}

const COLUMNS: &str = "id, display_name, affected_side, birth_year, sex, height_m, mass_kg, \
                       upper_arm_length_m, forearm_length_m, notes, created_at";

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
