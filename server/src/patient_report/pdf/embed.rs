//! Shaped lines into content streams, and the faces a document used into the PDF as subset
//! Type 0 fonts.
//!
//! Each face is one Type 0 font (`Identity-H`: a glyph is shown by a two-byte CID) over a
//! CIDFontType2 (TrueType outlines) that holds only the glyphs the document drew, renumbered
//! by `subsetter` as they are first drawn, so the content stream is written before the subset
//! is made. A `/W` array gives each CID's advance, a FontDescriptor the face's metrics, and a
//! ToUnicode CMap the text of each CID, so that copy/paste and `pdftotext` give the report's
//! text back: a shaped Arabic letter copies as the letter, a ligature as its letters.
//!
//! A CID is a glyph *with its text*: the same glyph drawn for other text (the medial meem of
//! "محمد" and of "مُحَمَّد", which carries a vowel mark) gets a CID of its own, both mapped
//! to the one glyph by a `/CIDToGIDMap` stream, since a ToUnicode map has one text per code.

use std::collections::BTreeMap;

use pdf_writer::types::{CidFontType, FontFlags, SystemInfo, UnicodeCmap};
use pdf_writer::{Content, Filter, Finish, Name, Pdf, Rect, Ref, Str};
use rustybuzz::ttf_parser::GlyphId;
use subsetter::GlyphRemapper;

use super::fonts::FaceId;
use super::shaping::ShapedLine;

/// The glyphs of one face a document used.
#[derive(Debug)]
struct Used {
    /// Glyph id in the face → glyph id in the subset.
    remapper: GlyphRemapper,
    /// Glyph id in the face → the CIDs it was drawn with, each with its text.
    cids: BTreeMap<u16, Vec<(Option<String>, u16)>>,
    /// CID → glyph id in the face (CID 0 is .notdef).
    glyphs: Vec<u16>,
    /// CID → its text for the ToUnicode map (none: the further glyphs of a cluster).
    text: Vec<Option<String>>,
}

impl Default for Used {
    fn default() -> Self {
        Self {
            remapper: GlyphRemapper::new(),
            cids: BTreeMap::new(),
            glyphs: vec![0],
            text: vec![None],
        }
    }
}

impl Used {
    /// The CID for glyph `id` standing for `text`, allocated on first use.
    fn cid(&mut self, id: u16, text: Option<&str>) -> u16 {
        let known = self.cids.entry(id).or_default();
        if let Some(&(_, cid)) = known.iter().find(|(t, _)| t.as_deref() == text) {
            return cid;
        }
        // Identity-H codes are two bytes; past 65 535 CIDs reuse the glyph's first CID (its
        // text may then copy wrong, the drawing stays right). No report comes near.
        let Ok(cid) = u16::try_from(self.glyphs.len()) else {
            return known.first().map_or(0, |&(_, cid)| cid);
        };
        self.remapper.remap(id);
        known.push((text.map(str::to_owned), cid));
        self.glyphs.push(id);
        self.text.push(text.map(str::to_owned));
        cid
    }
}

/// PDF objects per embedded face: [`DocumentFonts::resources`].
pub const OBJECTS_PER_FONT: i32 = 6;

/// The faces and glyphs a document drew so far.
#[derive(Debug, Default)]
pub struct DocumentFonts {
    used: BTreeMap<FaceId, Used>,
}

/// A piece of a `TJ` array: glyphs, or a shift of the pen (thousandths of an em, to the left).
enum Part {
    Glyphs(Vec<u8>),
    Adjust(f32),
}

/// The resource name a page's content uses for a face.
fn resource_name(face: FaceId) -> Name<'static> {
    match face {
        FaceId::Sans => Name(b"F1"),
        FaceId::SansBold => Name(b"F2"),
        FaceId::Cjk => Name(b"F3"),
    }
}

/// A glyph's advance in the font's own metrics (what a reader moves by without `TJ`
/// adjustments), thousandths of an em.
fn glyph_width(face: FaceId, id: u16) -> f32 {
    let advance = face.face().glyph_hor_advance(GlyphId(id)).unwrap_or(0);
    f32::from(advance) * 1000.0 / face.units_per_em()
}

