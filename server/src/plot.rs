//! A small server-side plotter, shared by the characterization report and the patient report:
//! axes with "nice" ticks, a legend, `line` (series against x), `xy` (paths in a plane, equal
//! axes) and `scatter` plots of [`Plot`].
//!
//! [`layout`] places everything once as a [`Figure`]: drawing [`Mark`]s in pixels, y down.
//! [`Figure::to_svg`] writes it as inline `<svg>` markup (no script, no external reference);
//! the patient report's PDF writer (`patient_report::pdf`) paints the same marks on a page, so
//! both forms show the same chart. [`render`] is layout and SVG with the default [`Style`].

use std::fmt::Write;

use exoarm_control::characterization::{Plot, Series};

/// Margins around the plotting area, px.
const LEFT: f64 = 70.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 34.0;
/// Axis labels and tick labels below the area, px.
const BELOW: f64 = 46.0;
/// One legend line, px.
const LEGEND_LINE: f64 = 17.0;
/// Font size of tick labels, axis labels and the legend, px.
pub const FONT_SIZE: f64 = 12.0;
/// Font size of the title, px.
const TITLE_SIZE: f64 = 14.0;
/// Dash pattern of dashed series, px on / off.
pub const DASH: [f64; 2] = [7.0, 4.0];
/// Series colours (colour-blind-safe "tab10"-like palette).
const PALETTE: [&str; 10] = [
    "#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];
const TEXT: &str = "#000000";
const MUTED: &str = "#666666";
const GRID: &str = "#dddddd";
const AXES: &str = "#333333";
const EMPTY_FRAME: &str = "#999999";

/// How a plot is drawn.
#[derive(Debug, Clone, Copy)]
pub struct Style {
    /// Overall width, px.
    pub width: f64,
    /// Height of the plotting area, px (the title, the axis labels and the legend add to it).
    pub area_height: f64,
    /// Which series are drawn dashed (reference curves that a measured one may cover).
    pub dashed: fn(&Series) -> bool,
    /// Marks every point of a `line` series (sparse series, e.g. one point per session).
    pub markers: bool,
    /// The palette entry of series `k` of the plot (e.g. a reference curve in the colour of
    /// the measured curve it belongs to).
    pub colour: fn(&Plot, usize) -> usize,
}

/// Series `k` in palette entry `k`.
pub fn colour_by_index(_: &Plot, k: usize) -> usize {
    k
}

impl Default for Style {
    /// The characterization report's: 680 px wide, a 340 px area, the thesis's figures dashed.
    fn default() -> Self {
        Self {
            width: 680.0,
            area_height: 340.0,
            dashed: thesis_dashed,
            markers: false,
            colour: colour_by_index,
        }
    }
}

/// The thesis's figures are drawn dashed, so that a twin curve on top of them leaves them
/// visible.
pub fn thesis_dashed(s: &Series) -> bool {
    s.name.starts_with("thesis")
}

/// Horizontal alignment of a [`Mark::Text`] on its point.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

/// One drawing primitive; coordinates in px from the figure's top-left corner, y down;
/// colours `#rrggbb`.
#[derive(Debug, Clone, PartialEq)]
pub enum Mark {
    /// A straight line.
    Line {
        from: (f64, f64),
        to: (f64, f64),
        colour: &'static str,
        width: f64,
        dashed: bool,
    },
    /// A rectangle's outline.
    Frame {
        x: f64,
        y: f64,
        w: f64,
        h: f64,
        colour: &'static str,
    },
    /// An open polyline (two points or more).
    Polyline {
        points: Vec<(f64, f64)>,
        colour: &'static str,
        width: f64,
        dashed: bool,
    },
    /// A filled circle.
    Dot {
        at: (f64, f64),
        r: f64,
        colour: &'static str,
    },
    /// Text on its baseline at `at`; `vertical` turns it 90° anticlockwise about `at`.
    Text {
        at: (f64, f64),
        text: String,
        anchor: Anchor,
        size: f64,
        bold: bool,
        colour: &'static str,
        vertical: bool,
    },
    /// The marks up to the next [`Mark::EndClip`] are clipped to this rectangle.
    Clip { x: f64, y: f64, w: f64, h: f64 },
    /// Ends the clipping of the last [`Mark::Clip`].
    EndClip,
}

/// A laid-out plot.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Size, px.
    pub width: f64,
    pub height: f64,
    /// The plot's title (also the SVG's accessible label).
    pub title: String,
    /// A stable fingerprint of the plot (unique clip-path ids when plots share a page).
    pub id: u64,
    /// What to draw, in order.
    pub marks: Vec<Mark>,
}

