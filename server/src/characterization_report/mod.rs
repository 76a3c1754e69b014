//! The characterization report (issue 5): every experiment of
//! `exoarm_control::characterization` run with its defaults (the thesis's set-up), as a
//! printable HTML page with inline SVG plots, as CSV (one line per table row) and as a plain
//! text table for the CLI.
//!
//! An experiment that fails is shown with its error message in its place instead of failing
//! the report. The control results are deterministic, so the server computes the report once
//! ([`ReportCache`]).

use crate::plot::format_number;
use std::fmt::Write;
use std::sync::Arc;
use std::time::Instant;

use exoarm_control::characterization::{self, EXPERIMENTS, ExperimentParams, ExperimentResult};

/// One experiment's outcome.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Experiment name (one of [`EXPERIMENTS`]).
    pub experiment: &'static str,
    /// Its result, or why it failed (the error's message).
    pub outcome: Result<ExperimentResult, String>,
    /// Wall time of the run, s.
    pub elapsed_s: f64,
}

/// Every experiment's outcome, in [`EXPERIMENTS`] order.
#[derive(Debug, Clone)]
pub struct Report {
    pub entries: Vec<Entry>,
    /// Parameters every experiment was given (empty: the defaults).
    pub params: ExperimentParams,
}

fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned())
}

impl Report {
    /// Runs every experiment with `params` (each reads its own keys), in parallel on scoped
    /// threads; blocks until all are done (seconds: call it off the async runtime). A panic
    /// in an experiment is recorded as its failure.
    pub fn compute(params: &ExperimentParams) -> Report {
        let entries = std::thread::scope(|scope| {
            let handles: Vec<_> = EXPERIMENTS
                .iter()
                .map(|name| {
                    let handle = std::thread::Builder::new()
                        .name(format!("characterize-{name}"))
                        .spawn_scoped(scope, move || {
                            let started = Instant::now();
                            let outcome = characterization::run(name, params);
                            (outcome, started.elapsed().as_secs_f64())
                        });
                    (*name, handle)
                })
                .collect();
            handles
                .into_iter()
                .map(|(experiment, handle)| {
                    let joined = match handle {
                        Ok(h) => h.join().map_err(|p| panic_message(p.as_ref())),
                        Err(e) => Err(format!("could not start a thread: {e}")),
                    };
                    match joined {
                        Ok((outcome, elapsed_s)) => Entry {
                            experiment,
                            outcome: outcome.map_err(|e| e.to_string()),
                            elapsed_s,
                        },
                        Err(message) => Entry {
                            experiment,
                            outcome: Err(format!("the experiment panicked: {message}")),
                            elapsed_s: 0.0,
                        },
                    }
                })
                .collect()
        });
        Report {
            entries,
            params: params.clone(),
        }
    }

    /// The number of table rows over every experiment that ran.
    pub fn row_count(&self) -> usize {
        self.entries
            .iter()
            .filter_map(|e| e.outcome.as_ref().ok())
            .map(|r| r.rows.len())
            .sum()
    }
}

/// The report with the defaults, computed on first use and kept (the results are
/// deterministic); concurrent first requests wait for the same computation.
#[derive(Debug, Default)]
pub struct ReportCache(tokio::sync::OnceCell<Arc<Report>>);

impl ReportCache {
    /// The cached report, computing it (off the runtime, on blocking threads) the first time.
    pub async fn get(&self) -> anyhow::Result<Arc<Report>> {
        self.0
            .get_or_try_init(|| async {
                let report =
                    tokio::task::spawn_blocking(|| Report::compute(&ExperimentParams::new()))
                        .await?;
                tracing::info!(
                    rows = report.row_count(),
                    failed = report.entries.iter().filter(|e| e.outcome.is_err()).count(),
                    "characterization report computed"
                );
                Ok(Arc::new(report))
            })
            .await
            .cloned()
    }
}

fn opt(v: Option<f64>) -> String {
    v.map(format_number).unwrap_or_default()
}

/// Whether a ratio is within the issue's ±20 % of the thesis.
fn within_20_percent(ratio: f64) -> bool {
    (0.8..=1.2).contains(&ratio)
}

/// One CSV field, quoted when it needs to be (RFC 4180).
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_owned()
    }
}

/// Full precision for CSV (the shortest representation that reads back the same number).
fn csv_number(v: Option<f64>) -> String {
    v.filter(|v| v.is_finite())
        .map(|v| v.to_string())
        .unwrap_or_default()
}

/// CSV header of [`render_csv`].
pub const CSV_HEADER: &str = "experiment,name,unit,thesis,twin,ratio,improved";

/// One line per table row of every experiment that ran (failed experiments have none).
pub fn render_csv(report: &Report) -> String {
    let mut out = String::from(CSV_HEADER);
    out.push('\n');
    for entry in &report.entries {
        let Ok(result) = &entry.outcome else { continue };
        for row in &result.rows {
            let _ = writeln!(
                out,
                "{},{},{},{},{},{},{}",
                csv_field(entry.experiment),
                csv_field(&row.name),
                csv_field(&row.unit),
                csv_number(row.thesis),
                csv_number(Some(row.twin)),
                csv_number(row.ratio),
                csv_number(row.improved),
            );
        }
    }
    out
}

