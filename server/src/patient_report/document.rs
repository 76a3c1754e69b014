//! The report laid out once, as [`Block`]s (headings, facts, tables, charts), from
//! [`ReportData`] and its [`Progress`]: [`super::html`] and [`super::pdf`] render the same
//! blocks, so both forms carry the same content.
//!
//! Figures are shown in clinical units: angles in degrees, translations in millimetres,
//! support levels and shares in percent. Charts plot one point per exercise against days
//! since the start of the period, with the exercise reference ranges, the patient
//! prescription and the norms dashed.
//!
//! "Prescription" is the patient's (the therapist's limits per movement, anatomical, as they
//! are now); "exercise reference" is what each exercise's reference asked for.

use std::collections::BTreeMap;

use exoarm_control::characterization::{Plot, Series as PlotSeries};
use exoarm_control::exercise::prescription::{Prescription, movement_label};

use super::catalogue::{
    self, Display, NORMATIVE_SOURCE, SH_RATIO_NORM, dof_label, mode_label, normative, type_label,
};
use super::progress::{Progress, Series, Trend};
use super::{PrescribedLimit, ReportData, date};
use crate::plot::{Style, format_number};

/// Alignment of a table column.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Right,
}

/// A table: column titles and alignments, rows of cells (already formatted).
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub columns: Vec<(String, Align)>,
    pub rows: Vec<Vec<String>>,
}

/// One piece of the report.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// The document title.
    Title(String),
    /// A section heading.
    Heading(String),
    /// Running text.
    Paragraph(String),
    /// A small print note (sources, definitions).
    Note(String),
    /// Label–value pairs (the patient header).
    Facts(Vec<(String, String)>),
    Table(Table),
    Chart(Plot),
}

/// How the report's charts are drawn: sparse series marked, the exercise reference, the patient
/// prescription and the norms dashed.
pub const CHART_STYLE: Style = Style {
    width: 680.0,
    area_height: 200.0,
    dashed: reference_series,
    markers: true,
    colour: paired_colour,
};

/// Legend prefix of an exercise's reference range (dashed, in the colour of its series).
const REFERENCE_PREFIX: &str = "exercise reference: ";
/// Legend prefix of the patient prescription (dashed, in its own colour).
const PRESCRIPTION_PREFIX: &str = "patient prescription: ";
/// Palette entry of the patient prescription (grey: a limit, not a measurement).
const PRESCRIPTION_COLOUR: usize = 7;

/// An `exercise reference: X` curve in the colour of `X`; the patient prescription in its own.
fn paired_colour(plot: &Plot, k: usize) -> usize {
    let name = &plot.series[k].name;
    if name.starts_with(PRESCRIPTION_PREFIX) {
        return PRESCRIPTION_COLOUR;
    }
    name.strip_prefix(REFERENCE_PREFIX)
        .and_then(|of| plot.series.iter().position(|s| s.name == of))
        .unwrap_or(k)
}

fn reference_series(s: &PlotSeries) -> bool {
    s.name.starts_with(REFERENCE_PREFIX)
        || s.name.starts_with(PRESCRIPTION_PREFIX)
        || s.name.starts_with("norm")
}

/// A prescribed angle as a therapist writes it: degrees to 0.1°, no trailing zeros, a true
/// minus sign (`−10°`, `97.5°`).
fn degrees(rad: f64) -> String {
    let d = (rad.to_degrees() * 10.0).round() / 10.0;
    let text = if d.fract() == 0.0 {
        format!("{}", d.abs() as i64)
    } else {
        format!("{:.1}", d.abs())
    };
    format!("{}{text}°", if d < 0.0 { "−" } else { "" })
}

/// A range shown with its limits: `110° (−10° to 100°)`; anatomical limits.
fn limit_text(l: &PrescribedLimit) -> String {
    format!(
        "{} ({} to {})",
        degrees(l.range()),
        degrees(l.min_anatomical_rad),
        degrees(l.max_anatomical_rad)
    )
}

