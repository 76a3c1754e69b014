//! A patient's progress and the clinician report (issue 7), all computed from the same stored
//! data: every exercise's metrics as recorded with it (`exercises.metrics`, the
//! `exoarm_control::metrics::ExerciseMetrics` of the pump or of a headless run), its
//! parameters, and the safety events of the patient's sessions.
//!
//! [`load`] reads one patient's sessions in a [`Period`] ([`ReportData`]); [`progress`] turns
//! them into time series with trends (the `GET /patients/{id}/progress` JSON); [`document`]
//! lays the report out once as blocks (tables, charts) that [`html`] and [`pdf`] both render;
//! [`csv`] writes one row per exercise and [`fhir`] a FHIR R4 Bundle of Observations.
//! [`catalogue`] names every metric, its unit, its FHIR code and the normative ranges.

pub mod catalogue;
pub mod csv;
pub mod document;
pub mod fhir;
mod font_metrics;
pub mod html;
pub mod pdf;
pub mod progress;

use std::collections::BTreeMap;

use exoarm_control::MAX_DOFS;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::{ExerciseType, Mode, plan_exercise};
use serde_json::{Map, Value};
use sqlx::SqlitePool;
use time::OffsetDateTime;

use crate::db::{
    self, patients::PatientRow, safety_events::SafetyEventRow, sessions::ExerciseRow,
    sessions::SessionRow,
};
use crate::error::{ApiError, ApiResult, FieldProblem};
use crate::json::JsonParams;
use crate::time_fmt::{format_rfc3339, now_rfc3339, parse_rfc3339};

/// Sessions whose start falls in `[from, to]` (either end open).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Period {
    pub from: Option<OffsetDateTime>,
    pub to: Option<OffsetDateTime>,
}

impl Period {
    /// From the `from` and `to` query parameters: RFC 3339 timestamps, or dates `YYYY-MM-DD`
    /// (a `from` date starts at its midnight UTC, a `to` date includes its whole day).
    pub fn parse(from: Option<&str>, to: Option<&str>) -> ApiResult<Self> {
        let mut problems = Vec::new();
        let mut read = |name: &str, s: Option<&str>, end_of_day: bool| {
            let s = s.map(str::trim).filter(|s| !s.is_empty())?;
            let parsed = parse_rfc3339(s).or_else(|| {
                let format = time::macros::format_description!("[year]-[month]-[day]");
                time::Date::parse(s, &format).ok().map(|d| {
                    let t = d.midnight().assume_utc();
                    if end_of_day {
                        t + time::Duration::days(1) - time::Duration::milliseconds(1)
                    } else {
                        t
                    }
                })
            });
            if parsed.is_none() {
                problems.push(FieldProblem::new(
                    name,
                    "must be an RFC 3339 timestamp or a date YYYY-MM-DD",
                ));
            }
            parsed
        };
        let from = read("from", from, false);
        let to = read("to", to, true);
        if let (Some(a), Some(b)) = (from, to)
            && a > b
        {
            problems.push(FieldProblem::new("to", "must not be before `from`"));
        }
        if problems.is_empty() {
            Ok(Self { from, to })
        } else {
            Err(ApiError::Validation(problems))
        }
    }

    pub fn contains(&self, t: OffsetDateTime) -> bool {
        self.from.is_none_or(|f| t >= f) && self.to.is_none_or(|e| t <= e)
    }
}

/// One stored exercise with what the report derives from its plan.
#[derive(Debug, Clone)]
pub struct ExerciseRecord {
    pub row: ExerciseRow,
    pub started: OffsetDateTime,
    /// The stored metrics (an empty object when the exercise has none, e.g. refused at once).
    pub metrics: Value,
    /// DoFs the exercise moves (the plan's primary DoFs), by name.
    pub primary_dofs: Vec<&'static str>,
    /// The prescribed movement: max − min of the exercise's reference (the patient's visual
    /// target) on each primary DoF over the planned exercise, in the DoF's unit.
    pub prescribed_range: BTreeMap<&'static str, f64>,
}

impl ExerciseRecord {
    /// Exercise time, s (0 without metrics).
    pub fn duration_s(&self) -> f64 {
        self.metrics["duration_s"].as_f64().unwrap_or(0.0)
    }

    pub fn repetitions(&self) -> u64 {
        self.metrics["repetitions"].as_u64().unwrap_or(0)
    }
}

