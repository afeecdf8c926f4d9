//! Longest-edge bisection of one triangle.

use glam::DVec3;

/// An edge within `SIZE_SLACK` (relative) of the target size counts as fitting. Halving an
/// edge of exactly twice the size gives a length off by a few ulps; without the slack it would
/// be split once more for rounding alone. The decision depends on the edge alone, so the slack
/// cannot make two neighbours disagree.
const SIZE_SLACK: f64 = 1e-9;

/// Calls `emit` with every leaf of the bisection of `t` (longest edge ≤ `size`), in a
/// deterministic order, each wound like `t`. `size = 0` emits `t` itself. Stops at the first
/// error `emit` returns.
pub fn bisect<E>(
    t: [DVec3; 3],
    size: f64,
    emit: &mut impl FnMut([DVec3; 3]) -> Result<(), E>,
) -> Result<(), E> {
    let limit = size * (1.0 + SIZE_SLACK);
    let mut stack = vec![t];
    while let Some(t) = stack.pop() {
        let (i, len) = longest(&t);
        if size == 0.0 || len <= limit {
            emit(t)?;
            continue;
        }
        let (a, b, c) = (t[i], t[(i + 1) % 3], t[(i + 2) % 3]);
        let m = (a + b) * 0.5;
        stack.push([m, b, c]);
        stack.push([a, m, c]);
    }
    Ok(())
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
    fn size_zero_is_no_subdivision() {
        let t = [DVec3::ZERO, DVec3::X * 100.0, DVec3::Y];
        assert_eq!(leaves(t, 0.0), vec![t]);
    }
}
