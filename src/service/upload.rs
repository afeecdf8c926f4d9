//! From an upload to a job that can run: the content type, the body within its limit, and
//! (on a blocking thread) import, parameter validation and meshing, so that everything a job
//! could fail on for its input is refused before the 202.

use axum::body::{Body, Bytes};
use axum::http::{header, HeaderMap};
use http_body_util::{BodyExt, LengthLimitError, Limited};

use super::budget::{Budget, Reservation};
use super::jobs::{job_key, Given, JobInput};
use super::problem::ApiError;
use crate::bake::lightmap;
use crate::mesh::{self, subdivide};
use crate::params::{Output, ParamError, RawParams, SolveParams};
use crate::scene::{import_with, texture, Files, ImportLimits, Triangle};
use crate::solver::estimate_memory;

/// The encodings of a glTF scene the service accepts: API.md's two, and a multipart upload.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SceneFormat {
    /// `model/gltf-binary`: a .glb.
    Binary,
    /// `model/gltf+json`: a .gltf whose buffers are `data:` URIs.
    Json,
    /// `multipart/form-data`: a part named `scene` (the .gltf, or a .glb), and one part per
    /// file its buffer and image URIs name, each named by that URI.
    Multipart { boundary: String },
}

/// The name of a multipart upload's scene part.
pub const SCENE_PART: &str = "scene";

impl SceneFormat {
    /// Its media type (as an upload is stored).
    pub fn media_type(&self) -> String {
        match self {
            SceneFormat::Binary => "model/gltf-binary".into(),
            SceneFormat::Json => "model/gltf+json".into(),
            SceneFormat::Multipart { boundary } => {
                format!("multipart/form-data; boundary=\"{boundary}\"")
            }
        }
    }
}

/// A multipart upload split into its scene and the files it names.
fn split_parts(body: &Bytes, boundary: &str) -> Result<(Bytes, Files), ApiError> {
    use futures_util::FutureExt;
    let bad = |why: String| ApiError::ContentMismatch(format!("multipart upload: {why}"));
    // The body is whole in memory, so every step is ready at its first poll.
    let incomplete = || bad("the body ends inside a part".into());
    let body = body.clone();
    let stream = futures_util::stream::once(std::future::ready(Ok::<_, std::io::Error>(body)));
    let mut multipart = multer::Multipart::new(stream, boundary);
    let mut scene = None;
    let mut parts = Vec::new();
    loop {
        let field = multipart
            .next_field()
            .now_or_never()
            .ok_or_else(incomplete)?
            .map_err(|e| bad(e.to_string()))?;
        let Some(field) = field else { break };
        let name = field.name().map(str::to_string).ok_or_else(|| {
            bad("a part has no name (Content-Disposition: form-data; name=…)".into())
        })?;
        let data = field
            .bytes()
            .now_or_never()
            .ok_or_else(incomplete)?
            .map_err(|e| bad(format!("part {name:?}: {e}")))?;
        if name == SCENE_PART {
            if scene.replace(data).is_some() {
                return Err(bad(format!("more than one part is named {SCENE_PART:?}")));
            }
        } else {
            parts.push((name, data.to_vec()));
        }
    }
    let scene = scene.ok_or_else(|| {
        bad(format!(
            "no part is named {SCENE_PART:?} (the .gltf; the other parts are the files it names)"
        ))
    })?;
    let files = Files::parts(parts).map_err(bad)?;
    Ok((scene, files))
}

/// The format of a media type, parameters (`; charset=…`) and case ignored.
pub fn format_of(media_type: &str) -> Option<SceneFormat> {
    let essence = media_type
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    match essence.as_str() {
        "model/gltf-binary" => Some(SceneFormat::Binary),
        "model/gltf+json" => Some(SceneFormat::Json),
        "multipart/form-data" => multer::parse_boundary(media_type)
            .ok()
            .map(|boundary| SceneFormat::Multipart { boundary }),
        _ => None,
    }
}

/// The declared content type, media-type parameters (`; charset=…`) ignored.
pub fn scene_format(headers: &HeaderMap) -> Result<SceneFormat, ApiError> {
    let raw = headers
        .get(header::CONTENT_TYPE)
        .map(|v| String::from_utf8_lossy(v.as_bytes()).into_owned())
        .unwrap_or_default();
    format_of(&raw).ok_or(ApiError::UnsupportedMediaType { got: raw })
}

