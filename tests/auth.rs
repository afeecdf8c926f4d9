//! Who may talk to the server: a real `hemibake serve` process refuses to start where other
//! machines could reach it without a token, and with a token (`--require-token` on
//! 127.0.0.1) answers `401` problem+json to a request without it or with a wrong one.
#![cfg(feature = "server")]

mod common;

use std::process::Command;
use std::time::Duration;

use common::binary::Binary;
use hemibake::scenes;
use reqwest::blocking::{Client, RequestBuilder};
use serde_json::Value;

const TOKEN: &str = "a-test-token-9f8e7d";

fn client() -> Client {
    Client::builder()
        .timeout(Duration::from_secs(30))
        .build()
        .unwrap()
}

fn unauthorized(r: RequestBuilder) -> Value {
    let r = r.send().unwrap();
    assert_eq!(r.status(), 401);
    assert_eq!(r.headers()["www-authenticate"], "Bearer realm=\"hemibake\"");
    assert_eq!(r.headers()["content-type"], "application/problem+json");
    let body: Value = r.json().unwrap();
    assert_eq!(body["type"], "urn:hemibake:problem:unauthorized");
    assert_eq!(body["status"], 401);
    assert!(!body.to_string().contains(TOKEN));
    body
}

#[test]
fn a_server_other_machines_could_reach_does_not_start_without_a_token() {
    for args in [
        &["--addr", "0.0.0.0:0"][..],
        &["--addr", "[::]:0"][..],
        &["--addr", "127.0.0.1:0", "--require-token"][..],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .arg("serve")
            .args(args)
            .args(["--store", "memory"])
            .env_remove("HEMIBAKE_TOKEN")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("without a token"), "{stderr}");
        assert!(!stderr.contains("listening"), "{stderr}");
    }
    // An empty token file is no token.
    let empty = std::env::temp_dir().join(format!("hemibake-empty-token-{}", std::process::id()));
    std::fs::write(&empty, "\n").unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_hemibake"))
        .args([
            "serve",
            "--addr",
            "127.0.0.1:0",
            "--store",
            "memory",
            "--require-token",
        ])
        .arg("--token-file")
        .arg(&empty)
        .output()
        .unwrap();
    assert_ne!(out.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&out.stderr).contains("the token is empty"));
    let _ = std::fs::remove_file(&empty);
}

#[test]
fn with_require_token_every_request_needs_the_token() {
    let file = std::env::temp_dir().join(format!("hemibake-token-{}", std::process::id()));
    std::fs::write(&file, format!("{TOKEN}\n")).unwrap();
    let server = Binary::spawn(&[
        "--workers",
        "1",
        "--require-token",
        "--token-file",
        file.to_str().unwrap(),
    ]);
    let c = client();
    let glb = scenes::parallel_squares(1.0).to_glb();
    let post = |c: &Client| {
        c.post(server.url("/v1/jobs?resolution=32&element_size=0.25"))
            .header("content-type", "model/gltf-binary")
            .body(glb.clone())
    };
    // Without it, with another, with another scheme: 401, and nothing is queued.
    let body = unauthorized(post(&c));
    assert!(body["detail"]
        .as_str()
        .unwrap()
        .contains("Authorization: Bearer"));
    unauthorized(post(&c).bearer_auth("a-test-token-9f8e7"));
    unauthorized(post(&c).bearer_auth(format!("{TOKEN}x")));
    unauthorized(post(&c).basic_auth("user", Some(TOKEN)));
    unauthorized(c.get(server.url("/v1/jobs")));
    unauthorized(c.get(server.url("/v1/jobs/0123/result")));
    unauthorized(c.delete(server.url("/v1/jobs/0123")));
    unauthorized(c.get(server.url("/no/such/path")));
    // Liveness and the page's own files are open.
    assert_eq!(c.get(server.url("/healthz")).send().unwrap().status(), 200);
    assert_eq!(c.get(server.url("/")).send().unwrap().status(), 200);
    assert_eq!(
        c.get(server.url("/ui/app.js")).send().unwrap().status(),
        200
    );

    // With it, the whole round trip.
    let r = post(&c).bearer_auth(TOKEN).send().unwrap();
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    let jobs: Value = c
        .get(server.url("/v1/jobs"))
        .bearer_auth(TOKEN)
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(
        jobs.as_array().unwrap().len(),
        1,
        "the refused posts queued nothing"
    );
    let start = std::time::Instant::now();
    loop {
        let s: Value = c
            .get(server.url(&format!("/v1/jobs/{id}")))
            .header("authorization", format!("bearer  {TOKEN} "))
            .send()
            .unwrap()
            .json()
            .unwrap();
        if s["status"] == "succeeded" {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{s}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let r = c
        .get(server.url(&format!("/v1/jobs/{id}/result")))
        .bearer_auth(TOKEN)
        .send()
        .unwrap();
    assert_eq!(r.status(), 200);
    let _ = std::fs::remove_file(&file);
}

#[test]
fn the_token_may_come_from_the_environment() {
    let server = Binary::spawn_with(&["--require-token"], &[("HEMIBAKE_TOKEN", TOKEN)]);
    let c = client();
    unauthorized(c.get(server.url("/v1/jobs")));
    let r = c
        .get(server.url("/v1/jobs"))
        .bearer_auth(TOKEN)
        .send()
        .unwrap();
    assert_eq!(r.status(), 200);
}
