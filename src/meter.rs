//! Measuring heap memory: a counting global allocator, and high-water marks over intervals
//! (one per running job) that overlap freely.
//!
//! The allocator is installed by the `hemibake` binary (`#[global_allocator]` in `main.rs`);
//! a program that does not install it reads [`installed`] as `false` and gets no figures,
//! never wrong ones. Counting costs two relaxed atomic operations per allocation; the solver
//! reuses its buffers, so that is not on any per-pixel path.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

/// The system allocator, counting the bytes it holds for the program.
pub struct CountingAlloc;

static LIVE: AtomicUsize = AtomicUsize::new(0);
/// The highest `LIVE` since the last [`fold`].
static PEAK: AtomicUsize = AtomicUsize::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);

fn grew(by: usize) {
    let now = LIVE.fetch_add(by, Ordering::Relaxed) + by;
    PEAK.fetch_max(now, Ordering::Relaxed);
}

// SAFETY: every call is forwarded to `System` unchanged; only counters are updated beside it.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc(layout);
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        let p = System.alloc_zeroed(layout);
        if !p.is_null() {
            grew(layout.size());
        }
        p
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        System.dealloc(ptr, layout);
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = System.realloc(ptr, layout, new_size);
        if !p.is_null() {
            if new_size >= layout.size() {
                grew(new_size - layout.size());
            } else {
                LIVE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

impl CountingAlloc {
    /// Marks the counter as live; `main` calls it first thing (allocations before it are
    /// counted all the same: the counter runs from the first allocation).
    pub fn install(&self) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
}

/// Whether the counting allocator is the program's global allocator.
pub fn installed() -> bool {
    INSTALLED.load(Ordering::Relaxed)
}

/// Bytes of heap the program holds now (0 when not installed).
pub fn live() -> usize {
    LIVE.load(Ordering::Relaxed)
}

/// Open intervals and the highest heap each has seen so far.
static OPEN: Mutex<Vec<(u64, usize)>> = Mutex::new(Vec::new());
static NEXT: AtomicUsize = AtomicUsize::new(0);

/// Hands the peak since the last fold to every open interval and restarts it from now.
fn fold(open: &mut [(u64, usize)]) {
    let peak = PEAK.swap(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
    for (_, max) in open.iter_mut() {
        *max = (*max).max(peak);
    }
}

/// An interval whose heap high-water mark is measured (a job's run).
pub struct Interval {
    id: u64,
    start: usize,
}

impl Interval {
    /// Starts measuring; `None` without the counting allocator.
    pub fn begin() -> Option<Interval> {
        if !installed() {
            return None;
        }
        let mut open = OPEN.lock().unwrap_or_else(|p| p.into_inner());
        fold(&mut open);
        let id = NEXT.fetch_add(1, Ordering::Relaxed) as u64;
        let start = live();
        open.push((id, start));
        Some(Interval { id, start })
    }

    /// The heap held when the interval began.
    pub fn start(&self) -> usize {
        self.start
    }

    /// Ends it: the highest heap the process held at any moment within it.
    pub fn end(self) -> usize {
        let mut open = OPEN.lock().unwrap_or_else(|p| p.into_inner());
        fold(&mut open);
        let k = open.iter().position(|(id, _)| *id == self.id);
        k.map_or(self.start, |k| open.swap_remove(k).1)
    }
}
