//! The bake farm's job store (`--store postgres://…`): jobs, uploads and results live in a
//! PostgreSQL database that any number of `hemibake serve` and `hemibake worker` processes,
//! on any machines, share. The database is the source of truth: a status, a list or a
//! download is read from it, so any process answers any request, and the queue is its
//! `queued` rows, which workers claim with `FOR UPDATE SKIP LOCKED`.
//!
//! A claim is a lease: the claimer's token, its database session (backend pid and start)
//! and an expiry, renewed every [`HEARTBEAT`] by the process running the job (which also
//! writes the job's progress there, and learns from a renewal that fails that the job was
//! cancelled or taken from it). A job whose lease expired, or whose claimer's session is
//! gone (its process died: PostgreSQL ends the session of a killed client at once), is
//! claimed again and run from the start: its history shows `interrupted`, then `queued`.
//! A job's end is recorded only under the lease that claimed it, so however a run and a
//! re-run overlap, one of them completes the job.
//!
//! A relight, and a job that keeps its transport, stay with the process that accepted them
//! (`held`): the transport they start from or keep lives in that process's memory. If that
//! process dies, a job that keeps its transport runs elsewhere like any other, and a relight
//! fails, as after a restart.
//!
//! The URL's password never appears in logs, statuses or errors ([`redact`]).

use std::collections::{HashMap, VecDeque};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, Weak};
use std::time::{Duration, SystemTime};

use axum::body::Bytes;
use postgres::types::ToSql;
use postgres::{Client, GenericClient, NoTls, Row, Statement, Transaction};

use super::jobs::{
    not_finished, record_view, stored_result, Claim, EventsView, Given, JobInput, JobResult,
    JobState, Jobs, Kept, Outcome, Record, StoreLimits, Work, RELIGHT_LOST,
};
use super::problem::ApiError;
use super::store::{StoreError, StoredResult, Upload};
use crate::params::SolveParams;
use crate::solver::{Control, ProgressSnapshot};

/// The schema's version: a database written by a later hemibake is refused. Version 1 (a
/// single server's journal) is upgraded in place.
const SCHEMA_VERSION: i32 = 2;

/// Tables, created on first use and upgraded from version 1 (whose rows carry their state
/// in the record alone). `state` is the record's state, or `held`: queued for the process
/// that owns the lease alone.
const SCHEMA: &str = "
    CREATE TABLE IF NOT EXISTS hemibake_schema (version INTEGER NOT NULL);
    CREATE TABLE IF NOT EXISTS hemibake_jobs (
        seq BIGSERIAL,
        id TEXT PRIMARY KEY,
        version BIGINT NOT NULL DEFAULT 0,
        record TEXT NOT NULL,
        upload_type TEXT,
        upload BYTEA
    );
    ALTER TABLE hemibake_jobs
        ALTER COLUMN version SET DEFAULT 0,
        ADD COLUMN IF NOT EXISTS state TEXT,
        ADD COLUMN IF NOT EXISTS key TEXT,
        ADD COLUMN IF NOT EXISTS owner TEXT,
        ADD COLUMN IF NOT EXISTS owner_pid INTEGER,
        ADD COLUMN IF NOT EXISTS owner_start TIMESTAMPTZ,
        ADD COLUMN IF NOT EXISTS lease_until TIMESTAMPTZ,
        ADD COLUMN IF NOT EXISTS progress TEXT,
        ADD COLUMN IF NOT EXISTS result_bytes BIGINT NOT NULL DEFAULT 0;
    UPDATE hemibake_jobs SET state = record::json->>'state', key = record::json->>'key'
        WHERE state IS NULL;
    CREATE INDEX IF NOT EXISTS hemibake_jobs_state ON hemibake_jobs (state, seq);
    CREATE INDEX IF NOT EXISTS hemibake_jobs_key ON hemibake_jobs (key);
    CREATE TABLE IF NOT EXISTS hemibake_results (
        id TEXT PRIMARY KEY REFERENCES hemibake_jobs(id) ON DELETE CASCADE,
        body BYTEA NOT NULL,
        form_factors BYTEA,
        cameras TEXT NOT NULL
    );
    UPDATE hemibake_jobs j SET result_bytes = length(r.body) + coalesce(length(r.form_factors), 0)
        FROM hemibake_results r WHERE r.id = j.id AND j.result_bytes = 0;
";

/// How long a claim holds without a renewal. A process that is alive renews every
/// [`HEARTBEAT`]; one that died is noticed at once by its session's end, so the lease only
/// matters when a machine drops off the network with its session open: long enough that a
/// database under load does not take jobs from live workers, short enough that a lost
/// machine's jobs run again within a minute.
pub const LEASE: Duration = Duration::from_secs(30);

/// How often a process renews its claims and writes their progress: the delay of a cancel
/// reaching a job running in another process.
pub const HEARTBEAT: Duration = Duration::from_secs(1);

/// How often an idle worker looks for a job another process queued (a job queued by this
/// process wakes its workers at once).
const POLL: Duration = Duration::from_millis(250);

/// Connections a process opens for requests at most (beside its claims' session): enough
/// for its handlers and workers at once; a farm of `n` processes holds up to `n × 17` of the
/// server's `max_connections` (100 by default).
const POOL_SIZE: u32 = 16;

/// How long a request waits for one of the [`POOL_SIZE`] connections (or for the server to
/// accept a new one) before it is answered `503`.
const POOL_WAIT: Duration = Duration::from_secs(10);

type Pool = r2d2::Pool<Manager>;

type Params<'a> = &'a [&'a (dyn ToSql + Sync)];

/// A connection with its prepared statements: a query is parsed once per connection, not
/// on every call (a round trip saved on each statement).
struct Conn {
    client: Client,
    prepared: HashMap<String, Statement>,
}

/// `sql`'s statement on `client`, prepared on first use.
fn statement(
    client: &mut impl GenericClient,
    prepared: &mut HashMap<String, Statement>,
    sql: &str,
) -> Result<Statement, postgres::Error> {
    if let Some(s) = prepared.get(sql) {
        return Ok(s.clone());
    }
    let s = client.prepare(sql)?;
    prepared.insert(sql.to_string(), s.clone());
    Ok(s)
}

impl Conn {
    fn new(client: Client) -> Conn {
        Conn {
            client,
            prepared: HashMap::new(),
        }
    }

    fn execute(&mut self, sql: &str, params: Params<'_>) -> Result<u64, postgres::Error> {
        let s = statement(&mut self.client, &mut self.prepared, sql)?;
        self.client.execute(&s, params)
    }

    fn query(&mut self, sql: &str, params: Params<'_>) -> Result<Vec<Row>, postgres::Error> {
        let s = statement(&mut self.client, &mut self.prepared, sql)?;
        self.client.query(&s, params)
    }

    fn query_one(&mut self, sql: &str, params: Params<'_>) -> Result<Row, postgres::Error> {
        let s = statement(&mut self.client, &mut self.prepared, sql)?;
        self.client.query_one(&s, params)
    }

    fn query_opt(&mut self, sql: &str, params: Params<'_>) -> Result<Option<Row>, postgres::Error> {
        let s = statement(&mut self.client, &mut self.prepared, sql)?;
        self.client.query_opt(&s, params)
    }

    fn transaction(&mut self) -> Result<Tx<'_>, postgres::Error> {
        Ok(Tx {
            tx: self.client.transaction()?,
            prepared: &mut self.prepared,
        })
    }
}