/// Escapes text for XML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A closed interval of data values.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Range {
    lo: f64,
    hi: f64,
}

impl Range {
    /// The range of the finite values, widened when empty or degenerate.
    fn of(values: impl Iterator<Item = f64>) -> Option<Range> {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in values.filter(|v| v.is_finite()) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        if !lo.is_finite() {
            return None;
        }
        if hi - lo <= f64::EPSILON * lo.abs().max(hi.abs()).max(1e-300) {
            let pad = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
            lo -= pad;
            hi += pad;
        }
        Some(Range { lo, hi })
    }

    fn span(&self) -> f64 {
        self.hi - self.lo
    }

    /// Widened to `span` around its centre.
    fn with_span(&self, span: f64) -> Range {
        let c = 0.5 * (self.lo + self.hi);
        Range {
            lo: c - 0.5 * span,
            hi: c + 0.5 * span,
        }
    }
}

/// A "nice" tick step (1, 2 or 5 × 10^k) giving about `target` intervals over `span`.
fn nice_step(span: f64, target: f64) -> f64 {
    let raw = span / target;
    let mag = 10f64.powf(raw.log10().floor());
    let f = raw / mag;
    let nice = if f < 1.5 {
        1.0
    } else if f < 3.0 {
        2.0
    } else if f < 7.0 {
        5.0
    } else {
        10.0
    };
    nice * mag
}

/// Ticks of `range` (outward-rounded to the step, which the axis then spans) and the step.
fn ticks(range: Range, target: f64) -> (Range, Vec<f64>, f64) {
    let step = nice_step(range.span(), target);
    let lo = (range.lo / step).floor() * step;
    let hi = (range.hi / step).ceil() * step;
    let n = ((hi - lo) / step).round() as usize;
    let values = (0..=n).map(|i| lo + i as f64 * step).collect();
    (Range { lo, hi }, values, step)
}

/// A tick label: as many decimals as the step needs.
fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let v = if v.abs() < 0.5 * step * 1e-6 { 0.0 } else { v };
    if v.abs() >= 1e6 || (v != 0.0 && v.abs() < 1e-4) {
        format!("{v:.2e}")
    } else {
        format!("{v:.decimals$}")
    }
}

fn unit_label(series: &[Series], pick: fn(&Series) -> &str) -> String {
    let mut units: Vec<&str> = series.iter().map(pick).filter(|u| !u.is_empty()).collect();
    units.dedup();
    units.join(", ")
}

fn text(at: (f64, f64), s: impl Into<String>, anchor: Anchor) -> Mark {
    styled_text(at, s, anchor, TEXT, false)
}

fn styled_text(
    at: (f64, f64),
    s: impl Into<String>,
    anchor: Anchor,
    colour: &'static str,
    vertical: bool,
) -> Mark {
    Mark::Text {
        at,
        text: s.into(),
        anchor,
        size: FONT_SIZE,
        bold: false,
        colour,
        vertical,
    }
}

