//! The body of `GET /patients/{id}/progress`, built from [`Progress`] and its [`ReportData`]
//! (see `patient_report::progress` for what the series and trends mean). The fields are in
//! alphabetical order: the order in which they have always been sent.

use std::collections::BTreeMap;

use exoarm_control::exercise::prescription::{Prescription, movement_label};
use serde::Serialize;
use serde_json::Value;
use utoipa::ToSchema;

use crate::patient_report::catalogue::{self, SH_RATIO_NORM, normative};
use crate::patient_report::progress::{PRESCRIPTION_SOURCE, Progress, Series, Trend};
use crate::patient_report::{PrescribedLimit, ReportData, SessionRecord, rfc3339};
use crate::routes::schema;

/// A patient's progress: every stored exercise metric as a time series across sessions, with
/// trends, range of motion against the norms, SH ratio, assist-as-needed support, dose and
/// safety events.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = Progress)]
pub struct ProgressBody {
    pub assistance: Assistance,
    pub dose: Dose,
    pub generated_at: String,
    pub patient: ProgressPatient,
    pub period: ProgressPeriod,
    pub range_of_motion: Vec<RangeOfMotion>,
    pub safety_events: SafetyEvents,
    pub series: Vec<ProgressSeries>,
    pub sessions: Vec<ProgressSession>,
    pub sh_ratio: ShRatio,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ProgressPatient {
    pub affected_side: String,
    pub display_name: String,
    pub id: String,
    /// the patient's current prescription as stored (anatomical rad per movement); absent without one
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = schema::PrescriptionSchema)]
    pub prescription: Option<BTreeMap<&'static str, Anatomical>>,
}

/// Anatomical limits, rad.
#[derive(Debug, Clone, Copy, Serialize, ToSchema)]
pub struct Anatomical {
    pub max_rad: f64,
    pub min_rad: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ProgressPeriod {
    #[schema(required = true)]
    pub first_session_at: Option<String>,
    #[schema(required = true)]
    pub from: Option<String>,
    #[schema(required = true)]
    pub last_session_at: Option<String>,
    #[schema(required = true)]
    pub to: Option<String>,
}

/// Therapy dose in the period.
#[derive(Debug, Serialize, ToSchema)]
pub struct Dose {
    pub exercise_minutes: f64,
    pub exercises: usize,
    pub repetitions: u64,
    pub sessions: usize,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct TrendPoint {
    pub at: String,
    pub value: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct TrendBody {
    /// best point for the direction (null for neutral metrics)
    #[schema(required = true)]
    pub best: Option<TrendPoint>,
    /// latest − first
    pub change: f64,
    pub first: TrendPoint,
    pub latest: TrendPoint,
    /// latest ÷ (prescription max − min); only in a series with a prescription
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latest_of_prescription: Option<Option<f64>>,
    pub n: usize,
    /// least-squares slope of value on time, per week (null below two distinct times)
    #[schema(required = true)]
    pub slope_per_week: Option<f64>,
}

impl From<&Trend> for TrendBody {
    fn from(t: &Trend) -> Self {
        let point = |(at, value): (time::OffsetDateTime, f64)| TrendPoint {
            at: rfc3339(at),
            value,
        };
        Self {
            best: t.best.map(point),
            change: t.change,
            first: point(t.first),
            latest: point(t.latest),
            latest_of_prescription: None,
            n: t.n,
            slope_per_week: t.slope_per_week,
        }
    }
}

/// range_of_motion only, present only when the patient has a prescription for the movement the DoF measures (a joint exercise's moved DoF; the elevation of sh_rhythm and scapular_stabilisation): the patient's current prescription in the DoF's coordinates and unit (anatomical − 90° for the 5-DoF device's shoulder_flexion_rad), the anatomical limits as prescribed
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = PrescribedLimit)]
pub struct Limit {
    pub anatomical: Anatomical,
    pub label: &'static str,
    pub max: f64,
    pub min: f64,
    pub movement: &'static str,
    pub range: f64,
    pub source: &'static str,
    pub unit: String,
}

impl Limit {
    fn of(l: &PrescribedLimit, unit: &str) -> Self {
        Self {
            anatomical: Anatomical {
                max_rad: l.max_anatomical_rad,
                min_rad: l.min_anatomical_rad,
            },
            label: movement_label(l.movement),
            max: l.max,
            min: l.min,
            movement: l.movement.as_str(),
            range: l.range(),
            source: PRESCRIPTION_SOURCE,
            unit: unit.to_owned(),
        }
    }
}

/// One metric of one exercise type and mode (and DoF) over time.
#[derive(Debug, Serialize, ToSchema)]
#[schema(as = ProgressSeries)]
pub struct ProgressSeries {
    /// which way is better; target: closest to `target`
    #[schema(schema_with = schema::metric_direction, required = true)]
    pub direction: Option<&'static str>,
    /// the DoF of a per-DoF metric (range_of_motion, rms_error, max_abs_error, smoothness_sparc)
    #[schema(required = true)]
    pub dof: Option<String>,
    pub exercise_type: String,
    #[schema(schema_with = schema::metric)]
    pub metric: &'static str,
    pub mode: String,
    pub points: Vec<SeriesPoint>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prescription: Option<Limit>,
    /// the DoF is one the exercise moves (its primary DoFs), or the metric is not per DoF
    pub primary: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = f64)]
    pub target: Option<f64>,
    /// with the series' prescription also latest_of_prescription = latest ÷ (prescription max − min)
    #[schema(required = true)]
    pub trend: Option<TrendBody>,
    /// SI unit of the values: rad, m, s, N, J, 1 (ratio) or count
    pub unit: &'static str,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SeriesPoint {
    pub at: String,
    pub exercise_id: String,
    /// range_of_motion only: the range of the exercise's reference (the patient's target) on that DoF, over the same samples as the range of motion (the steady phase)
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = f64)]
    pub exercise_reference_range: Option<f64>,
    /// range_of_motion only: the range of the exercise's reference on that DoF (alias of exercise_reference_range, kept for compatibility)
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(value_type = f64)]
    pub prescribed: Option<f64>,
    pub session_id: String,
    pub value: f64,
}