/// A transaction on a [`Conn`], using its prepared statements.
struct Tx<'a> {
    tx: Transaction<'a>,
    prepared: &'a mut HashMap<String, Statement>,
}

impl Tx<'_> {
    fn execute(&mut self, sql: &str, params: Params<'_>) -> Result<u64, postgres::Error> {
        let s = statement(&mut self.tx, self.prepared, sql)?;
        self.tx.execute(&s, params)
    }

    fn query_opt(&mut self, sql: &str, params: Params<'_>) -> Result<Option<Row>, postgres::Error> {
        let s = statement(&mut self.tx, self.prepared, sql)?;
        self.tx.query_opt(&s, params)
    }

    fn commit(self) -> Result<(), postgres::Error> {
        self.tx.commit()
    }
}

/// Opens the pool's connections.
struct Manager {
    config: postgres::Config,
}

impl r2d2::ManageConnection for Manager {
    type Connection = Conn;
    type Error = postgres::Error;

    fn connect(&self) -> Result<Conn, postgres::Error> {
        Ok(Conn::new(self.config.connect(NoTls)?))
    }

    fn is_valid(&self, conn: &mut Conn) -> Result<(), postgres::Error> {
        conn.client.simple_query("").map(drop)
    }

    fn has_broken(&self, conn: &mut Conn) -> bool {
        conn.client.is_closed()
    }
}

/// A claimed row (alias `j`) whose claim no longer holds: its lease expired or its owner's
/// session ended.
const ORPHANED: &str = "(j.lease_until < now() OR j.owner_pid IS NULL OR NOT EXISTS (
    SELECT 1 FROM pg_stat_activity a WHERE a.pid = j.owner_pid AND a.backend_start = j.owner_start))";

/// The finished states, as the `state` column holds them.
const FINISHED: &str = "('succeeded', 'failed', 'cancelled', 'expired')";

