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

/// Pieces each row's prefix function is cut into across the face, and their degree: over a
/// piece of width 1/8 the function is analytic within a distance of 1 (the kernel's poles
/// at `x = ±i √(1 + y²)` or further), 16 half-widths, so interpolation at 8 Chebyshev
/// points converges as 32⁻⁸ of the row's scale: measured within 1.4e-16 of the exact prefix
/// sums at N = 4096 (`fits_agree_with_the_exact_prefix_sums`), an ulp of values up to ½
/// and under 1e-8 of the smallest pixel; the error grows as N falls (the rows' values do),
/// 2.7e-16 at 2048 and 8.7e-15 at 64, where the tables are read instead. Eight coefficients
/// are one cache line ([`Piece`]): an evaluation reads one line, where 14 (8 pieces of
/// degree 13, as exact) read two or three, and the bit buffer is memory-bound at these
/// resolutions: 19.1–19.6 against 23.2–23.6 ms a hemicube at N = 4096 (`bench_methods`'
/// scene, one run after the other).
const PIECES: usize = 16;
const DEGREE: usize = 7;
const COEFFS: usize = DEGREE + 1;
// `evaluate` writes the evaluation out for 8 coefficients.
const _: () = assert!(COEFFS == 8);

/// Resolutions from which the bit buffer reads the rows' polynomials instead of the tables.
/// It reads only the left half of a row's table ([`RowFit::at`]): 17 MiB at N = 2048, 67 MiB
/// at 4096. Whether 17 MiB stays in cache depends on the host: on the machine of the first
/// measurement the table beat the polynomials at 2048 (6.8–6.9 against 7.9 ms a hemicube);
/// on the 2-core EPYC of 2026-12-24 (32 MiB of L3 shared with the host's other tenants) it
/// does not, 9.6–9.8 against 7.6–8.1 ms, while at 1024 (4 MiB) the table wins there too,
/// 3.35 against 4.0–4.1 ms (one thread, 400 shots over `bench_methods`' scene, each build
/// run three times). At 4096 the polynomials won on both: 23.7 ms (8 pieces of degree 13,
/// before the present ones) against 26.6–27.4. The sums agree within 8e-13 / N either way
/// ([`tests::fits_agree_with_the_exact_prefix_sums`]).
pub const FIT_FROM: usize = 2048;

/// Delta form factor prefix sums for one resolution, shared read-only by every hemicube.
///
/// From [`FIT_FROM`] on, two forms of the same sums: a table per row (read in order, pixel by
/// pixel, by the id-buffer methods), and per row a piecewise polynomial in the column (read
/// at the two ends of each run by the bit buffer: [`PIECES`] × [`COEFFS`] values a row
/// instead of `n + 1`, so that they stay in cache while the table does not).
#[derive(Clone, Debug)]
pub struct DeltaTable {
    n: usize,
    /// Top face rows 0..n/2 (rows n/2..n mirror them), `n + 1` prefix entries each.
    top: Vec<f64>,
    /// Side face rows 0..n/2 (the four sides are alike), `n + 1` prefix entries each.
    side: Vec<f64>,
    /// The same rows as polynomials (from [`FIT_FROM`] on, else empty): per row, per piece,
    /// monomial coefficients in the piece's own coordinate `t ∈ [-1, 1]`.
    top_fit: Vec<Piece>,
    side_fit: Vec<Piece>,
}

/// One piece's coefficients, a cache line's worth, aligned to one.
#[derive(Clone, Copy, Debug)]
#[repr(align(64))]
pub struct Piece([f64; COEFFS]);

/// A row's prefix sums: its table, or its polynomial pieces.
#[derive(Clone, Copy)]
pub enum RowFit<'a> {
    Table(&'a [f64]),
    Pieces {
        pieces: &'a [Piece],
        /// `2 · PIECES / n`: a column's position in pieces, doubled.
        scale: f64,
        n: usize,
    },
}

impl RowFit<'_> {
    /// The form factor of columns `0..c` (`c ≤ n`); from the pieces, within a few ulps of
    /// the table's. Always inlined: a table's read must stay one load, not a call. A column
    /// right of the middle is read from its mirror, as the row's total less the mirror's
    /// prefix (the rows are symmetric about the face's centre line): only the left half of
    /// the table is touched, half the cache lines, and the value differs from the entry's own
    /// by rounding (an ulp of the row's total).
    #[inline(always)]
    pub fn at(&self, c: usize) -> f64 {
        match *self {
            RowFit::Table(t) => {
                let n = t.len() - 1;
                if 2 * c > n {
                    t[n] - t[n - c]
                } else {
                    t[c]
                }
            }
            RowFit::Pieces { pieces, scale, n } => evaluate(pieces, scale, n, c),
        }
    }
}

