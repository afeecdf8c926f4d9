//! The job store: every job's state, the FIFO queue the workers take from, and the finished
//! results, all behind one mutex so that admission, cancellation and eviction are atomic.
//! Critical sections are short (no solving, no encoding, no I/O under the lock).
//!
//! With a [`Durable`] store beside it, every change is written through, outside the lock:
//! each write carries a version from one counter, taken under the lock, so that writes which
//! reach the store out of order still leave it at the latest state. A new job is durable
//! before it is visible (before the `202`), and a result and the record saying `succeeded`
//! are durable before the job shows as succeeded.

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, SystemTime};

use axum::body::Bytes;
use serde::{Deserialize, Serialize};

use super::budget::Reservation;
use super::problem::ApiError;
use super::store::{Durable, StoredResult, Upload};
use crate::bake::Stats;
use crate::mesh::Mesh;
use crate::params::{Output, ParamError, RawParams, SolveParams};
use crate::plan::Plan;
use crate::scene::Scene;
use crate::solver::{Control, MemoryEstimate, ProgressSnapshot, StopReason, Transport};
use std::sync::Arc;

/// A job's state (API.md's `status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Accepted, waiting for a worker.
    Queued,
    /// A worker is solving it.
    Running,
    /// Finished; the result can be downloaded.
    Succeeded,
    /// Ended by an error (a panic inside the solver); `error` says what.
    Failed,
    /// Cancelled by `DELETE` (or by a shutdown) before it finished.
    Cancelled,
    /// Succeeded, but its result was dropped to keep within the result budget.
    Expired,
    /// Was running when the server stopped: seen only in a job's history, followed by
    /// `queued` when a server on the same store starts again.
    Interrupted,
}

impl JobState {
    pub fn finished(self) -> bool {
        !matches!(
            self,
            JobState::Queued | JobState::Running | JobState::Interrupted
        )
    }

    /// The name API.md gives it (as serialized).
    pub fn name(self) -> &'static str {
        match self {
            JobState::Queued => "queued",
            JobState::Running => "running",
            JobState::Succeeded => "succeeded",
            JobState::Failed => "failed",
            JobState::Cancelled => "cancelled",
            JobState::Expired => "expired",
            JobState::Interrupted => "interrupted",
        }
    }
}

/// The parameters as the client gave them and the scene diagonal they were validated
/// against (its bits): what gives the same [`SolveParams`] back without the scene.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Given {
    pub pairs: Vec<(String, String)>,
    pub diagonal_bits: u64,
}

impl Given {
    pub fn new(raw: &RawParams, diagonal: f64) -> Given {
        Given {
            pairs: raw
                .pairs()
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect(),
            diagonal_bits: diagonal.to_bits(),
        }
    }

    pub fn raw(&self) -> Result<RawParams, ParamError> {
        RawParams::from_pairs(self.pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
    }

    pub fn params(&self) -> Result<SolveParams, ParamError> {
        self.raw()?.validate(f64::from_bits(self.diagonal_bits))
    }
}

/// The result cache's key of a job: SHA-256 over the solver version, the effective
/// parameters (after presets and defaults, as the status shows them) and the scene's bytes,
/// in hex. Equal keys give equal results.
pub fn job_key(version: &str, scene: &[u8], params: &SolveParams) -> String {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for part in [
        b"hemibake job key 1\0".as_slice(),
        version.as_bytes(),
        b"\0",
        serde_json::to_string(params).unwrap_or_default().as_bytes(),
        b"\0",
    ] {
        h.update(part);
    }
    h.update(scene);
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// What a worker needs to run a job: the imported scene, its mesh and the parameters, all
/// validated when the job was accepted.
pub struct JobInput {
    pub scene: Scene,
    pub mesh: Mesh,
    pub params: SolveParams,
    /// The parameters as given (what a restart validates again).
    pub given: Given,
    /// Its result cache key ([`job_key`]); `None` for a relight, which is not cached.
    pub key: Option<String>,
    /// What the solve will simulate, and why.
    pub plan: Plan,
    /// What the job was estimated to need (and has reserved).
    pub estimate: MemoryEstimate,
    /// The job's hold on the memory budget: released when the input is dropped (cancelled
    /// while queued) or when its worker is done with it.
    pub reservation: Option<Reservation>,
    /// A relight: the parent job's id and transport, which the solve uses instead of drawing
    /// hemicubes.
    pub relight: Option<(String, Arc<Transport>)>,
}

impl JobInput {
    /// The job of `scene` meshed to `mesh`, with its plan; it holds `reservation` for
    /// `estimate` until its worker is done.
    pub fn new(
        scene: Scene,
        mesh: Mesh,
        (params, given): (SolveParams, Given),
        estimate: MemoryEstimate,
        reservation: Reservation,
        relight: Option<(String, Arc<Transport>)>,
    ) -> JobInput {
        let plan = crate::plan::analyse(&scene, params.force_full);
        JobInput {
            scene,
            mesh,
            params,
            given,
            key: None,
            plan,
            estimate,
            reservation: Some(reservation),
            relight,
        }
    }

    /// Heap bytes of the scene and mesh, measured from their lists.
    pub fn heap_bytes(&self) -> u64 {
        let bytes = |len: usize, each: usize| (len * each) as u64;
        let m = &self.mesh;
        bytes(
            self.scene.triangles.capacity(),
            size_of::<crate::scene::Triangle>(),
        ) + bytes(m.elements.capacity(), size_of::<crate::mesh::Element>())
            + bytes(m.patches.capacity(), size_of::<crate::mesh::Patch>())
            + bytes(m.positions.capacity(), size_of::<glam::DVec3>())
    }
}

/// A job's memory (an extension of API.md's status): what it was estimated to need, what its
/// scene and mesh hold while it waits, and the measured peak of its run.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct MemoryView {
    /// The estimate it was admitted on (and holds against the server's memory budget).
    pub estimated_bytes: u64,
    /// Heap of its scene and mesh, measured from their lists.
    pub input_bytes: u64,
    /// The measured peak: its input plus the most the process's heap grew above where it
    /// stood when the run began. Jobs that run at once share the growth, so each one's figure
    /// then includes the others'. `null` until the job has run (or when the server does not
    /// count its heap).
    pub peak_bytes: Option<u64>,
}

/// A finished job's downloads.
#[derive(Clone, Debug)]
pub struct JobResult {
    pub body: Bytes,
    pub content_type: &'static str,
    /// The form-factor download and its media type.
    pub form_factors: Option<(Bytes, &'static str)>,
    /// What a relight of the job starts from, when it kept its transport.
    pub kept: Option<Kept>,
    /// The scene's cameras, which a preview may look from.
    pub cameras: Vec<crate::scene::Camera>,
}

/// A succeeded job's scene and transport, for `POST /v1/jobs/{id}/relight`.
#[derive(Clone, Debug)]
pub struct Kept {
    pub scene: Arc<Scene>,
    pub transport: Arc<Transport>,
}

impl JobResult {
    /// A result read back from a store, for a job with `params`.
    pub(super) fn stored(r: StoredResult, params: &SolveParams) -> JobResult {
        JobResult {
            body: Bytes::from(r.body),
            content_type: result_media_type(params),
            form_factors: r.form_factors.map(|f| {
                (
                    Bytes::from(f),
                    crate::bake::form_factor_media_type(params.ff_format),
                )
            }),
            kept: None,
            cameras: serde_json::from_str(&r.cameras).unwrap_or_default(),
        }
    }

