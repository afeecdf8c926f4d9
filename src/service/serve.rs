//! The running service: its configuration, its workers and rayon pool, and the server loop
//! with graceful shutdown.

use std::future::Future;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use super::auth::Token;
use super::budget::{Budget, Reservation};
use super::farm::Farm;
use super::jobs::{JobStore, Jobs, Pending, StoreLimits};
use super::store::{Durable, Sqlite};
use super::upload::{Admission, Find, Preparer};
use super::worker::{self, JobHook};

/// Where the jobs live.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum StoreConfig {
    /// In memory only: a restart forgets every job (tests, throw-away servers).
    #[default]
    Memory,
    /// SQLite in this data directory (created on first start): jobs, uploads and results
    /// outlive the process.
    Sqlite(std::path::PathBuf),
    /// A bake farm's database on a PostgreSQL server (a `postgres://` URL): the queue, the
    /// uploads and the results that every `serve` and `worker` process on it shares.
    Postgres(String),
}

impl StoreConfig {
    /// What logs and messages call it (never with a password).
    pub fn describe(&self) -> String {
        match self {
            StoreConfig::Memory => "in memory".into(),
            StoreConfig::Sqlite(dir) => format!("SQLite in {}", dir.display()),
            StoreConfig::Postgres(url) => format!("PostgreSQL {}", super::farm::redact(url)),
        }
    }
}

/// How the service runs (the `serve` flags).
#[derive(Clone)]
pub struct Config {
    /// Threads of the solver's rayon pool, and jobs solved at once.
    pub workers: usize,
    /// Largest upload, in bytes (413 beyond).
    pub max_upload_bytes: usize,
    /// Jobs waiting for a worker (429 beyond).
    pub queue: usize,
    /// Bytes of finished results kept in memory; beyond it the oldest are dropped and their
    /// jobs become `expired`.
    pub result_budget_bytes: usize,
    /// Job records kept; beyond it the oldest finished ones are forgotten (404).
    pub history: usize,
    /// Bytes that uploads being read, scenes being prepared and accepted jobs may hold
    /// together, by their estimates (`429` with `Retry-After` beyond; a job whose estimate
    /// alone exceeds it is a `400`). Finished results are under `result_budget_bytes` instead.
    pub memory_budget_bytes: u64,
    /// Uploads imported, validated and meshed at once (each on a blocking thread); a request
    /// that finds none free within [`ADMISSION_WAIT`] gets a `429`.
    pub admissions: usize,
    /// Called before each solve (see [`JobHook`]).
    pub hook: Option<JobHook>,
    /// Where the jobs live.
    pub store: StoreConfig,
    /// The bearer token every request but `/healthz` and the page's files must carry
    /// (`401` otherwise); `None`: no check.
    pub token: Option<Token>,
    /// The solver version in the result cache's keys ([`SOLVER_VERSION`]): a stored result
    /// made by another version never answers.
    pub solver_version: String,
}

/// What the result cache's keys say made a result: the crate's version and the solver's
/// revision, which a change that alters any result bumps (2: contact meshing; 3: the bit
/// buffer's runs at N = 2048 read from the rows' polynomials, within 8e-13 / N of the
/// tables, 2026-12-24; 6: the resolution follows an explicit finer element size; 8: baked
/// vertex colours from a quadratic fit at every point, each surface's light conserved, and
/// in the kept asset too, 2026-12-25).
pub const SOLVER_VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), "+solver.8");

/// How long an upload waits for an admission slot before it is refused: long enough to ride
/// out another upload's meshing (seconds at the element limit), short enough that a client is
/// told to come back rather than left hanging.
pub const ADMISSION_WAIT: std::time::Duration = std::time::Duration::from_secs(10);

/// The default memory budget: half of the machine's memory (`MemTotal`), so that the budget
/// plus the result budget and the process's own code stay well inside it; 4 GiB where the
/// machine's size cannot be read.
pub fn default_memory_budget() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        let line = m.lines().find(|l| l.starts_with("MemTotal:"))?;
        let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kib * 1024)
    });
    total.map_or(4 << 30, |t| t / 2)
}

impl Default for Config {
    fn default() -> Self {
        Config {
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
            max_upload_bytes: 256 << 20,
            queue: 64,
            result_budget_bytes: 1 << 30,
            history: 10_000,
            memory_budget_bytes: default_memory_budget(),
            admissions: 2,
            hook: None,
            store: StoreConfig::Memory,
            token: None,
            solver_version: SOLVER_VERSION.to_string(),
        }
    }
}

/// The job store, the workers and the limits the handlers apply.
pub struct Service {
    pub(super) store: Arc<dyn Jobs>,
    pub(super) workers: usize,
    /// The limits, budget and solver version an upload is prepared with.
    pub(super) preparer: Arc<Preparer>,
    pub(super) budget: Arc<Budget>,
    pub(super) admissions: tokio::sync::Semaphore,
    pub(super) token: Option<Token>,
    threads: Mutex<Vec<JoinHandle<()>>>,
}