/// The patient's prescription for the header: one movement per clause.
fn prescription_text(p: &Prescription) -> String {
    if p.is_empty() {
        return "none recorded".into();
    }
    p.iter()
        .map(|(m, lo, hi)| format!("{} {} to {}", movement_label(m), degrees(lo), degrees(hi)))
        .collect::<Vec<_>>()
        .join("; ")
}

/// How a metric's SI values are shown: shares in percent, else by unit.
fn shown(metric: &str, si_unit: &str) -> Display {
    match metric {
        "mean_assistance" | "final_assistance" | "active_contribution" => Display {
            factor: 100.0,
            unit: "%",
            symbol: "%",
        },
        _ => catalogue::display(si_unit),
    }
}

/// `value` (SI) formatted with its shown unit.
fn fmt(metric: &str, si_unit: &str, value: f64) -> String {
    let d = shown(metric, si_unit);
    let v = format_number(value * d.factor);
    match d.symbol {
        "" => v,
        "°" | "%" => format!("{v}{}", d.symbol),
        s => format!("{v} {s}"),
    }
}

fn fmt_opt(metric: &str, si_unit: &str, value: Option<f64>) -> String {
    value
        .map(|v| fmt(metric, si_unit, v))
        .unwrap_or_else(|| "—".into())
}

fn exercise_label(kind: &str, mode: &str) -> String {
    format!("{} ({})", type_label(kind), mode_label(mode))
}

fn series_label(s: &Series) -> String {
    match &s.dof {
        Some(d) if s.metric.name != "range_of_motion" => {
            format!(
                "{}: {}",
                exercise_label(&s.exercise_type, &s.mode),
                dof_label(d)
            )
        }
        _ => exercise_label(&s.exercise_type, &s.mode),
    }
}

fn columns(spec: &[(&str, Align)]) -> Vec<(String, Align)> {
    spec.iter().map(|(t, a)| ((*t).to_owned(), *a)).collect()
}

use Align::{Left as L, Right as R};

/// Builds the report.
pub fn document(data: &ReportData, progress: &Progress) -> Vec<Block> {
    let mut doc = vec![Block::Title("Therapy progress report".into())];
    doc.push(Block::Facts(header(data)));
    if data.sessions.is_empty() {
        doc.push(Block::Heading("No sessions".into()));
        doc.push(Block::Paragraph(
            "This patient has no therapy sessions in the period: there is nothing to report yet. \
             The report fills in as sessions are recorded."
                .into(),
        ));
        return doc;
    }
    let origin = day_zero(data);
    dose(&mut doc, data, progress);
    range_of_motion(&mut doc, progress, origin);
    tracking_and_assistance(&mut doc, progress, origin);
    girdle(&mut doc, progress, origin);
    trend_section(
        &mut doc,
        "Smoothness",
        "SPARC (spectral arc length) of the measured speed, averaged over the single movements \
         (each flexion or extension, split where the direction reverses or after a rest): \
         negative, closer to 0 is smoother (minimum jerk ≈ −1.4).",
        progress,
        "smoothness_sparc",
        origin,
    );
    trend_section(
        &mut doc,
        "Peak interaction forces",
        "Largest change of the shoulder force sensor's reading from its value with the limb at \
         rest at the start of the exercise.",
        progress,
        "peak_interaction_force_n",
        origin,
    );
    trend_section(
        &mut doc,
        "Interaction per joint",
        "RMS of the force or torque the limb exerted on the device along each exercised joint: \
         from the joint's force/torque sensor where it has one, else from the drive's effort \
         (which also carries the device's own friction and inertia). A stiff or spastic joint \
         reads higher in passive exercises, more so at higher speed.",
        progress,
        "rms_interaction",
        origin,
    );
    safety(&mut doc, data, progress);
    sessions(&mut doc, data);
    doc.push(Block::Note(format!(
        "Generated {} by exoarm {} from the metrics stored with each exercise. Normative ranges: {}. \
         SH-ratio norm {SH_RATIO_NORM}:1 (Inman 1944). Patient prescription: the therapist's limits \
         of each movement in the patient record as they are now (anatomical angles: shoulder \
         flexion 0° = arm hanging, elbow 0° = extended); exercise reference: the movement each \
         exercise's reference (the patient's target) asked for.",
        data.generated_at,
        env!("CARGO_PKG_VERSION"),
        NORMATIVE_SOURCE
    )));
    doc
}

