//! What the report knows about each stored exercise metric: its JSON key, label, unit, which
//! way is better, its FHIR code and UCUM unit; and the human normative ranges of motion.
//!
//! The metrics are `exoarm_control::metrics::ExerciseMetrics` as stored with each exercise
//! (`exercises.metrics`, JSON). They are read back by key, so an exercise stored before a
//! metric existed simply has no value for it.

use serde_json::Value;

/// Which way a metric improves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Direction {
    /// Larger is better (range of motion, smoothness, active contribution).
    Higher,
    /// Smaller is better (tracking error, assistance, safety events).
    Lower,
    /// Closer to a norm is better (the SH ratio: 2).
    Target(f64),
    /// Neither: context decides (duration, GH translation, forces).
    Neutral,
}

impl Direction {
    pub fn as_str(self) -> Option<&'static str> {
        match self {
            Self::Higher => Some("higher"),
            Self::Lower => Some("lower"),
            Self::Target(_) => Some("target"),
            Self::Neutral => None,
        }
    }

    /// Whether `a` is better than `b`.
    pub fn better(self, a: f64, b: f64) -> bool {
        match self {
            Self::Higher => a > b,
            Self::Lower => a < b,
            Self::Target(t) => (a - t).abs() < (b - t).abs(),
            Self::Neutral => false,
        }
    }
}

/// The unit of a metric's values (SI, as stored).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// The DoF's own unit (`rad` or `m`).
    OfDof,
    /// The unit of a generalized force on the DoF: `N.m` on a rotation, `N` on a translation.
    ForceOfDof,
    /// A fixed unit: `s`, `m`, `N`, `J`, `1` (ratio), `count`.
    Fixed(&'static str),
}

