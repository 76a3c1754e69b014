use exoarm_control::exercise::ExerciseType;
use exoarm_control::exercise::prescription::{self, Prescription};
use serde_json::{Map, Value};

use crate::error::ApiError;
use crate::json::Fields;

/// 1–100 characters after trimming.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DisplayName(String);

impl DisplayName {
    /// The most characters a name may have once trimmed.
    pub const MAX_CHARS: usize = 100;

    /// A name as it will be shown and printed: trimmed, 1–100 characters, any script, but no
    /// control characters (they corrupt reports and FHIR strings), no bidirectional
    /// overrides or isolates (they make a name read as another one) and not only invisible
    /// characters (zero-width spaces and joiners).
    pub fn parse(s: &str) -> Result<Self, String> {
        // Checked before trimming: a control character is refused wherever it stands (the
        // OpenAPI pattern says the same).
        if let Some(c) = s.chars().find(|c| c.is_control()) {
            return Err(format!(
                "must not contain control characters (found U+{:04X})",
                u32::from(c)
            ));
        }
        if let Some(c) = s.chars().find(|c| is_bidi_control(*c)) {
            return Err(format!(
                "must not contain text-direction overrides (found U+{:04X})",
                u32::from(c)
            ));
        }
        let s = s.trim_matches(|c: char| c.is_whitespace() || is_invisible(c));
        match s.chars().count() {
            0 => Err("must not be empty".into()),
            n if n > Self::MAX_CHARS => Err("must be at most 100 characters".into()),
            _ => Ok(Self(s.to_owned())),
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

/// Unicode's bidirectional formatting characters: embeddings, overrides, isolates, marks.
fn is_bidi_control(c: char) -> bool {
    matches!(c, '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}' | '\u{200E}' | '\u{200F}' | '\u{061C}')
}

/// Characters that show nothing: zero-width space, non-joiner, joiner, word joiner, BOM.
fn is_invisible(c: char) -> bool {
    matches!(c, '\u{200B}'..='\u{200D}' | '\u{2060}' | '\u{FEFF}')
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AffectedSide {
    Left,
    Right,
}

impl AffectedSide {
    pub const ALL: [Self; 2] = [Self::Left, Self::Right];

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "left" => Some(Self::Left),
            "right" => Some(Self::Right),
            _ => None,
        }
    }

    pub fn as_str(self) -> &'static str {
        match self {
            Self::Left => "left",
            Self::Right => "right",
        }
    }
}

/// A patient's per-movement prescription limits (`{"elbow_flexion_extension": {"min_rad": 0.3,
/// "max_rad": 2.0}, ...}`), parsed into the control core's [`Prescription`]: every value is valid
/// (movement keys, `min_rad < max_rad`, both within the human range of the movement, anatomical
/// angles; see `exoarm_control::exercise::prescription`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PrescriptionLimits(Prescription);

impl PrescriptionLimits {
    /// No limits.
    pub const NONE: Self = Self(Prescription::NONE);

    /// Parses the JSON object under `key` of `f`'s body (problems named `key.<movement>.min_rad`
    /// etc.); `None` with the problems recorded when it is not valid. Absent or null is `None`
    /// without a problem.
    pub fn parse_field(f: &mut Fields<'_>, key: &str) -> Option<Self> {
        let value = f.optional_object(key)?;
        let mut p = Prescription::NONE;
        let mut ok = true;
        for (movement_key, limit) in value {
            let Some(movement) = ExerciseType::parse(movement_key)
                .filter(|m| prescription::movement_index(*m).is_some())
            else {
                let names: Vec<_> = prescription::MOVEMENTS.iter().map(|m| m.as_str()).collect();
                f.problem(
                    &format!("{key}.{movement_key}"),
                    format!("unknown movement; one of {}", names.join(", ")),
                );
                ok = false;
                continue;
            };
            let name = |k: &str| format!("{key}.{movement_key}.{k}");
            let Some(limit) = limit.as_object() else {
                f.problem(
                    &format!("{key}.{movement_key}"),
                    "must be an object {\"min_rad\": .., \"max_rad\": ..}",
                );
                ok = false;
                continue;
            };
            if let Some(other) = limit
                .keys()
                .find(|k| !matches!(k.as_str(), "min_rad" | "max_rad"))
            {
                f.problem(&name(other), "unknown key; a limit has min_rad and max_rad");
                ok = false;
            }
            let mut bound = |k: &str| match limit.get(k) {
                Some(Value::Number(n)) => n.as_f64().filter(|x| x.is_finite()).or_else(|| {
                    f.problem(&name(k), "must be a finite number");
                    None
                }),
                None | Some(Value::Null) => {
                    f.problem(&name(k), "is required");
                    None
                }
                Some(_) => {
                    f.problem(&name(k), "must be a number");
                    None
                }
            };
            let (min, max) = (bound("min_rad"), bound("max_rad"));
            let (Some(min), Some(max)) = (min, max) else {
                ok = false;
                continue;
            };
            if let Err(e) = p.set(movement, min, max) {
                f.problem(&format!("{key}.{}", e.field), e.message);
                ok = false;
            }
        }
        ok.then_some(Self(p))
    }