    /// What the result holds against the result budget: the downloads and a kept transport.
    pub(super) fn bytes(&self) -> usize {
        self.body.len()
            + self.form_factors.as_ref().map_or(0, |f| f.0.len())
            + self
                .kept
                .as_ref()
                .map_or(0, |k| k.transport.bytes() as usize)
    }
}

/// How a worker's run ended.
pub enum Outcome {
    Succeeded {
        result: JobResult,
        stats: Stats,
        stop: Option<StopReason>,
        warnings: Vec<String>,
    },
    Failed {
        title: String,
        detail: String,
    },
    /// The cancel flag stopped the solve.
    Cancelled,
}

/// `error` in the job status.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JobError {
    pub title: String,
    pub detail: String,
}

/// What of a job outlives the process: its durable record (JSON in the store).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Record {
    pub(super) state: JobState,
    /// Every state it has been in, with when it entered it (an extension of API.md's
    /// status, and what `GET /v1/jobs/{id}/events` replays).
    pub(super) history: Vec<(JobState, SystemTime)>,
    pub(super) created_at: SystemTime,
    pub(super) started_at: Option<SystemTime>,
    pub(super) finished_at: Option<SystemTime>,
    pub(super) given: Given,
    pub(super) plan: Plan,
    pub(super) stats: Stats,
    pub(super) stop: Option<StopReason>,
    pub(super) warnings: Vec<String>,
    pub(super) error: Option<JobError>,
    /// The last progress, kept when the solve is over.
    pub(super) progress: ProgressSnapshot,
    pub(super) memory: MemoryView,
    /// The job this one relights.
    pub(super) parent: Option<String>,
    /// Its result cache key.
    #[serde(default)]
    pub(super) key: Option<String>,
    /// The solved job whose result answered this one (a cache hit).
    #[serde(default)]
    pub(super) cached_from: Option<String>,
    /// The process running it, or that ran it (`host:pid`; a farm's jobs move between
    /// processes).
    #[serde(default)]
    pub(super) worker: Option<String>,
}

impl Record {
    pub(super) fn set(&mut self, state: JobState) {
        self.state = state;
        self.history.push((state, SystemTime::now()));
    }

    /// A new job's record, `queued` (from its prepared input).
    pub(super) fn queued(input: &JobInput) -> Record {
        let now = SystemTime::now();
        Record {
            state: JobState::Queued,
            history: vec![(JobState::Queued, now)],
            created_at: now,
            started_at: None,
            finished_at: None,
            given: input.given.clone(),
            plan: input.plan.clone(),
            stats: Stats {
                patches: input.mesh.patches.len(),
                elements: input.mesh.elements.len(),
                ..Stats::default()
            },
            stop: None,
            warnings: input.scene.warnings.clone(),
            error: None,
            progress: ProgressSnapshot::default(),
            memory: MemoryView {
                estimated_bytes: input.estimate.total(),
                input_bytes: input.heap_bytes(),
                peak_bytes: None,
            },
            parent: input.relight.as_ref().map(|r| r.0.clone()),
            key: input.key.clone(),
            cached_from: None,
            worker: None,
        }
    }

    /// A new job answered at once by `source`'s result (a cache hit), `succeeded`.
    pub(super) fn cache_hit(source_id: &str, source: &Record, key: String, given: Given) -> Record {
        let now = SystemTime::now();
        Record {
            state: JobState::Succeeded,
            history: vec![(JobState::Succeeded, now)],
            created_at: now,
            started_at: None,
            finished_at: Some(now),
            given,
            plan: source.plan.clone(),
            stats: source.stats.clone(),
            stop: source.stop,
            warnings: source.warnings.clone(),
            error: None,
            progress: source.progress,
            memory: MemoryView::default(),
            parent: None,
            key: Some(key),
            // The solve that made the result, also when a copy of it answered.
            cached_from: Some(source.cached_from.clone().unwrap_or(source_id.to_string())),
            worker: None,
        }
    }

