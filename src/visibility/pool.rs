//! Hemicube workspaces shared by rayon workers: taken for a task and returned after, so at
//! most one exists per thread however the work is split, and none is allocated per row or
//! per shot once the pool is warm.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use super::{workspace, Accum, Visibility};
use crate::hemicube::DeltaTable;
use crate::params::Method;

/// A workspace, its row accumulator, and a second accumulator for one hemicube at a time
/// (sized when first used: only shots stage their hemicubes).
type Slot = (Box<dyn Visibility>, Accum, Accum);

pub struct Workspaces {
    method: Method,
    table: Arc<DeltaTable>,
    receivers: usize,
    free: Mutex<Vec<Slot>>,
    created: AtomicUsize,
}

impl Workspaces {
    /// Workspaces for `method` at the table's resolution, with row accumulators of
    /// `receivers` entries.
    pub fn new(method: Method, table: Arc<DeltaTable>, receivers: usize) -> Workspaces {
        Workspaces {
            method,
            table,
            receivers,
            free: Mutex::new(Vec::new()),
            created: AtomicUsize::new(0),
        }
    }

    /// Runs `f` with a workspace and an empty accumulator (which `f` must leave empty).
    pub fn with<R>(&self, f: impl FnOnce(&mut dyn Visibility, &mut Accum) -> R) -> R {
        self.run(false, |ws, acc, _| f(ws, acc))
    }

    /// [`Workspaces::with`], with a second empty accumulator of the same receivers, in which
    /// a hemicube can be drawn and judged before it is added to the row.
    pub fn with_stage<R>(
        &self,
        f: impl FnOnce(&mut dyn Visibility, &mut Accum, &mut Accum) -> R,
    ) -> R {
        self.run(true, f)
    }

    /// A pooled slot for `f`, its stage sized to the receivers if `staged`.
    fn run<R>(
        &self,
        staged: bool,
        f: impl FnOnce(&mut dyn Visibility, &mut Accum, &mut Accum) -> R,
    ) -> R {
        let taken = self.free.lock().ok().and_then(|mut p| p.pop());
        let (mut ws, mut acc, mut stage) = taken.unwrap_or_else(|| {
            self.created.fetch_add(1, Ordering::Relaxed);
            (
                workspace(self.method, self.table.clone()),
                Accum::new(self.receivers),
                Accum::default(),
            )
        });
        if staged {
            stage.fit(self.receivers);
        }
        let r = f(ws.as_mut(), &mut acc, &mut stage);
        if let Ok(mut p) = self.free.lock() {
            p.push((ws, acc, stage));
        }
        r
    }

    /// How many workspaces have been made (at most the number of threads that used them).
    pub fn created(&self) -> usize {
        self.created.load(Ordering::Relaxed)
    }
}
