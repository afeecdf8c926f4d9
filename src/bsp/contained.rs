//! Which subtrees hold whole polygons: a subtree is *contained* when every input polygon with a
//! fragment in it has all its fragments in it. Skipping a contained subtree skips whole
//! polygons, so what a hemicube sums per polygon (visible and covered pixels alike) is
//! unchanged for every polygon it still visits; culling uses only such subtrees.
//!
//! A hidden subtree adds no visible pixel either way, so only polygons whose covered pixels
//! are read need this. [`Bsp::set_loose`] names the others (the faces of clustered
//! receivers, whose visible fraction is taken against a closed form): their splits do not
//! stop a subtree from being skipped.

use super::{Bsp, NONE};

impl Bsp {
    /// Recomputes the `contained` flags of nodes and groups with the polygons `loose` accepts
    /// treated as whole wherever their fragments are (see the module documentation).
    pub fn set_loose(&mut self, loose: &dyn Fn(u32) -> bool) {
        self.mark_contained(loose);
        self.mark_groups_contained(loose);
    }

    /// Sets every node's `contained` flag.
    pub(super) fn mark_contained(&mut self, loose: &dyn Fn(u32) -> bool) {
        let n = self.nodes.len();
        let mut parent = vec![NONE; n];
        let mut depth = vec![0u32; n];
        // Children are created after their parents, so a forward pass sees parents first.
        for i in 0..n {
            for child in [self.nodes[i].front, self.nodes[i].back] {
                if child != NONE {
                    parent[child as usize] = i as u32;
                    depth[child as usize] = depth[i] + 1;
                }
            }
        }
        // Each polygon's fragments' nodes; most polygons have one fragment, in one node.
        let sources = self
            .fragments
            .iter()
            .map(|f| f.source)
            .max()
            .map_or(0, |m| m as usize + 1);
        let mut home = vec![NONE; sources];
        let mut lca = vec![NONE; sources];
        let mut split = Vec::new();
        for (i, node) in self.nodes.iter().enumerate() {
            let range =
                node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize;
            for f in &self.fragments[range] {
                let s = f.source as usize;
                if loose(f.source) {
                    continue;
                }
                if home[s] == NONE {
                    home[s] = i as u32;
                    lca[s] = i as u32;
                } else if lca[s] != i as u32 {
                    split.push((s, i as u32));
                    lca[s] = common_ancestor(lca[s], i as u32, &parent, &depth);
                }
            }
        }
        for node in &mut self.nodes {
            node.contained = true;
        }
        // A node strictly below a split polygon's common ancestor, on the way up from one of
        // its fragments, holds part of it but not all.
        let mark = |mut at: u32, top: u32, nodes: &mut Vec<super::Node>| {
            while at != top && at != NONE {
                nodes[at as usize].contained = false;
                at = parent[at as usize];
            }
        };
        for &(s, at) in &split {
            mark(at, lca[s], &mut self.nodes);
            mark(home[s], lca[s], &mut self.nodes);
        }
    }
}

fn common_ancestor(mut a: u32, mut b: u32, parent: &[u32], depth: &[u32]) -> u32 {
    while depth[a as usize] > depth[b as usize] {
        a = parent[a as usize];
    }
    while depth[b as usize] > depth[a as usize] {
        b = parent[b as usize];
    }
    while a != b {
        a = parent[a as usize];
        b = parent[b as usize];
    }
    a
}
