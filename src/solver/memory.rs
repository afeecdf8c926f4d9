//! What a solve will hold in memory, estimated from the mesh's counts before anything is
//! allocated, so that a server can refuse (or defer) what it cannot afford.
//!
//! Each term is a count times the bytes of what is held per item. The per-element figure of
//! the solve is measured, not derived: `hemibake bake` prints the heap's high-water mark, and
//! on the Cornell box at 3,696, 22,944 and 91,712 elements it is 1,078, 845 and 824 bytes per
//! element (mesh, BSP polygons and fragments, solver arrays, per-thread accumulators, the
//! baked glb); [`SOLVE_BYTES_PER_ELEMENT`] rounds that up with room for BSP splits.

use serde::Serialize;

use crate::hemicube::DeltaTable;
use crate::mesh::{Element, MeshCount, Patch};
use crate::params::{FfFormat, SolveParams};
use crate::scene::Triangle;
use crate::visibility::{hemicube_bytes, hemicube_pixels};

/// Heap bytes per element during a solve beyond the mesh itself: measured 0.8–1.05 KiB (see
/// the module documentation), plus half again for scenes whose BSP splits polygons.
const SOLVE_BYTES_PER_ELEMENT: u64 = 1536;

/// Heap bytes per element of each thread's workspace beyond its hemicube: the row's
/// accumulator and the stage a shot judges each hemicube in (two `f64` sums per receiver
/// each). Charged per thread, since the measured figure above is of 2 threads.
const ACCUMULATOR_BYTES_PER_ELEMENT: u64 = 2 * 16;
/// A welded vertex: its position, plus the welding table's entry (24-byte key, 4-byte index,
/// a control byte, at hashbrown's 7/8 load) while meshing.
const BYTES_PER_VERTEX: u64 = 24 + 34;
/// A stored form factor: its column (u32) and value (f64) in the CSR matrix.
const MATRIX_BYTES_PER_ENTRY: u64 = 12;
/// A form factor written as JSON (measured: 27.5 bytes per entry on the Cornell box), or as
/// safetensors (u32 column, f32 value).
const JSON_BYTES_PER_ENTRY: u64 = 32;
const SAFETENSORS_BYTES_PER_ENTRY: u64 = 8;
/// What a job holds however small: the plan, the status, the parameters, small buffers.
const FIXED_BYTES: u64 = 1 << 20;

/// The estimate, term by term (bytes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct MemoryEstimate {
    /// The scene and its mesh: what a queued job holds.
    pub input: u64,
    /// The solve's per-element structures (BSP, solver arrays, accumulators, output), and
    /// the rows a shooting solve keeps for later shots ([`rows_bytes`]).
    pub solve: u64,
    /// Hemicube buffers (one per thread) and the delta form factor tables.
    pub hemicubes: u64,
    /// The element form-factor matrix and its encoding, when `form_factors` is on.
    pub form_factors: u64,
    /// The kept transport, with `keep_transport` (`solver::Transport`): every patch's row.
    pub transport: u64,
}

impl MemoryEstimate {
    pub fn total(&self) -> u64 {
        self.input + self.solve + self.hemicubes + self.form_factors + self.transport
    }

    /// The parameter that most changes the total: what an error should tell a client to
    /// change.
    pub fn dominant_parameter(&self) -> &'static str {
        let terms = [
            (self.input + self.solve, "element_size"),
            (self.hemicubes, "resolution"),
            (self.form_factors, "form_factors"),
            (self.transport, "keep_transport"),
        ];
        terms
            .iter()
            .max_by_key(|t| t.0)
            .map_or("element_size", |t| t.1)
    }
}

/// The bytes of every patch's row as a shooting solve counts them: a row holds one entry per receiver its
/// hemicubes show (at most one per pixel of each sample point's hemicube, heavy sources' 16
/// included, and per element) and, for the receivers whose plane cuts the patch, one per
/// element of the patch facing them: twice the first bound. It does not count the near
/// receivers' entries, one per element of the patch each (`solver::shoot::fine_receivers`):
/// a shooting solve keeps only the rows that fit this ([`rows_bytes`]) and draws the others
/// again, so what it holds stays within the estimate whatever their size.
fn rows_bound(patches: u64, elements: u64, params: &SolveParams) -> u64 {
    super::Transport::estimate_bytes(patches, entries_per_row(elements, params), elements, 0)
}

/// One hemicube row's entries: see [`rows_bound`].
fn entries_per_row(elements: u64, params: &SolveParams) -> u64 {
    let samples = (params.samples as u64).max(16);
    let pixels = (hemicube_pixels(params.max_resolution() as usize) as u64).saturating_mul(samples);
    elements.min(pixels).saturating_mul(2)
}

/// A transport, which keeps every row whatever its size: [`rows_bound`]'s entries and the near
/// receivers', at most [`super::shoot::NEAR_BUDGET`] per row and one per element for each
/// element of the (mean) patch, and the factors of `lights` punctual lights per element.
fn transport_bound(patches: u64, elements: u64, lights: u64, params: &SolveParams) -> u64 {
    let per_patch = elements.div_ceil(patches.max(1));
    let near = (super::shoot::NEAR_BUDGET as u64).min(elements.saturating_mul(per_patch));
    let per_row = entries_per_row(elements, params).saturating_add(near);
    super::Transport::estimate_bytes(patches, per_row, elements, lights)
}

