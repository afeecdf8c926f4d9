//! Delta form factors: the exact form factor of every hemicube pixel, stored as per-row
//! prefix sums so that a run of pixels costs one subtraction.
//!
//! Each pixel's value is the closed-form integral of `cos θ cos θ' / (π r²)` over the pixel
//! (not the usual midpoint approximation), from Howell's catalog: factor B-3 (differential
//! element to a parallel rectangle, corner above the element) for the top face, and the
//! perpendicular-rectangle factor for the sides. The prefix entries are evaluated directly
//! from the antiderivatives, so no rounding accumulates along a row and the five faces sum to
//! 1 to within a few ulps.

use std::f64::consts::PI;

use rayon::prelude::*;

/// `∫∫ dx dy / (π (1 + x² + y²)²)` over `[0, x] × [0, y]`: the top face's antiderivative.
fn top_antiderivative(x: f64, y: f64) -> f64 {
    let sx = (1.0 + x * x).sqrt();
    let sy = (1.0 + y * y).sqrt();
    (x / sx * (y / sx).atan() + y / sy * (x / sy).atan()) / (2.0 * PI)
}

/// The side face's antiderivative in `y` at height `z`: the form factor of the strip
/// `[0, y] × [z, ∞)` on the plane x = 1 is `side_antiderivative(z, y)`.
fn side_antiderivative(z: f64, y: f64) -> f64 {
    let s = (1.0 + z * z).sqrt();
    (y / s).atan() / (s * 2.0 * PI)
}

/// Delta form factor prefix sums for one resolution, shared read-only by every hemicube.
#[derive(Clone, Debug)]
pub struct DeltaTable {
    n: usize,
    /// Top face rows 0..n/2 (rows n/2..n mirror them), `n + 1` prefix entries each.
    top: Vec<f64>,
    /// Side face rows 0..n/2 (the four sides are alike), `n + 1` prefix entries each.
    side: Vec<f64>,
}

/// Coordinate of pixel boundary `i` of `n` across [-1, 1].
fn boundary(i: usize, n: usize) -> f64 {
    (2.0 * i as f64 - n as f64) / n as f64
}

impl DeltaTable {
    /// Builds the tables for resolution `n` (even, ≥ 2).
    pub fn new(n: usize) -> DeltaTable {
        assert!(
            n >= 2 && n.is_multiple_of(2),
            "hemicube resolution must be even"
        );
        let w = n + 1;
        let mut top = vec![0.0; n / 2 * w];
        let mut side = vec![0.0; n / 2 * w];
        top.par_chunks_mut(w).enumerate().for_each(|(j, row)| {
            let (y0, y1) = (boundary(j, n), boundary(j + 1, n));
            let g = |x: f64| top_antiderivative(x, y1) - top_antiderivative(x, y0);
            let left = g(-1.0);
            for (i, p) in row.iter_mut().enumerate() {
                *p = g(boundary(i, n)) - left;
            }
        });
        side.par_chunks_mut(w).enumerate().for_each(|(r, row)| {
            let (z0, z1) = (2.0 * r as f64 / n as f64, 2.0 * (r + 1) as f64 / n as f64);
            let k = |y: f64| side_antiderivative(z0, y) - side_antiderivative(z1, y);
            let left = k(-1.0);
            for (c, p) in row.iter_mut().enumerate() {
                *p = k(boundary(c, n)) - left;
            }
        });
        DeltaTable { n, top, side }
    }

    /// [`bytes`](Self::bytes) of the tables at resolution `n`, without building them: the top
    /// and side faces' `n/2` rows of `n + 1` prefix entries each.
    pub fn bytes_at(n: usize) -> usize {
        2 * (n / 2) * (n + 1) * std::mem::size_of::<f64>()
    }

    pub fn resolution(&self) -> usize {
        self.n
    }

    /// Prefix sums of row `row` of a face: entry `c` is the form factor of columns `0..c`.
    #[inline]
    pub fn row_prefix(&self, top: bool, row: usize) -> &[f64] {
        let w = self.n + 1;
        let (table, r) = if top {
            (&self.top, row.min(self.n - 1 - row))
        } else {
            (&self.side, row)
        };
        &table[r * w..(r + 1) * w]
    }

    /// The delta form factor of one pixel.
    #[inline]
    pub fn pixel(&self, top: bool, row: usize, col: usize) -> f64 {
        let p = self.row_prefix(top, row);
        p[col + 1] - p[col]
    }

    /// Sum over all five faces (1 up to rounding).
    pub fn total(&self) -> f64 {
        let n = self.n;
        let top: f64 = (0..n).map(|r| self.row_prefix(true, r)[n]).sum();
        let side: f64 = (0..n / 2).map(|r| self.row_prefix(false, r)[n]).sum();
        top + 4.0 * side
    }

    /// Bytes held by the tables (shared by every hemicube of this resolution).
    pub fn bytes(&self) -> usize {
        (self.top.len() + self.side.len()) * std::mem::size_of::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_are_known_before_the_tables_are_built() {
        for n in [8, 64, 256] {
            assert_eq!(DeltaTable::new(n).bytes(), DeltaTable::bytes_at(n));
        }
    }

    #[test]
    fn delta_form_factors_sum_to_one() {
        for n in [2, 8, 10, 64, 256, 1000, 2048] {
            let t = DeltaTable::new(n);
            assert!((t.total() - 1.0).abs() < 1e-12, "N = {n}: {}", t.total());
        }
    }

    #[test]
    fn pixels_are_positive_symmetric_and_largest_at_the_centre() {
        let n = 64;
        let t = DeltaTable::new(n);
        let mut min = f64::INFINITY;
        for r in 0..n {
            for c in 0..n {
                let p = t.pixel(true, r, c);
                min = min.min(p);
                assert!((p - t.pixel(true, n - 1 - r, c)).abs() < 1e-17);
                assert!((p - t.pixel(true, r, n - 1 - c)).abs() < 1e-17);
                assert!(
                    (p - t.pixel(true, c, r)).abs() < 1e-17,
                    "transpose symmetry"
                );
            }
        }
        assert!(min > 0.0);
        assert!(t.pixel(true, n / 2, n / 2) > t.pixel(true, 0, 0));
        for r in 0..n / 2 {
            for c in 0..n {
                assert!(t.pixel(false, r, c) > 0.0);
            }
        }
    }

    #[test]
    fn the_top_face_holds_its_closed_form_share() {
        // The whole top face from its centre: 4 × B-3 with A = B = 1.
        let want = 4.0 * top_antiderivative(1.0, 1.0);
        let t = DeltaTable::new(128);
        let got: f64 = (0..128).map(|r| t.row_prefix(true, r)[128]).sum();
        assert!((got - want).abs() < 1e-14);
        assert!((want - 0.5541).abs() < 1e-4, "{want}");
    }

    #[test]
    fn exact_pixels_agree_with_the_midpoint_rule_where_it_is_good() {
        // Far from the edges the midpoint rule ΔA / (π (1 + x² + y²)²) is accurate to O(h²).
        let n = 512;
        let t = DeltaTable::new(n);
        let h = 2.0 / n as f64;
        let (r, c) = (n / 2 + 3, n / 2 - 7);
        let (x, y) = (-1.0 + (c as f64 + 0.5) * h, -1.0 + (r as f64 + 0.5) * h);
        let mid = h * h / (PI * (1.0 + x * x + y * y).powi(2));
        assert!((t.pixel(true, r, c) - mid).abs() < 1e-4 * mid);
    }
}
