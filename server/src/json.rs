//! Request bodies: a JSON-object extractor and a field reader that collects every
//! problem at once, so handlers parse into domain types instead of validating later.

use axum::extract::{FromRequest, Request};
use serde_json::{Map, Value};

use crate::error::{ApiError, FieldProblem};

/// The body as a JSON object; 400 if it is not JSON or not an object.
#[derive(Debug)]
pub struct JsonObject(pub Map<String, Value>);

impl<S: Send + Sync> FromRequest<S> for JsonObject {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let is_json = req
            .headers()
            .get(axum::http::header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|ct| ct.starts_with("application/json") || ct.contains("+json"));
        if !is_json {
            return Err(ApiError::MalformedBody(
                "expected a JSON body with Content-Type: application/json".into(),
            ));
        }
        let bytes = axum::body::Bytes::from_request(req, state)
            .await
            .map_err(|e| ApiError::MalformedBody(format!("could not read the body: {e}")))?;
        match serde_json::from_slice::<Value>(&bytes) {
            Ok(Value::Object(map)) => Ok(Self(map)),
            Ok(_) => Err(ApiError::MalformedBody(
                "the body must be a JSON object".into(),
            )),
            Err(e) => Err(ApiError::MalformedBody(format!(
                "the body is not valid JSON: {e}"
            ))),
        }
    }
}

/// Reads typed fields out of a JSON object, recording one problem per bad field.
#[derive(Debug)]
pub struct Fields<'a> {
    map: &'a Map<String, Value>,
    prefix: &'static str,
    problems: Vec<FieldProblem>,
}

impl<'a> Fields<'a> {
    pub fn new(map: &'a Map<String, Value>) -> Self {
        Self {
            map,
            prefix: "",
            problems: Vec::new(),
        }
    }

    fn name(&self, key: &str) -> String {
        format!("{}{key}", self.prefix)
    }

    pub fn problem(&mut self, key: &str, message: impl Into<String>) {
        let field = self.name(key);
        self.problems.push(FieldProblem::new(field, message));
    }

    fn present(&self, key: &str) -> Option<&'a Value> {
        self.map.get(key).filter(|v| !v.is_null())
    }

    pub fn required_str(&mut self, key: &str) -> Option<&'a str> {
        match self.present(key) {
            None => {
                self.problem(key, "is required");
                None
            }
            Some(Value::String(s)) => Some(s.as_str()),
            Some(_) => {
                self.problem(key, "must be a string");
                None
            }
        }
    }

    pub fn optional_str(&mut self, key: &str) -> Option<&'a str> {
        match self.present(key) {
            None => None,
            Some(Value::String(s)) => Some(s.as_str()),
            Some(_) => {
                self.problem(key, "must be a string");
                None
            }
        }
    }

    pub fn optional_f64(&mut self, key: &str) -> Option<f64> {
        match self.present(key) {
            None => None,
            Some(Value::Number(n)) => n.as_f64().filter(|x| x.is_finite()).or_else(|| {
                self.problem(key, "must be a finite number");
                None
            }),
            Some(_) => {
                self.problem(key, "must be a number");
                None
            }
        }
    }

    pub fn required_f64(&mut self, key: &str) -> Option<f64> {
        if self.present(key).is_none() {
            self.problem(key, "is required");
            return None;
        }
        self.optional_f64(key)
    }

    /// A JSON array of exactly `N` finite numbers.
    pub fn required_f64_array<const N: usize>(&mut self, key: &str) -> Option<[f64; N]> {
        match self.present(key) {
            None => {
                self.problem(key, "is required");
                None
            }
            Some(v) => match parse_f64_array::<N>(v) {
                Ok(a) => Some(a),
                Err(message) => {
                    self.problem(key, message);
                    None
                }
            },
        }
    }

    /// A JSON array of `N` arrays of `M` finite numbers (a matrix, row-major).
    pub fn required_matrix<const N: usize, const M: usize>(
        &mut self,
        key: &str,
    ) -> Option<[[f64; M]; N]> {
        let Some(v) = self.present(key) else {
            self.problem(key, "is required");
            return None;
        };
        let rows = match v.as_array() {
            Some(rows) if rows.len() == N => rows,
            _ => {
                self.problem(key, format!("must be an array of {N} rows"));
                return None;
            }
        };
        let mut out = [[0.0; M]; N];
        for (i, row) in rows.iter().enumerate() {
            match parse_f64_array::<M>(row) {
                Ok(r) => out[i] = r,
                Err(message) => {
                    self.problem(key, format!("row {i}: {message}"));
                    return None;
                }
            }
        }
        Some(out)
    }

    pub fn optional_object(&mut self, key: &str) -> Option<&'a Map<String, Value>> {
        match self.present(key) {
            None => None,
            Some(Value::Object(m)) => Some(m),
            Some(_) => {
                self.problem(key, "must be an object");
                None
            }
        }
    }

    /// Ok with the parsed value when every field was fine, else 422 with all problems.
    pub fn finish<T>(self, value: Option<T>) -> Result<T, ApiError> {
        match value {
            Some(v) if self.problems.is_empty() => Ok(v),
            _ if self.problems.is_empty() => {
                Err(ApiError::Unprocessable("the request is invalid".into()))
            }
            _ => Err(ApiError::Validation(self.problems)),
        }
    }

    pub fn into_problems(self) -> Vec<FieldProblem> {
        self.problems
    }
}

