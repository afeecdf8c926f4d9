//! Durable job records: what of the job store outlives the process. The live store
//! ([`super::jobs::JobStore`]) keeps every job in memory and writes through to a [`Durable`]
//! store: the record and the upload before the `202`, each state it enters, and the result
//! before `succeeded` is reported. At start-up it reads them back ([`Durable::load`]).
//!
//! [`Sqlite`] is the embedded implementation: one database file in the data directory, in
//! WAL mode with `synchronous=FULL`, so a committed write survives a killed process and a
//! power cut alike.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use rusqlite::{params, Connection, OptionalExtension};

/// A store that cannot be read or written.
#[derive(Debug, thiserror::Error)]
#[error("job store {place}: {message}")]
pub struct StoreError {
    /// Where (the database file, never a password).
    pub place: String,
    pub message: String,
}

/// The uploaded scene of a job that has not finished: what a restart solves again.
#[derive(Clone, Debug)]
pub struct Upload<B = Vec<u8>> {
    /// `model/gltf-binary` or `model/gltf+json`.
    pub content_type: String,
    pub bytes: B,
}

/// A succeeded job's downloads, as stored (their media types follow from its parameters).
#[derive(Clone, Debug, Default)]
pub struct StoredResult<B = Vec<u8>> {
    pub body: B,
    pub form_factors: Option<B>,
    /// The scene's cameras (JSON), which a preview may look from.
    pub cameras: String,
}

/// One job as read back at start-up.
#[derive(Debug)]
pub struct StoredJob {
    pub id: String,
    /// The write that made this record (see [`Durable::update`]).
    pub version: u64,
    /// The job's record (JSON of [`super::jobs::Record`]).
    pub record: String,
    /// Its upload, while it has not finished.
    pub upload: Option<Upload>,
    pub result: Option<StoredResult>,
}

/// Where jobs outlive the process.
pub trait Durable: Send + Sync {
    /// Records a new job and its upload; returns once both are durable.
    fn insert(
        &self,
        id: &str,
        version: u64,
        record: &str,
        upload: Option<&Upload<&[u8]>>,
    ) -> Result<(), StoreError>;
    /// Stores a job's result (before the record that says `succeeded`).
    fn put_result(&self, id: &str, result: &StoredResult<&[u8]>) -> Result<(), StoreError>;
    /// Replaces job `id`'s record with `record` unless a later write (a higher `version`)
    /// got there first: writes made outside the live store's lock may arrive out of order,
    /// and the latest state wins. A finished job's upload is dropped; a job that is not
    /// `succeeded` loses its result. A forgotten job stays forgotten.
    fn update(
        &self,
        id: &str,
        version: u64,
        record: &str,
        finished: bool,
        succeeded: bool,
    ) -> Result<(), StoreError>;
    /// Forgets job `id`, its upload and its result.
    fn forget(&self, id: &str) -> Result<(), StoreError>;
    /// Every job, in the order they were accepted.
    fn load(&self) -> Result<Vec<StoredJob>, StoreError>;
    /// What to call it in logs and errors (never with a password).
    fn describe(&self) -> String;
}

/// The embedded store: `hemibake.sqlite3` in a data directory.
pub struct Sqlite {
    conn: Mutex<Connection>,
    path: PathBuf,
}

/// The schema's version (`PRAGMA user_version`): a database written by a later hemibake
/// is refused rather than misread.
const SCHEMA_VERSION: i64 = 1;

const SCHEMA: &str = "
    CREATE TABLE IF NOT EXISTS jobs (
        id TEXT PRIMARY KEY,
        version INTEGER NOT NULL,
        record TEXT NOT NULL,
        upload_type TEXT,
        upload BLOB
    );
    CREATE TABLE IF NOT EXISTS results (
        id TEXT PRIMARY KEY REFERENCES jobs(id) ON DELETE CASCADE,
        body BLOB NOT NULL,
        form_factors BLOB,
        cameras TEXT NOT NULL
    );
";

