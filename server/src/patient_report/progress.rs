//! Time series of every metric across sessions, with trends: the `GET /patients/{id}/progress`
//! JSON, and what the report's tables and charts show.
//!
//! One series per exercise type, mode, metric and DoF (`dof` is `null` for metrics of the whole
//! exercise): the modes stay apart because the same movement means something else with and
//! without the device's help (active range of motion against assisted range of motion). Each
//! point is one exercise, at its start. Values are SI, the unit in `unit`.
//!
//! Trend: `first` and `latest` point, `change` = latest − first, `slope_per_week` = the
//! least-squares slope of value on time in weeks (`null` below two distinct times), `best` =
//! the best point for the metric's `direction` (`higher`, `lower`, or `target`: closest to the
//! metric's `target`; `null` for neutral metrics).
//!
//! Range of motion carries two "prescribed" ranges (see the [module docs](super)): each point's
//! `prescribed` (alias `exercise_reference_range`) is what that exercise's reference asked for;
//! the series' `prescription` is the patient's prescription (the therapist's limits of the
//! movement, as they are now) on the DoF that measures the movement — joint exercises on their
//! moved DoF, `sh_rhythm` (and the arm raise of `scapular_stabilisation`) on the elevation —
//! in the DoF's coordinates (`anatomical` as prescribed), and the trend's
//! `latest_of_prescription` = latest ÷ (max − min). Without a prescription for the movement
//! these fields are absent.

use std::collections::BTreeMap;

use time::OffsetDateTime;

use super::catalogue::{Direction, METRICS, Metric, normative};
use super::{ExerciseRecord, MovementOnDof, PrescribedLimit, ReportData, SessionRecord};

/// Where the patient prescription in the progress and the report comes from.
pub const PRESCRIPTION_SOURCE: &str =
    "patient record: the therapist's current prescription (anatomical limits)";

/// One value of a series: one exercise.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    pub at: OffsetDateTime,
    pub session_id: String,
    pub exercise_id: String,
    pub value: f64,
    /// For range of motion: the movement the exercise prescribed on that DoF (same unit).
    pub prescribed: Option<f64>,
}

/// Derived trend of a series (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Trend {
    pub n: usize,
    pub first: (OffsetDateTime, f64),
    pub latest: (OffsetDateTime, f64),
    pub change: f64,
    pub slope_per_week: Option<f64>,
    pub best: Option<(OffsetDateTime, f64)>,
}

impl Trend {
    /// The trend of `points` (in time order) for `direction`; `None` without points.
    pub fn of(points: &[Point], direction: Direction) -> Option<Trend> {
        let first = points.first()?;
        let latest = points.last()?;
        let weeks = |p: &Point| (p.at - first.at).as_seconds_f64() / (7.0 * 86_400.0);
        let n = points.len() as f64;
        let mean_t = points.iter().map(weeks).sum::<f64>() / n;
        let mean_v = points.iter().map(|p| p.value).sum::<f64>() / n;
        let (mut stt, mut stv) = (0.0, 0.0);
        for p in points {
            let dt = weeks(p) - mean_t;
            stt += dt * dt;
            stv += dt * (p.value - mean_v);
        }
        // Below a second of spread the times are one instant.
        let slope_per_week =
            (points.len() >= 2 && stt > (1.0 / 604_800.0f64).powi(2) * n).then(|| stv / stt);
        let best = match direction {
            Direction::Neutral => None,
            d => points
                .iter()
                .fold(None::<&Point>, |best, p| match best {
                    Some(b) if !d.better(p.value, b.value) => Some(b),
                    _ => Some(p),
                })
                .map(|p| (p.at, p.value)),
        };
        Some(Trend {
            n: points.len(),
            first: (first.at, first.value),
            latest: (latest.at, latest.value),
            change: latest.value - first.value,
            slope_per_week,
            best,
        })
    }
}

/// One metric of one exercise type and mode (and DoF) over time.
#[derive(Debug, Clone)]
pub struct Series {
    pub exercise_type: String,
    pub mode: String,
    pub metric: &'static Metric,
    pub dof: Option<String>,
    /// Whether `dof` is one the exercise type moves (its primary DoFs), or the metric is
    /// not per DoF.
    pub primary: bool,
    pub points: Vec<Point>,
    pub trend: Option<Trend>,
    /// Range of motion only: the patient's prescription of the movement this DoF measures
    /// (`None` without one, or when the series mixes movements).
    pub prescription: Option<PrescribedLimit>,
}