/// `url` with any password replaced by `***`, in both of PostgreSQL's forms:
/// `postgres://user:secret@host/db?password=secret` and `host=h password=secret`.
pub fn redact(url: &str) -> String {
    let query_password = |s: &str| -> String {
        s.split_inclusive(['?', '&'])
            .map(|part| match part.strip_prefix("password=") {
                Some(rest) => {
                    let tail = if rest.ends_with('&') { "&" } else { "" };
                    format!("password=***{tail}")
                }
                None => part.to_string(),
            })
            .collect()
    };
    if let Some((scheme, rest)) = url.split_once("://") {
        let end = rest.find(['/', '?']).unwrap_or(rest.len());
        let (authority, tail) = rest.split_at(end);
        let authority = match authority.rsplit_once('@') {
            Some((userinfo, host)) => match userinfo.split_once(':') {
                Some((user, _)) => format!("{user}:***@{host}"),
                None => format!("{userinfo}@{host}"),
            },
            None => authority.to_string(),
        };
        return format!("{scheme}://{authority}{}", query_password(tail));
    }
    url.split_whitespace()
        .map(|kv| {
            if kv.starts_with("password=") {
                "password=***"
            } else {
                kv
            }
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// A job this process claimed (or holds): the claim's token, the job's control, and its
/// record as this process last wrote it (nothing else changes a claimed job's record but a
/// cancel or another claim, which the claim's guard then refuses).
struct Mine {
    token: String,
    control: Control,
    record: Record,
}

/// What this process keeps of the farm's jobs.
struct Local {
    closed: bool,
    /// The jobs it runs or holds, by id.
    mine: HashMap<String, Mine>,
    /// Held jobs waiting for a worker here, in the order accepted.
    held: VecDeque<(String, JobInput)>,
    /// Workers of this process waiting for a job: a job accepted while one waits is held
    /// for it (run here from the input already prepared, without a claim's round trips).
    idle: usize,
    /// Counts the jobs queued or held here, so that a worker does not sleep through one
    /// accepted while it was looking.
    generation: u64,
    /// The farm's queued jobs as last counted, and when: the early admission check (the
    /// insert itself enforces `--queue`).
    counted: Option<(std::time::Instant, usize)>,
    /// Transports of jobs solved here, oldest first, within the result budget.
    kept: VecDeque<(String, Kept)>,
    kept_bytes: usize,
    /// Mean wall time of the last jobs run here, for `Retry-After`.
    mean_job_secs: f64,
}

pub struct Farm {
    url: String,
    /// The URL without its password: what logs and errors show.
    shown: String,
    /// The session whose life marks this process's claims as held (renewals run on it).
    session: Mutex<Conn>,
    /// Its backend pid and start (a pid is reused, the pair is not), written into claims.
    session_id: Mutex<(i32, SystemTime)>,
    /// Connections for requests.
    pool: Pool,
    limits: StoreLimits,
    local: Mutex<Local>,
    wake: Condvar,
    /// This process, as a job status's `worker` shows it: `host:pid`.
    name: String,
}

/// What a row's `state` column says of a job's state.
fn column(state: JobState) -> &'static str {
    state.name()
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "localhost".into())
}

impl Farm {
    /// Connects to `url`, creates or upgrades the tables, and starts the thread that renews
    /// this process's claims.
    pub fn open(url: &str, limits: StoreLimits) -> Result<Arc<Farm>, StoreError> {
        let shown = redact(url);
        let fail = |message: String| StoreError {
            place: shown.clone(),
            message,
        };
        let mut client = Client::connect(url, NoTls).map_err(|e| fail(e.to_string()))?;
        // Processes starting at once would race to create the tables: one at a time.
        let mut tx = client.transaction().map_err(|e| fail(e.to_string()))?;
        tx.execute(
            "SELECT pg_advisory_xact_lock(hashtext('hemibake schema'))",
            &[],
        )
        .map_err(|e| fail(e.to_string()))?;
        tx.batch_execute(SCHEMA).map_err(|e| fail(e.to_string()))?;
        let found: Option<i32> = tx
            .query_one("SELECT max(version) FROM hemibake_schema", &[])
            .map_err(|e| fail(e.to_string()))?
            .get(0);
        match found {
            Some(v) if v > SCHEMA_VERSION => {
                return Err(fail(format!(
                    "written by a later hemibake (schema {v}; this one reads {SCHEMA_VERSION})"
                )))
            }
            Some(v) if v == SCHEMA_VERSION => {}
            _ => {
                tx.execute("DELETE FROM hemibake_schema", &[])
                    .and_then(|_| {
                        tx.execute(
                            "INSERT INTO hemibake_schema (version) VALUES ($1)",
                            &[&SCHEMA_VERSION],
                        )
                    })
                    .map_err(|e| fail(e.to_string()))?;
            }
        }
        tx.commit().map_err(|e| fail(e.to_string()))?;
        drop(client);
        let (session, session_id) = connect_session(url).map_err(|e| fail(e.to_string()))?;
        let config: postgres::Config = url
            .parse()
            .map_err(|e: postgres::Error| fail(e.to_string()))?;
        let pool = r2d2::Pool::builder()
            .max_size(POOL_SIZE)
            .min_idle(Some(1))
            .connection_timeout(POOL_WAIT)
            // A connection the server dropped is found broken on its return (is_closed);
            // a query on checkout would add a round trip to every request.
            .test_on_check_out(false)
            .build(Manager { config })
            .map_err(|e| fail(e.to_string()))?;
        let farm = Arc::new(Farm {
            url: url.to_string(),
            shown: shown.clone(),
            session: Mutex::new(session),
            session_id: Mutex::new(session_id),
            pool,
            limits,
            local: Mutex::new(Local {
                closed: false,
                mine: HashMap::new(),
                held: VecDeque::new(),
                idle: 0,
                generation: 0,
                counted: None,
                kept: VecDeque::new(),
                kept_bytes: 0,
                mean_job_secs: 1.0,
            }),
            wake: Condvar::new(),
            name: format!("{}:{}", host_name(), std::process::id()),
        });
        let weak = Arc::downgrade(&farm);
        std::thread::Builder::new()
            .name("hemibake-lease".into())
            .spawn(move || heartbeat(weak))
            .map_err(|e| fail(format!("cannot start the lease thread: {e}")))?;
        Ok(farm)
    }

    fn local(&self) -> MutexGuard<'_, Local> {
        self.local.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn error(&self, e: postgres::Error) -> ApiError {
        ApiError::Store(format!("{}: {e}", self.shown))
    }

    /// A connection for a request.
    fn conn(&self) -> Result<r2d2::PooledConnection<Manager>, ApiError> {
        self.pool
            .get()
            .map_err(|e| ApiError::Store(format!("{}: {e}", self.shown)))
    }

    /// The claims' session, connected again if the server dropped it (its claims are then
    /// orphaned, and the next renewal finds out whether another process took them).
    fn session(&self) -> Result<MutexGuard<'_, Conn>, ApiError> {
        let mut client = self.session.lock().unwrap_or_else(|p| p.into_inner());
        if client.client.is_closed() {
            let (c, id) = connect_session(&self.url).map_err(|e| self.error(e))?;
            *client = c;
            *self.session_id.lock().unwrap_or_else(|p| p.into_inner()) = id;
        }
        Ok(client)
    }

    /// The session's (pid, start), as a claim records its owner.
    fn owner(&self) -> (i32, SystemTime) {
        *self.session_id.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Job `id`'s record, its parameters, its `state` column and its last progress.
    fn read(&self, id: &str) -> Result<(Record, SolveParams, Option<ProgressSnapshot>), ApiError> {
        let row = self
            .conn()?
            .query_opt(
                "SELECT record, progress FROM hemibake_jobs WHERE id = $1",
                &[&id],
            )
            .map_err(|e| self.error(e))?
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))?;
        let (rec, params) = parse(id, row.get(0))?;
        let progress = self.progress_of(id, &rec, row.get(1));
        Ok((rec, params, progress))
    }

    /// A running job's progress: live when it runs here, else as its claimer last wrote it.
    fn progress_of(
        &self,
        id: &str,
        rec: &Record,
        written: Option<String>,
    ) -> Option<ProgressSnapshot> {
        if rec.state != JobState::Running {
            return None;
        }
        if let Some(m) = self.local().mine.get(id) {
            return Some(m.control.progress.snapshot());
        }
        written.and_then(|p| serde_json::from_str(&p).ok())
    }

    /// Changes job `id`'s record under a row lock when `guard` (SQL on alias `j`) holds and,
    /// with `owner`, the job is claimed by it, and writes `state` (the column) and the
    /// columns `set` names. `None`: no such row.
    fn change(
        &self,
        client: &mut Conn,
        id: &str,
        (guard, owner): (&'static str, Option<&str>),
        set: &'static str,
        edit: impl FnOnce(&mut Record) -> &'static str,
    ) -> Result<Option<Record>, ApiError> {
        let mut tx = client.transaction().map_err(|e| self.error(e))?;
        let row = tx
            .query_opt(
                &format!(
                    "SELECT record FROM hemibake_jobs j
                     WHERE id = $1 AND {guard} AND ($2::text IS NULL OR owner = $2) FOR UPDATE"
                ),
                &[&id, &owner],
            )
            .map_err(|e| self.error(e))?;
        let Some(row) = row else {
            return Ok(None);
        };
        let (mut rec, _) = parse(id, row.get(0))?;
        let state = edit(&mut rec);
        let record = serde_json::to_string(&rec).unwrap_or_default();
        tx.execute(
            &format!("UPDATE hemibake_jobs SET state = $2, record = $3 {set} WHERE id = $1"),
            &[&id, &state, &record],
        )
        .map_err(|e| self.error(e))?;
        tx.commit().map_err(|e| self.error(e))?;
        Ok(Some(rec))
    }

    /// Claims a held job, else the oldest queued one or one whose claim no longer holds.
    fn claim(&self) -> Result<Option<Claim>, ApiError> {
        // A held job first: only this process runs it.
        loop {
            let Some((id, input)) = self.local().held.pop_front() else {
                break;
            };
            let Some((token, mut rec, control)) = self
                .local()
                .mine
                .get(&id)
                .map(|m| (m.token.clone(), m.record.clone(), m.control.clone()))
            else {
                continue;
            };
            rec.set(JobState::Running);
            rec.started_at = Some(SystemTime::now());
            rec.worker = Some(self.name.clone());
            let record = serde_json::to_string(&rec).unwrap_or_default();
            // On the session, whose commits do not wait for the disk: a claim lost to a crash
            // of the database server leaves the job to be claimed again, which its end's
            // guard makes harmless.
            let n = self
                .session()?
                .execute(
                    "UPDATE hemibake_jobs SET state = 'running', record = $3
                     WHERE id = $1 AND owner = $2 AND state = 'held'",
                    &[&id, &token, &record],
                )
                .map_err(|e| self.error(e))?;
            let mut local = self.local();
            if n == 0 {
                // Deleted, or taken by another process while this one's session was lost.
                local.mine.remove(&id);
                continue;
            }
            if let Some(m) = local.mine.get_mut(&id) {
                m.record = rec;
            }
            return Ok(Some(Claim {
                id,
                work: Work::Ready(Box::new(input)),
                control,
            }));
        }
        let mut c = self.session()?;
        loop {
            let mut tx = c.transaction().map_err(|e| self.error(e))?;
            let row = tx
                .query_opt(
                    &format!(
                        "SELECT id, state, record, upload_type, upload FROM hemibake_jobs j
                         WHERE state = 'queued' OR (state IN ('running', 'held') AND {ORPHANED})
                         ORDER BY seq LIMIT 1 FOR UPDATE SKIP LOCKED"
                    ),
                    &[],
                )
                .map_err(|e| self.error(e))?;
            let Some(row) = row else {
                return Ok(None);
            };
            let id: String = row.get(0);
            let was: String = row.get(1);
            let upload = row
                .get::<_, Option<String>>(3)
                .zip(row.get::<_, Option<Vec<u8>>>(4))
                .map(|(content_type, bytes)| Upload {
                    content_type,
                    bytes,
                });
            let mut rec = match parse(&id, row.get(2)) {
                Ok((rec, _)) => rec,
                Err(e) => {
                    // Unreadable by this version: set aside rather than claimed forever.
                    tracing::error!(job = %id, error = %e, "unreadable job record set aside");
                    tx.execute(
                        "UPDATE hemibake_jobs SET state = 'failed' WHERE id = $1",
                        &[&id],
                    )
                    .and_then(|_| tx.commit())
                    .map_err(|e| self.error(e))?;
                    continue;
                }
            };
            if was != "queued" {
                tracing::info!(job = %id, "its claim lapsed (its process stopped): run here");
                // A held job that had not started is simply queued still.
                if rec.state == JobState::Running {
                    rec.interrupt();
                }
            }
            let runnable = match (upload, &rec.parent) {
                (_, Some(_)) => Err(RELIGHT_LOST),
                (None, None) => Err("its upload is missing from the store"),
                (Some(upload), None) => Ok(upload),
            };
            let upload = match runnable {
                Ok(upload) => upload,
                Err(why) => {
                    rec.fail(why.to_string());
                    let record = serde_json::to_string(&rec).unwrap_or_default();
                    tx.execute(
                        "UPDATE hemibake_jobs SET state = 'failed', record = $2, owner = NULL,
                         upload = NULL, upload_type = NULL WHERE id = $1",
                        &[&id, &record],
                    )
                    .and_then(|_| tx.commit())
                    .map_err(|e| self.error(e))?;
                    continue;
                }
            };
            rec.set(JobState::Running);
            rec.started_at = Some(SystemTime::now());
            rec.worker = Some(self.name.clone());
            let token = uuid::Uuid::new_v4().simple().to_string();
            let record = serde_json::to_string(&rec).unwrap_or_default();
            let (pid, start) = self.owner();
            tx.execute(
                "UPDATE hemibake_jobs SET state = 'running', record = $2, owner = $3,
                     owner_pid = $4, owner_start = $5,
                     lease_until = now() + $6 * interval '1 second', progress = NULL
                 WHERE id = $1",
                &[&id, &record, &token, &pid, &start, &LEASE.as_secs_f64()],
            )
            .map_err(|e| self.error(e))?;
            tx.commit().map_err(|e| self.error(e))?;
            let control = Control::default();
            let given = rec.given.clone();
            self.local().mine.insert(
                id.clone(),
                Mine {
                    token,
                    control: control.clone(),
                    record: rec,
                },
            );
            return Ok(Some(Claim {
                id,
                work: Work::Upload { upload, given },
                control,
            }));
        }
    }

    /// Renews this process's claims and writes their progress; a claim that no longer holds
    /// (cancelled, deleted, or taken by another process) stops its job here.
    fn renew(&self) -> Result<(), ApiError> {
        let mine: Vec<(String, String, ProgressSnapshot)> = self
            .local()
            .mine
            .iter()
            .map(|(id, m)| (id.clone(), m.token.clone(), m.control.progress.snapshot()))
            .collect();
        let mut lost = Vec::new();
        {
            let mut session = self.session()?;
            let (pid, start) = self.owner();
            for (id, token, progress) in &mine {
                let progress = serde_json::to_string(progress).unwrap_or_default();
                let n = session
                    .execute(
                        "UPDATE hemibake_jobs SET lease_until = now() + $3 * interval '1 second',
                             owner_pid = $5, owner_start = $6, progress = $4
                         WHERE id = $1 AND owner = $2 AND state IN ('running', 'held')",
                        &[id, token, &LEASE.as_secs_f64(), &progress, &pid, &start],
                    )
                    .map_err(|e| self.error(e))?;
                if n == 0 {
                    lost.push((id.clone(), token.clone()));
                }
            }
        }
        let mut local = self.local();
        for (id, token) in lost {
            if local.mine.get(&id).is_some_and(|m| m.token == token) {
                tracing::info!(job = %id, "cancelled, deleted or taken elsewhere: stopped here");
                if let Some(m) = local.mine.remove(&id) {
                    m.control.cancel.store(true, Ordering::Relaxed);
                }
                local.held.retain(|(h, _)| *h != id);
            }
        }
        Ok(())
    }

    /// Keeps the database within the result budget and the history (this process's, oldest
    /// first): results beyond the budget expire (never `keep`'s), finished records beyond
    /// the history are forgotten.
    fn retain(&self, keep: &str) -> Result<(), ApiError> {
        let mut c = self.conn()?;
        let over = c
            .query(
                "SELECT id FROM (SELECT id, sum(result_bytes) OVER (ORDER BY seq DESC) AS upto
                     FROM hemibake_jobs WHERE state = 'succeeded') s
                 WHERE upto > $1::bigint AND id <> $2",
                &[&(self.limits.result_budget as i64), &keep],
            )
            .map_err(|e| self.error(e))?;
        let mut dropped = Vec::new();
        for row in over {
            let id: String = row.get(0);
            let expired = self.change(
                &mut c,
                &id,
                ("state = 'succeeded'", None),
                ", result_bytes = 0",
                |rec| {
                    rec.set(JobState::Expired);
                    "expired"
                },
            )?;
            if expired.is_some() {
                c.execute("DELETE FROM hemibake_results WHERE id = $1", &[&id])
                    .map_err(|e| self.error(e))?;
                tracing::info!(job = %id, "result expired (result budget)");
                dropped.push(id);
            }
        }
        let forgotten = c
            .query(
                &format!(
                    "DELETE FROM hemibake_jobs WHERE id IN (
                         SELECT id FROM hemibake_jobs WHERE state IN {FINISHED} ORDER BY seq
                         LIMIT greatest((SELECT count(*) FROM hemibake_jobs) - $1::bigint, 0))
                     RETURNING id"
                ),
                &[&(self.limits.history as i64)],
            )
            .map_err(|e| self.error(e))?;
        dropped.extend(forgotten.iter().map(|r| r.get::<_, String>(0)));
        self.forget(&dropped);
        Ok(())
    }

    /// Drops the transports kept here for `ids` (deleted, expired or forgotten jobs).
    fn forget<S: AsRef<str>>(&self, ids: &[S]) {
        if ids.is_empty() {
            return;
        }
        let mut local = self.local();
        let before = local.kept.len();
        local
            .kept
            .retain(|(k, _)| !ids.iter().any(|id| id.as_ref() == k));
        if local.kept.len() != before {
            local.kept_bytes = local.kept.iter().map(|(_, k)| kept_bytes(k)).sum();
        }
    }

    /// Keeps a transport solved here for relights, within the result budget.
    fn keep(&self, id: &str, kept: Kept) {
        let mut local = self.local();
        local.kept_bytes += kept_bytes(&kept);
        local.kept.push_back((id.to_string(), kept));
        while local.kept_bytes > self.limits.result_budget && local.kept.len() > 1 {
            if let Some((_, k)) = local.kept.pop_front() {
                local.kept_bytes -= kept_bytes(&k);
            }
        }
    }

    /// Records the end of a run under its claim (one statement: the record, and the result
    /// with it); `false` when the claim no longer held.
    fn conclude(
        &self,
        id: &str,
        mine: Mine,
        outcome: &mut Outcome,
        peak: Option<u64>,
    ) -> Result<bool, ApiError> {
        let Mine {
            token,
            control,
            record: mut rec,
        } = mine;
        rec.progress = control.progress.snapshot();
        rec.memory.peak_bytes = peak;
        rec.conclude(outcome);
        let record = serde_json::to_string(&rec).unwrap_or_default();
        let state = column(rec.state);
        const END: &str = "UPDATE hemibake_jobs SET state = $3, record = $4, result_bytes = $5,
                 upload = NULL, upload_type = NULL, owner = NULL, owner_pid = NULL,
                 owner_start = NULL, lease_until = NULL, progress = NULL
             WHERE id = $1 AND owner = $2 AND state = 'running'";
        let mut c = self.conn()?;
        let n = match &*outcome {
            Outcome::Succeeded { result, .. } => {
                let r = stored_result(result);
                let bytes = (r.body.len() + r.form_factors.map_or(0, <[u8]>::len)) as i64;
                c.execute(
                    &format!(
                        "WITH ended AS ({END} RETURNING id)
                         INSERT INTO hemibake_results (id, body, form_factors, cameras)
                         SELECT id, $6, $7, $8 FROM ended
                         ON CONFLICT (id) DO UPDATE SET body = excluded.body,
                             form_factors = excluded.form_factors, cameras = excluded.cameras"
                    ),
                    &[
                        &id,
                        &token,
                        &state,
                        &record,
                        &bytes,
                        &r.body,
                        &r.form_factors,
                        &r.cameras,
                    ],
                )
            }
            _ => c.execute(END, &[&id, &token, &state, &record, &0i64]),
        }
        .map_err(|e| self.error(e))?;
        Ok(n > 0)
    }

    /// The early admission check: the farm's queued jobs, counted at most every [`POLL`].
    fn room(&self) -> Result<(), ApiError> {
        let fresh = self
            .local()
            .counted
            .filter(|(at, _)| at.elapsed() < POLL)
            .map(|(_, n)| n);
        let queued = match fresh {
            Some(n) => n,
            None => {
                let n: i64 = self
                    .conn()?
                    .query_one(
                        "SELECT count(*) FROM hemibake_jobs WHERE state IN ('queued', 'held')",
                        &[],
                    )
                    .map_err(|e| self.error(e))?
                    .get(0);
                self.local().counted = Some((std::time::Instant::now(), n as usize));
                n as usize
            }
        };
        if queued >= self.limits.queue {
            return Err(self.queue_full());
        }
        Ok(())
    }

    fn queue_full(&self) -> ApiError {
        ApiError::QueueFull {
            capacity: self.limits.queue,
            retry_after: self.retry_after(),
        }
    }
}

