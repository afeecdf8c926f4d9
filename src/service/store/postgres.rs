//! The job store on a PostgreSQL server (`--store postgres://…`): the same records as the
//! SQLite store, in tables `hemibake_jobs` and `hemibake_results`, so that a server whose
//! machine is lost can be started on another against the same database. One server uses a
//! database at a time (a session advisory lock, taken at open): the store is that server's
//! journal, not a queue shared between servers. The URL's password never appears in logs,
//! statuses or errors ([`redact`]).

use std::sync::{Mutex, MutexGuard};

use postgres::{Client, NoTls};

use super::{Durable, StoreError, StoredJob, StoredResult, Upload};

/// The schema's version: a database written by a later hemibake is refused.
const SCHEMA_VERSION: i32 = 1;

const SCHEMA: &str = "
    CREATE TABLE IF NOT EXISTS hemibake_schema (version INTEGER NOT NULL);
    CREATE TABLE IF NOT EXISTS hemibake_jobs (
        seq BIGSERIAL,
        id TEXT PRIMARY KEY,
        version BIGINT NOT NULL,
        record TEXT NOT NULL,
        upload_type TEXT,
        upload BYTEA
    );
    CREATE TABLE IF NOT EXISTS hemibake_results (
        id TEXT PRIMARY KEY REFERENCES hemibake_jobs(id) ON DELETE CASCADE,
        body BYTEA NOT NULL,
        form_factors BYTEA,
        cameras TEXT NOT NULL
    );
";

/// The advisory lock that keeps a second server off the same database.
const LOCK: &str = "SELECT pg_try_advisory_lock(hashtext('hemibake job store'))";

/// How long a server waits for the lock: longer than PostgreSQL takes to end the session of a
/// server that just stopped or was killed on this machine (milliseconds), short enough that
/// a second server on a busy database is refused promptly.
const LOCK_WAIT: std::time::Duration = std::time::Duration::from_secs(5);

pub struct Postgres {
    client: Mutex<Client>,
    url: String,
    /// The URL without its password: what logs and errors show.
    shown: String,
}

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

impl Postgres {
    /// Connects to `url`, takes the database for this server and creates the tables on
    /// first use.
    pub fn open(url: &str) -> Result<Postgres, StoreError> {
        let shown = redact(url);
        let client = Self::connect(url, &shown)?;
        Ok(Postgres {
            client: Mutex::new(client),
            url: url.to_string(),
            shown,
        })
    }

    fn connect(url: &str, shown: &str) -> Result<Client, StoreError> {
        let fail = |message: String| StoreError {
            place: shown.to_string(),
            message,
        };
        let mut client = Client::connect(url, NoTls).map_err(|e| fail(e.to_string()))?;
        // A server that has just stopped (or been killed) holds the lock until PostgreSQL
        // has ended its session: wait a little for it before refusing.
        let start = std::time::Instant::now();
        let locked = loop {
            let locked: bool = client
                .query_one(LOCK, &[])
                .map_err(|e| fail(e.to_string()))?
                .get(0);
            if locked || start.elapsed() > LOCK_WAIT {
                break locked;
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        };
        if !locked {
            return Err(fail(
                "another hemibake serve uses this database (one server per database: give \
                 each its own)"
                    .into(),
            ));
        }
        client
            .batch_execute(SCHEMA)
            .map_err(|e| fail(e.to_string()))?;
        let found: Option<i32> = client
            .query_opt("SELECT max(version) FROM hemibake_schema", &[])
            .map_err(|e| fail(e.to_string()))?
            .and_then(|r| r.get(0));
        match found {
            Some(v) if v > SCHEMA_VERSION => {
                return Err(fail(format!(
                    "written by a later hemibake (schema {v}; this one reads {SCHEMA_VERSION})"
                )))
            }
            Some(_) => {}
            None => {
                client
                    .execute(
                        "INSERT INTO hemibake_schema (version) VALUES ($1)",
                        &[&SCHEMA_VERSION],
                    )
                    .map_err(|e| fail(e.to_string()))?;
            }
        }
        Ok(client)
    }

    /// The connection, made again if the server dropped it (a restart of PostgreSQL).
    fn client(&self) -> Result<MutexGuard<'_, Client>, StoreError> {
        let mut client = self.client.lock().unwrap_or_else(|p| p.into_inner());
        if client.is_closed() {
            *client = Self::connect(&self.url, &self.shown)?;
        }
        Ok(client)
    }

    fn error(&self, e: postgres::Error) -> StoreError {
        StoreError {
            place: self.shown.clone(),
            message: e.to_string(),
        }
    }
}