    /// The stored form (`patients.prescription`): the JSON text, `None` without limits.
    pub fn to_stored(&self) -> Option<String> {
        (!self.0.is_empty()).then(|| self.to_json().to_string())
    }

    /// Reads the stored form back (the server wrote it; `Err` if it has been tampered with).
    pub fn from_stored(text: Option<&str>) -> Result<Self, String> {
        let Some(text) = text else {
            return Ok(Self::NONE);
        };
        let value: Value =
            serde_json::from_str(text).map_err(|e| format!("stored prescription: {e}"))?;
        let body = match value {
            Value::Null => return Ok(Self::NONE),
            Value::Object(m) => {
                let mut outer = Map::new();
                outer.insert("prescription".into(), Value::Object(m));
                outer
            }
            _ => return Err("stored prescription: not an object".into()),
        };
        let mut f = Fields::new(&body);
        let parsed = Self::parse_field(&mut f, "prescription");
        let problems = f.into_problems();
        match parsed {
            Some(p) if problems.is_empty() => Ok(p),
            _ => Err(format!("stored prescription is invalid: {problems:?}")),
        }
    }

    /// The JSON object of the contract: one `{"min_rad", "max_rad"}` per limited movement.
    pub fn to_json(&self) -> Value {
        Value::Object(
            self.0
                .iter()
                .map(|(m, min, max)| {
                    (
                        m.as_str().to_owned(),
                        serde_json::json!({"min_rad": min, "max_rad": max}),
                    )
                })
                .collect(),
        )
    }

