//! The HTTP service end to end: a real server on 127.0.0.1 and a real HTTP client. Every
//! endpoint and error path of API.md, cancellation, the queue limit, concurrency, a panicking
//! job, result expiry and shutdown.
#![cfg(feature = "server")]

mod common;

use std::sync::Arc;
use std::time::{Duration, Instant};

use common::binary::Binary;
use common::server::{problem, Server};
use common::{assert_valid, close, load, mesh_doc, schema_validator, TRI};
use glam::DVec3;
use hemibake::service::Config;
use hemibake::{params::RawParams, scenes, solver};
use serde_json::{json, Value};

/// A small lit scene that solves in milliseconds.
const QUICK: &str = "resolution=32&element_size=0.25&patch_size=0.5";

fn squares(d: f64) -> Vec<u8> {
    scenes::parallel_squares(d).to_glb()
}

/// A job that runs for minutes unless cancelled.
fn long_job(server: &Server) -> String {
    server.submit(
        scenes::cornell_box().to_glb(),
        "resolution=1024&element_size=0.05&tolerance=0.000001&batch=1&form_factors=true",
    )
}

fn config(workers: usize, queue: usize) -> Config {
    Config {
        workers,
        queue,
        ..Config::default()
    }
}

const LONG: Duration = Duration::from_secs(60);

#[test]
fn a_glb_is_baked_and_downloaded_with_colours() {
    let server = Server::start(config(2, 8));
    let id = server.submit(squares(1.0), QUICK);
    let status = server.wait_for(&id, "succeeded", LONG);
    assert_valid(&schema_validator("job"), &status);
    assert_eq!(status["params"]["resolution"], 32);
    // Facing squares cannot hide each other; both are grey.
    assert_eq!(status["plan"]["effects"]["occlusion"], false);
    assert_eq!(status["plan"]["effects"]["colour"], false);
    assert_eq!(status["plan"]["notes"].as_array().unwrap().len(), 6);
    assert_eq!(status["stop"], "converged");
    assert!(status["progress"]["shots"].as_u64().unwrap() > 0);
    assert!(status["stats"]["elements"].as_u64().unwrap() > 0);
    for stamp in ["created_at", "started_at", "finished_at"] {
        assert!(status[stamp].as_str().unwrap().ends_with('Z'), "{stamp}");
    }
    let r = server.get(&format!("/v1/jobs/{id}/result"));
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "model/gltf-binary");
    let glb = r.bytes().unwrap();
    let doc = gltf::Gltf::from_slice(&glb).unwrap().document;
    let prims: Vec<_> = doc.meshes().flat_map(|m| m.primitives()).collect();
    assert!(!prims.is_empty());
    for p in prims {
        assert!(
            p.get(&gltf::Semantic::Colors(0)).is_some(),
            "COLOR_0 missing"
        );
    }
    let extras = doc.as_json().asset.extras.as_ref().unwrap().get();
    let extras: Value = serde_json::from_str(extras).unwrap();
    assert_eq!(extras["hemibake"]["plan"], status["plan"]);
    // The baked file is the same as the library's bake of the same scene and parameters.
    let scene = load(&squares(1.0)).unwrap();
    let params = RawParams::from_pairs(QUICK.split('&').map(|kv| kv.split_once('=').unwrap()))
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let solved = solver::solve(&scene, &params, &Default::default()).unwrap();
    let local = hemibake::bake::bake_glb(&scene, &params, &solved);
    let strip = |b: &[u8]| -> Value {
        let d = gltf::Gltf::from_slice(b).unwrap();
        let mut j = serde_json::to_value(d.document.into_json()).unwrap();
        j["asset"]["extras"] = Value::Null; // holds timings
        j
    };
    assert_eq!(strip(&glb), strip(&local));
}

#[test]
fn a_gltf_with_data_uris_is_accepted() {
    let server = Server::start(config(2, 8));
    let r = server.post(
        scenes::parallel_squares(1.0).to_gltf(),
        "model/gltf+json",
        QUICK,
    );
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    server.wait_for(&id, "succeeded", LONG);
    let glb = server
        .get(&format!("/v1/jobs/{id}/result"))
        .bytes()
        .unwrap();
    assert!(gltf::Gltf::from_slice(&glb).is_ok());
    // A Khronos sample (no light: zero radiosity, still a valid bake).
    let khronos = std::fs::read("tests/data/khronos/Box.gltf").unwrap();
    let r = server.post(khronos, "model/gltf+json; charset=utf-8", "resolution=16");
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let s = server.wait_for(&id, "succeeded", LONG);
    assert_eq!(s["stop"], "no_light");
}

