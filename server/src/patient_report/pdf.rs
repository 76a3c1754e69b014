//! The report as a PDF (A4 portrait), written in-process with `pdf-writer`: the same blocks
//! as the HTML page, the charts painted from the same laid-out figures as its SVG
//! (`characterization_report::svg::layout`), text in PDF's built-in Helvetica (nothing
//! embedded, WinAnsi encoding; characters outside it are transliterated or shown as `?`),
//! content streams Flate-compressed.

use pdf_writer::{Content, Filter, Finish, Name, Pdf, Rect, Ref, Str, TextStr};

use super::document::{Align, Block, CHART_STYLE, Table};
use super::font_metrics::{HELVETICA, HELVETICA_BOLD};
use crate::characterization_report::svg::{Anchor, DASH, Figure, Mark, layout};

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

const REGULAR: Name<'static> = Name(b"F1");
const BOLD: Name<'static> = Name(b"F2");

/// A rendered PDF and its page count.
#[derive(Debug, Clone)]
pub struct RenderedPdf {
    pub bytes: Vec<u8>,
    pub pages: usize,
}

/// Encodes `s` in WinAnsiEncoding; characters outside it are transliterated where a plain
/// Latin letter fits, else `?`.
pub fn winansi(s: &str) -> Vec<u8> {
    let mut out = Vec::with_capacity(s.len());
    for c in s.chars() {
        let code = c as u32;
        match code {
            32..=126 | 160..=255 => out.push(code as u8),
            _ => match c {
                '€' => out.push(0x80),
                '‚' => out.push(0x82),
                '„' => out.push(0x84),
                '…' => out.push(0x85),
                '‰' => out.push(0x89),
                'Š' => out.push(0x8A),
                'Œ' => out.push(0x8C),
                'Ž' => out.push(0x8E),
                '‘' => out.push(0x91),
                '’' => out.push(0x92),
                '“' => out.push(0x93),
                '”' => out.push(0x94),
                '•' => out.push(0x95),
                '–' => out.push(0x96),
                '—' => out.push(0x97),
                '™' => out.push(0x99),
                'š' => out.push(0x9A),
                'œ' => out.push(0x9C),
                'ž' => out.push(0x9E),
                'Ÿ' => out.push(0x9F),
                '−' => out.push(b'-'),
                '≈' => out.push(b'~'),
                '≤' => out.extend(b"<="),
                '≥' => out.extend(b">="),
                '→' => out.extend(b"->"),
                '\t' | '\n' | '\r' => out.push(b' '),
                other => out.push(transliterate(other)),
            },
        }
    }
    out
}

/// A plain letter for the Latin Extended-A letters WinAnsi lacks (Turkish, Polish, Czech, …).
fn transliterate(c: char) -> u8 {
    let pairs: [(&str, u8); 24] = [
        ("ĀĂĄ", b'A'),
        ("āăą", b'a'),
        ("ĆĈĊČ", b'C'),
        ("ćĉċč", b'c'),
        ("ĎĐ", b'D'),
        ("ďđ", b'd'),
        ("ĒĔĖĘĚ", b'E'),
        ("ēĕėęě", b'e'),
        ("ĜĞĠĢ", b'G'),
        ("ĝğġģ", b'g'),
        ("ĨĪĬĮİ", b'I'),
        ("ĩīĭįı", b'i'),
        ("ĹĻĽĿŁ", b'L'),
        ("ĺļľŀł", b'l'),
        ("ŃŅŇ", b'N'),
        ("ńņň", b'n'),
        ("ŌŎŐ", b'O'),
        ("ōŏő", b'o'),
        ("ŔŖŘ", b'R'),
        ("ŕŗř", b'r'),
        ("ŢŤȚ", b'T'),
        ("ţťț", b't'),
        ("ŨŪŬŮŰŲ", b'U'),
        ("ũūŭůűų", b'u'),
    ];
    match c {
        'Ś' | 'Ŝ' | 'Ş' | 'Ș' => return b'S',
        'ś' | 'ŝ' | 'ş' | 'ș' => return b's',
        'Ź' | 'Ż' => return b'Z',
        'ź' | 'ż' => return b'z',
        _ => {}
    }
    pairs
        .iter()
        .find(|(set, _)| set.contains(c))
        .map_or(b'?', |(_, b)| *b)
}

/// Width of `s` in Helvetica (or Helvetica-Bold) at `size`, pt.
pub fn text_width(s: &str, size: f32, bold: bool) -> f32 {
    let table = if bold { &HELVETICA_BOLD } else { &HELVETICA };
    let units: u32 = winansi(s)
        .iter()
        .map(|&b| match b {
            32..=255 => u32::from(table[usize::from(b) - 32]).max(1),
            _ => 556,
        })
        .sum();
    units as f32 * size / 1000.0
}

