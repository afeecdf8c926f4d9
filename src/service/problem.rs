//! Every error the service answers with, and the one table that maps each to its HTTP status
//! and RFC 9457 problem document (`application/problem+json`).

use axum::http::{header, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde_json::{json, Map, Value};

use crate::params::ParamError;
use crate::scene::ImportError;

/// Why a request failed.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// A solve parameter is unknown, repeated or out of range.
    #[error("{0}")]
    BadParameter(ParamError),
    /// The query string itself does not parse.
    #[error("{0}")]
    BadQuery(String),
    /// The upload broke off or could not be read.
    #[error("the upload could not be read: {0}")]
    UnreadableBody(String),
    /// The upload is larger than `--max-upload-mb`.
    #[error("the upload is larger than the limit of {limit} bytes (--max-upload-mb)")]
    PayloadTooLarge { limit: usize },
    /// Neither `model/gltf-binary`, `model/gltf+json` nor `multipart/form-data`.
    #[error(
        "Content-Type {got:?} is not accepted: send model/gltf-binary (.glb), \
         model/gltf+json (.gltf with data: URIs only), or multipart/form-data with a boundary \
         (a part named scene, the .gltf, and one part per file it names)"
    )]
    UnsupportedMediaType { got: String },
    /// The scene does not import (or names an external file).
    #[error("{0}")]
    InvalidScene(ImportError),
    /// The scene imports but the declared type does not match its bytes.
    #[error("{0}")]
    ContentMismatch(String),
    /// Every queue slot is taken.
    #[error("the job queue is full ({capacity} jobs waiting); retry in {retry_after} s")]
    QueueFull { capacity: usize, retry_after: u64 },
    /// No job has this id (or it was deleted, or dropped from the history).
    #[error("no job {0:?}")]
    JobNotFound(String),
    /// No route has this path.
    #[error("no endpoint {0}")]
    RouteNotFound(String),
    /// The route exists but not with this method.
    #[error("{method} is not allowed here")]
    MethodNotAllowed { method: String },
    /// The result was asked for before the job succeeded.
    #[error("{0}")]
    NotFinished(String),
    /// The job succeeded but its result was evicted by the result budget.
    #[error("the result of job {0} was dropped to keep within the result memory budget (--result-budget-mb); submit the job again")]
    Expired(String),
    /// The job was not submitted with `form_factors=true`.
    #[error("job {0} was not submitted with form_factors=true: it has no form factors")]
    NoFormFactors(String),
    /// A relight of a job that kept no transport.
    #[error("job {0} kept no transport to relight: submit it with keep_transport=true")]
    NoTransport(String),
    /// A relight of a job whose transport a restart dropped (it is kept in memory only), or
    /// that another process of a farm holds.
    #[error("job {0} kept its transport in the memory of the process that solved it, which does not outlive a restart of that process and, in a bake farm, is relit only through the server that accepted the job: relight it there, or submit the scene again with keep_transport=true")]
    TransportLost(String),
    /// A request without the server's bearer token, or with another.
    #[error("{0}")]
    Unauthorized(String),
    /// The durable job store could not be read or written (an accepted job not recorded).
    #[error("the job store failed: {0}")]
    Store(String),
    /// A preview of a job whose result is not a baked .glb with vertex colours (its id, and
    /// the output it was submitted with).
    #[error("job {0} was submitted with output={1}: a preview draws the baked .glb's vertex colours (submit with output=gltf)")]
    NoPreview(String, &'static str),
    /// A relight body that does not parse, or names what the scene does not have.
    #[error("{0}")]
    BadChange(crate::scene::ChangeError),
    /// The memory budget (or the admission slots) cannot take this request now; what is
    /// held is released as jobs finish.
    #[error("{what}; retry in {retry_after} s")]
    Busy { what: String, retry_after: u64 },
    /// The server is shutting down and accepts no new jobs.
    #[error("the server is shutting down and accepts no new jobs")]
    ShuttingDown,
    /// A fault of the server; the detail is logged, never sent.
    #[error("internal error")]
    Internal(String),
}