    /// Enters the state a worker's run ended in, with its statistics, warnings or error.
    pub(super) fn conclude(&mut self, outcome: &mut Outcome) {
        self.finished_at = Some(SystemTime::now());
        match outcome {
            Outcome::Succeeded {
                stats,
                stop,
                warnings,
                ..
            } => {
                self.set(JobState::Succeeded);
                self.stats = stats.clone();
                self.stop = *stop;
                self.warnings.append(warnings);
            }
            Outcome::Failed { title, detail } => {
                self.set(JobState::Failed);
                self.error = Some(JobError {
                    title: title.clone(),
                    detail: detail.clone(),
                });
            }
            Outcome::Cancelled => self.set(JobState::Cancelled),
        }
    }

    /// Fails a job that cannot run (after an interruption), saying why.
    pub(super) fn fail(&mut self, detail: String) {
        self.set(JobState::Failed);
        self.finished_at = Some(SystemTime::now());
        self.error = Some(JobError {
            title: "Interrupted".into(),
            detail,
        });
    }

    /// A running job stopped by a server's end or a worker's loss: `interrupted`, then
    /// `queued` again, to run from the start.
    pub(super) fn interrupt(&mut self) {
        self.set(JobState::Interrupted);
        self.set(JobState::Queued);
        self.started_at = None;
        self.progress = ProgressSnapshot::default();
    }

    /// Cancels it (`DELETE`, or a shutdown without a durable store).
    pub(super) fn cancel(&mut self, why: &str) {
        self.set(JobState::Cancelled);
        self.finished_at = Some(SystemTime::now());
        self.warnings.push(why.to_string());
    }
}

/// What a relight that did not run before its process stopped fails with.
pub(super) const RELIGHT_LOST: &str = "the server stopped before this relight ran, and its \
    parent's transport does not outlive the server: relight again";

struct Job {
    rec: Record,
    params: SolveParams,
    control: Control,
    input: Option<JobInput>,
    result: Option<JobResult>,
}

/// Limits of the store.
#[derive(Clone, Copy, Debug)]
pub struct StoreLimits {
    /// Jobs waiting for a worker; more is a 429.
    pub queue: usize,
    /// Bytes of finished results kept; beyond it the oldest results are dropped (`expired`).
    pub result_budget: usize,
    /// Job records kept (any state); beyond it the oldest finished records are forgotten.
    pub history: usize,
}

struct Inner {
    jobs: HashMap<String, Job>,
    /// Ids in the order they were accepted.
    order: VecDeque<String>,
    queue: VecDeque<String>,
    result_bytes: usize,
    closed: bool,
    /// Mean wall time of the last jobs, for `Retry-After`.
    mean_job_secs: f64,
}

/// A change to write through to the durable store, taken under the lock and written after.
enum Write {
    Record {
        id: String,
        version: u64,
        record: String,
        finished: bool,
        succeeded: bool,
    },
    Forget(String),
}

/// A restored job waiting to be imported and meshed again from its upload.
pub struct Pending {
    pub id: String,
    pub upload: Upload,
    pub given: Given,
}

/// A job handed to a worker ([`Jobs::next`]).
pub struct Claim {
    pub id: String,
    pub work: Work,
    /// Its cancel flag and progress.
    pub control: Control,
}

/// What a worker starts a claimed job from.
pub enum Work {
    /// Its input, imported and meshed when it was accepted (or restored).
    Ready(Box<JobInput>),
    /// Its upload, to import and mesh again first (a farm's job, accepted by any process).
    Upload { upload: Upload, given: Given },
}