impl Sqlite {
    /// Opens (creating on first start) the store in `dir`.
    pub fn open(dir: &Path) -> Result<Sqlite, StoreError> {
        let path = dir.join("hemibake.sqlite3");
        let fail = |message: String| StoreError {
            place: path.display().to_string(),
            message,
        };
        std::fs::create_dir_all(dir)
            .map_err(|e| fail(format!("cannot create the data directory: {e}")))?;
        let conn = Connection::open(&path).map_err(|e| fail(e.to_string()))?;
        let version: i64 = conn
            .query_row("PRAGMA user_version", [], |r| r.get(0))
            .map_err(|e| fail(e.to_string()))?;
        if version > SCHEMA_VERSION {
            return Err(fail(format!(
                "written by a later hemibake (schema {version}; this one reads {SCHEMA_VERSION})"
            )));
        }
        conn.execute_batch(&format!(
            "PRAGMA journal_mode = WAL;
             PRAGMA synchronous = FULL;
             PRAGMA foreign_keys = ON;
             {SCHEMA}
             PRAGMA user_version = {SCHEMA_VERSION};"
        ))
        .map_err(|e| fail(e.to_string()))?;
        // Another process holding a write (a second server on the same directory) is waited
        // for, not failed at once.
        conn.busy_timeout(std::time::Duration::from_secs(10))
            .map_err(|e| fail(e.to_string()))?;
        Ok(Sqlite {
            conn: Mutex::new(conn),
            path,
        })
    }

    fn conn(&self) -> MutexGuard<'_, Connection> {
        self.conn.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn error(&self, e: rusqlite::Error) -> StoreError {
        StoreError {
            place: self.path.display().to_string(),
            message: e.to_string(),
        }
    }
}

impl Durable for Sqlite {
    fn insert(
        &self,
        id: &str,
        version: u64,
        record: &str,
        upload: Option<&Upload<&[u8]>>,
    ) -> Result<(), StoreError> {
        self.conn()
            .execute(
                "INSERT INTO jobs (id, version, record, upload_type, upload)
                 VALUES (?1, ?2, ?3, ?4, ?5)",
                params![
                    id,
                    version as i64,
                    record,
                    upload.map(|u| u.content_type.as_str()),
                    upload.map(|u| u.bytes)
                ],
            )
            .map(drop)
            .map_err(|e| self.error(e))
    }