/// A plain-text table (the CLI's stdout): one line per row, failed experiments with their
/// error.
pub fn render_text(report: &Report) -> String {
    let header = [
        "experiment",
        "name",
        "unit",
        "thesis",
        "twin",
        "ratio",
        "improved",
    ];
    let mut lines: Vec<[String; 7]> = Vec::new();
    let mut failures = Vec::new();
    for entry in &report.entries {
        match &entry.outcome {
            Ok(result) => {
                for row in &result.rows {
                    lines.push([
                        entry.experiment.to_owned(),
                        row.name.clone(),
                        row.unit.clone(),
                        opt(row.thesis),
                        format_number(row.twin),
                        row.ratio.map(|r| format!("{r:.3}")).unwrap_or_default(),
                        opt(row.improved),
                    ]);
                }
            }
            Err(message) => failures.push(format!("{}: FAILED: {message}", entry.experiment)),
        }
    }
    let mut widths = header.map(|h| h.chars().count());
    for line in &lines {
        for (w, cell) in widths.iter_mut().zip(line) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let mut out = String::new();
    let mut push = |cells: &[String]| {
        let mut s = String::new();
        for (k, (cell, w)) in cells.iter().zip(widths).enumerate() {
            let pad = w.saturating_sub(cell.chars().count());
            // Text columns left-aligned, numbers right-aligned.
            if k < 3 {
                s.push_str(cell);
                s.push_str(&" ".repeat(pad));
            } else {
                s.push_str(&" ".repeat(pad));
                s.push_str(cell);
            }
            s.push_str("  ");
        }
        out.push_str(s.trim_end());
        out.push('\n');
    };
    push(&header.map(str::to_owned));
    push(&widths.map(|w| "-".repeat(w)));
    for line in &lines {
        push(line);
    }
    for f in failures {
        out.push_str(&f);
        out.push('\n');
    }
    out
}

const STYLE: &str = "
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 60rem; color: #222; padding: 0 1rem; }
h1 { font-size: 1.6rem; } h2 { font-size: 1.25rem; margin-top: 2.5rem; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; width: 100%; margin: 0.8rem 0; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.25rem 0.5rem; vertical-align: top; }
th { background: #f3f3f3; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
td.ok { background: #e6f4ea; } td.off { background: #fdecea; }
.failed { background: #fdecea; border: 1px solid #e0a0a0; padding: 0.6rem; }
.params { font-family: monospace; font-size: 0.8rem; color: #555; word-break: break-all; }
figure { margin: 1rem 0; page-break-inside: avoid; break-inside: avoid; }
svg.plot { max-width: 100%; height: auto; }
.note { color: #555; font-size: 0.85rem; }
@media print { body { margin: 0; max-width: none; } h2 { page-break-before: auto; } section { page-break-inside: auto; } }
";

/// The printable HTML page: a summary, then per experiment its table and its plots.
pub fn render_html(report: &Report) -> String {
    use crate::plot::escape;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">");
    h.push_str("<title>exoarm — digital-twin characterization</title>");
    let _ = write!(h, "<style>{STYLE}</style></head><body>");
    h.push_str("<h1>Digital-twin characterization of AssistOn-Arm</h1>");
    let _ = write!(
        h,
        "<p class=\"note\">exoarm {}. Each experiment repeats a measurement of the AssistOn-Arm thesis \
         (M. Yalçın, 2013: Tables 4.1–4.8, §3.2, Ch. 5) on the simulated device. <b>thesis</b> is the \
         published figure, <b>twin</b> the simulated one, <b>ratio</b> = twin / thesis (green within \
         ±20 %), <b>improved</b> our best controller's figure on the same twin.</p>",
        env!("CARGO_PKG_VERSION")
    );
    if !report.params.is_empty() {
        let _ = write!(
            h,
            "<p class=\"params\">parameters: {}</p>",
            escape(&serde_json::Value::Object(report.params.clone()).to_string())
        );
    }

    // Summary.
    h.push_str("<table><thead><tr><th>experiment</th><th>status</th><th class=\"num\">rows</th><th class=\"num\">within ±20 %</th><th class=\"num\">time, s</th></tr></thead><tbody>");
    for e in &report.entries {
        let (status, rows, within) = match &e.outcome {
            Ok(r) => {
                let with_thesis: Vec<f64> = r.rows.iter().filter_map(|row| row.ratio).collect();
                let ok = with_thesis
                    .iter()
                    .filter(|r| within_20_percent(**r))
                    .count();
                (
                    "ran".to_owned(),
                    r.rows.len().to_string(),
                    format!("{ok} / {}", with_thesis.len()),
                )
            }
            Err(_) => ("failed".to_owned(), String::new(), String::new()),
        };
        let _ = write!(
            h,
            "<tr><td><a href=\"#{0}\">{0}</a></td><td>{1}</td><td class=\"num\">{2}</td><td class=\"num\">{3}</td><td class=\"num\">{4:.3}</td></tr>",
            escape(e.experiment),
            status,
            rows,
            within,
            e.elapsed_s
        );
    }
    h.push_str("</tbody></table>");

    for e in &report.entries {
        let _ = write!(h, "<section id=\"{0}\"><h2>{0}</h2>", escape(e.experiment));
        match &e.outcome {
            Err(message) => {
                let _ = write!(
                    h,
                    "<p class=\"failed\">This experiment did not run: {}</p>",
                    escape(message)
                );
            }
            Ok(r) => {
                if !r.data.params.is_empty() {
                    let _ = write!(
                        h,
                        "<p class=\"params\">parameters: {}</p>",
                        escape(
                            &serde_json::Value::Object(r.data.params.clone().into_iter().collect())
                                .to_string()
                        )
                    );
                }
                let improved = r.rows.iter().any(|row| row.improved.is_some());
                h.push_str("<table><thead><tr><th>figure</th><th>unit</th><th class=\"num\">thesis</th><th class=\"num\">twin</th><th class=\"num\">ratio</th>");
                if improved {
                    h.push_str("<th class=\"num\">improved</th>");
                }
                h.push_str("</tr></thead><tbody>");
                for row in &r.rows {
                    let ratio_class = match row.ratio {
                        Some(x) if within_20_percent(x) => "num ok",
                        Some(_) => "num off",
                        None => "num",
                    };
                    let _ = write!(
                        h,
                        "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"{ratio_class}\">{}</td>",
                        escape(&row.name),
                        escape(&row.unit),
                        opt(row.thesis),
                        format_number(row.twin),
                        row.ratio.map(|x| format!("{x:.3}")).unwrap_or_default(),
                    );
                    if improved {
                        let _ = write!(h, "<td class=\"num\">{}</td>", opt(row.improved));
                    }
                    h.push_str("</tr>");
                }
                h.push_str("</tbody></table>");
                for plot in &r.data.plots {
                    let _ = write!(h, "<figure>{}</figure>", crate::plot::render(plot));
                }
            }
        }
        h.push_str("</section>");
    }
    h.push_str("</body></html>\n");
    h
}

#[cfg(test)]
mod tests {
    use exoarm_control::characterization::{ExperimentData, Plot, Row, Series};

    use super::*;

    fn fake() -> Report {
        let mut data = ExperimentData::default();
        characterization::record(&mut data, "k", 1.5);
        data.plots.push(Plot {
            title: "p".into(),
            kind: "line".into(),
            series: vec![Series {
                name: "s".into(),
                x_unit: "s".into(),
                y_unit: "mm".into(),
                x: vec![0.0, 1.0],
                y: vec![1.0, 2.0],
            }],
        });
        Report {
            entries: vec![
                Entry {
                    experiment: "gravity_compensation",
                    outcome: Ok(ExperimentResult {
                        experiment: "gravity_compensation".into(),
                        rows: vec![
                            Row::new("a, \"quoted\" <b>", "%", Some(70.0), 72.0),
                            Row::new("no thesis", "mm", None, 1.0).with_improved(0.5),
                        ],
                        data,
                    }),
                    elapsed_s: 0.01,
                },
                Entry {
                    experiment: "task_circle",
                    outcome: Err("unknown experiment \"task_circle\" <wip>".into()),
                    elapsed_s: 0.0,
                },
            ],
            params: ExperimentParams::new(),
        }
    }

    #[test]
    fn a_failed_experiment_shows_its_message_and_the_page_still_renders() {
        let html = render_html(&fake());
        assert!(html.starts_with("<!DOCTYPE html>") && html.ends_with("</html>\n"));
        assert!(html.contains(
            "This experiment did not run: unknown experiment &quot;task_circle&quot; &lt;wip&gt;"
        ));
        assert!(html.contains("<svg"));
        assert!(html.contains("a, &quot;quoted&quot; &lt;b&gt;"));
        assert!(html.contains("<th class=\"num\">improved</th>"));
        assert!(!html.contains("<script"));
    }

    #[test]
    fn csv_has_one_quoted_line_per_row() {
        let csv = render_csv(&fake());
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], CSV_HEADER);
        assert_eq!(lines.len(), 3);
        assert_eq!(
            lines[1],
            "gravity_compensation,\"a, \"\"quoted\"\" <b>\",%,70,72,1.0285714285714285,"
        );
        assert_eq!(lines[2], "gravity_compensation,no thesis,mm,,1,,0.5");
    }

    #[test]
    fn text_table_lists_rows_and_failures() {
        let text = render_text(&fake());
        assert!(text.lines().next().unwrap().starts_with("experiment"));
        assert!(text.contains("72.00"));
        assert!(text.contains("task_circle: FAILED: unknown experiment"));
    }
}
