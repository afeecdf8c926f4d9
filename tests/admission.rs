//! No request can take the service down (issue 13): sizes that would mesh without end are
//! refused before meshing, in the CLI and over HTTP alike; every job is held against the
//! server's memory budget by its estimate; and the real process, flooded with oversized
//! submissions at once, stays within its budget and alive.

mod common;

use std::time::Duration;

use common::binary::Binary;
use hemibake::scenes::{self, Facing, SceneSpec};
use serde_json::Value;

fn client() -> reqwest::blocking::Client {
    reqwest::blocking::Client::builder()
        .timeout(Duration::from_secs(120))
        .build()
        .unwrap()
}

fn post(base: &str, glb: Vec<u8>, query: &str) -> (u16, Value, Option<String>) {
    let r = client()
        .post(format!("{base}/v1/jobs?{query}"))
        .header("content-type", "model/gltf-binary")
        .body(glb)
        .send()
        .unwrap();
    let status = r.status().as_u16();
    let retry = r
        .headers()
        .get("retry-after")
        .map(|v| v.to_str().unwrap().to_string());
    (status, r.json().unwrap_or(Value::Null), retry)
}

fn health(server: &Binary) -> Value {
    let r = client().get(server.url("/healthz")).send().unwrap();
    assert_eq!(r.status(), 200);
    r.json().unwrap()
}

/// A k × k grid of unit quads (2k² triangles) lit by a small panel: an upload whose
/// triangles, not its sizes, make it large.
fn grid(k: usize) -> Vec<u8> {
    let mut s = SceneSpec::default();
    let white = s.material("white", [0.5; 3], [0.0; 3]);
    let lamp = s.material("lamp", [0.0; 3], [10.0; 3]);
    let mut positions = Vec::with_capacity((k + 1) * (k + 1));
    for j in 0..=k {
        for i in 0..=k {
            positions.push([i as f64, 0.0, j as f64]);
        }
    }
    let mut indices = Vec::with_capacity(6 * k * k);
    let at = |i: usize, j: usize| (j * (k + 1) + i) as u32;
    for j in 0..k {
        for i in 0..k {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            indices.extend([a, c, b, a, d, c]);
        }
    }
    s.triangles("floor", positions, indices, white);
    let (h, m) = (k as f64, k as f64 / 2.0);
    s.quads(
        "lamp",
        &[[
            [m - 1.0, h, m - 1.0],
            [m + 1.0, h, m - 1.0],
            [m + 1.0, h, m + 1.0],
            [m - 1.0, h, m + 1.0],
        ]],
        lamp,
        Facing::Toward([m, 0.0, m]),
    );
    s.to_glb()
}