    /// The control core's prescription.
    pub fn prescription(&self) -> &Prescription {
        &self.0
    }
}

// ---- the patient fields: one parser each, shared by create and patch ----

pub const SEXES: [&str; 3] = ["female", "male", "other"];

fn in_range(fields: &mut Fields<'_>, key: &str, lo: f64, hi: f64, unit: &str) -> Option<f64> {
    let v = fields.optional_f64(key)?;
    if (lo..=hi).contains(&v) {
        Some(v)
    } else {
        fields.problem(key, format!("must be between {lo} and {hi} {unit}"));
        None
    }
}

fn display_name(f: &mut Fields<'_>) -> Option<DisplayName> {
    f.required_str("display_name").and_then(|s| {
        DisplayName::parse(s)
            .map_err(|m| f.problem("display_name", m))
            .ok()
    })
}

fn affected_side(f: &mut Fields<'_>) -> Option<AffectedSide> {
    f.required_str("affected_side").and_then(|s| {
        let side = AffectedSide::parse(s);
        if side.is_none() {
            f.problem("affected_side", "must be \"left\" or \"right\"");
        }
        side
    })
}

/// A whole number from 1900 to 2026; as in JSON (and JSON Schema's `integer`), `1970.0` is the
/// whole number 1970.
fn birth_year(f: &mut Fields<'_>) -> Option<i64> {
    let year = in_range(f, "birth_year", 1900.0, 2026.0, "")?;
    if year.fract() != 0.0 {
        f.problem("birth_year", "must be a whole year");
        return None;
    }
    Some(year as i64)
}

fn sex(f: &mut Fields<'_>) -> Option<&'static str> {
    f.optional_str("sex").and_then(|s| {
        let found = SEXES.into_iter().find(|x| *x == s);
        if found.is_none() {
            f.problem("sex", "must be \"female\", \"male\" or \"other\"");
        }
        found
    })
}

fn height_m(f: &mut Fields<'_>) -> Option<f64> {
    in_range(f, "height_m", 1.0, 2.3, "m")
}

fn mass_kg(f: &mut Fields<'_>) -> Option<f64> {
    in_range(f, "mass_kg", 25.0, 250.0, "kg")
}

// Exoskeleton link ranges with manual adjustment (000 Table 4.3): 155–465 mm, 200–310 mm.
fn upper_arm_length_m(f: &mut Fields<'_>) -> Option<f64> {
    in_range(f, "upper_arm_length_m", 0.155, 0.465, "m")
}

fn forearm_length_m(f: &mut Fields<'_>) -> Option<f64> {
    in_range(f, "forearm_length_m", 0.200, 0.310, "m")
}

fn notes(f: &mut Fields<'_>) -> Option<String> {
    f.optional_str("notes").and_then(|s| {
        if s.chars().count() > 2000 {
            f.problem("notes", "must be at most 2000 characters");
            None
        } else {
            Some(s.to_owned())
        }
    })
}

/// A patient as created by a therapist. Anthropometrics are optional; when given
/// they must be plausible for an adult (ranges from 000 Table 4.3 with margin).
#[derive(Debug, Clone, PartialEq)]
pub struct NewPatient {
    pub display_name: DisplayName,
    pub affected_side: AffectedSide,
    pub birth_year: Option<i64>,
    pub sex: Option<&'static str>,
    pub height_m: Option<f64>,
    pub mass_kg: Option<f64>,
    pub upper_arm_length_m: Option<f64>,
    pub forearm_length_m: Option<f64>,
    pub notes: Option<String>,
}

impl NewPatient {
    pub fn parse(body: &Map<String, Value>) -> Result<Self, ApiError> {
        let mut f = Fields::new(body);
        let display_name = display_name(&mut f);
        let affected_side = affected_side(&mut f);
        let birth_year = birth_year(&mut f);
        let sex = sex(&mut f);
        let height_m = height_m(&mut f);
        let mass_kg = mass_kg(&mut f);
        let upper_arm_length_m = upper_arm_length_m(&mut f);
        let forearm_length_m = forearm_length_m(&mut f);
        let notes = notes(&mut f);
        let value = match (display_name, affected_side) {
            (Some(display_name), Some(affected_side)) => Some(Self {
                display_name,
                affected_side,
                birth_year,
                sex,
                height_m,
                mass_kg,
                upper_arm_length_m,
                forearm_length_m,
                notes,
            }),
            _ => None,
        };
        f.finish(value)
    }
}

/// A partial update of a patient (`PATCH /patients/{id}`): `None` leaves a field as it is;
/// for the optional fields `Some(None)` clears it (JSON `null`). `prescription` replaces the
/// whole object (`null` or `{}` clears every limit).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PatientPatch {
    pub display_name: Option<DisplayName>,
    pub affected_side: Option<AffectedSide>,
    pub birth_year: Option<Option<i64>>,
    pub sex: Option<Option<&'static str>>,
    pub height_m: Option<Option<f64>>,
    pub mass_kg: Option<Option<f64>>,
    pub upper_arm_length_m: Option<Option<f64>>,
    pub forearm_length_m: Option<Option<f64>>,
    pub notes: Option<Option<String>>,
    pub prescription: Option<PrescriptionLimits>,
}

impl PatientPatch {
    /// The fields a patch may change.
    pub const FIELDS: [&'static str; 10] = [
        "display_name",
        "affected_side",
        "birth_year",
        "sex",
        "height_m",
        "mass_kg",
        "upper_arm_length_m",
        "forearm_length_m",
        "notes",
        "prescription",
    ];
    /// Read-only fields of a patient, ignored in a patch (a client may send a patient back).
    const READ_ONLY: [&'static str; 3] = ["id", "created_at", "updated_at"];

    /// Parses a patch with the same field parsers as [`NewPatient::parse`]; every problem is
    /// reported (422), each naming its field.
    pub fn parse(body: &Map<String, Value>) -> Result<Self, ApiError> {
        let mut f = Fields::new(body);
        for key in body.keys() {
            if !Self::FIELDS.contains(&key.as_str()) && !Self::READ_ONLY.contains(&key.as_str()) {
                f.problem(
                    key,
                    format!(
                        "unknown field; a patch may change {}",
                        Self::FIELDS.join(", ")
                    ),
                );
            }
        }
        // absent → None; null → Some(None); a value → its parser (None with a problem if bad).
        fn optional<'a, T>(
            f: &mut Fields<'a>,
            body: &Map<String, Value>,
            key: &str,
            parse: impl FnOnce(&mut Fields<'a>) -> Option<T>,
        ) -> Option<Option<T>> {
            match body.get(key)? {
                Value::Null => Some(None),
                _ => parse(f).map(Some),
            }
        }
        fn required<'a, T>(
            f: &mut Fields<'a>,
            body: &Map<String, Value>,
            key: &str,
            parse: impl FnOnce(&mut Fields<'a>) -> Option<T>,
        ) -> Option<T> {
            match body.get(key)? {
                Value::Null => {
                    f.problem(key, "is required and cannot be cleared");
                    None
                }
                _ => parse(f),
            }
        }
        let patch = Self {
            display_name: required(&mut f, body, "display_name", display_name),
            affected_side: required(&mut f, body, "affected_side", affected_side),
            birth_year: optional(&mut f, body, "birth_year", birth_year),
            sex: optional(&mut f, body, "sex", sex),
            height_m: optional(&mut f, body, "height_m", height_m),
            mass_kg: optional(&mut f, body, "mass_kg", mass_kg),
            upper_arm_length_m: optional(&mut f, body, "upper_arm_length_m", upper_arm_length_m),
            forearm_length_m: optional(&mut f, body, "forearm_length_m", forearm_length_m),
            notes: optional(&mut f, body, "notes", notes),
            prescription: optional(&mut f, body, "prescription", |f| {
                PrescriptionLimits::parse_field(f, "prescription")
            })
            .map(Option::unwrap_or_default),
        };
        f.finish(Some(patch))
    }

    /// Whether the patch changes nothing.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn parse(v: Value) -> Result<NewPatient, ApiError> {
        NewPatient::parse(v.as_object().unwrap())
    }

