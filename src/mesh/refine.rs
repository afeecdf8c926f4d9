//! Adaptive elements: leaves of the element subdivision marked for one more level, and the
//! closure that keeps a refined mesh free of T-vertices.
//!
//! A leaf is named by the bits of its centroid and its depth ([`Leaf`]). Meshing is
//! deterministic, so meshing the scene again with the same sizes makes the same leaves, bit
//! for bit: a [`Refinement`] (the leaves to split once more) therefore describes a refined
//! mesh without keeping any mesh, and refinements of several passes simply add up (a leaf
//! marked at depth 1 is only reached because its parent, marked at depth 0, was split).
//!
//! A marked leaf is bisected to half its size: its longest edge, and every edge it has, is
//! split at its midpoint. A neighbour left whole then has a vertex in the middle of its edge
//! (a T-vertex), where baked vertex colours would jump. [`conform`] closes it, as red–green
//! refinement does: a face whose edge midpoint is a vertex of the mesh is split there, again
//! until no edge has one (each piece an element of its own, named by the leaf it came from).
//! Because bisection's midpoints are bit-identical from both sides (`(a + b) / 2` commutes),
//! finding them is an exact look-up, and the closure adds no vertex of its own.

use std::collections::HashSet;

use glam::DVec3;

use super::bisect::bisect;
use crate::geometry::triangle_centroid;

/// Most levels a leaf can be refined by: each halves the element size, so 4 levels make an
/// element 1/16 of the size it was meshed at (~256 times fewer area) — beyond that a finer
/// `element_size` is the cheaper request.
pub const MAX_LEVELS: u32 = 4;

/// One leaf of the element subdivision (or one clustering unit): its centroid's bits and the
/// number of refinements that made it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Leaf {
    centroid: [u64; 3],
    pub depth: u8,
}

impl Leaf {
    pub fn of(corners: &[DVec3; 3], depth: u8) -> Leaf {
        Leaf {
            centroid: super::weld::key(triangle_centroid(corners)),
            depth,
        }
    }
}

/// The leaves to split once more when the scene is meshed again.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Refinement {
    marked: HashSet<Leaf>,
}

impl Refinement {
    /// Marks `leaf` for one more level (beyond [`MAX_LEVELS`], nothing).
    pub fn mark(&mut self, leaf: Leaf) -> bool {
        (leaf.depth as u32) < MAX_LEVELS && self.marked.insert(leaf)
    }

    pub fn is_empty(&self) -> bool {
        self.marked.is_empty()
    }

    pub fn len(&self) -> usize {
        self.marked.len()
    }

    fn contains(&self, leaf: &Leaf) -> bool {
        self.marked.contains(leaf)
    }
}

/// Emits the leaves `v` (a leaf of size `size` > 0 at `depth`) becomes under `refinement`:
/// `v` itself, or if it is marked, its bisection to half the size, each refined in turn.
pub(super) fn refined(
    v: [DVec3; 3],
    size: f64,
    depth: u8,
    refinement: &Refinement,
    emit: &mut dyn FnMut([DVec3; 3], Leaf, f64),
) {
    let leaf = Leaf::of(&v, depth);
    if refinement.is_empty() || !refinement.contains(&leaf) {
        return emit(v, leaf, size);
    }
    let half = size / 2.0;
    let Ok(()) = bisect(v, half, &mut |w| -> Result<(), std::convert::Infallible> {
        refined(w, half, depth + 1, refinement, emit);
        Ok(())
    });
}

/// Emits `v` split at every edge midpoint that is a vertex of the mesh (`is_vertex`), so that
/// no other face's corner lies inside one of its edges; `v` itself where none is. The pieces
/// keep `v`'s winding and cover it exactly.
pub(super) fn conform(
    v: [DVec3; 3],
    is_vertex: &dyn Fn(DVec3) -> bool,
    emit: &mut dyn FnMut([DVec3; 3]),
) {
    // The longest such edge first, so the pieces stay as well shaped as bisection's.
    let mut edges = [0usize, 1, 2];
    edges.sort_by(|&i, &j| {
        let len = |k: usize| v[k].distance_squared(v[(k + 1) % 3]);
        len(j).total_cmp(&len(i))
    });
    for i in edges {
        let (a, b, c) = (v[i], v[(i + 1) % 3], v[(i + 2) % 3]);
        let m = (a + b) * 0.5;
        // A midpoint that rounds onto an end is no split (the bisection floor's case).
        if m != a && m != b && is_vertex(m) {
            conform([a, m, c], is_vertex, emit);
            conform([m, b, c], is_vertex, emit);
            return;
        }
    }
    emit(v)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{longest_edge, triangle_area};

    fn leaves(v: [DVec3; 3], size: f64, r: &Refinement) -> Vec<([DVec3; 3], Leaf, f64)> {
        let mut out = Vec::new();
        refined(v, size, 0, r, &mut |w, l, s| out.push((w, l, s)));
        out
    }

    #[test]
    fn a_marked_leaf_is_cut_to_half_its_size_and_only_it() {
        let v = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let mut r = Refinement::default();
        assert_eq!(leaves(v, 2.0, &r).len(), 1);
        r.mark(Leaf::of(&v, 0));
        let once = leaves(v, 2.0, &r);
        assert!(once.len() >= 2);
        for (w, l, s) in &once {
            assert_eq!((l.depth, *s), (1, 1.0));
            assert!(longest_edge(w) <= 1.0 + 1e-9);
        }
        // Marking one of the children refines it alone, a level deeper.
        r.mark(once[0].1);
        let twice = leaves(v, 2.0, &r);
        assert!(twice.len() > once.len());
        assert_eq!(
            twice.iter().filter(|x| x.1.depth == 2).count(),
            twice.len() - once.len() + 1
        );
        let area: f64 = twice.iter().map(|x| triangle_area(&x.0)).sum();
        assert!((area - 0.5).abs() < 1e-15);
        // Levels stop at MAX_LEVELS.
        assert!(!r.mark(Leaf {
            depth: MAX_LEVELS as u8,
            ..Leaf::default()
        }));
    }

    #[test]
    fn closure_splits_where_a_neighbour_has_a_midpoint_and_keeps_area_and_winding() {
        let v = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        // The neighbour across the long edge was split at its midpoint and again at the
        // midpoint of one half.
        let m = (v[1] + v[2]) * 0.5;
        let q = (v[1] + m) * 0.5;
        let vertices = [m, q];
        let is_vertex = |p: DVec3| vertices.contains(&p);
        let mut out = Vec::new();
        conform(v, &is_vertex, &mut |w| out.push(w));
        assert_eq!(out.len(), 3);
        let area: f64 = out.iter().map(triangle_area).sum();
        assert!((area - 1.0).abs() < 1e-15);
        let n = crate::geometry::triangle_normal(&v).unwrap();
        for w in &out {
            assert!(crate::geometry::triangle_normal(w).unwrap().dot(n) > 0.999);
        }
        let corners: Vec<DVec3> = out.iter().flatten().copied().collect();
        assert!(corners.contains(&m) && corners.contains(&q));
        // Without such a vertex the face is left alone.
        let mut alone = Vec::new();
        conform(v, &|_| false, &mut |w| alone.push(w));
        assert_eq!(alone, vec![v]);
    }
}
