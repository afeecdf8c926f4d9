//! The form factor from a differential area to a polygon, in closed form.

use glam::DVec3;

use super::clip;

/// `F(dA → P)` from a differential area at `x` with unit normal `n` to the convex polygon
/// `poly`, unoccluded, by Lambert's contour integral (as Baum, Rushmeier and Winget use it,
/// SIGGRAPH 1989):
/// `F = (1 / 2π) Σ_k γ_k n · (r_k × r_{k+1}) / |r_k × r_{k+1}|`, with `r_k` the corners seen
/// from `x` and `γ_k` the angle between consecutive ones. The part of the polygon behind the
/// tangent plane of `x` is clipped away first. `scratch` is reused space.
pub fn point_to_polygon(x: DVec3, n: DVec3, poly: &[DVec3], scratch: &mut Vec<DVec3>) -> f64 {
    signed(x, n, poly, scratch).abs()
}

/// `F(dA → R)` to a region bounded by closed `loops` (a cluster's outline: an outer loop and
/// its holes, wound the other way): the contour integral of [`point_to_polygon`] summed with
/// signs over the loops, each clipped to the tangent plane of `x`. By Stokes' theorem this is
/// the factor to any surface with that boundary that `x` sees whole and from one side, so a
/// gently curved cluster is reached at the cost of its boundary edges. A loop need not be
/// convex: clipping a non-convex loop leaves pieces joined by edges that run back and forth
/// along the plane, whose terms cancel.
pub fn point_to_outline<'a>(
    x: DVec3,
    n: DVec3,
    loops: impl Iterator<Item = &'a [DVec3]>,
    scratch: &mut Vec<DVec3>,
) -> f64 {
    loops.map(|l| signed(x, n, l, scratch)).sum::<f64>().abs()
}

