//! The embedded store: SQLite in a data directory.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

use rusqlite::{params, Connection, OptionalExtension};

use super::{Durable, StoreError, StoredJob, StoredResult, Upload};

/// The embedded store: `hemibake.sqlite3` in a data directory.
pub struct Sqlite {
    conn: Mutex<Connection>,
    path: PathBuf,
    /// An exclusive lock on `hemibake.lock` beside the database, held while the store is
    /// open: one server per data directory.
    _lock: std::fs::File,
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
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(dir.join("hemibake.lock"))
            .map_err(|e| fail(format!("cannot open its lock file: {e}")))?;
        lock.try_lock().map_err(|e| match e {
            std::fs::TryLockError::WouldBlock => fail(
                "another hemibake serve uses this data directory (one server per directory: \
                 give each its own --data-dir)"
                    .into(),
            ),
            std::fs::TryLockError::Error(e) => fail(format!("cannot lock it: {e}")),
        })?;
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
            _lock: lock,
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

    #[test]
    fn records_survive_reopening_in_order_and_the_latest_write_wins() {
        let dir = temp("reopen");
        super::super::suite::records_survive_reopening(&|| Box::new(Sqlite::open(&dir).unwrap()));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn an_unfinished_job_keeps_its_upload() {
        let dir = temp("upload");
        super::super::suite::unfinished_jobs_keep_their_upload(&Sqlite::open(&dir).unwrap());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn one_server_per_data_directory() {
        let dir = temp("lock");
        let first = Sqlite::open(&dir).unwrap();
        let e = Sqlite::open(&dir).err().unwrap();
        assert!(e.to_string().contains("another hemibake serve"), "{e}");
        drop(first);
        Sqlite::open(&dir).unwrap();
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