    fn put_result(&self, id: &str, r: &StoredResult<&[u8]>) -> Result<(), StoreError> {
        self.conn()
            .execute(
                "INSERT OR REPLACE INTO results (id, body, form_factors, cameras)
                 SELECT ?1, ?2, ?3, ?4 WHERE EXISTS (SELECT 1 FROM jobs WHERE id = ?1)",
                params![id, r.body, r.form_factors, r.cameras],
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
        let mut conn = self.conn();
        let tx = conn.transaction().map_err(|e| self.error(e))?;
        let changed = tx
            .execute(
                "UPDATE jobs SET version = ?2, record = ?3,
                     upload_type = CASE WHEN ?4 THEN NULL ELSE upload_type END,
                     upload = CASE WHEN ?4 THEN NULL ELSE upload END
                 WHERE id = ?1 AND version < ?2",
                params![id, version as i64, record, finished],
            )
            .map_err(|e| self.error(e))?;
        if changed > 0 && !succeeded {
            tx.execute("DELETE FROM results WHERE id = ?1", params![id])
                .map_err(|e| self.error(e))?;
        }
        tx.commit().map_err(|e| self.error(e))
    }

    fn forget(&self, id: &str) -> Result<(), StoreError> {
        self.conn()
            .execute("DELETE FROM jobs WHERE id = ?1", params![id])
            .map(drop)
            .map_err(|e| self.error(e))
    }

    fn load(&self) -> Result<Vec<StoredJob>, StoreError> {
        let conn = self.conn();
        let mut jobs = conn
            .prepare("SELECT id, version, record, upload_type, upload FROM jobs ORDER BY rowid")
            .and_then(|mut q| {
                q.query_map([], |r| {
                    let upload_type: Option<String> = r.get(3)?;
                    let upload: Option<Vec<u8>> = r.get(4)?;
                    Ok(StoredJob {
                        id: r.get(0)?,
                        version: r.get::<_, i64>(1)? as u64,
                        record: r.get(2)?,
                        upload: upload_type.zip(upload).map(|(content_type, bytes)| Upload {
                            content_type,
                            bytes,
                        }),
                        result: None,
                    })
                })?
                .collect::<Result<Vec<_>, _>>()
            })
            .map_err(|e| self.error(e))?;
        let mut results = conn
            .prepare("SELECT body, form_factors, cameras FROM results WHERE id = ?1")
            .map_err(|e| self.error(e))?;
        for job in &mut jobs {
            job.result = results
                .query_row(params![job.id], |r| {
                    Ok(StoredResult {
                        body: r.get(0)?,
                        form_factors: r.get(1)?,
                        cameras: r.get(2)?,
                    })
                })
                .optional()
                .map_err(|e| self.error(e))?;
        }
        Ok(jobs)
    }

    fn describe(&self) -> String {
        format!("sqlite {}", self.path.display())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("hemibake-store-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    fn upload() -> Upload<&'static [u8]> {
        Upload {
            content_type: "model/gltf-binary".into(),
            bytes: b"glTF...",
        }
    }

    fn result() -> StoredResult<&'static [u8]> {
        StoredResult {
            body: &[1, 2, 3],
            form_factors: Some(&[4]),
            cameras: "[]".into(),
        }
    }

    #[test]
    fn records_survive_reopening_in_order_and_the_latest_write_wins() {
        let dir = temp("reopen");
        {
            let s = Sqlite::open(&dir).unwrap();
            s.insert("b", 1, "{\"n\":1}", Some(&upload())).unwrap();
            s.insert("a", 2, "{\"n\":2}", None).unwrap();
            s.put_result("b", &result()).unwrap();
            s.update("b", 5, "{\"n\":5}", true, true).unwrap();
            // A stale write (made before version 5, arriving after it) changes nothing.
            s.update("b", 4, "{\"n\":4}", false, false).unwrap();
            // A job forgotten stays forgotten: neither an update nor a result revives it.
            s.insert("c", 6, "{}", None).unwrap();
            s.forget("c").unwrap();
            s.update("c", 7, "{}", false, false).unwrap();
            s.put_result("c", &result()).unwrap();
        }
        let s = Sqlite::open(&dir).unwrap();
        let jobs = s.load().unwrap();
        let ids: Vec<&str> = jobs.iter().map(|j| j.id.as_str()).collect();
        assert_eq!(ids, ["b", "a"]);
        assert_eq!(jobs[0].record, "{\"n\":5}");
        assert_eq!(jobs[0].version, 5);
        assert!(
            jobs[0].upload.is_none(),
            "a finished job's upload is dropped"
        );
        let r = jobs[0].result.as_ref().unwrap();
        assert_eq!(
            (r.body.as_slice(), r.form_factors.as_deref().unwrap()),
            (&[1u8, 2, 3][..], &[4u8][..])
        );
        assert!(jobs[1].result.is_none());
        // A job that stops being succeeded (expired) loses its result.
        s.update("b", 8, "{}", true, false).unwrap();
        assert!(s.load().unwrap()[0].result.is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unfinished_job_keeps_its_upload() {
        let dir = temp("upload");
        let s = Sqlite::open(&dir).unwrap();
        s.insert("q", 1, "{}", Some(&upload())).unwrap();
        s.update("q", 2, "{\"running\":1}", false, false).unwrap();
        let jobs = s.load().unwrap();
        assert_eq!(jobs[0].upload.as_ref().unwrap().bytes, b"glTF...");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_database_from_a_later_version_is_refused() {
        let dir = temp("later");
        std::fs::create_dir_all(&dir).unwrap();
        let conn = Connection::open(dir.join("hemibake.sqlite3")).unwrap();
        conn.execute_batch("PRAGMA user_version = 99").unwrap();
        drop(conn);
        let e = Sqlite::open(&dir).err().unwrap();
        assert!(e.to_string().contains("schema 99"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
