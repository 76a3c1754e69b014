//! Parameter schemas: what each exercise accepts on a given device, with units, ranges and
//! defaults. The validators read their parameters through these specs ([`Values::parse`]), so
//! the schema the API publishes and the checks that run are the same data.

use super::{FieldError, ParamSource, field};

/// Value type of a parameter.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ParamKind {
    /// A finite number.
    Number,
    /// A whole number.
    Integer,
    /// One of a fixed set of strings.
    Choice(&'static [&'static str]),
}

/// One parameter of an exercise.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ParamSpec {
    /// Key under `params`.
    pub name: &'static str,
    /// Value type.
    pub kind: ParamKind,
    /// SI unit (`m`, `rad`, `Hz`, `s`, `N`, `N/m`, `N·m/rad`, `1` for a ratio).
    pub unit: &'static str,
    /// Smallest accepted value (inclusive).
    pub minimum: Option<f64>,
    /// Largest accepted value (inclusive).
    pub maximum: Option<f64>,
    /// Value used when the parameter is absent (numbers).
    pub default: Option<f64>,
    /// Value used when the parameter is absent (choices).
    pub default_choice: Option<&'static str>,
    /// Must be given. `repetitions`/`duration_s` are both optional here: exactly one of them
    /// is required, which [`super::timing::parse_length`] checks.
    pub required: bool,
    /// What it does, for the therapist.
    pub description: &'static str,
}

impl ParamSpec {
    /// A number in `[minimum, maximum]`.
    pub fn number(
        name: &'static str,
        unit: &'static str,
        range: (f64, f64),
        description: &'static str,
    ) -> Self {
        Self {
            name,
            kind: ParamKind::Number,
            unit,
            minimum: Some(range.0),
            maximum: Some(range.1),
            default: None,
            default_choice: None,
            required: true,
            description,
        }
    }

    /// A choice among `options`.
    pub fn choice(
        name: &'static str,
        options: &'static [&'static str],
        description: &'static str,
    ) -> Self {
        Self {
            name,
            kind: ParamKind::Choice(options),
            unit: "",
            minimum: None,
            maximum: None,
            default: None,
            default_choice: None,
            required: true,
            description,
        }
    }

    /// Optional, with a default.
    pub fn or(mut self, default: f64) -> Self {
        self.required = false;
        self.default = Some(default);
        self
    }

    /// Optional choice, with a default.
    pub fn or_choice(mut self, default: &'static str) -> Self {
        self.required = false;
        self.default_choice = Some(default);
        self
    }

    /// Optional without a default (the validator decides).
    pub fn optional(mut self) -> Self {
        self.required = false;
        self
    }
}

/// `repetitions` and `duration_s`, accepted by every type.
pub fn length_specs() -> [ParamSpec; 2] {
    [
        ParamSpec {
            kind: ParamKind::Integer,
            ..ParamSpec::number(
                "repetitions",
                "1",
                (1.0, super::timing::MAX_REPETITIONS as f64),
                "number of full cycles (give this or duration_s)",
            )
        }
        .optional(),
        ParamSpec::number(
            "duration_s",
            "s",
            (0.0, super::timing::MAX_DURATION_S),
            "length of the exercise (give this or repetitions)",
        )
        .optional(),
    ]
}

