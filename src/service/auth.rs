//! Bearer tokens: with a token configured, every request but the liveness probe and the web
//! page's static files needs `Authorization: Bearer TOKEN` (a `401` otherwise). The token is
//! kept as its SHA-256 digest and a presented one is compared digest to digest in constant
//! time, so neither its bytes nor its length show in the response time.

use axum::extract::{Request, State};
use axum::http::{header, Method};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use sha2::{Digest, Sha256};
use subtle::ConstantTimeEq;

use super::problem::ApiError;
use super::Service;

/// The token a server requires.
#[derive(Clone)]
pub struct Token([u8; 32]);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

impl Token {
    /// The token `secret` (surrounding whitespace, as a file's last newline, is not part of
    /// it); an empty one is refused.
    pub fn new(secret: &str) -> Result<Token, String> {
        let secret = secret.trim();
        if secret.is_empty() {
            return Err("the token is empty".into());
        }
        if secret.chars().any(|c| c.is_whitespace() || c.is_control()) {
            return Err("the token holds whitespace or control characters".into());
        }
        Ok(Token(Sha256::digest(secret.as_bytes()).into()))
    }

    /// Whether `presented` is this token (in constant time).
    pub fn admits(&self, presented: &str) -> bool {
        let digest: [u8; 32] = Sha256::digest(presented.as_bytes()).into();
        digest.ct_eq(&self.0).into()
    }
}

/// What is served without a token: the liveness probe (for load balancers and container
/// health checks) and the page's own files, which hold no data (every API call the page
/// makes carries the token).
fn open(method: &Method, path: &str) -> bool {
    (method == Method::GET || method == Method::HEAD)
        && (path == "/healthz" || path == "/" || path.starts_with("/ui/"))
}

/// The middleware: `401` problem+json unless the request carries the token.
pub async fn require(
    State(service): State<std::sync::Arc<Service>>,
    req: Request,
    next: Next,
) -> Response {
    if let Some(token) = &service.token {
        if !open(req.method(), req.uri().path()) {
            let presented = req
                .headers()
                .get(header::AUTHORIZATION)
                .and_then(|v| v.to_str().ok())
                .and_then(|v| {
                    let (scheme, rest) = v.trim().split_once(' ')?;
                    scheme.eq_ignore_ascii_case("bearer").then(|| rest.trim())
                });
            let why = match presented {
                None => "this server requires a bearer token: send Authorization: Bearer TOKEN",
                Some(t) if !token.admits(t) => "the bearer token is not this server's",
                Some(_) => return next.run(req).await,
            };
            return ApiError::Unauthorized(why.into()).into_response();
        }
    }
    next.run(req).await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_token_admits_itself_only() {
        let t = Token::new("s3cret-token\n").unwrap();
        assert!(t.admits("s3cret-token"));
        for other in [
            "s3cret-toke",
            "s3cret-token ",
            "S3CRET-TOKEN",
            "",
            "s3cret-token2",
        ] {
            assert!(!t.admits(other), "{other:?}");
        }
        assert!(Token::new("  \n").is_err());
        assert!(Token::new("two words").is_err());
        assert_eq!(format!("{t:?}"), "Token(…)");
    }

    #[test]
    fn only_liveness_and_the_page_are_open() {
        assert!(open(&Method::GET, "/healthz"));
        assert!(open(&Method::GET, "/"));
        assert!(open(&Method::GET, "/ui/app.js"));
        assert!(!open(&Method::POST, "/healthz"));
        for path in ["/v1/jobs", "/v1/jobs/x", "/v1/jobs/x/result", "/nothing"] {
            assert!(!open(&Method::GET, path), "{path}");
        }
    }
}