/// What the handlers and the workers ask of the jobs. [`JobStore`] keeps them in this
/// process (and journals them to a [`Durable`] store); [`super::farm::Farm`] keeps them in a
/// PostgreSQL database that several processes share.
pub trait Jobs: Send + Sync {
    /// Whether a job would be admitted now (an early check, before the upload is parsed).
    fn admissible(&self) -> Result<(), ApiError>;
    /// Seconds a client refused for want of room should wait: the recent mean job time.
    fn retry_after(&self) -> u64;
    /// Queues a validated job and returns its id. The job and its `upload` (what a restart
    /// or another process solves again; `None` for a relight) are durable first.
    fn submit(&self, input: JobInput, upload: Option<&Upload<&[u8]>>) -> Result<String, ApiError>;
    /// Blocks until a job can be run here, marks it running and hands it out; `None` once
    /// the store is closed.
    fn next(&self) -> Option<Claim>;
    /// Records how a running job ended and its measured peak memory.
    fn finish(&self, id: &str, outcome: Outcome, took: Duration, peak: Option<u64>);
    /// `DELETE`: cancels a queued or running job; forgets a finished one and its result.
    fn delete(&self, id: &str) -> Result<(), ApiError>;
    /// Stops admission and the jobs running here (the shutdown path).
    fn close(&self);
    /// The newest succeeded job with result cache `key` whose result is still held.
    fn cached(&self, key: &str) -> Option<String>;
    /// A new job answered at once by `source`'s result (a cache hit); `None` when `source`
    /// no longer holds a result.
    fn submit_cached(
        &self,
        source: &str,
        key: String,
        params: SolveParams,
        given: Given,
    ) -> Result<Option<String>, ApiError>;
    /// The job status document of API.md.
    fn status(&self, id: &str) -> Result<serde_json::Value, ApiError>;
    /// What job `id` has done since its state number `after` (0: from the start).
    fn events(&self, id: &str, after: usize) -> Result<EventsView, ApiError>;
    /// Every job's status, oldest first; only those in `state` when given.
    fn list(&self, state: Option<JobState>) -> Result<Vec<serde_json::Value>, ApiError>;
    /// A finished job's result (or why there is none).
    fn result(&self, id: &str) -> Result<JobResult, ApiError>;
    /// A job's form-factor download and its media type.
    fn form_factors(&self, id: &str) -> Result<(Bytes, &'static str), ApiError>;
    /// What a relight of job `id` starts from, with its parameters.
    fn kept(&self, id: &str) -> Result<(Kept, SolveParams, Given), ApiError>;
    /// (queued, running) counts.
    fn load(&self) -> Result<(usize, usize), ApiError>;
}

/// The jobs of one service, in this process.
pub struct JobStore {
    inner: Mutex<Inner>,
    ready: Condvar,
    limits: StoreLimits,
    durable: Option<Box<dyn Durable>>,
    /// The version of the next durable write.
    version: AtomicU64,
}

fn stamp(t: SystemTime) -> String {
    humantime::format_rfc3339_millis(t).to_string()
}

/// A result as the durable store keeps it.
pub(super) fn stored_result(result: &JobResult) -> StoredResult<&[u8]> {
    StoredResult {
        body: &result.body[..],
        form_factors: result.form_factors.as_ref().map(|f| &f.0[..]),
        cameras: serde_json::to_string(&result.cameras).unwrap_or_default(),
    }
}

/// The media type of a job's download, from its parameters.
pub fn result_media_type(params: &SolveParams) -> &'static str {
    match params.output {
        Output::Gltf | Output::Lightmap => "model/gltf-binary",
        Output::Json => "application/json",
    }
}

impl JobStore {
    pub fn new(limits: StoreLimits, durable: Option<Box<dyn Durable>>) -> Self {
        JobStore {
            inner: Mutex::new(Inner {
                jobs: HashMap::new(),
                order: VecDeque::new(),
                queue: VecDeque::new(),
                result_bytes: 0,
                closed: false,
                mean_job_secs: 1.0,
            }),
            ready: Condvar::new(),
            limits,
            durable,
            version: AtomicU64::new(1),
        }
    }

    /// Poisoning cannot leave the store inconsistent (every update is a few assignments that
    /// cannot panic), so a poisoned lock is taken over rather than propagated.
    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// The durable write of `job`'s record as it is now (under the lock).
    fn record_write(&self, id: &str, rec: &Record) -> Option<Write> {
        self.durable.as_ref()?;
        Some(Write::Record {
            id: id.to_string(),
            version: self.version.fetch_add(1, Ordering::Relaxed),
            record: serde_json::to_string(rec).unwrap_or_default(),
            finished: rec.state.finished(),
            succeeded: rec.state == JobState::Succeeded,
        })
    }

    /// Keeps the store within its limits after a change (under the lock): the oldest
    /// results beyond the result budget expire (never `keep`'s), the oldest finished records
    /// beyond `history` are forgotten; returns what to write.
    fn retain(&self, inner: &mut Inner, keep: &str) -> Vec<Write> {
        let mut writes: Vec<Write> = evict_results(inner, keep, self.limits.result_budget)
            .iter()
            .filter_map(|id| self.record_write(id, &inner.jobs[id].rec))
            .collect();
        writes.extend(
            forget_old_records(inner, self.limits.history)
                .into_iter()
                .map(Write::Forget),
        );
        writes
    }

    /// Writes `writes` to the durable store (after the lock is released). A failed write is
    /// logged: the live store goes on, and the store catches up with the job's next write.
    fn persist(&self, writes: Vec<Write>) {
        let Some(durable) = &self.durable else {
            return;
        };
        for w in writes {
            let (id, outcome) = match &w {
                Write::Record {
                    id,
                    version,
                    record,
                    finished,
                    succeeded,
                } => (
                    id,
                    durable.update(id, *version, record, *finished, *succeeded),
                ),
                Write::Forget(id) => (id, durable.forget(id)),
            };
            if let Err(e) = outcome {
                tracing::error!(job = %id, error = %e, "job store write failed");
            }
        }
    }

    fn check_admission(&self, inner: &Inner) -> Result<(), ApiError> {
        if inner.closed {
            return Err(ApiError::ShuttingDown);
        }
        if inner.queue.len() >= self.limits.queue {
            return Err(ApiError::QueueFull {
                capacity: self.limits.queue,
                retry_after: retry_after(inner),
            });
        }
        Ok(())
    }

