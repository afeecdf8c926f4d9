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

/// The hemicube frame at element `i`'s centroid, in the scene's centred coordinates.
pub fn element_frame(mesh: &Mesh, vis: &VisScene, i: usize) -> Frame {
    let e = &mesh.elements[i];
    Frame::new(e.centroid - vis.centre, e.normal, 0.0)
}

/// The rows `F(i → j)` of the elements `i` that `selected` accepts (the others are left
/// empty), computed in parallel on the current rayon pool with `workspaces`. `progress` is
/// called once per finished row.
pub fn element_rows(
    mesh: &Mesh,
    vis: &VisScene,
    workspaces: &Workspaces,
    selected: &(dyn Fn(usize) -> bool + Sync),
    progress: &(dyn Fn(usize) + Sync),
) -> FormFactorMatrix {
    let n = mesh.elements.len();
    let mut rows: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    let chunk = (n / (rayon::current_num_threads() * 8)).max(1);
    rows.par_chunks_mut(chunk)
        .enumerate()
        .for_each(|(ci, out)| {
            workspaces.with(|ws, acc| {
                for (k, row) in out.iter_mut().enumerate() {
                    let i = ci * chunk + k;
                    if !selected(i) {
                        continue;
                    }
                    ws.form_factors(vis, &element_frame(mesh, vis, i), acc);
                    acc.drain_sorted(row);
                    progress(1);
                }
            })
        });
    let mut m = FormFactorMatrix {
        rows: n,
        row_offsets: Vec::with_capacity(n + 1),
        ..Default::default()
    };
    m.row_offsets.push(0);
    for row in rows {
        m.columns.extend(row.iter().map(|&(c, _)| c));
        m.values.extend(row.iter().map(|&(_, v)| v));
        m.row_offsets.push(m.columns.len() as u64);
    }
    m
}
