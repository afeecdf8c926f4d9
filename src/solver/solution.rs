//! What a solve produces.

use serde::Serialize;

use super::StopReason;

/// Power bookkeeping, in radiance × area summed over the three channels. At every moment
/// `emitted + excess = absorbed + escaped + unshot` up to rounding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Energy {
    pub emitted: f64,
    /// Absorbed by receivers (the part of what they received that they did not reflect).
    pub absorbed: f64,
    /// Shot but received by no element: out of the scene, or onto a single-sided back face.
    pub escaped: f64,
    /// Received beyond what was shot: the quadrature error of centroid-sampled transfers
    /// (zero with `transfer=hemicube`, whose rows never sum past 1).
    pub excess: f64,
    /// Still waiting to be shot (progressive refinement) or last sweep's change (Gauss–Seidel).
    pub unshot: f64,
}

/// Radiosity per element and how the solve went.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solution {
    /// Exitant radiance per element: `L = L_emit + ρ · E / π`.
    pub radiosity: Vec<[f64; 3]>,
    /// Incident illuminance on each element's front: `E = π Σ_j F_ij L_j`.
    pub irradiance: Vec<[f64; 3]>,
    /// Hemicubes shot (progressive) — 0 in full-matrix mode.
    pub shots: u64,
    /// Gauss–Seidel sweeps (full-matrix mode) — 0 when shooting.
    pub sweeps: u64,
    /// Unshot power / emitted power at the end (full-matrix: last sweep's change / emitted).
    pub unshot_fraction: f64,
    pub stop: Option<StopReason>,
    /// The unshot fraction before each batch of shots and at the end (full-matrix: after each
    /// sweep), starting at 1 (0 when nothing emits).
    pub history: Vec<f64>,
    pub energy: Energy,
}

impl Solution {
    /// Why the result may be short of converged, in one sentence: the solve stopped at
    /// `max_shots` or the time limit with more unshot power than the tolerance allows.
    pub fn shortfall(&self, tolerance: f64) -> Option<String> {
        let why = match self.stop? {
            StopReason::MaxShots => {
                "max_shots (or, without it, the cap of 1000 shots per patch) was reached"
            }
            StopReason::TimeLimit => "time_limit ran out",
            _ => return None,
        };
        (self.unshot_fraction > tolerance).then(|| {
            format!(
                "not converged: {why} with unshot fraction {:.3e} above the tolerance {tolerance:e}",
                self.unshot_fraction
            )
        })
    }
}