/// Breaks `s` into lines no wider than `width` (words longer than a line are cut).
fn wrap(s: &str, size: f32, bold: bool, width: f32) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in s.split_whitespace() {
        let candidate = if line.is_empty() {
            word.to_owned()
        } else {
            format!("{line} {word}")
        };
        if text_width(&candidate, size, bold) <= width
            || line.is_empty() && text_width(word, size, bold) <= width
        {
            line = candidate;
            continue;
        }
        if !line.is_empty() {
            lines.push(std::mem::take(&mut line));
        }
        if text_width(word, size, bold) <= width {
            line = word.to_owned();
        } else {
            // Cut a long word character by character.
            for c in word.chars() {
                let mut next = line.clone();
                next.push(c);
                if text_width(&next, size, bold) > width && !line.is_empty() {
                    lines.push(std::mem::take(&mut line));
                    line.push(c);
                } else {
                    line = next;
                }
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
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
}

impl Writer {
    fn new() -> Self {
        Self {
            pages: Vec::new(),
            page: Content::new(),
            y: MARGIN_TOP,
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
        let bytes = winansi(s);
        self.page
            .set_fill_gray(grey)
            .begin_text()
            .set_font(if bold { BOLD } else { REGULAR }, size)
            .next_line(x, PAGE_H - baseline)
            .show(Str(&bytes))
            .end_text();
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
                    .map(|(k, _)| text_width(k, BODY_SIZE, true))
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
                    Align::Right => x + w - CELL_PAD - text_width(line, size, header),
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
                    let w = text_width(text, size, *bold);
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
                    let bytes = winansi(text);
                    c.set_fill_rgb(red, green, blue)
                        .begin_text()
                        .set_font(if *bold { BOLD } else { REGULAR }, size)
                        .set_text_matrix(matrix)
                        .show(Str(&bytes))
                        .end_text();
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
                    .map(|c| text_width(c, size, false))
                    .fold(0.0, f32::max);
                // Headers may wrap onto two lines at their widest word.
                let header = title
                    .split_whitespace()
                    .map(|w| text_width(w, size, true))
                    .fold(0.0, f32::max)
                    .max(0.55 * text_width(title, size, true));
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
                        .map(|w| text_width(w, size, false))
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

    let mut pdf = Pdf::new();
    let catalog = Ref::new(1);
    let tree = Ref::new(2);
    let regular = Ref::new(3);
    let bold = Ref::new(4);
    let info = Ref::new(5);
    let first_page = 6;
    let page_ids: Vec<Ref> = (0..n)
        .map(|i| Ref::new(first_page + 2 * i as i32))
        .collect();
    pdf.catalog(catalog).pages(tree);
    pdf.pages(tree)
        .kids(page_ids.iter().copied())
        .count(n as i32);
    pdf.type1_font(regular)
        .base_font(Name(b"Helvetica"))
        .encoding_predefined(Name(b"WinAnsiEncoding"));
    pdf.type1_font(bold)
        .base_font(Name(b"Helvetica-Bold"))
        .encoding_predefined(Name(b"WinAnsiEncoding"));
    pdf.document_info(info)
        .title(TextStr(title))
        .producer(TextStr(concat!("exoarm ", env!("CARGO_PKG_VERSION"))));
    for (i, mut content) in w.pages.into_iter().enumerate() {
        let footer_text = format!("{footer} — page {} of {n}", i + 1);
        let bytes = winansi(&footer_text);
        content
            .set_fill_gray(0.4)
            .begin_text()
            .set_font(REGULAR, NOTE_SIZE)
            .next_line(MARGIN_X, MARGIN_BOTTOM - 22.0)
            .show(Str(&bytes))
            .end_text();
        let id = page_ids[i];
        let content_id = Ref::new(id.get() + 1);
        let mut page = pdf.page(id);
        page.parent(tree)
            .media_box(Rect::new(0.0, 0.0, PAGE_W, PAGE_H))
            .contents(content_id);
        page.resources()
            .fonts()
            .pair(REGULAR, regular)
            .pair(BOLD, bold);
        page.finish();
        let raw = content.finish();
        let compressed = miniz_oxide::deflate::compress_to_vec_zlib(raw.as_slice(), 6);
        pdf.stream(content_id, &compressed)
            .filter(Filter::FlateDecode);
    }
    RenderedPdf {
        bytes: pdf.finish(),
        pages: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_winansi_with_transliteration() {
        assert_eq!(winansi("Ab 3°±"), b"Ab 3\xb0\xb1");
        assert_eq!(winansi("Ayşe Yılmaz — 5 mm"), b"Ayse Yilmaz \x97 5 mm");
        assert_eq!(winansi("日"), b"?");
    }

    #[test]
    fn widths_follow_the_afm_metrics() {
        // Helvetica: "Hello World" is 5.167 em at 1 pt (the AFM sum 5167).
        assert!((text_width("Hello World", 12.0, false) - 62.004).abs() < 1e-3);
        assert!(text_width("Hello", 10.0, true) > text_width("Hello", 10.0, false));
    }

    #[test]
    fn wrapping_keeps_lines_within_the_width() {
        let lines = wrap(
            "a fairly long sentence that has to wrap onto several lines of text",
            10.0,
            false,
            100.0,
        );
        assert!(lines.len() > 2);
        assert!(lines.iter().all(|l| text_width(l, 10.0, false) <= 100.0));
        let cut = wrap("Supercalifragilisticexpialidocious", 10.0, false, 40.0);
        assert!(cut.len() > 1 && cut.iter().all(|l| text_width(l, 10.0, false) <= 40.0));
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
