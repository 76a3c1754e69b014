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
//!
//! Two ranges are called "prescribed" in a clinic and the report keeps them apart:
//! * the **patient prescription** — the range of motion the therapist allows this patient per
//!   joint movement (`patients.prescription`, anatomical angles, see
//!   `exoarm_control::exercise::prescription`), read as it is now ([`ReportData::prescription`]);
//! * the **exercise reference range** — what one exercise's reference (the patient's visual
//!   target) asked for on a moved DoF over the samples its range of motion counts (the steady
//!   phase, `exoarm_control::metrics::range`), re-planned from its stored parameters
//!   ([`ExerciseRecord::prescribed_range`]; `prescribed` in the progress JSON, kept for
//!   compatibility, alias `exercise_reference_range`).

pub mod catalogue;
pub mod csv;
pub mod document;
pub mod fhir;
pub mod html;
pub mod pdf;
pub mod progress;

use std::collections::BTreeMap;

use exoarm_control::MAX_DOFS;
use exoarm_control::device::{DeviceDescription, DeviceModel};
use exoarm_control::exercise::prescription::Prescription;
use exoarm_control::exercise::{ExerciseType, Mode, PlanDetail, joint, plan_exercise};
use exoarm_control::metrics::range::reference_range;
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
    /// The joint movement (a patient prescription's key) the exercise exercises, on which DoF
    /// (`None`: GH translations only, or not re-plannable).
    pub movement: Option<MovementOnDof>,
}

/// The joint movement an exercise exercises, as a patient prescription names it, and the DoF
/// that measures it: a joint exercise's moved DoF, the elevation of `sh_rhythm` and of the arm
/// raise of `scapular_stabilisation` (what `exoarm_control::exercise::prescription` checks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MovementOnDof {
    /// The prescription key (`shoulder_flexion_extension`, ...).
    pub movement: ExerciseType,
    /// The DoF, by name.
    pub dof: &'static str,
    /// `anatomical = DoF value + offset_rad` (π/2 for the 5-DoF device's shoulder flexion,
    /// measured above the horizontal; 0 elsewhere).
    pub offset_rad: f64,
}

/// A patient-prescription limit on one DoF: the therapist's anatomical range and the same in
/// the DoF's coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PrescribedLimit {
    pub movement: ExerciseType,
    /// In the DoF's coordinates and unit (rad): anatomical − offset.
    pub min: f64,
    pub max: f64,
    /// As prescribed: anatomical, rad.
    pub min_anatomical_rad: f64,
    pub max_anatomical_rad: f64,
}

impl PrescribedLimit {
    /// Its extent, max − min.
    pub fn range(&self) -> f64 {
        self.max - self.min
    }