impl Service {
    /// Opens the store, builds the rayon pool and starts the workers. A local store's jobs
    /// are read back and its queued ones imported and meshed again on a thread of their own,
    /// joining the queue in their order; a farm's are in its database already.
    pub fn start(config: Config) -> std::io::Result<Arc<Service>> {
        let workers = config.workers.max(1);
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(workers)
            .thread_name(|i| format!("hemibake-solve-{i}"))
            // Jobs catch their own panics; this only guards tasks spawned outside a job.
            .panic_handler(|_| tracing::error!("a solver task panicked outside a job"))
            .build()
            .map_err(std::io::Error::other)?;
        let limits = StoreLimits {
            queue: config.queue,
            result_budget: config.result_budget_bytes,
            history: config.history.max(1),
        };
        let budget = Budget::new(config.memory_budget_bytes);
        let preparer = Arc::new(Preparer {
            max_bytes: config.max_upload_bytes,
            threads: workers,
            budget: budget.clone(),
            version: config.solver_version,
        });
        let durable: Option<Box<dyn Durable>> = match &config.store {
            StoreConfig::Memory | StoreConfig::Postgres(_) => None,
            StoreConfig::Sqlite(dir) => {
                Some(Box::new(Sqlite::open(dir).map_err(std::io::Error::other)?))
            }
        };
        let (store, local): (Arc<dyn Jobs>, _) = match &config.store {
            StoreConfig::Postgres(url) => (
                Farm::open(url, limits).map_err(std::io::Error::other)?,
                None,
            ),
            _ => {
                let local = Arc::new(JobStore::new(limits, durable));
                (local.clone(), Some(local))
            }
        };
        tracing::info!(store = %config.store.describe(), "job store opened");
        let pending = match &local {
            Some(local) => local.restore().map_err(std::io::Error::other)?,
            None => Vec::new(),
        };
        let mut threads = worker::start(
            store.clone(),
            Arc::new(pool),
            preparer.clone(),
            workers,
            config.hook,
        )?;
        let service = Arc::new(Service {
            store,
            workers,
            preparer: preparer.clone(),
            budget,
            admissions: tokio::sync::Semaphore::new(config.admissions.max(1)),
            token: config.token,
            threads: Mutex::new(Vec::new()),
        });
        if let (Some(local), false) = (local, pending.is_empty()) {
            tracing::info!(jobs = pending.len(), "restoring queued jobs");
            threads.push(
                std::thread::Builder::new()
                    .name("hemibake-restore".into())
                    .spawn(move || prepare_restored(&local, &preparer, pending))?,
            );
        }
        *service.threads.lock().unwrap_or_else(|p| p.into_inner()) = threads;
        Ok(service)
    }

    /// What [`prepare`] needs from the service for an upload holding `reservation`, with
    /// `find` to look its key up in the result cache (`None`: solve it whatever is stored).
    pub(super) fn admission<'a>(
        &'a self,
        reservation: Reservation,
        retry_after: u64,
        find: Find<'a>,
    ) -> Admission<'a> {
        self.preparer.admission(reservation, retry_after, find)
    }

    /// Runs until SIGINT or SIGTERM without HTTP (`hemibake worker`), then stops as
    /// [`shutdown`](Self::shutdown) does. Blocking.
    pub fn work_until_signalled(&self) -> std::io::Result<()> {
        tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?
            .block_on(shutdown_signal());
        tracing::info!("shutting down: handing running jobs back to the queue");
        self.shutdown();
        Ok(())
    }

    /// Refuses new jobs (503) and cancels the queued and running ones.
    pub fn stop_accepting(&self) {
        self.store.close();
    }

    /// [`stop_accepting`](Self::stop_accepting), then waits for the workers to end (a
    /// running solve stops within one batch of shots). Blocking.
    pub fn shutdown(&self) {
        self.stop_accepting();
        let threads = std::mem::take(&mut *self.threads.lock().unwrap_or_else(|p| p.into_inner()));
        for t in threads {
            let _ = t.join();
        }
    }
}

/// Imports and meshes a local store's restored jobs again, in order, as an upload is; a job
/// the memory budget cannot hold yet waits for room (the workers free it as they finish).
fn prepare_restored(store: &JobStore, preparer: &Preparer, pending: Vec<Pending>) {
    for job in pending {
        match preparer.again(job.upload, &job.given, || store.waiting(&job.id)) {
            Ok(Some(input)) => {
                store.requeue(&job.id, input);
            }
            Ok(None) => {}
            Err(e) => store.fail_restored(&job.id, &e),
        }
    }
}

/// Serves `service` on `listener` until `shutdown` completes; then stops accepting jobs,
/// cancels running ones, lets in-flight requests finish and waits for the workers.
pub async fn serve(
    listener: tokio::net::TcpListener,
    service: Arc<Service>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let app = super::app(service.clone());
    let stopping = service.clone();
    axum::serve(listener, app)
        .with_graceful_shutdown(async move {
            shutdown.await;
            tracing::info!("shutting down: cancelling jobs, finishing requests");
            // Off the async runtime: a farm's store hands its jobs back through blocking
            // database calls, which must not run on a runtime thread.
            if let Err(e) = tokio::task::spawn_blocking(move || stopping.stop_accepting()).await {
                tracing::error!(error = %e, "stopping the jobs failed");
            }
        })
        .await?;
    tokio::task::spawn_blocking(move || service.shutdown())
        .await
        .map_err(std::io::Error::other)?;
    tracing::info!("stopped");
    Ok(())
}

/// Completes on SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    let interrupt = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = interrupt => {},
        _ = terminate => {},
    }
}
