//! Groups of a node's own fragments: a node can hold thousands of coplanar fragments spread
//! over the whole scene (the floors of every room of a building lie in one plane), so its
//! fragments are sorted into spatially coherent groups of at most [`GROUP`], each with its
//! bounds, which an occlusion test can skip. The groups are the leaves of the median splits
//! that made them, and the splits are kept too, in pre-order, each with the bounds of all it
//! holds: a test skips a hidden room's whole share of the floor at once, not group by group.
//! The order of coplanar fragments does not matter to visibility (from off their plane none
//! can hide another).

use std::ops::ControlFlow;

use glam::DVec3;

use super::{Bsp, Group};
use crate::geometry::Aabb;

/// Most fragments in one group.
pub const GROUP: usize = 16;

impl Bsp {
    /// Sorts every node's fragments into groups and records them.
    pub(super) fn group_fragments(&mut self) {
        self.groups.clear();
        let mut order: Vec<(DVec3, super::Fragment)> = Vec::new();
        for i in 0..self.nodes.len() {
            let node = self.nodes[i];
            let range =
                node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize;
            order.clear();
            for f in &self.fragments[range.clone()] {
                let p = self.fragment_points(f);
                order.push((super::corner_mean(p), *f));
            }
            let first_group = self.groups.len() as u32;
            let mut spans = Vec::new();
            split(&mut order, 0, &mut spans);
            for (k, f) in order.iter().enumerate() {
                self.fragments[range.start + k] = f.1;
            }
            for (start, len, span) in spans {
                let first = range.start + start;
                let mut bounds = Aabb::EMPTY;
                for f in &self.fragments[first..first + len] {
                    for &p in self.fragment_points(f) {
                        bounds.add(p);
                    }
                }
                self.groups.push(Group {
                    first: first as u32,
                    count: len as u32,
                    bounds,
                    contained: false,
                    span: span as u32,
                });
            }
            self.nodes[i].first_group = first_group;
            self.nodes[i].group_count = self.groups.len() as u32 - first_group;
        }
        self.mark_groups_contained(&|_| false);
    }

    /// Passes each of `node`'s groups to `leaf`, in order, until `leaf` breaks, skipping what
    /// `reject` says: a rejected group, or a rejected split with every group it holds (which
    /// are then not tested).
    #[inline]
    pub(super) fn node_groups(
        &self,
        node: &super::Node,
        mut reject: impl FnMut(&Group) -> bool,
        mut leaf: impl FnMut(&Group) -> ControlFlow<()>,
    ) -> ControlFlow<()> {
        let (mut k, end) = (
            node.first_group as usize,
            (node.first_group + node.group_count) as usize,
        );
        while k < end {
            let g = &self.groups[k];
            if reject(g) {
                k += g.span.max(1) as usize;
                continue;
            }
            k += 1;
            if g.is_leaf() {
                leaf(g)?;
            }
        }
        ControlFlow::Continue(())
    }

    /// A group is contained when each of its polygons (but the loose ones) has all its
    /// fragments in it.
    pub(super) fn mark_groups_contained(&mut self, loose: &dyn Fn(u32) -> bool) {
        let sources = self
            .fragments
            .iter()
            .map(|f| f.source as usize + 1)
            .max()
            .unwrap_or(0);
        let mut total = vec![0u32; sources];
        for f in &self.fragments {
            total[f.source as usize] += 1;
        }
        let mut here = vec![0u32; sources];
        for g in &mut self.groups {
            let range = g.first as usize..(g.first + g.count) as usize;
            for f in &self.fragments[range.clone()] {
                here[f.source as usize] += 1;
            }
            g.contained = self.fragments[range.clone()]
                .iter()
                .all(|f| loose(f.source) || here[f.source as usize] == total[f.source as usize]);
            for f in &self.fragments[range] {
                here[f.source as usize] = 0;
            }
        }
    }
}

/// Splits `items[..]` (offset `at` in the node) at the median centroid along the longest
/// extent until each part has at most [`GROUP`] fragments; pushes `(start, len, span)` of
/// each split and part in pre-order, `span` the entries of its subtree (1 for a part).
fn split(items: &mut [(DVec3, super::Fragment)], at: usize, out: &mut Vec<(usize, usize, usize)>) {
    if items.len() <= GROUP {
        if !items.is_empty() {
            out.push((at, items.len(), 1));
        }
        return;
    }
    let me = out.len();
    out.push((at, items.len(), 0));
    let bounds: Aabb = items.iter().map(|i| i.0).collect();
    let e = bounds.max - bounds.min;
    let axis = if e.x >= e.y && e.x >= e.z {
        0
    } else if e.y >= e.z {
        1
    } else {
        2
    };
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    let (lo, hi) = items.split_at_mut(mid);
    split(lo, at, out);
    split(hi, at + mid, out);
    out[me].2 = out.len() - me;
}

#[cfg(test)]
mod tests {
    use std::ops::ControlFlow;

    use glam::DVec3;

    use super::super::{build, Order, SplitHeuristic};

    #[test]
    fn a_rejected_split_skips_every_group_it_holds() {
        // 8 × 8 unit squares in the plane z = 0, x and y in -4..4: one node of 64 fragments,
        // 4 groups of 16 under 3 splits.
        let squares: Vec<(Vec<DVec3>, DVec3)> = (0..64)
            .map(|k| {
                let (x, y) = ((k % 8) as f64 - 4.0, (k / 8) as f64 - 4.0);
                let c = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
                let corners = c
                    .iter()
                    .map(|&[u, v]| DVec3::new(x + u, y + v, 0.0))
                    .collect();
                (corners, DVec3::Z)
            })
            .collect();
        let bsp = build(&squares, SplitHeuristic::default());
        bsp.assert_well_formed().unwrap();
        assert_eq!(bsp.nodes.len(), 1);
        let spans: Vec<(u32, u32)> = bsp.groups.iter().map(|g| (g.count, g.span)).collect();
        assert_eq!(
            spans,
            [
                (64, 7),
                (32, 3),
                (16, 1),
                (16, 1),
                (32, 3),
                (16, 1),
                (16, 1)
            ]
        );
        // Rejecting what lies wholly at x < 0 visits exactly the other half, and tests no
        // group under a rejected split.
        let (mut visited, mut tested) = (Vec::new(), 0);
        bsp.traverse_groups(
            DVec3::new(0.5, 0.5, 3.0),
            Order::FrontToBack,
            &mut Vec::new(),
            |_, _| false,
            |g| {
                tested += 1;
                g.bounds.max.x <= 0.0
            },
            |_, f| {
                visited.push(bsp.fragment_points(f)[0].x);
                ControlFlow::Continue(())
            },
        );
        assert_eq!(visited.len(), 32);
        assert!(visited.iter().all(|&x| x >= 0.0));
        assert_eq!(
            tested, 5,
            "the root split, one rejected split and one split's two groups"
        );
    }
}
