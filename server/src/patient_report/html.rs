//! The report as a printable HTML page (A4, print CSS), charts as inline SVG from the shared
//! plotter (`crate::plot`). No script, no external resource.

use std::fmt::Write;

use super::document::{Align, Block, CHART_STYLE, Table};
use crate::plot::{escape, render_with};

const STYLE: &str = "
@page { size: A4; margin: 14mm 12mm; }
body { font-family: Helvetica, Arial, sans-serif; margin: 1.5rem auto; max-width: 52rem; color: #222; padding: 0 1rem; font-size: 10.5pt; }
h1 { font-size: 1.5rem; margin-bottom: 0.4rem; }
h2 { font-size: 1.15rem; margin-top: 1.6rem; border-bottom: 1px solid #bbb; padding-bottom: 0.15rem; break-after: avoid; page-break-after: avoid; }
dl.facts { display: grid; grid-template-columns: max-content 1fr; gap: 0.1rem 1rem; margin: 0.6rem 0 1rem; }
dl.facts dt { font-weight: bold; } dl.facts dd { margin: 0; }
table { border-collapse: collapse; width: 100%; margin: 0.5rem 0; font-size: 8.5pt; }
thead { display: table-header-group; }
tr { break-inside: avoid; page-break-inside: avoid; }
th, td { border: 1px solid #ccc; padding: 0.15rem 0.35rem; vertical-align: top; }
th { background: #f0f0f0; text-align: left; }
th.num, td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
figure { margin: 0.6rem 0; break-inside: avoid; page-break-inside: avoid; }
svg.plot { width: 100%; height: auto; }
p.note { color: #555; font-size: 8.5pt; }
@media print { body { margin: 0; max-width: none; padding: 0; } h2 { margin-top: 1rem; } }
";

/// The page: every block of the document in order.
pub fn render(blocks: &[Block], title: &str) -> String {
    let mut h = String::with_capacity(64 * 1024);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">");
    let _ = write!(
        h,
        "<title>{}</title><style>{STYLE}</style></head><body>",
        escape(title)
    );
    for block in blocks {
        match block {
            Block::Title(t) => {
                let _ = write!(h, "<h1>{}</h1>", escape(t));
            }
            Block::Heading(t) => {
                let _ = write!(h, "<h2>{}</h2>", escape(t));
            }
            Block::Paragraph(t) => {
                let _ = write!(h, "<p>{}</p>", escape(t));
            }
            Block::Note(t) => {
                let _ = write!(h, "<p class=\"note\">{}</p>", escape(t));
            }
            Block::Facts(facts) => {
                h.push_str("<dl class=\"facts\">");
                for (k, v) in facts {
                    let _ = write!(h, "<dt>{}</dt><dd>{}</dd>", escape(k), escape(v));
                }
                h.push_str("</dl>");
            }
            Block::Table(t) => table(&mut h, t),
            Block::Chart(plot) => {
                let _ = write!(h, "<figure>{}</figure>", render_with(plot, &CHART_STYLE));
            }
        }
    }
    h.push_str("</body></html>\n");
    h
}

fn table(h: &mut String, t: &Table) {
    let class = |a: Align| {
        if a == Align::Right {
            " class=\"num\""
        } else {
            ""
        }
    };
    h.push_str("<table><thead><tr>");
    for (title, align) in &t.columns {
        let _ = write!(h, "<th{}>{}</th>", class(*align), escape(title));
    }
    h.push_str("</tr></thead><tbody>");
    for row in &t.rows {
        h.push_str("<tr>");
        for (cell, (_, align)) in row.iter().zip(&t.columns) {
            let _ = write!(h, "<td{}>{}</td>", class(*align), escape(cell));
        }
        h.push_str("</tr>");
    }
    h.push_str("</tbody></table>");
}
