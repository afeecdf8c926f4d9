//! What the durable job store costs, side by side with jobs kept in memory, in one run: the
//! submit→result time of a small job (sequential, cache=false so every job is solved; the
//! median and the 90th percentile of 60), and 200 small submissions at once (all must
//! succeed; wall time until the last result).
//!
//! ```sh
//! cargo run --release --example store_overhead
//! ```
//!
//! Each store runs a real server on 127.0.0.1 (an ephemeral port) in this process; the
//! SQLite one in a fresh directory under the system's temp folder, and with
//! `HEMIBAKE_TEST_POSTGRES=postgres://…` a PostgreSQL one in a fresh database on that server.

use std::sync::Arc;
use std::time::{Duration, Instant};

use hemibake::scenes;
use hemibake::service::{serve, Config, Service, StoreConfig};
use reqwest::blocking::Client;
use serde_json::Value;

const QUICK: &str = "resolution=32&element_size=0.25&patch_size=0.5&cache=false";

struct Running {
    base: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Running {
    fn start(config: Config) -> Running {
        let service = Service::start(config).expect("service");
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let (tx, rx) = std::sync::mpsc::channel();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()
                .unwrap();
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
                tx.send(listener.local_addr().unwrap()).unwrap();
                serve(listener, service, async {
                    let _ = stopped.await;
                })
                .await
                .unwrap();
            })
        });
        let addr = rx.recv().unwrap();
        Running {
            base: format!("http://{addr}"),
            stop: Some(stop),
            thread: Some(thread),
        }
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Submits `glb` and waits for its result; returns the wall time.
fn round_trip(c: &Client, base: &str, glb: &[u8]) -> Duration {
    let start = Instant::now();
    let r = c
        .post(format!("{base}/v1/jobs?{QUICK}"))
        .header("content-type", "model/gltf-binary")
        .body(glb.to_vec())
        .send()
        .unwrap();
    assert_eq!(r.status(), 202, "{}", r.text().unwrap_or_default());
    let id = r.json::<Value>().unwrap()["id"]
        .as_str()
        .unwrap()
        .to_string();
    loop {
        let s: Value = c
            .get(format!("{base}/v1/jobs/{id}"))
            .send()
            .unwrap()
            .json()
            .unwrap();
        match s["status"].as_str().unwrap() {
            "succeeded" => break,
            "queued" | "running" => std::thread::sleep(Duration::from_micros(500)),
            other => panic!("job {id} {other}: {s}"),
        }
    }
    let r = c.get(format!("{base}/v1/jobs/{id}/result")).send().unwrap();
    assert_eq!(r.status(), 200);
    r.bytes().unwrap();
    start.elapsed()
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

fn main() {
    let glb = Arc::new(scenes::parallel_squares(1.0).to_glb());
    let dir = std::env::temp_dir().join(format!("hemibake-store-overhead-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let postgres = hemibake::service::test_database("overhead");
    let mut stores = vec![
        ("memory", StoreConfig::Memory),
        ("sqlite", StoreConfig::Sqlite(dir.clone())),
    ];
    if let Some(url) = &postgres {
        stores.push(("postgres", StoreConfig::Postgres(url.clone())));
    }
    println!("| store | small job, median | 90th percentile | 200 at once: succeeded | wall |");
    println!("|---|---|---|---|---|");
    for (name, store) in stores {
        let server = Running::start(Config {
            workers: 2,
            queue: 256,
            store,
            ..Config::default()
        });
        let c = Client::builder()
            .timeout(Duration::from_secs(120))
            .build()
            .unwrap();
        for _ in 0..5 {
            round_trip(&c, &server.base, &glb); // warm up
        }
        let mut times: Vec<f64> = (0..60)
            .map(|_| ms(round_trip(&c, &server.base, &glb)))
            .collect();
        times.sort_by(f64::total_cmp);
        let start = Instant::now();
        let done: Vec<Duration> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..200)
                .map(|_| {
                    let (base, glb) = (server.base.clone(), glb.clone());
                    s.spawn(move || {
                        let c = Client::builder()
                            .timeout(Duration::from_secs(300))
                            .build()
                            .unwrap();
                        round_trip(&c, &base, &glb)
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        println!(
            "| {name} | {:.1} ms | {:.1} ms | {} of 200 | {:.2} s |",
            times[times.len() / 2],
            times[times.len() * 9 / 10],
            done.len(),
            start.elapsed().as_secs_f64()
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    if let Some(url) = &postgres {
        hemibake::service::drop_test_database(url);
    }
}
