//! The report as CSV: one row per exercise with every stored metric (SI units, the unit in
//! each column name; per-DoF metrics as `<metric>.<dof>` columns, empty where the exercise has
//! none).

use std::collections::BTreeSet;
use std::fmt::Write;

use serde_json::Value;

use super::ReportData;
use super::catalogue::{METRICS, Source};

/// The columns before the metrics.
pub const LEADING_COLUMNS: [&str; 11] = [
    "session_id",
    "session_started_at",
    "device_id",
    "device_model",
    "exercise_id",
    "seq",
    "type",
    "mode",
    "state",
    "started_at",
    "ended_at",
];

/// Per-DoF metrics, as stored.
const PER_DOF: [&str; 6] = [
    "range_of_motion",
    "rms_error",
    "max_abs_error",
    "smoothness_sparc",
    "peak_interaction",
    "rms_interaction",
];

/// One CSV field, quoted when it needs to be (RFC 4180).
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

fn number(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map(|v| v.to_string())
        .unwrap_or_default()
}

/// Column name of a whole-exercise metric (`gh_translation_range_x` → `..._x_m`: the unit).
fn scalar_column(name: &str, source: Source) -> String {
    match source {
        Source::Field(..) => format!("{name}_m"),
        _ => name.to_owned(),
    }
}

pub fn render(data: &ReportData) -> String {
    let mut dofs: BTreeSet<String> = BTreeSet::new();
    for (_, e) in data.exercises() {
        for key in PER_DOF {
            if let Some(o) = e.metrics[key].as_object() {
                dofs.extend(o.keys().cloned());
            }
        }
        dofs.extend(e.prescribed_range.keys().map(|d| (*d).to_owned()));
    }
    let scalars: Vec<_> = METRICS
        .iter()
        .filter(|m| !matches!(m.source, Source::PerDof(_)))
        .collect();
    let mut header: Vec<String> = LEADING_COLUMNS.iter().map(|c| (*c).to_owned()).collect();
    header.push("samples".into());
    header.extend(scalars.iter().map(|m| scalar_column(m.name, m.source)));
    header.push("safety_event_kinds".into());
    for key in PER_DOF {
        header.extend(dofs.iter().map(|d| format!("{key}.{d}")));
    }
    header.extend(dofs.iter().map(|d| format!("prescribed_range.{d}")));
    let mut out = header.join(",");
    out.push('\n');
    for (s, e) in data.exercises() {
        let mut row: Vec<String> = vec![
            field(&s.row.id),
            field(&s.row.started_at),
            field(&s.row.device_id),
            field(&s.row.device_model),
            field(&e.row.id),
            e.row.seq.to_string(),
            field(&e.row.kind),
            field(&e.row.mode),
            field(&e.row.state),
            field(&e.row.started_at),
            field(e.row.ended_at.as_deref().unwrap_or("")),
            e.metrics["samples"]
                .as_u64()
                .map(|n| n.to_string())
                .unwrap_or_default(),
        ];
        for m in &scalars {
            row.push(number(m.values(&e.metrics).first().map(|(_, v)| *v)));
        }
        let kinds = e.metrics["safety_event_kinds"]
            .as_object()
            .map(|o| {
                o.iter()
                    .map(|(k, n)| format!("{k}:{}", n.as_u64().unwrap_or(0)))
                    .collect::<Vec<_>>()
                    .join(";")
            })
            .unwrap_or_default();
        row.push(field(&kinds));
        for key in PER_DOF {
            for d in &dofs {
                row.push(number(e.metrics[key].get(d).and_then(Value::as_f64)));
            }
        }
        for d in &dofs {
            row.push(number(e.prescribed_range.get(d.as_str()).copied()));
        }
        let _ = writeln!(out, "{}", row.join(","));
    }
    out
}
