//! From an upload to a job that can run: the content type, the body within its limit, and
//! (on a blocking thread) import, parameter validation and meshing, so that everything a job
//! could fail on for its input is refused before the 202.

use axum::body::{Body, Bytes};
use axum::http::{header, HeaderMap};
use http_body_util::{BodyExt, LengthLimitError, Limited};

use super::jobs::JobInput;
use super::problem::ApiError;
use crate::mesh::subdivide;
use crate::params::{ParamError, RawParams};
use crate::scene::{import, ImportLimits};

/// The two encodings of a glTF scene API.md accepts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// `model/gltf-binary`: a .glb.
    Binary,
    /// `model/gltf+json`: a .gltf whose buffers are `data:` URIs.
    Json,
}

/// The declared content type, media-type parameters (`; charset=…`) ignored.
pub fn scene_format(headers: &HeaderMap) -> Result<SceneFormat, ApiError> {
    let raw = headers
        .get(header::CONTENT_TYPE)
        .map(|v| String::from_utf8_lossy(v.as_bytes()).into_owned())
        .unwrap_or_default();
    let essence = raw
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    match essence.as_str() {
        "model/gltf-binary" => Ok(SceneFormat::Binary),
        "model/gltf+json" => Ok(SceneFormat::Json),
        _ => Err(ApiError::UnsupportedMediaType { got: raw }),
    }
}

/// Reads the whole body, refusing it (413) as soon as it passes `limit` bytes; a declared
/// `Content-Length` past the limit is refused before anything is read.
pub async fn read_body(headers: &HeaderMap, body: Body, limit: usize) -> Result<Bytes, ApiError> {
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(ApiError::PayloadTooLarge { limit });
    }
    match Limited::new(body, limit).collect().await {
        Ok(collected) => Ok(collected.to_bytes()),
        Err(e) if e.downcast_ref::<LengthLimitError>().is_some() => {
            Err(ApiError::PayloadTooLarge { limit })
        }
        Err(e) => Err(ApiError::UnreadableBody(e.to_string())),
    }
}

/// Query-string pairs into raw parameters (unknown or repeated names refused).
pub fn raw_params(pairs: &[(String, String)]) -> Result<RawParams, ParamError> {
    RawParams::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
}

const GLB_MAGIC: &[u8] = b"glTF";

/// Imports the scene, validates the parameters against it and meshes it. Blocking: call it
/// off the async runtime.
pub fn prepare(
    bytes: &[u8],
    format: SceneFormat,
    raw: &RawParams,
    max_bytes: usize,
) -> Result<JobInput, ApiError> {
    let is_glb = bytes.starts_with(GLB_MAGIC);
    match (format, is_glb) {
        (SceneFormat::Binary, false) => {
            return Err(ApiError::ContentMismatch(
                "GLB: Content-Type is model/gltf-binary but the body does not start with the \
                 GLB magic \"glTF\""
                    .into(),
            ))
        }
        (SceneFormat::Json, true) => {
            return Err(ApiError::ContentMismatch(
                "glTF JSON: Content-Type is model/gltf+json but the body is a GLB; send it as \
                 model/gltf-binary"
                    .into(),
            ))
        }
        _ => {}
    }
    let limits = ImportLimits {
        max_bytes,
        ..ImportLimits::default()
    };
    let scene = import(bytes, &limits).map_err(ApiError::InvalidScene)?;
    let params = raw.validate(scene.bounds().diagonal())?;
    let mesh = subdivide(&scene, &params.mesh).map_err(ParamError::from)?;
    let plan = crate::plan::analyse(&scene, params.force_full);
    Ok(JobInput {
        scene,
        mesh,
        params,
        plan,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::http::HeaderValue;

    fn with_type(t: &str) -> HeaderMap {
        let mut h = HeaderMap::new();
        h.insert(header::CONTENT_TYPE, HeaderValue::from_str(t).unwrap());
        h
    }

    #[test]
    fn content_types_are_matched_on_their_essence() {
        assert_eq!(
            scene_format(&with_type("Model/GLTF-Binary")).unwrap(),
            SceneFormat::Binary
        );
        assert_eq!(
            scene_format(&with_type("model/gltf+json; charset=utf-8")).unwrap(),
            SceneFormat::Json
        );
        for bad in ["application/json", "application/octet-stream", "text/plain"] {
            assert!(matches!(
                scene_format(&with_type(bad)),
                Err(ApiError::UnsupportedMediaType { .. })
            ));
        }
        assert!(scene_format(&HeaderMap::new()).is_err());
    }

    #[test]
    fn a_declared_type_must_match_the_bytes() {
        let raw = RawParams::default();
        let e = prepare(b"{}", SceneFormat::Binary, &raw, 1 << 20)
            .err()
            .unwrap();
        assert!(matches!(e, ApiError::ContentMismatch(_)));
        let e = prepare(b"glTF\x02\0\0\0", SceneFormat::Json, &raw, 1 << 20)
            .err()
            .unwrap();
        assert!(matches!(e, ApiError::ContentMismatch(_)));
    }

    #[test]
    fn repeated_parameters_are_refused() {
        let pairs = vec![
            ("resolution".to_string(), "64".to_string()),
            ("resolution".to_string(), "128".to_string()),
        ];
        assert!(matches!(raw_params(&pairs), Err(ParamError::Repeated(_))));
    }
}