/// Heap a kept transport holds.
fn kept_bytes(k: &Kept) -> usize {
    k.transport.bytes() as usize
}

/// A record and its parameters (an unreadable one is a store fault, named).
fn parse(id: &str, record: String) -> Result<(Record, SolveParams), ApiError> {
    let rec: Record = serde_json::from_str(&record)
        .map_err(|e| ApiError::Internal(format!("job {id}: unreadable record: {e}")))?;
    let params = rec
        .given
        .params()
        .map_err(|e| ApiError::Internal(format!("job {id}: its parameters: {e}")))?;
    Ok((rec, params))
}

/// Connects the claims' session and reads its (pid, start). Its commits need not wait for
/// the disk: a renewal lost to a crash of the database server is one the next renews again.
fn connect_session(url: &str) -> Result<(Conn, (i32, SystemTime)), postgres::Error> {
    let mut client = Client::connect(url, NoTls)?;
    client.batch_execute("SET synchronous_commit = off")?;
    let row = client.query_one(
        "SELECT pid, backend_start FROM pg_stat_activity WHERE pid = pg_backend_pid()",
        &[],
    )?;
    Ok((Conn::new(client), (row.get(0), row.get(1))))
}

/// The lease thread: renews this process's claims every [`HEARTBEAT`] until the farm is
/// dropped.
fn heartbeat(farm: Weak<Farm>) {
    loop {
        std::thread::sleep(HEARTBEAT);
        let Some(farm) = farm.upgrade() else {
            return;
        };
        if farm.local().mine.is_empty() {
            continue;
        }
        if let Err(e) = farm.renew() {
            tracing::error!(error = %e, "renewing this process's claims failed");
        }
    }
}