/// Where a metric's value sits in the stored JSON.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// `metrics[key]`, a number.
    Scalar(&'static str),
    /// `metrics[key][dof]`, one number per DoF.
    PerDof(&'static str),
    /// `metrics[key][field]`, a number inside an object.
    Field(&'static str, &'static str),
}

/// One reported metric.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    /// Name in the API (the stored key, or `<key>_<field>` for an object's field).
    pub name: &'static str,
    /// Human label.
    pub label: &'static str,
    pub source: Source,
    pub unit: Unit,
    pub direction: Direction,
    /// FHIR code: `(system, code, display)`.
    pub code: (&'static str, &'static str, &'static str),
}

/// The project's FHIR CodeSystem for exercise metrics no LOINC code describes.
pub const CODE_SYSTEM: &str = "https://exoarm.dev/fhir/CodeSystem/exercise-metric";
/// LOINC.
pub const LOINC: &str = "http://loinc.org";
/// The GH:scapulothoracic norm (Inman 1944; device-facts "Scapulohumeral rhythm").
pub const SH_RATIO_NORM: f64 = 2.0;

const fn own(
    code: &'static str,
    display: &'static str,
) -> (&'static str, &'static str, &'static str) {
    (CODE_SYSTEM, code, display)
}

/// Every reported metric, in report order.
pub const METRICS: [Metric; 19] = [
    Metric {
        name: "duration_s",
        label: "Exercise duration",
        source: Source::Scalar("duration_s"),
        unit: Unit::Fixed("s"),
        direction: Direction::Neutral,
        // LOINC 101691-4 "Duration of physical activity" (Time, quantitative, measured).
        code: (LOINC, "101691-4", "Duration of physical activity"),
    },
    Metric {
        name: "repetitions",
        label: "Repetitions",
        source: Source::Scalar("repetitions"),
        unit: Unit::Fixed("count"),
        direction: Direction::Neutral,
        code: own("repetitions", "Completed repetitions"),
    },
    Metric {
        name: "range_of_motion",
        label: "Range of motion",
        source: Source::PerDof("range_of_motion"),
        unit: Unit::OfDof,
        direction: Direction::Higher,
        code: own(
            "range-of-motion",
            "Range of motion (max − min of the measured position)",
        ),
    },
    Metric {
        name: "rms_error",
        label: "Tracking error (RMS)",
        source: Source::PerDof("rms_error"),
        unit: Unit::OfDof,
        direction: Direction::Lower,
        code: own("rms-tracking-error", "RMS tracking error"),
    },
    Metric {
        name: "max_abs_error",
        label: "Largest tracking error",
        source: Source::PerDof("max_abs_error"),
        unit: Unit::OfDof,
        direction: Direction::Lower,
        code: own("max-tracking-error", "Largest absolute tracking error"),
    },
    Metric {
        name: "smoothness_sparc",
        label: "Smoothness (SPARC)",
        source: Source::PerDof("smoothness_sparc"),
        unit: Unit::Fixed("1"),
        direction: Direction::Higher,
        code: own(
            "smoothness-sparc",
            "Movement smoothness, spectral arc length (SPARC)",
        ),
    },
    Metric {
        name: "peak_interaction_force_n",
        label: "Peak interaction force",
        source: Source::Scalar("peak_interaction_force_n"),
        unit: Unit::Fixed("N"),
        direction: Direction::Neutral,
        code: own(
            "peak-interaction-force",
            "Peak human-device interaction force",
        ),
    },
    Metric {
        name: "peak_interaction",
        label: "Peak interaction per joint",
        source: Source::PerDof("peak_interaction"),
        unit: Unit::ForceOfDof,
        direction: Direction::Neutral,
        code: own(
            "peak-interaction-per-joint",
            "Peak force or torque the limb exerted on the device along the joint",
        ),
    },
    Metric {
        name: "rms_interaction",
        label: "Interaction per joint (RMS)",
        source: Source::PerDof("rms_interaction"),
        unit: Unit::ForceOfDof,
        direction: Direction::Neutral,
        code: own(
            "rms-interaction-per-joint",
            "RMS force or torque the limb exerted on the device along the joint",
        ),
    },
    Metric {
        name: "gh_translation_range_x",
        label: "GH-centre range, protraction/retraction",
        source: Source::Field("gh_translation_range_m", "x"),
        unit: Unit::Fixed("m"),
        direction: Direction::Neutral,
        code: own(
            "gh-translation-range-x",
            "Glenohumeral centre excursion, protraction/retraction",
        ),
    },
    Metric {
        name: "gh_translation_range_z",
        label: "GH-centre range, elevation/depression",
        source: Source::Field("gh_translation_range_m", "z"),
        unit: Unit::Fixed("m"),
        direction: Direction::Neutral,
        code: own(
            "gh-translation-range-z",
            "Glenohumeral centre excursion, elevation/depression",
        ),
    },
    Metric {
        name: "gh_translation_path",
        label: "GH-centre path length",
        source: Source::Field("gh_translation_range_m", "path"),
        unit: Unit::Fixed("m"),
        direction: Direction::Neutral,
        code: own("gh-translation-path", "Glenohumeral centre path length"),
    },
    Metric {
        name: "sh_ratio",
        label: "SH ratio (GH:scapulothoracic)",
        source: Source::Scalar("sh_ratio"),
        unit: Unit::Fixed("1"),
        direction: Direction::Target(SH_RATIO_NORM),
        code: own(
            "sh-ratio",
            "Scapulohumeral rhythm, GH:scapulothoracic ratio",
        ),
    },
    Metric {
        name: "active_contribution",
        label: "Active contribution",
        source: Source::Scalar("active_contribution"),
        unit: Unit::Fixed("1"),
        direction: Direction::Higher,
        code: own(
            "active-contribution",
            "Share of the interface work done by the patient",
        ),
    },
    Metric {
        name: "patient_work_j",
        label: "Patient work",
        source: Source::Scalar("patient_work_j"),
        unit: Unit::Fixed("J"),
        direction: Direction::Higher,
        code: own("patient-work", "Mechanical work of the limb on the device"),
    },
    Metric {
        name: "device_work_j",
        label: "Device work",
        source: Source::Scalar("device_work_j"),
        unit: Unit::Fixed("J"),
        direction: Direction::Lower,
        code: own("device-work", "Mechanical work of the device on the limb"),
    },
    Metric {
        name: "mean_assistance",
        label: "Mean assistance",
        source: Source::Scalar("mean_assistance"),
        unit: Unit::Fixed("1"),
        direction: Direction::Lower,
        code: own("mean-assistance", "Mean assist-as-needed support level"),
    },
    Metric {
        name: "final_assistance",
        label: "Final assistance",
        source: Source::Scalar("final_assistance"),
        unit: Unit::Fixed("1"),
        direction: Direction::Lower,
        code: own(
            "final-assistance",
            "Assist-as-needed support level at the end",
        ),
    },
    Metric {
        name: "safety_events",
        label: "Safety events",
        source: Source::Scalar("safety_events"),
        unit: Unit::Fixed("count"),
        direction: Direction::Lower,
        code: own("safety-events", "Safety events during the exercise"),
    },
];

/// The metric called `name`.
pub fn metric(name: &str) -> Option<&'static Metric> {
    METRICS.iter().find(|m| m.name == name)
}