    #[test]
    fn a_minimal_patient_parses() {
        let p = parse(json!({"display_name": " A. B. ", "affected_side": "left"})).unwrap();
        assert_eq!(p.display_name.as_str(), "A. B.");
        assert_eq!(p.affected_side, AffectedSide::Left);
    }

    fn fields_of(e: ApiError) -> Vec<String> {
        let ApiError::Validation(errors) = e else {
            panic!("expected a validation error, got {e:?}");
        };
        errors.into_iter().map(|e| e.field).collect()
    }

    #[test]
    fn a_prescription_round_trips_through_its_stored_form() {
        let body = json!({"prescription": {
            "shoulder_flexion_extension": {"min_rad": -0.2, "max_rad": 1.4},
            "elbow_flexion_extension": {"min_rad": 0.3, "max_rad": 2.0}}});
        let mut f = Fields::new(body.as_object().unwrap());
        let p = PrescriptionLimits::parse_field(&mut f, "prescription").unwrap();
        assert!(f.into_problems().is_empty());
        assert_eq!(p.to_json(), body["prescription"]);
        let back = PrescriptionLimits::from_stored(p.to_stored().as_deref()).unwrap();
        assert_eq!(back, p);
        assert_eq!(
            back.prescription()
                .limit(ExerciseType::ElbowFlexionExtension),
            Some((0.3, 2.0))
        );
        assert_eq!(PrescriptionLimits::NONE.to_stored(), None);
        assert_eq!(
            PrescriptionLimits::from_stored(None).unwrap(),
            PrescriptionLimits::NONE
        );
        assert!(PrescriptionLimits::from_stored(Some("[1]")).is_err());
    }

    #[test]
    fn a_patch_distinguishes_absent_null_and_values() {
        let p = PatientPatch::parse(
            json!({"notes": null, "height_m": 1.8, "prescription": {}, "id": "ignored"})
                .as_object()
                .unwrap(),
        )
        .unwrap();
        assert_eq!(p.notes, Some(None));
        assert_eq!(p.height_m, Some(Some(1.8)));
        assert_eq!(p.mass_kg, None);
        assert_eq!(p.display_name, None);
        assert_eq!(p.prescription, Some(PrescriptionLimits::NONE));
        assert!(PatientPatch::parse(&Map::new()).unwrap().is_empty());
        let e = PatientPatch::parse(
            json!({"display_name": null, "sex": "x", "birth_year": 1970.5, "wings": 2,
                   "prescription": {"elbow_flexion_extension": {"min_rad": 0.3, "max_rad": 2.0, "mid_rad": 1.0},
                                    "pronation_supination": "wide"}})
            .as_object()
            .unwrap(),
        )
        .unwrap_err();
        let mut fields = fields_of(e);
        fields.sort();
        assert_eq!(
            fields,
            [
                "birth_year",
                "display_name",
                "prescription.elbow_flexion_extension.mid_rad",
                "prescription.pronation_supination",
                "sex",
                "wings"
            ]
        );
    }

    #[test]
    fn every_bad_field_is_named() {
        let Err(ApiError::Validation(errors)) =
            parse(json!({"affected_side": "up", "height_m": 7.0}))
        else {
            panic!("expected a validation error");
        };
        let fields: Vec<_> = errors.iter().map(|e| e.field.as_str()).collect();
        assert_eq!(fields, ["display_name", "affected_side", "height_m"]);
    }
}

#[cfg(test)]
mod display_name_tests {
    use super::DisplayName;

    #[test]
    fn names_in_any_script_pass_and_hidden_or_controlling_characters_do_not() {
        for ok in [
            "Łucja Żak",
            "Иван Петров",
            "محمد علي",
            "山田 太郎",
            "O'Brien-Smith",
        ] {
            assert_eq!(DisplayName::parse(ok).unwrap().as_str(), ok);
        }
        assert_eq!(
            DisplayName::parse("  Ada \u{200B}").unwrap().as_str(),
            "Ada"
        );
        for bad in [
            "Ada\u{0000}",
            "Ada\nLovelace",
            "Ada\u{202E}ecalevol",
            "\u{2066}x",
            "\u{200B}\u{200D}",
            "   ",
        ] {
            assert!(DisplayName::parse(bad).is_err(), "{bad:?}");
        }
    }
}