/// One stored session of the patient, in the period.
#[derive(Debug, Clone)]
pub struct SessionRecord {
    pub row: SessionRow,
    pub started: OffsetDateTime,
    pub exercises: Vec<ExerciseRecord>,
    pub safety_events: Vec<SafetyEventRow>,
}

/// Everything a report or the progress of one patient is computed from.
#[derive(Debug, Clone)]
pub struct ReportData {
    pub patient: PatientRow,
    pub period: Period,
    /// Sessions in the period, oldest first.
    pub sessions: Vec<SessionRecord>,
    /// When the data were read (RFC 3339).
    pub generated_at: String,
}

impl ReportData {
    /// Every exercise in the period, oldest first.
    pub fn exercises(&self) -> impl Iterator<Item = (&SessionRecord, &ExerciseRecord)> {
        self.sessions
            .iter()
            .flat_map(|s| s.exercises.iter().map(move |e| (s, e)))
    }

    /// The first day the period covers: `from`, else the first session's start, else now.
    pub fn origin(&self) -> OffsetDateTime {
        self.period
            .from
            .or_else(|| self.sessions.first().map(|s| s.started))
            .unwrap_or_else(|| {
                parse_rfc3339(&self.generated_at).unwrap_or(OffsetDateTime::UNIX_EPOCH)
            })
    }
}

/// Reads patient `patient_id`'s sessions in `period` (404 for an unknown patient). Sessions
/// with unreadable timestamps are left out (the server writes only RFC 3339).
pub async fn load(pool: &SqlitePool, patient_id: &str, period: Period) -> ApiResult<ReportData> {
    let patient = db::patients::by_id(pool, patient_id)
        .await?
        .ok_or_else(|| ApiError::not_found("patient", patient_id))?;
    let sessions = db::sessions::list_for_patient(pool, patient_id).await?;
    let exercises = db::sessions::exercises_for_patient(pool, patient_id).await?;
    let events = db::safety_events::for_patient(pool, patient_id).await?;
    Ok(assemble(patient, period, sessions, exercises, events))
}

/// [`load`]'s work once the rows are read (pure; also what the benchmark times).
pub fn assemble(
    patient: PatientRow,
    period: Period,
    sessions: Vec<SessionRow>,
    exercises: Vec<ExerciseRow>,
    events: Vec<SafetyEventRow>,
) -> ReportData {
    let mut by_session: BTreeMap<String, Vec<ExerciseRow>> = BTreeMap::new();
    for e in exercises {
        by_session.entry(e.session_id.clone()).or_default().push(e);
    }
    let mut events_by_session: BTreeMap<String, Vec<SafetyEventRow>> = BTreeMap::new();
    for ev in events {
        if let Some(s) = ev.session_id.clone() {
            events_by_session.entry(s).or_default().push(ev);
        }
    }
    let mut planner = Planner::default();
    let mut records: Vec<SessionRecord> = sessions
        .into_iter()
        .filter_map(|row| {
            let started = parse_rfc3339(&row.started_at)?;
            if !period.contains(started) {
                return None;
            }
            let model = DeviceModel::parse(&row.device_model);
            let exercises = by_session
                .remove(&row.id)
                .unwrap_or_default()
                .into_iter()
                .map(|e| planner.record(model, e, started))
                .collect();
            let safety_events = events_by_session.remove(&row.id).unwrap_or_default();
            Some(SessionRecord {
                row,
                started,
                exercises,
                safety_events,
            })
        })
        .collect();
    records.sort_by(|a, b| a.started.cmp(&b.started).then(a.row.id.cmp(&b.row.id)));
    ReportData {
        patient,
        period,
        sessions: records,
        generated_at: now_rfc3339(),
    }
}

/// Re-plans stored exercises to find what they moved and what they prescribed; the same
/// parameters give the same plan, so each distinct prescription is planned once.
#[derive(Default)]
struct Planner {
    cache: BTreeMap<(String, String, String, String), PlanFacts>,
}

#[derive(Debug, Clone, Default)]
struct PlanFacts {
    primary: Vec<&'static str>,
    prescribed: BTreeMap<&'static str, f64>,
}

/// Reference samples per second when measuring the prescribed movement.
const REFERENCE_RATE_HZ: f64 = 50.0;

