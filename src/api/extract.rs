//! Extractors whose rejections are [`ApiError`]s, so axum's own failures (wrong content type,
//! body over the limit, malformed JSON, bad query) answer in the API's error format too.

use super::error::ApiError;
use axum::body::Bytes;
use axum::extract::rejection::{BytesRejection, QueryRejection};
use axum::extract::{FromRequest, FromRequestParts, Request};
use axum::http::{header, request::Parts, StatusCode};
use serde::de::DeserializeOwned;
use uuid::Uuid;

/// A JSON body: `value` parsed, `bytes` as sent (for the Idempotency-Key's body hash).
pub struct JsonBody<T> {
    pub value: T,
    pub bytes: Bytes,
}

fn is_json(req: &Request) -> bool {
    let Some(ct) = req.headers().get(header::CONTENT_TYPE).and_then(|v| v.to_str().ok()) else {
        return false;
    };
    let essence = ct.split(';').next().unwrap_or("").trim().to_ascii_lowercase();
    essence == "application/json" || (essence.starts_with("application/") && essence.ends_with("+json"))
}

impl<S: Send + Sync, T: DeserializeOwned> FromRequest<S> for JsonBody<T> {
    type Rejection = ApiError;

    async fn from_request(req: Request, state: &S) -> Result<Self, ApiError> {
        if !is_json(&req) {
            return Err(ApiError::UnsupportedMediaType);
        }
        let bytes = Bytes::from_request(req, state).await.map_err(|e: BytesRejection| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                ApiError::TooLarge("the request body exceeds the server's limit (max_body_bytes)".into())
            } else {
                ApiError::BadRequest(e.body_text())
            }
        })?;
        let mut de = serde_json::Deserializer::from_slice(&bytes);
        let value = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let mut pointer = pointer(&e.path().to_string());
            let e = e.into_inner();
            // A missing field is at fault where it should have been, not at its parent.
            if let Some(name) = missing_field(&e.to_string()) {
                pointer.push('/');
                pointer.push_str(&name.replace('~', "~0").replace('/', "~1"));
            }
            match e.classify() {
                serde_json::error::Category::Data => {
                    ApiError::InvalidBody(format!("{pointer}: {}", without_position(&e.to_string())))
                }
                _ => ApiError::MalformedJson(e.to_string()),
            }
        })?;
        de.end().map_err(|e| ApiError::MalformedJson(e.to_string()))?;
        Ok(Self { value, bytes })
    }
}

/// A JSON pointer (`/run/particles`, `/encounters/3`) from serde_path_to_error's path
/// (`run.particles`, `encounters[3]`; `.` for the document itself).
fn pointer(path: &str) -> String {
    if path == "." || path.is_empty() {
        return String::new();
    }
    let mut out = String::new();
    for part in path.split('.') {
        let (key, indices) = part.split_once('[').map_or((part, ""), |(k, rest)| (k, rest));
        if !key.is_empty() {
            out.push('/');
            out.push_str(&key.replace('~', "~0").replace('/', "~1"));
        }
        for index in indices.split('[').filter(|s| !s.is_empty()) {
            out.push('/');
            out.push_str(index.trim_end_matches(']'));
        }
    }
    out
}

/// The field serde names in "missing field `name`".
fn missing_field(message: &str) -> Option<&str> {
    message.strip_prefix("missing field `")?.split_once('`').map(|(name, _)| name)
}

/// serde_json's message without its " at line L column C": the pointer says where.
fn without_position(message: &str) -> &str {
    message.rfind(" at line ").map_or(message, |i| &message[..i])
}

/// Query parameters; a parameter that does not parse is a 400.
pub struct Query<T>(pub T);

impl<S: Send + Sync, T: DeserializeOwned> FromRequestParts<S> for Query<T> {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        axum::extract::Query::<T>::from_request_parts(parts, state)
            .await
            .map(|q| Self(q.0))
            .map_err(|e: QueryRejection| ApiError::BadRequest(e.body_text()))
    }
}

/// The `{id}` of a path. An id that is no UUID names nothing: 404, like an unknown one.
pub struct IdPath(pub Uuid);

impl<S: Send + Sync> FromRequestParts<S> for IdPath {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, ApiError> {
        let axum::extract::Path(raw) = axum::extract::Path::<String>::from_request_parts(parts, state)
            .await
            .map_err(|e| ApiError::BadRequest(e.body_text()))?;
        Uuid::parse_str(&raw).map(Self).map_err(|_| ApiError::NotFound(format!("no such id: {raw}")))
    }
}

#[cfg(test)]
mod tests {
    use super::{missing_field, pointer, without_position};

    #[test]
    fn serde_paths_become_json_pointers() {
        assert_eq!(pointer("run.particles"), "/run/particles");
        assert_eq!(pointer("encounters[3]"), "/encounters/3");
        assert_eq!(pointer("a[1][2].b"), "/a/1/2/b");
        assert_eq!(pointer("."), "");
        assert_eq!(missing_field("missing field `encounters` at line 1 column 2"), Some("encounters"));
        assert_eq!(missing_field("invalid type: null"), None);
        assert_eq!(
            without_position("invalid type: string \"x\", expected u64 at line 1 column 37"),
            "invalid type: string \"x\", expected u64"
        );
    }
}