/// Reads the whole body, refusing it (413) as soon as it passes `limit` bytes; a declared
/// `Content-Length` past the limit is refused before anything is read. Every byte read is
/// held against `reservation` first (a declared length is reserved at once): when the
/// budget cannot cover it the upload is refused with `busy` (429) before it is read further.
pub async fn read_body(
    headers: &HeaderMap,
    body: Body,
    limit: usize,
    reservation: &mut Reservation,
    retry_after: u64,
) -> Result<Bytes, ApiError> {
    let declared = headers
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.trim().parse::<u64>().ok());
    if declared.is_some_and(|n| n > limit as u64) {
        return Err(ApiError::PayloadTooLarge { limit });
    }
    if let Some(n) = declared {
        reservation.hold(n, "this upload", retry_after)?;
    }
    let mut body = Limited::new(body, limit);
    let mut data = Vec::with_capacity(declared.unwrap_or(0) as usize);
    while let Some(frame) = body.frame().await {
        let frame = frame.map_err(|e| match e.downcast_ref::<LengthLimitError>() {
            Some(_) => ApiError::PayloadTooLarge { limit },
            None => ApiError::UnreadableBody(e.to_string()),
        })?;
        let Ok(chunk) = frame.into_data() else {
            continue;
        };
        let needed = (data.len() + chunk.len()) as u64;
        if needed > reservation.bytes() {
            let grown = needed.max(2 * data.len() as u64).min(limit as u64);
            reservation.hold(grown, "this upload", retry_after)?;
        }
        data.extend_from_slice(&chunk);
    }
    Ok(Bytes::from(data))
}

/// Query-string pairs into raw parameters (unknown or repeated names refused).
pub fn raw_params(pairs: &[(String, String)]) -> Result<RawParams, ParamError> {
    RawParams::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
}

const GLB_MAGIC: &[u8] = b"glTF";

/// Heap the importer may hold beyond the upload itself, as a bound from the upload's size:
/// at most one triangle per byte (a strip of u8 indices), each a [`Triangle`] of the scene;
/// positions read as f64 (at most twice the bytes of f32 data); 1 MiB for the JSON document.
/// An upload that names images or vertex attributes a material can read (the JSON key
/// `"images"`, `"COLOR_0"` or `"TEXCOORD_`) may also hold its textures
/// ([`texture::memory_bound`]) and two texture coordinate sets and a colour per corner.
fn import_bound(bytes: &[u8], limits: &ImportLimits) -> u64 {
    let n = bytes.len();
    let triangles = n.min(limits.max_triangles) as u64;
    let mut bound = triangles * std::mem::size_of::<Triangle>() as u64 + 2 * n as u64 + (1 << 20);
    let names = |key: &[u8]| bytes.windows(key.len()).any(|w| w == key);
    if names(b"\"COLOR_0\"") || names(b"\"TEXCOORD_") {
        bound += triangles * 3 * (2 * 8 + 12);
    }
    if names(b"\"images\"") {
        bound += texture::memory_bound(limits.max_texels, limits.max_image_texels);
    }
    bound
}

/// The result cache as an upload sees it: the solver version that goes into the key, and
/// where to look for a succeeded job with the key (`None`: do not look, as for `cache=false`
/// or a restored job).
pub struct CacheLookup<'a> {
    pub version: &'a str,
    pub find: Find<'a>,
}

/// Looks a key up: the id of a succeeded job with that key whose result is held.
pub type Find<'a> = Option<&'a (dyn Fn(&str) -> Option<String> + Sync)>;

/// What an upload became.
pub enum Prepared {
    /// A job to queue.
    Job(Box<JobInput>),
    /// A succeeded job (`source`) has the same key: its result answers this one.
    Hit {
        source: String,
        key: String,
        params: Box<SolveParams>,
        given: Given,
    },
}

/// What [`prepare`] needs from the service: the limits and the budget.
pub struct Admission<'a> {
    pub max_bytes: usize,
    /// The upload's reservation; [`prepare`] grows it to cover each step before the step
    /// runs, and leaves it at the job's estimate.
    pub reservation: Reservation,
    /// Threads a solve uses (for the hemicube workspaces in the estimate).
    pub threads: usize,
    pub retry_after: u64,
    pub budget: &'a Budget,
    pub cache: CacheLookup<'a>,
}

/// What importing and meshing an upload needs from the service: its limits, its memory
/// budget and its solver version (shared by the handlers and the workers).
pub struct Preparer {
    pub max_bytes: usize,
    /// Threads a solve uses.
    pub threads: usize,
    pub budget: std::sync::Arc<Budget>,
    /// The solver version in the result cache's keys.
    pub version: String,
}