impl Series {
    /// Latest value as a share of the patient-prescription range.
    pub fn latest_of_prescription(&self) -> Option<f64> {
        let range = self.prescription?.range();
        let latest = self.trend.as_ref()?.latest.1;
        (range > 0.0).then(|| latest / range)
    }

    pub fn unit(&self) -> &'static str {
        self.metric.unit_for(self.dof.as_deref())
    }
}

/// Therapy dose in the period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Dose {
    pub sessions: usize,
    pub exercises: usize,
    /// Exercise time (sum of the exercises' durations), minutes.
    pub exercise_minutes: f64,
    pub repetitions: u64,
}

/// Range of motion of one exercise type, mode and moved DoF against the norms.
#[derive(Debug, Clone)]
pub struct RomSummary {
    pub exercise_type: String,
    pub mode: String,
    pub dof: String,
    pub trend: Trend,
    /// Prescribed movement of the latest exercise (the range of its reference), SI.
    pub latest_prescribed: Option<f64>,
    /// The patient's prescription of the movement, in the DoF's coordinates.
    pub prescription: Option<PrescribedLimit>,
}

impl RomSummary {
    /// Latest range as a share of the human normative range (`None` without a norm).
    pub fn latest_of_normative(&self) -> Option<f64> {
        normative(&self.dof).map(|n| self.trend.latest.1 / n.range())
    }

    pub fn latest_of_prescribed(&self) -> Option<f64> {
        self.latest_prescribed
            .filter(|p| *p > 0.0)
            .map(|p| self.trend.latest.1 / p)
    }

    /// Latest range as a share of the patient-prescription range.
    pub fn latest_of_prescription(&self) -> Option<f64> {
        self.prescription
            .map(|p| p.range())
            .filter(|r| *r > 0.0)
            .map(|r| self.trend.latest.1 / r)
    }
}

/// What `GET /progress` returns and the report shows.
#[derive(Debug, Clone)]
pub struct Progress {
    pub dose: Dose,
    pub series: Vec<Series>,
    pub safety_by_kind: BTreeMap<String, u64>,
    pub safety_total: u64,
}