/// Column `c`'s prefix sum from a row's pieces.
#[inline]
fn evaluate(pieces: &[Piece], scale: f64, n: usize, c: usize) -> f64 {
    let k = (c * PIECES / n).min(PIECES - 1);
    let t = c as f64 * scale - (2 * k + 1) as f64;
    let b = &pieces[k].0;
    // Estrin's scheme: the powers of t in parallel, three levels deep, not 7.
    let t2 = t * t;
    let t4 = t2 * t2;
    let p = |i: usize| b[i] + t * b[i + 1];
    let q0 = p(0) + t2 * p(2);
    let q1 = p(4) + t2 * p(6);
    q0 + t4 * q1
}

/// Monomial coefficients in `t ∈ [-1, 1]` of the polynomial interpolating `f` over
/// `[mid − half, mid + half]` at the Chebyshev points.
fn fit(f: impl Fn(f64) -> f64, mid: f64, half: f64) -> [f64; COEFFS] {
    let m = COEFFS;
    let nodes: Vec<f64> = (0..m)
        .map(|k| ((2 * k + 1) as f64 * PI / (2 * m) as f64).cos())
        .collect();
    let values: Vec<f64> = nodes.iter().map(|&t| f(mid + half * t)).collect();
    // Chebyshev coefficients, then T_j(t) expanded by T_{j+1} = 2t T_j − T_{j−1}.
    let mut out = [0.0; COEFFS];
    let (mut prev, mut cur) = ([0.0; COEFFS], [0.0; COEFFS]);
    prev[0] = 1.0;
    cur[1] = 1.0;
    for j in 0..m {
        let a: f64 = nodes
            .iter()
            .zip(&values)
            .map(|(&t, &v)| v * (j as f64 * t.acos()).cos())
            .sum::<f64>()
            * if j == 0 { 1.0 } else { 2.0 }
            / m as f64;
        let tj = match j {
            0 => prev,
            1 => cur,
            _ => {
                let mut next = [0.0; COEFFS];
                for i in 0..COEFFS {
                    next[i] = -prev[i] + if i > 0 { 2.0 * cur[i - 1] } else { 0.0 };
                }
                (prev, cur) = (cur, next);
                next
            }
        };
        for i in 0..COEFFS {
            out[i] += a * tj[i];
        }
    }
    out
}

/// The pieces of one row whose prefix function (from the face's left edge) is `g`.
fn fit_row(g: impl Fn(f64) -> f64) -> Vec<Piece> {
    let left = g(-1.0);
    let half = 1.0 / PIECES as f64;
    (0..PIECES)
        .map(|k| Piece(fit(|x| g(x) - left, -1.0 + (2 * k + 1) as f64 * half, half)))
        .collect()
}

/// The antiderivative along row `r` of the top face (`top`) or of a side face at resolution
/// `n`, at `x` across the face: the row's prefix sums are its differences from `x = −1`.
fn row_antiderivative(top: bool, r: usize, n: usize, x: f64) -> f64 {
    if top {
        let (y0, y1) = (boundary(r, n), boundary(r + 1, n));
        top_antiderivative(x, y1) - top_antiderivative(x, y0)
    } else {
        let (z0, z1) = (2.0 * r as f64 / n as f64, 2.0 * (r + 1) as f64 / n as f64);
        side_antiderivative(z0, x) - side_antiderivative(z1, x)
    }
}

/// Coordinate of pixel boundary `i` of `n` across [-1, 1].
fn boundary(i: usize, n: usize) -> f64 {
    (2.0 * i as f64 - n as f64) / n as f64
}

impl DeltaTable {
    /// Builds the tables for resolution `n` (even, ≥ 2).
    pub fn new(n: usize) -> DeltaTable {
        DeltaTable::build(n, n >= FIT_FROM)
    }