impl Preparer {
    /// What [`prepare`] needs for an upload holding `reservation`, with `find` to look its
    /// key up in the result cache (`None`: solve it whatever is stored).
    pub fn admission<'a>(
        &'a self,
        reservation: Reservation,
        retry_after: u64,
        find: Find<'a>,
    ) -> Admission<'a> {
        Admission {
            max_bytes: self.max_bytes,
            reservation,
            threads: self.threads,
            retry_after,
            budget: &self.budget,
            cache: CacheLookup {
                version: &self.version,
                find,
            },
        }
    }

    /// Imports and meshes an accepted job's upload again (after a restart, or in the farm
    /// process that claimed it), as it was accepted: solved, not looked up in the cache. Its
    /// format, parameters and bytes are read once; while the memory budget cannot hold it,
    /// it waits and tries again as long as `wanted()`; `Ok(None)` once not wanted.
    pub fn again(
        &self,
        upload: super::store::Upload,
        given: &Given,
        wanted: impl Fn() -> bool,
    ) -> Result<Option<JobInput>, ApiError> {
        let format = format_of(&upload.content_type).ok_or(ApiError::UnsupportedMediaType {
            got: upload.content_type,
        })?;
        let raw = given.raw()?;
        let bytes = Bytes::from(upload.bytes);
        while wanted() {
            match prepare(
                bytes.clone(),
                format.clone(),
                &raw,
                self.admission(self.budget.empty(), 1, None),
            ) {
                Ok(Prepared::Job(input)) => return Ok(Some(*input)),
                Ok(Prepared::Hit { source, .. }) => {
                    return Err(ApiError::Internal(format!("a cache hit on {source}")))
                }
                Err(ApiError::Busy { .. }) => {
                    std::thread::sleep(std::time::Duration::from_millis(200))
                }
                Err(e) => return Err(e),
            }
        }
        Ok(None)
    }
}