/// The contour integral with the sign of the loop's winding as seen from `x`.
fn signed(x: DVec3, n: DVec3, poly: &[DVec3], scratch: &mut Vec<DVec3>) -> f64 {
    clip(poly, |q| n.dot(q - x), scratch);
    let k = scratch.len();
    if k < 3 {
        return 0.0;
    }
    let mut sum = 0.0;
    for i in 0..k {
        let (a, b) = (scratch[i] - x, scratch[(i + 1) % k] - x);
        let c = a.cross(b);
        let len = c.length();
        if len > 0.0 {
            // atan2 keeps the angle accurate for nearly parallel and nearly opposite corners.
            sum += len.atan2(a.dot(b)) * n.dot(c) / len;
        }
    }
    // The sign follows the polygon's winding as seen from x.
    sum / (2.0 * std::f64::consts::PI)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_coaxial_disk_gives_r_squared_over_h_squared_plus_r_squared() {
        // Howell B-13, with a 512-gon standing in for the disk (its area is short by
        // (2π/512)²/6 ≈ 2.5e-5 relative).
        let (r, h, sides) = (0.5, 1.0, 512);
        let poly: Vec<DVec3> = (0..sides)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / sides as f64;
                DVec3::new(r * t.cos(), r * t.sin(), h)
            })
            .collect();
        let f = point_to_polygon(DVec3::ZERO, DVec3::Z, &poly, &mut Vec::new());
        let exact = r * r / (h * h + r * r);
        assert!((f - exact).abs() < 1e-4 * exact, "{f} vs {exact}");
    }

    #[test]
    fn the_corner_formula_b3_holds_and_winding_does_not_matter() {
        // Howell B-3: rectangle a × b at height c, one corner above the point.
        let (a, b, c) = (1.0f64, 2.0f64, 1.0f64);
        let (x, y) = (a / c, b / c);
        let exact = ((x / (1.0 + x * x).sqrt()) * (y / (1.0 + x * x).sqrt()).atan()
            + (y / (1.0 + y * y).sqrt()) * (x / (1.0 + y * y).sqrt()).atan())
            / (2.0 * std::f64::consts::PI);
        let mut rect = vec![
            DVec3::new(0.0, 0.0, c),
            DVec3::new(a, 0.0, c),
            DVec3::new(a, b, c),
            DVec3::new(0.0, b, c),
        ];
        let f = point_to_polygon(DVec3::ZERO, DVec3::Z, &rect, &mut Vec::new());
        assert!((f - exact).abs() < 1e-14, "{f} vs {exact}");
        rect.reverse();
        assert!(
            (point_to_polygon(DVec3::ZERO, DVec3::Z, &rect, &mut Vec::new()) - exact).abs() < 1e-14
        );
    }

    #[test]
    fn an_outline_with_a_hole_subtracts_it() {
        // A square ring: the outer square counter-clockwise, the hole clockwise; the factor is
        // the outer square's less the hole's, whichever way the ring is wound.
        let square = |r: f64| {
            vec![
                DVec3::new(-r, -r, 1.0),
                DVec3::new(r, -r, 1.0),
                DVec3::new(r, r, 1.0),
                DVec3::new(-r, r, 1.0),
            ]
        };
        let (outer, inner) = (square(1.0), square(0.25));
        let hole: Vec<DVec3> = inner.iter().rev().copied().collect();
        let mut s = Vec::new();
        let want = point_to_polygon(DVec3::ZERO, DVec3::Z, &outer, &mut s)
            - point_to_polygon(DVec3::ZERO, DVec3::Z, &inner, &mut s);
        let ring = [outer.as_slice(), hole.as_slice()];
        let f = point_to_outline(DVec3::ZERO, DVec3::Z, ring.into_iter(), &mut s);
        assert!((f - want).abs() < 1e-15, "{f} vs {want}");
        let (o2, h2): (Vec<DVec3>, Vec<DVec3>) =
            (outer.iter().rev().copied().collect(), inner.clone());
        let back = [o2.as_slice(), h2.as_slice()];
        let g = point_to_outline(DVec3::ZERO, DVec3::Z, back.into_iter(), &mut s);
        assert!((g - want).abs() < 1e-15);
    }

    #[test]
    fn a_non_convex_outline_clipped_by_the_horizon_is_exact() {
        // An L-shaped wall standing on the tangent plane and reaching below it, against the
        // sum of its two rectangles.
        let l = [
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, 0.5),
            DVec3::new(1.0, 0.0, 0.5),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(1.0, -1.0, 1.0),
        ];
        let a = [
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(1.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(1.0, -1.0, 1.0),
        ];
        let b = [
            DVec3::new(1.0, 0.0, -1.0),
            DVec3::new(1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, 0.5),
            DVec3::new(1.0, 0.0, 0.5),
        ];
        let mut s = Vec::new();
        let want = point_to_polygon(DVec3::ZERO, DVec3::Z, &a, &mut s)
            + point_to_polygon(DVec3::ZERO, DVec3::Z, &b, &mut s);
        let f = point_to_outline(DVec3::ZERO, DVec3::Z, [l.as_slice()].into_iter(), &mut s);
        assert!((f - want).abs() < 1e-14, "{f} vs {want}");
    }

    #[test]
    fn the_part_behind_the_point_is_clipped() {
        // A wall x = 1 spanning z ∈ [−1, 1]: only its upper half counts, the strip of B-3
        // pieces; and a polygon wholly behind gives nothing.
        let wall = [
            DVec3::new(1.0, -1.0, -1.0),
            DVec3::new(1.0, 1.0, -1.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, -1.0, 1.0),
        ];
        let upper = [
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(1.0, -1.0, 1.0),
        ];
        let mut s = Vec::new();
        let f = point_to_polygon(DVec3::ZERO, DVec3::Z, &wall, &mut s);
        assert!((f - point_to_polygon(DVec3::ZERO, DVec3::Z, &upper, &mut s)).abs() < 1e-15);
        let behind = [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, -1.0),
            DVec3::new(0.0, 1.0, -1.0),
        ];
        assert_eq!(
            point_to_polygon(DVec3::ZERO, DVec3::Z, &behind, &mut s),
            0.0
        );
    }
}