    /// `movement`'s limit in `prescription`, in the coordinates of the DoF that `on` names.
    pub fn of(prescription: &Prescription, on: MovementOnDof) -> Option<Self> {
        let (lo, hi) = prescription.limit(on.movement)?;
        Some(Self {
            movement: on.movement,
            min: lo - on.offset_rad,
            max: hi - on.offset_rad,
            min_anatomical_rad: lo,
            max_anatomical_rad: hi,
        })
    }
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
    /// The patient's prescription as it is now (`patients.prescription`; none without one).
    pub prescription: Prescription,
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
    // The stored prescription was validated when written; one that no longer parses is left
    // out of the report (and logged) rather than failing it.
    let prescription = patient.prescription_limits().map_or_else(
        |e| {
            tracing::warn!(patient = patient_id, error = %e, "unreadable stored prescription left out of the report");
            Prescription::NONE
        },
        |l| *l.prescription(),
    );
    let mut data = assemble(patient, period, sessions, exercises, events);
    data.prescription = prescription;
    Ok(data)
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
        prescription: Prescription::NONE,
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
    movement: Option<MovementOnDof>,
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
            movement: facts.movement,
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
    // Over the same samples as the measured range of motion (the steady phase).
    let reference = reference_range(&plan, &home, REFERENCE_RATE_HZ);
    // The movement a patient prescription limits, on the DoF that measures it.
    let movement = plan.movement_range().and_then(|(movement, _, _)| {
        let dof = match plan.detail() {
            PlanDetail::Joint(j) => j.dof,
            PlanDetail::ShRhythm(_) | PlanDetail::ScapularStabilisation(_) => *primary.first()?,
            PlanDetail::GhMobilisation(..) => return None,
        };
        Some(MovementOnDof {
            movement,
            dof: description.dofs.get(dof)?.name,
            offset_rad: joint::anatomical_offset_rad(model, movement),
        })
    });
    PlanFacts {
        movement,
        primary: primary.iter().map(|&i| description.dofs[i].name).collect(),
        prescribed: primary
            .iter()
            .filter_map(|&i| Some((description.dofs[i].name, reference[i]?)))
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

    fn row(kind: &str, mode: &str, params: &str) -> ExerciseRow {
        ExerciseRow {
            id: "exr_1".into(),
            session_id: "ses_1".into(),
            seq: 0,
            kind: kind.into(),
            mode: mode.into(),
            params: params.into(),
            state: "completed".into(),
            channels: "{}".into(),
            started_at: "2026-01-05T09:00:00Z".into(),
            ended_at: None,
            metrics: None,
        }
    }

    #[test]
    fn a_prescription_is_read_on_the_dof_that_measures_its_movement() {
        let mut p = Prescription::NONE;
        p.set(ExerciseType::ShoulderFlexionExtension, 1.2, 2.4)
            .unwrap();
        p.set(ExerciseType::ElbowFlexionExtension, 0.3, 2.0)
            .unwrap();

        // 5-DoF device: shoulder_flexion_rad is measured above the horizontal (anatomical =
        // DoF + 90°), so the prescription's 1.2..2.4 rad is 1.2 − π/2 .. 2.4 − π/2 there.
        let half_pi = core::f64::consts::FRAC_PI_2;
        let shoulder = plan_facts(
            Some(DeviceModel::Overconstrained5Dof),
            &row(
                "shoulder_flexion_extension",
                "passive",
                r#"{"center_rad": 0.35, "amplitude_rad": 0.2, "frequency_hz": 0.3, "repetitions": 2}"#,
            ),
        )
        .movement
        .expect("a joint movement");
        assert_eq!(shoulder.dof, "shoulder_flexion_rad");
        assert_eq!(shoulder.movement, ExerciseType::ShoulderFlexionExtension);
        let l = PrescribedLimit::of(&p, shoulder).unwrap();
        assert!((l.min - (1.2 - half_pi)).abs() < 1e-12 && (l.max - (2.4 - half_pi)).abs() < 1e-12);
        assert_eq!((l.min_anatomical_rad, l.max_anatomical_rad), (1.2, 2.4));
        assert!((l.range() - 1.2).abs() < 1e-12);
        // Its elbow is anatomical already.
        let elbow = plan_facts(
            Some(DeviceModel::Overconstrained5Dof),
            &row(
                "elbow_flexion_extension",
                "active",
                r#"{"center_rad": 1.9, "amplitude_rad": 0.3, "frequency_hz": 0.3, "repetitions": 2}"#,
            ),
        )
        .movement
        .unwrap();
        assert_eq!((elbow.dof, elbow.offset_rad), ("elbow_rad", 0.0));
        assert_eq!(PrescribedLimit::of(&p, elbow).unwrap().min, 0.3);
        // AssistOn-Arm SH rhythm in abduction: the frontal elevation on flexion_rad, limited by
        // shoulder_abduction_adduction (not prescribed here).
        let sh = plan_facts(
            Some(DeviceModel::AssistOnArm),
            &row(
                "sh_rhythm",
                "passive",
                r#"{"movement": "abduction", "form": "diagnostic", "amplitude_rad": 1.2, "frequency_hz": 0.18, "repetitions": 1}"#,
            ),
        )
        .movement
        .unwrap();
        assert_eq!(sh.movement, ExerciseType::ShoulderAbductionAdduction);
        assert_eq!((sh.dof, sh.offset_rad), ("flexion_rad", 0.0));
        assert!(PrescribedLimit::of(&p, sh).is_none());
        // GH mobilisation moves no joint.
        let gh = plan_facts(
            Some(DeviceModel::AssistOnArm),
            &row("gh_mobilisation", "passive", r#"{}"#),
        );
        assert!(gh.movement.is_none());
    }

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
