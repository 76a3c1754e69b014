use serde_json::{Map, Value};

use crate::error::ApiError;
use crate::json::Fields;

/// 1–100 characters after trimming.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct DisplayName(String);

impl DisplayName {
    pub fn parse(s: &str) -> Result<Self, String> {
        let s = s.trim();
        match s.chars().count() {
            0 => Err("must not be empty".into()),
            n if n > 100 => Err("must be at most 100 characters".into()),
            _ => Ok(Self(s.to_owned())),
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AffectedSide {
    Left,
    Right,
}

impl AffectedSide {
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

fn in_range(fields: &mut Fields<'_>, key: &str, lo: f64, hi: f64, unit: &str) -> Option<f64> {
    let v = fields.optional_f64(key)?;
    if (lo..=hi).contains(&v) {
        Some(v)
    } else {
        fields.problem(key, format!("must be between {lo} and {hi} {unit}"));
        None
    }
}

impl NewPatient {
    pub fn parse(body: &Map<String, Value>) -> Result<Self, ApiError> {
        let mut f = Fields::new(body);
        let display_name = f.required_str("display_name").and_then(|s| {
            DisplayName::parse(s)
                .map_err(|m| f.problem("display_name", m))
                .ok()
        });
        let affected_side = f.required_str("affected_side").and_then(|s| {
            let side = AffectedSide::parse(s);
            if side.is_none() {
                f.problem("affected_side", "must be \"left\" or \"right\"");
            }
            side
        });
        let birth_year = in_range(&mut f, "birth_year", 1900.0, 2026.0, "").map(|y| y as i64);
        if birth_year.is_some_and(|y| body.get("birth_year").and_then(Value::as_i64) != Some(y)) {
            f.problem("birth_year", "must be a whole year");
        }
        let sex = f.optional_str("sex").and_then(|s| match s {
            "female" => Some("female"),
            "male" => Some("male"),
            "other" => Some("other"),
            _ => {
                f.problem("sex", "must be \"female\", \"male\" or \"other\"");
                None
            }
        });
        let height_m = in_range(&mut f, "height_m", 1.0, 2.3, "m");
        let mass_kg = in_range(&mut f, "mass_kg", 25.0, 250.0, "kg");
        // Exoskeleton link ranges with manual adjustment (000 Table 4.3): 155–465 mm, 200–310 mm.
        let upper_arm_length_m = in_range(&mut f, "upper_arm_length_m", 0.155, 0.465, "m");
        let forearm_length_m = in_range(&mut f, "forearm_length_m", 0.200, 0.310, "m");
        let notes = f.optional_str("notes").and_then(|s| {
            if s.chars().count() > 2000 {
                f.problem("notes", "must be at most 2000 characters");
                None
            } else {
                Some(s.to_owned())
            }
        });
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