fn header(data: &ReportData) -> Vec<(String, String)> {
    let p = &data.patient;
    let period = match (data.period.from, data.period.to) {
        (None, None) => match (data.sessions.first(), data.sessions.last()) {
            (Some(a), Some(b)) => {
                format!("{} – {} (all sessions)", date(a.started), date(b.started))
            }
            _ => "all sessions".into(),
        },
        (from, to) => format!(
            "{} – {}",
            from.map(date).unwrap_or_else(|| "first session".into()),
            to.map(date).unwrap_or_else(|| "latest session".into())
        ),
    };
    let mut devices: Vec<&str> = data
        .sessions
        .iter()
        .map(|s| s.row.device_model.as_str())
        .collect();
    devices.sort_unstable();
    devices.dedup();
    let mut facts = vec![
        ("Patient".into(), p.display_name.clone()),
        ("Patient id".into(), p.id.clone()),
        ("Affected side".into(), p.affected_side.clone()),
        ("Prescription".into(), prescription_text(&data.prescription)),
        ("Period".into(), period),
        ("Sessions".into(), data.sessions.len().to_string()),
    ];
    if !devices.is_empty() {
        facts.push(("Devices".into(), devices.join(", ")));
    }
    facts.push(("Generated".into(), data.generated_at.clone()));
    facts
}

/// Midnight UTC of the period's first day: the charts' day 0.
fn day_zero(data: &ReportData) -> time::OffsetDateTime {
    data.origin().date().midnight().assume_utc()
}

fn dose(doc: &mut Vec<Block>, data: &ReportData, progress: &Progress) {
    doc.push(Block::Heading("Therapy dose".into()));
    let d = progress.dose;
    doc.push(Block::Paragraph(format!(
        "{} sessions, {} exercises, {} minutes of exercise, {} repetitions.",
        d.sessions,
        d.exercises,
        format_number(d.exercise_minutes),
        d.repetitions
    )));
    let mut by: BTreeMap<(String, String), (usize, f64, u64)> = BTreeMap::new();
    for (_, e) in data.exercises() {
        let entry = by
            .entry((e.row.kind.clone(), e.row.mode.clone()))
            .or_default();
        entry.0 += 1;
        entry.1 += e.duration_s() / 60.0;
        entry.2 += e.repetitions();
    }
    let mut rows: Vec<Vec<String>> = by
        .iter()
        .map(|((k, m), (n, min, reps))| {
            vec![
                type_label(k).to_owned(),
                mode_label(m).to_owned(),
                n.to_string(),
                format_number(*min),
                reps.to_string(),
            ]
        })
        .collect();
    rows.push(vec![
        "Total".into(),
        String::new(),
        d.exercises.to_string(),
        format_number(d.exercise_minutes),
        d.repetitions.to_string(),
    ]);
    doc.push(Block::Table(Table {
        columns: columns(&[
            ("Exercise", L),
            ("Mode", L),
            ("Exercises", R),
            ("Minutes", R),
            ("Repetitions", R),
        ]),
        rows,
    }));
}

/// Days since `origin` of each point, and the shown values.
fn xy(
    s: &Series,
    origin: time::OffsetDateTime,
    value: impl Fn(&super::progress::Point) -> Option<f64>,
) -> (Vec<f64>, Vec<f64>) {
    let d = shown(s.metric.name, s.unit());
    s.points
        .iter()
        .map(|p| {
            (
                (p.at - origin).as_seconds_f64() / 86_400.0,
                value(p).map_or(f64::NAN, |v| v * d.factor),
            )
        })
        .unzip()
}

fn x_unit(origin: time::OffsetDateTime) -> String {
    format!("days since {}", date(origin))
}

