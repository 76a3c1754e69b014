//! The report as a PDF (A4 portrait), written in-process with `pdf-writer`: the same blocks
//! as the HTML page, the charts painted from the same laid-out figures as its SVG
//! (`crate::plot::layout`), content streams Flate-compressed.
//!
//! Text is in embedded Unicode fonts so that every patient name renders, whatever its
//! script: [`fonts`] (DejaVu Sans, a CJK fallback, the choice per grapheme cluster),
//! [`shaping`] (bidi reordering and `rustybuzz` shaping, which also gives every width the
//! layout uses), [`embed`] (subset Type 0 fonts with ToUnicode maps, so the text copies out).

mod embed;
mod fonts;
mod shaping;

use pdf_writer::{Content, Filter, Finish, Pdf, Rect, Ref, TextStr};
use unicode_segmentation::UnicodeSegmentation;

use self::embed::DocumentFonts;
use super::document::{Align, Block, CHART_STYLE, Table};
use crate::plot::{Anchor, DASH, Figure, Mark, layout};

/// A4 in points.
const PAGE_W: f32 = 595.28;
const PAGE_H: f32 = 841.89;
const MARGIN_X: f32 = 42.0;
const MARGIN_TOP: f32 = 46.0;
const MARGIN_BOTTOM: f32 = 50.0;
const BODY_W: f32 = PAGE_W - 2.0 * MARGIN_X;

const TITLE_SIZE: f32 = 17.0;
const HEADING_SIZE: f32 = 12.0;
const BODY_SIZE: f32 = 9.5;
const NOTE_SIZE: f32 = 7.5;
const TABLE_SIZES: [f32; 4] = [7.5, 6.8, 6.2, 5.6];
const CELL_PAD: f32 = 2.5;

/// A rendered PDF and its page count.
#[derive(Debug, Clone)]
pub struct RenderedPdf {
    pub bytes: Vec<u8>,
    pub pages: usize,
}

/// Width of `s` shaped in the regular or bold faces at `size_pt`, pt: the width it is drawn
/// at (`shaping`), so what layout measured is what the page shows.
fn text_width_pt(s: &str, size_pt: f32, bold: bool) -> f32 {
    shaping::shape(s, bold).width_em() * size_pt
}