impl Jobs for Farm {
    fn admissible(&self) -> Result<(), ApiError> {
        if self.local().closed {
            return Err(ApiError::ShuttingDown);
        }
        self.room()
    }

    fn retry_after(&self) -> u64 {
        self.local().mean_job_secs.ceil().clamp(1.0, 3600.0) as u64
    }

    fn submit(&self, input: JobInput, upload: Option<&Upload<&[u8]>>) -> Result<String, ApiError> {
        if self.local().closed {
            return Err(ApiError::ShuttingDown);
        }
        let id = uuid::Uuid::new_v4().simple().to_string();
        let rec = Record::queued(&input);
        let record = serde_json::to_string(&rec).unwrap_or_default();
        // A relight starts from, and a job that keeps its transport leaves, a transport in
        // this process's memory: held here. So is a job that a worker here waits for: it
        // runs from the input prepared for the 202, without claiming it through the queue.
        let pinned = input.relight.is_some() || input.params.keep_transport;
        let held = pinned || {
            let local = self.local();
            local.idle > local.held.len()
        };
        let token = held.then(|| uuid::Uuid::new_v4().simple().to_string());
        let (pid, start) = self.owner();
        let upload_type = upload.map(|u| u.content_type.as_str());
        let bytes = upload.map(|u| u.bytes);
        // One statement: the queue's room (`--queue`) is checked as the row goes in.
        let n = self
            .conn()?
            .execute(
                "INSERT INTO hemibake_jobs (id, state, record, key, upload_type, upload,
                     owner, owner_pid, owner_start, lease_until)
                 SELECT $1, CASE WHEN $6::text IS NULL THEN 'queued' ELSE 'held' END, $2, $3,
                     $4, $5, $6, $7, $8, now() + $9 * interval '1 second'
                 WHERE (SELECT count(*) FROM hemibake_jobs WHERE state IN ('queued', 'held'))
                     < $10",
                &[
                    &id,
                    &record,
                    &rec.key,
                    &upload_type,
                    &bytes,
                    &token,
                    &pid,
                    &start,
                    &LEASE.as_secs_f64(),
                    &(self.limits.queue as i64),
                ],
            )
            .map_err(|e| self.error(e))?;
        if n == 0 {
            return Err(self.queue_full());
        }
        let mut local = self.local();
        if let Some(token) = token {
            local.mine.insert(
                id.clone(),
                Mine {
                    token,
                    control: Control::default(),
                    record: rec,
                },
            );
            local.held.push_back((id.clone(), input));
        } else {
            // The worker that claims it, in any process, imports and meshes the upload again.
            drop(input);
        }
        local.generation += 1;
        drop(local);
        self.wake.notify_one();
        Ok(id)
    }

    fn next(&self) -> Option<Claim> {
        loop {
            let seen = {
                let local = self.local();
                if local.closed {
                    return None;
                }
                local.generation
            };
            match self.claim() {
                Ok(Some(claim)) => return Some(claim),
                Ok(None) => {}
                Err(e) => {
                    tracing::error!(error = %e, "claiming a job failed");
                    std::thread::sleep(HEARTBEAT);
                }
            }
            let mut local = self.local();
            if local.closed {
                return None;
            }
            // A job accepted here while this worker looked: look again at once.
            if local.generation != seen {
                continue;
            }
            local.idle += 1;
            let (mut local, _) = self
                .wake
                .wait_timeout(local, POLL)
                .unwrap_or_else(|p| p.into_inner());
            local.idle -= 1;
        }
    }

    fn finish(&self, id: &str, mut outcome: Outcome, took: Duration, peak: Option<u64>) {
        let mine = {
            let mut local = self.local();
            local.mean_job_secs = 0.8 * local.mean_job_secs + 0.2 * took.as_secs_f64();
            match local.mine.remove(id) {
                Some(m) => m,
                // Stopped here meanwhile (cancelled, taken elsewhere, or a shutdown that
                // queued it again): nothing of this run is recorded.
                None => return,
            }
        };
        let kept = match &mut outcome {
            Outcome::Succeeded { result, .. } => result.kept.take(),
            _ => None,
        };
        // The transport is kept before the end is recorded: once any process of the farm
        // reports the job succeeded, a relight posted here finds it.
        let keeping = kept.is_some();
        if let Some(k) = kept {
            self.keep(id, k);
        }
        let recorded = self.conclude(id, mine, &mut outcome, peak);
        if keeping && !matches!(recorded, Ok(true)) {
            self.forget(&[id]);
        }
        match recorded {
            Ok(true) => {
                if let Err(e) = self.retain(id) {
                    tracing::error!(error = %e, "keeping the store within its limits failed");
                }
            }
            Ok(false) => {
                tracing::info!(job = %id, "its claim no longer held: this run is not recorded")
            }
            // The claim lapses and another worker runs the job again.
            Err(e) => tracing::error!(job = %id, error = %e, "recording the job's end failed"),
        }
    }

    fn delete(&self, id: &str) -> Result<(), ApiError> {
        let mut c = self.conn()?;
        let mut tx = c.transaction().map_err(|e| self.error(e))?;
        let row = tx
            .query_opt(
                "SELECT state, record FROM hemibake_jobs WHERE id = $1 FOR UPDATE",
                &[&id],
            )
            .map_err(|e| self.error(e))?
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))?;
        let (mut rec, _) = parse(id, row.get(1))?;
        if rec.state.finished() {
            tx.execute("DELETE FROM hemibake_jobs WHERE id = $1", &[&id])
                .map_err(|e| self.error(e))?;
            tx.commit().map_err(|e| self.error(e))?;
            self.forget(&[id]);
            return Ok(());
        }
        rec.cancel("cancelled by DELETE");
        let record = serde_json::to_string(&rec).unwrap_or_default();
        tx.execute(
            "UPDATE hemibake_jobs SET state = 'cancelled', record = $2, upload = NULL,
                 upload_type = NULL, owner = NULL, lease_until = NULL
             WHERE id = $1",
            &[&id, &record],
        )
        .map_err(|e| self.error(e))?;
        tx.commit().map_err(|e| self.error(e))?;
        // Here at once; in another process at its next renewal.
        let mut local = self.local();
        if let Some(m) = local.mine.remove(id) {
            m.control.cancel.store(true, Ordering::Relaxed);
        }
        local.held.retain(|(h, _)| h != id);
        Ok(())
    }

    fn close(&self) {
        let mine: Vec<(String, Mine)> = {
            let mut local = self.local();
            local.closed = true;
            local.held.clear();
            local.mine.drain().collect()
        };
        self.wake.notify_all();
        let Ok(mut c) = self.conn() else {
            return;
        };
        for (id, m) in mine {
            m.control.cancel.store(true, Ordering::Relaxed);
            // Queued again at once for the other processes (a held relight cannot run
            // anywhere else: it fails as after a restart).
            let changed = self.change(
                &mut c,
                &id,
                ("state IN ('running', 'held')", Some(&m.token)),
                ", owner = NULL, owner_pid = NULL, lease_until = NULL, progress = NULL",
                |rec| {
                    if rec.parent.is_some() {
                        rec.fail(RELIGHT_LOST.into());
                        return "failed";
                    }
                    if rec.state == JobState::Running {
                        rec.interrupt();
                    }
                    rec.worker = None;
                    "queued"
                },
            );
            if let Err(e) = changed {
                tracing::error!(job = %id, error = %e, "handing the job back failed");
            }
        }
    }

    fn cached(&self, key: &str) -> Option<String> {
        let found = self.conn().and_then(|mut c| {
            c.query_opt(
                "SELECT id FROM hemibake_jobs WHERE key = $1 AND state = 'succeeded'
                 ORDER BY seq DESC LIMIT 1",
                &[&key],
            )
            .map_err(|e| self.error(e))
        });
        match found {
            Ok(row) => row.map(|r| r.get(0)),
            Err(e) => {
                tracing::error!(error = %e, "the result cache could not be read: solving");
                None
            }
        }
    }

    fn submit_cached(
        &self,
        source: &str,
        key: String,
        _params: SolveParams,
        given: Given,
    ) -> Result<Option<String>, ApiError> {
        if self.local().closed {
            return Err(ApiError::ShuttingDown);
        }
        let id = uuid::Uuid::new_v4().simple().to_string();
        let mut c = self.conn()?;
        let mut tx = c.transaction().map_err(|e| self.error(e))?;
        let row = tx
            .query_opt(
                "SELECT record, result_bytes FROM hemibake_jobs
                 WHERE id = $1 AND state = 'succeeded' FOR SHARE",
                &[&source],
            )
            .map_err(|e| self.error(e))?;
        let Some(row) = row else {
            return Ok(None);
        };
        let (found, _) = parse(source, row.get(0))?;
        let bytes: i64 = row.get(1);
        let rec = Record::cache_hit(source, &found, key, given);
        let record = serde_json::to_string(&rec).unwrap_or_default();
        tx.execute(
            "INSERT INTO hemibake_jobs (id, state, record, key, result_bytes)
             VALUES ($1, 'succeeded', $2, $3, $4)",
            &[&id, &record, &rec.key, &bytes],
        )
        .and_then(|_| {
            tx.execute(
                "INSERT INTO hemibake_results (id, body, form_factors, cameras)
                 SELECT $1, body, form_factors, cameras FROM hemibake_results WHERE id = $2",
                &[&id, &source],
            )
        })
        .map_err(|e| self.error(e))?;
        tx.commit().map_err(|e| self.error(e))?;
        drop(c);
        self.retain(&id)?;
        Ok(Some(id))
    }

    fn status(&self, id: &str) -> Result<serde_json::Value, ApiError> {
        let (rec, params, live) = self.read(id)?;
        Ok(record_view(id, &rec, &params, live))
    }

    fn events(&self, id: &str, after: usize) -> Result<EventsView, ApiError> {
        let (rec, params, live) = self.read(id)?;
        Ok(EventsView::of(id, &rec, &params, live, after))
    }

    fn list(&self, state: Option<JobState>) -> Result<Vec<serde_json::Value>, ApiError> {
        let rows = self
            .conn()?
            .query(
                "SELECT id, record, progress FROM hemibake_jobs ORDER BY seq",
                &[],
            )
            .map_err(|e| self.error(e))?;
        let mut out = Vec::with_capacity(rows.len());
        for row in rows {
            let id: String = row.get(0);
            let Ok((rec, params)) = parse(&id, row.get(1)) else {
                continue;
            };
            if state.is_some_and(|s| rec.state != s) {
                continue;
            }
            let live = self.progress_of(&id, &rec, row.get(2));
            out.push(record_view(&id, &rec, &params, live));
        }
        Ok(out)
    }

    fn result(&self, id: &str) -> Result<JobResult, ApiError> {
        let row: Row = self
            .conn()?
            .query_opt(
                "SELECT j.record, r.body, r.form_factors, r.cameras
                 FROM hemibake_jobs j LEFT JOIN hemibake_results r ON r.id = j.id
                 WHERE j.id = $1",
                &[&id],
            )
            .map_err(|e| self.error(e))?
            .ok_or_else(|| ApiError::JobNotFound(id.to_string()))?;
        let (rec, params) = parse(id, row.get(0))?;
        let body: Option<Vec<u8>> = row.get(1);
        match (body, rec.state) {
            (Some(body), JobState::Succeeded) => {
                let mut result = JobResult::stored(
                    StoredResult {
                        body,
                        form_factors: row.get(2),
                        cameras: row.get::<_, Option<String>>(3).unwrap_or_default(),
                    },
                    &params,
                );
                result.kept = self
                    .local()
                    .kept
                    .iter()
                    .find(|(k, _)| k == id)
                    .map(|(_, k)| k.clone());
                Ok(result)
            }
            (_, JobState::Expired) => Err(ApiError::Expired(id.to_string())),
            _ => Err(ApiError::NotFinished(not_finished(id, &rec))),
        }
    }

    fn form_factors(&self, id: &str) -> Result<(Bytes, &'static str), ApiError> {
        let (_, params, _) = self.read(id)?;
        if !params.form_factors {
            return Err(ApiError::NoFormFactors(id.to_string()));
        }
        self.result(id)?
            .form_factors
            .ok_or_else(|| ApiError::Internal(format!("job {id} lost its form factors")))
    }

    fn kept(&self, id: &str) -> Result<(Kept, SolveParams, Given), ApiError> {
        let (rec, params, _) = self.read(id)?;
        if !params.keep_transport {
            return Err(ApiError::NoTransport(id.to_string()));
        }
        let kept = self
            .result(id)?
            .kept
            .ok_or_else(|| ApiError::TransportLost(id.to_string()))?;
        Ok((kept, params, rec.given))
    }

    fn load(&self) -> Result<(usize, usize), ApiError> {
        let row = self
            .conn()?
            .query_one(
                "SELECT count(*) FILTER (WHERE state IN ('queued', 'held')),
                        count(*) FILTER (WHERE state = 'running')
                 FROM hemibake_jobs",
                &[],
            )
            .map_err(|e| self.error(e))?;
        Ok((row.get::<_, i64>(0) as usize, row.get::<_, i64>(1) as usize))
    }
}