    /// Reads the durable store back at start-up: finished jobs with their results (within
    /// the result budget, oldest expiring first), queued ones, and running ones as
    /// `interrupted` then `queued`. Returns the jobs to import and mesh again, in order,
    /// for [`requeue`](Self::requeue). A relight that had not finished fails: its parent's
    /// transport does not outlive the process.
    pub fn restore(&self) -> Result<Vec<Pending>, super::store::StoreError> {
        let Some(durable) = &self.durable else {
            return Ok(Vec::new());
        };
        let stored = durable.load()?;
        let mut guard = self.lock();
        let inner = &mut *guard;
        let mut writes = Vec::new();
        let mut pending = Vec::new();
        let mut max_version = 0;
        for s in stored {
            max_version = max_version.max(s.version);
            let mut rec: Record = match serde_json::from_str(&s.record) {
                Ok(rec) => rec,
                Err(e) => {
                    tracing::error!(job = %s.id, error = %e, "unreadable job record skipped");
                    continue;
                }
            };
            let params = match rec.given.params() {
                Ok(p) => p,
                Err(e) => {
                    tracing::error!(job = %s.id, error = %e, "job record with invalid parameters skipped");
                    continue;
                }
            };
            let mut changed = false;
            if rec.state == JobState::Running {
                rec.interrupt();
                changed = true;
            }
            let mut result = None;
            match rec.state {
                JobState::Queued if rec.parent.is_some() => {
                    rec.fail(RELIGHT_LOST.into());
                    changed = true;
                }
                JobState::Queued => match s.upload {
                    Some(upload) => pending.push(Pending {
                        id: s.id.clone(),
                        upload,
                        given: rec.given.clone(),
                    }),
                    None => {
                        rec.fail("its upload is missing from the store".into());
                        changed = true;
                    }
                },
                JobState::Succeeded => match s.result {
                    Some(r) => result = Some(JobResult::stored(r, &params)),
                    None => {
                        rec.set(JobState::Expired);
                        changed = true;
                    }
                },
                _ => {}
            }
            if changed {
                writes.push((s.id.clone(), rec.clone()));
            }
            if let Some(r) = &result {
                inner.result_bytes += r.bytes();
            }
            inner.order.push_back(s.id.clone());
            inner.jobs.insert(
                s.id,
                Job {
                    rec,
                    params,
                    control: Control::default(),
                    input: None,
                    result,
                },
            );
        }
        self.version.fetch_max(max_version + 1, Ordering::Relaxed);
        let mut writes: Vec<Write> = writes
            .iter()
            .filter_map(|(id, rec)| self.record_write(id, rec))
            .collect();
        let newest = inner.order.back().cloned().unwrap_or_default();
        writes.extend(self.retain(inner, &newest));
        drop(guard);
        self.persist(writes);
        Ok(pending)
    }

    /// Queues a restored job with its input made again; `false` if it was cancelled meanwhile
    /// (or forgotten), and the input is dropped.
    pub fn requeue(&self, id: &str, input: JobInput) -> bool {
        let mut inner = self.lock();
        let Some(job) = inner.jobs.get_mut(id) else {
            return false;
        };
        if job.rec.state != JobState::Queued {
            return false;
        }
        job.input = Some(input);
        inner.queue.push_back(id.to_string());
        drop(inner);
        self.ready.notify_one();
        true
    }

    /// Fails a restored job whose upload no longer imports (the server's limits changed).
    pub fn fail_restored(&self, id: &str, error: &ApiError) {
        let mut inner = self.lock();
        let Some(job) = inner.jobs.get_mut(id) else {
            return;
        };
        if job.rec.state != JobState::Queued {
            return;
        }
        job.rec.fail(format!(
            "after a restart its upload could not be prepared again: {error}"
        ));
        let write = self.record_write(id, &job.rec);
        drop(inner);
        self.persist(write.into_iter().collect());
    }

    /// Whether job `id` is still waiting (a restored job's preparation gives up otherwise).
    pub fn waiting(&self, id: &str) -> bool {
        let inner = self.lock();
        !inner.closed
            && inner
                .jobs
                .get(id)
                .is_some_and(|j| j.rec.state == JobState::Queued)
    }
}

impl Jobs for JobStore {
    /// Whether a job would be admitted now (an early check, before the upload is parsed).
    fn admissible(&self) -> Result<(), ApiError> {
        let inner = self.lock();
        self.check_admission(&inner)
    }

    /// Seconds a client refused for want of room should wait: the recent mean job time.
    fn retry_after(&self) -> u64 {
        retry_after(&self.lock())
    }

    /// Queues a validated job and returns its id. With a durable store the job and its
    /// `upload` (what a restart solves again; `None` for a relight) are durable first.
    fn submit(&self, input: JobInput, upload: Option<&Upload<&[u8]>>) -> Result<String, ApiError> {
        self.admissible()?;
        let id = uuid::Uuid::new_v4().simple().to_string();
        let rec = Record::queued(&input);
        if let Some(durable) = &self.durable {
            let version = self.version.fetch_add(1, Ordering::Relaxed);
            let record = serde_json::to_string(&rec).unwrap_or_default();
            durable
                .insert(&id, version, &record, upload)
                .map_err(|e| ApiError::Store(e.to_string()))?;
        }
        let mut inner = self.lock();
        if let Err(e) = self.check_admission(&inner) {
            drop(inner);
            self.persist(vec![Write::Forget(id)]);
            return Err(e);
        }
        let job = Job {
            rec,
            params: input.params,
            control: Control::default(),
            input: Some(input),
            result: None,
        };
        inner.jobs.insert(id.clone(), job);
        inner.order.push_back(id.clone());
        inner.queue.push_back(id.clone());
        let writes = self.retain(&mut inner, &id);
        drop(inner);
        self.ready.notify_one();
        self.persist(writes);
        Ok(id)
    }

