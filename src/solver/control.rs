//! How a caller steers a running solve and watches it: a cancel flag and a progress handle,
//! both owned by the solver's caller and shared with whoever reports on the job.

use std::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, Ordering};
use std::sync::Arc;

use serde::Serialize;

/// What a solve is doing (an extension of API.md's `progress`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stage {
    /// Not started (a queued job; its mesh was made when it was accepted).
    #[default]
    Waiting,
    /// Building the BSP tree.
    Bsp,
    /// Shooting (progressive refinement).
    Shooting,
    /// Computing every element's form-factor row, then Gauss–Seidel.
    FormFactors,
    /// Writing the result.
    Encoding,
    /// Finished.
    Done,
}

impl Stage {
    /// Every stage, in the order of its discriminant (what [`Progress`] stores).
    const ALL: [Stage; 6] = [
        Stage::Waiting,
        Stage::Bsp,
        Stage::Shooting,
        Stage::FormFactors,
        Stage::Encoding,
        Stage::Done,
    ];
}

/// Shared by the solver (which writes) and observers (which read), lock-free.
#[derive(Debug, Default)]
pub struct Progress {
    shots: AtomicU64,
    /// The shots of the solves before the running one (refinement passes, `solve_meshed`):
    /// what `update` adds to the running solve's own, so the shots reported never go back.
    carried: AtomicU64,
    unshot_bits: AtomicU64,
    elapsed_ms: AtomicU64,
    stage: AtomicU8,
}

/// A copy of the progress at one moment (the `progress` object of the job status).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct ProgressSnapshot {
    pub shots: u64,
    pub unshot_fraction: f64,
    pub elapsed_ms: u64,
    pub stage: Stage,
}

impl Progress {
    /// The running solve's shots so far (its own: the passes before it are carried).
    pub fn update(&self, shots: u64, unshot_fraction: f64, elapsed_ms: u64) {
        let carried = self.carried.load(Ordering::Relaxed);
        self.shots
            .store(carried.saturating_add(shots), Ordering::Relaxed);
        self.unshot_bits
            .store(unshot_fraction.to_bits(), Ordering::Relaxed);
        self.elapsed_ms.store(elapsed_ms, Ordering::Relaxed);
    }

    /// A solve of `shots` shots has ended and another follows (a refinement pass): the
    /// next one's shots are reported after these.
    pub fn carry(&self, shots: u64) {
        self.carried.fetch_add(shots, Ordering::Relaxed);
    }

    pub fn set_stage(&self, stage: Stage) {
        self.stage.store(stage as u8, Ordering::Relaxed);
    }

    pub fn snapshot(&self) -> ProgressSnapshot {
        ProgressSnapshot {
            shots: self.shots.load(Ordering::Relaxed),
            unshot_fraction: f64::from_bits(self.unshot_bits.load(Ordering::Relaxed)),
            elapsed_ms: self.elapsed_ms.load(Ordering::Relaxed),
            stage: Stage::ALL[self.stage.load(Ordering::Relaxed) as usize % Stage::ALL.len()],
        }
    }
}

/// The handles a solve is run with.
#[derive(Clone, Debug, Default)]
pub struct Control {
    /// Set to stop the solve; polled before every batch of shots (every sweep in
    /// full-matrix mode) and between form-factor rows.
    pub cancel: Arc<AtomicBool>,
    pub progress: Arc<Progress>,
}

impl Control {
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// The one stop test both solvers use, in order of precedence: converged (`fraction` ≤
    /// `tolerance`), cancelled, `steps` reached `max_steps`, `time_limit` seconds passed.
    pub fn stop(
        &self,
        fraction: f64,
        tolerance: f64,
        steps: u64,
        max_steps: Option<u64>,
        time_limit: Option<f64>,
        start: std::time::Instant,
    ) -> Option<StopReason> {
        if fraction <= tolerance {
            Some(StopReason::Converged)
        } else if self.cancelled() {
            Some(StopReason::Cancelled)
        } else if max_steps.is_some_and(|m| steps >= m) {
            Some(StopReason::MaxShots)
        } else if time_limit.is_some_and(|t| start.elapsed().as_secs_f64() >= t) {
            Some(StopReason::TimeLimit)
        } else {
            None
        }
    }
}

/// Why a solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// Unshot power fell below the tolerance.
    Converged,
    /// Nothing emits: the radiosity is zero everywhere.
    NoLight,
    MaxShots,
    TimeLimit,
    Cancelled,
}
