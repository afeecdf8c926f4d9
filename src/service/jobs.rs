//! The job store: every job's state, the FIFO queue the workers take from, and the finished
//! results, all behind one mutex so that admission, cancellation and eviction are atomic.
//! Critical sections are short (no solving, no encoding, no I/O under the lock).

use std::collections::{HashMap, VecDeque};
use std::sync::{Condvar, Mutex, MutexGuard};
use std::time::{Duration, SystemTime};

use axum::body::Bytes;
use serde::Serialize;

use super::budget::Reservation;
use super::problem::ApiError;
use crate::bake::Stats;
use crate::mesh::Mesh;
use crate::params::SolveParams;
use crate::plan::Plan;
use crate::scene::Scene;
use crate::solver::{Control, MemoryEstimate, ProgressSnapshot, StopReason, Transport};
use std::sync::Arc;

/// A job's state (API.md's `status`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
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
}

impl JobState {
    pub fn finished(self) -> bool {
        !matches!(self, JobState::Queued | JobState::Running)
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
        }
    }
}

/// What a worker needs to run a job: the imported scene, its mesh and the parameters, all
/// validated when the job was accepted.
pub struct JobInput {
    pub scene: Scene,
    pub mesh: Mesh,
    pub params: SolveParams,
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
        params: SolveParams,
        estimate: MemoryEstimate,
        reservation: Reservation,
        relight: Option<(String, Arc<Transport>)>,
    ) -> JobInput {
        let plan = crate::plan::analyse(&scene, params.force_full);
        JobInput {
            scene,
            mesh,
            params,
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
#[derive(Clone, Copy, Debug, Default, Serialize)]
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
    /// What the result holds against the result budget: the downloads and a kept transport.
    fn bytes(&self) -> usize {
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
#[derive(Clone, Debug, Serialize)]
pub struct JobError {
    pub title: String,
    pub detail: String,
}

struct Job {
    state: JobState,
    /// Every state it has been in, with when it entered it (an extension of API.md's
    /// status, and what `GET /v1/jobs/{id}/events` replays).
    history: Vec<(JobState, SystemTime)>,
    created_at: SystemTime,
    started_at: Option<SystemTime>,
    finished_at: Option<SystemTime>,
    params: SolveParams,
    plan: Plan,
    control: Control,
    input: Option<JobInput>,
    result: Option<JobResult>,
    stats: Stats,
    stop: Option<StopReason>,
    warnings: Vec<String>,
    error: Option<JobError>,
    /// The last progress, kept when the solve is over.
    progress: ProgressSnapshot,
    memory: MemoryView,
    /// The job this one relights.
    parent: Option<String>,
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

/// The jobs of one service.
pub struct JobStore {
    inner: Mutex<Inner>,
    ready: Condvar,
    limits: StoreLimits,
}

fn stamp(t: SystemTime) -> String {
    humantime::format_rfc3339_millis(t).to_string()
}

impl JobStore {
    pub fn new(limits: StoreLimits) -> Self {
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
        }
    }

    /// Poisoning cannot leave the store inconsistent (every update is a few assignments that
    /// cannot panic), so a poisoned lock is taken over rather than propagated.
    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether a job would be admitted now (an early check, before the upload is parsed).
    pub fn admissible(&self) -> Result<(), ApiError> {
        let inner = self.lock();
        self.check_admission(&inner)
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

    /// Seconds a client refused for want of room should wait: the recent mean job time.
    pub fn retry_after(&self) -> u64 {
        retry_after(&self.lock())
    }

    /// Queues a validated job and returns its id.
    pub fn submit(&self, input: JobInput) -> Result<String, ApiError> {
        let mut inner = self.lock();
        self.check_admission(&inner)?;
        let id = uuid::Uuid::new_v4().simple().to_string();
        let job = Job {
            state: JobState::Queued,
            history: vec![(JobState::Queued, SystemTime::now())],
            created_at: SystemTime::now(),
            started_at: None,
            finished_at: None,
            params: input.params,
            plan: input.plan.clone(),
            control: Control::default(),
            stats: Stats {
                patches: input.mesh.patches.len(),
                elements: input.mesh.elements.len(),
                ..Stats::default()
            },
            warnings: input.scene.warnings.clone(),
            memory: MemoryView {
                estimated_bytes: input.estimate.total(),
                input_bytes: input.heap_bytes(),
                peak_bytes: None,
            },
            parent: input.relight.as_ref().map(|r| r.0.clone()),
            input: Some(input),
            result: None,
            stop: None,
            error: None,
            progress: ProgressSnapshot::default(),
        };
        inner.jobs.insert(id.clone(), job);
        inner.order.push_back(id.clone());
        inner.queue.push_back(id.clone());
        forget_old_records(&mut inner, self.limits.history);
        drop(inner);
        self.ready.notify_one();
        Ok(id)
    }

    /// Blocks until a job is queued, marks it running and hands it out; `None` once the
    /// store is closed.
    pub fn next(&self) -> Option<(String, JobInput, Control)> {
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
                job.set(JobState::Running);
                job.started_at = Some(SystemTime::now());
                return Some((id, input, job.control.clone()));
            }
            inner = self.ready.wait(inner).unwrap_or_else(|p| p.into_inner());
        }
    }

    /// Records how a running job ended and its measured peak memory. A job cancelled
    /// meanwhile stays cancelled and its result is dropped.
    pub fn finish(&self, id: &str, outcome: Outcome, took: Duration, peak: Option<u64>) {
        let mut inner = self.lock();
        let inner = &mut *inner;
        inner.mean_job_secs = 0.8 * inner.mean_job_secs + 0.2 * took.as_secs_f64();
        let Some(job) = inner.jobs.get_mut(id) else {
            return;
        };
        job.progress = job.control.progress.snapshot();
        job.memory.peak_bytes = peak;
        if job.state != JobState::Running {
            return;
        }
        job.finished_at = Some(SystemTime::now());
        match outcome {
            Outcome::Succeeded {
                result,
                stats,
                stop,
                warnings,
            } => {
                job.set(JobState::Succeeded);
                job.stats = stats;
                job.stop = stop;
                job.warnings.extend(warnings);
                inner.result_bytes += result.bytes();
                job.result = Some(result);
                evict_results(inner, id, self.limits.result_budget);
            }
            Outcome::Failed { title, detail } => {
                job.set(JobState::Failed);
                job.error = Some(JobError { title, detail });
            }
            Outcome::Cancelled => job.set(JobState::Cancelled),
        }
    }

    /// `DELETE`: cancels a queued or running job (its status becomes `cancelled` at once, and
    /// a running solve stops within one batch of shots); forgets a finished one and its result.
    pub fn delete(&self, id: &str) -> Result<(), ApiError> {
        let mut inner = self.lock();
        let job = inner
            .jobs
            .get_mut(id)
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))?;
        if job.state.finished() {
            let freed = job.result.as_ref().map_or(0, JobResult::bytes);
            inner.result_bytes -= freed;
            inner.jobs.remove(id);
            inner.order.retain(|j| j != id);
        } else {
            cancel(job, "cancelled by DELETE");
            inner.queue.retain(|j| j != id);
        }
        Ok(())
    }

    /// Stops admission and cancels every queued and running job (the shutdown path); the
    /// workers' `next` returns `None` from now on.
    pub fn close(&self) {
        let mut inner = self.lock();
        inner.closed = true;
        inner.queue.clear();
        for job in inner.jobs.values_mut() {
            if !job.state.finished() {
                cancel(job, "cancelled: the server shut down");
            }
        }
        drop(inner);
        self.ready.notify_all();
    }

    /// The job status document of API.md.
    pub fn status(&self, id: &str) -> Result<serde_json::Value, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        Ok(status_view(id, job))
    }

    /// What job `id` has done since its state number `after` (0: from the start).
    pub fn events(&self, id: &str, after: usize) -> Result<EventsView, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        let states = job
            .history
            .iter()
            .enumerate()
            .skip(after)
            .map(|(k, &(state, at))| (k + 1, state, stamp(at)))
            .collect();
        Ok(EventsView {
            states,
            progress: (job.state == JobState::Running).then(|| job.control.progress.snapshot()),
            last: job.state.finished().then(|| status_view(id, job)),
        })
    }

    /// Every job's status, oldest first; only those in `state` when given.
    pub fn list(&self, state: Option<JobState>) -> Vec<serde_json::Value> {
        let inner = self.lock();
        inner
            .order
            .iter()
            .filter_map(|id| inner.jobs.get(id).map(|j| (id, j)))
            .filter(|(_, j)| state.is_none_or(|s| j.state == s))
            .map(|(id, j)| status_view(id, j))
            .collect()
    }

    /// A finished job's result (or why there is none).
    pub fn result(&self, id: &str) -> Result<JobResult, ApiError> {
        let inner = self.lock();
        let job = inner.job(id)?;
        match (&job.result, job.state) {
            (Some(r), _) => Ok(r.clone()),
            (None, JobState::Expired) => Err(ApiError::Expired(id.to_string())),
            (None, state) => Err(ApiError::NotFinished(not_finished(id, job, state))),
        }
    }

    /// A job's form-factor download and its media type.
    pub fn form_factors(&self, id: &str) -> Result<(Bytes, &'static str), ApiError> {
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
    /// 409 before it succeeds or when it kept no transport, 410 once its result expired.
    pub fn kept(&self, id: &str) -> Result<(Kept, SolveParams), ApiError> {
        let params = {
            let inner = self.lock();
            let job = inner.job(id)?;
            if !job.params.keep_transport {
                return Err(ApiError::NoTransport(id.to_string()));
            }
            job.params
        };
        let kept = self
            .result(id)?
            .kept
            .ok_or_else(|| ApiError::NoTransport(id.to_string()))?;
        Ok((kept, params))
    }

    /// (queued, running) counts.
    pub fn load(&self) -> (usize, usize) {
        let inner = self.lock();
        let running = inner
            .jobs
            .values()
            .filter(|j| j.state == JobState::Running)
            .count();
        (inner.queue.len(), running)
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

impl Job {
    fn set(&mut self, state: JobState) {
        self.state = state;
        self.history.push((state, SystemTime::now()));
    }
}

/// What `GET /v1/jobs/{id}/events` sends next ([`JobStore::events`]).
pub struct EventsView {
    /// The states entered since the one asked after: `(number, state, when)`, numbered from 1.
    pub states: Vec<(usize, JobState, String)>,
    /// The progress now, while the job runs.
    pub progress: Option<ProgressSnapshot>,
    /// The status, once the job is finished.
    pub last: Option<serde_json::Value>,
}

fn retry_after(inner: &Inner) -> u64 {
    inner.mean_job_secs.ceil().clamp(1.0, 3600.0) as u64
}

fn cancel(job: &mut Job, why: &str) {
    job.control
        .cancel
        .store(true, std::sync::atomic::Ordering::Relaxed);
    job.set(JobState::Cancelled);
    job.finished_at = Some(SystemTime::now());
    job.input = None;
    job.warnings.push(why.to_string());
}

fn not_finished(id: &str, job: &Job, state: JobState) -> String {
    match (state, &job.error) {
        (JobState::Failed, Some(e)) => format!("job {id} failed: {}; it has no result", e.detail),
        (JobState::Queued | JobState::Running, _) => {
            format!(
                "job {id} is {}; poll its status until it has succeeded",
                state.name()
            )
        }
        _ => format!("job {id} is {}; it has no result", state.name()),
    }
}

/// Drops the oldest results (never `keep`'s) until the kept bytes fit the budget.
fn evict_results(inner: &mut Inner, keep: &str, budget: usize) {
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
                job.set(JobState::Expired);
                tracing::info!(job = %id, bytes = r.bytes(), "result expired (result budget)");
            }
        }
    }
}