impl Metric {
    /// Its values in one exercise's stored metrics: `(dof, value)`, `dof` `None` unless
    /// per DoF; non-finite and missing values are left out; DoFs in key order.
    pub fn values<'a>(&self, metrics: &'a Value) -> Vec<(Option<&'a str>, f64)> {
        let finite = |v: &Value| v.as_f64().filter(|x| x.is_finite());
        match self.source {
            Source::Scalar(key) => metrics
                .get(key)
                .and_then(finite)
                .map(|v| (None, v))
                .into_iter()
                .collect(),
            Source::Field(key, field) => metrics
                .get(key)
                .and_then(|o| o.get(field))
                .and_then(finite)
                .map(|v| (None, v))
                .into_iter()
                .collect(),
            Source::PerDof(key) => metrics
                .get(key)
                .and_then(Value::as_object)
                .map(|o| {
                    o.iter()
                        .filter_map(|(dof, v)| finite(v).map(|x| (Some(dof.as_str()), x)))
                        .collect()
                })
                .unwrap_or_default(),
        }
    }

    /// The SI unit of its values for `dof`.
    pub fn unit_for(&self, dof: Option<&str>) -> &'static str {
        match self.unit {
            Unit::Fixed(u) => u,
            Unit::OfDof => dof.map_or("1", dof_unit),
            Unit::ForceOfDof => dof.map_or("1", |d| match dof_unit(d) {
                "rad" => "N.m",
                "m" => "N",
                other => other,
            }),
        }
    }
}

/// The unit of a DoF from its name (the contract puts the unit in every name: `_rad`, `_m`).
pub fn dof_unit(dof: &str) -> &'static str {
    if dof.ends_with("_rad") {
        "rad"
    } else if dof.ends_with("_m") {
        "m"
    } else {
        "1"
    }
}

/// A unit for people: `rad` shown in degrees, `m` in millimetres, ratios as they are.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Display {
    /// Multiplies the SI value.
    pub factor: f64,
    /// The shown unit (UCUM code where it is one: `deg`, `mm`, `s`, `N`, `J`, `1`).
    pub unit: &'static str,
    /// The unit as printed next to a figure.
    pub symbol: &'static str,
}

/// How a value in SI `unit` is shown and exported (FHIR uses the same units).
pub fn display(unit: &str) -> Display {
    let d = |factor, unit, symbol| Display {
        factor,
        unit,
        symbol,
    };
    match unit {
        "rad" => d(180.0 / core::f64::consts::PI, "deg", "°"),
        "m" => d(1000.0, "mm", "mm"),
        "s" => d(1.0, "s", "s"),
        "N" => d(1.0, "N", "N"),
        "N.m" => d(1.0, "N.m", "N·m"),
        "J" => d(1.0, "J", "J"),
        "count" => d(1.0, "{count}", ""),
        _ => d(1.0, "1", ""),
    }
}

/// The human range of motion of a movement (device-facts, Tables 4.1/4.2 of the AssistOn-Arm
/// thesis), in the DoF's coordinates and SI unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normative {
    /// The movement, as the table names it.
    pub movement: &'static str,
    /// Lower and upper end in the DoF's coordinates (rad or m).
    pub min: f64,
    pub max: f64,
}

impl Normative {
    /// Its extent, max − min.
    pub fn range(&self) -> f64 {
        self.max - self.min
    }
}

const fn deg(d: f64) -> f64 {
    d * core::f64::consts::PI / 180.0
}

/// Where the normative ranges come from.
pub const NORMATIVE_SOURCE: &str =
    "device-facts: human ranges of motion (AssistOn-Arm thesis, Tables 4.1, 4.2)";

