//! The durable job store, with real `hemibake serve` processes on one store (an SQLite data
//! directory, and a PostgreSQL database when `HEMIBAKE_TEST_POSTGRES` names a server): a
//! server killed with SIGKILL (during a solve, with jobs queued behind it, and in the middle
//! of uploads) and started again keeps every job it answered with a 202, solves each exactly
//! once to the result an uninterrupted run gives, and serves the results it had finished.
#![cfg(feature = "server")]

mod common;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use common::binary::Binary;
use hemibake::scenes;
use reqwest::blocking::Client;
use serde_json::Value;

/// A few seconds of solving on one worker: long enough to be killed while it runs.
const LONG: &str = "resolution=256&element_size=0.04&tolerance=0.0002&batch=1";
/// Milliseconds.
const QUICK: &str = "resolution=32&element_size=0.25&patch_size=0.5";

/// Where a test's jobs are kept.
enum Place {
    Dir(PathBuf),
    Db(String),
}

impl Place {
    fn sqlite(test: &str) -> Place {
        let dir =
            std::env::temp_dir().join(format!("hemibake-store-{}-{test}", std::process::id()));
        Place::Dir(dir)
    }

    /// A fresh database, or `None` (and a note) without a test server.
    fn postgres(test: &str) -> Option<Place> {
        let db = hemibake::service::test_database(test).map(Place::Db);
        if db.is_none() {
            eprintln!("skipped: {test} on PostgreSQL (set HEMIBAKE_TEST_POSTGRES to a server URL)");
        }
        db
    }

    fn args(&self) -> [&str; 2] {
        match self {
            Place::Dir(dir) => ["--data-dir", dir.to_str().unwrap()],
            Place::Db(url) => ["--store", url.as_str()],
        }
    }

    fn config(&self) -> hemibake::service::StoreConfig {
        use hemibake::service::StoreConfig;
        match self {
            Place::Dir(dir) => StoreConfig::Sqlite(dir.clone()),
            Place::Db(url) => StoreConfig::Postgres(url.clone()),
        }
    }
}

impl Drop for Place {
    fn drop(&mut self) {
        match self {
            Place::Dir(dir) => {
                let _ = std::fs::remove_dir_all(dir);
            }
            Place::Db(url) => hemibake::service::drop_test_database(url),
        }
    }
}

fn client() -> Client {
    Client::builder()
        .timeout(Duration::from_secs(60))
        .build()
        .unwrap()
}

fn stored(place: &Place) -> Binary {
    let [flag, value] = place.args();
    Binary::spawn(&["--workers", "1", flag, value])
}

fn submit(c: &Client, server: &Binary, glb: &[u8], query: &str) -> String {
    let r = c
        .post(server.url(&format!("/v1/jobs?{query}")))
        .header("content-type", "model/gltf-binary")
        .body(glb.to_vec())
        .send()
        .unwrap();
    assert_eq!(r.status(), 202);
    r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string()
}

fn status(c: &Client, server: &Binary, id: &str) -> Value {
    let r = c.get(server.url(&format!("/v1/jobs/{id}"))).send().unwrap();
    assert_eq!(r.status(), 200, "job {id}");
    r.json().unwrap()
}