#[test]
fn json_output_and_form_factors_follow_the_contract() {
    let server = Server::start(config(2, 8));
    let id = server.submit(
        squares(1.0),
        &format!("{QUICK}&output=json&form_factors=true"),
    );
    let status = server.wait_for(&id, "succeeded", LONG);
    assert_eq!(
        status["links"]["form_factors"],
        format!("/v1/jobs/{id}/form-factors")
    );
    let r = server.get(&format!("/v1/jobs/{id}/result"));
    assert_eq!(r.headers()["content-type"], "application/json");
    let solution: Value = r.json().unwrap();
    let validator = schema_validator("solution");
    assert_valid(&validator, &solution);
    let n = solution["patches"].as_array().unwrap().len();
    assert_eq!(solution["radiosity"].as_array().unwrap().len(), n);
    let r = server.get(&format!("/v1/jobs/{id}/form-factors"));
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "application/json");
    let ff: Value = r.json().unwrap();
    assert_valid(&validator, &ff);
    assert_eq!(ff["method"], "bitbuffer");
    assert_eq!(ff["resolution"], 32);
    let offsets = ff["form_factors"]["row_offsets"].as_array().unwrap();
    assert_eq!(offsets.len(), n + 1);
    let values: Vec<f64> = ff["form_factors"]["values"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for i in 0..n {
        let (a, b) = (
            offsets[i].as_u64().unwrap() as usize,
            offsets[i + 1].as_u64().unwrap() as usize,
        );
        let row: f64 = values[a..b].iter().sum();
        assert!(row > 0.0 && row <= 1.0 + 1e-9, "row {i} sums to {row}");
    }
    // A job that did not ask for form factors has none.
    let plain = server.submit(squares(1.0), QUICK);
    server.wait_for(&plain, "succeeded", LONG);
    let p = problem(server.get(&format!("/v1/jobs/{plain}/form-factors")), 404);
    assert!(p["detail"].as_str().unwrap().contains("form_factors=true"));
}

#[test]
fn every_parameter_out_of_range_is_a_400_naming_it() {
    let server = Server::start(config(1, 8));
    let cases = [
        ("method", "fast"),
        ("resolution", "7"),
        ("resolution", "4098"),
        ("resolution", "abc"),
        ("element_size", "-1"),
        ("patch_size", "nan"),
        ("object_elements", "-1"),
        ("tolerance", "0"),
        ("tolerance", "1"),
        ("max_shots", "0"),
        ("time_limit", "0"),
        ("samples", "3"),
        ("samples", "81"),
        ("rotate", "maybe"),
        ("seed", "-1"),
        ("batch", "0"),
        ("batch", "257"),
        ("transfer", "magic"),
        ("form_factors", "yes"),
        ("exposure", "0"),
        ("exposure", "-2"),
        ("output", "png"),
        ("element_size", "0.0000001"),
        ("quality", "best"),
        ("aggregate", "surface"),
        ("ff_format", "npz"),
        ("force_full", "maybe"),
    ];
    for (name, value) in cases {
        let p = problem(
            server.post(
                squares(1.0),
                "model/gltf-binary",
                &format!("{name}={value}"),
            ),
            400,
        );
        assert_eq!(p["parameter"], name, "{name}={value}: {p}");
        let detail = p["detail"].as_str().unwrap();
        assert!(detail.contains(name), "{detail}");
        assert_eq!(p["type"], "urn:hemibake:problem:bad-parameter");
    }
    let p = problem(
        server.post(squares(1.0), "model/gltf-binary", "colour=red"),
        400,
    );
    assert!(p["detail"].as_str().unwrap().contains("resolution"), "{p}");
    let p = problem(
        server.post(squares(1.0), "model/gltf-binary", "seed=1&seed=2"),
        400,
    );
    assert_eq!(p["parameter"], "seed");
    // Nothing was accepted.
    let list: Value = server.get("/v1/jobs").json().unwrap();
    assert_eq!(list, json!([]));
}

#[test]
fn unknown_jobs_and_endpoints_are_404() {
    let server = Server::start(config(1, 8));
    for path in [
        "/v1/jobs/nope",
        "/v1/jobs/nope/result",
        "/v1/jobs/nope/form-factors",
    ] {
        let p = problem(server.get(path), 404);
        assert!(p["detail"].as_str().unwrap().contains("nope"));
    }
    problem(server.delete("nope"), 404);
    problem(server.get("/v2/anything"), 404);
    let r = server.client.put(server.url("/v1/jobs")).send().unwrap();
    problem(r, 405);
}

#[test]
fn uploads_beyond_the_limit_are_413_with_or_without_a_length() {
    let server = Server::start(Config {
        max_upload_bytes: 1024,
        ..config(1, 8)
    });
    let big = squares(1.0);
    assert!(big.len() > 1024);
    let p = problem(server.post(big.clone(), "model/gltf-binary", ""), 413);
    assert_eq!(p["limit_bytes"], 1024);
    // Chunked: no Content-Length, the limit applies as the bytes arrive.
    let r = server
        .client
        .post(server.url("/v1/jobs"))
        .header("content-type", "model/gltf-binary")
        .body(reqwest::blocking::Body::new(std::io::Cursor::new(big)))
        .send()
        .unwrap();
    problem(r, 413);
}

#[test]
fn wrong_content_types_are_415() {
    let server = Server::start(config(1, 8));
    for ct in ["application/json", "application/octet-stream", "text/plain"] {
        let p = problem(server.post(squares(1.0), ct, ""), 415);
        assert!(p["detail"].as_str().unwrap().contains("model/gltf-binary"));
    }
    let r = server
        .client
        .post(server.url("/v1/jobs"))
        .body(squares(1.0))
        .send()
        .unwrap();
    problem(r, 415);
}

