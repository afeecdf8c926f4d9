//! The tree's invariant, checked by tests: every fragment lies on the correct side of every
//! ancestor plane, and in its own node's plane, but for unordered nodes' planes (which
//! order nothing, and whose subtrees are unordered too); each node's groups tile its
//! fragments and bound them.

use super::{Bsp, NONE};

impl Bsp {
    /// `Err` names the first fragment that breaks the invariant.
    pub fn assert_well_formed(&self) -> Result<(), String> {
        if self.root == NONE {
            return Ok(());
        }
        // (node, ancestors as (node, on its front side)).
        let mut stack = vec![(self.root, Vec::<(u32, bool)>::new())];
        let tol = 2.0 * self.epsilon;
        while let Some((index, ancestors)) = stack.pop() {
            let node = &self.nodes[index as usize];
            let range =
                node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize;
            for (fi, f) in self.fragments[range.clone()].iter().enumerate() {
                for &p in self.fragment_points(f) {
                    // An unordered node's plane holds none of its fragments.
                    let d = if node.unordered {
                        0.0
                    } else {
                        node.plane.distance(p)
                    };
                    if d.abs() > tol {
                        return Err(format!(
                            "node {index}: fragment {} is {d:e} off its plane",
                            range.start + fi
                        ));
                    }
                    for &(a, front) in &ancestors {
                        let d = self.nodes[a as usize].plane.distance(p);
                        if (front && d < -tol) || (!front && d > tol) {
                            return Err(format!(
                                "node {index}: fragment {} is on the wrong side ({d:e}) of ancestor {a}",
                                range.start + fi
                            ));
                        }
                    }
                    if !self.nodes[index as usize].bounds.contains(p) {
                        return Err(format!(
                            "node {index}: bounds miss fragment {}",
                            range.start + fi
                        ));
                    }
                }
            }
            // Its groups cover its own fragments exactly, in order, and bound them.
            let groups = &self.groups
                [node.first_group as usize..(node.first_group + node.group_count) as usize];
            let mut next = range.start;
            for (k, g) in groups.iter().enumerate() {
                // A split's entries follow it: its span stays within the node's.
                if g.span == 0 || k + g.span as usize > groups.len() {
                    return Err(format!("node {index}: a split's span leaves its groups"));
                }
                let frags = &self.fragments[g.first as usize..(g.first + g.count) as usize];
                if !frags
                    .iter()
                    .flat_map(|f| self.fragment_points(f))
                    .all(|&p| g.bounds.contains(p))
                {
                    return Err(format!("node {index}: a split's bounds miss a fragment"));
                }
                if !g.is_leaf() {
                    continue;
                }
                if g.first as usize != next || g.count == 0 {
                    return Err(format!("node {index}: groups do not tile its fragments"));
                }
                next += g.count as usize;
                let frags = &self.fragments[g.first as usize..next];
                if !frags
                    .iter()
                    .flat_map(|f| self.fragment_points(f))
                    .all(|&p| g.bounds.contains(p))
                {
                    return Err(format!("node {index}: a group's bounds miss a fragment"));
                }
            }
            if next != range.end {
                return Err(format!("node {index}: groups do not tile its fragments"));
            }
            for (child, front) in [(node.front, true), (node.back, false)] {
                if child != NONE {
                    if node.unordered && !self.nodes[child as usize].unordered {
                        return Err(format!("node {index}: unordered, with an ordered child"));
                    }
                    // An unordered node's plane divides its fragments by their centroids
                    // only: its children may reach across it.
                    let mut a = ancestors.clone();
                    if !node.unordered {
                        a.push((index, front));
                    }
                    stack.push((child, a));
                }
            }
        }
        Ok(())
    }
}