fn wait_for(c: &Client, server: &Binary, id: &str, what: impl Fn(&Value) -> bool) -> Value {
    let start = Instant::now();
    loop {
        let s = status(c, server, id);
        if what(&s) {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "job {id} stuck: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn succeeded(c: &Client, server: &Binary, id: &str) -> Value {
    let s = wait_for(c, server, id, |s| {
        s["status"] != "queued" && s["status"] != "running"
    });
    assert_eq!(s["status"], "succeeded", "{s}");
    s
}

/// The baked geometry and colours of a result (the GLB's binary chunk): what must be
/// identical between runs (the JSON chunk also holds the run's timings).
fn baked(c: &Client, server: &Binary, id: &str) -> Vec<u8> {
    let r = c
        .get(server.url(&format!("/v1/jobs/{id}/result")))
        .send()
        .unwrap();
    assert_eq!(r.status(), 200, "result of {id}");
    common::glb_chunks(&r.bytes().unwrap()).1.to_vec()
}

fn states(s: &Value) -> Vec<String> {
    s["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["status"].as_str().unwrap().to_string())
        .collect()
}

/// What the same jobs give on a server that is never interrupted (kept in memory).
fn uninterrupted(jobs: &[(&[u8], &str)]) -> Vec<Vec<u8>> {
    let server = Binary::spawn(&["--workers", "1"]);
    let c = client();
    let ids: Vec<String> = jobs
        .iter()
        .map(|(glb, q)| submit(&c, &server, glb, q))
        .collect();
    ids.iter()
        .map(|id| {
            succeeded(&c, &server, id);
            baked(&c, &server, id)
        })
        .collect()
}

#[test]
fn a_killed_server_keeps_its_results_and_solves_every_accepted_job_again_exactly_once() {
    killed_mid_solve(&Place::sqlite("kill"));
}

#[test]
fn a_killed_server_on_postgres_keeps_its_results_and_solves_every_job_again_exactly_once() {
    if let Some(db) = Place::postgres("kill") {
        killed_mid_solve(&db);
    }
}

fn killed_mid_solve(place: &Place) {
    let c = client();
    let cornell = scenes::cornell_box().to_glb();
    let squares = scenes::parallel_squares(1.0).to_glb();
    // The third is the first again, solved again (cache=false): it must queue behind the second.
    let again = format!("{QUICK}&cache=false");
    let reference = uninterrupted(&[(&squares, QUICK), (&cornell, LONG), (&squares, &again)]);

    let mut first = stored(place);
    let done = submit(&c, &first, &squares, QUICK);
    succeeded(&c, &first, &done);
    assert_eq!(baked(&c, &first, &done), reference[0]);
    let long = submit(&c, &first, &cornell, LONG);
    let queued = submit(&c, &first, &squares, &again);
    wait_for(&c, &first, &long, |s| {
        s["status"] == "running" && s["progress"]["shots"].as_u64() > Some(0)
    });
    assert_eq!(status(&c, &first, &queued)["status"], "queued");
    first.child.kill().unwrap();
    first.child.wait().unwrap();

    let second = stored(place);
    // The finished job and its result are there, as they were.
    let s = status(&c, &second, &done);
    assert_eq!(s["status"], "succeeded");
    assert_eq!(baked(&c, &second, &done), reference[0]);
    // The one that was running runs again from the start, and the queued one after it.
    let s = succeeded(&c, &second, &long);
    assert_eq!(
        states(&s),
        [
            "queued",
            "running",
            "interrupted",
            "queued",
            "running",
            "succeeded"
        ],
        "{s}"
    );
    assert_eq!(baked(&c, &second, &long), reference[1]);
    let s = succeeded(&c, &second, &queued);
    assert_eq!(states(&s), ["queued", "running", "succeeded"]);
    assert_eq!(baked(&c, &second, &queued), reference[2]);
    // The event stream replays the whole history, the interruption included.
    let events = c
        .get(second.url(&format!("/v1/jobs/{long}/events")))
        .send()
        .unwrap()
        .text()
        .unwrap();
    assert!(events.contains("\"status\":\"interrupted\""), "{events}");
    drop(second);

    // A third start finds the same, with nothing run twice.
    let third = stored(place);
    let all: Vec<Value> = c.get(third.url("/v1/jobs")).send().unwrap().json().unwrap();
    let ids: Vec<&str> = all.iter().map(|s| s["id"].as_str().unwrap()).collect();
    assert_eq!(ids, [done.as_str(), long.as_str(), queued.as_str()]);
    for s in &all {
        let n = states(s).iter().filter(|x| *x == "succeeded").count();
        assert_eq!((s["status"].as_str(), n), (Some("succeeded"), 1), "{s}");
    }
    assert_eq!(baked(&c, &third, &long), reference[1]);
}

#[test]
fn a_server_killed_during_uploads_loses_none_it_answered() {
    killed_during_uploads(&Place::sqlite("uploads"));
}

#[test]
fn a_server_on_postgres_killed_during_uploads_loses_none_it_answered() {
    if let Some(db) = Place::postgres("uploads") {
        killed_during_uploads(&db);
    }
}

fn killed_during_uploads(place: &Place) {
    let squares = scenes::parallel_squares(1.0).to_glb();
    let reference = uninterrupted(&[(&squares, QUICK)]).remove(0);
    let mut first = stored(place);

    // An upload cut off by the kill: its request never gets an answer.
    let addr = first.base.trim_start_matches("http://").to_string();
    let mut half = std::net::TcpStream::connect(&addr).unwrap();
    write!(
        half,
        "POST /v1/jobs?{QUICK} HTTP/1.1\r\nhost: {addr}\r\ncontent-type: model/gltf-binary\r\n\
         content-length: {}\r\n\r\n",
        squares.len()
    )
    .unwrap();
    half.write_all(&squares[..squares.len() / 2]).unwrap();

    // Submissions from four clients at once while the server is killed.
    let base = first.base.clone();
    let answered = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let clients: Vec<_> = (0..4)
        .map(|_| {
            let (base, glb, answered) = (base.clone(), squares.clone(), answered.clone());
            std::thread::spawn(move || {
                let c = Client::builder()
                    .timeout(Duration::from_secs(10))
                    .build()
                    .unwrap();
                for _ in 0..50 {
                    let sent = c
                        .post(format!("{base}/v1/jobs?{QUICK}"))
                        .header("content-type", "model/gltf-binary")
                        .body(glb.clone())
                        .send();
                    match sent {
                        Ok(r) if r.status() == 202 => {
                            let id = r.json::<Value>().unwrap()["id"]
                                .as_str()
                                .unwrap()
                                .to_string();
                            answered.lock().unwrap().push(id);
                        }
                        Ok(r) if r.status() == 429 => std::thread::sleep(Duration::from_millis(20)),
                        Ok(r) => panic!("{}", r.status()),
                        Err(_) => return, // the server is gone
                    }
                }
            })
        })
        .collect();
    let start = Instant::now();
    while answered.lock().unwrap().len() < 12 {
        assert!(start.elapsed() < Duration::from_secs(60));
        std::thread::sleep(Duration::from_millis(5));
    }
    first.child.kill().unwrap();
    first.child.wait().unwrap();
    for t in clients {
        t.join().unwrap();
    }
    drop(half);
    let answered = answered.lock().unwrap().clone();

    let second = stored(place);
    let c = client();
    for id in &answered {
        succeeded(&c, &second, id);
        assert_eq!(baked(&c, &second, id), reference, "job {id}");
    }
    // Nothing but what was answered (the cut-off upload left no job), each solved once.
    let all: Vec<Value> = c
        .get(second.url("/v1/jobs"))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for s in &all {
        let id = s["id"].as_str().unwrap().to_string();
        let n = states(s).iter().filter(|x| *x == "succeeded").count();
        seen.insert(id, n);
    }
    // A job accepted in the instant of the kill, whose 202 never reached its client, may be
    // there too; every job answered is, and none was solved twice.
    for id in &answered {
        assert_eq!(seen.get(id), Some(&1), "job {id}");
    }
    assert!(
        seen.len() <= answered.len() + 4,
        "{} jobs, {} answered",
        seen.len(),
        answered.len()
    );
}

#[test]
fn a_stopped_server_runs_its_queued_jobs_when_it_starts_again() {
    // SIGTERM stops the solves; with a store, the jobs are not cancelled but run again.
    let dir = Place::sqlite("term");
    let c = client();
    let cornell = scenes::cornell_box().to_glb();
    let mut first = stored(&dir);
    let long = submit(&c, &first, &cornell, LONG);
    wait_for(&c, &first, &long, |s| s["status"] == "running");
    let status = first.terminate(Duration::from_secs(30));
    assert!(status.success());
    let second = stored(&dir);
    let s = succeeded(&c, &second, &long);
    assert_eq!(
        states(&s),
        [
            "queued",
            "running",
            "interrupted",
            "queued",
            "running",
            "succeeded"
        ]
    );
}

#[test]
fn two_hundred_submissions_at_once_all_succeed_and_all_are_stored() {
    two_hundred_at_once(&Place::sqlite("load"));
}

#[test]
fn two_hundred_submissions_at_once_all_succeed_and_all_are_stored_on_postgres() {
    if let Some(db) = Place::postgres("load") {
        two_hundred_at_once(&db);
    }
}

fn two_hundred_at_once(place: &Place) {
    use common::server::Server;
    use hemibake::service::Config;
    let config = || Config {
        workers: 2,
        queue: 256,
        store: place.config(),
        ..Config::default()
    };
    let server = std::sync::Arc::new(Server::start(config()));
    // Two hundred scenes that differ (so that none is answered from the cache).
    let ids: Vec<(String, Vec<u8>)> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..200)
            .map(|i| {
                let server = server.clone();
                s.spawn(move || {
                    let glb = scenes::parallel_squares(0.5 + 0.005 * i as f64).to_glb();
                    let id = server.submit(glb, QUICK);
                    server.wait_for(&id, "succeeded", Duration::from_secs(300));
                    let r = server.get(&format!("/v1/jobs/{id}/result"));
                    assert_eq!(r.status(), 200);
                    (id, r.bytes().unwrap().to_vec())
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    std::sync::Arc::into_inner(server).unwrap().stop().unwrap();
    // All of them, with their results, from the store.
    let again = Server::start(config());
    let listed: Vec<Value> = again.get("/v1/jobs").json().unwrap();
    assert_eq!(listed.len(), 200);
    for (id, body) in &ids {
        assert_eq!(again.status(id)["status"], "succeeded");
        let r = again.get(&format!("/v1/jobs/{id}/result"));
        assert_eq!(&r.bytes().unwrap().to_vec(), body, "job {id}");
    }
}

#[test]
fn a_relight_after_a_restart_says_the_transport_was_not_kept() {
    // The transport lives in memory: after a restart the job and its result are there, but a
    // relight of it is a 409 that says why and what to do.
    let dir = Place::sqlite("relight");
    let c = client();
    let cornell = scenes::cornell_box().to_glb();
    let mut first = stored(&dir);
    let id = submit(
        &c,
        &first,
        &cornell,
        &format!("{QUICK}&keep_transport=true"),
    );
    succeeded(&c, &first, &id);
    let relight = |server: &Binary| {
        c.post(server.url(&format!("/v1/jobs/{id}/relight")))
            .header("content-type", "application/json")
            .body(r#"{"materials": {}}"#)
            .send()
            .unwrap()
    };
    assert_eq!(relight(&first).status(), 202);
    assert!(first.terminate(Duration::from_secs(30)).success());
    let second = stored(&dir);
    assert_eq!(status(&c, &second, &id)["status"], "succeeded");
    let r = relight(&second);
    assert_eq!(r.status(), 409);
    let body: Value = r.json().unwrap();
    assert_eq!(body["type"], "urn:hemibake:problem:no-transport");
    let detail = body["detail"].as_str().unwrap();
    assert!(
        detail.contains("restart") && detail.contains("keep_transport=true"),
        "{detail}"
    );
}

/// About half a second of solving on one core: long enough to be killed while it runs.
const MEDIUM: &str = "resolution=128&tolerance=0.001&cache=false";

/// The job ids whose solves ran to completion in these log lines, with how often.
fn completed(lines: &[String]) -> BTreeMap<String, usize> {
    let mut done = BTreeMap::new();
    for line in lines {
        if !(line.contains("job finished") && line.contains("status=\"succeeded\"")) {
            continue;
        }
        let id = line
            .split("job{id=")
            .nth(1)
            .and_then(|rest| rest.split([' ', '}']).next())
            .unwrap();
        *done.entry(id.to_string()).or_insert(0) += 1;
    }
    done
}

fn pid_of(status: &Value) -> Option<u32> {
    status["worker"].as_str()?.rsplit(':').next()?.parse().ok()
}

#[test]
fn a_farm_of_three_workers_solves_a_hundred_jobs_each_once_though_one_is_killed() {
    let Some(db) = Place::postgres("farm") else {
        return;
    };
    let Place::Db(url) = &db else { unreachable!() };
    let cornell = scenes::cornell_box().to_glb();
    // Four variants, so that a result given to the wrong job would show.
    let variants: Vec<String> = [0.05, 0.055, 0.06, 0.065]
        .iter()
        .map(|size| format!("{MEDIUM}&element_size={size}"))
        .collect();
    let jobs: Vec<(&[u8], &str)> = variants.iter().map(|q| (&cornell[..], &q[..])).collect();
    let reference = uninterrupted(&jobs);

    let c = client();
    let server = Binary::spawn(&["--workers", "1", "--queue", "200", "--store", url]);
    let mut workers: Vec<Binary> = (0..3)
        .map(|_| Binary::worker(&["--workers", "1", "--store", url]))
        .collect();
    let ids: Vec<(String, usize)> = (0..100)
        .map(|k| (submit(&c, &server, &cornell, &variants[k % 4]), k % 4))
        .collect();
    // Kill the first worker while it runs a job.
    let victim = workers[0].child.id();
    let start = Instant::now();
    let killed = loop {
        let running: Vec<Value> = c
            .get(server.url("/v1/jobs?status=running"))
            .send()
            .unwrap()
            .json()
            .unwrap();
        if let Some(s) = running.iter().find(|s| pid_of(s) == Some(victim)) {
            break s["id"].as_str().unwrap().to_string();
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "worker {victim} ran nothing"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    workers[0].child.kill().unwrap();
    workers[0].child.wait().unwrap();

    for (id, variant) in &ids {
        let s = succeeded(&c, &server, id);
        assert_eq!(baked(&c, &server, id), reference[*variant], "job {id}");
        if *id == killed {
            let states = states(&s);
            assert_eq!(
                states[..4],
                ["queued", "running", "interrupted", "queued"],
                "{s}"
            );
            assert_ne!(pid_of(&s), Some(victim), "{s}");
        } else {
            assert_eq!(states(&s), ["queued", "running", "succeeded"], "{s}");
        }
    }
    // Every job's solve ran to completion once, in one process or another: the killed one's
    // completions before it died count too.
    let mut lines = Vec::new();
    for mut w in workers {
        if w.child.id() != victim {
            assert!(w.terminate(Duration::from_secs(30)).success());
        }
        let own = w.all_lines();
        // Each worker took its share.
        assert!(own.iter().any(|l| l.contains("job started")));
        lines.extend(own);
    }
    let mut server = server;
    let status = server.terminate(Duration::from_secs(30));
    let own = server.all_lines();
    assert!(
        status.success(),
        "serve ended {status} on SIGTERM: {:#?}",
        &own[own.len().saturating_sub(30)..]
    );
    lines.extend(own);
    let done = completed(&lines);
    for (id, _) in &ids {
        assert_eq!(done.get(id), Some(&1), "job {id}");
    }
    assert_eq!(done.len(), 100);
}

#[test]
fn any_process_of_a_farm_answers_for_any_job() {
    let Some(db) = Place::postgres("farm_any") else {
        return;
    };
    let Place::Db(url) = &db else { unreachable!() };
    let c = client();
    let squares = scenes::parallel_squares(1.0).to_glb();
    let cornell = scenes::cornell_box().to_glb();
    let a = Binary::spawn(&["--workers", "1", "--store", url]);
    let b = Binary::spawn(&["--workers", "1", "--store", url]);

    // A job accepted by one is seen, and downloaded, through the other.
    let first = submit(&c, &a, &squares, QUICK);
    succeeded(&c, &b, &first);
    assert_eq!(baked(&c, &b, &first), baked(&c, &a, &first));
    // The result cache is the farm's: the same upload to the other is a hit.
    let r = c
        .post(b.url(&format!("/v1/jobs?{QUICK}")))
        .header("content-type", "model/gltf-binary")
        .body(squares.clone())
        .send()
        .unwrap();
    assert_eq!(r.headers()["x-cache"], "hit");
    let hit = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(status(&c, &a, &hit)["cached_from"], first.as_str());
    assert_eq!(baked(&c, &a, &hit), baked(&c, &b, &first));

    // A cancel through either reaches the process running the job within a few seconds.
    let long = submit(&c, &a, &cornell, &format!("{LONG}&cache=false"));
    let s = wait_for(&c, &a, &long, |s| s["status"] == "running");
    let runner = pid_of(&s).unwrap();
    let other = if runner == a.child.id() { &a } else { &b };
    let r = c
        .delete(other.url(&format!("/v1/jobs/{long}")))
        .send()
        .unwrap();
    assert_eq!(r.status(), 204);
    assert_eq!(status(&c, &a, &long)["status"], "cancelled");
    // Its worker is free again: a quick job is solved at once.
    let next = submit(&c, &b, &squares, &format!("{QUICK}&cache=false"));
    let start = Instant::now();
    succeeded(&c, &a, &next);
    assert!(start.elapsed() < Duration::from_secs(20));

    // A process stopped with SIGTERM hands its running job back at once: the other runs it.
    let long = submit(&c, &b, &cornell, &format!("{LONG}&cache=false"));
    let s = wait_for(&c, &a, &long, |s| s["status"] == "running");
    let (mut stopped, survivor) = if pid_of(&s) == Some(b.child.id()) {
        (b, a)
    } else {
        (a, b)
    };
    let exit = stopped.terminate(Duration::from_secs(30));
    let lines = stopped.all_lines();
    assert!(exit.success(), "{exit:?}: {lines:#?}");
    // Handing the job back runs off the async runtime (the database client blocks).
    assert!(!lines.iter().any(|l| l.contains("panicked")), "{lines:#?}");
    let s = succeeded(&c, &survivor, &long);
    assert_eq!(
        states(&s),
        [
            "queued",
            "running",
            "interrupted",
            "queued",
            "running",
            "succeeded"
        ],
        "{s}"
    );
    assert_eq!(pid_of(&s), Some(survivor.child.id()));

    // A relight runs where its parent's transport is; elsewhere it is a 409 that says why.
    let second = Binary::spawn(&["--workers", "1", "--store", url]);
    let kept = submit(
        &c,
        &survivor,
        &squares,
        &format!("{QUICK}&keep_transport=true&cache=false"),
    );
    let s = succeeded(&c, &second, &kept);
    assert_eq!(pid_of(&s), Some(survivor.child.id()), "{s}");
    let relight = |server: &Binary| {
        c.post(server.url(&format!("/v1/jobs/{kept}/relight")))
            .header("content-type", "application/json")
            .body(r#"{"materials": {}}"#)
            .send()
            .unwrap()
    };
    let r = relight(&survivor);
    assert_eq!(r.status(), 202);
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    succeeded(&c, &second, &id);
    let r = relight(&second);
    assert_eq!(r.status(), 409);
    let body: Value = r.json().unwrap();
    assert_eq!(body["type"], "urn:hemibake:problem:no-transport");
}

#[test]
fn retention_applies_to_the_store() {
    retention(&Place::sqlite("retention"));
}

#[test]
fn retention_applies_to_the_farm_database() {
    if let Some(db) = Place::postgres("retention") {
        retention(&db);
    }
}

/// `--result-budget-mb` and `--history` keep the store itself in bounds, oldest first,
/// also across a restart.
fn retention(place: &Place) {
    use common::server::{problem, Server};
    use hemibake::service::Config;
    let config = || Config {
        workers: 1,
        // One result at a time, three records.
        result_budget_bytes: 1,
        history: 3,
        store: place.config(),
        ..Config::default()
    };
    let server = Server::start(config());
    let wait = Duration::from_secs(60);
    let squares = |k: usize| scenes::parallel_squares(1.0 + 0.01 * k as f64).to_glb();
    let ids: Vec<String> = (0..5)
        .map(|k| {
            let id = server.submit(squares(k), QUICK);
            server.wait_for(&id, "succeeded", wait);
            id
        })
        .collect();
    let check = |server: &Server| {
        let listed: Vec<Value> = server.get("/v1/jobs").json().unwrap();
        let kept: Vec<&str> = listed.iter().map(|s| s["id"].as_str().unwrap()).collect();
        assert_eq!(kept, [&ids[2], &ids[3], &ids[4]]);
        problem(server.get(&format!("/v1/jobs/{}", ids[0])), 404);
        for id in &ids[2..4] {
            assert_eq!(server.status(id)["status"], "expired");
            problem(server.get(&format!("/v1/jobs/{id}/result")), 410);
        }
        assert_eq!(
            server.get(&format!("/v1/jobs/{}/result", ids[4])).status(),
            200
        );
    };
    // The last job's record is written before its process applies the limits (a farm's
    // retention is a pass right after each job ends): wait for that pass.
    let start = std::time::Instant::now();
    while server.get("/v1/jobs").json::<Vec<Value>>().unwrap().len() > 3 {
        assert!(start.elapsed() < wait, "retention never ran");
        std::thread::sleep(Duration::from_millis(20));
    }
    check(&server);
    server.stop().unwrap();
    check(&Server::start(config()));
}

#[test]
fn a_farm_refuses_jobs_beyond_its_queue() {
    let Some(db) = Place::postgres("farm_queue") else {
        return;
    };
    let Place::Db(url) = &db else { unreachable!() };
    let c = client();
    let cornell = scenes::cornell_box().to_glb();
    let squares = scenes::parallel_squares(1.0).to_glb();
    let server = Binary::spawn(&["--workers", "1", "--queue", "2", "--store", url]);
    let long = submit(&c, &server, &cornell, &format!("{LONG}&cache=false"));
    wait_for(&c, &server, &long, |s| s["status"] == "running");
    for _ in 0..2 {
        submit(&c, &server, &squares, &format!("{QUICK}&cache=false"));
    }
    // The row is refused as it goes in, however fresh the early check's count.
    let r = c
        .post(server.url(&format!("/v1/jobs?{QUICK}&cache=false")))
        .header("content-type", "model/gltf-binary")
        .body(squares.clone())
        .send()
        .unwrap();
    assert_eq!(r.status(), 429);
    assert!(r.headers().contains_key("retry-after"));
    let body: Value = r.json().unwrap();
    assert_eq!(body["type"], "urn:hemibake:problem:queue-full");
}
