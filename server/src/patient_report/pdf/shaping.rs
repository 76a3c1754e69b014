//! One line of text as the PDF draws it: reordered for display (`unicode-bidi`, so Arabic and
//! Hebrew read right to left inside a left-to-right report), cut into runs of one face and
//! one script (the fallback chain of [`super::fonts`]), and shaped with `rustybuzz` (Arabic
//! joining forms, ligatures, kerning, mark positioning).
//!
//! Layout measures with the same shaping it draws with ([`ShapedLine::width_em`]), so a line
//! that was wrapped to fit a width is exactly that wide on the page.

use std::borrow::Cow;
use std::ops::Range;

use rustybuzz::ttf_parser::{GlyphId, Tag};
use rustybuzz::{BufferClusterLevel, Direction, UnicodeBuffer};
use unicode_bidi::BidiInfo;
use unicode_script::{Script, UnicodeScript};

use super::fonts::{self, FaceId};

/// What a glyph stands for when the text is copied out of the PDF (its ToUnicode entry).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum GlyphText {
    /// The characters of its cluster in [`ShapedLine::text`] (a ligature's several letters,
    /// an Arabic letter in its joining form: the letter, not the presentation form).
    Cluster(Range<usize>),
    /// The same, for a cluster of several characters in right-to-left text (a lam-alef
    /// ligature, a letter with its vowel marks), whose characters the map lists in display
    /// order: text extractors (poppler's `pdftotext`, pdf.js) turn a right-to-left line back
    /// into reading order character by character, which would turn the ligature's "لا" into
    /// "ال" (صلاح into صالح) and put the marks before their letter.
    ClusterReversed(Range<usize>),
    /// U+FFFD, drawn for a cluster no embedded face has.
    Replacement,
    /// Nothing of its own: a further glyph of a cluster whose first glyph carries the text.
    None,
}

/// One positioned glyph; lengths in em (times the font size: points).
#[derive(Debug, Clone, PartialEq)]
pub struct Glyph {
    /// Glyph id in its face (not yet remapped into a subset).
    pub id: u16,
    /// How far the pen moves after this glyph (kerning and joining included), em.
    pub advance_em: f32,
    pub x_offset_em: f32,
    pub y_offset_em: f32,
    /// Where its cluster starts in [`ShapedLine::text`] (bytes): the glyphs of one cluster
    /// share it.
    pub cluster: usize,
    pub text: GlyphText,
}

/// Consecutive glyphs of one face, left to right.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub face: FaceId,
    pub glyphs: Vec<Glyph>,
}

/// A line shaped in visual (left-to-right display) order.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapedLine {
    /// The text in logical order, control characters made spaces; glyphs point into it.
    pub text: String,
    pub runs: Vec<Run>,
}

impl ShapedLine {
    /// The advance of the whole line, em.
    pub fn width_em(&self) -> f32 {
        self.runs
            .iter()
            .flat_map(|r| &r.glyphs)
            .map(|g| g.advance_em)
            .sum()
    }

    /// The text of a glyph for copy/paste (its ToUnicode entry), if it has its own.
    pub fn glyph_text(&self, glyph: &Glyph) -> Option<Cow<'_, str>> {
        match &glyph.text {
            GlyphText::Cluster(range) => self.text.get(range.clone()).map(Cow::Borrowed),
            GlyphText::ClusterReversed(range) => self
                .text
                .get(range.clone())
                .map(|t| Cow::Owned(t.chars().rev().collect())),
            GlyphText::Replacement => Some(Cow::Borrowed("\u{FFFD}")),
            GlyphText::None => None,
        }
    }
}

/// Shapes one line of `text` (it is not wrapped here: see `pdf::wrap`) in the regular or the
/// bold chain of faces.
pub fn shape(text: &str, bold: bool) -> ShapedLine {
    // Tabs, newlines and other controls have no glyph and would start a new bidi paragraph.
    let text: String = text
        .chars()
        .map(|c| if c.is_control() { ' ' } else { c })
        .collect();
    let mut runs: Vec<Run> = Vec::new();
    let bidi = BidiInfo::new(&text, None);
    for paragraph in &bidi.paragraphs {
        let (levels, level_runs) = bidi.visual_runs(paragraph, paragraph.range.clone());
        for level_run in level_runs {
            let rtl = levels[level_run.start].is_rtl();
            let mut items = items(&text, level_run.clone(), bold);
            if rtl {
                // Within a right-to-left run the later items are displayed first; the shaper
                // already returns each item's glyphs in display order.
                items.reverse();
            }
            for item in items {
                let glyphs = shape_item(&text, level_run.clone(), &item, rtl, bold);
                let face = item.face.unwrap_or(FaceId::chain(bold)[0]);
                match runs.last_mut() {
                    Some(last) if last.face == face => last.glyphs.extend(glyphs),
                    _ => runs.push(Run { face, glyphs }),
                }
            }
        }
    }
    ShapedLine { text, runs }
}