/// Breaks `s` into lines no wider than `width_pt` at its spaces; a word wider than a line (a
/// long name in a script written without spaces, such as Chinese) is cut between grapheme
/// clusters.
fn wrap(s: &str, size_pt: f32, bold: bool, width_pt: f32) -> Vec<String> {
    let fits = |line: &str| text_width_pt(line, size_pt, bold) <= width_pt;
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in s.split_whitespace() {
        let candidate = if line.is_empty() {
            word.to_owned()
        } else {
            format!("{line} {word}")
        };
        if fits(&candidate) {
            line = candidate;
            continue;
        }
        if !line.is_empty() {
            lines.push(std::mem::take(&mut line));
        }
        if fits(word) {
            line = word.to_owned();
            continue;
        }
        for cluster in word.graphemes(true) {
            let next = format!("{line}{cluster}");
            if !line.is_empty() && !fits(&next) {
                lines.push(std::mem::replace(&mut line, cluster.to_owned()));
            } else {
                line = next;
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

/// Draws `s` with its baseline at `baseline` (from the top of the page) and its left end at
/// `x`, in the grey `grey`.
#[allow(clippy::too_many_arguments)]
fn draw_text(
    content: &mut Content,
    fonts: &mut DocumentFonts,
    x: f32,
    baseline: f32,
    size_pt: f32,
    bold: bool,
    grey: f32,
    s: &str,
) {
    let line = shaping::shape(s, bold);
    content
        .set_fill_gray(grey)
        .begin_text()
        .next_line(x, PAGE_H - baseline);
    fonts.show(content, &line, size_pt);
    content.end_text();
}

fn rgb(hex: &str) -> (f32, f32, f32) {
    let channel = |k: usize| {
        hex.get(1 + 2 * k..3 + 2 * k)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .map_or(0.0, |v| f32::from(v) / 255.0)
    };
    (channel(0), channel(1), channel(2))
}

/// The page being filled and the finished ones.
struct Writer {
    pages: Vec<Content>,
    page: Content,
    /// Distance of the cursor from the top of the page, pt.
    y: f32,
    /// The glyphs drawn so far, embedded once every page is written.
    fonts: DocumentFonts,
}

impl Writer {
    fn new() -> Self {
        Self {
            pages: Vec::new(),
            page: Content::new(),
            y: MARGIN_TOP,
            fonts: DocumentFonts::default(),
        }
    }

    fn new_page(&mut self) {
        let page = std::mem::replace(&mut self.page, Content::new());
        self.pages.push(page);
        self.y = MARGIN_TOP;
    }

    /// Starts a new page unless `height` fits below the cursor.
    fn ensure(&mut self, height: f32) {
        if self.y + height > PAGE_H - MARGIN_BOTTOM && self.y > MARGIN_TOP + 1.0 {
            self.new_page();
        }
    }

    /// Text with its baseline at `baseline` (from the top of the page).
    fn text(&mut self, x: f32, baseline: f32, size: f32, bold: bool, grey: f32, s: &str) {
        draw_text(
            &mut self.page,
            &mut self.fonts,
            x,
            baseline,
            size,
            bold,
            grey,
            s,
        );
    }

    fn hline(&mut self, x0: f32, x1: f32, at: f32, grey: f32, width: f32) {
        self.page
            .set_stroke_gray(grey)
            .set_line_width(width)
            .move_to(x0, PAGE_H - at)
            .line_to(x1, PAGE_H - at)
            .stroke();
    }

    fn paragraph(&mut self, s: &str, size: f32, grey: f32) {
        let leading = size * 1.32;
        for line in wrap(s, size, false, BODY_W) {
            self.ensure(leading);
            self.y += leading;
            self.text(MARGIN_X, self.y - 0.28 * size, size, false, grey, &line);
        }
        self.y += 0.45 * size;
    }

    fn block(&mut self, block: &Block) {
        match block {
            Block::Title(t) => {
                self.y += TITLE_SIZE;
                self.text(MARGIN_X, self.y, TITLE_SIZE, true, 0.0, t);
                self.y += 10.0;
            }
            Block::Heading(t) => {
                // Keep a heading with at least a few lines of what follows.
                self.ensure(HEADING_SIZE + 70.0);
                self.y += 10.0 + HEADING_SIZE;
                self.text(MARGIN_X, self.y, HEADING_SIZE, true, 0.0, t);
                self.y += 4.0;
                self.hline(MARGIN_X, PAGE_W - MARGIN_X, self.y, 0.7, 0.6);
                self.y += 6.0;
            }
            Block::Paragraph(t) => self.paragraph(t, BODY_SIZE, 0.1),
            Block::Note(t) => self.paragraph(t, NOTE_SIZE, 0.35),
            Block::Facts(facts) => {
                let label_w = facts
                    .iter()
                    .map(|(k, _)| text_width_pt(k, BODY_SIZE, true))
                    .fold(0.0, f32::max)
                    + 12.0;
                for (k, v) in facts {
                    let lines = wrap(v, BODY_SIZE, false, BODY_W - label_w);
                    self.ensure(lines.len() as f32 * 12.5);
                    self.y += 12.5;
                    self.text(MARGIN_X, self.y - 3.0, BODY_SIZE, true, 0.0, k);
                    for (i, line) in lines.iter().enumerate() {
                        if i > 0 {
                            self.y += 12.5;
                        }
                        self.text(
                            MARGIN_X + label_w,
                            self.y - 3.0,
                            BODY_SIZE,
                            false,
                            0.1,
                            line,
                        );
                    }
                }
                self.y += 6.0;
            }
            Block::Table(t) => self.table(t),
            Block::Chart(plot) => self.figure(&layout(plot, &CHART_STYLE)),
        }
    }

    fn table(&mut self, t: &Table) {
        if t.columns.is_empty() {
            return;
        }
        let (size, widths) = column_widths(t);
        let leading = size * 1.25;
        let wrapped_row = |cells: &[String], bold: bool| -> Vec<Vec<String>> {
            cells
                .iter()
                .zip(&widths)
                .map(|(c, w)| wrap(c, size, bold, w - 2.0 * CELL_PAD))
                .collect()
        };
        let header: Vec<String> = t.columns.iter().map(|(h, _)| h.clone()).collect();
        let header_lines = wrapped_row(&header, true);
        let height = |lines: &[Vec<String>]| {
            lines.iter().map(Vec::len).max().unwrap_or(1) as f32 * leading + 2.0 * CELL_PAD
        };
        let header_h = height(&header_lines);
        self.ensure(header_h + leading + 2.0 * CELL_PAD);
        self.y += 2.0;
        self.row(&header_lines, &widths, &t.columns, size, true);
        for row in &t.rows {
            let lines = wrapped_row(row, false);
            let h = height(&lines);
            if self.y + h > PAGE_H - MARGIN_BOTTOM {
                self.new_page();
                self.row(&header_lines, &widths, &t.columns, size, true);
            }
            self.row(&lines, &widths, &t.columns, size, false);
        }
        self.y += 8.0;
    }

    fn row(
        &mut self,
        cells: &[Vec<String>],
        widths: &[f32],
        columns: &[(String, Align)],
        size: f32,
        header: bool,
    ) {
        let leading = size * 1.25;
        let h = cells.iter().map(Vec::len).max().unwrap_or(1) as f32 * leading + 2.0 * CELL_PAD;
        let total: f32 = widths.iter().sum();
        let top = self.y;
        if header {
            self.page
                .set_fill_gray(0.93)
                .rect(MARGIN_X, PAGE_H - top - h, total, h)
                .fill_nonzero();
        }
        let mut x = MARGIN_X;
        for ((lines, w), (_, align)) in cells.iter().zip(widths).zip(columns) {
            for (i, line) in lines.iter().enumerate() {
                let baseline = top + CELL_PAD + (i as f32 + 1.0) * leading - 0.3 * size;
                let tx = match align {
                    Align::Left => x + CELL_PAD,
                    Align::Right => x + w - CELL_PAD - text_width_pt(line, size, header),
                };
                self.text(tx, baseline, size, header, 0.05, line);
            }
            x += w;
        }
        // Cell borders.
        self.page.set_stroke_gray(0.78).set_line_width(0.4);
        self.page
            .rect(MARGIN_X, PAGE_H - top - h, total, h)
            .stroke();
        let mut x = MARGIN_X;
        for w in &widths[..widths.len() - 1] {
            x += w;
            self.page
                .move_to(x, PAGE_H - top)
                .line_to(x, PAGE_H - top - h)
                .stroke();
        }
        self.y += h;
    }

    fn figure(&mut self, figure: &Figure) {
        let scale = BODY_W / figure.width as f32;
        let height = figure.height as f32 * scale;
        self.ensure(height + 6.0);
        let top = self.y + 3.0;
        let px = |x: f64| MARGIN_X + x as f32 * scale;
        let py = |y: f64| PAGE_H - (top + y as f32 * scale);
        let c = &mut self.page;
        let fonts = &mut self.fonts;
        c.save_state();
        for mark in &figure.marks {
            match mark {
                Mark::Line {
                    from,
                    to,
                    colour,
                    width,
                    dashed,
                } => {
                    stroke_style(c, colour, *width as f32 * scale, *dashed, scale);
                    c.move_to(px(from.0), py(from.1))
                        .line_to(px(to.0), py(to.1))
                        .stroke();
                }
                Mark::Frame { x, y, w, h, colour } => {
                    stroke_style(c, colour, 0.8 * scale, false, scale);
                    c.rect(px(*x), py(*y + *h), *w as f32 * scale, *h as f32 * scale)
                        .stroke();
                }
                Mark::Polyline {
                    points,
                    colour,
                    width,
                    dashed,
                } => {
                    let Some(first) = points.first() else {
                        continue;
                    };
                    stroke_style(c, colour, *width as f32 * scale, *dashed, scale);
                    c.move_to(px(first.0), py(first.1));
                    for p in &points[1..] {
                        c.line_to(px(p.0), py(p.1));
                    }
                    c.stroke();
                }
                Mark::Dot { at, r, colour } => {
                    let (red, green, blue) = rgb(colour);
                    c.set_fill_rgb(red, green, blue);
                    circle(c, px(at.0), py(at.1), *r as f32 * scale);
                    c.fill_nonzero();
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
                    let size = *size as f32 * scale;
                    let line = shaping::shape(text, *bold);
                    let w = line.width_em() * size;
                    let shift = match anchor {
                        Anchor::Start => 0.0,
                        Anchor::Middle => 0.5 * w,
                        Anchor::End => w,
                    };
                    let (x, y) = (px(at.0), py(at.1));
                    let matrix = if *vertical {
                        [0.0, 1.0, -1.0, 0.0, x, y - shift]
                    } else {
                        [1.0, 0.0, 0.0, 1.0, x - shift, y]
                    };
                    let (red, green, blue) = rgb(colour);
                    c.set_fill_rgb(red, green, blue)
                        .begin_text()
                        .set_text_matrix(matrix);
                    fonts.show(c, &line, size);
                    c.end_text();
                }
                Mark::Clip { x, y, w, h } => {
                    c.save_state()
                        .rect(px(*x), py(*y + *h), *w as f32 * scale, *h as f32 * scale)
                        .clip_nonzero()
                        .end_path();
                }
                Mark::EndClip => {
                    c.restore_state();
                }
            }
        }
        c.restore_state();
        self.y = top + height + 6.0;
    }
}

fn stroke_style(c: &mut Content, colour: &str, width: f32, dashed: bool, scale: f32) {
    let (r, g, b) = rgb(colour);
    c.set_stroke_rgb(r, g, b).set_line_width(width);
    if dashed {
        c.set_dash_pattern([DASH[0] as f32 * scale, DASH[1] as f32 * scale], 0.0);
    } else {
        c.set_dash_pattern([], 0.0);
    }
}

/// A circle as four cubic Béziers.
fn circle(c: &mut Content, x: f32, y: f32, r: f32) {
    const K: f32 = 0.552_284_8;
    let k = K * r;
    c.move_to(x + r, y)
        .cubic_to(x + r, y + k, x + k, y + r, x, y + r)
        .cubic_to(x - k, y + r, x - r, y + k, x - r, y)
        .cubic_to(x - r, y - k, x - k, y - r, x, y - r)
        .cubic_to(x + k, y - r, x + r, y - k, x + r, y)
        .close_path();
}

/// Column widths that fill the body width and the font size that lets the numbers fit:
/// numeric columns keep their natural width, text columns share the rest (and wrap).
fn column_widths(t: &Table) -> (f32, Vec<f32>) {
    let natural = |size: f32| -> Vec<f32> {
        t.columns
            .iter()
            .enumerate()
            .map(|(i, (title, _))| {
                let cells = t
                    .rows
                    .iter()
                    .filter_map(|r| r.get(i))
                    .map(|c| text_width_pt(c, size, false))
                    .fold(0.0, f32::max);
                // Headers may wrap onto two lines at their widest word.
                let header = title
                    .split_whitespace()
                    .map(|w| text_width_pt(w, size, true))
                    .fold(0.0, f32::max)
                    .max(0.55 * text_width_pt(title, size, true));
                cells.max(header) + 2.0 * CELL_PAD + 1.0
            })
            .collect()
    };
    for (k, &size) in TABLE_SIZES.iter().enumerate() {
        let nat = natural(size);
        let total: f32 = nat.iter().sum();
        if total <= BODY_W {
            // Spread the slack over the text columns (or all, if none).
            let text: f32 = t
                .columns
                .iter()
                .zip(&nat)
                .filter(|((_, a), _)| *a == Align::Left)
                .map(|(_, w)| w)
                .sum();
            let slack = BODY_W - total;
            let widths = t
                .columns
                .iter()
                .zip(&nat)
                .map(|((_, a), w)| {
                    if text > 0.0 {
                        if *a == Align::Left {
                            w + slack * w / text
                        } else {
                            *w
                        }
                    } else {
                        w + slack / nat.len() as f32
                    }
                })
                .collect();
            return (size, widths);
        }
        let numeric: f32 = t
            .columns
            .iter()
            .zip(&nat)
            .filter(|((_, a), _)| *a == Align::Right)
            .map(|(_, w)| w)
            .sum();
        // Text columns wrap, but not inside a word: each gets its longest word, the rest of
        // the room is shared in proportion to what more they would need.
        let room = BODY_W - numeric;
        let longest: Vec<f32> = t
            .columns
            .iter()
            .enumerate()
            .map(|(i, (title, a))| {
                if *a == Align::Right {
                    return 0.0;
                }
                let words = |s: &str| {
                    s.split_whitespace()
                        .map(|w| text_width_pt(w, size, false))
                        .fold(0.0, f32::max)
                };
                t.rows
                    .iter()
                    .filter_map(|r| r.get(i))
                    .map(|c| words(c))
                    .fold(words(title), f32::max)
                    + 2.0 * CELL_PAD
                    + 1.0
            })
            .collect();
        let minimum: f32 = longest.iter().sum();
        let fit = room >= minimum;
        if fit || k == TABLE_SIZES.len() - 1 {
            let extra: f32 = t
                .columns
                .iter()
                .zip(nat.iter().zip(&longest))
                .filter(|((_, a), _)| *a == Align::Left)
                .map(|(_, (n, l))| n - l)
                .sum();
            let widths: Vec<f32> = t
                .columns
                .iter()
                .zip(nat.iter().zip(&longest))
                .map(|((_, a), (n, l))| match (a, fit) {
                    (Align::Right, true) => *n,
                    (Align::Left, true) => l + (room - minimum) * (n - l) / extra.max(1e-3),
                    // Nothing fits: scale every column.
                    (_, false) => n * BODY_W / total,
                })
                .collect();
            return (size, widths);
        }
    }
    let n = t.columns.len() as f32;
    (
        TABLE_SIZES[TABLE_SIZES.len() - 1],
        vec![BODY_W / n; t.columns.len()],
    )
}

/// Writes `blocks` as a PDF; `title` goes to the document info and `footer` under every page
/// (with the page number).
pub fn render(blocks: &[Block], title: &str, footer: &str) -> RenderedPdf {
    let mut w = Writer::new();
    for block in blocks {
        w.block(block);
    }
    let last = std::mem::replace(&mut w.page, Content::new());
    w.pages.push(last);
    let n = w.pages.len();

    // Footers first: every glyph must be drawn before the fonts are subset.
    for (i, content) in w.pages.iter_mut().enumerate() {
        let footer_text = format!("{footer} — page {} of {n}", i + 1);
        draw_text(
            content,
            &mut w.fonts,
            MARGIN_X,
            PAGE_H - (MARGIN_BOTTOM - 22.0),
            NOTE_SIZE,
            false,
            0.4,
            &footer_text,
        );
    }

    let mut pdf = Pdf::new();
    let catalog = Ref::new(1);
    let tree = Ref::new(2);
    let info = Ref::new(3);
    let first_font = Ref::new(4);
    let fonts = w.fonts.resources(first_font);
    let first_page = first_font.get() + embed::OBJECTS_PER_FONT * fonts.len() as i32;
    let page_ids: Vec<Ref> = (0..n)
        .map(|i| Ref::new(first_page + 2 * i as i32))
        .collect();
    pdf.catalog(catalog).pages(tree);
    pdf.pages(tree)
        .kids(page_ids.iter().copied())
        .count(n as i32);
    pdf.document_info(info)
        .title(TextStr(title))
        .producer(TextStr(concat!("exoarm ", env!("CARGO_PKG_VERSION"))));
    for (i, content) in w.pages.into_iter().enumerate() {
        let id = page_ids[i];
        let content_id = Ref::new(id.get() + 1);
        let mut page = pdf.page(id);
        page.parent(tree)
            .media_box(Rect::new(0.0, 0.0, PAGE_W, PAGE_H))
            .contents(content_id);
        let mut resources = page.resources();
        let mut dict = resources.fonts();
        for (_, name, font) in &fonts {
            dict.pair(*name, *font);
        }
        dict.finish();
        resources.finish();
        page.finish();
        let raw = content.finish();
        pdf.stream(content_id, &embed::deflate(raw.as_slice()))
            .filter(Filter::FlateDecode);
    }
    w.fonts.write(&mut pdf, first_font);
    RenderedPdf {
        bytes: pdf.finish(),
        pages: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wrapping_keeps_lines_within_the_width() {
        let lines = wrap(
            "a fairly long sentence that has to wrap onto several lines of text",
            10.0,
            false,
            100.0,
        );
        assert!(lines.len() > 2);
        assert!(lines.iter().all(|l| text_width_pt(l, 10.0, false) <= 100.0));
        let cut = wrap("Supercalifragilisticexpialidocious", 10.0, false, 40.0);
        assert!(cut.len() > 1 && cut.iter().all(|l| text_width_pt(l, 10.0, false) <= 40.0));
    }

    #[test]
    fn a_cjk_string_without_spaces_wraps_within_the_width() {
        let name = "李小龍王菲張學友劉德華周杰倫김민준";
        for bold in [false, true] {
            let lines = wrap(name, 10.0, bold, 42.0);
            assert!(lines.len() >= 4, "{lines:?}");
            for line in &lines {
                let w = text_width_pt(line, 10.0, bold);
                assert!(w <= 42.0 && w > 0.0, "{line}: {w} pt");
            }
            assert_eq!(lines.concat(), name);
        }
        // A full-width ideograph is about an em wide.
        let w = text_width_pt("李", 10.0, false);
        assert!((8.0..=11.0).contains(&w), "{w}");
    }

    #[test]
    fn widths_come_from_the_shaped_text() {
        // DejaVu Sans: "Hello World" is 5.69 em wide (its advances; no kerning pair in it).
        let w = text_width_pt("Hello World", 12.0, false);
        assert!((w - 68.3).abs() < 1.0, "{w}");
        assert!(text_width_pt("Hello", 10.0, true) > text_width_pt("Hello", 10.0, false));
        // Widths scale with the size.
        assert!(
            (text_width_pt("Анна", 20.0, false) - 2.0 * text_width_pt("Анна", 10.0, false)).abs()
                < 1e-3
        );
    }

    fn pdf_of(names: &[&str]) -> RenderedPdf {
        let mut blocks = vec![Block::Title("Therapy progress report".into())];
        for name in names {
            blocks.push(Block::Heading((*name).to_owned()));
            blocks.push(Block::Paragraph(format!("Patient {name}, left side.")));
        }
        render(&blocks, "t", "f")
    }

    fn contains(haystack: &[u8], needle: &[u8]) -> bool {
        haystack.windows(needle.len()).any(|w| w == needle)
    }

    #[test]
    fn only_the_faces_drawn_are_embedded_as_subsets() {
        let latin = pdf_of(&["Łucja Wiśniewska"]);
        let bytes = &latin.bytes;
        for needle in [
            &b"/Subtype /Type0"[..],
            b"/Identity-H",
            b"/CIDFontType2",
            b"/FontFile2",
            b"/ToUnicode",
            b"/W [",
            b"+DejaVuSans-Bold",
            b"+DejaVuSans",
        ] {
            assert!(
                contains(bytes, needle),
                "{}",
                String::from_utf8_lossy(needle)
            );
        }
        assert!(!contains(bytes, b"WenQuanYi") && !contains(bytes, b"Helvetica"));
        // Subsets: the regular face alone is 760 kB (330 kB deflated).
        assert!(bytes.len() < 40_000, "{} bytes", bytes.len());

        let cjk = pdf_of(&["李小龍", "김민준"]);
        assert!(contains(&cjk.bytes, b"+WenQuanYiMicroHei"));
        // Two names' glyphs, not the 5 MB collection.
        assert!(cjk.bytes.len() < 60_000, "{} bytes", cjk.bytes.len());
    }

    #[test]
    fn the_same_document_gives_the_same_bytes() {
        let names = ["Анна Петрова", "محمد عبد الله", "李小龍"];
        assert_eq!(pdf_of(&names).bytes, pdf_of(&names).bytes);
    }

    #[test]
    fn a_document_becomes_a_pdf_with_a_page_per_overflow() {
        let mut blocks = vec![Block::Title("T".into())];
        for i in 0..200 {
            blocks.push(Block::Paragraph(format!("line {i}")));
        }
        let out = render(&blocks, "t", "f");
        assert!(out.bytes.starts_with(b"%PDF-"));
        assert!(out.pages >= 3, "{} pages", out.pages);
        assert!(out.bytes.windows(5).any(|w| w == b"%%EOF"));
    }
}
