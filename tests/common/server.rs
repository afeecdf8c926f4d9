//! A real hemibake server on 127.0.0.1 (an ephemeral port) in a background thread, and a
//! blocking HTTP client around it.
#![allow(dead_code)]

use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hemibake::service::{serve, Config, Service};
use reqwest::blocking::{Client, Response};
use serde_json::Value;

pub struct Server {
    pub base: String,
    pub service: Arc<Service>,
    pub client: Client,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<std::io::Result<()>>>,
}

impl Server {
    pub fn start(config: Config) -> Server {
        let service = Service::start(config).unwrap();
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let svc = service.clone();
        let thread = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread()
                .worker_threads(2)
                .enable_all()
                .build()?;
            rt.block_on(async move {
                let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await?;
                addr_tx.send(listener.local_addr()?).unwrap();
                serve(listener, svc, async {
                    let _ = stopped.await;
                })
                .await
            })
        });
        let addr = addr_rx.recv_timeout(Duration::from_secs(10)).unwrap();
        Server {
            base: format!("http://{addr}"),
            service,
            client: Client::builder()
                .timeout(Duration::from_secs(60))
                .build()
                .unwrap(),
            stop: Some(stop),
            thread: Some(thread),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// POSTs a scene with `content_type` and the query string `query`.
    pub fn post(&self, body: Vec<u8>, content_type: &str, query: &str) -> Response {
        self.client
            .post(self.url(&format!("/v1/jobs?{query}")))
            .header("content-type", content_type)
            .body(body)
            .send()
            .unwrap()
    }

    /// POSTs a .glb and returns the job id (asserting the 202 and its headers).
    pub fn submit(&self, glb: Vec<u8>, query: &str) -> String {
        let r = self.post(glb, "model/gltf-binary", query);
        assert_eq!(r.status(), 202, "{}", r.text().unwrap_or_default());
        let location = r.headers()["location"].to_str().unwrap().to_string();
        let body: Value = r.json().unwrap();
        let id = body["id"].as_str().unwrap().to_string();
        assert_eq!(location, format!("/v1/jobs/{id}"));
        assert_eq!(body["status"], "queued");
        assert_eq!(body["links"]["self"], location);
        assert_eq!(body["links"]["result"], format!("{location}/result"));
        id
    }

    pub fn get(&self, path: &str) -> Response {
        self.client.get(self.url(path)).send().unwrap()
    }

    pub fn status(&self, id: &str) -> Value {
        let r = self.get(&format!("/v1/jobs/{id}"));
        assert_eq!(r.status(), 200);
        r.json().unwrap()
    }

    /// Polls until the job's status is `want` (or any finished state), within `timeout`.
    pub fn wait_for(&self, id: &str, want: &str, timeout: Duration) -> Value {
        let start = Instant::now();
        loop {
            let s = self.status(id);
            let state = s["status"].as_str().unwrap().to_string();
            if state == want || (want != "running" && state != "queued" && state != "running") {
                assert_eq!(state, want, "job {id}: {s}");
                return s;
            }
            assert!(
                start.elapsed() < timeout,
                "job {id} still {state} after {timeout:?}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn delete(&self, id: &str) -> Response {
        self.client
            .delete(self.url(&format!("/v1/jobs/{id}")))
            .send()
            .unwrap()
    }

    /// Stops the server as a signal would and returns what `serve` returned.
    pub fn stop(mut self) -> std::io::Result<()> {
        self.stop_inner()
    }

    fn stop_inner(&mut self) -> std::io::Result<()> {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        match self.thread.take() {
            Some(t) => t.join().unwrap(),
            None => Ok(()),
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.stop_inner();
    }
}

/// Asserts a problem+json answer with `status`, returning its body.
pub fn problem(r: Response, status: u16) -> Value {
    assert_eq!(r.status().as_u16(), status);
    let ct = r.headers()["content-type"].to_str().unwrap().to_string();
    assert_eq!(ct, "application/problem+json");
    let body: Value = r.json().unwrap();
    assert_eq!(body["status"], status);
    for member in ["type", "title", "detail"] {
        assert!(body[member].is_string(), "{member} missing in {body}");
    }
    body
}