fn plot_series(
    name: String,
    s: &Series,
    origin: time::OffsetDateTime,
    value: impl Fn(&super::progress::Point) -> Option<f64>,
) -> PlotSeries {
    let (x, y) = xy(s, origin, value);
    PlotSeries {
        name,
        x_unit: x_unit(origin),
        y_unit: axis_unit(shown(s.metric.name, s.unit()).unit).to_owned(),
        x,
        y,
    }
}

/// An axis label for a shown unit.
fn axis_unit(unit: &str) -> &str {
    match unit {
        "deg" => "°",
        "1" => "",
        "{count}" => "count",
        u => u,
    }
}

fn line(title: String, series: Vec<PlotSeries>) -> Block {
    Block::Chart(Plot {
        title,
        kind: "line".into(),
        series,
    })
}

fn trend_cells(s: &Series, t: &Trend) -> Vec<String> {
    let (m, u) = (s.metric.name, s.unit());
    vec![
        fmt(m, u, t.first.1),
        fmt(m, u, t.latest.1),
        fmt(m, u, t.change),
        fmt_opt(m, u, t.slope_per_week),
        fmt_opt(m, u, t.best.map(|b| b.1)),
        t.n.to_string(),
    ]
}

const TREND_COLUMNS: [(&str, Align); 6] = [
    ("First", R),
    ("Latest", R),
    ("Change", R),
    ("Slope / week", R),
    ("Best", R),
    ("n", R),
];

fn trend_table(series: &[&Series]) -> Block {
    let mut cols = vec![("Exercise", L), ("Movement", L)];
    cols.extend(TREND_COLUMNS);
    Block::Table(Table {
        columns: columns(&cols),
        rows: series
            .iter()
            .filter_map(|s| {
                let t = s.trend.as_ref()?;
                let mut row = vec![
                    exercise_label(&s.exercise_type, &s.mode),
                    s.dof.as_deref().map(dof_label).unwrap_or("—").to_owned(),
                ];
                row.extend(trend_cells(s, t));
                Some(row)
            })
            .collect(),
    })
}

fn range_of_motion(doc: &mut Vec<Block>, progress: &Progress, origin: time::OffsetDateTime) {
    doc.push(Block::Heading("Range of motion".into()));
    let rom = progress.range_of_motion();
    if rom.is_empty() {
        doc.push(Block::Paragraph("No range of motion was measured.".into()));
        return;
    }
    doc.push(Block::Note(
        "Range of motion = max − min of the measured position on each moved DoF during the \
         exercise; human range from the normative tables; patient prescription = the range the \
         therapist allows this patient for the movement (patient record, current; its limits in \
         anatomical angles); exercise reference = the range of the latest exercise's reference."
            .into(),
    ));
    let rows = rom
        .iter()
        .map(|r| {
            let u = catalogue::dof_unit(&r.dof);
            let f = |v: Option<f64>| fmt_opt("range_of_motion", u, v);
            let pct = |v: Option<f64>| {
                v.map(|x| format!("{}%", format_number(100.0 * x)))
                    .unwrap_or_else(|| "—".into())
            };
            vec![
                dof_label(&r.dof).to_owned(),
                exercise_label(&r.exercise_type, &r.mode),
                f(normative(&r.dof).map(|n| n.range())),
                r.prescription
                    .as_ref()
                    .map(limit_text)
                    .unwrap_or_else(|| "—".into()),
                f(r.latest_prescribed),
                f(Some(r.trend.first.1)),
                f(Some(r.trend.latest.1)),
                f(r.trend.best.map(|b| b.1)),
                f(r.trend.slope_per_week),
                pct(r.latest_of_normative()),
                pct(r.latest_of_prescription()),
                pct(r.latest_of_prescribed()),
            ]
        })
        .collect();
    doc.push(Block::Table(Table {
        columns: columns(&[
            ("Movement", L),
            ("Exercise", L),
            ("Human range", R),
            ("Patient prescription", R),
            ("Exercise reference", R),
            ("First", R),
            ("Latest", R),
            ("Best", R),
            ("Slope / week", R),
            ("Of human", R),
            ("Of prescription", R),
            ("Of reference", R),
        ]),
        rows,
    }));
    let mut by_dof: BTreeMap<&str, Vec<&Series>> = BTreeMap::new();
    for s in progress.of("range_of_motion") {
        if let Some(d) = s.dof.as_deref() {
            by_dof.entry(d).or_default().push(s);
        }
    }
    for (dof, series) in by_dof {
        let mut plotted: Vec<PlotSeries> = series
            .iter()
            .map(|s| plot_series(series_label(s), s, origin, |p| Some(p.value)))
            .collect();
        plotted.extend(
            series
                .iter()
                .filter(|s| s.points.iter().any(|p| p.prescribed.is_some()))
                .map(|s| {
                    plot_series(
                        format!("{REFERENCE_PREFIX}{}", series_label(s)),
                        s,
                        origin,
                        |p| p.prescribed,
                    )
                }),
        );
        // The patient prescription's range, once per distinct limit, across the chart.
        let (lo, hi) = plotted
            .iter()
            .flat_map(|s| s.x.iter().copied())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
        let mut limits: Vec<PrescribedLimit> = Vec::new();
        for l in series.iter().filter_map(|s| s.prescription) {
            if !limits.contains(&l) {
                limits.push(l);
            }
        }
        if lo.is_finite() {
            let d = shown("range_of_motion", catalogue::dof_unit(dof));
            for l in limits {
                plotted.push(PlotSeries {
                    name: format!(
                        "{PRESCRIPTION_PREFIX}{} {}",
                        movement_label(l.movement),
                        limit_text(&l)
                    ),
                    x_unit: x_unit(origin),
                    y_unit: axis_unit(d.unit).to_owned(),
                    x: vec![lo, hi],
                    y: vec![l.range() * d.factor; 2],
                });
            }
        }
        doc.push(line(
            format!("Range of motion: {}", dof_label(dof)),
            plotted,
        ));
    }
}

