//! Groups of a node's own fragments: a node can hold thousands of coplanar fragments spread
//! over the whole scene (the floors of every room of a building lie in one plane), so its
//! fragments are sorted into spatially coherent groups of at most [`GROUP`], each with its
//! bounds, which an occlusion test can skip one by one. The order of coplanar fragments does
//! not matter to visibility (from off their plane none can hide another).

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
                order.push((p.iter().copied().sum::<DVec3>() / p.len() as f64, *f));
            }
            let first_group = self.groups.len() as u32;
            let mut spans = Vec::new();
            split(&mut order, 0, &mut spans);
            for (k, f) in order.iter().enumerate() {
                self.fragments[range.start + k] = f.1;
            }
            for (start, len) in spans {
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
                });
            }
            self.nodes[i].first_group = first_group;
            self.nodes[i].group_count = self.groups.len() as u32 - first_group;
        }
        self.mark_groups_contained(&|_| false);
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
/// extent until each part has at most [`GROUP`] fragments; pushes `(start, len)` of each part.
fn split(items: &mut [(DVec3, super::Fragment)], at: usize, out: &mut Vec<(usize, usize)>) {
    if items.len() <= GROUP {
        if !items.is_empty() {
            out.push((at, items.len()));
        }
        return;
    }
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
}
