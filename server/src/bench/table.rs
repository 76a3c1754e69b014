//! The human table of a [`Report`].

use std::fmt::Write;

use super::Report;

pub fn render_table(report: &Report) -> String {
    let m = &report.machine;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "exoarm bench{} — {} cores, {}, {} build, {}{}",
        if report.quick { " --quick" } else { "" },
        m.cores,
        m.cpu_model.as_deref().unwrap_or("unknown CPU"),
        m.profile,
        m.date,
        m.loadavg_before.map_or(String::new(), |l| format!(
            ", load average {:.2} {:.2} {:.2}",
            l[0], l[1], l[2]
        )),
    );
    if m.profile == "debug" {
        let _ = writeln!(
            out,
            "(a debug build: the figures say little; use `cargo run --release -- bench`)"
        );
    }
    let label_w = report
        .scenarios
        .iter()
        .flat_map(|s| s.rows.iter().map(|r| r.label.chars().count()))
        .max()
        .unwrap_or(10)
        .max(10);
    let value_w = report
        .scenarios
        .iter()
        .flat_map(|s| s.rows.iter().map(|r| r.value.chars().count()))
        .max()
        .unwrap_or(10)
        .clamp(10, 60);
    for s in &report.scenarios {
        let _ = writeln!(out);
        let _ = writeln!(out, "== {} ({:.1} s) ==", s.scenario, s.wall_s);
        for r in &s.rows {
            let target = match (&r.target, r.met) {
                (Some(t), Some(true)) => format!("  ✓ target {t}"),
                (Some(t), Some(false)) => format!("  ✗ target {t}"),
                (Some(t), None) => format!("  target {t}"),
                _ => String::new(),
            };
            let line = format!(
                "  {:<label_w$}  {:<value_w$}{target}",
                r.label,
                r.value,
                label_w = label_w,
                value_w = value_w
            );
            let _ = writeln!(out, "{}", line.trim_end());
        }
        for n in &s.notes {
            let _ = writeln!(out, "  · {n}");
        }
    }
    if report.quick {
        let _ = writeln!(
            out,
            "\n(--quick: small sizes and seconds-long windows; targets are for the full run)"
        );
    }
    out
}