#[test]
fn invalid_scenes_are_422_naming_the_element() {
    let server = Server::start(config(1, 8));
    let glb = squares(1.0);
    let truncated = glb[..glb.len() - 40].to_vec();
    let p = problem(server.post(truncated, "model/gltf-binary", ""), 422);
    assert!(p["detail"].as_str().unwrap().starts_with("GLB"), "{p}");

    let (mut b, mesh) = mesh_doc(&TRI, Some(&[0, 1, 812]), 4);
    let n = b.push("nodes", json!({"mesh": mesh}));
    b.set_scene(&[n]);
    let p = problem(server.post(b.to_glb(), "model/gltf-binary", ""), 422);
    assert_eq!(
        p["detail"],
        "meshes[0].primitives[0]: index 812 out of range for 3 vertices"
    );
    assert_eq!(p["element"], "meshes[0].primitives[0]");

    let (mut b, mesh) = mesh_doc(
        &[[0.0, 0.0, 0.0], [1.0, f32::NAN, 0.0], [0.0, 1.0, 0.0]],
        None,
        4,
    );
    let n = b.push("nodes", json!({"mesh": mesh}));
    b.set_scene(&[n]);
    b.json_mut()["accessors"][0]["min"] = json!([0, 0, 0]);
    b.json_mut()["accessors"][0]["max"] = json!([1, 1, 0]);
    let p = problem(server.post(b.to_glb(), "model/gltf-binary", ""), 422);
    assert!(p["detail"].as_str().unwrap().contains("not finite"), "{p}");

    for uri in ["scene.bin", "file:///etc/passwd", "http://127.0.0.1/x.bin"] {
        let mut doc: Value =
            serde_json::from_slice(&scenes::parallel_squares(1.0).to_gltf()).unwrap();
        doc["buffers"][0]["uri"] = json!(uri);
        let p = problem(
            server.post(serde_json::to_vec(&doc).unwrap(), "model/gltf+json", ""),
            422,
        );
        assert_eq!(p["type"], "urn:hemibake:problem:external-uri");
        assert_eq!(p["element"], "buffers[0]");
    }
    let p = problem(server.post(b"{}".to_vec(), "model/gltf-binary", ""), 422);
    assert!(p["detail"].as_str().unwrap().contains("GLB magic"));
    let list: Value = server.get("/v1/jobs").json().unwrap();
    assert_eq!(list, json!([]));
}

#[test]
fn a_result_before_the_job_finished_is_409_and_cancel_frees_the_worker() {
    let server = Server::start(config(1, 8));
    let id = server.submit(
        scenes::cornell_box().to_glb(),
        "resolution=1024&element_size=0.05&tolerance=0.000001&batch=1&form_factors=true",
    );
    let running = server.wait_for(&id, "running", LONG);
    assert_valid(&schema_validator("job"), &running);
    let p = problem(server.get(&format!("/v1/jobs/{id}/result")), 409);
    assert!(p["detail"].as_str().unwrap().contains("running"), "{p}");
    problem(server.get(&format!("/v1/jobs/{id}/form-factors")), 409);

    let cancelled_at = Instant::now();
    assert_eq!(server.delete(&id).status(), 204);
    let s = server.wait_for(&id, "cancelled", Duration::from_secs(1));
    assert!(cancelled_at.elapsed() < Duration::from_secs(1));
    assert!(s["finished_at"].is_string());
    problem(server.get(&format!("/v1/jobs/{id}/result")), 409);
    // The one worker is free: a small job runs at once.
    let next = server.submit(squares(1.0), QUICK);
    server.wait_for(&next, "succeeded", Duration::from_secs(20));
}

#[test]
fn a_full_queue_is_429_with_retry_after_and_queued_jobs_cancel() {
    let server = Server::start(config(1, 1));
    let running = long_job(&server);
    server.wait_for(&running, "running", LONG);
    let queued = long_job(&server);
    assert_eq!(server.status(&queued)["status"], "queued");
    let r = server.post(squares(1.0), "model/gltf-binary", QUICK);
    let retry: u64 = r.headers()["retry-after"]
        .to_str()
        .unwrap()
        .parse()
        .unwrap();
    assert!(retry >= 1);
    let p = problem(r, 429);
    assert_eq!(p["retry_after"], retry);
    // Cancelling the queued job frees its slot.
    assert_eq!(server.delete(&queued).status(), 204);
    assert_eq!(server.status(&queued)["status"], "cancelled");
    let third = server.submit(squares(1.0), QUICK);
    assert_eq!(server.delete(&running).status(), 204);
    server.wait_for(&third, "succeeded", Duration::from_secs(20));
    let cancelled: Value = server.get("/v1/jobs?status=cancelled").json().unwrap();
    assert_eq!(cancelled.as_array().unwrap().len(), 2);
    problem(server.get("/v1/jobs?status=sleeping"), 400);
    problem(server.get("/v1/jobs?colour=red"), 400);
}

