//! Measures of a single triangle.

use glam::DVec3;

/// A triangle whose area is below `DEGENERATE_AREA_RATIO × (longest edge)²` is treated as
/// having no area. The cross product of two edge vectors carries a relative rounding error of
/// about 1e-16 of `|e|²`; vertices come from f32 files and pass through an f64 transform, which
/// can add a few ulps more. 1e-12 leaves four orders of magnitude of margin above that noise,
/// while a sliver with aspect ratio 1e6 (area ≈ 5e-7 × edge²) is still kept.
pub const DEGENERATE_AREA_RATIO: f64 = 1e-12;

/// Twice the signed area vector, `(b − a) × (c − a)`.
fn cross(v: &[DVec3; 3]) -> DVec3 {
    (v[1] - v[0]).cross(v[2] - v[0])
}

/// Area of the triangle.
pub fn triangle_area(v: &[DVec3; 3]) -> f64 {
    0.5 * cross(v).length()
}

/// Unit normal following the counter-clockwise winding, or `None` for a degenerate triangle
/// (see [`DEGENERATE_AREA_RATIO`]).
pub fn triangle_normal(v: &[DVec3; 3]) -> Option<DVec3> {
    let c = cross(v);
    let len = c.length();
    let edge = longest_edge(v);
    let finite = c.is_finite() && edge.is_finite();
    if !finite || edge == 0.0 || 0.5 * len <= DEGENERATE_AREA_RATIO * edge * edge {
        return None;
    }
    Some(c / len)
}

/// Centroid (mean of the corners).
pub fn triangle_centroid(v: &[DVec3; 3]) -> DVec3 {
    (v[0] + v[1] + v[2]) / 3.0
}

/// The point of triangle `v` nearest to `p`.
pub fn closest_point(p: DVec3, v: &[DVec3; 3]) -> DVec3 {
    // Ericson, "Real-Time Collision Detection" (2005), 5.1.5: by the Voronoi regions of the
    // corners, then the edges, else the face.
    let [a, b, c] = *v;
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// Length of the longest edge.
pub fn longest_edge(v: &[DVec3; 3]) -> f64 {
    let a = v[0].distance(v[1]);
    let b = v[1].distance(v[2]);
    let c = v[2].distance(v[0]);
    a.max(b).max(c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_closest_point_is_inside_or_on_the_nearest_feature() {
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let inside = DVec3::new(0.2, 0.3, 5.0);
        assert!((closest_point(inside, &t) - DVec3::new(0.2, 0.3, 0.0)).length() < 1e-15);
        assert_eq!(closest_point(DVec3::new(-1.0, -1.0, 0.0), &t), DVec3::ZERO);
        assert_eq!(
            closest_point(DVec3::new(0.5, -2.0, 1.0), &t),
            DVec3::new(0.5, 0.0, 0.0)
        );
        let h = closest_point(DVec3::new(1.0, 1.0, 0.0), &t);
        assert!((h - DVec3::new(0.5, 0.5, 0.0)).length() < 1e-15);
    }

    const T: [DVec3; 3] = [DVec3::ZERO, DVec3::X, DVec3::Y];

    #[test]
    fn right_triangle_measures() {
        assert_eq!(triangle_area(&T), 0.5);
        assert_eq!(triangle_normal(&T), Some(DVec3::Z));
        assert_eq!(longest_edge(&T), 2f64.sqrt());
        assert_eq!(triangle_centroid(&T), DVec3::new(1.0 / 3.0, 1.0 / 3.0, 0.0));
    }

    #[test]
    fn collinear_and_repeated_corners_have_no_normal() {
        let collinear = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        let repeated = [DVec3::ZERO, DVec3::ZERO, DVec3::Y];
        let point = [DVec3::ONE; 3];
        assert_eq!(triangle_normal(&collinear), None);
        assert_eq!(triangle_normal(&repeated), None);
        assert_eq!(triangle_normal(&point), None);
    }

    #[test]
    fn slivers_of_aspect_1e6_keep_their_normal() {
        let sliver = [DVec3::ZERO, DVec3::X, DVec3::new(0.5, 1e-6, 0.0)];
        assert_eq!(triangle_normal(&sliver), Some(DVec3::Z));
    }

    #[test]
    fn non_finite_corners_have_no_normal() {
        let bad = [DVec3::ZERO, DVec3::X, DVec3::new(f64::NAN, 1.0, 0.0)];
        assert_eq!(triangle_normal(&bad), None);
    }
}
