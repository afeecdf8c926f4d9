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