fn tracking_and_assistance(
    doc: &mut Vec<Block>,
    progress: &Progress,
    origin: time::OffsetDateTime,
) {
    doc.push(Block::Heading("Tracking error and assistance".into()));
    let rms: Vec<&Series> = progress.of("rms_error").collect();
    if rms.is_empty() {
        doc.push(Block::Paragraph("No tracking error was recorded.".into()));
    } else {
        doc.push(Block::Note(
            "RMS difference between the reference (the patient's target) and the measured position on each moved DoF."
                .into(),
        ));
        doc.push(trend_table(&rms));
        let mut by_unit: BTreeMap<&str, Vec<&Series>> = BTreeMap::new();
        for s in &rms {
            by_unit.entry(s.unit()).or_default().push(s);
        }
        for (unit, series) in by_unit {
            let what = if unit == "m" {
                "translations"
            } else {
                "rotations"
            };
            doc.push(line(
                format!("Tracking error (RMS), {what}"),
                series
                    .iter()
                    .map(|s| plot_series(series_label(s), s, origin, |p| Some(p.value)))
                    .collect(),
            ));
        }
    }
    let assisted: Vec<&Series> = progress
        .of("mean_assistance")
        .chain(progress.of("final_assistance"))
        .filter(|s| s.mode == "active_assisted")
        .collect();
    if assisted.is_empty() {
        doc.push(Block::Paragraph(
            "No assist-as-needed (active-assisted) exercise in the period.".into(),
        ));
        return;
    }
    doc.push(Block::Note(
        "Assist-as-needed support level: 100% = the device's full impedance, adapted after \
         every repetition from the patient's tracking error."
            .into(),
    ));
    let mut cols = vec![("Exercise", L), ("Level", L)];
    cols.extend(TREND_COLUMNS);
    doc.push(Block::Table(Table {
        columns: columns(&cols),
        rows: assisted
            .iter()
            .filter_map(|s| {
                let mut row = vec![
                    exercise_label(&s.exercise_type, &s.mode),
                    s.metric.label.to_owned(),
                ];
                row.extend(trend_cells(s, s.trend.as_ref()?));
                Some(row)
            })
            .collect(),
    }));
    doc.push(line(
        "Assist-as-needed support".into(),
        assisted
            .iter()
            .map(|s| {
                plot_series(
                    format!(
                        "{}: {}",
                        exercise_label(&s.exercise_type, &s.mode),
                        s.metric.label.to_lowercase()
                    ),
                    s,
                    origin,
                    |p| Some(p.value),
                )
            })
            .collect(),
    ));
}