impl DocumentFonts {
    /// Draws `line` at the current text position, which must be inside `BT` … `ET`, at
    /// `size_pt`; afterwards the text position is at the line's end.
    ///
    /// The pen follows the shaping exactly: each glyph is shifted from where the font's own
    /// advances would put it to where the shaper placed it (kerning, joining, marks), and the
    /// run ends where its shaped advances end, so runs in other faces continue from there.
    pub fn show(&mut self, content: &mut Content, line: &ShapedLine, size_pt: f32) {
        for run in &line.runs {
            let used = self.used.entry(run.face).or_default();
            // Segments of one text rise (marks the shaper raised or lowered), one `TJ` each.
            let mut segments: Vec<(f32, Vec<Part>)> = Vec::new();
            // Where the reader's pen is, and where the shaper's is, thousandths of an em.
            let (mut pen, mut target) = (0.0_f32, 0.0_f32);
            for glyph in &run.glyphs {
                let cid = used.cid(glyph.id, line.glyph_text(glyph).as_deref());
                let rise = glyph.y_offset_em;
                if segments.last().is_none_or(|(r, _)| *r != rise) {
                    segments.push((rise, Vec::new()));
                }
                let Some((_, parts)) = segments.last_mut() else {
                    continue;
                };
                let at = target + 1000.0 * glyph.x_offset_em;
                if (pen - at).abs() > 1e-3 {
                    parts.push(Part::Adjust(pen - at));
                }
                match parts.last_mut() {
                    Some(Part::Glyphs(bytes)) => bytes.extend(cid.to_be_bytes()),
                    _ => parts.push(Part::Glyphs(cid.to_be_bytes().to_vec())),
                }
                pen = at + glyph_width(run.face, glyph.id);
                target += 1000.0 * glyph.advance_em;
            }
            if (pen - target).abs() > 1e-3
                && let Some((_, parts)) = segments.last_mut()
            {
                parts.push(Part::Adjust(pen - target));
            }

            content.set_font(resource_name(run.face), size_pt);
            let mut rise_now = 0.0;
            for (rise, parts) in &segments {
                if *rise != rise_now {
                    content.set_rise(rise * size_pt);
                    rise_now = *rise;
                }
                let mut tj = content.show_positioned();
                let mut items = tj.items();
                for part in parts {
                    match part {
                        Part::Glyphs(bytes) => items.show(Str(bytes)),
                        Part::Adjust(by) => items.adjust(*by),
                    };
                }
            }
            if rise_now != 0.0 {
                content.set_rise(0.0);
            }
        }
    }

    /// The faces drawn so far with their resource names and the ids their Type 0 fonts will
    /// have: six objects from `next` on for each (font, CIDFont, descriptor, file, CMap, CIDToGIDMap).
    pub fn resources(&self, next: Ref) -> Vec<(FaceId, Name<'static>, Ref)> {
        self.used
            .keys()
            .enumerate()
            .map(|(i, &face)| {
                (
                    face,
                    resource_name(face),
                    Ref::new(next.get() + OBJECTS_PER_FONT * i as i32),
                )
            })
            .collect()
    }

    /// Writes every face drawn as a subset Type 0 font, with the ids of [`Self::resources`]
    /// for the same `next`.
    pub fn write(&self, pdf: &mut Pdf, next: Ref) {
        for (face, _, font_id) in self.resources(next) {
            let Some(used) = self.used.get(&face) else {
                continue;
            };
            write_font(pdf, face, used, font_id);
        }
    }
}

fn write_font(pdf: &mut Pdf, face: FaceId, used: &Used, font_id: Ref) {
    let mut ids = font_id;
    let (type0, cid_font, descriptor, file, cmap, cid_to_gid) = (
        ids.bump(),
        ids.bump(),
        ids.bump(),
        ids.bump(),
        ids.bump(),
        ids.bump(),
    );
    let name = format!(
        "{}+{}",
        subset_tag(face, &used.remapper),
        face.postscript_name()
    );
    let name = Name(name.as_bytes());

    pdf.type0_font(type0)
        .base_font(name)
        .encoding_predefined(Name(b"Identity-H"))
        .descendant_font(cid_font)
        .to_unicode(cmap);

    let mut cid = pdf.cid_font(cid_font);
    cid.subtype(CidFontType::Type2)
        .base_font(name)
        .system_info(SystemInfo {
            registry: Str(b"Adobe"),
            ordering: Str(b"Identity"),
            supplement: 0,
        })
        .font_descriptor(descriptor)
        .cid_to_gid_map_stream(cid_to_gid);
    let widths: Vec<f32> = used.glyphs.iter().map(|&g| glyph_width(face, g)).collect();
    cid.widths().consecutive(0, widths);
    cid.finish();
    // CID → glyph id in the subset, two bytes each.
    let map: Vec<u8> = used
        .glyphs
        .iter()
        .flat_map(|&g| used.remapper.get(g).unwrap_or(0).to_be_bytes())
        .collect();
    pdf.stream(cid_to_gid, &deflate(&map))
        .filter(Filter::FlateDecode);

    let ttf = face.face();
    let per_em = 1000.0 / face.units_per_em();
    let bbox = ttf.global_bounding_box();
    let mut flags = FontFlags::SYMBOLIC;
    flags.set(FontFlags::ITALIC, ttf.is_italic());
    flags.set(FontFlags::FIXED_PITCH, ttf.is_monospaced());
    // No `stemV` in TrueType: the usual estimate from the weight class (400 → 95).
    let stem_v = 10.0 + 0.244 * (f32::from(ttf.weight().to_number()) - 50.0);
    let mut desc = pdf.font_descriptor(descriptor);
    desc.name(name)
        .flags(flags)
        .bbox(Rect::new(
            f32::from(bbox.x_min) * per_em,
            f32::from(bbox.y_min) * per_em,
            f32::from(bbox.x_max) * per_em,
            f32::from(bbox.y_max) * per_em,
        ))
        .italic_angle(ttf.italic_angle())
        .ascent(f32::from(ttf.ascender()) * per_em)
        .descent(f32::from(ttf.descender()) * per_em)
        .cap_height(f32::from(ttf.capital_height().unwrap_or(ttf.ascender())) * per_em)
        .stem_v(stem_v);

    let (data, index) = face.data();
    match subsetter::subset(data, index, &used.remapper) {
        Ok(subset) => {
            desc.font_file2(file);
            desc.finish();
            let compressed = deflate(&subset);
            pdf.stream(file, &compressed)
                .filter(Filter::FlateDecode)
                .pair(Name(b"Length1"), subset.len() as i32);
        }
        Err(e) => {
            // Not expected for the committed fonts (a unit test subsets them): the text
            // still copies out, and a reader draws it in a substitute font.
            desc.finish();
            tracing::error!(face = ?face, error = %e, "font subsetting failed: not embedded");
        }
    }

    let mut unicode = UnicodeCmap::new(
        Name(b"Custom"),
        SystemInfo {
            registry: Str(b"Adobe"),
            ordering: Str(b"UCS"),
            supplement: 0,
        },
    );
    for (cid, text) in used.text.iter().enumerate() {
        if let (Ok(cid), Some(text)) = (u16::try_from(cid), text) {
            unicode.pair_with_multiple(cid, text.chars());
        }
    }
    let compressed = deflate(&unicode.finish());
    pdf.cmap(cmap, &compressed).filter(Filter::FlateDecode);
}