type Key = (String, String, &'static str, Option<String>);

/// What one series collects: whether its DoF is primary, its points, and (range of motion)
/// the movements its exercises exercise on that DoF.
type Group = (bool, Vec<Point>, Vec<MovementOnDof>);

impl Progress {
    pub fn compute(data: &ReportData) -> Progress {
        let mut dose = Dose {
            sessions: data.sessions.len(),
            ..Dose::default()
        };
        let mut grouped: BTreeMap<Key, Group> = BTreeMap::new();
        // Primary DoFs seen per exercise type and mode (the union over its prescriptions).
        for (session, exercise) in data.exercises() {
            dose.exercises += 1;
            dose.exercise_minutes += exercise.duration_s() / 60.0;
            dose.repetitions += exercise.repetitions();
            for metric in &METRICS {
                for (dof, value) in metric.values(&exercise.metrics) {
                    let key = (
                        exercise.row.kind.clone(),
                        exercise.row.mode.clone(),
                        metric.name,
                        dof.map(str::to_owned),
                    );
                    let primary = dof.is_none_or(|d| exercise.primary_dofs.contains(&d));
                    let prescribed = (metric.name == "range_of_motion")
                        .then(|| dof.and_then(|d| exercise.prescribed_range.get(d).copied()))
                        .flatten();
                    let entry = grouped
                        .entry(key)
                        .or_insert((false, Vec::new(), Vec::new()));
                    entry.0 |= primary;
                    entry.1.push(point(session, exercise, value, prescribed));
                    if metric.name == "range_of_motion"
                        && let Some(m) = exercise.movement.filter(|m| dof == Some(m.dof))
                        && !entry.2.contains(&m)
                    {
                        entry.2.push(m);
                    }
                }
            }
        }
        let mut series: Vec<Series> = grouped
            .into_iter()
            .map(
                |((exercise_type, mode, name, dof), (primary, mut points, movements))| {
                    points.sort_by_key(|p| p.at);
                    let metric = METRICS
                        .iter()
                        .find(|m| m.name == name)
                        .unwrap_or(&METRICS[0]);
                    let trend = Trend::of(&points, metric.direction);
                    // One movement on the DoF across the series, else no single prescription.
                    let prescription = match movements.as_slice() {
                        [m] => PrescribedLimit::of(&data.prescription, *m),
                        _ => None,
                    };
                    Series {
                        exercise_type,
                        mode,
                        metric,
                        dof,
                        primary,
                        points,
                        trend,
                        prescription,
                    }
                },
            )
            .collect();
        // Report order: by metric as catalogued, then type, mode, DoF.
        let rank = |m: &Metric| METRICS.iter().position(|x| x.name == m.name).unwrap_or(0);
        series.sort_by(|a, b| {
            (rank(a.metric), &a.exercise_type, &a.mode, &a.dof).cmp(&(
                rank(b.metric),
                &b.exercise_type,
                &b.mode,
                &b.dof,
            ))
        });
        let mut safety_by_kind = BTreeMap::new();
        let mut safety_total = 0;
        for s in &data.sessions {
            for ev in &s.safety_events {
                *safety_by_kind.entry(ev.kind.clone()).or_insert(0) += 1;
                safety_total += 1;
            }
        }
        Progress {
            dose,
            series,
            safety_by_kind,
            safety_total,
        }
    }

    /// The series of `metric` (primary DoFs only, where per DoF).
    pub fn of<'a>(&'a self, metric: &'a str) -> impl Iterator<Item = &'a Series> + 'a {
        self.series
            .iter()
            .filter(move |s| s.metric.name == metric && s.primary && !s.points.is_empty())
    }

    /// Range of motion of every moved DoF.
    pub fn range_of_motion(&self) -> Vec<RomSummary> {
        self.of("range_of_motion")
            .filter_map(|s| {
                Some(RomSummary {
                    exercise_type: s.exercise_type.clone(),
                    mode: s.mode.clone(),
                    dof: s.dof.clone()?,
                    trend: s.trend.clone()?,
                    latest_prescribed: s.points.last().and_then(|p| p.prescribed),
                    prescription: s.prescription,
                })
            })
            .collect()
    }
}

fn point(
    session: &SessionRecord,
    exercise: &ExerciseRecord,
    value: f64,
    prescribed: Option<f64>,
) -> Point {
    Point {
        at: exercise.started,
        session_id: session.row.id.clone(),
        exercise_id: exercise.row.id.clone(),
        value,
        prescribed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(day: i64, value: f64) -> Point {
        Point {
            at: OffsetDateTime::UNIX_EPOCH + time::Duration::days(day),
            session_id: String::new(),
            exercise_id: String::new(),
            value,
            prescribed: None,
        }
    }

    #[test]
    fn trends_fit_a_line_per_week_and_pick_the_best_by_direction() {
        // 0.1 per week exactly, one outlier-free line over three weeks.
        let pts = [p(0, 1.0), p(7, 1.1), p(14, 1.2), p(21, 1.3)];
        let t = Trend::of(&pts, Direction::Higher).unwrap();
        assert_eq!(t.n, 4);
        assert!((t.slope_per_week.unwrap() - 0.1).abs() < 1e-12);
        assert!((t.change - 0.3).abs() < 1e-12);
        assert_eq!(t.best.unwrap().1, 1.3);
        assert_eq!(
            Trend::of(&pts, Direction::Lower).unwrap().best.unwrap().1,
            1.0
        );
        let sh = [p(0, 1.2), p(3, 2.3), p(6, 1.9)];
        assert_eq!(
            Trend::of(&sh, Direction::Target(2.0))
                .unwrap()
                .best
                .unwrap()
                .1,
            1.9
        );
        assert!(Trend::of(&sh, Direction::Neutral).unwrap().best.is_none());
        // One point, or one instant: no slope.
        assert!(
            Trend::of(&[p(0, 1.0)], Direction::Higher)
                .unwrap()
                .slope_per_week
                .is_none()
        );
        assert!(
            Trend::of(&[p(2, 1.0), p(2, 2.0)], Direction::Higher)
                .unwrap()
                .slope_per_week
                .is_none()
        );
        assert!(Trend::of(&[], Direction::Higher).is_none());
    }
}
