//! Whether anything in the tree crosses a segment: exact point-to-point visibility (a shadow
//! ray), for punctual lights.

use std::ops::ControlFlow;

use glam::DVec3;

use super::{Bsp, NONE};
use crate::geometry::Aabb;

/// Crossings this close to either end, as a fraction of the segment, do not count: the ends
/// lie on surfaces (a receiver's centre is in its own plane and in its neighbours'), and
/// f64 rounding of the crossing parameter is ~1e-15 relative; 1e-9 keeps a wide margin while
/// missing only occluders within a billionth of the segment's length of an end.
const END_MARGIN: f64 = 1e-9;

/// Whether the segment from `a` to `b` passes between the corners of the box (slab test).
fn segment_meets(bounds: &Aabb, a: DVec3, b: DVec3) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..3 {
        let (lo, hi, o, dk) = (bounds.min[k], bounds.max[k], a[k], d[k]);
        if dk.abs() < f64::MIN_POSITIVE {
            if o < lo || o > hi {
                return false;
            }
            continue;
        }
        let (mut u, mut v) = ((lo - o) / dk, (hi - o) / dk);
        if u > v {
            std::mem::swap(&mut u, &mut v);
        }
        t0 = t0.max(u);
        t1 = t1.min(v);
        if t0 > t1 {
            return false;
        }
    }
    true
}

/// Whether point `p` in the plane of the convex polygon `corners` (normal `n`) is inside it,
/// edges included, whichever way it is wound.
fn inside(corners: &[DVec3], n: DVec3, p: DVec3) -> bool {
    let (mut pos, mut neg) = (false, false);
    for k in 0..corners.len() {
        let (u, v) = (corners[k], corners[(k + 1) % corners.len()]);
        let s = (v - u).cross(p - u).dot(n);
        pos |= s > 0.0;
        neg |= s < 0.0;
        if pos && neg {
            return false;
        }
    }
    true
}

impl Bsp {
    /// Whether the segment from `a` to `b` crosses fragment `f` (convex, in one plane)
    /// strictly between its ends, as [`segment_blocked`](Self::segment_blocked) counts a
    /// crossing of a node's plane.
    fn fragment_crossed(&self, f: &super::Fragment, a: DVec3, b: DVec3) -> bool {
        let pts = self.fragment_points(f);
        let p0 = pts[0];
        // The fan's summed cross products: no one corner triple of a split piece need be
        // far from collinear.
        let n = pts
            .windows(2)
            .map(|w| (w[0] - p0).cross(w[1] - p0))
            .sum::<DVec3>()
            .normalize_or_zero();
        let (da, db) = (n.dot(a - p0), n.dot(b - p0));
        let eps = self.epsilon;
        if (da > eps && db > eps)
            || (da < -eps && db < -eps)
            || (da - db).abs() <= f64::MIN_POSITIVE
        {
            return false;
        }
        let t = da / (da - db);
        (END_MARGIN..=1.0 - END_MARGIN).contains(&t) && inside(pts, n, a + (b - a) * t)
    }

    /// Whether a fragment of an input polygon that `skip` does not accept crosses the segment
    /// from `a` to `b` strictly between its ends. Visits only the subtrees whose planes and
    /// bounds the segment reaches; `stack` is reused scratch.
    pub fn segment_blocked(
        &self,
        a: DVec3,
        b: DVec3,
        skip: impl Fn(u32) -> bool,
        stack: &mut Vec<u32>,
    ) -> bool {
        stack.clear();
        if self.root != NONE {
            stack.push(self.root);
        }
        while let Some(index) = stack.pop() {
            let node = &self.nodes[index as usize];
            if !segment_meets(&node.bounds, a, b) {
                continue;
            }
            if node.unordered {
                // Its plane divides nothing: both children, and each own fragment in its
                // own plane.
                stack.extend([node.front, node.back].into_iter().filter(|&c| c != NONE));
                let range = node.first_fragment as usize
                    ..(node.first_fragment + node.fragment_count) as usize;
                if self.fragments[range]
                    .iter()
                    .any(|f| !skip(f.source) && self.fragment_crossed(f, a, b))
                {
                    return true;
                }
                continue;
            }
            let (da, db) = (node.plane.distance(a), node.plane.distance(b));
            let eps = self.epsilon;
            if da > eps && db > eps {
                if node.front != NONE {
                    stack.push(node.front);
                }
                continue;
            }
            if da < -eps && db < -eps {
                if node.back != NONE {
                    stack.push(node.back);
                }
                continue;
            }
            for child in [node.front, node.back] {
                if child != NONE {
                    stack.push(child);
                }
            }
            // The segment meets this node's plane (or runs in it: no crossing to count).
            if (da - db).abs() <= f64::MIN_POSITIVE {
                continue;
            }
            let t = da / (da - db);
            if !(END_MARGIN..=1.0 - END_MARGIN).contains(&t) {
                continue;
            }
            let p = a + (b - a) * t;
            // Only the groups whose bounds (widened by the plane's epsilon) hold the crossing.
            let away = |g: &super::Group| {
                let (lo, hi) = (g.bounds.min - eps, g.bounds.max + eps);
                p.cmplt(lo).any() || p.cmpgt(hi).any()
            };
            let crossed = self.node_groups(node, away, |g| {
                let range = g.first as usize..(g.first + g.count) as usize;
                let hit = self.fragments[range].iter().any(|f| {
                    !skip(f.source) && inside(self.fragment_points(f), node.plane.normal, p)
                });
                if hit {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            });
            if crossed.is_break() {
                return true;
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::super::{build, SplitHeuristic};
    use super::*;

    fn square(z: f64) -> (Vec<DVec3>, DVec3) {
        let c = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]];
        (
            c.iter().map(|&[x, y]| DVec3::new(x, y, z)).collect(),
            DVec3::Z,
        )
    }

    #[test]
    fn a_square_between_the_ends_blocks_and_only_it() {
        let bsp = build(&[square(0.0), square(5.0)], SplitHeuristic::default());
        let mut stack = Vec::new();
        let (a, b) = (DVec3::new(0.2, 0.3, -1.0), DVec3::new(0.2, 0.3, 1.0));
        assert!(bsp.segment_blocked(a, b, |_| false, &mut stack));
        assert!(!bsp.segment_blocked(a, b, |s| s == 0, &mut stack));
        // Beside the square, and ending on it: not blocked.
        let beside = DVec3::new(1.5, 0.0, 1.0);
        assert!(!bsp.segment_blocked(DVec3::new(1.5, 0.0, -1.0), beside, |_| false, &mut stack));
        assert!(!bsp.segment_blocked(a, DVec3::new(0.2, 0.3, 0.0), |_| false, &mut stack));
        // Through both squares, skipping one: the other still blocks.
        let far = DVec3::new(0.0, 0.0, 9.0);
        assert!(bsp.segment_blocked(a, far, |s| s == 0, &mut stack));
    }
}