pub fn deflate(data: &[u8]) -> Vec<u8> {
    miniz_oxide::deflate::compress_to_vec_zlib(data, 6)
}

/// Six capital letters that name the subset (PDF 32000 §9.6.4), from the glyphs in it, so the
/// same report gives the same bytes.
fn subset_tag(face: FaceId, remapper: &GlyphRemapper) -> String {
    // FNV-1a over the face and its glyphs in subset order.
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    let bytes = face
        .postscript_name()
        .bytes()
        .chain(remapper.remapped_gids().flat_map(u16::to_be_bytes));
    for b in bytes {
        hash = (hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    (0..6)
        .map(|i| char::from(b'A' + ((hash >> (8 * i)) % 26) as u8))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::shaping::shape;
    use super::*;

    #[test]
    fn every_face_subsets_to_a_small_font_with_the_glyphs_drawn() {
        let text = "Łucja Wiśniewska Анна Петрова Ελένη محمد عبد الله שרה לוי 李小龍 김민준 やまだ";
        for bold in [false, true] {
            let mut fonts = DocumentFonts::default();
            fonts.show(&mut Content::new(), &shape(text, bold), 10.0);
            assert_eq!(fonts.used.len(), 2, "the Latin and the CJK face");
            for (&face, used) in &fonts.used {
                let (data, index) = face.data();
                let subset = subsetter::subset(data, index, &used.remapper)
                    .unwrap_or_else(|e| panic!("{face:?}: {e}"));
                let parsed = rustybuzz::ttf_parser::Face::parse(&subset, 0)
                    .unwrap_or_else(|e| panic!("{face:?}: {e}"));
                assert!(parsed.number_of_glyphs() >= used.remapper.num_gids());
                assert!(subset.len() < 60_000, "{face:?}: {} bytes", subset.len());
                // One CID per glyph here (no glyph stands for two texts), each with its text
                // but .notdef (CID 0).
                assert_eq!(used.glyphs.len(), usize::from(used.remapper.num_gids()));
                assert_eq!(used.text[0], None);
                assert!(used.text[1..].iter().all(Option::is_some));
            }
        }
    }

    #[test]
    fn subset_tags_are_six_capitals_and_follow_the_glyphs() {
        let a = GlyphRemapper::new_from_glyphs(&[3, 4]);
        let b = GlyphRemapper::new_from_glyphs(&[3, 5]);
        let tag = subset_tag(FaceId::Sans, &a);
        assert!(
            tag.len() == 6 && tag.bytes().all(|c| c.is_ascii_uppercase()),
            "{tag}"
        );
        assert_eq!(tag, subset_tag(FaceId::Sans, &a));
        assert_ne!(tag, subset_tag(FaceId::Sans, &b));
    }

    #[test]
    fn a_glyph_drawn_for_two_texts_gets_two_cids() {
        let mut fonts = DocumentFonts::default();
        let mut content = Content::new();
        // The medial meem without and with its vowel marks: one glyph, two texts.
        fonts.show(&mut content, &shape("محمد", false), 10.0);
        fonts.show(&mut content, &shape("مُحَمَّد", false), 10.0);
        let used = &fonts.used[&FaceId::Sans];
        let twice = used.cids.values().filter(|cids| cids.len() > 1).count();
        assert!(twice >= 2, "{:?}", used.cids);
        // The marks' glyphs have no text of their own: their letter's CID carries it, in
        // display order (right to left: reversed, see `GlyphText::ClusterReversed`).
        let texts: Vec<&str> = used.text.iter().flatten().map(String::as_str).collect();
        assert!(texts.contains(&"م"), "{texts:?}");
        assert!(texts.contains(&"\u{651}\u{64E}\u{645}"), "{texts:?}");
        assert!(used.text.iter().filter(|t| t.is_none()).count() >= 4);
    }
}
