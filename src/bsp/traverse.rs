//! Ordered traversal from a viewpoint.

use std::ops::ControlFlow;

use glam::DVec3;

use super::{Bsp, Fragment, Group, Node, NONE};

/// Visiting order relative to the viewpoint.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Nearest first: nothing visited later can hide anything visited earlier.
    FrontToBack,
    /// Farthest first (painter's order).
    BackToFront,
}

impl Bsp {
    /// Visits every fragment in `order` as seen from `eye`, skipping subtrees whose root
    /// `cull` rejects (by its bounds, or by what it has seen so far), until `visit` breaks.
    /// Uses an explicit stack (no recursion), so deep trees cannot overflow the thread's
    /// stack; `stack` is reused scratch.
    pub fn traverse(
        &self,
        eye: DVec3,
        order: Order,
        stack: &mut Vec<(u32, bool)>,
        mut cull: impl FnMut(&Node) -> bool,
        mut visit: impl FnMut(&Fragment) -> ControlFlow<()>,
    ) {
        self.traverse_groups(
            eye,
            order,
            stack,
            |_, node| cull(node),
            |_| false,
            |_, f| visit(f),
        )
    }

    /// [`traverse`](Self::traverse) that also skips the groups of a node's own fragments
    /// (`group.rs`) that `cull_group` rejects (a split it rejects, with all the groups it
    /// holds); `cull` is given each node's index with it,
    /// `visit` each fragment's (into [`Bsp::fragments`]).
    pub fn traverse_groups(
        &self,
        eye: DVec3,
        order: Order,
        stack: &mut Vec<(u32, bool)>,
        mut cull: impl FnMut(u32, &Node) -> bool,
        mut cull_group: impl FnMut(&Group) -> bool,
        mut visit: impl FnMut(u32, &Fragment) -> ControlFlow<()>,
    ) {
        stack.clear();
        if self.root != NONE {
            stack.push((self.root, false));
        }
        while let Some((index, expanded)) = stack.pop() {
            let node = &self.nodes[index as usize];
            if expanded {
                let done = self.node_groups(node, &mut cull_group, |g| {
                    let fragments = g.first as usize..(g.first + g.count) as usize;
                    for (i, f) in fragments.clone().zip(&self.fragments[fragments]) {
                        visit(i as u32, f)?;
                    }
                    ControlFlow::Continue(())
                });
                if done.is_break() {
                    return;
                }
                continue;
            }
            if cull(index, node) {
                continue;
            }
            let in_front = node.plane.distance(eye) >= 0.0;
            let (near, far) = if in_front {
                (node.front, node.back)
            } else {
                (node.back, node.front)
            };
            let (first, last) = match order {
                Order::FrontToBack => (near, far),
                Order::BackToFront => (far, near),
            };
            // Pushed in reverse: `first` is popped first, then this node's own fragments,
            // then `last`.
            if last != NONE {
                stack.push((last, false));
            }
            stack.push((index, true));
            if first != NONE {
                stack.push((first, false));
            }
        }
    }
}