/// Forgets the oldest finished records beyond `history`.
fn forget_old_records(inner: &mut Inner, history: usize) {
    let mut k = 0;
    while inner.jobs.len() > history && k < inner.order.len() {
        let finished = inner
            .jobs
            .get(&inner.order[k])
            .is_none_or(|j| j.state.finished());
        if finished {
            let id = inner.order.remove(k).unwrap_or_default();
            if let Some(r) = inner.jobs.remove(&id).and_then(|j| j.result) {
                inner.result_bytes -= r.bytes();
            }
        } else {
            k += 1;
        }
    }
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
    links: Links,
}

#[derive(Serialize)]
struct HistoryView {
    status: JobState,
    at: String,
}

fn status_view(id: &str, job: &Job) -> serde_json::Value {
    let progress = match job.state {
        JobState::Running => job.control.progress.snapshot(),
        _ => job.progress,
    };
    let view = StatusView {
        id,
        status: job.state,
        created_at: stamp(job.created_at),
        started_at: job.started_at.map(stamp),
        finished_at: job.finished_at.map(stamp),
        params: &job.params,
        plan: &job.plan,
        progress,
        stats: &job.stats,
        stop: job.stop,
        warnings: &job.warnings,
        error: job.error.as_ref(),
        memory: job.memory,
        parent: job.parent.as_deref(),
        history: job
            .history
            .iter()
            .map(|&(status, at)| HistoryView {
                status,
                at: stamp(at),
            })
            .collect(),
        links: Links::of(id, &job.params, job.parent.as_deref()),
    };
    serde_json::to_value(view).unwrap_or_default()
}
