//! Longest-edge bisection of one triangle.

use glam::DVec3;

/// An edge within `SIZE_SLACK` (relative) of the target size counts as fitting. Halving an
/// edge of exactly twice the size gives a length off by a few ulps; without the slack it would
/// be split once more for rounding alone. The decision depends on the edge alone, so the slack
/// cannot make two neighbours disagree.
const SIZE_SLACK: f64 = 1e-9;

/// The shortest edge bisection splits, relative to the largest coordinate of its ends: 1e-12
/// (about 2^-40) still leaves some 12 bits of f64 mantissa across the edge, so its midpoint
/// is a true midpoint, while from any scene size down to it an edge halves at most ~40 times
/// (plus what the scene's extent adds): the depth stays in the hundreds. It is relative to
/// the coordinates, not to a unit, so scaling or moving a scene changes nothing.
const FLOOR: f64 = 1e-12;

/// Calls `emit` with every leaf of the bisection of `t` (longest edge ≤ `size`), in a
/// deterministic order, each wound like `t`. `size = 0` emits `t` itself. Stops at the first
/// error `emit` returns.
///
/// A triangle whose longest edge is within `FLOOR` of its coordinates' magnitude is a leaf
/// whatever `size` asks: near the f64 spacing midpoints round (onto an end, in the end), so
/// halving stops halving, and without this floor the walk never ended or went millions of
/// levels deep. [`count_leaves`] walks exactly the same tree.
pub fn bisect<E>(
    t: [DVec3; 3],
    size: f64,
    emit: &mut impl FnMut([DVec3; 3]) -> Result<(), E>,
) -> Result<(), E> {
    let limit = size * (1.0 + SIZE_SLACK);
    // Depth-first, so the stack holds at most one sibling per level: its length is bounded by
    // the depth (≤ a few thousand levels even at the f64 floor), never by the leaf count.
    let mut stack = vec![t];
    while let Some(t) = stack.pop() {
        match split(&t, size, limit) {
            None => emit(t)?,
            Some((first, second)) => {
                stack.push(second);
                stack.push(first);
            }
        }
    }
    Ok(())
}

/// The number of leaves [`bisect`] would emit for `t`, counted without allocating them; the
/// count stops as soon as it exceeds `cap` (at `cap + 1`), so it costs at most `cap + 1`
/// leaves' work however small `size` is. `each` sees every leaf counted.
pub fn count_leaves(t: [DVec3; 3], size: f64, cap: u64, mut each: impl FnMut(&[DVec3; 3])) -> u64 {
    let mut n = 0u64;
    let _ = bisect(t, size, &mut |leaf| {
        n += 1;
        each(&leaf);
        if n > cap {
            Err(())
        } else {
            Ok(())
        }
    });
    n
}

/// The two halves of `t` (first the one [`bisect`] emits first), or `None` if `t` is a leaf.
fn split(t: &[DVec3; 3], size: f64, limit: f64) -> Option<([DVec3; 3], [DVec3; 3])> {
    let (i, len) = longest(t);
    if size == 0.0 || len <= limit {
        return None;
    }
    let (a, b, c) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
    if len <= FLOOR * a.abs().max(b.abs()).max_element() {
        return None;
    }
    let m = (a + b) * 0.5;
    Some(([a, m, c], [m, b, c]))
}

/// Index `i` of the longest edge `t[i] → t[i + 1]` and its length.
fn longest(t: &[DVec3; 3]) -> (usize, f64) {
    (0..3)
        .map(|i| (i, t[i].distance(t[(i + 1) % 3])))
        .fold((0, -1.0), |best, e| if e.1 > best.1 { e } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{longest_edge, triangle_area, triangle_normal};

    fn leaves(t: [DVec3; 3], size: f64) -> Vec<[DVec3; 3]> {
        let mut out = Vec::new();
        bisect::<()>(t, size, &mut |l| {
            out.push(l);
            Ok(())
        })
        .unwrap();
        out
    }

    #[test]
    fn leaves_fit_keep_winding_and_area() {
        let t = [
            DVec3::ZERO,
            DVec3::new(3.0, 0.2, 0.0),
            DVec3::new(0.4, 1.7, 0.5),
        ];
        let n = triangle_normal(&t).unwrap();
        let l = leaves(t, 0.3);
        assert!(l.len() > 20);
        let area: f64 = l.iter().map(triangle_area).sum();
        assert!((area - triangle_area(&t)).abs() <= 1e-13 * area);
        for leaf in &l {
            assert!(longest_edge(leaf) <= 0.3 * (1.0 + SIZE_SLACK));
            assert!(triangle_normal(leaf).unwrap().dot(n) > 1.0 - 1e-12);
        }
    }

    #[test]
    fn exact_halves_are_not_split_again() {
        // A right isosceles triangle with legs 1: hypotenuse √2 → 1 → √2/2 → 1/2 after three
        // generations of halving, so 8 congruent leaves whose hypotenuse is exactly the size.
        let t = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let l = leaves(t, 0.5);
        assert_eq!(l.len(), 8, "split once too often (or too rarely)");
        assert!(l.iter().all(|x| (longest_edge(x) - 0.5).abs() < 1e-15));
    }

    #[test]
    fn counting_matches_the_leaves_and_stops_at_the_cap() {
        let t = [
            DVec3::ZERO,
            DVec3::new(3.0, 0.2, 0.0),
            DVec3::new(0.4, 1.7, 0.5),
        ];
        for size in [0.0, 0.05, 0.3, 1.0, 10.0] {
            assert_eq!(
                count_leaves(t, size, u64::MAX, |_| {}),
                leaves(t, size).len() as u64
            );
        }
        assert_eq!(count_leaves(t, 1e-9, 1000, |_| {}), 1001);
    }

    /// Regression: at a size below the f64 spacing of the coordinates, midpoints round onto
    /// the ends and the bisection once pushed the same triangle forever (patch_size=5e-324
    /// grew the server past 24 GB). Now edges stop at `FLOOR` of their coordinates: the count
    /// is finite and the same wherever the triangle is.
    #[test]
    fn sizes_below_the_f64_spacing_end() {
        let tri = |o: DVec3, s: f64| [o, o + DVec3::X * s, o + DVec3::Y * s];
        let count = |t| count_leaves(t, 5e-324, u64::MAX, |_| {});
        let n = count(tri(DVec3::splat(1e5), 1e-5));
        assert!(n > 1 && n < 1 << 20, "{n}");
        let m = count(tri(DVec3::splat(1e9), 1e-1));
        assert_eq!(n, m, "the floor is relative to the coordinates");
        assert_eq!(count_leaves(tri(DVec3::ONE, 1.0), 5e-324, 10, |_| {}), 11);
    }

    #[test]
    fn size_zero_is_no_subdivision() {
        let t = [DVec3::ZERO, DVec3::X * 100.0, DVec3::Y];
        assert_eq!(leaves(t, 0.0), vec![t]);
    }
}
