//! The router: one table of endpoints (API.md's HTTP section) and their thin handlers. Each
//! handler only moves data between HTTP and the job store; parsing runs on a blocking thread
//! and solving on the workers.

use std::sync::Arc;

use axum::body::{Body, Bytes};
use axum::extract::{OriginalUri, Path, Query, Request, State};
use axum::http::{header, HeaderValue, Method, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post, MethodRouter};
use axum::{Json, Router};
use serde_json::json;
use tracing::Level;

use super::jobs::{links, JobResult, JobState, Jobs};
use super::problem::ApiError;
use super::store::Upload;
use super::upload::{prepare, raw_params, read_body, scene_format, Prepared, SceneFormat};
use super::{Service, ADMISSION_WAIT};
use crate::params::ParamError;

type AppState = Arc<Service>;

/// Every endpoint: path (axum syntax, as in `api/openapi.yaml`), its methods, its handlers.
fn table() -> Vec<(
    &'static str,
    &'static [&'static str],
    MethodRouter<AppState>,
)> {
    vec![
        ("/", &["GET"], get(super::web::index)),
        ("/ui/{asset}", &["GET"], get(super::web::asset)),
        ("/healthz", &["GET"], get(healthz)),
        ("/v1/jobs", &["GET", "POST"], get(list).post(submit)),
        (
            "/v1/jobs/{id}",
            &["GET", "DELETE"],
            get(status).delete(delete),
        ),
        ("/v1/jobs/{id}/result", &["GET"], get(result)),
        ("/v1/jobs/{id}/form-factors", &["GET"], get(form_factors)),
        ("/v1/jobs/{id}/relight", &["POST"], post(relight)),
        ("/v1/jobs/{id}/events", &["GET"], get(events)),
        ("/v1/jobs/{id}/preview.png", &["GET"], get(preview)),
        ("/v1/jobs/{id}/camera", &["GET"], get(camera)),
    ]
}

/// The routes of [`app`], as (path, methods): what the OpenAPI test compares with the spec.
pub fn routes() -> Vec<(&'static str, &'static [&'static str])> {
    table().into_iter().map(|(p, m, _)| (p, m)).collect()
}

/// The service's router, with request tracing (one span per request, carrying its
/// `x-request-id`) and problem+json answers for unknown paths and methods.
pub fn app(service: Arc<Service>) -> Router {
    use tower_http::request_id::{MakeRequestUuid, PropagateRequestIdLayer, SetRequestIdLayer};
    use tower_http::trace::{DefaultOnResponse, TraceLayer};
    let trace = TraceLayer::new_for_http()
        .make_span_with(|req: &Request| {
            let id = req
                .headers()
                .get("x-request-id")
                .and_then(|v| v.to_str().ok())
                .unwrap_or("");
            tracing::info_span!("request", id, method = %req.method(), path = %req.uri().path())
        })
        .on_response(DefaultOnResponse::new().level(Level::INFO));
    let router = table()
        .into_iter()
        .fold(Router::new(), |r, (path, _, handlers)| {
            r.route(path, handlers)
        });
    router
        .fallback(not_found)
        .method_not_allowed_fallback(method_not_allowed)
        .layer(axum::middleware::from_fn_with_state(
            service.clone(),
            super::auth::require,
        ))
        .with_state(service)
        .layer(PropagateRequestIdLayer::x_request_id())
        .layer(trace)
        .layer(SetRequestIdLayer::x_request_id(MakeRequestUuid))
}

async fn not_found(OriginalUri(uri): OriginalUri) -> ApiError {
    ApiError::RouteNotFound(uri.path().to_string())
}

async fn method_not_allowed(method: Method) -> ApiError {
    ApiError::MethodNotAllowed {
        method: method.to_string(),
    }
}

/// Runs a call on the job store off the async runtime: a farm's store waits on its
/// database server.
async fn on_store<T: Send + 'static>(
    service: &AppState,
    call: impl FnOnce(&dyn Jobs) -> Result<T, ApiError> + Send + 'static,
) -> Result<T, ApiError> {
    let svc = service.clone();
    tokio::task::spawn_blocking(move || call(&*svc.store))
        .await
        .map_err(|e| ApiError::Internal(format!("job store task: {e}")))?
}