/// Lays `plot` out with `style`.
pub fn layout(plot: &Plot, style: &Style) -> Figure {
    let width = style.width;
    let area_h = style.area_height;
    let equal = plot.kind == "xy";
    let scatter = plot.kind == "scatter";
    let xr = Range::of(plot.series.iter().flat_map(|s| s.x.iter().copied()));
    let yr = Range::of(plot.series.iter().flat_map(|s| s.y.iter().copied()));
    let legend_h = LEGEND_LINE * plot.series.len() as f64 + 6.0;
    let height = TOP + area_h + BELOW + legend_h;
    let area_w = width - LEFT - RIGHT;
    let mut marks = vec![Mark::Text {
        at: (width / 2.0, 20.0),
        text: plot.title.clone(),
        anchor: Anchor::Middle,
        size: TITLE_SIZE,
        bold: true,
        colour: TEXT,
        vertical: false,
    }];
    let figure = |marks| Figure {
        width,
        height,
        title: plot.title.clone(),
        id: fingerprint(plot),
        marks,
    };
    let (Some(xr), Some(yr)) = (xr, yr) else {
        marks.push(Mark::Frame {
            x: LEFT,
            y: TOP,
            w: area_w,
            h: area_h,
            colour: EMPTY_FRAME,
        });
        marks.push(styled_text(
            (LEFT + area_w / 2.0, TOP + area_h / 2.0),
            "no data",
            Anchor::Middle,
            MUTED,
            false,
        ));
        return figure(marks);
    };

    let Axes {
        x: xr,
        x_ticks: xticks,
        x_step: xstep,
        y: yr,
        y_ticks: yticks,
        y_step: ystep,
    } = Axes::new(equal, xr, yr, area_w, area_h);
    let px = |x: f64| LEFT + (x - xr.lo) / xr.span() * area_w;
    let py = |y: f64| TOP + area_h - (y - yr.lo) / yr.span() * area_h;
    let grid = |from, to| Mark::Line {
        from,
        to,
        colour: GRID,
        width: 1.0,
        dashed: false,
    };

    // Grid, frame, tick labels and axis labels.
    for x in &xticks {
        marks.push(grid((px(*x), TOP), (px(*x), TOP + area_h)));
    }
    for y in &yticks {
        marks.push(grid((LEFT, py(*y)), (LEFT + area_w, py(*y))));
    }
    marks.push(Mark::Frame {
        x: LEFT,
        y: TOP,
        w: area_w,
        h: area_h,
        colour: AXES,
    });
    for x in &xticks {
        marks.push(text(
            (px(*x), TOP + area_h + 15.0),
            tick_label(*x, xstep),
            Anchor::Middle,
        ));
    }
    for y in &yticks {
        marks.push(text(
            (LEFT - 5.0, py(*y) + 4.0),
            tick_label(*y, ystep),
            Anchor::End,
        ));
    }
    marks.push(text(
        (LEFT + area_w / 2.0, TOP + area_h + 34.0),
        unit_label(&plot.series, |s| &s.x_unit),
        Anchor::Middle,
    ));
    marks.push(styled_text(
        (16.0, TOP + area_h / 2.0),
        unit_label(&plot.series, |s| &s.y_unit),
        Anchor::Middle,
        TEXT,
        true,
    ));

    // Data, clipped to the area.
    marks.push(Mark::Clip {
        x: LEFT,
        y: TOP,
        w: area_w,
        h: area_h,
    });
    // Dashed (reference) series last, on top of any measured curve that coincides with them.
    let mut order: Vec<(usize, &Series)> = plot.series.iter().enumerate().collect();
    order.sort_by_key(|(_, s)| (style.dashed)(s));
    for (k, s) in order {
        let colour = PALETTE[(style.colour)(plot, k) % PALETTE.len()];
        let dashed = (style.dashed)(s);
        let finite: Vec<(f64, f64)> =
            s.x.iter()
                .zip(&s.y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(x, y)| (px(*x), py(*y)))
                .collect();
        if scatter {
            marks.extend(finite.iter().map(|&at| Mark::Dot { at, r: 2.0, colour }));
            continue;
        }
        // One polyline per run of finite points (a NaN breaks the line).
        let mut run: Vec<(f64, f64)> = Vec::new();
        let flush = |run: &mut Vec<(f64, f64)>, marks: &mut Vec<Mark>| {
            if run.len() >= 2 {
                marks.push(Mark::Polyline {
                    points: std::mem::take(run),
                    colour,
                    width: 1.6,
                    dashed,
                });
            }
            run.clear();
        };
        for (x, y) in s.x.iter().zip(&s.y) {
            if x.is_finite() && y.is_finite() {
                run.push((px(*x), py(*y)));
            } else {
                flush(&mut run, &mut marks);
            }
        }
        flush(&mut run, &mut marks);
        if style.markers || finite.len() == 1 {
            // A single point would not show as a line: mark it.
            let r = if finite.len() == 1 { 3.0 } else { 2.5 };
            marks.extend(finite.iter().map(|&at| Mark::Dot { at, r, colour }));
        }
    }
    marks.push(Mark::EndClip);

    // Legend below the axes.
    let mut y = TOP + area_h + BELOW + 8.0;
    for (k, s) in plot.series.iter().enumerate() {
        let colour = PALETTE[(style.colour)(plot, k) % PALETTE.len()];
        if scatter {
            marks.push(Mark::Dot {
                at: (LEFT + 9.0, y - 4.0),
                r: 4.0,
                colour,
            });
        } else {
            marks.push(Mark::Line {
                from: (LEFT, y - 4.0),
                to: (LEFT + 18.0, y - 4.0),
                colour,
                width: 2.5,
                dashed: (style.dashed)(s),
            });
        }
        marks.push(text((LEFT + 24.0, y), s.name.clone(), Anchor::Start));
        y += LEGEND_LINE;
    }
    figure(marks)
}

