//! Extractors that turn bad input into [`ApiError`]s with the right code and field:
//! JSON bodies (content type, size, syntax, types, unknown and missing fields, with
//! the path of the offending value), integer ids in paths, and query strings
//! checked against the keys a route takes.

use super::error::{ApiError, ApiResult};
use axum::body::Bytes;
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{header, request::Parts, StatusCode};
use serde::de::DeserializeOwned;
use std::collections::HashMap;

/// A JSON body of `T` (which should `deny_unknown_fields`).
pub struct ValidJson<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for ValidJson<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> ApiResult<Self> {
        let json = req
            .headers()
            .get(header::CONTENT_TYPE)
            .and_then(|v| v.to_str().ok())
            .is_some_and(|v| {
                let mime = v
                    .split(';')
                    .next()
                    .unwrap_or("")
                    .trim()
                    .to_ascii_lowercase();
                mime == "application/json"
                    || (mime.starts_with("application/") && mime.ends_with("+json"))
            });
        if !json {
            return Err(ApiError::new(
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported_media_type",
                "send the body with Content-Type: application/json",
            ));
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|e| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::new(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    "body_too_large",
                    "the body is over 64 KiB",
                )
            } else {
                ApiError::new(
                    StatusCode::BAD_REQUEST,
                    "malformed_json",
                    format!("cannot read the body: {e}"),
                )
            }
        })?;
        parse_json(&bytes).map(ValidJson)
    }
}

/// Parses a JSON body, naming the offending field.
pub fn parse_json<T: DeserializeOwned>(bytes: &[u8]) -> ApiResult<T> {
    let de = &mut serde_json::Deserializer::from_slice(bytes);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let path = e.path().to_string();
        let inner = e.into_inner();
        let msg = inner.to_string();
        let at = |name: &str| {
            if path == "." || path.is_empty() {
                name.to_string()
            } else {
                format!("{path}.{name}")
            }
        };
        let quoted = |m: &str| m.split('`').nth(1).unwrap_or("").to_string();
        use serde_json::error::Category;
        match inner.classify() {
            Category::Syntax | Category::Eof | Category::Io => ApiError::new(
                StatusCode::BAD_REQUEST,
                "malformed_json",
                format!("the body is not JSON: {msg}"),
            ),
            Category::Data if msg.starts_with("missing field") => {
                ApiError::unprocessable("missing_field", at(&quoted(&msg)), msg)
            }
            Category::Data if msg.starts_with("unknown field") => {
                // serde names the field's parent path; the field itself is in the text.
                let field = quoted(&msg);
                let field = path
                    .strip_suffix(&field)
                    .map(|p| format!("{p}{field}"))
                    .unwrap_or(path.clone());
                ApiError::unprocessable(
                    "unknown_field",
                    if field == "." { quoted(&msg) } else { field },
                    msg,
                )
            }
            Category::Data if msg.starts_with("unknown variant") => {
                ApiError::unprocessable("unknown_value", path, msg)
            }
            Category::Data => ApiError::unprocessable("invalid_type", path, msg),
        }
    })
}

/// A positive integer id in the path (anything else, `../` included, is
/// `400 invalid_id`).
pub struct Id(pub i64);

pub fn parse_id(s: &str) -> ApiResult<i64> {
    match s.parse::<i64>() {
        Ok(v) if v > 0 && !s.starts_with('+') => Ok(v),
        _ => Err(ApiError::new(
            StatusCode::BAD_REQUEST,
            "invalid_id",
            format!("`{s}` is not an id (a positive integer)"),
        )
        .at("id")),
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Id {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> ApiResult<Self> {
        let params = axum::extract::RawPathParams::from_request_parts(parts, state)
            .await
            .map_err(|e| {
                ApiError::new(StatusCode::BAD_REQUEST, "invalid_id", e.to_string()).at("id")
            })?;
        let id = params
            .iter()
            .find(|(k, _)| *k == "id")
            .map(|(_, v)| v.to_string())
            .unwrap_or_default();
        parse_id(&id).map(Id)
    }
}

/// A query string, checked against the keys the route takes.
pub struct Params(pub HashMap<String, String>);

impl<S: Send + Sync> FromRequestParts<S> for Params {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _state: &S) -> ApiResult<Self> {
        let q = parts.uri.query().unwrap_or("");
        let pairs: Vec<(String, String)> = serde_urlencoded::from_str(q).map_err(|e| {
            ApiError::new(
                StatusCode::BAD_REQUEST,
                "malformed_query",
                format!("the query string does not parse: {e}"),
            )
        })?;
        let mut map = HashMap::new();
        for (k, v) in pairs {
            if map.insert(k.clone(), v).is_some() {
                return Err(ApiError::unprocessable(
                    "duplicate",
                    k,
                    "a query parameter given twice",
                ));
            }
        }
        Ok(Params(map))
    }
}

impl Params {
    /// Refuses keys other than `known`.
    pub fn only(&self, known: &[&str]) -> ApiResult<()> {
        for k in self.0.keys() {
            if !known.contains(&k.as_str()) {
                return Err(ApiError::unprocessable(
                    "unknown_field",
                    k.clone(),
                    format!(
                        "unknown query parameter `{k}`; this route takes: {}",
                        known.join(", ")
                    ),
                ));
            }
        }
        Ok(())
    }

    pub fn str(&self, key: &str) -> Option<&str> {
        self.0.get(key).map(String::as_str)
    }

    /// An integer in `lo..=hi`, or `default` when absent.
    pub fn int(&self, key: &str, lo: i64, hi: i64, default: i64) -> ApiResult<i64> {
        Ok(self.opt_int(key, lo, hi)?.unwrap_or(default))
    }

    pub fn opt_int(&self, key: &str, lo: i64, hi: i64) -> ApiResult<Option<i64>> {
        let Some(v) = self.str(key) else {
            return Ok(None);
        };
        let n: i64 = v.parse().map_err(|_| {
            ApiError::unprocessable(
                "invalid_type",
                key,
                format!("`{key}={v}`: expected an integer"),
            )
        })?;
        if n < lo || n > hi {
            return Err(ApiError::out_of_range(
                key,
                format!("`{key}={v}`: allowed {lo}..={hi}"),
            ));
        }
        Ok(Some(n))
    }

    /// One of `allowed`, or `default`.
    pub fn choice<'a>(
        &self,
        key: &str,
        allowed: &[&'a str],
        default: &'a str,
    ) -> ApiResult<&'a str> {
        match self.str(key) {
            None => Ok(default),
            Some(v) => allowed.iter().find(|a| **a == v).copied().ok_or_else(|| {
                ApiError::unknown_value(key, format!("`{key}={v}`: one of {}", allowed.join(", ")))
            }),
        }
    }

    pub fn bool(&self, key: &str) -> ApiResult<bool> {
        match self.str(key) {
            None | Some("false") | Some("0") => Ok(false),
            Some("true") | Some("1") => Ok(true),
            Some(v) => Err(ApiError::unprocessable(
                "invalid_type",
                key,
                format!("`{key}={v}`: true or false"),
            )),
        }
    }

    /// `limit` (1..=500, default 50) and `offset` (0..=1,000,000).
    pub fn page(&self) -> ApiResult<(i64, i64)> {
        Ok((
            self.int("limit", 1, 500, 50)?,
            self.int("offset", 0, 1_000_000, 0)?,
        ))
    }
}
