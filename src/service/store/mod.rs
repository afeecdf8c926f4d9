//! Durable job records: what of the job store outlives the process. The live store
//! ([`super::jobs::JobStore`]) keeps every job in memory and writes through to a [`Durable`]
//! store: the record and the upload before the `202`, each state it enters, and the result
//! before `succeeded` is reported. At start-up it reads them back ([`Durable::load`]).
//!
//! [`Sqlite`] is the embedded implementation: one database file in the data directory, in
//! WAL mode with `synchronous=FULL`, so a committed write survives a killed process and a
//! power cut alike. (A PostgreSQL database is not a journal but the farm's shared store:
//! [`super::farm`].)

mod sqlite;

pub use sqlite::Sqlite;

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
}

/// The behaviour every [`Durable`] store shows, run against each.
#[cfg(test)]
pub(crate) mod suite {
    use super::*;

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

    /// Records written through one handle are read back by the next (`open` twice), in
    /// acceptance order, at their latest version.
    pub fn records_survive_reopening(open: &dyn Fn() -> Box<dyn Durable>) {
        {
            let s = open();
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
            // Two jobs cannot have one id.
            assert!(s.insert("a", 9, "{}", None).is_err());
        }
        let s = open();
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
        assert_eq!(r.cameras, "[]");
        assert!(jobs[1].result.is_none());
        // A job that stops being succeeded (expired) loses its result.
        s.update("b", 8, "{}", true, false).unwrap();
        assert!(s.load().unwrap()[0].result.is_none());
    }

    /// A job that has not finished keeps its upload through updates.
    pub fn unfinished_jobs_keep_their_upload(s: &dyn Durable) {
        s.insert("q", 1, "{}", Some(&upload())).unwrap();
        s.update("q", 2, "{\"running\":1}", false, false).unwrap();
        let jobs = s.load().unwrap();
        assert_eq!(jobs[0].upload.as_ref().unwrap().bytes, b"glTF...");
        assert_eq!(
            jobs[0].upload.as_ref().unwrap().content_type,
            "model/gltf-binary"
        );
    }
}