/// Parameter values read and range-checked against their specs.
#[derive(Debug, Clone, Default)]
pub struct Values {
    numbers: Vec<(&'static str, f64)>,
    choices: Vec<(&'static str, &'static str)>,
}

fn format_value(v: f64, unit: &str) -> String {
    if unit.is_empty() || unit == "1" {
        format!("{v}")
    } else {
        format!("{v} {unit}")
    }
}

impl Values {
    /// Reads every spec from `params` (defaults for absent optional ones); each problem goes to
    /// `errors` naming `params.<name>`. Specs named `repetitions` / `duration_s` are skipped
    /// (see [`super::timing::parse_length`]).
    pub fn parse(
        params: &dyn ParamSource,
        specs: &[ParamSpec],
        errors: &mut Vec<FieldError>,
    ) -> Self {
        let mut out = Values::default();
        for spec in specs {
            if matches!(spec.name, "repetitions" | "duration_s") {
                continue;
            }
            let key = format!("params.{}", spec.name);
            match spec.kind {
                ParamKind::Choice(options) => match params.text(spec.name) {
                    Ok(Some(s)) => match options.iter().find(|o| **o == s) {
                        Some(o) => out.choices.push((spec.name, o)),
                        None => errors.push(field(
                            &key,
                            format!(
                                "unknown {} \"{s}\"; expected one of {}",
                                spec.name,
                                options.join(", ")
                            ),
                        )),
                    },
                    Ok(None) => match spec.default_choice {
                        Some(d) => out.choices.push((spec.name, d)),
                        None if spec.required => errors.push(field(
                            &key,
                            format!("{} is required: one of {}", spec.name, options.join(", ")),
                        )),
                        None => {}
                    },
                    Err(mut e) => {
                        e.field = key;
                        errors.push(e);
                    }
                },
                ParamKind::Number | ParamKind::Integer => {
                    let value = match params.number(spec.name) {
                        Ok(Some(v)) if v.is_finite() => v,
                        Ok(Some(v)) => {
                            errors.push(field(&key, format!("must be a finite number (got {v})")));
                            continue;
                        }
                        Ok(None) => {
                            if let Some(d) = spec.default {
                                out.numbers.push((spec.name, d));
                            } else if spec.required {
                                errors.push(field(
                                    &key,
                                    format!("{} is required ({})", spec.name, spec.description),
                                ));
                            }
                            continue;
                        }
                        Err(mut e) => {
                            e.field = key;
                            errors.push(e);
                            continue;
                        }
                    };
                    let lo = spec.minimum.unwrap_or(f64::NEG_INFINITY);
                    let hi = spec.maximum.unwrap_or(f64::INFINITY);
                    if spec.kind == ParamKind::Integer && value.fract() != 0.0 {
                        errors.push(field(&key, format!("must be a whole number (got {value})")));
                    } else if !(lo - 1e-12..=hi + 1e-12).contains(&value) {
                        errors.push(field(
                            &key,
                            format!(
                                "{} {} is outside {} .. {}",
                                spec.name,
                                format_value(value, spec.unit),
                                format_value(lo, spec.unit),
                                format_value(hi, spec.unit)
                            ),
                        ));
                    } else {
                        out.numbers.push((spec.name, value));
                    }
                }
            }
        }
        out
    }

    /// The value of `name` (given, or its default), if valid.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.numbers
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }

    /// The choice of `name` (given, or its default), if valid.
    pub fn choice(&self, name: &str) -> Option<&'static str> {
        self.choices
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, v)| *v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exercise::{ParamList, ParamValue};

    #[test]
    fn defaults_ranges_and_names() {
        let specs = [
            ParamSpec::number("a_rad", "rad", (0.0, 1.0), "a"),
            ParamSpec::number("k", "N/m", (1.0, 10.0), "k").or(5.0),
            ParamSpec::choice("form", &["x", "y"], "f").or_choice("y"),
        ];
        let mut errors = Vec::new();
        let v = Values::parse(
            &ParamList(&[("a_rad", ParamValue::Number(0.5))]),
            &specs,
            &mut errors,
        );
        assert!(errors.is_empty(), "{errors:?}");
        assert_eq!(v.number("a_rad"), Some(0.5));
        assert_eq!(v.number("k"), Some(5.0));
        assert_eq!(v.choice("form"), Some("y"));

        let mut errors = Vec::new();
        Values::parse(
            &ParamList(&[
                ("k", ParamValue::Number(11.0)),
                ("form", ParamValue::Text("z")),
            ]),
            &specs,
            &mut errors,
        );
        let fields: Vec<_> = errors.iter().map(|e| e.field.as_str()).collect();
        assert_eq!(fields, ["params.a_rad", "params.k", "params.form"]);
        assert!(
            errors[1]
                .message
                .contains("11 N/m is outside 1 N/m .. 10 N/m")
        );
    }
}