impl ApiError {
    /// The table: HTTP status, problem code (the last part of `type`) and title.
    pub fn spec(&self) -> (StatusCode, &'static str, &'static str) {
        use ApiError::*;
        match self {
            BadParameter(_) => (StatusCode::BAD_REQUEST, "bad-parameter", "Bad parameter"),
            BadQuery(_) => (StatusCode::BAD_REQUEST, "bad-query", "Bad query string"),
            UnreadableBody(_) => (StatusCode::BAD_REQUEST, "bad-upload", "Unreadable upload"),
            PayloadTooLarge { .. } => (
                StatusCode::PAYLOAD_TOO_LARGE,
                "payload-too-large",
                "Upload too large",
            ),
            UnsupportedMediaType { .. } => (
                StatusCode::UNSUPPORTED_MEDIA_TYPE,
                "unsupported-media-type",
                "Unsupported content type",
            ),
            InvalidScene(ImportError::ExternalUri { .. }) => (
                StatusCode::UNPROCESSABLE_ENTITY,
                "external-uri",
                "External file refused",
            ),
            InvalidScene(_) | ContentMismatch(_) => (
                StatusCode::UNPROCESSABLE_ENTITY,
                "invalid-scene",
                "Invalid scene",
            ),
            QueueFull { .. } => (
                StatusCode::TOO_MANY_REQUESTS,
                "queue-full",
                "Job queue full",
            ),
            JobNotFound(_) => (StatusCode::NOT_FOUND, "job-not-found", "No such job"),
            RouteNotFound(_) => (StatusCode::NOT_FOUND, "not-found", "No such endpoint"),
            MethodNotAllowed { .. } => (
                StatusCode::METHOD_NOT_ALLOWED,
                "method-not-allowed",
                "Method not allowed",
            ),
            NotFinished(_) => (StatusCode::CONFLICT, "not-finished", "Job has no result"),
            Expired(_) => (StatusCode::GONE, "expired", "Result expired"),
            NoFormFactors(_) => (StatusCode::NOT_FOUND, "no-form-factors", "No form factors"),
            NoTransport(_) | TransportLost(_) => {
                (StatusCode::CONFLICT, "no-transport", "No transport kept")
            }
            Unauthorized(_) => (StatusCode::UNAUTHORIZED, "unauthorized", "Token required"),
            Store(_) => (
                StatusCode::SERVICE_UNAVAILABLE,
                "store-unavailable",
                "Job store unavailable",
            ),
            NoPreview(..) => (
                StatusCode::CONFLICT,
                "no-preview",
                "No baked glTF to preview",
            ),
            BadChange(_) => (StatusCode::BAD_REQUEST, "bad-relight", "Bad relight"),
            // 429, like a full queue: the client is to come back later, and nothing is wrong
            // with the server (a 5xx would say there is).
            Busy { .. } => (StatusCode::TOO_MANY_REQUESTS, "busy", "Server busy"),
            ShuttingDown => (
                StatusCode::SERVICE_UNAVAILABLE,
                "shutting-down",
                "Shutting down",
            ),
            Internal(_) => (
                StatusCode::INTERNAL_SERVER_ERROR,
                "internal",
                "Internal server error",
            ),
        }
    }

    /// Members beyond RFC 9457's four: what a client can act on without parsing `detail`.
    fn extensions(&self) -> Map<String, Value> {
        let mut m = Map::new();
        match self {
            ApiError::BadParameter(e) => {
                m.insert("parameter".into(), json!(e.name()));
            }
            ApiError::BadChange(e) => {
                m.insert("field".into(), json!(e.field));
            }
            ApiError::InvalidScene(e) => {
                if let Some(at) = element_of(e) {
                    m.insert("element".into(), json!(at));
                }
            }
            ApiError::PayloadTooLarge { limit } => {
                m.insert("limit_bytes".into(), json!(limit));
            }
            ApiError::QueueFull { retry_after, .. } | ApiError::Busy { retry_after, .. } => {
                m.insert("retry_after".into(), json!(retry_after));
            }
            _ => {}
        }
        m
    }

    /// The problem document.
    pub fn body(&self) -> Value {
        let (status, code, title) = self.spec();
        let mut doc = Map::new();
        doc.insert("type".into(), json!(format!("urn:hemibake:problem:{code}")));
        doc.insert("title".into(), json!(title));
        doc.insert("status".into(), json!(status.as_u16()));
        doc.insert("detail".into(), json!(self.to_string()));
        doc.extend(self.extensions());
        Value::Object(doc)
    }
}

/// The glTF element an import error names, when it names one.
fn element_of(e: &ImportError) -> Option<&str> {
    match e {
        ImportError::Invalid { at, .. }
        | ImportError::ExternalUri { at, .. }
        | ImportError::UnsafeUri { at, .. }
        | ImportError::TooManyTriangles { at, .. } => Some(at),
        _ => None,
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let (status, _, _) = self.spec();
        if let ApiError::Internal(detail) = &self {
            tracing::error!(%detail, "internal error");
        } else if status.is_client_error() {
            tracing::debug!(%status, detail = %self, "client error");
        }
        let mut response = (status, self.body().to_string()).into_response();
        let headers = response.headers_mut();
        headers.insert(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/problem+json"),
        );
        if let ApiError::QueueFull { retry_after, .. } | ApiError::Busy { retry_after, .. } = self {
            headers.insert(header::RETRY_AFTER, HeaderValue::from(retry_after));
        }
        if let ApiError::Unauthorized(_) = self {
            headers.insert(
                header::WWW_AUTHENTICATE,
                HeaderValue::from_static("Bearer realm=\"hemibake\""),
            );
        }
        response
    }
}

impl From<ParamError> for ApiError {
    fn from(e: ParamError) -> Self {
        ApiError::BadParameter(e)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_problem_has_the_four_members_and_its_status() {
        let e = ApiError::PayloadTooLarge { limit: 10 };
        let b = e.body();
        assert_eq!(b["status"], 413);
        assert_eq!(b["type"], "urn:hemibake:problem:payload-too-large");
        assert!(b["title"].is_string() && b["detail"].is_string());
        assert_eq!(b["limit_bytes"], 10);
    }

    #[test]
    fn external_uris_have_their_own_type_and_name_the_element() {
        let e = ApiError::InvalidScene(ImportError::ExternalUri {
            at: "buffers[0]".into(),
            uri: "/etc/passwd".into(),
        });
        let b = e.body();
        assert_eq!(b["status"], 422);
        assert_eq!(b["element"], "buffers[0]");
        assert!(b["detail"].as_str().unwrap().contains("buffers[0]"));
    }

    #[test]
    fn internal_details_are_not_sent() {
        let b = ApiError::Internal("secret path /x/y".into()).body();
        assert!(!b["detail"].as_str().unwrap().contains("secret"));
    }
}
