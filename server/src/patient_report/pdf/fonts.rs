//! The faces the report's PDF embeds, parsed once per process, and the fallback chain that
//! picks one per grapheme cluster.
//!
//! The files are compiled into the binary (`server/assets/fonts/`, with their licences), so a
//! report renders the same on every machine and in every reader: DejaVu Sans (Latin, Greek,
//! Cyrillic, Arabic, Hebrew, …) and its bold, then WenQuanYi Micro Hei for Han, kana and
//! Hangul, which DejaVu lacks. The CJK face has no bold: bold text falls back to it as well.

use std::sync::LazyLock;

use rustybuzz::Face;
use unicode_segmentation::UnicodeSegmentation;

static DEJAVU_SANS: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");
static DEJAVU_SANS_BOLD: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans-Bold.ttf");
/// A TrueType collection: face 0 is the proportional Micro Hei, face 1 its mono sibling.
static WQY_MICRO_HEI: &[u8] = include_bytes!("../../../assets/fonts/wqy-microhei.ttc");

/// One of the embedded faces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum FaceId {
    Sans,
    SansBold,
    Cjk,
}

impl FaceId {
    /// Every face (the tests check each one).
    #[cfg(test)]
    pub const ALL: [FaceId; 3] = [FaceId::Sans, FaceId::SansBold, FaceId::Cjk];

    /// The faces tried in turn for a cluster of text in the regular or the bold weight.
    pub fn chain(bold: bool) -> [FaceId; 2] {
        if bold {
            [FaceId::SansBold, FaceId::Cjk]
        } else {
            [FaceId::Sans, FaceId::Cjk]
        }
    }

    /// The font file and the face's index in it.
    pub fn data(self) -> (&'static [u8], u32) {
        match self {
            FaceId::Sans => (DEJAVU_SANS, 0),
            FaceId::SansBold => (DEJAVU_SANS_BOLD, 0),
            FaceId::Cjk => (WQY_MICRO_HEI, 0),
        }
    }

    /// The face's PostScript name (its `name` table's entry 6), for the PDF's `/BaseFont`.
    pub fn postscript_name(self) -> &'static str {
        match self {
            FaceId::Sans => "DejaVuSans",
            FaceId::SansBold => "DejaVuSans-Bold",
            FaceId::Cjk => "WenQuanYiMicroHei",
        }
    }

    /// The parsed face (parsed on first use, then shared by every report).
    pub fn face(self) -> &'static Face<'static> {
        let faces = &*FACES;
        match self {
            FaceId::Sans => &faces.sans,
            FaceId::SansBold => &faces.sans_bold,
            FaceId::Cjk => &faces.cjk,
        }
    }

    /// Font units per em, to turn the face's metrics into ems.
    pub fn units_per_em(self) -> f32 {
        self.face().units_per_em() as f32
    }

    /// Whether the face has a glyph for every character of `cluster` that needs one.
    pub fn covers(self, cluster: &str) -> bool {
        let face = self.face();
        cluster
            .chars()
            .all(|c| is_invisible(c) || face.glyph_index(c).is_some_and(|g| g.0 != 0))
    }
}

struct Faces {
    sans: Face<'static>,
    sans_bold: Face<'static>,
    cjk: Face<'static>,
}

static FACES: LazyLock<Faces> = LazyLock::new(|| {
    let parse = |id: FaceId| {
        let (data, index) = id.data();
        // The files are the ones committed under `server/assets/fonts` (a unit test parses
        // them), not input: failing here is a build defect.
        Face::from_slice(data, index).unwrap_or_else(|| panic!("the embedded font {id:?} parses"))
    };
    Faces {
        sans: parse(FaceId::Sans),
        sans_bold: parse(FaceId::SansBold),
        cjk: parse(FaceId::Cjk),
    }
});

/// Characters that the shaper hides rather than draws (joiners, variation selectors,
/// direction marks, the soft hyphen): no face needs a glyph for them.
fn is_invisible(c: char) -> bool {
    matches!(c,
        '\u{00AD}'
        | '\u{034F}'
        | '\u{061C}'
        | '\u{180B}'..='\u{180F}'
        | '\u{200B}'..='\u{200F}'
        | '\u{202A}'..='\u{202E}'
        | '\u{2060}'..='\u{206F}'
        | '\u{FE00}'..='\u{FE0F}'
        | '\u{FEFF}'
        | '\u{E0000}'..='\u{E0FFF}')
}

/// The first face of the chain with a glyph for every character of `cluster` (one grapheme
/// cluster, so a letter and its marks come from one face), or `None` if no face has them all.
pub fn pick(cluster: &str, bold: bool) -> Option<FaceId> {
    FaceId::chain(bold).into_iter().find(|f| f.covers(cluster))
}

/// `text` cut into grapheme clusters, each with its byte range and the face it is drawn in
/// (`None`: no embedded face has it; it is shown as U+FFFD).
pub fn clusters(text: &str, bold: bool) -> Vec<(std::ops::Range<usize>, Option<FaceId>)> {
    text.grapheme_indices(true)
        .map(|(at, g)| (at..at + g.len(), pick(g, bold)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_embedded_face_parses_and_has_its_scripts() {
        for id in FaceId::ALL {
            assert!(id.units_per_em() > 0.0, "{id:?}");
        }
        for bold in [false, true] {
            for (text, face) in [
                ("Łucja Wiśniewska", FaceId::chain(bold)[0]),
                ("Анна Петрова", FaceId::chain(bold)[0]),
                ("Ελένη", FaceId::chain(bold)[0]),
                ("محمد عبد الله", FaceId::chain(bold)[0]),
                ("שרה לוי", FaceId::chain(bold)[0]),
                ("\u{FFFD}", FaceId::chain(bold)[0]),
                ("李小龍", FaceId::Cjk),
                ("김민준", FaceId::Cjk),
                ("やまだ カタカナ", FaceId::Cjk),
            ] {
                for (range, picked) in clusters(text, bold) {
                    if text[range.clone()].trim().is_empty() {
                        continue;
                    }
                    assert_eq!(picked, Some(face), "{text:?} at {range:?}, bold {bold}");
                }
            }
        }
    }

    #[test]
    fn a_cluster_no_face_has_gets_none() {
        // Devanagari: in none of the embedded faces.
        assert_eq!(pick("क", false), None);
        // A letter with a combining mark stays in one face.
        assert_eq!(pick("e\u{0301}", false), Some(FaceId::Sans));
        // Joiners need no glyph.
        assert_eq!(pick("\u{200D}", true), Some(FaceId::SansBold));
    }
}
