//! The real `hemibake serve` process on an ephemeral port of 127.0.0.1, its log lines read in
//! the background, and its memory read from /proc.
#![allow(dead_code)]

use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::Receiver;
use std::thread::JoinHandle;
use std::time::Duration;

pub struct Binary {
    pub base: String,
    pub child: Child,
    /// Log lines before the "listening" line.
    pub early: Vec<String>,
    pub lines: Receiver<String>,
    pub reader: Option<JoinHandle<()>>,
}

impl Binary {
    /// Starts `hemibake serve --addr 127.0.0.1:0 ARGS` and waits for its listening line.
    /// Jobs are kept in memory unless ARGS name a store or a data directory (the default
    /// data directory is the user's own, not a test's).
    pub fn spawn(args: &[&str]) -> Binary {
        Binary::spawn_with(args, &[])
    }

    /// [`spawn`](Self::spawn) with these environment variables set.
    pub fn spawn_with(args: &[&str], env: &[(&str, &str)]) -> Binary {
        let stored = args.iter().any(|a| *a == "--store" || *a == "--data-dir");
        let memory: &[&str] = if stored { &[] } else { &["--store", "memory"] };
        let mut all = vec!["serve", "--addr", "127.0.0.1:0"];
        all.extend(memory);
        all.extend(args);
        Binary::run(&all, env, "listening on ")
    }

    /// Starts `hemibake worker ARGS` (a bake farm's worker, without HTTP: `base` is empty)
    /// and waits for its ready line.
    pub fn worker(args: &[&str]) -> Binary {
        let mut all = vec!["worker"];
        all.extend(args);
        Binary::run(&all, &[], "worker ready")
    }

    /// Starts `hemibake ARGS` and waits for the line holding `ready` (an address follows
    /// it, if any).
    fn run(args: &[&str], env: &[(&str, &str)], ready: &str) -> Binary {
        let mut child = Command::new(env!("CARGO_BIN_EXE_hemibake"))
            .args(args)
            .env("RUST_LOG", "info")
            .env_remove("HEMIBAKE_TOKEN")
            .envs(env.iter().copied())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let stderr = std::io::BufReader::new(child.stderr.take().unwrap());
        let (tx, rx) = std::sync::mpsc::channel();
        let reader = std::thread::spawn(move || {
            for line in stderr.lines().map_while(Result::ok) {
                let _ = tx.send(line);
            }
        });
        let mut early = Vec::new();
        let base = loop {
            let line = rx.recv_timeout(Duration::from_secs(20)).unwrap();
            if let Some(rest) = line.split(ready).nth(1) {
                break if ready == "listening on " {
                    rest.split_whitespace().next().unwrap().to_string()
                } else {
                    String::new()
                };
            }
            early.push(line);
        };
        Binary {
            base,
            child,
            early,
            lines: rx,
            reader: Some(reader),
        }
    }

    pub fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    /// A field of /proc/PID/status in bytes (`VmHWM`: peak resident set; `VmRSS`: now).
    pub fn proc_bytes(&self, field: &str) -> u64 {
        let s = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        let line = s.lines().find(|l| l.starts_with(field)).unwrap();
        let kib: u64 = line.split_whitespace().nth(1).unwrap().parse().unwrap();
        kib * 1024
    }

    /// Sends SIGTERM and waits (at most `within`) for the exit status.
    pub fn terminate(&mut self, within: Duration) -> std::process::ExitStatus {
        let kill = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(kill.success());
        let start = std::time::Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s;
            }
            assert!(start.elapsed() < within, "still running after {within:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Every log line, once the process has ended.
    pub fn all_lines(&mut self) -> Vec<String> {
        if let Some(r) = self.reader.take() {
            r.join().unwrap();
        }
        let mut lines = std::mem::take(&mut self.early);
        lines.extend(self.lines.try_iter());
        lines
    }
}

impl Drop for Binary {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
