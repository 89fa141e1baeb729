//! The one error type of the API and its HTTP mapping. Every error body is
//! `{"error": code, "detail": text}` (with `errors` for invalid records); internal errors are
//! logged with their cause and answered with a bare "internal error".

use crate::worker::runner::RecordError;
use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Serialize;
use utoipa::ToSchema;

/// The body of every error response.
#[derive(Debug, Serialize, ToSchema)]
pub struct ErrorBody {
    /// A stable code (`malformed_json`, `invalid_records`, `not_found`, …).
    pub error: &'static str,
    pub detail: String,
    /// Every problem of every invalid record (422 `invalid_records` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub errors: Option<Vec<RecordError>>,
    /// The JSON pointer of the field at fault in the request body (422 `invalid_body` only;
    /// `""` for the body as a whole).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
}

#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    #[error("{0}")]
    MalformedJson(String),
    #[error("{0}")]
    BadRequest(String),
    #[error("missing or wrong bearer token")]
    Unauthorized,
    /// The token is valid but may not do this.
    #[error("{0}")]
    Forbidden(String),
    #[error("{0}")]
    NotFound(String),
    #[error("no route for {0}")]
    NoRoute(String),
    #[error("method not allowed")]
    MethodNotAllowed,
    #[error("{detail}")]
    Conflict { code: &'static str, detail: String },
    #[error("{0}")]
    TooLarge(String),
    #[error("expected a body of Content-Type application/json")]
    UnsupportedMediaType,
    #[error("{0}")]
    InvalidBody(String),
    #[error("{} invalid record(s); nothing was stored", .0.len())]
    InvalidRecords(Vec<RecordError>),
    #[error("the queue holds {queued} jobs and takes at most {limit}; retry later")]
    QueueFull { queued: i64, limit: usize },
    #[error("the server is answering as many requests as it takes; retry in a second")]
    Overloaded,
    /// The request's body did not arrive within the body deadline.
    #[error("the request body did not arrive within {} s", .0.as_secs_f64())]
    RequestTimeout(std::time::Duration),
    /// The store refused a write (nothing of the request was stored).
    #[error("{0}")]
    Storage(crate::db::StorageFault),
    #[error("internal error")]
    Internal(#[from] anyhow::Error),
}

impl From<sqlx::Error> for ApiError {
    fn from(e: sqlx::Error) -> Self {
        if matches!(e, sqlx::Error::PoolTimedOut) {
            return ApiError::Overloaded;
        }
        match crate::db::StorageFault::of(&e) {
            Some(fault) => {
                tracing::error!(error = %e, "the store refused a write");
                ApiError::Storage(fault)
            }
            None => ApiError::Internal(e.into()),
        }
    }
}

impl std::fmt::Display for crate::db::StorageFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            crate::db::StorageFault::Full => "the server's disk is full: nothing was stored; retry later",
            crate::db::StorageFault::ReadOnly => {
                "the server's database cannot be written: nothing was stored"
            }
        })
    }
}

/// Seconds a client should wait after a full queue.
pub const RETRY_AFTER_SECONDS: u32 = 30;

impl ApiError {
    pub fn status(&self) -> StatusCode {
        match self {
            ApiError::MalformedJson(_) | ApiError::BadRequest(_) => StatusCode::BAD_REQUEST,
            ApiError::Unauthorized => StatusCode::UNAUTHORIZED,
            ApiError::Forbidden(_) => StatusCode::FORBIDDEN,
            ApiError::NotFound(_) | ApiError::NoRoute(_) => StatusCode::NOT_FOUND,
            ApiError::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            ApiError::Conflict { .. } => StatusCode::CONFLICT,
            ApiError::TooLarge(_) => StatusCode::PAYLOAD_TOO_LARGE,
            ApiError::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            ApiError::InvalidBody(_) | ApiError::InvalidRecords(_) => StatusCode::UNPROCESSABLE_ENTITY,
            ApiError::QueueFull { .. } | ApiError::Overloaded => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::RequestTimeout(_) => StatusCode::REQUEST_TIMEOUT,
            ApiError::Storage(crate::db::StorageFault::Full) => StatusCode::INSUFFICIENT_STORAGE,
            ApiError::Storage(crate::db::StorageFault::ReadOnly) => StatusCode::SERVICE_UNAVAILABLE,
            ApiError::Internal(_) => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    pub fn code(&self) -> &'static str {
        match self {
            ApiError::MalformedJson(_) => "malformed_json",
            ApiError::BadRequest(_) => "bad_request",
            ApiError::Unauthorized => "unauthorized",
            ApiError::Forbidden(_) => "forbidden",
            ApiError::NotFound(_) => "not_found",
            ApiError::NoRoute(_) => "no_route",
            ApiError::MethodNotAllowed => "method_not_allowed",
            ApiError::Conflict { code, .. } => code,
            ApiError::TooLarge(_) => "too_large",
            ApiError::UnsupportedMediaType => "unsupported_media_type",
            ApiError::InvalidBody(_) => "invalid_body",
            ApiError::InvalidRecords(_) => "invalid_records",
            ApiError::QueueFull { .. } => "queue_full",
            ApiError::Overloaded => "overloaded",
            ApiError::RequestTimeout(_) => "request_timeout",
            ApiError::Storage(crate::db::StorageFault::Full) => "storage_full",
            ApiError::Storage(crate::db::StorageFault::ReadOnly) => "storage_read_only",
            ApiError::Internal(_) => "internal",
        }
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        if let ApiError::Internal(e) = &self {
            tracing::error!(error = ?e, "internal error");
        }
        let status = self.status();
        let code = self.code();
        let detail = self.to_string();
        let retry = match &self {
            ApiError::QueueFull { .. } => Some(RETRY_AFTER_SECONDS),
            ApiError::Overloaded => Some(1),
            _ => None,
        };
        let unauthorized = matches!(self, ApiError::Unauthorized);
        // A 401, 408 or 413 answers before the request's body has been read: the connection
        // cannot carry another request after it, so the response says it closes (hyper then
        // closes it once the response is written) instead of leaving the client to find out.
        let closes =
            matches!(self, ApiError::Unauthorized | ApiError::TooLarge(_) | ApiError::RequestTimeout(_));
        let path = match &self {
            // Every invalid-body message starts with its pointer: "/run/particles: ...".
            ApiError::InvalidBody(text) => Some(text.split_once(": ").map_or("", |(p, _)| p).to_owned())
                .filter(|p| p.is_empty() || p.starts_with('/')),
            _ => None,
        };
        let errors = match self {
            ApiError::InvalidRecords(errors) => Some(errors),
            _ => None,
        };
        let mut response = (status, Json(ErrorBody { error: code, detail, errors, path })).into_response();
        if let Some(seconds) = retry {
            response.headers_mut().insert(header::RETRY_AFTER, HeaderValue::from(seconds));
        }
        if unauthorized {
            response.headers_mut().insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
        }
        if closes {
            response.headers_mut().insert(header::CONNECTION, HeaderValue::from_static("close"));
        }
        response
    }
}