impl Planner {
    fn record(
        &mut self,
        model: Option<DeviceModel>,
        row: ExerciseRow,
        session_started: OffsetDateTime,
    ) -> ExerciseRecord {
        let started = parse_rfc3339(&row.started_at).unwrap_or(session_started);
        let metrics = row
            .metrics
            .as_deref()
            .and_then(|m| serde_json::from_str::<Value>(m).ok())
            .filter(Value::is_object)
            .unwrap_or_else(|| Value::Object(Map::new()));
        let key = (
            model.map(|m| m.as_str()).unwrap_or("").to_owned(),
            row.kind.clone(),
            row.mode.clone(),
            row.params.clone(),
        );
        let facts = self
            .cache
            .entry(key)
            .or_insert_with(|| plan_facts(model, &row))
            .clone();
        let primary_dofs = if facts.primary.is_empty() {
            // Not re-plannable (unknown model or parameters): every DoF with a tracking error.
            metrics["rms_error"]
                .as_object()
                .map(|o| o.keys().filter_map(|k| static_dof_name(k)).collect())
                .unwrap_or_default()
        } else {
            facts.primary
        };
        ExerciseRecord {
            row,
            started,
            metrics,
            primary_dofs,
            prescribed_range: facts.prescribed,
        }
    }
}

/// A DoF name with a static lifetime (every DoF of either model), if `name` is one.
fn static_dof_name(name: &str) -> Option<&'static str> {
    DeviceModel::ALL
        .iter()
        .flat_map(|&m| DeviceDescription::for_model(m).dofs.iter())
        .map(|d| d.name)
        .find(|n| *n == name)
}

fn plan_facts(model: Option<DeviceModel>, row: &ExerciseRow) -> PlanFacts {
    let (Some(model), Some(kind), Some(mode)) = (
        model,
        ExerciseType::parse(&row.kind),
        Mode::parse(&row.mode),
    ) else {
        return PlanFacts::default();
    };
    let Ok(Value::Object(params)) = serde_json::from_str::<Value>(&row.params) else {
        return PlanFacts::default();
    };
    let description = DeviceDescription::for_model(model);
    let Ok(plan) = plan_exercise(&description, kind, mode, &JsonParams(&params)) else {
        return PlanFacts::default();
    };
    let primary = plan.primary_dofs();
    let mut home = [0.0; MAX_DOFS];
    for (h, v) in home.iter_mut().zip(description.home) {
        *h = *v;
    }
    let mut lo = [f64::INFINITY; MAX_DOFS];
    let mut hi = [f64::NEG_INFINITY; MAX_DOFS];
    let n = (plan.expected_duration_s() * REFERENCE_RATE_HZ).ceil() as usize;
    for k in 0..=n.min(200_000) {
        let mut position = home;
        let mut velocity = [0.0; MAX_DOFS];
        plan.target(
            k as f64 / REFERENCE_RATE_HZ,
            &home,
            &mut position,
            &mut velocity,
        );
        for &i in primary {
            lo[i] = lo[i].min(position[i]);
            hi[i] = hi[i].max(position[i]);
        }
    }
    PlanFacts {
        primary: primary.iter().map(|&i| description.dofs[i].name).collect(),
        prescribed: primary
            .iter()
            .filter(|&&i| hi[i] >= lo[i])
            .map(|&i| (description.dofs[i].name, hi[i] - lo[i]))
            .collect(),
    }
}

/// `t` as RFC 3339 (the API's only time format).
pub fn rfc3339(t: OffsetDateTime) -> String {
    format_rfc3339(t)
}

/// `t`'s date, `YYYY-MM-DD`.
pub fn date(t: OffsetDateTime) -> String {
    let d = t.date();
    format!("{:04}-{:02}-{:02}", d.year(), u8::from(d.month()), d.day())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn periods_take_timestamps_or_whole_days() {
        let p = Period::parse(Some("2026-10-01"), Some("2026-10-31")).unwrap();
        assert!(p.contains(parse_rfc3339("2026-10-01T00:00:00Z").unwrap()));
        assert!(p.contains(parse_rfc3339("2026-10-31T23:59:59Z").unwrap()));
        assert!(!p.contains(parse_rfc3339("2026-11-01T00:00:00Z").unwrap()));
        assert!(!p.contains(parse_rfc3339("2026-09-30T23:59:59Z").unwrap()));
        let open = Period::parse(None, Some("")).unwrap();
        assert_eq!(open, Period::default());
        let Err(ApiError::Validation(e)) = Period::parse(Some("yesterday"), Some("2026-01-01"))
        else {
            panic!("a bad date is a validation error")
        };
        assert_eq!(e[0].field, "from");
        assert!(Period::parse(Some("2026-02-01"), Some("2026-01-01")).is_err());
    }
}