    /// The tables, with the rows' polynomials where `fitted` (at any resolution: tests
    /// compare both forms).
    pub(crate) fn build(n: usize, fitted: bool) -> DeltaTable {
        assert!(
            n >= 2 && n.is_multiple_of(2),
            "hemicube resolution must be even"
        );
        let w = n + 1;
        let table = |top: bool| {
            let mut t = vec![0.0; n / 2 * w];
            t.par_chunks_mut(w).enumerate().for_each(|(r, out)| {
                let left = row_antiderivative(top, r, n, -1.0);
                for (c, p) in out.iter_mut().enumerate() {
                    *p = row_antiderivative(top, r, n, boundary(c, n)) - left;
                }
            });
            t
        };
        let fits = |top: bool| {
            let rows = if fitted { n / 2 } else { 0 };
            (0..rows)
                .into_par_iter()
                .flat_map_iter(|r| fit_row(|x| row_antiderivative(top, r, n, x)))
                .collect::<Vec<_>>()
        };
        DeltaTable {
            n,
            top: table(true),
            side: table(false),
            top_fit: fits(true),
            side_fit: fits(false),
        }
    }

    /// Row `row` of a face for reading at a few columns: its polynomial pieces from
    /// [`FIT_FROM`] on, else its table.
    #[inline]
    pub fn row_fit(&self, top: bool, row: usize) -> RowFit<'_> {
        let (fits, r) = if top {
            (&self.top_fit, row.min(self.n - 1 - row))
        } else {
            (&self.side_fit, row)
        };
        if fits.is_empty() {
            return RowFit::Table(self.row_prefix(top, row));
        }
        RowFit::Pieces {
            pieces: &fits[r * PIECES..(r + 1) * PIECES],
            scale: (2 * PIECES) as f64 / self.n as f64,
            n: self.n,
        }
    }

    /// [`bytes`](Self::bytes) of the tables at resolution `n`, without building them: the top
    /// and side faces' `n/2` rows of `n + 1` prefix entries each.
    pub fn bytes_at(n: usize) -> usize {
        let fit = if n >= FIT_FROM { PIECES * COEFFS } else { 0 };
        2 * (n / 2) * (n + 1 + fit) * std::mem::size_of::<f64>()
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
            + (self.top_fit.len() + self.side_fit.len()) * std::mem::size_of::<Piece>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bytes_are_known_before_the_tables_are_built() {
        for n in [8, 64, 256, FIT_FROM] {
            assert_eq!(DeltaTable::new(n).bytes(), DeltaTable::bytes_at(n));
        }
    }

    #[test]
    fn fits_agree_with_the_exact_prefix_sums() {
        for n in [2, 10, 64, 512, 2048, 4096] {
            let t = DeltaTable::build(n, true);
            let mut worst: f64 = 0.0;
            for top in [true, false] {
                let rows = if top { n } else { n / 2 };
                for r in 0..rows {
                    let (table, fit) = (t.row_prefix(top, r), t.row_fit(top, r));
                    assert!(matches!(fit, RowFit::Pieces { .. }));
                    for c in 0..=n {
                        worst = worst.max((fit.at(c) - table[c]).abs());
                    }
                }
            }
            println!("N = {n}: worst {worst:.1e}");
            // A row's values are of order 1/N, and the pieces' error is a fixed fraction of
            // that at every N (measured N × worst: 1.2e-13 at N = 2, 5.5–5.7e-13 from 64 to
            // 4096): within 8e-13 / N, under 2e-16 at 4096, an ulp of values up to ½.
            assert!(worst < 8e-13 / n as f64, "N = {n}: {worst:e}");
        }
        // Below FIT_FROM the bit buffer reads the tables themselves.
        assert!(matches!(
            DeltaTable::new(64).row_fit(true, 3),
            RowFit::Table(_)
        ));
    }

    #[test]
    fn table_reads_from_the_mirror_agree_with_the_entries() {
        for n in [2, 10, 64, 1000] {
            let t = DeltaTable::new(n);
            for top in [true, false] {
                let rows = if top { n } else { n / 2 };
                for r in 0..rows {
                    let (table, fit) = (t.row_prefix(top, r), t.row_fit(top, r));
                    assert!(matches!(fit, RowFit::Table(_)));
                    for (c, &entry) in table.iter().enumerate() {
                        // An ulp or two of the row's total, which is below ½.
                        assert!(
                            (fit.at(c) - entry).abs() < 2e-16,
                            "N = {n}, row {r}, col {c}"
                        );
                    }
                }
            }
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
