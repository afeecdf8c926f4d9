//! A BSP tree over convex polygons, for visibility order from any point.
//!
//! Each node holds a splitting plane and the fragments that lie in it; every fragment keeps
//! the index of the polygon it came from. Traversal visits fragments front to back (nearest
//! first) or back to front from an arbitrary point.

mod build;
mod contained;
mod group;
mod segment;
mod split;
mod traverse;
mod validate;

pub use build::{build, build_cancellable, build_unordered, build_with_noise, SplitHeuristic};
pub use split::{classify, Class};
pub use traverse::Order;

use glam::DVec3;

use crate::geometry::Aabb;

/// No child.
pub const NONE: u32 = u32::MAX;

/// A plane `normal · p = offset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: DVec3,
    pub offset: f64,
}

impl Plane {
    #[inline]
    pub fn distance(&self, p: DVec3) -> f64 {
        self.normal.dot(p) - self.offset
    }
}

/// A convex piece of an input polygon.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fragment {
    /// Its corners are `Bsp::points[first..first + count]`.
    pub first: u32,
    pub count: u32,
    /// Index of the input polygon it is part of.
    pub source: u32,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    pub plane: Plane,
    /// The fragments lying in the plane: `Bsp::fragments[first_fragment..][..fragment_count]`.
    pub first_fragment: u32,
    pub fragment_count: u32,
    pub front: u32,
    pub back: u32,
    /// Bounds of every fragment in this subtree.
    pub bounds: Aabb,
    /// Every polygon with a fragment in this subtree has all its fragments in it (see
    /// `contained.rs`): the subtree can be skipped whole.
    pub contained: bool,
    /// Fragments in this subtree, its own included.
    pub subtree_fragments: u32,
    /// Whether an occlusion test of this subtree is worth its cost: it holds at most half the
    /// fragments of the nearest ancestor that is tested (the root is). Down a chain of nodes
    /// that each peel off a fragment (a curved mesh's few-cuts leaves), a subtree whose test
    /// failed would otherwise be tested again at every level, one box per fragment; halving
    /// keeps the tests on any path to about log₂ of its fragments.
    pub tested: bool,
    /// Its own fragments' groups: `Bsp::groups[first_group..][..group_count]`.
    pub first_group: u32,
    pub group_count: u32,
    /// Its subtree holds the faces of one convex shell, none of which can hide another when
    /// the shell's back faces are skipped from outside it (`visibility/closed.rs`): its
    /// children and own fragments may be visited in any order, and its `plane` (through the
    /// median of their centroids) divides nothing, only suggests a near-first order. Its
    /// descendants are unordered too.
    pub unordered: bool,
}

/// A spatially coherent run of one node's fragments (`group.rs`): a group, or a split of
/// the node's fragments holding the entries after it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Group {
    /// Its fragments are `Bsp::fragments[first..first + count]`.
    pub first: u32,
    pub count: u32,
    pub bounds: Aabb,
    /// Each of its polygons has all its fragments in it: it can be skipped whole.
    pub contained: bool,
    /// Entries in its subtree, itself included: 1 for a group, whose fragments are visited;
    /// more for a split, whose fragments are its next `span - 1` entries' (skipping it skips
    /// them all).
    pub span: u32,
}

impl Group {
    /// Whether it is a group (its fragments visited here), not a split.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.span <= 1
    }
}

/// The tree.
#[derive(Clone, Debug)]
pub struct Bsp {
    pub points: Vec<DVec3>,
    pub fragments: Vec<Fragment>,
    pub nodes: Vec<Node>,
    pub groups: Vec<Group>,
    pub root: u32,
    /// Distance below which a point counts as in a plane (see [`build`]).
    pub epsilon: f64,
    /// Longest root-to-leaf path, in nodes.
    pub depth: usize,
}

/// The empty tree (no root), what a scene with nothing to hide builds.
impl Default for Bsp {
    fn default() -> Self {
        Bsp {
            points: Vec::new(),
            fragments: Vec::new(),
            nodes: Vec::new(),
            groups: Vec::new(),
            root: NONE,
            epsilon: 0.0,
            depth: 0,
        }
    }
}

/// The mean of a fragment's corners: where the build and the groups place it.
pub(crate) fn corner_mean(points: &[DVec3]) -> DVec3 {
    points.iter().copied().sum::<DVec3>() / points.len() as f64
}

impl Bsp {
    pub fn fragment_points(&self, f: &Fragment) -> &[DVec3] {
        &self.points[f.first as usize..(f.first + f.count) as usize]
    }

    pub fn is_empty(&self) -> bool {
        self.root == NONE
    }

    /// Lays the points out in the fragments' order, each fragment's corners after the one
    /// before it, and drops those of the pieces that splits replaced: a traversal visits the
    /// fragments in about their order, so it reads their points in sequence, where the
    /// build's order (inputs first, split pieces as they were made, subtrees as they were
    /// spliced) had it read them at random (on the 260k-triangle hall, the first read of a
    /// fragment's corner was a fifth of the traversal's time).
    pub(crate) fn order_points(&mut self) {
        let mut points = Vec::with_capacity(self.fragments.iter().map(|f| f.count as usize).sum());
        for f in &mut self.fragments {
            let first = points.len() as u32;
            points.extend_from_slice(&self.points[f.first as usize..(f.first + f.count) as usize]);
            f.first = first;
        }
        self.points = points;
    }
}
