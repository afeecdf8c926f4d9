//! Form factors between groups of elements (glTF nodes): `F(A → B) = Σ_{i∈A} a_i Σ_{j∈B} F_ij
//! / Σ_{i∈A} a_i`, summed from element rows as they are computed, so the element matrix is
//! never held.

use super::rows::fold_rows;
use super::{FormFactorMatrix, VisScene, Workspaces};
use crate::mesh::Mesh;

/// The surface-to-surface matrix of a grouping of elements.
#[derive(Clone, Debug, PartialEq)]
pub struct Aggregated {
    pub groups: usize,
    /// Receiving area of each group, `Σ_{i∈A} a_i`.
    pub areas: Vec<f64>,
    /// Elements in each group.
    pub elements: Vec<usize>,
    /// `F(A → B)` at `a * groups + b`.
    pub matrix: Vec<f64>,
}

/// Area-weighted sums `Σ_{i∈A} a_i F_ij` by group pair: a dense row for the current source
/// group, moved into a sparse list when the group changes (elements of a group are mostly
/// consecutive, so that is rare), which keeps a chunk's memory to the pairs it touched.
#[derive(Default)]
struct Partial {
    current: Option<usize>,
    dense: Vec<f64>,
    pairs: Vec<(usize, usize, f64)>,
}

impl Partial {
    fn flush(&mut self) {
        if let Some(a) = self.current.take() {
            for (b, v) in self.dense.iter_mut().enumerate() {
                if *v != 0.0 {
                    self.pairs.push((a, b, std::mem::take(v)));
                }
            }
        }
    }
}

impl Aggregated {
    fn new(mesh: &Mesh, group: &[usize], groups: usize) -> Self {
        let mut areas = vec![0.0; groups];
        let mut elements = vec![0; groups];
        for (e, &g) in mesh.elements.iter().zip(group) {
            areas[g] += e.area;
            elements[g] += 1;
        }
        Aggregated {
            groups,
            areas,
            elements,
            matrix: vec![0.0; groups * groups],
        }
    }

    /// `F(A → B)`.
    pub fn get(&self, a: usize, b: usize) -> f64 {
        self.matrix[a * self.groups + b]
    }

    /// Row `a` of the matrix.
    pub fn row(&self, a: usize) -> &[f64] {
        &self.matrix[a * self.groups..(a + 1) * self.groups]
    }

    /// Divides the area-weighted sums by each source group's area.
    fn normalise(mut self) -> Self {
        for a in 0..self.groups {
            let area = self.areas[a];
            for v in &mut self.matrix[a * self.groups..(a + 1) * self.groups] {
                *v = if area > 0.0 { *v / area } else { 0.0 };
            }
        }
        self
    }

    /// The aggregation of an element matrix (what [`aggregate_rows`] computes without one).
    pub fn from_matrix(mesh: &Mesh, group: &[usize], groups: usize, m: &FormFactorMatrix) -> Self {
        let mut agg = Aggregated::new(mesh, group, groups);
        for i in 0..m.rows {
            let a = group[i];
            let area = mesh.elements[i].area;
            for (j, f) in m.row(i) {
                agg.matrix[a * groups + group[j]] += area * f;
            }
        }
        agg.normalise()
    }
}

/// The matrix between the `groups` groups of elements (`group[i]` is element `i`'s), computed
/// in parallel on the current rayon pool; memory is the matrix, one row per worker and the
/// group pairs each chunk of rows touched. `progress` is called once per finished row. `vis`
/// has the elements as receivers, or the groups themselves ([`VisScene::grouped`] with the
/// same grouping: far fewer polygons to draw).
pub fn aggregate_rows(
    mesh: &Mesh,
    vis: &VisScene,
    workspaces: &Workspaces,
    group: &[usize],
    groups: usize,
    progress: &(dyn Fn(usize) + Sync),
) -> Aggregated {
    debug_assert!(!vis.grouped || vis.receivers == groups);
    let parts = fold_rows(
        mesh,
        vis,
        workspaces,
        &|_| true,
        progress,
        &|| Partial {
            dense: vec![0.0; groups],
            ..Partial::default()
        },
        &|p: &mut Partial, i, row| {
            let a = group[i];
            if p.current != Some(a) {
                p.flush();
                p.current = Some(a);
            }
            let area = mesh.elements[i].area;
            for &(j, f) in row {
                let b = if vis.grouped {
                    j as usize
                } else {
                    group[j as usize]
                };
                p.dense[b] += area * f;
            }
        },
    );
    let mut agg = Aggregated::new(mesh, group, groups);
    for mut p in parts {
        p.flush();
        for (a, b, v) in p.pairs {
            agg.matrix[a * groups + b] += v;
        }
    }
    agg.normalise()
}