/// The shoulder-girdle exercises, whose GH translation is part of the movement.
const GIRDLE_TYPES: [&str; 3] = ["gh_mobilisation", "scapular_stabilisation", "sh_rhythm"];

fn girdle(doc: &mut Vec<Block>, progress: &Progress, origin: time::OffsetDateTime) {
    doc.push(Block::Heading(
        "Scapulohumeral rhythm and GH translation".into(),
    ));
    let sh: Vec<&Series> = progress.of("sh_ratio").collect();
    if sh.is_empty() {
        doc.push(Block::Paragraph(
            "No SH-rhythm measurement in the period.".into(),
        ));
    } else {
        doc.push(Block::Note(format!(
            "GH:scapulothoracic ratio estimated from humeral elevation and GH-centre elevation; \
             healthy ≈ {SH_RATIO_NORM}:1."
        )));
        doc.push(Block::Table(Table {
            columns: columns(&[
                ("Exercise", L),
                ("First", R),
                ("Latest", R),
                ("Best", R),
                ("Norm", R),
                ("Latest − norm", R),
                ("Slope / week", R),
                ("n", R),
            ]),
            rows: sh
                .iter()
                .filter_map(|s| {
                    let t = s.trend.as_ref()?;
                    let f = |v: f64| format_number(v);
                    Some(vec![
                        exercise_label(&s.exercise_type, &s.mode),
                        f(t.first.1),
                        f(t.latest.1),
                        t.best.map(|b| f(b.1)).unwrap_or_default(),
                        f(SH_RATIO_NORM),
                        f(t.latest.1 - SH_RATIO_NORM),
                        t.slope_per_week.map(f).unwrap_or_else(|| "—".into()),
                        t.n.to_string(),
                    ])
                })
                .collect(),
        }));
        let mut plotted: Vec<PlotSeries> = sh
            .iter()
            .map(|s| plot_series(series_label(s), s, origin, |p| Some(p.value)))
            .collect();
        let xs: Vec<f64> = plotted.iter().flat_map(|s| s.x.iter().copied()).collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                (a.min(x), b.max(x))
            });
        if lo.is_finite() {
            plotted.push(PlotSeries {
                name: format!("norm {SH_RATIO_NORM}:1"),
                x_unit: x_unit(origin),
                y_unit: String::new(),
                x: vec![lo, hi],
                y: vec![SH_RATIO_NORM, SH_RATIO_NORM],
            });
        }
        doc.push(line("SH ratio (GH:scapulothoracic)".into(), plotted));
    }
    let gh: Vec<&Series> = progress
        .of("gh_translation_range_x")
        .chain(progress.of("gh_translation_range_z"))
        .filter(|s| GIRDLE_TYPES.contains(&s.exercise_type.as_str()))
        .collect();
    if !gh.is_empty() {
        doc.push(Block::Table(Table {
            columns: {
                let mut c = vec![("Exercise", L), ("Range", L)];
                c.extend(TREND_COLUMNS);
                columns(&c)
            },
            rows: gh
                .iter()
                .filter_map(|s| {
                    let mut row = vec![
                        exercise_label(&s.exercise_type, &s.mode),
                        s.metric.label.to_owned(),
                    ];
                    row.extend(trend_cells(s, s.trend.as_ref()?));
                    Some(row)
                })
                .collect(),
        }));
        doc.push(line(
            "GH-centre translation range".into(),
            gh.iter()
                .map(|s| {
                    let axis = if s.metric.name.ends_with("_x") {
                        "protraction/retraction"
                    } else {
                        "elevation/depression"
                    };
                    plot_series(
                        format!("{}: {axis}", exercise_label(&s.exercise_type, &s.mode)),
                        s,
                        origin,
                        |p| Some(p.value),
                    )
                })
                .collect(),
        ));
    }
}