fn parse_f64_array<const N: usize>(v: &Value) -> Result<[f64; N], String> {
    let items = v
        .as_array()
        .filter(|a| a.len() == N)
        .ok_or_else(|| format!("must be an array of {N} numbers"))?;
    let mut out = [0.0; N];
    for (slot, item) in out.iter_mut().zip(items) {
        *slot = item
            .as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| format!("must be an array of {N} finite numbers"))?;
    }
    Ok(out)
}

/// Merges `overrides` into `base` (the JSON form of a default), keeping every value's
/// shape: unknown keys and values of another shape are problems on `prefix.key`.
pub fn merge_overrides(
    base: &mut Value,
    overrides: &Map<String, Value>,
    prefix: &str,
    problems: &mut Vec<FieldProblem>,
) {
    let Value::Object(base) = base else { return };
    for (key, new) in overrides {
        let field = format!("{prefix}.{key}");
        match base.get_mut(key) {
            None => problems.push(FieldProblem::new(field, "unknown geometry parameter")),
            Some(old @ Value::Object(_)) => match new {
                Value::Object(m) => merge_overrides(old, m, &field, problems),
                _ => problems.push(FieldProblem::new(field, "must be an object")),
            },
            Some(old) => {
                if same_shape(old, new) {
                    *old = new.clone();
                } else {
                    problems.push(FieldProblem::new(
                        field,
                        format!("must have the shape of {old}"),
                    ));
                }
            }
        }
    }
}

fn same_shape(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Number(_), Value::Number(n)) => n.as_f64().is_some_and(f64::is_finite),
        (Value::Bool(_), Value::Bool(_)) | (Value::String(_), Value::String(_)) => true,
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same_shape(p, q))
        }
        _ => false,
    }
}

/// Exercise parameters as the control core reads them (`params.*` field names).
#[derive(Debug)]
pub struct JsonParams<'a>(pub &'a Map<String, Value>);

impl exoarm_control::exercise::ParamSource for JsonParams<'_> {
    fn number(&self, key: &str) -> Result<Option<f64>, exoarm_control::exercise::FieldError> {
        match self.0.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::Number(n)) => Ok(n.as_f64()),
            Some(_) => Err(exoarm_control::exercise::FieldError {
                field: format!("params.{key}"),
                message: String::from("must be a number"),
            }),
        }
    }

    fn text(&self, key: &str) -> Result<Option<&str>, exoarm_control::exercise::FieldError> {
        match self.0.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(Value::String(s)) => Ok(Some(s.as_str())),
            Some(_) => Err(exoarm_control::exercise::FieldError {
                field: format!("params.{key}"),
                message: String::from("must be a string"),
            }),
        }
    }
}