/// Renders `plot` as an inline `<svg>` element with the default [`Style`].
pub fn render(plot: &Plot) -> String {
    render_with(plot, &Style::default())
}

/// Renders `plot` as an inline `<svg>` element with `style`.
pub fn render_with(plot: &Plot, style: &Style) -> String {
    layout(plot, style).to_svg()
}

impl Figure {
    /// The figure as an inline `<svg>` element (class `plot`, scales with its container).
    pub fn to_svg(&self) -> String {
        let mut svg = String::with_capacity(256 + 96 * self.marks.len());
        let _ = write!(
            svg,
            r#"<svg xmlns="http://www.w3.org/2000/svg" class="plot" viewBox="0 0 {w} {h}" width="{w}" height="{h}" role="img" aria-label="{title}" font-family="sans-serif" font-size="{FONT_SIZE}">"#,
            w = self.width,
            h = self.height,
            title = escape(&self.title)
        );
        let dash = |dashed: bool| {
            if dashed {
                format!(r#" stroke-dasharray="{} {}""#, DASH[0], DASH[1])
            } else {
                String::new()
            }
        };
        let mut clips = 0;
        for mark in &self.marks {
            match mark {
                Mark::Line {
                    from,
                    to,
                    colour,
                    width,
                    dashed,
                } => {
                    let _ = write!(
                        svg,
                        r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-width="{width}"{}/>"#,
                        from.0,
                        from.1,
                        to.0,
                        to.1,
                        dash(*dashed)
                    );
                }
                Mark::Frame { x, y, w, h, colour } => {
                    let _ = write!(
                        svg,
                        r#"<rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}" fill="none" stroke="{colour}"/>"#
                    );
                }
                Mark::Polyline {
                    points,
                    colour,
                    width,
                    dashed,
                } => {
                    let _ = write!(
                        svg,
                        r#"<polyline fill="none" stroke="{colour}" stroke-width="{width}" stroke-linejoin="round"{} points=""#,
                        dash(*dashed)
                    );
                    for (k, (x, y)) in points.iter().enumerate() {
                        let sep = if k == 0 { "" } else { " " };
                        let _ = write!(svg, "{sep}{x:.1},{y:.1}");
                    }
                    svg.push_str("\"/>");
                }
                Mark::Dot { at, r, colour } => {
                    let _ = write!(
                        svg,
                        r#"<circle cx="{:.1}" cy="{:.1}" r="{r}" fill="{colour}"/>"#,
                        at.0, at.1
                    );
                }
                Mark::Text {
                    at,
                    text,
                    anchor,
                    size,
                    bold,
                    colour,
                    vertical,
                } => {
                    let _ = write!(svg, r#"<text x="{:.1}" y="{:.1}""#, at.0, at.1);
                    match anchor {
                        Anchor::Start => {}
                        Anchor::Middle => svg.push_str(r#" text-anchor="middle""#),
                        Anchor::End => svg.push_str(r#" text-anchor="end""#),
                    }
                    if *size != FONT_SIZE {
                        let _ = write!(svg, r#" font-size="{size}""#);
                    }
                    if *bold {
                        svg.push_str(r#" font-weight="bold""#);
                    }
                    if *colour != TEXT {
                        let _ = write!(svg, r#" fill="{colour}""#);
                    }
                    if *vertical {
                        let _ = write!(svg, r#" transform="rotate(-90 {:.1} {:.1})""#, at.0, at.1);
                    }
                    let _ = write!(svg, ">{}</text>", escape(text));
                }
                Mark::Clip { x, y, w, h } => {
                    clips += 1;
                    let id = format!("clip{:016x}-{clips}", self.id);
                    let _ = write!(
                        svg,
                        r#"<clipPath id="{id}"><rect x="{x:.1}" y="{y:.1}" width="{w:.1}" height="{h:.1}"/></clipPath><g clip-path="url(#{id})">"#
                    );
                }
                Mark::EndClip => svg.push_str("</g>"),
            }
        }
        svg.push_str("</svg>");
        svg
    }
}

/// Axis ranges and ticks of a plot.
#[derive(Debug, Clone, PartialEq)]
struct Axes {
    x: Range,
    x_ticks: Vec<f64>,
    x_step: f64,
    y: Range,
    y_ticks: Vec<f64>,
    y_step: f64,
}

impl Axes {
    /// Ticks rounded outward; with `equal`, one scale (data units per pixel) and one tick step
    /// for both axes, the data centred.
    fn new(equal: bool, xr: Range, yr: Range, area_w: f64, area_h: f64) -> Self {
        if equal {
            let scale = (xr.span() / area_w).max(yr.span() / area_h) * 1.04;
            let (x, y) = (xr.with_span(scale * area_w), yr.with_span(scale * area_h));
            let step = nice_step(x.span(), 8.0).max(nice_step(y.span(), 5.0));
            Self {
                x,
                x_ticks: inner_ticks(x, step),
                x_step: step,
                y,
                y_ticks: inner_ticks(y, step),
                y_step: step,
            }
        } else {
            // A little room so that no data sits on the frame.
            let pad = |r: Range| r.with_span(1.03 * r.span());
            let (x, x_ticks, x_step) = ticks(xr, 8.0);
            let (y, y_ticks, y_step) = ticks(pad(yr), 6.0);
            Self {
                x,
                x_ticks,
                x_step,
                y,
                y_ticks,
                y_step,
            }
        }
    }
}

/// The multiples of `step` inside `range`.
fn inner_ticks(range: Range, step: f64) -> Vec<f64> {
    let mut values = Vec::new();
    let mut v = (range.lo / step).ceil() * step;
    while v <= range.hi + 1e-9 * step {
        values.push(v);
        v += step;
    }
    values
}

/// A stable id for the plot's clip paths (several plots share one page).
fn fingerprint(plot: &Plot) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    plot.title.hash(&mut h);
    plot.kind.hash(&mut h);
    for s in &plot.series {
        s.name.hash(&mut h);
        s.x.len().hash(&mut h);
    }
    h.finish()
}

/// A figure with about four significant digits (no exponent for everyday magnitudes).
pub fn format_number(v: f64) -> String {
    if !v.is_finite() {
        return "—".to_owned();
    }
    if v == 0.0 {
        return "0".to_owned();
    }
    let a = v.abs();
    if !(1e-3..1e6).contains(&a) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_have_about_four_significant_digits() {
        assert_eq!(format_number(72.4097), "72.41");
        assert_eq!(format_number(0.01543), "0.01543");
        assert_eq!(format_number(452.389), "452.4");
        assert_eq!(format_number(1234567.0), "1.235e6");
        assert_eq!(format_number(0.0), "0");
        assert_eq!(format_number(f64::NAN), "—");
    }

    const AREA_HEIGHT: f64 = 340.0;

    fn series(name: &str, x: Vec<f64>, y: Vec<f64>) -> Series {
        Series {
            name: name.into(),
            x_unit: "mm".into(),
            y_unit: "mm".into(),
            x,
            y,
        }
    }

    #[test]
    fn nice_steps_are_1_2_5() {
        assert_eq!(nice_step(10.0, 5.0), 2.0);
        assert_eq!(nice_step(170.0, 8.0), 20.0);
        assert_eq!(nice_step(0.3, 6.0), 0.05);
        let (r, t, _) = ticks(Range { lo: 0.0, hi: 170.0 }, 8.0);
        assert_eq!((r.lo, r.hi), (0.0, 180.0));
        assert_eq!(t.len(), 10);
        assert_eq!(tick_label(0.05, 0.05), "0.05");
        assert_eq!(tick_label(-1e-17, 0.05), "0.00");
        assert_eq!(tick_label(120.0, 20.0), "120");
    }

    #[test]
    fn every_kind_renders_escaped_with_a_legend_and_survives_bad_data() {
        for kind in ["line", "xy", "scatter"] {
            let plot = Plot {
                title: "a < b & \"c\"".into(),
                kind: kind.into(),
                series: vec![
                    series(
                        "one",
                        vec![0.0, 1.0, f64::NAN, 3.0],
                        vec![0.0, 1.0, 2.0, 9.0],
                    ),
                    series("<two>", vec![5.0], vec![5.0]),
                ],
            };
            let svg = render(&plot);
            assert!(svg.starts_with("<svg") && svg.ends_with("</svg>"), "{kind}");
            assert!(svg.contains("a &lt; b &amp; &quot;c&quot;"));
            assert!(svg.contains("&lt;two&gt;"));
            assert!(
                !svg.contains("NaN") && !svg.contains("inf"),
                "{kind}: {svg}"
            );
            assert_eq!(
                svg.matches("<g clip-path").count(),
                svg.matches("</g>").count()
            );
        }
        // Nothing finite, or a single value: still a valid picture.
        let empty = Plot {
            title: "empty".into(),
            kind: "line".into(),
            series: vec![series("none", vec![f64::NAN], vec![1.0])],
        };
        assert!(render(&empty).contains("no data"));
        let flat = Plot {
            title: "flat".into(),
            kind: "xy".into(),
            series: vec![series("p", vec![2.0, 2.0], vec![3.0, 3.0])],
        };
        assert!(!render(&flat).contains("NaN"));
    }

    #[test]
    fn the_style_sets_the_size_the_dashes_and_the_markers() {
        let plot = Plot {
            title: "t".into(),
            kind: "line".into(),
            series: vec![
                series("measured", vec![0.0, 1.0, 2.0], vec![1.0, 2.0, 3.0]),
                series("norm", vec![0.0, 2.0], vec![2.0, 2.0]),
            ],
        };
        let style = Style {
            width: 500.0,
            area_height: 200.0,
            dashed: |s| s.name == "norm",
            markers: true,
            colour: |_, _| 3,
        };
        let figure = layout(&plot, &style);
        assert_eq!(figure.width, 500.0);
        assert_eq!(figure.height, TOP + 200.0 + BELOW + 2.0 * LEGEND_LINE + 6.0);
        let dashed: Vec<bool> = figure
            .marks
            .iter()
            .filter_map(|m| match m {
                Mark::Polyline { dashed, .. } => Some(*dashed),
                _ => None,
            })
            .collect();
        // The reference last, dashed.
        assert_eq!(dashed, [false, true]);
        let dots = figure
            .marks
            .iter()
            .filter(|m| matches!(m, Mark::Dot { .. }))
            .count();
        assert_eq!(dots, 5);
        let svg = figure.to_svg();
        assert!(svg.contains(r#"stroke-dasharray="7 4""#));
        assert!(svg.contains(PALETTE[3]) && !svg.contains(PALETTE[0]));
        assert!(!render(&plot).contains("stroke-dasharray"));
    }

    #[test]
    fn equal_axes_use_one_scale() {
        let area_w = 680.0 - LEFT - RIGHT;
        let a = Axes::new(
            true,
            Range {
                lo: -200.0,
                hi: 200.0,
            },
            Range {
                lo: -100.0,
                hi: 100.0,
            },
            area_w,
            AREA_HEIGHT,
        );
        assert!((a.x.span() / area_w - a.y.span() / AREA_HEIGHT).abs() < 1e-12);
        assert!(a.x.lo <= -200.0 && a.x.hi >= 200.0 && a.y.lo <= -100.0 && a.y.hi >= 100.0);
        assert_eq!(a.x_step, a.y_step);
        assert!(a.x_ticks.contains(&0.0) && a.y_ticks.contains(&0.0));
        let line = Axes::new(
            false,
            Range {
                lo: -200.0,
                hi: 200.0,
            },
            Range {
                lo: -100.0,
                hi: 100.0,
            },
            area_w,
            AREA_HEIGHT,
        );
        assert_ne!(line.x.span() / area_w, line.y.span() / AREA_HEIGHT);
    }
}