fn trend_section(
    doc: &mut Vec<Block>,
    title: &str,
    note: &str,
    progress: &Progress,
    metric: &str,
    origin: time::OffsetDateTime,
) {
    doc.push(Block::Heading(title.into()));
    let series: Vec<&Series> = progress.of(metric).collect();
    if series.is_empty() {
        doc.push(Block::Paragraph("Not measured in the period.".into()));
        return;
    }
    doc.push(Block::Note(note.into()));
    doc.push(trend_table(&series));
    doc.push(line(
        title.into(),
        series
            .iter()
            .map(|s| plot_series(series_label(s), s, origin, |p| Some(p.value)))
            .collect(),
    ));
}

fn safety(doc: &mut Vec<Block>, data: &ReportData, progress: &Progress) {
    doc.push(Block::Heading("Safety events".into()));
    if progress.safety_total == 0 {
        doc.push(Block::Paragraph("No safety event in the period.".into()));
        return;
    }
    doc.push(Block::Paragraph(format!(
        "{} safety events: {}.",
        progress.safety_total,
        progress
            .safety_by_kind
            .iter()
            .map(|(k, n)| format!("{k} × {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    )));
    let mut rows = Vec::new();
    for s in &data.sessions {
        for ev in &s.safety_events {
            let exercise = ev
                .exercise_id
                .as_ref()
                .and_then(|id| s.exercises.iter().find(|e| &e.row.id == id))
                .map(|e| exercise_label(&e.row.kind, &e.row.mode))
                .unwrap_or_else(|| "—".into());
            rows.push(vec![
                ev.at.clone(),
                exercise,
                ev.kind.clone(),
                ev.detail.clone(),
            ]);
        }
    }
    doc.push(Block::Table(Table {
        columns: columns(&[("At", L), ("Exercise", L), ("Kind", L), ("Detail", L)]),
        rows,
    }));
}

fn sessions(doc: &mut Vec<Block>, data: &ReportData) {
    doc.push(Block::Heading("Sessions".into()));
    let rows = data
        .sessions
        .iter()
        .map(|s| {
            let minutes: f64 = s.exercises.iter().map(|e| e.duration_s()).sum::<f64>() / 60.0;
            let reps: u64 = s.exercises.iter().map(|e| e.repetitions()).sum();
            let assistance: Vec<f64> = s
                .exercises
                .iter()
                .filter(|e| e.row.mode == "active_assisted")
                .filter_map(|e| e.metrics["mean_assistance"].as_f64())
                .collect();
            let exercises = s
                .exercises
                .iter()
                .map(|e| exercise_label(&e.row.kind, &e.row.mode))
                .collect::<Vec<_>>()
                .join("; ");
            vec![
                s.row
                    .started_at
                    .get(..16)
                    .unwrap_or(&s.row.started_at)
                    .replace('T', " "),
                s.row.device_id.clone(),
                exercises,
                format_number(minutes),
                reps.to_string(),
                if assistance.is_empty() {
                    "—".into()
                } else {
                    fmt(
                        "mean_assistance",
                        "1",
                        assistance.iter().sum::<f64>() / assistance.len() as f64,
                    )
                },
                s.safety_events.len().to_string(),
            ]
        })
        .collect();
    doc.push(Block::Table(Table {
        columns: columns(&[
            ("Start (UTC)", L),
            ("Device", L),
            ("Exercises", L),
            ("Minutes", R),
            ("Reps", R),
            ("Assistance", R),
            ("Events", R),
        ]),
        rows,
    }));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prescribed_angles_read_as_a_therapist_wrote_them() {
        assert_eq!(degrees(100f64.to_radians()), "100°");
        assert_eq!(degrees((-10f64).to_radians()), "−10°");
        assert_eq!(degrees(97.5f64.to_radians()), "97.5°");
        assert_eq!(degrees(-0.01f64.to_radians()), "0°");
        assert_eq!(prescription_text(&Prescription::NONE), "none recorded");
    }
}