impl From<&Series> for ProgressSeries {
    fn from(s: &Series) -> Self {
        let unit = s.unit();
        let mut trend = s.trend.as_ref().map(TrendBody::from);
        let prescription = s.prescription.as_ref().map(|l| Limit::of(l, unit));
        if prescription.is_some()
            && let Some(t) = &mut trend
        {
            t.latest_of_prescription = Some(s.latest_of_prescription());
        }
        Self {
            direction: s.metric.direction.as_str(),
            dof: s.dof.clone(),
            exercise_type: s.exercise_type.clone(),
            metric: s.metric.name,
            mode: s.mode.clone(),
            points: s
                .points
                .iter()
                .map(|p| SeriesPoint {
                    at: rfc3339(p.at),
                    exercise_id: p.exercise_id.clone(),
                    exercise_reference_range: p.prescribed,
                    prescribed: p.prescribed,
                    session_id: p.session_id.clone(),
                    value: p.value,
                })
                .collect(),
            prescription,
            primary: s.primary,
            target: match s.metric.direction {
                catalogue::Direction::Target(t) => Some(t),
                _ => None,
            },
            trend,
            unit,
        }
    }
}

/// The range of motion of one exercise type, mode and moved DoF against the norms.
#[derive(Debug, Serialize, ToSchema)]
pub struct RangeOfMotion {
    #[schema(required = true)]
    pub best: Option<f64>,
    pub dof: String,
    pub exercise_type: String,
    pub first: f64,
    pub latest: f64,
    #[schema(required = true)]
    pub latest_exercise_reference_range: Option<f64>,
    #[schema(required = true)]
    pub latest_of_exercise_reference_range: Option<f64>,
    #[schema(required = true)]
    pub latest_of_normative: Option<f64>,
    #[schema(required = true)]
    pub latest_of_prescribed: Option<f64>,
    /// latest ÷ (prescription max − min); with prescription only
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latest_of_prescription: Option<Option<f64>>,
    #[schema(required = true)]
    pub latest_prescribed: Option<f64>,
    pub mode: String,
    /// human range of the movement (device-facts Tables 4.1/4.2), DoF coordinates, SI
    #[schema(required = true)]
    pub normative: Option<NormativeRange>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prescription: Option<Limit>,
    #[schema(required = true)]
    pub slope_per_week: Option<f64>,
    pub unit: &'static str,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct NormativeRange {
    pub max: f64,
    pub min: f64,
    pub movement: &'static str,
    pub range: f64,
    pub source: &'static str,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ShRatio {
    pub norm: f64,
    pub series: Vec<ShSeries>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ShSeries {
    pub exercise_type: String,
    #[schema(required = true)]
    pub first_deviation: Option<f64>,
    #[schema(required = true)]
    pub latest_deviation: Option<f64>,
    pub mode: String,
    pub points: Vec<ShPoint>,
    #[schema(required = true)]
    pub trend: Option<TrendBody>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ShPoint {
    pub at: String,
    pub exercise_id: String,
    pub value: f64,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct Assistance {
    pub points: Vec<AssistancePoint>,
    pub trends: Vec<AssistanceTrend>,
}

/// The support of one active-assisted exercise.
#[derive(Debug, Serialize, ToSchema)]
pub struct AssistancePoint {
    pub at: String,
    pub exercise_id: String,
    pub exercise_type: String,
    /// its metrics' final_assistance
    #[schema(value_type = Option<f64>, required = true)]
    pub r#final: Value,
    /// its metrics' mean_assistance
    #[schema(value_type = Option<f64>, required = true)]
    pub mean: Value,
    pub mode: String,
    pub session_id: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct AssistanceTrend {
    pub exercise_type: String,
    pub mode: String,
    #[schema(required = true)]
    pub trend: Option<TrendBody>,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct SafetyEvents {
    pub by_kind: BTreeMap<String, u64>,
    pub total: u64,
}

/// One session of the period.
#[derive(Debug, Serialize, ToSchema)]
pub struct ProgressSession {
    pub device_id: String,
    pub device_model: String,
    #[schema(required = true)]
    pub ended_at: Option<String>,
    pub exercise_minutes: f64,
    pub exercises: Vec<ProgressSessionExercise>,
    pub id: String,
    pub repetitions: u64,
    /// how many
    pub safety_events: usize,
    pub started_at: String,
    pub state: String,
}

#[derive(Debug, Serialize, ToSchema)]
pub struct ProgressSessionExercise {
    pub id: String,
    pub mode: String,
    pub started_at: String,
    pub state: String,
    #[serde(rename = "type")]
    pub kind: String,
}

impl From<&SessionRecord> for ProgressSession {
    fn from(s: &SessionRecord) -> Self {
        Self {
            device_id: s.row.device_id.clone(),
            device_model: s.row.device_model.clone(),
            ended_at: s.row.ended_at.clone(),
            exercise_minutes: s.exercises.iter().map(|e| e.duration_s()).sum::<f64>() / 60.0,
            exercises: s
                .exercises
                .iter()
                .map(|e| ProgressSessionExercise {
                    id: e.row.id.clone(),
                    mode: e.row.mode.clone(),
                    started_at: e.row.started_at.clone(),
                    state: e.row.state.clone(),
                    kind: e.row.kind.clone(),
                })
                .collect(),
            id: s.row.id.clone(),
            repetitions: s.exercises.iter().map(|e| e.repetitions()).sum(),
            safety_events: s.safety_events.len(),
            started_at: s.row.started_at.clone(),
            state: s.row.state.clone(),
        }
    }
}

fn prescription_by_movement(p: &Prescription) -> BTreeMap<&'static str, Anatomical> {
    p.iter()
        .map(|(m, lo, hi)| {
            (
                m.as_str(),
                Anatomical {
                    max_rad: hi,
                    min_rad: lo,
                },
            )
        })
        .collect()
}

/// The progress body of `progress` over `data`.
pub fn body(progress: &Progress, data: &ReportData) -> ProgressBody {
    let p = &data.patient;
    let range_of_motion = progress
        .range_of_motion()
        .iter()
        .map(|r| {
            let unit = catalogue::dof_unit(&r.dof);
            let prescription = r.prescription.as_ref().map(|l| Limit::of(l, unit));
            RangeOfMotion {
                best: r.trend.best.map(|b| b.1),
                dof: r.dof.clone(),
                exercise_type: r.exercise_type.clone(),
                first: r.trend.first.1,
                latest: r.trend.latest.1,
                latest_exercise_reference_range: r.latest_prescribed,
                latest_of_exercise_reference_range: r.latest_of_prescribed(),
                latest_of_normative: r.latest_of_normative(),
                latest_of_prescribed: r.latest_of_prescribed(),
                latest_of_prescription: prescription.is_some().then(|| r.latest_of_prescription()),
                latest_prescribed: r.latest_prescribed,
                mode: r.mode.clone(),
                normative: normative(&r.dof).map(|n| NormativeRange {
                    max: n.max,
                    min: n.min,
                    movement: n.movement,
                    range: n.range(),
                    source: catalogue::NORMATIVE_SOURCE,
                }),
                prescription,
                slope_per_week: r.trend.slope_per_week,
                unit,
            }
        })
        .collect();
    let sh = progress
        .of("sh_ratio")
        .map(|s| {
            let t = s.trend.as_ref();
            ShSeries {
                exercise_type: s.exercise_type.clone(),
                first_deviation: t.map(|t| t.first.1 - SH_RATIO_NORM),
                latest_deviation: t.map(|t| t.latest.1 - SH_RATIO_NORM),
                mode: s.mode.clone(),
                points: s
                    .points
                    .iter()
                    .map(|p| ShPoint {
                        at: rfc3339(p.at),
                        exercise_id: p.exercise_id.clone(),
                        value: p.value,
                    })
                    .collect(),
                trend: t.map(TrendBody::from),
            }
        })
        .collect();
    let points = data
        .exercises()
        .filter(|(_, e)| {
            e.metrics["mean_assistance"].is_number() && e.row.mode == "active_assisted"
        })
        .map(|(s, e)| AssistancePoint {
            at: rfc3339(e.started),
            exercise_id: e.row.id.clone(),
            exercise_type: e.row.kind.clone(),
            r#final: e.metrics["final_assistance"].clone(),
            mean: e.metrics["mean_assistance"].clone(),
            mode: e.row.mode.clone(),
            session_id: s.row.id.clone(),
        })
        .collect();
    let trends = progress
        .of("mean_assistance")
        .filter(|s| s.mode == "active_assisted")
        .map(|s| AssistanceTrend {
            exercise_type: s.exercise_type.clone(),
            mode: s.mode.clone(),
            trend: s.trend.as_ref().map(TrendBody::from),
        })
        .collect();
    ProgressBody {
        assistance: Assistance { points, trends },
        dose: Dose {
            exercise_minutes: progress.dose.exercise_minutes,
            exercises: progress.dose.exercises,
            repetitions: progress.dose.repetitions,
            sessions: progress.dose.sessions,
        },
        generated_at: data.generated_at.clone(),
        patient: ProgressPatient {
            affected_side: p.affected_side.clone(),
            display_name: p.display_name.clone(),
            id: p.id.clone(),
            prescription: (!data.prescription.is_empty())
                .then(|| prescription_by_movement(&data.prescription)),
        },
        period: ProgressPeriod {
            first_session_at: data.sessions.first().map(|s| rfc3339(s.started)),
            from: data.period.from.map(rfc3339),
            last_session_at: data.sessions.last().map(|s| rfc3339(s.started)),
            to: data.period.to.map(rfc3339),
        },
        range_of_motion,
        safety_events: SafetyEvents {
            by_kind: progress.safety_by_kind.clone(),
            total: progress.safety_total,
        },
        series: progress.series.iter().map(ProgressSeries::from).collect(),
        sessions: data.sessions.iter().map(ProgressSession::from).collect(),
        sh_ratio: ShRatio {
            norm: SH_RATIO_NORM,
            series: sh,
        },
    }
}