/// For tests (this crate's and its integration tests'): a fresh, empty database on the
/// server that `HEMIBAKE_TEST_POSTGRES` names (a URL), as a URL; `None` when it is not set.
/// The database is named after this process and `name`, and dropped first if it exists.
#[doc(hidden)]
pub fn test_database(name: &str) -> Option<String> {
    let admin = std::env::var("HEMIBAKE_TEST_POSTGRES").ok()?;
    let db = format!("hemibake_test_{}_{name}", std::process::id());
    let mut c = Client::connect(&admin, NoTls)
        .unwrap_or_else(|e| panic!("HEMIBAKE_TEST_POSTGRES={}: {e}", redact(&admin)));
    // One statement each: DROP and CREATE DATABASE cannot run in a transaction block.
    c.batch_execute(&format!("DROP DATABASE IF EXISTS {db} WITH (FORCE)"))
        .and_then(|()| c.batch_execute(&format!("CREATE DATABASE {db}")))
        .unwrap_or_else(|e| panic!("creating test database {db}: {e}"));
    let (base, query) = admin.split_once('?').unwrap_or((&admin, ""));
    let base = &base[..base.rfind('/').unwrap_or(base.len())];
    Some(if query.is_empty() {
        format!("{base}/{db}")
    } else {
        format!("{base}/{db}?{query}")
    })
}