async fn healthz(State(service): State<AppState>) -> Result<Json<serde_json::Value>, ApiError> {
    let (queued, running) = on_store(&service, |s| s.load()).await?;
    Ok(Json(json!({
        "status": "ok",
        "version": env!("CARGO_PKG_VERSION"),
        "workers": service.workers,
        "queued": queued,
        "running": running,
        "memory": {
            "budget_bytes": service.budget.limit(),
            "reserved_bytes": service.budget.used(),
        },
    })))
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct ListQuery {
    status: Option<String>,
}

async fn list(
    State(service): State<AppState>,
    query: Result<Query<ListQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<Vec<serde_json::Value>>, ApiError> {
    let Query(q) = query.map_err(|e| ApiError::BadQuery(e.body_text()))?;
    let state = match q.status.as_deref() {
        None => None,
        Some(s) => Some(serde_json::from_value::<JobState>(json!(s)).map_err(|_| {
            ApiError::BadParameter(crate::params::ParamError::new(
                "status",
                s,
                "queued, running, succeeded, failed, cancelled or expired",
            ))
        })?),
    };
    on_store(&service, move |s| s.list(state)).await.map(Json)
}

/// `POST /v1/jobs`: checks in the order a client can fix them (content type, parameter
/// names, size, queue room, then the scene and the values against it), and answers 202 only
/// for a job that can run.
async fn submit(State(service): State<AppState>, req: Request) -> Result<Response, ApiError> {
    let (parts, body) = req.into_parts();
    let format = scene_format(&parts.headers)?;
    let Query(pairs) = Query::<Vec<(String, String)>>::try_from_uri(&parts.uri)
        .map_err(|e| ApiError::BadQuery(e.body_text()))?;
    let (pairs, use_cache) = cache_flag(pairs)?;
    let raw = raw_params(&pairs)?;
    on_store(&service, |s| s.admissible()).await?;
    let limit = service.preparer.max_bytes;
    let retry_after = service.store.retry_after();
    let busy = |what: &str| ApiError::Busy {
        what: what.to_string(),
        retry_after,
    };
    let mut reservation = service.budget.empty();
    let bytes = read_body(&parts.headers, body, limit, &mut reservation, retry_after).await?;
    on_store(&service, |s| s.admissible()).await?;
    let _permit = tokio::time::timeout(ADMISSION_WAIT, service.admissions.acquire())
        .await
        .map_err(|_| busy("every admission slot stayed busy (--admissions)"))?
        .map_err(|_| ApiError::ShuttingDown)?;
    let svc = service.clone();
    // What a durable store keeps to solve the job again after a restart (shared, not copied).
    let kept = (format.clone(), bytes.clone());
    let outcome = tokio::task::spawn_blocking(move || -> Result<_, ApiError> {
        let find = |key: &str| svc.store.cached(key);
        let first = prepare(
            bytes.clone(),
            format.clone(),
            &raw,
            svc.admission(reservation, retry_after, use_cache.then_some(&find)),
        )?;
        let Prepared::Hit {
            source,
            key,
            params,
            given,
        } = first
        else {
            return Ok(Err(first));
        };
        match svc.store.submit_cached(&source, key, *params, given)? {
            Some(id) => Ok(Ok((id, *params))),
            // The result looked up went (expired, deleted) before it was copied: solve.
            None => {
                let admission = svc.admission(svc.budget.empty(), retry_after, None);
                prepare(bytes, format, &raw, admission).map(Err)
            }
        }
    })
    .await
    .map_err(|e| ApiError::Internal(format!("upload validation task: {e}")))??;
    let (mut response, cache) = match outcome {
        Ok((id, params)) => {
            tracing::info!(job = %id, "job answered from the result cache");
            let body = json!({"id": id, "status": "succeeded", "cached": true,
                              "links": links(&id, &params, None)});
            (located(&id, body), "hit")
        }
        Err(Prepared::Job(input)) => (accepted(&service, *input, Some(kept)).await?, "miss"),
        Err(Prepared::Hit { source, .. }) => {
            return Err(ApiError::Internal(format!(
                "a second cache hit on {source}"
            )))
        }
    };
    response
        .headers_mut()
        .insert("x-cache", HeaderValue::from_static(cache));
    Ok(response)
}

/// The `cache` query parameter (not a solve parameter: it decides whether a stored result
/// may answer), and the other pairs.
fn cache_flag(pairs: Vec<(String, String)>) -> Result<(Vec<(String, String)>, bool), ApiError> {
    let (cache, rest): (Vec<_>, Vec<_>) = pairs.into_iter().partition(|(k, _)| k == "cache");
    let flag = match cache.as_slice() {
        [] => true,
        [(_, v)] => match v.trim() {
            "true" => true,
            "false" => false,
            other => return Err(ParamError::new("cache", other, "true or false").into()),
        },
        _ => return Err(ParamError::Repeated("cache".into()).into()),
    };
    Ok((rest, flag))
}

/// A 202 with `body` and the job's URL in `Location`.
fn located(id: &str, body: serde_json::Value) -> Response {
    let mut response = (StatusCode::ACCEPTED, Json(body)).into_response();
    if let Ok(v) = HeaderValue::from_str(&format!("/v1/jobs/{id}")) {
        response.headers_mut().insert(header::LOCATION, v);
    }
    response
}

/// Queues `input` (recording it and its upload in the durable store first, off the async
/// runtime) and answers 202 with its URL in `Location`.
async fn accepted(
    service: &AppState,
    input: super::jobs::JobInput,
    upload: Option<(SceneFormat, Bytes)>,
) -> Result<Response, ApiError> {
    let params = input.params;
    let parent = input.relight.as_ref().map(|r| r.0.clone());
    let (elements, patches) = (input.mesh.elements.len(), input.mesh.patches.len());
    let svc = service.clone();
    let id = tokio::task::spawn_blocking(move || {
        let upload = upload.as_ref().map(|(format, bytes)| Upload {
            content_type: format.media_type(),
            bytes: &bytes[..],
        });
        svc.store.submit(input, upload.as_ref())
    })
    .await
    .map_err(|e| ApiError::Internal(format!("job record task: {e}")))??;
    tracing::info!(job = %id, elements, patches, parent, "job accepted");
    let body = json!({"id": id, "status": "queued",
                      "links": links(&id, &params, parent.as_deref())});
    Ok(located(&id, body))
}

/// The most a relight body may hold: a few names and numbers per material and light.
const MAX_RELIGHT_BYTES: usize = 1 << 20;

/// `POST /v1/jobs/{id}/relight`: a new job that solves the parent's scene, with the body's
/// changes to emission and lights, on the parent's kept transport (no hemicube, no BSP).
async fn relight(
    State(service): State<AppState>,
    Path(id): Path<String>,
    body: Body,
) -> Result<Response, ApiError> {
    let bytes = axum::body::to_bytes(body, MAX_RELIGHT_BYTES)
        .await
        .map_err(|_| ApiError::PayloadTooLarge {
            limit: MAX_RELIGHT_BYTES,
        })?;
    let changes: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| {
        ApiError::BadChange(crate::scene::ChangeError {
            field: "(body)".into(),
            message: format!("not JSON: {e}"),
        })
    })?;
    let parent = id.clone();
    let (kept, params, given) = on_store(&service, move |s| {
        s.admissible()?;
        s.kept(&parent)
    })
    .await?;
    let svc = service.clone();
    let input = tokio::task::spawn_blocking(move || -> Result<_, ApiError> {
        let mut scene = (*kept.scene).clone();
        crate::scene::apply_changes(&mut scene, &changes).map_err(ApiError::BadChange)?;
        let mesh = crate::mesh::subdivide(&scene, &params.mesh)
            .map_err(|e| ApiError::Internal(format!("the parent's mesh: {e}")))?;
        let count = crate::mesh::MeshCount {
            patches: mesh.patches.len() as u64,
            elements: mesh.elements.len() as u64,
            vertices: mesh.positions.len() as u64,
        };
        // No hemicube and no new transport: the scene, the mesh and the solver's arrays.
        let estimate = crate::solver::MemoryEstimate {
            hemicubes: 0,
            transport: 0,
            ..crate::solver::estimate_memory(
                scene.triangles.len(),
                scene.lights.len(),
                &count,
                &params,
                svc.workers,
            )
        };
        let mut reservation = svc.budget.empty();
        let retry_after = svc.store.retry_after();
        reservation.hold(estimate.total(), "this relight", retry_after)?;
        Ok(super::jobs::JobInput::new(
            scene,
            mesh,
            (params, given),
            estimate,
            reservation,
            Some((id, kept.transport)),
        ))
    })
    .await
    .map_err(|e| ApiError::Internal(format!("relight task: {e}")))??;
    accepted(&service, input, None).await
}

async fn status(
    State(service): State<AppState>,
    Path(id): Path<String>,
) -> Result<Json<serde_json::Value>, ApiError> {
    on_store(&service, move |s| s.status(&id)).await.map(Json)
}

async fn delete(
    State(service): State<AppState>,
    Path(id): Path<String>,
) -> Result<StatusCode, ApiError> {
    // The store's write may wait on a disk or a database server: off the async runtime.
    on_store(&service, move |s| s.delete(&id)).await?;
    Ok(StatusCode::NO_CONTENT)
}

fn download(body: Bytes, content_type: &'static str, filename: String) -> Response {
    let mut response = Body::from(body).into_response();
    let headers = response.headers_mut();
    headers.insert(header::CONTENT_TYPE, HeaderValue::from_static(content_type));
    if let Ok(v) = HeaderValue::from_str(&format!("attachment; filename=\"{filename}\"")) {
        headers.insert(header::CONTENT_DISPOSITION, v);
    }
    response
}

async fn result(
    State(service): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let JobResult {
        body, content_type, ..
    } = {
        let id = id.clone();
        on_store(&service, move |s| s.result(&id)).await?
    };
    let ext = if content_type == "model/gltf-binary" {
        "glb"
    } else {
        "json"
    };
    Ok(download(body, content_type, format!("{id}.{ext}")))
}

async fn form_factors(
    State(service): State<AppState>,
    Path(id): Path<String>,
) -> Result<Response, ApiError> {
    let (body, media_type) = {
        let id = id.clone();
        on_store(&service, move |s| s.form_factors(&id)).await?
    };
    let ext = if media_type == "application/json" {
        "json"
    } else {
        "safetensors"
    };
    Ok(download(
        body,
        media_type,
        format!("{id}.form-factors.{ext}"),
    ))
}

/// How often an event stream looks at its job: progress events come at most this often.
const EVENT_POLL: std::time::Duration = std::time::Duration::from_millis(100);

/// `GET /v1/jobs/{id}/events`: Server-Sent Events. A `state` event (id `N`, the state's
/// number) for each state the job enters, `{"status", "at"}`, none missed; while it runs,
/// a `progress` event (id `N.k`) when its progress moved, `{"shots", "unshot_fraction",
/// "elapsed_ms", "stage"}`; once it is finished, a `status` event with the whole status (as
/// `GET /v1/jobs/{id}`), and the stream ends. A client that reconnects with `Last-Event-ID`
/// gets the states after the one it names.
async fn events(
    State(service): State<AppState>,
    Path(id): Path<String>,
    headers: axum::http::HeaderMap,
) -> Result<Response, ApiError> {
    use axum::response::sse::{Event, KeepAlive, Sse};
    let after = match headers.get("last-event-id") {
        None => 0,
        Some(v) => {
            let v = v.to_str().unwrap_or("");
            let (number, step) = v.split_once('.').unwrap_or((v, "0"));
            let step_ok = step == "end" || step.parse::<u64>().is_ok();
            number
                .parse::<usize>()
                .ok()
                .filter(|_| step_ok)
                .ok_or_else(|| {
                    ApiError::BadParameter(crate::params::ParamError::new(
                        "Last-Event-ID",
                        v,
                        "an event id this stream sends (N, N.k or N.end)",
                    ))
                })?
        }
    };
    // An unknown job is a 404 before the stream starts.
    {
        let id = id.clone();
        on_store(&service, move |s| s.events(&id, after).map(drop)).await?;
    }
    struct Cursor {
        service: AppState,
        id: String,
        after: usize,
        steps: u64,
        last: Option<crate::solver::ProgressSnapshot>,
        pending: std::collections::VecDeque<Event>,
        done: bool,
    }
    let cursor = Cursor {
        service,
        id,
        after,
        steps: 0,
        last: None,
        pending: Default::default(),
        done: false,
    };
    let stream = futures_util::stream::unfold(cursor, |mut c| async move {
        loop {
            if let Some(e) = c.pending.pop_front() {
                return Some((Ok::<_, std::convert::Infallible>(e), c));
            }
            if c.done {
                return None;
            }
            let (id, after) = (c.id.clone(), c.after);
            let Ok(view) = on_store(&c.service, move |s| s.events(&id, after)).await else {
                // Forgotten meanwhile (deleted, or beyond the history): nothing more to say.
                return None;
            };
            for (n, state, at) in view.states {
                c.after = n;
                c.steps = 0;
                let data = json!({"status": state, "at": at}).to_string();
                c.pending
                    .push_back(Event::default().event("state").id(n.to_string()).data(data));
            }
            if let Some(p) = view.progress.filter(|p| c.last.as_ref() != Some(p)) {
                c.steps += 1;
                c.last = Some(p);
                let data = serde_json::to_string(&p).unwrap_or_default();
                let id = format!("{}.{}", c.after, c.steps);
                c.pending
                    .push_back(Event::default().event("progress").id(id).data(data));
            }
            if let Some(status) = view.last {
                let id = format!("{}.end", c.after);
                c.pending.push_back(
                    Event::default()
                        .event("status")
                        .id(id)
                        .data(status.to_string()),
                );
                c.done = true;
            }
            if c.pending.is_empty() {
                tokio::time::sleep(EVENT_POLL).await;
            }
        }
    });
    Ok(Sse::new(stream)
        .keep_alive(KeepAlive::default())
        .into_response())
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct PreviewQuery {
    width: Option<String>,
    height: Option<String>,
    camera: Option<String>,
}

/// A preview's size and view from its query (512 × 512 from the scene's first camera unless
/// asked otherwise).
fn preview_view(
    query: Result<Query<PreviewQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<(u32, u32, crate::bake::preview::View), ApiError> {
    use crate::bake::preview::{View, MAX_SIDE, SIDE_RANGE};
    use crate::params::ParamError;
    let Query(q) = query.map_err(|e| ApiError::BadQuery(e.body_text()))?;
    let side = |name: &'static str, v: &Option<String>| -> Result<u32, ApiError> {
        match v {
            None => Ok(512),
            Some(s) => s
                .trim()
                .parse::<u32>()
                .ok()
                .filter(|n| (1..=MAX_SIDE).contains(n))
                .ok_or_else(|| ApiError::BadParameter(ParamError::new(name, s, SIDE_RANGE))),
        }
    };
    let (width, height) = (side("width", &q.width)?, side("height", &q.height)?);
    let view = match q.camera.as_deref().map(str::trim) {
        None | Some("auto") => View::Auto,
        Some("framed") => View::Framed,
        Some(s) => View::Camera(s.parse().map_err(|_| {
            ApiError::BadParameter(ParamError::new(
                "camera",
                s,
                "auto, framed, or a camera's number (0, 1, …)",
            ))
        })?),
    };
    Ok((width, height, view))
}

/// Runs `draw` on job `id`'s baked glTF on a blocking thread, holding `bytes(glb size)`
/// against the memory budget while it runs: the preview image and its camera.
async fn with_baked<T: Send + 'static>(
    service: &AppState,
    id: &str,
    bytes: impl FnOnce(usize) -> u64,
    draw: impl FnOnce(&[u8], &[crate::scene::Camera]) -> Result<T, crate::bake::preview::PreviewError>
        + Send
        + 'static,
) -> Result<T, ApiError> {
    use crate::bake::preview::PreviewError;
    use crate::params::ParamError;
    let result = {
        let id = id.to_string();
        on_store(service, move |s| s.result(&id)).await?
    };
    if result.content_type != "model/gltf-binary" {
        return Err(ApiError::NoPreview(id.to_string(), "json"));
    }
    if crate::bake::lightmap::is_lightmapped(&result.body) {
        return Err(ApiError::NoPreview(id.to_string(), "lightmap"));
    }
    let mut reservation = service.budget.empty();
    let retry_after = service.store.retry_after();
    reservation.hold(bytes(result.body.len()), "this preview", retry_after)?;
    tokio::task::spawn_blocking(move || {
        let _held = reservation;
        draw(&result.body, &result.cameras)
    })
    .await
    .map_err(|e| ApiError::Internal(format!("the preview of job {id} panicked: {e}")))?
    .map_err(|e| match e {
        PreviewError::Size(why) => {
            ApiError::BadParameter(ParamError::Refused { name: "width", why })
        }
        e @ PreviewError::NoCamera { .. } => ApiError::BadParameter(ParamError::Refused {
            name: "camera",
            why: e.to_string(),
        }),
        PreviewError::Baked(m) => ApiError::Internal(m),
    })
}

/// `GET /v1/jobs/{id}/preview.png?width=&height=&camera=`: the baked result drawn from the
/// scene's first glTF camera (`camera=auto`, the default), its `n`th (`camera=n`) or a view
/// that frames the scene (`camera=framed`); 512 × 512 unless asked otherwise.
async fn preview(
    State(service): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<PreviewQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Response, ApiError> {
    use crate::bake::preview::{estimate_bytes, render_png};
    let (width, height, view) = preview_view(query)?;
    // What the drawing holds, against the memory budget like an upload.
    let png = with_baked(
        &service,
        &id,
        |glb| estimate_bytes(width, height, glb),
        move |glb, cameras| render_png(glb, cameras, view, width, height),
    )
    .await?;
    Ok((
        [
            (header::CONTENT_TYPE, HeaderValue::from_static("image/png")),
            (header::CACHE_CONTROL, HeaderValue::from_static("no-store")),
        ],
        png,
    )
        .into_response())
}

/// `GET /v1/jobs/{id}/camera?width=&height=&camera=`: the view the same preview is drawn
/// from, and a sphere around the scene, as JSON, so that a client's own 3-D view (the web
/// page's) starts where the preview looks.
async fn camera(
    State(service): State<AppState>,
    Path(id): Path<String>,
    query: Result<Query<PreviewQuery>, axum::extract::rejection::QueryRejection>,
) -> Result<Json<crate::bake::preview::Framing>, ApiError> {
    use crate::bake::preview::{estimate_bytes, framing};
    let (width, height, view) = preview_view(query)?;
    // It reads the triangles as a preview does, without the image.
    let framed = with_baked(
        &service,
        &id,
        |glb| estimate_bytes(0, 0, glb),
        move |glb, cameras| framing(glb, cameras, view, width, height),
    )
    .await?;
    Ok(Json(framed))
}