#[test]
fn the_cli_refuses_absurd_sizes_before_meshing() {
    let dir = std::env::temp_dir().join(format!("hemibake-admission-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("cornell.glb");
    std::fs::write(&input, scenes::cornell_box().to_glb()).unwrap();
    for (flags, name) in [
        (&["--patch-size", "5e-324"][..], "patch_size"),
        (&["--element-size", "1e-300"][..], "element_size"),
        (
            &["--element-size", "1e-300", "--patch-size", "1e-300"][..],
            "patch_size",
        ),
        (&["--element-size", "0.0005"][..], "element_size"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .arg("bake")
            .arg(&input)
            .arg("-o")
            .arg(dir.join("out.glb"))
            .args(flags)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{flags:?}: {err}");
        assert!(
            err.starts_with(&format!("hemibake: {name} = ")),
            "{flags:?}: {err}"
        );
        assert!(!dir.join("out.glb").exists());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn absurd_sizes_are_a_400_naming_the_parameter_and_the_server_lives() {
    let server = Binary::spawn(&["--workers", "1"]);
    let cornell = scenes::cornell_box().to_glb();
    for (query, name, words) in [
        (
            "patch_size=5e-324",
            "patch_size",
            "is smaller than element_size",
        ),
        (
            "element_size=1e-300",
            "element_size",
            "more than the limit of 4000000",
        ),
        (
            "element_size=1e-300&patch_size=0",
            "element_size",
            "more than the limit",
        ),
        (
            "element_size=0.0005",
            "element_size",
            "would make about 5.2",
        ),
    ] {
        let (status, p, _) = post(&server.base, cornell.clone(), query);
        assert_eq!(status, 400, "{query}: {p}");
        assert_eq!(p["parameter"], name, "{query}: {p}");
        assert!(
            p["detail"].as_str().unwrap().contains(words),
            "{query}: {p}"
        );
    }
    let health = health(&server);
    assert_eq!(health["status"], "ok");
    assert_eq!(health["memory"]["reserved_bytes"], 0);
}

/// The estimate a job is admitted on covers what its run measures, and is not wildly above
/// it (a budget full of overestimates would refuse what the machine could run).
#[test]
fn a_jobs_status_reports_its_estimated_and_measured_peak_memory() {
    let server = Binary::spawn(&["--workers", "1"]);
    for query in [
        "element_size=0.03&resolution=128",
        "element_size=0.05&resolution=1024&method=zbuffer&max_shots=20",
        "element_size=0.1&resolution=64&form_factors=true",
    ] {
        let (status, body, _) = post(&server.base, scenes::cornell_box().to_glb(), query);
        assert_eq!(status, 202, "{body}");
        let url = server.url(&format!("/v1/jobs/{}", body["id"].as_str().unwrap()));
        let job = loop {
            let s: Value = client().get(&url).send().unwrap().json().unwrap();
            if s["status"] != "queued" && s["status"] != "running" {
                break s;
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        assert_eq!(job["status"], "succeeded", "{job}");
        let m = &job["memory"];
        let (estimated, input, peak) = (
            m["estimated_bytes"].as_u64().unwrap(),
            m["input_bytes"].as_u64().unwrap(),
            m["peak_bytes"].as_u64().unwrap(),
        );
        eprintln!("{query}: estimated {estimated}, input {input}, measured peak {peak}");
        assert!(input > 0 && input < peak, "{m}");
        assert!(
            peak <= estimated,
            "{query}: the estimate must cover the run: {m}"
        );
        assert!(
            estimated <= 8 * peak,
            "{query}: the estimate is far off: {m}"
        );
    }
}

/// Twenty oversized submissions at once — large uploads, meshes too fine for the budget,
/// hemicubes of hundreds of MiB — against a 640 MiB budget: each gets a 202, a 400 or a 429
/// with Retry-After, the process's peak resident memory grows by no more than the budget, and
/// it answers afterwards: a job that fits the budget, submitted again once the burst's jobs
/// are cancelled, is accepted (retried as its 429s say). Whether one of the burst's own
/// fitting jobs is accepted depends on the order the server takes them in: five large
/// uploads may each hold the budget for their import while the fitting ones arrive.
#[test]
fn twenty_concurrent_oversized_submissions_stay_within_the_budget() {
    const BUDGET_MB: u64 = 640;
    let budget = BUDGET_MB.to_string();
    let server = Binary::spawn(&["--workers", "1", "--memory-budget-mb", &budget]);
    let baseline = server.proc_bytes("VmRSS");
    let big = grid(500);
    let cornell = scenes::cornell_box().to_glb();
    let requests: Vec<(Vec<u8>, &str)> = (0..20)
        .map(|i| match i % 4 {
            0 => (big.clone(), "resolution=64"),
            1 => (cornell.clone(), "element_size=0.004"),
            2 => (cornell.clone(), "element_size=0.012&resolution=64"),
            _ => (
                cornell.clone(),
                "method=zbuffer&resolution=4096&element_size=0.1",
            ),
        })
        .collect();
    let base = server.base.clone();
    let answers: Vec<(u16, Value, Option<String>)> = std::thread::scope(|s| {
        let handles: Vec<_> = requests
            .into_iter()
            .map(|(body, query)| {
                let base = base.clone();
                s.spawn(move || post(&base, body, query))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let mut counts = std::collections::BTreeMap::new();
    for (status, body, retry) in &answers {
        *counts.entry(*status).or_insert(0) += 1;
        match status {
            202 => assert_eq!(body["status"], "queued"),
            400 => assert!(body["parameter"].is_string(), "{body}"),
            429 => {
                assert_eq!(body["type"], "urn:hemibake:problem:busy", "{body}");
                assert!(retry.is_some(), "429 without Retry-After: {body}");
            }
            _ => panic!("unexpected {status}: {body}"),
        }
    }
    eprintln!("answers by status: {counts:?}");
    for (status, body, _) in &answers {
        eprintln!("{status}: {}", body["detail"]);
    }
    // The sizes alone refuse these, whatever the order.
    assert!(counts.contains_key(&400));
    assert!(counts.contains_key(&202) || counts.contains_key(&429));
    // Let the accepted jobs run a while, then measure and cancel them.
    std::thread::sleep(Duration::from_secs(3));
    let peak = server.proc_bytes("VmHWM");
    eprintln!(
        "baseline RSS {} MiB, peak RSS {} MiB, budget {BUDGET_MB} MiB",
        baseline >> 20,
        peak >> 20
    );
    assert!(
        peak - baseline <= BUDGET_MB << 20,
        "peak RSS grew by {} MiB, past the budget of {BUDGET_MB} MiB",
        (peak - baseline) >> 20
    );
    for (status, body, _) in &answers {
        if *status == 202 {
            let id = body["id"].as_str().unwrap();
            let r = client()
                .delete(server.url(&format!("/v1/jobs/{id}")))
                .send()
                .unwrap();
            assert_eq!(r.status(), 204);
        }
    }
    // With the burst gone, a job that fits is accepted: at once, or after the 429s' retries.
    let fits = "method=zbuffer&resolution=4096&element_size=0.1";
    let deadline = std::time::Instant::now() + Duration::from_secs(60);
    let id = loop {
        let (status, body, retry) = post(&server.base, cornell.clone(), fits);
        match status {
            202 => break body["id"].as_str().unwrap().to_string(),
            429 if std::time::Instant::now() < deadline => {
                let wait: u64 = retry.and_then(|r| r.parse().ok()).unwrap_or(1);
                std::thread::sleep(Duration::from_secs(wait.clamp(1, 5)));
            }
            _ => panic!("a job within the budget got {status}: {body}"),
        }
    };
    let r = client()
        .delete(server.url(&format!("/v1/jobs/{id}")))
        .send()
        .unwrap();
    assert_eq!(r.status(), 204);
    let health = health(&server);
    assert_eq!(health["status"], "ok");
}
