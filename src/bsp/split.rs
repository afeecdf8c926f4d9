//! Classifying and splitting a convex polygon by a plane.

use glam::DVec3;

use super::Plane;

/// Where a polygon lies relative to a plane.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Every corner within epsilon of the plane.
    Coplanar,
    Front,
    Back,
    /// Corners on both sides.
    Spanning,
}

/// Classifies `points` (a polygon's corners, or an outline's) against `plane`.
pub fn classify<'a>(points: impl IntoIterator<Item = &'a DVec3>, plane: &Plane, eps: f64) -> Class {
    let (mut front, mut back) = (false, false);
    for &p in points {
        let d = plane.distance(p);
        front |= d > eps;
        back |= d < -eps;
    }
    match (front, back) {
        (false, false) => Class::Coplanar,
        (true, false) => Class::Front,
        (false, true) => Class::Back,
        (true, true) => Class::Spanning,
    }
}

/// Splits a spanning polygon into its front and back parts (appended to `front` and `back`).
/// Corners within epsilon of the plane go to both. Crossing points are computed from the
/// lexicographically smaller endpoint, so neighbours sharing an edge split it identically.
pub fn split(
    points: &[DVec3],
    plane: &Plane,
    eps: f64,
    front: &mut Vec<DVec3>,
    back: &mut Vec<DVec3>,
) {
    let n = points.len();
    for i in 0..n {
        let p = points[i];
        let q = points[(i + 1) % n];
        let (dp, dq) = (plane.distance(p), plane.distance(q));
        let side = |d: f64| {
            if d > eps {
                1
            } else if d < -eps {
                -1
            } else {
                0
            }
        };
        let (sp, sq) = (side(dp), side(dq));
        if sp >= 0 {
            front.push(p);
        }
        if sp <= 0 {
            back.push(p);
        }
        if sp * sq < 0 {
            let (s, ds, e, de) = if p.to_array() <= q.to_array() {
                (p, dp, q, dq)
            } else {
                (q, dq, p, dp)
            };
            let x = s + (e - s) * (ds / (ds - de));
            front.push(x);
            back.push(x);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_a_triangle_into_a_triangle_and_a_quad() {
        let t = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
        ];
        let plane = Plane {
            normal: DVec3::X,
            offset: 1.0,
        };
        assert_eq!(classify(&t, &plane, 1e-9), Class::Spanning);
        let (mut f, mut b) = (Vec::new(), Vec::new());
        split(&t, &plane, 1e-9, &mut f, &mut b);
        assert_eq!((f.len(), b.len()), (3, 4));
        assert!(f.iter().all(|p| p.x >= 1.0 - 1e-12) && b.iter().all(|p| p.x <= 1.0 + 1e-12));
    }

    #[test]
    fn a_corner_on_the_plane_goes_to_both_sides() {
        let t = [
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let plane = Plane {
            normal: DVec3::X,
            offset: 1.0,
        };
        let (mut f, mut b) = (Vec::new(), Vec::new());
        split(&t, &plane, 1e-9, &mut f, &mut b);
        assert_eq!((f.len(), b.len()), (3, 3));
    }
}