/// Part of a bidi run shaped in one go: one face (`None`: no face has it) and one script.
#[derive(Debug)]
struct Item {
    range: Range<usize>,
    face: Option<FaceId>,
    script: Option<Script>,
}

/// The bidi run `run` of `text` cut where the face or the script changes, in logical order.
/// Spaces, digits and punctuation (script Common) stay with the item they are in.
fn items(text: &str, run: Range<usize>, bold: bool) -> Vec<Item> {
    let mut items: Vec<Item> = Vec::new();
    for (range, face) in fonts::clusters(&text[run.clone()], bold) {
        let range = run.start + range.start..run.start + range.end;
        let script = text[range.clone()]
            .chars()
            .map(|c| c.script())
            .find(|s| !matches!(s, Script::Common | Script::Inherited | Script::Unknown));
        if let Some(last) = items.last_mut() {
            let same_script = script.is_none() || last.script.is_none() || last.script == script;
            if face.is_some() && last.face == face && same_script {
                last.range.end = range.end;
                last.script = last.script.or(script);
                continue;
            }
        }
        items.push(Item {
            range,
            face,
            script,
        });
    }
    items
}

fn shape_item(text: &str, run: Range<usize>, item: &Item, rtl: bool, bold: bool) -> Vec<Glyph> {
    let Some(face_id) = item.face else {
        return vec![replacement(FaceId::chain(bold)[0], item.range.start)];
    };
    let face = face_id.face();
    let per_em = face_id.units_per_em();
    let mut buffer = UnicodeBuffer::new();
    buffer.push_str(&text[item.range.clone()]);
    // A letter and its marks form one cluster, whose text the letter's glyph carries: were
    // the marks' glyphs mapped to the marks, text extractors would read them, raised or
    // lowered by the shaper, as lines of their own.
    buffer.set_cluster_level(BufferClusterLevel::MonotoneGraphemes);
    // The neighbouring letters decide joining forms across an item boundary.
    buffer.set_pre_context(&text[run.start..item.range.start]);
    buffer.set_post_context(&text[item.range.end..run.end]);
    buffer.set_direction(if rtl {
        Direction::RightToLeft
    } else {
        Direction::LeftToRight
    });
    if let Some(script) = item.script.and_then(hb_script) {
        buffer.set_script(script);
    }
    let shaped = rustybuzz::shape(face, &[], buffer);
    let infos = shaped.glyph_infos();
    let positions = shaped.glyph_positions();

    // Clusters are byte offsets into the item; a cluster's text runs to the next larger one.
    let mut starts: Vec<u32> = infos.iter().map(|i| i.cluster).collect();
    starts.sort_unstable();
    starts.dedup();
    let cluster_text = |cluster: u32| {
        let end = starts
            .iter()
            .find(|&&s| s > cluster)
            .map_or(item.range.len(), |&s| s as usize);
        item.range.start + cluster as usize..item.range.start + end
    };
    let mut glyphs: Vec<Glyph> = infos
        .iter()
        .zip(positions)
        .map(|(info, pos)| Glyph {
            id: u16::try_from(info.glyph_id).unwrap_or(0),
            advance_em: pos.x_advance as f32 / per_em,
            x_offset_em: pos.x_offset as f32 / per_em,
            y_offset_em: pos.y_offset as f32 / per_em,
            cluster: item.range.start + info.cluster as usize,
            text: GlyphText::None,
        })
        .collect();
    // The logically first glyph of each cluster carries its text (right to left, the shaper
    // returned the glyphs reversed).
    let mut previous = None;
    let order: Box<dyn Iterator<Item = usize>> = if rtl {
        Box::new((0..glyphs.len()).rev())
    } else {
        Box::new(0..glyphs.len())
    };
    for i in order {
        let cluster = infos[i].cluster;
        if previous != Some(cluster) {
            let range = cluster_text(cluster);
            let letters = text[range.clone()].chars().count();
            glyphs[i].text = if rtl && letters > 1 {
                GlyphText::ClusterReversed(range)
            } else {
                GlyphText::Cluster(range)
            };
            previous = Some(cluster);
        }
    }
    glyphs
}

/// U+FFFD from the first face of the chain, for a cluster no embedded face can draw.
fn replacement(face_id: FaceId, cluster: usize) -> Glyph {
    let face = face_id.face();
    let id = face.glyph_index('\u{FFFD}').unwrap_or(GlyphId(0));
    let advance = face.glyph_hor_advance(id).unwrap_or(0);
    Glyph {
        id: id.0,
        advance_em: f32::from(advance) / face_id.units_per_em(),
        x_offset_em: 0.0,
        y_offset_em: 0.0,
        cluster,
        text: GlyphText::Replacement,
    }
}