    /// Blocks until a job is queued, marks it running and hands it out; `None` once the
    /// store is closed.
    fn next(&self) -> Option<Claim> {
        let mut inner = self.lock();
        loop {
            if inner.closed {
                return None;
            }
            if let Some(id) = inner.queue.pop_front() {
                let Some(job) = inner.jobs.get_mut(&id) else {
                    continue;
                };
                let Some(input) = job.input.take() else {
                    continue;
                };
                job.rec.set(JobState::Running);
                job.rec.started_at = Some(SystemTime::now());
                let control = job.control.clone();
                let write = self.record_write(&id, &job.rec);
                drop(inner);
                self.persist(write.into_iter().collect());
                return Some(Claim {
                    id,
                    work: Work::Ready(Box::new(input)),
                    control,
                });
            }
            inner = self.ready.wait(inner).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Records how a running job ended and its measured peak memory. A job cancelled
    /// meanwhile stays cancelled and its result is dropped. With a durable store the result
    /// and the finished record are written before the job shows as finished.
    fn finish(&self, id: &str, mut outcome: Outcome, took: Duration, peak: Option<u64>) {
        if let (Some(durable), Outcome::Succeeded { result, .. }) = (&self.durable, &outcome) {
            if let Err(e) = durable.put_result(id, &stored_result(result)) {
                tracing::error!(job = %id, error = %e, "the result could not be stored");
                outcome = Outcome::Failed {
                    title: "Store error".into(),
                    detail: format!("the result could not be stored: {e}"),
                };
            }
        }
        // The job as it will be, made under the lock, written, then shown (unless cancelled
        // meanwhile, whose own later write then wins).
        let (mut rec, write) = {
            let mut inner = self.lock();
            let inner = &mut *inner;
            inner.mean_job_secs = 0.8 * inner.mean_job_secs + 0.2 * took.as_secs_f64();
            let Some(job) = inner.jobs.get_mut(id) else {
                return;
            };
            job.rec.progress = job.control.progress.snapshot();
            job.rec.memory.peak_bytes = peak;
            if job.rec.state != JobState::Running {
                return;
            }
            let mut rec = job.rec.clone();
            rec.conclude(&mut outcome);
            let write = self.record_write(id, &rec);
            (rec, write)
        };
        self.persist(write.into_iter().collect());
        let mut guard = self.lock();
        let inner = &mut *guard;
        let Some(job) = inner.jobs.get_mut(id) else {
            return;
        };
        if job.rec.state != JobState::Running {
            return;
        }
        rec.progress = job.rec.progress;
        rec.memory = job.rec.memory;
        job.rec = rec;
        if let Outcome::Succeeded { result, .. } = outcome {
            inner.result_bytes += result.bytes();
            job.result = Some(result);
        }
        let writes = self.retain(inner, id);
        drop(guard);
        self.persist(writes);
    }

    /// `DELETE`: cancels a queued or running job (its status becomes `cancelled` at once, and
    /// a running solve stops within one batch of shots); forgets a finished one and its result.
    fn delete(&self, id: &str) -> Result<(), ApiError> {
        let mut inner = self.lock();
        let job = inner
            .jobs
            .get_mut(id)
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))?;
        let write = if job.rec.state.finished() {
            let freed = job.result.as_ref().map_or(0, JobResult::bytes);
            inner.result_bytes -= freed;
            inner.jobs.remove(id);
            inner.order.retain(|j| j != id);
            self.durable.as_ref().map(|_| Write::Forget(id.to_string()))
        } else {
            cancel(job, "cancelled by DELETE");
            let write = self.record_write(id, &job.rec);
            inner.queue.retain(|j| j != id);
            write
        };
        drop(inner);
        self.persist(write.into_iter().collect());
        Ok(())
    }

    /// Stops admission and cancels every queued and running job (the shutdown path); the
    /// workers' `next` returns `None` from now on. With a durable store the cancellations are
    /// not written: the jobs run again when a server starts on the same store.
    fn close(&self) {
        let mut inner = self.lock();
        inner.closed = true;
        inner.queue.clear();
        let why = if self.durable.is_some() {
            "stopped: the server shut down; the job runs again when it starts on the same store"
        } else {
            "cancelled: the server shut down"
        };
        for job in inner.jobs.values_mut() {
            if !job.rec.state.finished() {
                cancel(job, why);
            }
        }
        drop(inner);
        self.ready.notify_all();
    }

    /// The newest succeeded job with `key` whose result is still held (a cache hit).
    fn cached(&self, key: &str) -> Option<String> {
        let inner = self.lock();
        inner
            .order
            .iter()
            .rev()
            .find(|id| {
                inner.jobs.get(*id).is_some_and(|j| {
                    j.rec.state == JobState::Succeeded
                        && j.result.is_some()
                        && j.rec.key.as_deref() == Some(key)
                })
            })
            .cloned()
    }

    /// A new job answered at once by `source`'s result (a cache hit): already `succeeded`,
    /// with `cached_from` in its status. With a durable store its record and result are
    /// durable before it is visible. `None` when `source` no longer holds a result (it
    /// expired or was deleted since it was looked up): then solve.
    fn submit_cached(
        &self,
        source: &str,
        key: String,
        params: SolveParams,
        given: Given,
    ) -> Result<Option<String>, ApiError> {
        let (rec, result) = {
            let inner = self.lock();
            if inner.closed {
                return Err(ApiError::ShuttingDown);
            }
            let Some(job) = inner.jobs.get(source) else {
                return Ok(None);
            };
            let Some(result) = job.result.clone() else {
                return Ok(None);
            };
            let rec = Record::cache_hit(source, &job.rec, key, given);
            (rec, result)
        };
        let id = uuid::Uuid::new_v4().simple().to_string();
        if let Some(durable) = &self.durable {
            let version = self.version.fetch_add(1, Ordering::Relaxed);
            let record = serde_json::to_string(&rec).unwrap_or_default();
            durable
                .insert(&id, version, &record, None)
                .and_then(|()| durable.put_result(&id, &stored_result(&result)))
                .map_err(|e| ApiError::Store(e.to_string()))?;
        }
        let mut guard = self.lock();
        let inner = &mut *guard;
        inner.result_bytes += result.bytes();
        inner.jobs.insert(
            id.clone(),
            Job {
                rec,
                params,
                control: Control::default(),
                input: None,
                result: Some(result),
            },
        );
        inner.order.push_back(id.clone());
        let writes = self.retain(inner, &id);
        drop(guard);
        self.persist(writes);
        Ok(Some(id))
    }

