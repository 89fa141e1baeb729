//! Bearer-token check for the routes that change state (POST, DELETE) when a token file is set.
//! Reads stay open: polling needs no secret, and results are the user's own science.

use super::error::ApiError;
use super::AppState;
use axum::extract::{Request, State};
use axum::http::{header, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

/// Compares SHA-256 digests in constant time, so neither the token's content nor its length
/// leaks through the comparison's timing.
pub fn token_matches(given: &str, expected: &str) -> bool {
    Sha256::digest(given.as_bytes()).ct_eq(&Sha256::digest(expected.as_bytes())).into()
}

pub async fn require_token(State(state): State<AppState>, req: Request, next: Next) -> Response {
    let Some(expected) = state.settings.token.as_deref() else {
        return next.run(req).await;
    };
    if !matches!(*req.method(), Method::POST | Method::DELETE) {
        return next.run(req).await;
    }
    // The scheme is case-insensitive (RFC 9110, 11.1): `bearer` is `Bearer`.
    let given = req
        .headers()
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim_start().split_once(' '))
        .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
        .map(|(_, token)| token.trim());
    match given {
        Some(token) if token_matches(token, expected) => next.run(req).await,
        _ => ApiError::Unauthorized.into_response(),
    }
}