/// The shaper's script for a Unicode script (ISO 15924 tag, e.g. `Arab`).
fn hb_script(script: Script) -> Option<rustybuzz::Script> {
    let name = script.short_name().as_bytes();
    let tag: [u8; 4] = name.try_into().ok()?;
    rustybuzz::Script::from_iso15924_tag(Tag::from_bytes(&tag))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glyph_ids(line: &ShapedLine) -> Vec<(FaceId, u16)> {
        line.runs
            .iter()
            .flat_map(|r| r.glyphs.iter().map(move |g| (r.face, g.id)))
            .collect()
    }

    #[test]
    fn every_script_of_the_names_gets_real_glyphs() {
        let text = "Łucja Wiśniewska Анна Петрова Ελένη محمد عبد الله שרה לוי 李小龍 김민준 やまだ";
        for bold in [false, true] {
            let line = shape(text, bold);
            let ids = glyph_ids(&line);
            assert!(ids.len() >= text.chars().count() - 12, "{ids:?}");
            assert!(
                ids.iter().all(|&(_, id)| id != 0),
                "a .notdef glyph (bold {bold}): {ids:?}"
            );
            let faces: Vec<FaceId> = line.runs.iter().map(|r| r.face).collect();
            assert!(faces.contains(&FaceId::Cjk) && faces.contains(&FaceId::chain(bold)[0]));
            // Every character is some glyph's text, once (copy/paste gives the text back).
            let mut chars: Vec<char> = line
                .runs
                .iter()
                .flat_map(|r| &r.glyphs)
                .filter_map(|g| line.glyph_text(g))
                .flat_map(|t| t.chars().collect::<Vec<_>>())
                .collect();
            let mut expected: Vec<char> = text.chars().collect();
            chars.sort_unstable();
            expected.sort_unstable();
            assert_eq!(chars, expected);
        }
    }

    #[test]
    fn arabic_letters_join_into_their_contextual_forms() {
        let face = FaceId::Sans.face();
        let isolated: Vec<u16> = "محمد"
            .chars()
            .map(|c| face.glyph_index(c).map_or(0, |g| g.0))
            .collect();
        let line = shape("محمد", false);
        let mut shaped: Vec<u16> = glyph_ids(&line).into_iter().map(|(_, id)| id).collect();
        // Displayed right to left: the first letter is the rightmost glyph.
        shaped.reverse();
        assert_eq!(shaped.len(), isolated.len());
        assert!(shaped.iter().all(|&id| id != 0));
        // Initial meem, medial hah, medial (or final) meem, final dal: none is isolated.
        for (i, (s, iso)) in shaped.iter().zip(&isolated).enumerate() {
            assert_ne!(s, iso, "letter {i} kept its isolated form");
        }
        // The copied text is the letters, not presentation forms.
        let copied: String = line
            .runs
            .iter()
            .flat_map(|r| r.glyphs.iter().rev())
            .filter_map(|g| line.glyph_text(g))
            .collect();
        assert_eq!(copied, "محمد");
    }

    #[test]
    fn a_right_to_left_ligature_maps_to_its_letters_in_display_order() {
        let line = shape("صلاح", false);
        let glyphs: Vec<&Glyph> = line.runs.iter().flat_map(|r| &r.glyphs).collect();
        assert_eq!(glyphs.len(), 3, "lam-alef is one glyph: {glyphs:?}");
        // What an extractor reads: the display order's text, reversed character by character.
        let display: String = glyphs.iter().filter_map(|g| line.glyph_text(g)).collect();
        assert_eq!(display.chars().rev().collect::<String>(), "صلاح");
    }

    #[test]
    fn right_to_left_text_is_displayed_reversed_inside_left_to_right_text() {
        let line = shape("Dr. שרה (left)", false);
        let displayed: String = line
            .runs
            .iter()
            .flat_map(|r| &r.glyphs)
            .filter_map(|g| line.glyph_text(g))
            .collect();
        assert_eq!(displayed, "Dr. הרש (left)");
    }

    #[test]
    fn widths_come_from_the_shaping_and_scale_with_nothing_else() {
        let line = shape("AVAVAV", false);
        let face = FaceId::Sans.face();
        let unkerned: f32 = "AVAVAV"
            .chars()
            .filter_map(|c| face.glyph_index(c))
            .filter_map(|g| face.glyph_hor_advance(g))
            .map(|a| f32::from(a) / FaceId::Sans.units_per_em())
            .sum();
        // DejaVu kerns A–V: the shaped line is narrower than its advances.
        assert!(
            line.width_em() < unkerned - 0.05,
            "{} vs {unkerned}",
            line.width_em()
        );
        assert!(shape("Hello", true).width_em() > shape("Hello", false).width_em());
        assert_eq!(shape("", false).width_em(), 0.0);
    }

    #[test]
    fn a_cluster_without_a_face_shows_a_replacement_glyph() {
        let line = shape("a क b", false);
        let replaced: Vec<&Glyph> = line
            .runs
            .iter()
            .flat_map(|r| &r.glyphs)
            .filter(|g| g.text == GlyphText::Replacement)
            .collect();
        assert_eq!(replaced.len(), 1);
        assert!(replaced[0].id != 0 && replaced[0].advance_em > 0.0);
    }
}