    /// The job status document of API.md.
    fn status(&self, id: &str) -> Result<serde_json::Value, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        Ok(status_view(id, job))
    }

    /// What job `id` has done since its state number `after` (0: from the start).
    fn events(&self, id: &str, after: usize) -> Result<EventsView, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        let live = (job.rec.state == JobState::Running).then(|| job.control.progress.snapshot());
        Ok(EventsView::of(id, &job.rec, &job.params, live, after))
    }

    /// Every job's status, oldest first; only those in `state` when given.
    fn list(&self, state: Option<JobState>) -> Result<Vec<serde_json::Value>, ApiError> {
        let inner = self.lock();
        Ok(inner
            .order
            .iter()
            .filter_map(|id| inner.jobs.get(id).map(|j| (id, j)))
            .filter(|(_, j)| state.is_none_or(|s| j.rec.state == s))
            .map(|(id, j)| status_view(id, j))
            .collect())
    }

    /// A finished job's result (or why there is none).
    fn result(&self, id: &str) -> Result<JobResult, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        match (&job.result, job.rec.state) {
            (Some(r), _) => Ok(r.clone()),
            (None, JobState::Expired) => Err(ApiError::Expired(id.to_string())),
            (None, _) => Err(ApiError::NotFinished(not_finished(id, &job.rec))),
        }
    }

    /// A job's form-factor download and its media type.
    fn form_factors(&self, id: &str) -> Result<(Bytes, &'static str), ApiError> {
        let asked = {
            let inner = self.lock();
            let job = inner.job(id)?;
            job.params.form_factors
        };
        if !asked {
            return Err(ApiError::NoFormFactors(id.to_string()));
        }
        let result = self.result(id)?;
        result
            .form_factors
            .ok_or_else(|| ApiError::Internal(format!("job {id} lost its form factors")))
    }

    /// What a relight of job `id` starts from, with its parameters: 404 for no such job,
    /// 409 before it succeeds or when it kept no transport (or lost it to a restart), 410
    /// once its result expired.
    fn kept(&self, id: &str) -> Result<(Kept, SolveParams, Given), ApiError> {
        let (params, given) = {
            let inner = self.lock();
            let job = inner.job(id)?;
            if !job.params.keep_transport {
                return Err(ApiError::NoTransport(id.to_string()));
            }
            (job.params, job.rec.given.clone())
        };
        let kept = self
            .result(id)?
            .kept
            .ok_or_else(|| ApiError::TransportLost(id.to_string()))?;
        Ok((kept, params, given))
    }

    /// (queued, running) counts.
    fn load(&self) -> Result<(usize, usize), ApiError> {
        let inner = self.lock();
        let running = inner
            .jobs
            .values()
            .filter(|j| j.rec.state == JobState::Running)
            .count();
        // Counted by state, not by the queue: a restored job waiting to be meshed again is
        // queued before it joins the queue.
        let queued = inner
            .jobs
            .values()
            .filter(|j| j.rec.state == JobState::Queued)
            .count();
        Ok((queued, running))
    }
}

impl Inner {
    /// Job `id`, or the 404 that says there is none.
    fn job(&self, id: &str) -> Result<&Job, ApiError> {
        self.jobs
            .get(id)
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))
    }
}

/// What `GET /v1/jobs/{id}/events` sends next ([`Jobs::events`]).
pub struct EventsView {
    /// The states entered since the one asked after: `(number, state, when)`, numbered from 1.
    pub states: Vec<(usize, JobState, String)>,
    /// The progress now, while the job runs.
    pub progress: Option<ProgressSnapshot>,
    /// The status, once the job is finished.
    pub last: Option<serde_json::Value>,
}

impl EventsView {
    /// Job `id`'s events after its state number `after`, with `live` progress while it runs.
    pub(super) fn of(
        id: &str,
        rec: &Record,
        params: &SolveParams,
        live: Option<ProgressSnapshot>,
        after: usize,
    ) -> EventsView {
        let states = rec
            .history
            .iter()
            .enumerate()
            .skip(after)
            .map(|(k, &(state, at))| (k + 1, state, stamp(at)))
            .collect();
        let running = rec.state == JobState::Running;
        EventsView {
            states,
            progress: running.then(|| live.unwrap_or(rec.progress)),
            last: rec
                .state
                .finished()
                .then(|| record_view(id, rec, params, None)),
        }
    }
}

fn retry_after(inner: &Inner) -> u64 {
    inner.mean_job_secs.ceil().clamp(1.0, 3600.0) as u64
}

fn cancel(job: &mut Job, why: &str) {
    job.control
        .cancel
        .store(true, std::sync::atomic::Ordering::Relaxed);
    job.rec.cancel(why);
    job.input = None;
}

pub(super) fn not_finished(id: &str, rec: &Record) -> String {
    match (rec.state, &rec.error) {
        (JobState::Failed, Some(e)) => format!("job {id} failed: {}; it has no result", e.detail),
        (JobState::Queued | JobState::Running, _) => {
            format!(
                "job {id} is {}; poll its status until it has succeeded",
                rec.state.name()
            )
        }
        _ => format!("job {id} is {}; it has no result", rec.state.name()),
    }
}

