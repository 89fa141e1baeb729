//! Who is calling. Without tokens (a loopback server, or `--insecure`) every request is open.
//! With a token file or a tokens file every request needs a bearer token, except `/healthz`
//! and `/v1/openapi.json` (and GETs under `--public-reads`); the token names the caller, whose
//! batches and jobs are the only ones it sees and cancels (an admin token sees all). A batch
//! of another caller is answered 404, as one that does not exist: ids do not leak.

use super::error::ApiError;
use super::AppState;
use crate::config::Access;
use axum::extract::{FromRequestParts, Request, State};
use axum::http::{header, request::Parts, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use std::sync::Arc;
use subtle::ConstantTimeEq;

/// Compares SHA-256 digests in constant time, so neither the token's content nor its length
/// leaks through the comparison's timing.
pub fn token_matches(given: &str, expected: &str) -> bool {
    Sha256::digest(given.as_bytes()).ct_eq(&Sha256::digest(expected.as_bytes())).into()
}

/// The caller of a request, put in its extensions by [`require_token`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Caller {
    /// No tokens are configured: everyone is everyone (owner `""`).
    Open,
    /// A GET without a token under `--public-reads`: reads everything, writes nothing.
    Public,
    /// A token's caller.
    Named { name: Arc<str>, access: Access },
}

impl Caller {
    /// The owner a new batch of this caller is stored with.
    pub fn owner(&self) -> &str {
        match self {
            Caller::Named { name, .. } => name,
            Caller::Open | Caller::Public => "",
        }
    }

    /// The owner whose batches this caller's listings and statistics are limited to; `None`:
    /// every batch.
    pub fn scope(&self) -> Option<&str> {
        match self {
            Caller::Named { name, access } if *access != Access::Admin => Some(name),
            _ => None,
        }
    }

    /// Whether this caller sees a batch of `owner`.
    pub fn sees(&self, owner: &str) -> bool {
        self.scope().is_none_or(|mine| mine == owner)
    }

    /// Whether this caller may cancel a batch of `owner` (given that it sees it).
    pub fn may_cancel(&self, owner: &str) -> bool {
        match self {
            Caller::Open => true,
            Caller::Public => false,
            Caller::Named { access: Access::Admin, .. } => true,
            Caller::Named { access: Access::Write, name } => **name == *owner,
            Caller::Named { access: Access::Read, .. } => false,
        }
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = ApiError;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, ApiError> {
        parts
            .extensions
            .get::<Caller>()
            .cloned()
            .ok_or_else(|| ApiError::Internal(anyhow::anyhow!("no caller: the token check did not run")))
    }
}

/// Routes anyone may read: a load balancer's health check and the API's description.
fn is_open_route(path: &str) -> bool {
    matches!(path, "/healthz" | "/v1/openapi.json")
}

pub async fn require_token(State(state): State<AppState>, mut req: Request, next: Next) -> Response {
    let callers = &state.settings.callers;
    if callers.is_empty() {
        req.extensions_mut().insert(Caller::Open);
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
    // Every configured token is compared, so the time taken does not say which one matched.
    let matched = given.and_then(|token| {
        callers.iter().fold(None, |found, c| if token_matches(token, &c.token) { Some(c) } else { found })
    });
    let reading = matches!(*req.method(), Method::GET | Method::HEAD);
    let caller = match matched {
        Some(c) => Caller::Named { name: c.name.as_str().into(), access: c.access },
        None if given.is_none()
            && reading
            && (state.settings.public_reads || is_open_route(req.uri().path())) =>
        {
            Caller::Public
        }
        None => return ApiError::Unauthorized.into_response(),
    };
    if !reading && matches!(caller, Caller::Named { access: Access::Read, .. }) {
        return ApiError::Forbidden("this token is read-only".into()).into_response();
    }
    req.extensions_mut().insert(caller);
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn named(name: &str, access: Access) -> Caller {
        Caller::Named { name: name.into(), access }
    }

    #[test]
    fn callers_see_and_cancel_their_own_admins_everything_readers_nothing_they_do_not_own() {
        let alice = named("alice", Access::Write);
        assert!(alice.sees("alice") && !alice.sees("bob") && !alice.sees(""));
        assert!(alice.may_cancel("alice") && !alice.may_cancel("bob"));
        let reader = named("alice", Access::Read);
        assert!(reader.sees("alice") && !reader.sees("bob") && !reader.may_cancel("alice"));
        let admin = named("ops", Access::Admin);
        assert!(admin.sees("bob") && admin.may_cancel("bob") && admin.scope().is_none());
        assert!(Caller::Public.sees("bob") && !Caller::Public.may_cancel("bob"));
        assert!(Caller::Open.sees("") && Caller::Open.may_cancel(""));
        assert_eq!(alice.owner(), "alice");
        assert_eq!(Caller::Open.owner(), "");
    }
}