impl Durable for Postgres {
    fn insert(
        &self,
        id: &str,
        version: u64,
        record: &str,
        upload: Option<&Upload<&[u8]>>,
    ) -> Result<(), StoreError> {
        let upload_type = upload.map(|u| u.content_type.as_str());
        let bytes = upload.map(|u| u.bytes);
        self.client()?
            .execute(
                "INSERT INTO hemibake_jobs (id, version, record, upload_type, upload)
                 VALUES ($1, $2, $3, $4, $5)",
                &[&id, &(version as i64), &record, &upload_type, &bytes],
            )
            .map(drop)
            .map_err(|e| self.error(e))
    }

    fn put_result(&self, id: &str, r: &StoredResult<&[u8]>) -> Result<(), StoreError> {
        self.client()?
            .execute(
                "INSERT INTO hemibake_results (id, body, form_factors, cameras)
                 SELECT $1::text, $2::bytea, $3::bytea, $4::text
                 WHERE EXISTS (SELECT 1 FROM hemibake_jobs WHERE id = $1::text)
                 ON CONFLICT (id) DO UPDATE SET body = excluded.body,
                     form_factors = excluded.form_factors, cameras = excluded.cameras",
                &[&id, &r.body, &r.form_factors, &r.cameras],
            )
            .map(drop)
            .map_err(|e| self.error(e))
    }

    fn update(
        &self,
        id: &str,
        version: u64,
        record: &str,
        finished: bool,
        succeeded: bool,
    ) -> Result<(), StoreError> {
        let mut client = self.client()?;
        let mut tx = client.transaction().map_err(|e| self.error(e))?;
        let changed = tx
            .execute(
                "UPDATE hemibake_jobs SET version = $2, record = $3,
                     upload_type = CASE WHEN $4::boolean THEN NULL ELSE upload_type END,
                     upload = CASE WHEN $4::boolean THEN NULL ELSE upload END
                 WHERE id = $1 AND version < $2",
                &[&id, &(version as i64), &record, &finished],
            )
            .map_err(|e| self.error(e))?;
        if changed > 0 && !succeeded {
            tx.execute("DELETE FROM hemibake_results WHERE id = $1", &[&id])
                .map_err(|e| self.error(e))?;
        }
        tx.commit().map_err(|e| self.error(e))
    }

    fn forget(&self, id: &str) -> Result<(), StoreError> {
        self.client()?
            .execute("DELETE FROM hemibake_jobs WHERE id = $1", &[&id])
            .map(drop)
            .map_err(|e| self.error(e))
    }

    fn load(&self) -> Result<Vec<StoredJob>, StoreError> {
        let mut client = self.client()?;
        let rows = client
            .query(
                "SELECT j.id, j.version, j.record, j.upload_type, j.upload,
                        r.body, r.form_factors, r.cameras
                 FROM hemibake_jobs j LEFT JOIN hemibake_results r ON r.id = j.id
                 ORDER BY j.seq",
                &[],
            )
            .map_err(|e| self.error(e))?;
        Ok(rows
            .into_iter()
            .map(|r| {
                let upload_type: Option<String> = r.get(3);
                let upload: Option<Vec<u8>> = r.get(4);
                let body: Option<Vec<u8>> = r.get(5);
                StoredJob {
                    id: r.get(0),
                    version: r.get::<_, i64>(1) as u64,
                    record: r.get(2),
                    upload: upload_type.zip(upload).map(|(content_type, bytes)| Upload {
                        content_type,
                        bytes,
                    }),
                    result: body.map(|body| StoredResult {
                        body,
                        form_factors: r.get(6),
                        cameras: r.get::<_, Option<String>>(7).unwrap_or_default(),
                    }),
                }
            })
            .collect())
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

    #[test]
    fn an_unreachable_server_is_an_error_without_the_password() {
        let e = Postgres::open("postgres://bake:s3cret@127.0.0.1:1/jobs?connect_timeout=2")
            .err()
            .unwrap();
        assert!(!e.to_string().contains("s3cret"), "{e}");
        assert!(e.to_string().contains("bake:***@127.0.0.1:1"), "{e}");
    }

    #[test]
    fn the_store_suite_passes_on_postgres() {
        let Some(url) = test_database("suite") else {
            eprintln!("skipped: the PostgreSQL store suite (set HEMIBAKE_TEST_POSTGRES)");
            return;
        };
        super::super::suite::records_survive_reopening(&|| Box::new(Postgres::open(&url).unwrap()));
        drop_test_database(&url);
        let Some(url) = test_database("upload") else {
            return;
        };
        super::super::suite::unfinished_jobs_keep_their_upload(&Postgres::open(&url).unwrap());
        drop_test_database(&url);
    }

    #[test]
    fn one_server_per_database() {
        let Some(url) = test_database("lock") else {
            eprintln!("skipped: the PostgreSQL lock test (set HEMIBAKE_TEST_POSTGRES)");
            return;
        };
        let first = Postgres::open(&url).unwrap();
        let e = Postgres::open(&url).err().unwrap();
        assert!(e.to_string().contains("another hemibake serve"), "{e}");
        drop(first);
        drop(Postgres::open(&url).unwrap());
        drop_test_database(&url);
    }
}
