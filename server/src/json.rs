//! Request bodies and query strings: a JSON-object extractor, a query extractor and a field
//! reader that collects every problem at once, so handlers parse into domain types instead of
//! validating later.

use std::collections::HashMap;

use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{StatusCode, request::Parts};
use serde_json::{Map, Value};

use crate::error::{ApiError, FieldProblem};

/// Whether a `Content-Type` names JSON (`application/json`, `application/*+json`).
pub fn is_json_content_type(ct: &str) -> bool {
    let essence = ct.split(';').next().unwrap_or("").trim();
    let essence = essence.to_ascii_lowercase();
    essence == "application/json"
        || (essence.starts_with("application/") && essence.ends_with("+json"))
}

/// The body of a request, its `Content-Type` and whether that names JSON. A body over the
/// limit is a 413, one that cannot be read a 400.
pub(crate) async fn read_body<S: Send + Sync>(
    req: Request,
    state: &S,
) -> Result<(axum::body::Bytes, Option<String>), ApiError> {
    let content_type = req
        .headers()
        .get(axum::http::header::CONTENT_TYPE)
        .map(|v| String::from_utf8_lossy(v.as_bytes()).into_owned());
    let bytes = axum::body::Bytes::from_request(req, state)
        .await
        .map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::PayloadTooLarge(format!("the body is too large: {}", e.body_text()))
            } else {
                ApiError::MalformedBody(format!("could not read the body: {}", e.body_text()))
            }
        })?;
    Ok((bytes, content_type))
}

/// The refusal of a body that is not JSON: 415 when it has content or names another media
/// type, 400 when there is no body at all.
pub(crate) fn not_json(content_type: Option<&str>, empty: bool) -> ApiError {
    match content_type {
        None if empty => ApiError::MalformedBody(
            "a JSON body is required (Content-Type: application/json)".into(),
        ),
        None => ApiError::UnsupportedMediaType(
            "the body has no Content-Type; send it as Content-Type: application/json".into(),
        ),
        Some(ct) => ApiError::UnsupportedMediaType(format!(
            "Content-Type `{}` is not accepted here; send the body as application/json",
            ct.chars().take(100).collect::<String>()
        )),
    }
}

/// The body as a JSON object: 400 if it is missing, not JSON or not an object; 415 if its
/// `Content-Type` is not JSON; 413 if it is too large.
#[derive(Debug)]
pub struct JsonObject(pub Map<String, Value>);

impl<S: Send + Sync> FromRequest<S> for JsonObject {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, Self::Rejection> {
        let (bytes, content_type) = read_body(req, state).await?;
        if !content_type.as_deref().is_some_and(is_json_content_type) {
            return Err(not_json(content_type.as_deref(), bytes.is_empty()));
        }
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

/// The query string as name → value. Each parameter may be given once: a repeated one is a
/// 422 naming it (which of the values was meant is not ours to guess). Percent-decoding is
/// lossy (invalid UTF-8 becomes U+FFFD, which no parameter accepts). Never a bare-text
/// rejection, unlike axum's `Query`.
#[derive(Debug, Default)]
pub struct QueryParams(pub HashMap<String, String>);

impl QueryParams {
    pub fn get(&self, name: &str) -> Option<&str> {
        self.0.get(name).map(String::as_str)
    }
}

impl<S: Send + Sync> FromRequestParts<S> for QueryParams {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> Result<Self, Self::Rejection> {
        let Some(query) = parts.uri.query() else {
            return Ok(Self::default());
        };
        let pairs = axum::extract::Query::<Vec<(String, String)>>::try_from_uri(&parts.uri)
            .map_err(|e| ApiError::MalformedBody(format!("the query string `{query}`: {e}")))?
            .0;
        let mut map = HashMap::with_capacity(pairs.len());
        let mut problems = Vec::new();
        for (name, value) in pairs {
            match map.entry(name) {
                std::collections::hash_map::Entry::Vacant(slot) => {
                    slot.insert(value);
                }
                std::collections::hash_map::Entry::Occupied(given) => {
                    if !problems
                        .iter()
                        .any(|p: &FieldProblem| &p.field == given.key())
                    {
                        problems.push(FieldProblem::new(given.key(), "is given more than once"));
                    }
                }
            }
        }
        if problems.is_empty() {
            Ok(Self(map))
        } else {
            Err(ApiError::Validation(problems))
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

    pub fn optional_bool(&mut self, key: &str) -> Option<bool> {
        match self.present(key) {
            None => None,
            Some(Value::Bool(b)) => Some(*b),
            Some(_) => {
                self.problem(key, "must be true or false");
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
