//! The result cache: a submission whose key (scene bytes, effective parameters, solver
//! version) matches a succeeded job's is answered at once by that job's result, on the
//! same server and after a restart on the same store; anything else is solved.
#![cfg(feature = "server")]

mod common;

use std::path::{Path, PathBuf};
use std::time::Duration;

use common::server::{problem, Server};
use hemibake::scenes;
use hemibake::service::{Config, StoreConfig};
use reqwest::blocking::Response;
use serde_json::Value;

const QUICK: &str = "resolution=32&element_size=0.25&patch_size=0.5";
const WAIT: Duration = Duration::from_secs(60);

fn data_dir(test: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hemibake-cache-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn stored(dir: &Path, version: &str) -> Server {
    Server::start(Config {
        workers: 1,
        store: StoreConfig::Sqlite(dir.to_path_buf()),
        solver_version: version.to_string(),
        ..Config::default()
    })
}

/// POSTs and returns (X-Cache, body).
fn post(server: &Server, glb: &[u8], query: &str) -> (String, Value) {
    let r: Response = server.post(glb.to_vec(), "model/gltf-binary", query);
    assert_eq!(r.status(), 202, "{query}");
    let cache = r.headers()["x-cache"].to_str().unwrap().to_string();
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let body: Value = r.json().unwrap();
    assert_eq!(
        location,
        format!("/v1/jobs/{}", body["id"].as_str().unwrap())
    );
    (cache, body)
}

fn result(server: &Server, id: &str) -> Vec<u8> {
    let r = server.get(&format!("/v1/jobs/{id}/result"));
    assert_eq!(r.status(), 200);
    r.bytes().unwrap().to_vec()
}

/// Submits, expecting a solve; waits for it; returns its id.
fn solved(server: &Server, glb: &[u8], query: &str) -> String {
    let (cache, body) = post(server, glb, query);
    assert_eq!(
        (cache.as_str(), &body["status"]),
        ("miss", &Value::from("queued")),
        "{query}"
    );
    let id = body["id"].as_str().unwrap().to_string();
    let s = server.wait_for(&id, "succeeded", WAIT);
    assert_eq!(s["cached"], false);
    id
}

/// Submits, expecting a hit on `source`; returns its id.
fn hit(server: &Server, glb: &[u8], query: &str, source: &str) -> String {
    let (cache, body) = post(server, glb, query);
    assert_eq!(cache, "hit", "{query}");
    assert_eq!(
        (&body["status"], &body["cached"]),
        (&Value::from("succeeded"), &Value::from(true))
    );
    let id = body["id"].as_str().unwrap().to_string();
    assert_ne!(id, source);
    let s = server.status(&id);
    assert_eq!(s["status"], "succeeded");
    assert_eq!(
        (&s["cached"], &s["cached_from"]),
        (&Value::from(true), &Value::from(source))
    );
    common::assert_valid(&common::schema_validator("job"), &s);
    assert_eq!(result(server, &id), result(server, source));
    id
}

#[test]
fn an_identical_submission_is_answered_from_the_cache_and_any_change_is_solved() {
    let dir = data_dir("same");
    let server = stored(&dir, "v1");
    let glb = scenes::parallel_squares(1.0).to_glb();
    let first = solved(&server, &glb, QUICK);
    hit(&server, &glb, QUICK, &first);
    // The effective parameters decide: the same values spelt out, or in another order, hit.
    hit(&server, &glb, &format!("method=bitbuffer&{QUICK}"), &first);
    hit(
        &server,
        &glb,
        "patch_size=0.5&element_size=0.25&resolution=32",
        &first,
    );
    // Any parameter changed is a miss.
    solved(
        &server,
        &glb,
        &QUICK.replace("resolution=32", "resolution=34"),
    );
    for changed in ["tolerance=0.01", "output=json", "seed=2", "samples=4"] {
        solved(&server, &glb, &format!("{QUICK}&{changed}"));
    }
    // Any byte of the scene changed is a miss: here one byte of the JSON chunk's padding
    // space (the scene itself is the same).
    let mut touched = glb.clone();
    let json = common::glb_chunks(&glb).0;
    let pad = json.iter().rposition(|&b| b == b'}').unwrap() + 1;
    if pad < json.len() {
        touched[20 + pad] = b'\n';
    } else {
        // No padding: another scene instead.
        touched = scenes::parallel_squares(1.001).to_glb();
    }
    assert_ne!(touched, glb);
    solved(&server, &touched, QUICK);
    // cache=false solves again even when a result is there.
    solved(&server, &glb, &format!("{QUICK}&cache=false"));
    let body = problem(
        server.post(glb.clone(), "model/gltf-binary", "cache=maybe"),
        400,
    );
    assert_eq!(body["parameter"], "cache");
    let body = problem(
        server.post(glb.clone(), "model/gltf-binary", "cache=true&cache=false"),
        400,
    );
    assert_eq!(body["parameter"], "cache");
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_cache_outlives_a_restart_but_not_a_new_solver_version() {
    let dir = data_dir("restart");
    let glb = scenes::parallel_squares(1.0).to_glb();
    let first = {
        let server = stored(&dir, "v1");
        let first = solved(&server, &glb, QUICK);
        server.stop().unwrap();
        first
    };
    {
        let server = stored(&dir, "v1");
        hit(&server, &glb, QUICK, &first);
        server.stop().unwrap();
    }
    let server = stored(&dir, "v2");
    let again = solved(&server, &glb, QUICK);
    // Solved again by the new version, and then that result answers.
    hit(&server, &glb, QUICK, &again);
    drop(server);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_result_that_expired_or_was_deleted_answers_nothing() {
    let server = Server::start(Config {
        workers: 1,
        ..Config::default()
    });
    let glb = scenes::parallel_squares(1.0).to_glb();
    let first = solved(&server, &glb, QUICK);
    let copy = hit(&server, &glb, QUICK, &first);
    assert_eq!(server.delete(&first).status(), 204);
    // The copy has its own result, and answers in its turn (naming the solve that made it).
    let (cache, body) = post(&server, &glb, QUICK);
    assert_eq!(cache, "hit");
    let s = server.status(body["id"].as_str().unwrap());
    assert_eq!(s["cached_from"].as_str(), Some(first.as_str()));
    assert_eq!(
        result(&server, body["id"].as_str().unwrap()),
        result(&server, &copy)
    );
    let all: Vec<Value> = server.get("/v1/jobs").json().unwrap();
    for s in all {
        assert_eq!(server.delete(s["id"].as_str().unwrap()).status(), 204);
    }
    solved(&server, &glb, QUICK);
}
