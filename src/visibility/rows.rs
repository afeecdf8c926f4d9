//! Form-factor rows of many elements, in parallel, one hemicube workspace per worker.

use rayon::prelude::*;
use serde::Serialize;

use super::{VisScene, Workspaces};
use crate::hemicube::Frame;
use crate::mesh::Mesh;

/// A sparse matrix in compressed rows: row `i` holds `F(i → columns[k])` for
/// `k in row_offsets[i]..row_offsets[i + 1]`, columns ascending.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FormFactorMatrix {
    pub rows: usize,
    pub row_offsets: Vec<u64>,
    pub columns: Vec<u32>,
    pub values: Vec<f64>,
}

impl FormFactorMatrix {
    /// `(column, value)` pairs of row `i`.
    pub fn row(&self, i: usize) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (a, b) = (
            self.row_offsets[i] as usize,
            self.row_offsets[i + 1] as usize,
        );
        self.columns[a..b]
            .iter()
            .map(|&c| c as usize)
            .zip(self.values[a..b].iter().copied())
    }

    pub fn row_sum(&self, i: usize) -> f64 {
        self.row(i).map(|(_, v)| v).sum()
    }

    /// `F(i → j)`, 0 where absent.
    pub fn get(&self, i: usize, j: usize) -> f64 {
        let (a, b) = (
            self.row_offsets[i] as usize,
            self.row_offsets[i + 1] as usize,
        );
        match self.columns[a..b].binary_search(&(j as u32)) {
            Ok(k) => self.values[a + k],
            Err(_) => 0.0,
        }
    }
}

/// The hemicube frame at element `i`'s centroid, in the scene's centred coordinates, turned
/// by [`GENERIC_TURN`](crate::hemicube::GENERIC_TURN).
pub fn element_frame(mesh: &Mesh, vis: &VisScene, i: usize) -> Frame {
    let e = &mesh.elements[i];
    Frame::new(
        e.centroid - vis.centre,
        e.normal,
        crate::hemicube::GENERIC_TURN,
    )
}

/// What [`fold_rows`] calls with each row: the chunk's state, the element, its row
/// `(column, F)` in column order.
pub type RowVisitor<'a, S> = dyn Fn(&mut S, usize, &[(u32, f64)]) + Sync + 'a;

/// Computes the rows `F(i → j)` of the elements `i` that `selected` accepts, in parallel on
/// the current rayon pool with `workspaces`, and hands each (with `i`) to `visit` together with
/// the state of its chunk of consecutive elements (made by `init`). No row outlives its
/// visit: memory is one row per worker plus what the states keep. Returns the states in
/// element order, so that folding them in order is deterministic. `progress` is called once
/// per finished row.
pub fn fold_rows<S: Send>(
    mesh: &Mesh,
    vis: &VisScene,
    workspaces: &Workspaces,
    selected: &(dyn Fn(usize) -> bool + Sync),
    progress: &(dyn Fn(usize) + Sync),
    init: &(dyn Fn() -> S + Sync),
    visit: &RowVisitor<'_, S>,
) -> Vec<S> {
    let n = mesh.elements.len();
    let chunk = (n / (rayon::current_num_threads() * 8)).max(1);
    (0..n.div_ceil(chunk))
        .into_par_iter()
        .map(|c| {
            workspaces.with(|ws, acc| {
                let mut state = init();
                let mut row = Vec::new();
                // Only the visible sums are drained.
                acc.set_coverage(false);
                for i in c * chunk..((c + 1) * chunk).min(n) {
                    if !selected(i) {
                        continue;
                    }
                    ws.form_factors(vis, &element_frame(mesh, vis, i), acc);
                    acc.drain_sorted(&mut row);
                    visit(&mut state, i, &row);
                    progress(1);
                }
                state
            })
        })
        .collect()
}

/// A chunk's rows: `(element, end)` marks where each row ends in `columns`/`values`.
#[derive(Default)]
struct PartialRows {
    ends: Vec<(usize, usize)>,
    columns: Vec<u32>,
    values: Vec<f64>,
}

/// The rows `F(i → j)` of the elements `i` that `selected` accepts (the others are left
/// empty), as one CSR matrix; see [`fold_rows`].
pub fn element_rows(
    mesh: &Mesh,
    vis: &VisScene,
    workspaces: &Workspaces,
    selected: &(dyn Fn(usize) -> bool + Sync),
    progress: &(dyn Fn(usize) + Sync),
) -> FormFactorMatrix {
    let parts = fold_rows(
        mesh,
        vis,
        workspaces,
        selected,
        progress,
        &PartialRows::default,
        &|part: &mut PartialRows, i, row| {
            part.columns.extend(row.iter().map(|&(c, _)| c));
            part.values.extend(row.iter().map(|&(_, v)| v));
            part.ends.push((i, part.columns.len()));
        },
    );
    let n = mesh.elements.len();
    let nnz = parts.iter().map(|p| p.columns.len()).sum();
    let mut m = FormFactorMatrix {
        rows: n,
        row_offsets: Vec::with_capacity(n + 1),
        columns: Vec::with_capacity(nnz),
        values: Vec::with_capacity(nnz),
    };
    m.row_offsets.push(0);
    for part in parts {
        let mut start = 0;
        for &(i, end) in &part.ends {
            // Rows skipped before `i` are empty.
            while m.row_offsets.len() <= i {
                m.row_offsets.push(m.columns.len() as u64);
            }
            m.columns.extend_from_slice(&part.columns[start..end]);
            m.values.extend_from_slice(&part.values[start..end]);
            m.row_offsets.push(m.columns.len() as u64);
            start = end;
        }
    }
    while m.row_offsets.len() <= n {
        m.row_offsets.push(m.columns.len() as u64);
    }
    m
}