/// Imports the scene, validates the parameters against it, looks its key up in the result
/// cache, counts the mesh, estimates the job's memory and, when the budget holds it, meshes
/// it. Blocking: call it off the async runtime.
pub fn prepare(
    bytes: Bytes,
    format: SceneFormat,
    raw: &RawParams,
    admission: Admission<'_>,
) -> Result<Prepared, ApiError> {
    let is_glb = bytes.starts_with(GLB_MAGIC);
    match (&format, is_glb) {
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
    let Admission {
        max_bytes,
        mut reservation,
        threads,
        retry_after,
        budget,
        cache,
    } = admission;
    // Textures take at most half the memory budget (a quarter for the decoded pyramids, a
    // quarter for decoding the largest image), so a textured upload always fits an idle server.
    let quarter = budget.limit() / 4;
    let defaults = ImportLimits::default();
    let limits = ImportLimits {
        max_bytes,
        max_texels: defaults.max_texels.min((quarter / 12) as usize),
        max_image_texels: defaults.max_image_texels.min(quarter / 23),
        ..defaults
    };
    let held = bytes.len() as u64;
    let importing = held + import_bound(&bytes, &limits);
    reservation.hold(importing, "this job's import", retry_after)?;
    let (scene_bytes, files) = match &format {
        SceneFormat::Multipart { boundary } => split_parts(&bytes, boundary)?,
        _ => (bytes.clone(), Files::None),
    };
    let scene = import_with(&scene_bytes, &limits, &files).map_err(ApiError::InvalidScene)?;
    drop((scene_bytes, files));
    let params = raw.validate(scene.bounds().diagonal())?;
    let given = Given::new(raw, scene.bounds().diagonal());
    let key = job_key(cache.version, &bytes, &params);
    if let Some(source) = cache.find.and_then(|find| find(&key)) {
        return Ok(Prepared::Hit {
            source,
            key,
            params: Box::new(params),
            given,
        });
    }
    let count = mesh::count(&scene, &params.mesh).map_err(ParamError::from)?;
    let mut estimate = estimate_memory(
        scene.triangles.len(),
        scene.lights.len(),
        &count,
        &params,
        threads,
    );
    // A queued job holds its scene's textures and corner data too.
    estimate.input = estimate.input.saturating_add(scene.appearance_bytes());
    if params.output == Output::Lightmap {
        // The pages are filled and encoded after the solve: their texels, estimated from the
        // area (both sides where a material is double-sided) at the density asked for.
        let area: f64 = scene
            .triangles
            .iter()
            .map(|t| {
                let sides = if scene.material_of(t).double_sided {
                    2.0
                } else {
                    1.0
                };
                sides * crate::geometry::triangle_area(&t.vertices)
            })
            .sum();
        let density = lightmap::density(params.lightmap_texels, area);
        let texels = lightmap::estimate_texels(area, density, 0);
        if texels > lightmap::MAX_TEXELS {
            return Err(ApiError::BadParameter(ParamError::Refused {
                name: "lightmap_texels",
                why: format!(
                    "the lightmaps would take about {texels} texels at {density} texels per \
                     scene unit over this scene's area of {area:.4} square units, more than \
                     {}; lower lightmap_texels",
                    lightmap::MAX_TEXELS
                ),
            }));
        }
        estimate.input = estimate
            .input
            .saturating_add(texels.saturating_mul(lightmap::BYTES_PER_TEXEL));
    }
    if estimate.total() > budget.limit() {
        let name = estimate.dominant_parameter();
        return Err(ApiError::BadParameter(ParamError::Refused {
            name,
            why: format!(
                "this job would need about {} MiB ({} elements in {} patches at {name} as \
                 given), more than the server's whole memory budget of {} MiB \
                 (--memory-budget-mb); change {name}",
                estimate.total() >> 20,
                count.elements,
                count.patches,
                budget.limit() >> 20
            ),
        }));
    }
    let meshing = held + estimate.total();
    let bytes_held = meshing.max(reservation.bytes());
    reservation.hold(bytes_held, "this job's mesh and solve", retry_after)?;
    let mesh = subdivide(&scene, &params.mesh).map_err(ParamError::from)?;
    drop(bytes);
    reservation.resize(estimate.total());
    let mut input = JobInput::new(scene, mesh, (params, given), estimate, reservation, None);
    input.key = Some(key);
    Ok(Prepared::Job(Box::new(input)))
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

    fn admission(budget: &std::sync::Arc<Budget>) -> Admission<'_> {
        Admission {
            max_bytes: 1 << 20,
            reservation: budget.empty(),
            threads: 1,
            retry_after: 1,
            budget,
            cache: CacheLookup {
                version: "test",
                find: None,
            },
        }
    }

    impl Prepared {
        fn job(self) -> JobInput {
            match self {
                Prepared::Job(input) => *input,
                Prepared::Hit { source, .. } => panic!("a cache hit on {source}"),
            }
        }
    }

    #[test]
    fn a_multipart_type_keeps_its_boundary_through_the_store() {
        let format = format_of("multipart/form-data; boundary=abc-123").unwrap();
        assert_eq!(
            format,
            SceneFormat::Multipart {
                boundary: "abc-123".into()
            }
        );
        // As stored for a restart, and read back.
        assert_eq!(format_of(&format.media_type()), Some(format));
        assert_eq!(format_of("multipart/form-data"), None, "no boundary");
        assert_eq!(format_of("multipart/mixed; boundary=x"), None);
    }

    #[test]
    fn a_declared_type_must_match_the_bytes() {
        let raw = RawParams::default();
        let budget = Budget::new(1 << 30);
        let e = prepare(
            Bytes::from_static(b"{}"),
            SceneFormat::Binary,
            &raw,
            admission(&budget),
        )
        .err()
        .unwrap();
        assert!(matches!(e, ApiError::ContentMismatch(_)));
        let glb = Bytes::from_static(b"glTF\x02\0\0\0");
        let e = prepare(glb, SceneFormat::Json, &raw, admission(&budget))
            .err()
            .unwrap();
        assert!(matches!(e, ApiError::ContentMismatch(_)));
    }

    #[test]
    fn a_job_is_held_at_its_estimate_and_refused_past_the_budget() {
        let glb = Bytes::from(crate::scenes::cornell_box().to_glb());
        let raw = RawParams::from_pairs([("element_size", "0.05")]).unwrap();
        let budget = Budget::new(1 << 30);
        let input = prepare(glb.clone(), SceneFormat::Binary, &raw, admission(&budget))
            .unwrap()
            .job();
        assert_eq!(budget.used(), input.estimate.total());
        assert!(input.estimate.total() > input.heap_bytes());
        drop(input);
        assert_eq!(budget.used(), 0);
        // A budget smaller than the job: a 400 naming what to change.
        let small = Budget::new(2 << 20);
        match prepare(glb.clone(), SceneFormat::Binary, &raw, admission(&small)) {
            Err(ApiError::BadParameter(e)) => assert_eq!(e.name(), "element_size"),
            other => panic!("{:?}", other.err()),
        }
        // A budget that holds the job but not now, beside another reservation: a 503.
        let busy = Budget::new(64 << 20);
        let _other = busy.reserve(60 << 20).unwrap();
        match prepare(glb, SceneFormat::Binary, &raw, admission(&busy)) {
            Err(ApiError::Busy { .. }) => {}
            other => panic!("{:?}", other.err()),
        }
        assert_eq!(busy.used(), 60 << 20);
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