/// Drops the oldest results (never `keep`'s) until the kept bytes fit the budget; returns
/// the jobs that expired.
fn evict_results(inner: &mut Inner, keep: &str, budget: usize) -> Vec<String> {
    let mut expired = Vec::new();
    let mut k = 0;
    while inner.result_bytes > budget && k < inner.order.len() {
        let id = &inner.order[k];
        k += 1;
        if id == keep {
            continue;
        }
        if let Some(job) = inner.jobs.get_mut(id) {
            if let Some(r) = job.result.take() {
                inner.result_bytes -= r.bytes();
                job.rec.set(JobState::Expired);
                tracing::info!(job = %id, bytes = r.bytes(), "result expired (result budget)");
                expired.push(id.clone());
            }
        }
    }
    expired
}

/// Forgets the oldest finished records beyond `history`; returns their ids.
fn forget_old_records(inner: &mut Inner, history: usize) -> Vec<String> {
    let mut forgotten = Vec::new();
    let mut k = 0;
    while inner.jobs.len() > history && k < inner.order.len() {
        let finished = inner
            .jobs
            .get(&inner.order[k])
            .is_none_or(|j| j.rec.state.finished());
        if finished {
            let id = inner.order.remove(k).unwrap_or_default();
            if let Some(r) = inner.jobs.remove(&id).and_then(|j| j.result) {
                inner.result_bytes -= r.bytes();
            }
            forgotten.push(id);
        } else {
            k += 1;
        }
    }
    forgotten
}

#[derive(Serialize)]
struct Links {
    #[serde(rename = "self")]
    this: String,
    result: String,
    /// Its progress as Server-Sent Events (an extension).
    events: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    form_factors: Option<String>,
    /// Where to relight it (a job that keeps its transport).
    #[serde(skip_serializing_if = "Option::is_none")]
    relight: Option<String>,
    /// The job it relights.
    #[serde(skip_serializing_if = "Option::is_none")]
    parent: Option<String>,
}

impl Links {
    pub fn of(id: &str, params: &SolveParams, parent: Option<&str>) -> Self {
        Links {
            this: format!("/v1/jobs/{id}"),
            result: format!("/v1/jobs/{id}/result"),
            events: format!("/v1/jobs/{id}/events"),
            form_factors: params
                .form_factors
                .then(|| format!("/v1/jobs/{id}/form-factors")),
            relight: params
                .keep_transport
                .then(|| format!("/v1/jobs/{id}/relight")),
            parent: parent.map(|p| format!("/v1/jobs/{p}")),
        }
    }
}

/// The `links` object of a job.
pub fn links(id: &str, params: &SolveParams, parent: Option<&str>) -> serde_json::Value {
    serde_json::to_value(Links::of(id, params, parent)).unwrap_or_default()
}

#[derive(Serialize)]
struct StatusView<'a> {
    id: &'a str,
    status: JobState,
    created_at: String,
    started_at: Option<String>,
    finished_at: Option<String>,
    params: &'a SolveParams,
    plan: &'a Plan,
    progress: ProgressSnapshot,
    stats: &'a Stats,
    /// Why the solve stopped (an extension): converged, max_shots, time_limit, ….
    #[serde(skip_serializing_if = "Option::is_none")]
    stop: Option<StopReason>,
    /// What the importer skipped and how the solve fell short (an extension).
    warnings: &'a [String],
    error: Option<&'a JobError>,
    memory: MemoryView,
    /// The job this one relights (an extension).
    #[serde(skip_serializing_if = "Option::is_none")]
    parent: Option<&'a str>,
    /// Every state it has been in, oldest first (an extension).
    history: Vec<HistoryView>,
    /// Whether a succeeded job's result answered it at once (the result cache; an
    /// extension), and which.
    cached: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    cached_from: Option<&'a str>,
    /// The process running it or that ran it, `host:pid` (a farm's; an extension).
    #[serde(skip_serializing_if = "Option::is_none")]
    worker: Option<&'a str>,
    links: Links,
}

#[derive(Serialize)]
struct HistoryView {
    status: JobState,
    at: String,
}

fn status_view(id: &str, job: &Job) -> serde_json::Value {
    let live = (job.rec.state == JobState::Running).then(|| job.control.progress.snapshot());
    record_view(id, &job.rec, &job.params, live)
}

/// The status of job `id` from its record, with `live` progress while it runs.
pub(super) fn record_view(
    id: &str,
    rec: &Record,
    params: &SolveParams,
    live: Option<ProgressSnapshot>,
) -> serde_json::Value {
    let progress = live.unwrap_or(rec.progress);
    let view = StatusView {
        id,
        status: rec.state,
        created_at: stamp(rec.created_at),
        started_at: rec.started_at.map(stamp),
        finished_at: rec.finished_at.map(stamp),
        params,
        plan: &rec.plan,
        progress,
        stats: &rec.stats,
        stop: rec.stop,
        warnings: &rec.warnings,
        error: rec.error.as_ref(),
        memory: rec.memory,
        parent: rec.parent.as_deref(),
        history: rec
            .history
            .iter()
            .map(|&(status, at)| HistoryView {
                status,
                at: stamp(at),
            })
            .collect(),
        cached: rec.cached_from.is_some(),
        cached_from: rec.cached_from.as_deref(),
        worker: rec.worker.as_deref(),
        links: Links::of(id, params, rec.parent.as_deref()),
    };
    serde_json::to_value(view).unwrap_or_default()
}
