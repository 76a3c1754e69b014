//! Digital-twin characterization: the AssistOn-Arm thesis's measurements (000 Tables 4.1,
//! 4.2, 4.5–4.8, §3.2, Ch. 5; digest in `device-facts.md`) repeated on the simulated device,
//! thesis value beside twin value, and — for the tracking experiments — our best controller
//! on the same twin.
//!
//! Each experiment is a pure function of its [`ExperimentParams`] (defaults = the thesis's
//! set-up): it builds a simulated device, drives it with the controller the thesis used (the
//! `control_law` functions on the plant at 1 kHz — a test rig, not a therapy session: the
//! thesis's figures come from ranges and speeds beyond the human limits the supervisor
//! enforces on patients) and returns a table and the raw data. Off the tick: allocates
//! freely, never does I/O.

use std::collections::BTreeMap;

/// Experiments, in the order.
pub const EXPERIMENTS: [&str; 9] = [
    "backdrivability",
    "stiffness_rendering",
    "task_circle",
    "joint_sines",
    "sh_flexion",
    "gravity_compensation",
    "workspace",
    "manipulability",
    "rom",
];

/// One figure: the thesis's, the twin's, and our improved controller's where there is one.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Row {
    /// What was measured, e.g. `"abduction backdrive torque"`.
    pub name: String,
    /// Unit, e.g. `"N·m"`, `"mm"`, `"°"`, `"%"`.
    pub unit: String,
    /// The published figure (`None` where the thesis has none, e.g. a rerun with other loads).
    pub thesis: Option<f64>,
    /// The twin's figure with the thesis's controller.
    pub twin: f64,
    /// `twin / thesis` (`None` without a thesis figure).
    pub ratio: Option<f64>,
    /// Our best controller's figure on the same twin, where the experiment has one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub improved: Option<f64>,
}

impl Row {
    /// A row with its ratio filled in.
    pub fn new(name: &str, unit: &str, thesis: Option<f64>, twin: f64) -> Self {
        Self {
            name: name.to_string(),
            unit: unit.to_string(),
            thesis,
            twin,
            ratio: thesis.filter(|t| *t != 0.0).map(|t| twin / t),
            improved: None,
        }
    }

    /// The same row with our controller's figure.
    pub fn with_improved(mut self, improved: f64) -> Self {
        self.improved = Some(improved);
        self
    }
}

/// A named series of points for plots and the raw data (`x`, `y` in the units given).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Series {
    /// Legend, e.g. `"reference"`, `"twin"`, `"improved"`.
    pub name: String,
    /// Unit of `x`.
    pub x_unit: String,
    /// Unit of `y`.
    pub y_unit: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates.
    pub y: Vec<f64>,
}

/// One plot of an experiment.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Plot {
    /// Title.
    pub title: String,
    /// `"line"` (series against x), `"xy"` (a path in a plane, equal axes), `"scatter"`.
    pub kind: String,
    /// The series drawn.
    pub series: Vec<Series>,
}

/// What an experiment returns (the contract's `{"experiment","rows","data"}`; `data` holds
/// the plots and any extra named values).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ExperimentResult {
    /// Experiment name (one of [`EXPERIMENTS`]).
    pub experiment: String,
    /// The results table.
    pub rows: Vec<Row>,
    /// Raw data.
    pub data: ExperimentData,
}

/// Raw data of an experiment.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ExperimentData {
    /// Parameters actually used (defaults filled in), SI.
    pub params: BTreeMap<String, serde_json::Value>,
    /// Plots (reference vs actual, fitted line, GH loop, workspace, ...).
    pub plots: Vec<Plot>,
}

/// Parameters of a run: a JSON object from the request body, each experiment reading its
/// own keys and defaulting to the thesis's set-up.
pub type ExperimentParams = serde_json::Map<String, serde_json::Value>;

/// Why an experiment could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ExperimentError {
    /// Unknown experiment name.
    #[error("unknown experiment \"{0}\"")]
    Unknown(String),
    /// A parameter is invalid: (field, message).
    #[error("{0}: {1}")]
    Param(String, String),
}

pub mod backdrivability;
pub mod gravity;
pub mod joint_sines;
pub mod kinematic;
pub mod rig;
pub mod sh_flexion;
pub mod stiffness;
pub mod task_circle;

/// Runs experiment `name` with `params` (missing keys take the thesis's values).
pub fn run(name: &str, params: &ExperimentParams) -> Result<ExperimentResult, ExperimentError> {
    match name {
        "backdrivability" => backdrivability::run(params),
        "stiffness_rendering" => stiffness::run(params),
        "task_circle" => task_circle::run(params),
        "joint_sines" => joint_sines::run(params),
        "sh_flexion" => sh_flexion::run(params),
        "gravity_compensation" => gravity::run(params),
        "workspace" => kinematic::workspace(params),
        "manipulability" => kinematic::manipulability(params),
        "rom" => kinematic::rom(params),
        other => Err(ExperimentError::Unknown(other.to_string())),
    }
}

/// Reads number `key` (default `default`), checking `range` (inclusive).
pub fn number(
    params: &ExperimentParams,
    key: &str,
    default: f64,
    range: (f64, f64),
) -> Result<f64, ExperimentError> {
    let v = match params.get(key) {
        None | Some(serde_json::Value::Null) => default,
        Some(serde_json::Value::Number(n)) => n.as_f64().unwrap_or(f64::NAN),
        Some(_) => {
            return Err(ExperimentError::Param(
                key.to_string(),
                "must be a number".to_string(),
            ));
        }
    };
    if !v.is_finite() || v < range.0 || v > range.1 {
        return Err(ExperimentError::Param(
            key.to_string(),
            format!("must be between {} and {} (got {v})", range.0, range.1),
        ));
    }
    Ok(v)
}

/// Reads an array of numbers `key` (default `default`), each within `range`, 1..=`max_len`
/// entries.
pub fn numbers(
    params: &ExperimentParams,
    key: &str,
    default: &[f64],
    range: (f64, f64),
    max_len: usize,
) -> Result<Vec<f64>, ExperimentError> {
    let values: Vec<f64> = match params.get(key) {
        None | Some(serde_json::Value::Null) => default.to_vec(),
        Some(serde_json::Value::Array(a)) => {
            a.iter().map(|v| v.as_f64().unwrap_or(f64::NAN)).collect()
        }
        Some(_) => {
            return Err(ExperimentError::Param(
                key.to_string(),
                "must be an array of numbers".to_string(),
            ));
        }
    };
    if values.is_empty() || values.len() > max_len {
        return Err(ExperimentError::Param(
            key.to_string(),
            format!("must have 1 to {max_len} entries"),
        ));
    }
    if let Some(bad) = values
        .iter()
        .find(|v| !v.is_finite() || **v < range.0 || **v > range.1)
    {
        return Err(ExperimentError::Param(
            key.to_string(),
            format!(
                "every entry must be between {} and {} (got {bad})",
                range.0, range.1
            ),
        ));
    }
    Ok(values)
}

/// Records `value` under `key` in `data.params`.
pub fn record(data: &mut ExperimentData, key: &str, value: impl serde::Serialize) {
    data.params.insert(
        key.to_string(),
        serde_json::to_value(value).unwrap_or(serde_json::Value::Null),
    );
}
