//! Scan conversion of a convex polygon in pixel coordinates: one coverage rule for every
//! method. A pixel `(row, col)` is covered when its centre `(col + ½, row + ½)` is inside;
//! a centre exactly on an edge belongs to the polygon on its right or below it (top-left
//! rule), so polygons that share an edge never both cover, nor both miss, a pixel.

use glam::DVec2;

/// Calls `emit(row, c0, c1)` for each row of pixels whose centres `c0..c1` the polygon covers,
/// clipped to a `width × height` face. `rows` is scratch space: the crossings `[xl, xr]` of
/// each row centre the polygon spans. Each edge walks only the rows it crosses
/// (`y0 ≤ yc < y1`, ends sorted by y, so both polygons sharing an edge compute the same
/// crossings): a convex polygon's rows cost two crossings each, whatever its corner count.
pub fn spans(
    poly: &[DVec2],
    width: usize,
    height: usize,
    rows: &mut Vec<[f64; 2]>,
    mut emit: impl FnMut(usize, usize, usize),
) {
    if poly.len() < 3 {
        return;
    }
    let (ymin, ymax) = poly
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
            (lo.min(p.y), hi.max(p.y))
        });
    let r0 = first_centre_at_or_after(ymin, height);
    let r1 = first_centre_at_or_after(ymax, height);
    if r0 >= r1 {
        return;
    }
    rows.clear();
    rows.resize(r1 - r0, [f64::INFINITY, f64::NEG_INFINITY]);
    let mut prev = poly[poly.len() - 1];
    for &cur in poly {
        let (lo, hi) = if prev.y < cur.y {
            (prev, cur)
        } else {
            (cur, prev)
        };
        prev = cur;
        // Horizontal edges (and NaN) cross no row centre.
        if lo.y.partial_cmp(&hi.y) != Some(std::cmp::Ordering::Less) {
            continue;
        }
        let slope = (hi.x - lo.x) / (hi.y - lo.y);
        let a = first_centre_at_or_after(lo.y, height).max(r0);
        let b = first_centre_at_or_after(hi.y, height).min(r1);
        for (row, x) in (a..b).zip(&mut rows[a - r0..b.max(a) - r0]) {
            let yc = row as f64 + 0.5;
            let at = lo.x + (yc - lo.y) * slope;
            x[0] = x[0].min(at);
            x[1] = x[1].max(at);
        }
    }
    for (i, &[xl, xr]) in rows.iter().enumerate() {
        let c0 = first_centre_at_or_after(xl, width);
        let c1 = first_centre_at_or_after(xr, width);
        if c0 < c1 {
            emit(r0 + i, c0, c1);
        }
    }
}

/// The first index `i` in `0..=limit` whose pixel centre `i + ½` is at or after `t`, i.e.
/// `ceil(t − ½)` clamped. Written without `f64::ceil`, which is a library call on targets
/// without SSE4.1, and through `i64` (one truncating conversion each way, where `usize`'s
/// saturating conversions take a dozen instructions: this runs twice per span).
#[inline]
pub(super) fn first_centre_at_or_after(t: f64, limit: usize) -> usize {
    let u = t - 0.5;
    // `u > 0` is false for NaN too.
    if u.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return 0;
    }
    if u >= limit as f64 {
        return limit;
    }
    // 0 < u < limit: within i64, where truncation is the floor.
    let i = u as i64;
    (i + i64::from((i as f64) < u)) as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coverage(poly: &[DVec2], w: usize, h: usize) -> Vec<bool> {
        let mut px = vec![false; w * h];
        spans(poly, w, h, &mut Vec::new(), |r, c0, c1| {
            for c in c0..c1 {
                assert!(!px[r * w + c]);
                px[r * w + c] = true;
            }
        });
        px
    }

    #[test]
    fn a_pixel_aligned_square_covers_exactly_its_pixels() {
        let sq = [
            DVec2::new(1.0, 1.0),
            DVec2::new(3.0, 1.0),
            DVec2::new(3.0, 4.0),
            DVec2::new(1.0, 4.0),
        ];
        let px = coverage(&sq, 5, 5);
        let count = px.iter().filter(|&&b| b).count();
        assert_eq!(count, 2 * 3);
        assert!(px[5 + 1] && px[3 * 5 + 2] && !px[4 * 5 + 1] && !px[5 + 3]);
    }

    #[test]
    fn polygons_sharing_an_edge_tile_without_gaps_or_overlaps() {
        // A square cut along a diagonal through pixel centres: each pixel exactly once.
        let (a, b, c, d) = (
            DVec2::new(0.5, 0.5),
            DVec2::new(7.5, 0.5),
            DVec2::new(7.5, 7.5),
            DVec2::new(0.5, 7.5),
        );
        let t1 = coverage(&[a, b, c], 8, 8);
        let t2 = coverage(&[a, c, d], 8, 8);
        let whole = coverage(&[a, b, c, d], 8, 8);
        for i in 0..64 {
            assert!(!(t1[i] && t2[i]), "pixel {i} twice");
            assert_eq!(t1[i] || t2[i], whole[i], "pixel {i}");
        }
    }

    #[test]
    fn centre_rounding_matches_ceil() {
        for t in [
            -3.0, 0.0, 0.49, 0.5, 0.51, 1.5, 2.0, 2.5000001, 7.5, 9.9, 1e9,
        ] {
            let want = ((t - 0.5f64).ceil()).clamp(0.0, 8.0) as usize;
            assert_eq!(first_centre_at_or_after(t, 8), want, "{t}");
        }
        assert_eq!(first_centre_at_or_after(f64::NAN, 8), 0);
    }

    #[test]
    fn out_of_face_parts_are_clipped() {
        let big = [
            DVec2::new(-10.0, -10.0),
            DVec2::new(20.0, -10.0),
            DVec2::new(20.0, 20.0),
            DVec2::new(-10.0, 20.0),
        ];
        assert!(coverage(&big, 4, 2).iter().all(|&b| b));
    }
}