/// The normative range of the movement a DoF measures, in the DoF's convention (see
/// `exoarm_control::device`: abduction is horizontal, measured from the sagittal plane, so
/// 30° abduction / 140° adduction from the frontal plane is −50°..+120°; gh_x + = protraction,
/// gh_z + = elevation). Internal/external rotation is not in the tables: `None`.
pub fn normative(dof: &str) -> Option<Normative> {
    let n = |movement, min, max| Some(Normative { movement, min, max });
    match dof {
        "flexion_rad" => n(
            "sagittal flexion/extension (180° / 50°)",
            deg(-50.0),
            deg(180.0),
        ),
        // The 5-DoF device measures shoulder flexion above the horizontal (0 = arm level
        // forward, anatomical 90°): the same human range, 90° lower in its coordinate.
        "shoulder_flexion_rad" => n(
            "sagittal flexion/extension (180° / 50°), from the horizontal",
            deg(-140.0),
            deg(90.0),
        ),
        "abduction_rad" | "shoulder_abduction_rad" => n(
            "horizontal abduction/adduction (30° / 140°)",
            deg(-50.0),
            deg(120.0),
        ),
        "gh_x_m" => n(
            "scapular protraction/retraction (25 / 25 mm)",
            -0.025,
            0.025,
        ),
        "gh_z_m" => n("scapular elevation/depression (30 / 50 mm)", -0.050, 0.030),
        "elbow_rad" => n("elbow flexion/extension (146° / 0°)", 0.0, deg(146.0)),
        "pronation_rad" => n(
            "forearm pronation/supination (80° / 90°)",
            deg(-90.0),
            deg(80.0),
        ),
        "wrist_flexion_rad" => n("wrist flexion/extension (54° / 60°)", deg(-60.0), deg(54.0)),
        "wrist_deviation_rad" => n(
            "wrist ulnar/radial deviation (40° / 17°)",
            deg(-17.0),
            deg(40.0),
        ),
        _ => None,
    }
}

/// A short label of a DoF (the movement it measures).
pub fn dof_label(dof: &str) -> &str {
    match dof {
        "flexion_rad" | "shoulder_flexion_rad" => "shoulder flexion",
        "abduction_rad" | "shoulder_abduction_rad" => "horizontal abduction",
        "gh_x_m" => "GH protraction",
        "gh_z_m" => "GH elevation",
        "ie_rotation_rad" => "internal/external rotation",
        "elbow_rad" => "elbow flexion",
        "pronation_rad" => "pronation",
        "wrist_flexion_rad" => "wrist flexion",
        "wrist_deviation_rad" => "wrist deviation",
        other => other,
    }
}

/// A short label of an exercise type.
pub fn type_label(kind: &str) -> &str {
    match kind {
        "gh_mobilisation" => "GH mobilisation",
        "scapular_stabilisation" => "Scapular stabilisation",
        "sh_rhythm" => "SH rhythm",
        "shoulder_flexion_extension" => "Shoulder flexion/extension",
        "shoulder_abduction_adduction" => "Shoulder abduction/adduction",
        "internal_external_rotation" => "Internal/external rotation",
        "elbow_flexion_extension" => "Elbow flexion/extension",
        "pronation_supination" => "Pronation/supination",
        other => other,
    }
}

/// A short label of a mode.
pub fn mode_label(mode: &str) -> &str {
    match mode {
        "active_assisted" => "active-assisted",
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn values_are_read_by_shape_and_missing_ones_left_out() {
        let m = json!({"duration_s": 4.0, "rms_error": {"b_rad": 0.1, "a_m": 0.002, "c_rad": null},
            "gh_translation_range_m": {"x": 0.01, "z": 0.02, "path": 0.3}, "sh_ratio": null});
        assert_eq!(metric("duration_s").unwrap().values(&m), [(None, 4.0)]);
        assert_eq!(
            metric("rms_error").unwrap().values(&m),
            [(Some("a_m"), 0.002), (Some("b_rad"), 0.1)]
        );
        assert_eq!(
            metric("gh_translation_range_z").unwrap().values(&m),
            [(None, 0.02)]
        );
        assert!(metric("sh_ratio").unwrap().values(&m).is_empty());
        assert!(
            metric("mean_assistance")
                .unwrap()
                .values(&json!({}))
                .is_empty()
        );
        assert_eq!(metric("rms_error").unwrap().unit_for(Some("a_m")), "m");
    }

    #[test]
    fn normative_ranges_follow_the_tables_in_dof_coordinates() {
        let flexion = normative("flexion_rad").unwrap();
        assert!((flexion.range().to_degrees() - 230.0).abs() < 1e-9);
        assert!((normative("gh_z_m").unwrap().range() - 0.080).abs() < 1e-12);
        assert!(normative("ie_rotation_rad").is_none());
        assert!(Direction::Target(2.0).better(2.1, 1.7));
        assert!(Direction::Lower.better(0.1, 0.2));
    }
}