/// Drops a database [`test_database`] made (the servers using it must have stopped).
#[doc(hidden)]
pub fn drop_test_database(url: &str) {
    let (Ok(admin), Some(db)) = (
        std::env::var("HEMIBAKE_TEST_POSTGRES"),
        url.split('?').next().and_then(|u| u.rsplit('/').next()),
    ) else {
        return;
    };
    if !db.starts_with("hemibake_test_") {
        return;
    }
    if let Ok(mut c) = Client::connect(&admin, NoTls) {
        let _ = c.batch_execute(&format!("DROP DATABASE IF EXISTS {db} WITH (FORCE)"));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_redacted_in_both_forms() {
        for (url, shown) in [
            (
                "postgres://bake:s3cret@db.example:5432/jobs",
                "postgres://bake:***@db.example:5432/jobs",
            ),
            (
                "postgresql://bake@db/jobs?sslmode=disable&password=s3cret",
                "postgresql://bake@db/jobs?sslmode=disable&password=***",
            ),
            (
                "postgres://db/jobs?password=s3cret&application_name=x",
                "postgres://db/jobs?password=***&application_name=x",
            ),
            ("postgres://127.0.0.1/test", "postgres://127.0.0.1/test"),
            (
                "host=db user=bake password=s3cret dbname=jobs",
                "host=db user=bake password=*** dbname=jobs",
            ),
        ] {
            assert_eq!(redact(url), shown);
            assert!(!redact(url).contains("s3cret"));
        }
    }

    fn limits() -> StoreLimits {
        StoreLimits {
            queue: 64,
            result_budget: 1 << 30,
            history: 10_000,
        }
    }

    #[test]
    fn an_unreachable_server_is_an_error_without_the_password() {
        let e = Farm::open(
            "postgres://bake:s3cret@127.0.0.1:1/jobs?connect_timeout=2",
            limits(),
        )
        .err()
        .unwrap();
        assert!(!e.to_string().contains("s3cret"), "{e}");
        assert!(e.to_string().contains("bake:***@127.0.0.1:1"), "{e}");
    }

    #[test]
    fn processes_opening_one_database_at_once_all_find_its_tables() {
        let Some(url) = test_database("open") else {
            eprintln!("skipped: the farm's schema test (set HEMIBAKE_TEST_POSTGRES)");
            return;
        };
        let farms: Vec<Arc<Farm>> = std::thread::scope(|s| {
            let opening: Vec<_> = (0..4)
                .map(|_| s.spawn(|| Farm::open(&url, limits()).unwrap()))
                .collect();
            opening.into_iter().map(|h| h.join().unwrap()).collect()
        });
        for f in &farms {
            assert_eq!(f.load().unwrap(), (0, 0));
            assert!(f.list(None).unwrap().is_empty());
        }
        let version: i32 = farms[0]
            .conn()
            .unwrap()
            .query_one("SELECT max(version) FROM hemibake_schema", &[])
            .unwrap()
            .get(0);
        assert_eq!(version, SCHEMA_VERSION);
        drop(farms);
        drop_test_database(&url);
    }

    #[test]
    fn a_version_1_journal_is_upgraded_in_place() {
        let Some(url) = test_database("upgrade") else {
            eprintln!("skipped: the farm's upgrade test (set HEMIBAKE_TEST_POSTGRES)");
            return;
        };
        // Version 1's tables, with a running job a single server left behind.
        let mut c = Client::connect(&url, NoTls).unwrap();
        c.batch_execute(
            "CREATE TABLE hemibake_schema (version INTEGER NOT NULL);
             INSERT INTO hemibake_schema VALUES (1);
             CREATE TABLE hemibake_jobs (seq BIGSERIAL, id TEXT PRIMARY KEY,
                 version BIGINT NOT NULL, record TEXT NOT NULL, upload_type TEXT, upload BYTEA);",
        )
        .unwrap();
        // Version 1 kept the state in the record alone.
        let record = r#"{"state":"running","key":"k"}"#;
        c.execute(
            "INSERT INTO hemibake_jobs (id, version, record) VALUES ('a', 3, $1)",
            &[&record],
        )
        .unwrap();
        drop(c);
        let farm = Farm::open(&url, limits()).unwrap();
        let state: String = farm
            .conn()
            .unwrap()
            .query_one(
                "SELECT state || ' ' || key FROM hemibake_jobs WHERE id = 'a'",
                &[],
            )
            .unwrap()
            .get(0);
        assert_eq!(state, "running k");
        drop(farm);
        drop_test_database(&url);
    }
}