/// What a shooting solve may keep of its rows for later shots (`solver::shoot`): the bound
/// of [`rows_bound`], and never more than [`super::shoot::ROW_CACHE_BYTES`]. The solve keeps
/// rows only while they fit it, so the estimate covers them.
pub fn rows_bytes(patches: u64, elements: u64, params: &SolveParams) -> u64 {
    rows_bound(patches, elements, params).min(super::shoot::ROW_CACHE_BYTES)
}

/// Estimates the heap of solving a scene of `triangles` triangles and `lights` punctual
/// lights meshed to `count` with `params` on `threads` threads.
pub fn estimate(
    triangles: usize,
    lights: usize,
    count: &MeshCount,
    params: &SolveParams,
    threads: usize,
) -> MemoryEstimate {
    // Refinement may grow the mesh up to its cap; the count is of the unrefined mesh.
    let grown;
    let count = if params.refine_passes() > 0 {
        let g = super::adapt::MAX_GROWTH;
        grown = MeshCount {
            elements: count.elements.saturating_mul(g),
            vertices: count.vertices.saturating_mul(g),
            ..*count
        };
        &grown
    } else {
        count
    };
    let size = |n: u64, each: usize| n.saturating_mul(each as u64);
    let input = FIXED_BYTES
        + size(triangles as u64, std::mem::size_of::<Triangle>())
        + size(count.elements, std::mem::size_of::<Element>())
        + size(count.patches, std::mem::size_of::<Patch>())
        + count.vertices.saturating_mul(BYTES_PER_VERTEX);
    let accumulators = (threads.max(1) as u64).saturating_mul(ACCUMULATOR_BYTES_PER_ELEMENT);
    let solve = count
        .elements
        .saturating_mul(SOLVE_BYTES_PER_ELEMENT.saturating_add(accumulators));
    // A refined pass may draw finer hemicubes than the first (`SolveParams::pass_resolution`).
    let n = params.max_resolution() as usize;
    let tables = DeltaTable::bytes_at(n) as u64;
    let hemicubes = tables + (threads.max(1) as u64) * hemicube_bytes(params.method, n) as u64;
    let form_factors = if params.form_factors {
        // Every row can hold at most one entry per element and per hemicube pixel.
        let pixels = hemicube_pixels(n) as u64;
        let entries = count.elements.saturating_mul(count.elements.min(pixels));
        let encoded = match params.ff_format {
            FfFormat::Json => JSON_BYTES_PER_ENTRY,
            FfFormat::Safetensors => SAFETENSORS_BYTES_PER_ENTRY,
        };
        entries.saturating_mul(MATRIX_BYTES_PER_ENTRY + encoded)
    } else {
        0
    };
    let transport = if params.keep_transport && !params.form_factors {
        transport_bound(count.patches, count.elements, lights as u64, params)
    } else {
        0
    };
    // A shooting solve keeps its rows for later shots, within a cap: set by the element size.
    let solve = if params.form_factors || params.keep_transport {
        solve
    } else {
        solve.saturating_add(rows_bytes(count.patches, count.elements, params))
    };
    MemoryEstimate {
        input,
        solve,
        hemicubes,
        form_factors,
        transport,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::RawParams;

    fn params(pairs: &[(&str, &str)]) -> SolveParams {
        RawParams::from_pairs(pairs.iter().copied())
            .unwrap()
            .validate(1.0)
            .unwrap()
    }

    #[test]
    fn terms_follow_their_parameters() {
        let count = MeshCount {
            patches: 1_000,
            elements: 10_000,
            vertices: 12_000,
        };
        let base = estimate(100, 0, &count, &params(&[]), 2);
        assert_eq!(base.form_factors, 0);
        assert_eq!(base.dominant_parameter(), "element_size");
        let big = estimate(
            100,
            0,
            &count,
            &params(&[("method", "zbuffer"), ("resolution", "4096")]),
            2,
        );
        assert!(big.hemicubes > 256 << 20);
        assert_eq!(big.dominant_parameter(), "resolution");
        let ff = estimate(100, 0, &count, &params(&[("form_factors", "true")]), 2);
        assert_eq!(ff.dominant_parameter(), "form_factors");
        assert!(ff.total() > 10_000 * 10_000 * 12);
        let kept = estimate(100, 3, &count, &params(&[("keep_transport", "true")]), 2);
        // A shooting solve keeps its rows too, within the cap.
        assert_eq!(base.transport, 0);
        assert!(base.solve > kept.solve);
        assert!(base.solve - kept.solve <= super::super::shoot::ROW_CACHE_BYTES);
        assert!(kept.transport >= 1_000 * 10_000 * 12 + 10_000 * 3 * 8);
        assert_eq!(kept.dominant_parameter(), "keep_transport");
        // Refinement may grow the mesh to its cap: the estimate holds that mesh.
        let refined = estimate(100, 0, &count, &params(&[("refine", "2")]), 2);
        assert!(refined.input > base.input && refined.solve > base.solve);
        let grown = MeshCount {
            elements: 4 * count.elements,
            vertices: 4 * count.vertices,
            ..count
        };
        // ... and the hemicubes of its last pass, whose resolution doubles per pass (256,
        // 512, 1024) where it was not given.
        let last = params(&[("resolution", "1024")]);
        assert_eq!(refined, estimate(100, 0, &grown, &last, 2));
        assert!(refined.hemicubes > base.hemicubes);
        let pinned = params(&[("refine", "2"), ("resolution", "256")]);
        assert_eq!(
            estimate(100, 0, &count, &pinned, 2),
            estimate(100, 0, &grown, &params(&[]), 2)
        );
    }
}