#[test]
fn fifty_concurrent_submissions_all_succeed_with_their_own_results() {
    let server = Arc::new(Server::start(config(2, 64)));
    let query = format!("{QUICK}&output=json");
    let distance = |i: usize| 0.5 + 0.02 * i as f64;
    let results: Vec<(usize, Vec<Value>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..50)
            .map(|i| {
                let (server, query) = (server.clone(), query.clone());
                s.spawn(move || {
                    let id = server.submit(squares(distance(i)), &query);
                    server.wait_for(&id, "succeeded", Duration::from_secs(120));
                    let doc: Value = server.get(&format!("/v1/jobs/{id}/result")).json().unwrap();
                    (i, doc["radiosity"].as_array().unwrap().clone())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(results.len(), 50);
    let list: Value = server.get("/v1/jobs?status=succeeded").json().unwrap();
    assert_eq!(list.as_array().unwrap().len(), 50);
    for (i, radiosity) in results {
        let scene = load(&squares(distance(i))).unwrap();
        let params = RawParams::from_pairs(query.split('&').map(|kv| kv.split_once('=').unwrap()))
            .unwrap()
            .validate(scene.bounds().diagonal())
            .unwrap();
        let solved = solver::solve(&scene, &params, &Default::default()).unwrap();
        let want = &solved.solution.radiosity;
        assert_eq!(radiosity.len(), want.len(), "job {i}: element count");
        // JSON text round-trips f64 to within an ulp or so; neighbouring scenes differ by
        // ~1e-3, so 1e-12 tells a job's own result from another's.
        for (k, (got, want)) in radiosity.iter().zip(want).enumerate() {
            for c in 0..3 {
                let g = got[c].as_f64().unwrap();
                assert!(
                    (g - want[c]).abs() <= 1e-12 * want[c].abs(),
                    "job {i} element {k}: {g} vs {}",
                    want[c]
                );
            }
        }
    }
}

#[test]
fn a_panicking_job_fails_alone() {
    let hook: hemibake::service::JobHook = Arc::new(|p| {
        if p.seed == 13 {
            panic!("test hook: job with seed 13");
        }
    });
    let server = Server::start(Config {
        hook: Some(hook),
        ..config(1, 8)
    });
    let bad = server.submit(squares(1.0), &format!("{QUICK}&seed=13"));
    let s = server.wait_for(&bad, "failed", LONG);
    assert_valid(&schema_validator("job"), &s);
    assert!(s["error"]["title"].is_string());
    assert!(s["error"]["detail"].as_str().unwrap().contains(&bad));
    assert!(!s["error"]["detail"].as_str().unwrap().contains("seed 13"));
    let p = problem(server.get(&format!("/v1/jobs/{bad}/result")), 409);
    assert!(p["detail"].as_str().unwrap().contains("failed"));
    let good = server.submit(squares(1.0), QUICK);
    server.wait_for(&good, "succeeded", LONG);
    assert_eq!(server.get("/healthz").status(), 200);
}

#[test]
fn results_beyond_the_budget_expire_oldest_first() {
    let server = Server::start(Config {
        result_budget_bytes: 1,
        ..config(1, 8)
    });
    let first = server.submit(squares(1.0), QUICK);
    server.wait_for(&first, "succeeded", LONG);
    assert_eq!(
        server.get(&format!("/v1/jobs/{first}/result")).status(),
        200
    );
    // Solved again (not answered from the cache by the first's result).
    let second = server.submit(squares(1.0), &format!("{QUICK}&cache=false"));
    server.wait_for(&second, "succeeded", LONG);
    assert_eq!(server.status(&first)["status"], "expired");
    problem(server.get(&format!("/v1/jobs/{first}/result")), 410);
    assert_eq!(
        server.get(&format!("/v1/jobs/{second}/result")).status(),
        200
    );
}

#[test]
fn deleting_a_finished_job_forgets_it() {
    let server = Server::start(config(1, 8));
    let id = server.submit(squares(1.0), QUICK);
    server.wait_for(&id, "succeeded", LONG);
    assert_eq!(server.delete(&id).status(), 204);
    problem(server.get(&format!("/v1/jobs/{id}")), 404);
    problem(server.get(&format!("/v1/jobs/{id}/result")), 404);
}

#[test]
fn healthz_reports_the_load() {
    let server = Server::start(config(2, 8));
    let r = server.get("/healthz");
    assert_eq!(r.status(), 200);
    assert!(r.headers().contains_key("x-request-id"));
    let h: Value = r.json().unwrap();
    assert_eq!(h["status"], "ok");
    assert_eq!(h["workers"], 2);
}

#[test]
fn shutdown_cancels_running_jobs_and_returns() {
    let server = Server::start(config(1, 8));
    let id = long_job(&server);
    server.wait_for(&id, "running", LONG);
    let service = server.service.clone();
    let start = Instant::now();
    server.stop().unwrap();
    assert!(start.elapsed() < Duration::from_secs(10));
    // The store outlives the listener: the job says why it ended.
    let router = hemibake::service::app(service);
    let rt = tokio::runtime::Runtime::new().unwrap();
    let status: Value = rt.block_on(async {
        use tower::ServiceExt;
        let req = axum::http::Request::get(format!("/v1/jobs/{id}"))
            .body(axum::body::Body::empty())
            .unwrap();
        let r = router.oneshot(req).await.unwrap();
        let bytes = axum::body::to_bytes(r.into_body(), 1 << 20).await.unwrap();
        serde_json::from_slice(&bytes).unwrap()
    });
    assert_eq!(status["status"], "cancelled");
    assert!(status["warnings"]
        .as_array()
        .unwrap()
        .iter()
        .any(|w| w.as_str().unwrap().contains("shut down")));
}

/// The real binary: `hemibake serve` on an ephemeral port, a running job, SIGTERM → the job is
/// cancelled and the process exits 0 within seconds.
#[cfg(unix)]
#[test]
fn the_binary_exits_0_on_sigterm_while_a_job_runs() {
    let mut server = Binary::spawn(&["--workers", "1", "--log-format", "json"]);
    let base = server.base.clone();
    let client = reqwest::blocking::Client::new();
    let r = client
        .post(format!("{base}/v1/jobs?resolution=1024&tolerance=0.000001"))
        .header("content-type", "model/gltf-binary")
        .body(scenes::cornell_box().to_glb())
        .send()
        .unwrap();
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let start = Instant::now();
    while client
        .get(format!("{base}/v1/jobs/{id}"))
        .send()
        .unwrap()
        .json::<Value>()
        .unwrap()["status"]
        != "running"
    {
        assert!(start.elapsed() < LONG);
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = server.terminate(Duration::from_secs(10));
    assert!(status.success(), "{status:?}");
    // The logs are JSON lines: the job's span and its end.
    let logs: Vec<Value> = server
        .all_lines()
        .iter()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert!(logs.iter().any(|l| l["fields"]["message"] == "job finished"
        && l["fields"]["status"] == "cancelled"
        && l["span"]["id"] == id.as_str()));
}

#[test]
fn aggregated_and_safetensors_form_factors_download() {
    let server = Server::start(config(2, 8));
    let cube = scenes::closed_cube(0.5, 1.0).to_glb();
    let id = server.submit(
        cube.clone(),
        "resolution=64&element_size=0.25&aggregate=node",
    );
    let s = server.wait_for(&id, "succeeded", LONG);
    assert_eq!(
        s["params"]["form_factors"], true,
        "aggregate=node implies it"
    );
    let r = server.get(&format!("/v1/jobs/{id}/form-factors"));
    assert_eq!(r.headers()["content-type"], "application/json");
    let doc: Value = r.json().unwrap();
    assert_eq!(doc["aggregate"], "node");
    let names: Vec<&str> = doc["surfaces"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["node"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["x0", "x1", "y0", "y1", "z0", "z1"]);
    for row in doc["matrix"].as_array().unwrap() {
        let sum: f64 = row
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .sum();
        assert!(
            (sum - 1.0).abs() < 1e-9,
            "a closed cube's row sums to {sum}"
        );
    }
    let id = server.submit(
        cube,
        "resolution=64&element_size=0.25&ff_format=safetensors",
    );
    server.wait_for(&id, "succeeded", LONG);
    let r = server.get(&format!("/v1/jobs/{id}/form-factors"));
    assert_eq!(r.headers()["content-type"], "application/octet-stream");
    assert!(r.headers()["content-disposition"]
        .to_str()
        .unwrap()
        .ends_with(".safetensors\""));
    let bytes = r.bytes().unwrap();
    let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
    let mut names = st.names();
    names.sort();
    assert_eq!(names, ["areas", "columns", "row_offsets", "values"]);
}

/// A 260k-triangle level (issue 16): accepted, its progress moves through the stages, and a
/// cancel while its BSP tree is being built frees the one worker for the next job.
#[test]
fn a_dense_level_is_accepted_and_cancel_during_the_bsp_frees_the_worker() {
    let server = Server::start(config(1, 8));
    let level = scenes::hall(16).to_glb();
    let id = server.submit(level.clone(), "quality=medium");
    let mut seen = std::collections::BTreeSet::new();
    let start = Instant::now();
    loop {
        let s = server.status(&id);
        let stage = s["progress"]["stage"].as_str().unwrap().to_string();
        seen.insert(stage.clone());
        if stage == "shooting" {
            break;
        }
        assert!(start.elapsed() < LONG, "stuck at {stage}: {s}");
        std::thread::sleep(Duration::from_millis(5));
    }
    // The tree of 260k triangles takes about a second: polled every 5 ms, it is seen.
    assert!(seen.contains("bsp"), "{seen:?}");
    assert_eq!(server.delete(&id).status(), 204);
    // Again, cancelled while the tree is built (or as soon as the worker takes it).
    let id = server.submit(level, "quality=medium");
    let start = Instant::now();
    while server.status(&id)["progress"]["stage"] != "bsp" {
        assert!(start.elapsed() < LONG, "never reached the BSP build");
        std::thread::sleep(Duration::from_millis(2));
    }
    let cancelled_at = Instant::now();
    assert_eq!(server.delete(&id).status(), 204);
    let next = server.submit(squares(1.0), QUICK);
    server.wait_for(&next, "succeeded", Duration::from_secs(20));
    eprintln!(
        "stages seen {seen:?}; after a cancel in the BSP build the next job finished in {:?}",
        cancelled_at.elapsed()
    );
}

#[test]
fn a_kept_job_relights_to_what_a_fresh_bake_of_the_changed_scene_gives() {
    let server = Server::start(config(2, 8));
    let query = "quality=draft&tolerance=0.000001&keep_transport=true&output=json";
    let parent = server.submit(scenes::cornell_box().to_glb(), query);
    let status = server.wait_for(&parent, "succeeded", LONG);
    assert_eq!(status["params"]["keep_transport"], true);
    assert_eq!(
        status["links"]["relight"],
        format!("/v1/jobs/{parent}/relight")
    );
    let relight = |id: &str, body: &str| {
        server
            .client
            .post(server.url(&format!("/v1/jobs/{id}/relight")))
            .header("content-type", "application/json")
            .body(body.to_string())
            .send()
            .unwrap()
    };
    let r = relight(
        &parent,
        r#"{"materials": {"light": {"emission": [8, 12, 17]}}}"#,
    );
    assert_eq!(r.status(), 202);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let body: Value = r.json().unwrap();
    let child = body["id"].as_str().unwrap().to_string();
    assert_eq!(location, format!("/v1/jobs/{child}"));
    assert_eq!(body["links"]["parent"], format!("/v1/jobs/{parent}"));
    let status = server.wait_for(&child, "succeeded", LONG);
    assert_valid(&schema_validator("job"), &status);
    assert_eq!(status["parent"], parent.as_str());
    // The parent's parameters, output format included.
    assert_eq!(status["params"], server.status(&parent)["params"]);
    let relit: Value = server
        .get(&format!("/v1/jobs/{child}/result"))
        .json()
        .unwrap();
    // The changed scene baked afresh with the same parameters.
    let mut spec = scenes::cornell_box();
    for m in &mut spec.materials {
        if m.name == "light" {
            m.emission = [8.0, 12.0, 17.0];
        }
    }
    let fresh = server.submit(spec.to_glb(), query);
    server.wait_for(&fresh, "succeeded", LONG);
    let fresh: Value = server
        .get(&format!("/v1/jobs/{fresh}/result"))
        .json()
        .unwrap();
    // Within the f32 rounding of the changed file's emissive factors.
    let worst = common::worst_radiosity_difference(&relit, &fresh);
    assert!(worst <= 1e-4, "{worst}");
    let before: Value = server
        .get(&format!("/v1/jobs/{parent}/result"))
        .json()
        .unwrap();
    assert_ne!(relit["radiosity"], before["radiosity"]);
    // A relight of a relight starts from the relit scene, on the same transport.
    let r = relight(&child, r#"{"materials": {"red": {"emission": [1, 0, 0]}}}"#);
    assert_eq!(r.status(), 202);
    // What cannot be relit, and why.
    let r = relight(
        &parent,
        r#"{"materials": {"nothing": {"emission": [1, 1, 1]}}}"#,
    );
    assert_eq!(problem(r, 400)["field"], "materials.nothing");
    let r = relight(
        &parent,
        r#"{"materials": {"light": {"emission": [1, -1, 1]}}}"#,
    );
    assert_eq!(problem(r, 400)["field"], "materials.light.emission[1]");
    let r = relight(&parent, r#"{"lights": {"sun": {"intensity": "NaN"}}}"#);
    assert_eq!(problem(r, 400)["field"], "lights.sun");
    let r = relight(&parent, "not json");
    assert_eq!(problem(r, 400)["field"], "(body)");
    let plain = server.submit(squares(1.0), QUICK);
    server.wait_for(&plain, "succeeded", LONG);
    let p = problem(relight(&plain, "{}"), 409);
    assert!(p["detail"]
        .as_str()
        .unwrap()
        .contains("keep_transport=true"));
    problem(relight("nosuchjob", "{}"), 404);
}

/// One Server-Sent Event: (event, id, data).
type Sse = (String, String, String);

/// Reads job `id`'s event stream to its end (`last` as `Last-Event-ID`, when given).
fn events(server: &Server, id: &str, last: Option<&str>) -> Vec<Sse> {
    let mut request = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/events")));
    if let Some(last) = last {
        request = request.header("last-event-id", last);
    }
    let r = request.send().unwrap();
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "text/event-stream");
    let text = r.text().unwrap();
    text.split("\n\n")
        .filter_map(|block| {
            let field = |name: &str| {
                block
                    .lines()
                    .find_map(|l| l.strip_prefix(&format!("{name}: ")))
                    .map(str::to_string)
            };
            // Comments (keep-alives) carry no event.
            Some((field("event")?, field("id")?, field("data")?))
        })
        .collect()
}

/// The `state` events' states, in order.
fn states(events: &[Sse]) -> Vec<String> {
    events
        .iter()
        .filter(|e| e.0 == "state")
        .map(|e| {
            let data: Value = serde_json::from_str(&e.2).unwrap();
            data["status"].as_str().unwrap().to_string()
        })
        .collect()
}

#[test]
fn the_event_stream_sends_every_state_in_order_and_resumes() {
    let server = Server::start(config(1, 8));
    let id = server.submit(scenes::cornell_box().to_glb(), "quality=medium");
    let all = events(&server, &id, None);
    assert_eq!(states(&all), ["queued", "running", "succeeded"], "{all:?}");
    let ids: Vec<&str> = all.iter().map(|e| e.1.as_str()).collect();
    assert_eq!(ids.first(), Some(&"1"));
    // Progress comes while the job runs (after state 2, before state 3), numbered in order,
    // its shots never going back.
    let progress: Vec<&Sse> = all.iter().filter(|e| e.0 == "progress").collect();
    let mut shots = 0;
    for (k, e) in progress.iter().enumerate() {
        assert_eq!(e.1, format!("2.{}", k + 1));
        let p: Value = serde_json::from_str(&e.2).unwrap();
        let now = p["shots"].as_u64().unwrap();
        assert!(now >= shots && p["unshot_fraction"].is_number() && p["stage"].is_string());
        shots = now;
    }
    // The stream ends with the whole final status.
    let last = all.last().unwrap();
    assert_eq!((last.0.as_str(), last.1.as_str()), ("status", "3.end"));
    let status: Value = serde_json::from_str(&last.2).unwrap();
    assert_valid(&schema_validator("job"), &status);
    assert_eq!(status, server.status(&id));
    let history: Vec<&str> = status["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["status"].as_str().unwrap())
        .collect();
    assert_eq!(history, ["queued", "running", "succeeded"]);
    assert_eq!(status["links"]["events"], format!("/v1/jobs/{id}/events"));
    // Reconnecting after state 1, or after a progress event of state 2: the states after it.
    let resumed = events(&server, &id, Some("1"));
    assert_eq!(states(&resumed), ["running", "succeeded"]);
    assert_eq!(states(&events(&server, &id, Some("2.1"))), ["succeeded"]);
    // After the end: the final status alone.
    let again = events(&server, &id, Some("3.end"));
    assert_eq!(again.len(), 1, "{again:?}");
    assert_eq!(again[0].0, "status");
    // A cancelled job's stream ends with `cancelled`.
    let long = long_job(&server);
    server.wait_for(&long, "running", LONG);
    // The open stream carries the running job's progress; the job is cancelled once it has.
    let (seen, progress_seen) = std::sync::mpsc::channel();
    let reader = {
        let (base, long) = (server.base.clone(), long.clone());
        std::thread::spawn(move || {
            use std::io::BufRead;
            let r = reqwest::blocking::Client::builder()
                .timeout(LONG)
                .build()
                .unwrap()
                .get(format!("{base}/v1/jobs/{long}/events"))
                .send()
                .unwrap();
            let mut lines = Vec::new();
            for line in std::io::BufReader::new(r).lines() {
                let line = line.unwrap();
                if line == "event: progress" {
                    let _ = seen.send(());
                }
                lines.push(line);
            }
            lines.join("\n")
        })
    };
    progress_seen
        .recv_timeout(LONG)
        .expect("a progress event while the job runs");
    assert_eq!(server.delete(&long).status(), 204);
    // The open stream then ends with the cancelled status.
    let text = reader.join().unwrap();
    assert!(text.contains("\"status\":\"cancelled\""), "{text}");
    let streamed = events(&server, &long, None);
    assert_eq!(states(&streamed), ["queued", "running", "cancelled"]);
    // Errors: an id the stream never sends, an unknown job.
    let r = server
        .client
        .get(server.url(&format!("/v1/jobs/{id}/events")))
        .header("last-event-id", "x.1")
        .send()
        .unwrap();
    let p = problem(r, 400);
    assert!(
        p["detail"].as_str().unwrap().contains("Last-Event-ID"),
        "{p}"
    );
    problem(server.get("/v1/jobs/nope/events"), 404);
}

/// The mean sRGB colour of a PNG's pixels in the box `[x0, x1) × [y0, y1)` (fractions of
/// its width and height), and its size.
fn png_mean(png: &[u8], x: [f64; 2], y: [f64; 2]) -> ([f64; 3], (u32, u32)) {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(png));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    let (w, h) = (info.width as usize, info.height as usize);
    let (mut sum, mut n) = ([0.0; 3], 0.0);
    for py in (y[0] * h as f64) as usize..(y[1] * h as f64) as usize {
        for px in (x[0] * w as f64) as usize..(x[1] * w as f64) as usize {
            for c in 0..3 {
                sum[c] += buf[(py * w + px) * 3 + c] as f64;
            }
            n += 1.0;
        }
    }
    (sum.map(|s| s / n), (info.width, info.height))
}

#[test]
fn the_preview_shows_the_cornell_box_red_on_the_left_and_green_on_the_right() {
    let server = Server::start(config(2, 8));
    let id = server.submit(scenes::cornell_box().to_glb(), "quality=draft");
    server.wait_for(&id, "succeeded", LONG);
    let r = server.get(&format!("/v1/jobs/{id}/preview.png?width=160&height=120"));
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "image/png");
    let png = r.bytes().unwrap();
    // No camera in the scene: framed through its open front, the red wall on the left and
    // the green on the right (each a band of the box's sides at mid height).
    let (left, size) = png_mean(&png, [0.27, 0.31], [0.4, 0.6]);
    let (right, _) = png_mean(&png, [0.69, 0.73], [0.4, 0.6]);
    assert_eq!(size, (160, 120));
    assert!(
        left[0] > 2.0 * left[1] && left[0] > 2.0 * left[2],
        "left {left:?}"
    );
    // (Green in sRGB: the wall's reflectance is 0.14, 0.45, 0.09 in linear light.)
    assert!(
        right[1] > 1.3 * right[0] && right[1] > 2.0 * right[2],
        "right {right:?}"
    );
    // A glTF camera inside the box looking at the red wall (+x): the whole view is red.
    let mut doc: Value = serde_json::from_slice(&scenes::cornell_box().to_gltf()).unwrap();
    doc["cameras"] = json!([{"type": "perspective", "perspective": {"yfov": 0.5, "znear": 0.01}}]);
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let nodes = doc["nodes"].as_array_mut().unwrap();
    // Above the short block, in front of the tall one.
    nodes.push(json!({"camera": 0, "translation": [0.1, 0.4, 0.1], "rotation": [0, -s, 0, s]}));
    let camera_node = nodes.len() - 1;
    let scene = doc["scene"].as_u64().unwrap_or(0) as usize;
    doc["scenes"][scene]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(camera_node));
    let r = server.post(
        serde_json::to_vec(&doc).unwrap(),
        "model/gltf+json",
        "quality=draft",
    );
    assert_eq!(r.status(), 202);
    let with_camera = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    server.wait_for(&with_camera, "succeeded", LONG);
    let get = |query: &str| server.get(&format!("/v1/jobs/{with_camera}/preview.png?{query}"));
    let (seen, _) = png_mean(
        &get("width=64&height=64").bytes().unwrap(),
        [0.2, 0.8],
        [0.2, 0.8],
    );
    assert!(
        seen[0] > 2.0 * seen[1] && seen[0] > 2.0 * seen[2],
        "camera 0 {seen:?}"
    );
    // camera=0 is the same view; camera=framed the framed one, with green in it again.
    assert_eq!(
        get("width=64&height=64&camera=0").bytes().unwrap(),
        get("width=64&height=64").bytes().unwrap()
    );
    let (framed_right, _) = png_mean(
        &get("camera=framed&width=160&height=120").bytes().unwrap(),
        [0.69, 0.73],
        [0.4, 0.6],
    );
    assert!(
        framed_right[1] > 1.3 * framed_right[0],
        "framed {framed_right:?}"
    );
    // Errors: sizes and cameras out of range name the parameter; before the job succeeds,
    // and for a JSON result, a 409; an unknown job a 404.
    for (query, name) in [
        ("width=0", "width"),
        ("height=5000", "height"),
        ("width=4096&height=4096", "width"),
        ("camera=1", "camera"),
        ("camera=left", "camera"),
    ] {
        let p = problem(get(query), 400);
        assert_eq!(p["parameter"], name, "{query}: {p}");
    }
    // The camera each preview is drawn from, as JSON (the web page's 3-D view starts there).
    let camera = |job: &str, query: &str| -> Value {
        let r = server.get(&format!("/v1/jobs/{job}/camera?{query}"));
        assert_eq!(r.status(), 200);
        r.json().unwrap()
    };
    let vec = |v: &Value| DVec3::from_array([0, 1, 2].map(|k| v[k].as_f64().unwrap()));
    let own = camera(&with_camera, "");
    assert_eq!(own["gltf_camera"], 0, "{own}");
    assert!(
        close(vec(&own["camera"]["eye"]), DVec3::new(0.1, 0.4, 0.1), 1e-6),
        "{own}"
    );
    assert!(
        close(vec(&own["camera"]["forward"]), DVec3::X, 1e-6),
        "{own}"
    );
    assert!((own["camera"]["yfov"].as_f64().unwrap() - 0.5).abs() < 1e-9);
    assert_eq!(camera(&with_camera, "camera=0"), own);
    for framing in [camera(&id, ""), camera(&with_camera, "camera=framed")] {
        assert!(framing["gltf_camera"].is_null(), "{framing}");
        // The framed eye is outside the sphere around the box, looking at its centre.
        let (eye, centre) = (vec(&framing["camera"]["eye"]), vec(&framing["centre"]));
        let radius = framing["radius"].as_f64().unwrap();
        assert!(
            radius > 0.0 && (eye - centre).length() > radius,
            "{framing}"
        );
        let forward = vec(&framing["camera"]["forward"]);
        assert!(
            close((centre - eye).normalize(), forward, 1e-9),
            "{framing}"
        );
    }
    let p = problem(
        server.get(&format!("/v1/jobs/{with_camera}/camera?camera=1")),
        400,
    );
    assert_eq!(p["parameter"], "camera");
    let long = long_job(&server);
    problem(server.get(&format!("/v1/jobs/{long}/preview.png")), 409);
    problem(server.get(&format!("/v1/jobs/{long}/camera")), 409);
    assert_eq!(server.delete(&long).status(), 204);
    let json_job = server.submit(squares(1.0), &format!("{QUICK}&output=json"));
    server.wait_for(&json_job, "succeeded", LONG);
    let p = problem(server.get(&format!("/v1/jobs/{json_job}/preview.png")), 409);
    assert!(p["detail"].as_str().unwrap().contains("output=gltf"), "{p}");
    problem(server.get(&format!("/v1/jobs/{json_job}/camera")), 409);
    problem(server.get("/v1/jobs/nope/preview.png"), 404);
}
